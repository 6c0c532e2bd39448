"""The Rerun adapter logs the expected entities and components (an in-memory recording)."""

import numpy as np
import rerun as rr
from rerun.chunk import RrdReader

from its_analysis_node.view.rerun_view import RerunView, blueprint
from its_sim_node.physics import generators
from its_sim_node.physics.mesh import Topology
from layering import PARAMETERS


def test_view_logs_meshes_colours_arrows_histograms_time_steps_and_parameters(tmp_path):
    mesh = generators.sheet(columns=4)
    rec = rr.RecordingStream("its-test")
    memory = rec.memory_recording()
    view = RerunView(rec, wireframe=True, points=True)
    view.topology(
        experiments=["a", "b"],
        triangles=mesh.triangles,
        rest_positions=mesh.positions,
        edges=Topology.of(mesh).edges,
        color=(0.7, 0.9, 0.9),
        spacing=(1.5, 0, 0),
    )
    view.colliders(
        [("ball", "sphere", [0, 0, 0], 0.3, True), ("box", "cube", [1, 0, 0], 0.2, False)]
    )
    x = mesh.positions
    for name in ("a", "b"):
        view.frame(
            name,
            frame=1,
            sim_time=0.01,
            positions=x,
            forces=np.ones_like(x),
            pins={0: 7},
            drag=(5, [0, 0, 1]),
            time_step=0.005,
            requested_time_step=0.01,
            parameters=PARAMETERS,
            status="frame 1",
        )
        view.histogram(
            name,
            frame=1,
            sim_time=0.01,
            boundaries=np.linspace(0, 1, 5),
            counts=[4, 4, 4, 4],
            segments=np.arange(16) % 4,
            force="total",
            mode="compressed",
            scope="frame",
            all_experiments=False,
        )
    rec.flush()
    path = tmp_path / "view.rrd"
    path.write_bytes(memory.drain_as_bytes())
    columns = {
        (c.entity_path, c.component) for c in RrdReader(path).store().schema().component_columns()
    }
    for name in ("a", "b"):
        for expected in [
            (f"/world/{name}/mesh", "Mesh3D:triangle_indices"),
            (f"/world/{name}/mesh", "Mesh3D:vertex_positions"),
            (f"/world/{name}/mesh", "Mesh3D:vertex_colors"),
            (f"/world/{name}/forces", "Arrows3D:vectors"),
            (f"/world/{name}/pinned", "Points3D:positions"),
            (f"/world/{name}/points", "Points3D:positions"),
            (f"/world/{name}/drag", "LineStrips3D:strips"),
            (f"/world/{name}/wireframe", "LineStrips3D:strips"),
            (f"/world/{name}/colliders/ball", "Ellipsoids3D:half_sizes"),
            (f"/histogram/{name}/bars", "LineStrips2D:strips"),
            (f"/histogram/{name}/bars", "LineStrips2D:colors"),
            (f"/histogram/{name}/axis", "Points2D:labels"),
            (f"/time_step/{name}/current", "Scalars:scalars"),
            (f"/time_step/{name}/requested", "Scalars:scalars"),
            (f"/parameters/{name}", "TextDocument:text"),
        ]:
            assert expected in columns, expected
        assert (f"/world/{name}/colliders/box", "Boxes3D:half_sizes") not in columns  # disabled


def test_blueprint_lays_the_experiments_side_by_side():
    bp = blueprint(["a", "b", "c"])
    root = bp.root_container
    top, bottom = root.contents
    assert [v.origin for v in top.contents] == ["world/a", "world/b", "world/c"]
    assert len(bottom.contents) == 3  # beneath each experiment its own panels
    for name, column in zip("abc", bottom.contents):
        tabs, time_step = column.contents
        assert [v.origin for v in tabs.contents] == [f"histogram/{name}", f"parameters/{name}"]
        assert time_step.origin == f"time_step/{name}"
