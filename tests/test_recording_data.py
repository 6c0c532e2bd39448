"""A recording as data (its_analysis_node.Recording, `its export`): the tables and arrays hold
what was recorded, frame for frame, on a recording longer than the analysis node's cache."""

import array
import pathlib
import inspect
import subprocess
import sys

import numpy as np
import pytest
from rclpy.serialization import serialize_message

import its_msgs.msg
from its_analysis_node import Recording
from its_analysis_node.nodes.analysis import AnalysisNode
from its_analysis_node.data import export
from its_sim_node.errors import RecordingError
from its_sim_node.recording import bag

FRAMES = 1400  # more than the analysis node's cache holds (1300 by default)
FORCES_FROM = 700  # the analysis node asks for forces from here on (none before)
N = 4
MASSES = [0.1, 0.2, 0.3, 0.4]


def _position(e: int, f: int) -> np.ndarray:
    return np.arange(3 * N, dtype=np.float32).reshape(N, 3) * 0.01 + f * 1e-3 + e


def _write(path):
    topology = its_msgs.msg.MeshTopology(
        scene="data", vertex_count=N, experiments=["a", "b"], session="s1"
    )
    topology.triangles = array.array("I", [0, 1, 2, 0, 2, 3])
    topology.rest_positions = array.array("f", _position(0, 0).ravel())
    topology.vertex_masses = array.array("f", MASSES)
    with bag.BagWriter(path) as writer:
        latched = [bag.qos_dict(durability="transient_local")]
        t = writer.channel("/its/topology", "its_msgs/msg/MeshTopology", latched)
        writer.write(t, serialize_message(topology), log_time=1, publish_time=1)
        i = writer.channel("/its/interactions", "its_msgs/msg/Interaction", latched)
        pin = its_msgs.msg.Interaction(sequence=1, frame=5, kind="pin", vertex=2, session="s1")
        change = its_msgs.msg.Interaction(
            sequence=0,
            frame=3,
            kind="set_parameter",
            vertex=-1,
            name="time_step",
            value="0.02",
            session="s1",
        )
        states = {
            e: writer.channel(f"/its/experiments/{e}/state", "its_msgs/msg/ExperimentState", [])
            for e in ("a", "b")
        }
        clock = 10
        for f in range(FRAMES):
            if f == 4:
                writer.write(i, serialize_message(change), log_time=clock, publish_time=clock)
                writer.write(i, serialize_message(pin), log_time=clock, publish_time=clock)
            for e, name in enumerate(("a", "b")):
                s = its_msgs.msg.ExperimentState(
                    experiment=name, frame=f, sim_time=0.01 * f, time_step=0.01, session="s1"
                )
                s.cg_iterations = f % 7 + e
                s.positions = array.array("f", _position(e, f).ravel())
                s.velocities = array.array("f", [float(f % 3)] * (3 * N))
                if f >= FORCES_FROM:
                    s.total_force = array.array("f", [f + 0.5, e, -1.0] * N)
                s.parameters.bending_stiffness = 0.1 if f < 3 else 0.2
                s.parameters.gravity = [0.0, 0.0, -9.81]
                clock += 1
                writer.write(states[name], serialize_message(s), log_time=clock, publish_time=clock)
                if f == 10:  # a paused frame published again: taken once
                    writer.write(
                        states[name], serialize_message(s), log_time=clock, publish_time=clock
                    )


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "long.mcap"
    _write(path)
    return path


def test_the_tables_hold_every_frame_once_with_its_figures(recorded):
    capacity = inspect.signature(AnalysisNode.__init__).parameters["capacity"].default
    assert FRAMES > capacity  # longer than the analysis node's cache
    rec = Recording(recorded)
    assert rec.experiments == ["a", "b"] and rec.topology.vertex_count == N
    figures = rec.figures()
    assert len(figures) == 2 * FRAMES
    a = figures[figures.experiment == "a"]
    assert a.frame.tolist() == list(range(FRAMES))
    assert a.cg_iterations.tolist() == [f % 7 for f in range(FRAMES)]
    v2 = np.array([float(f % 3) ** 2 for f in range(FRAMES)]) * 3  # |v|^2 of every vertex
    np.testing.assert_allclose(a.kinetic_energy, 0.5 * sum(MASSES) * v2, rtol=1e-6)
    parameters = rec.parameters("b")
    assert parameters.bending_stiffness.iloc[2] == pytest.approx(0.1)
    assert parameters.bending_stiffness.iloc[3] == pytest.approx(0.2)
    assert parameters.gravity_z.iloc[0] == pytest.approx(-9.81)
    interactions = rec.interactions()
    assert interactions.kind.tolist() == ["set_parameter", "pin"]  # by sequence
    assert interactions.vertex.tolist() == [-1, 2] and interactions.value.iloc[0] == "0.02"


def test_the_arrays_hold_the_recorded_vertices(recorded):
    rec = Recording(recorded)
    frames, x = rec.positions("b", frames=range(1290, 1310))
    assert frames.tolist() == list(range(1290, 1310))
    np.testing.assert_array_equal(x[5], _position(1, 1295))
    frames, f = rec.forces("a", "total")
    assert len(frames) == FRAMES
    assert np.isnan(f[:FORCES_FROM]).all()  # recorded without forces
    expected = np.broadcast_to(np.arange(FORCES_FROM, FRAMES) + 0.5, (N, FRAMES - FORCES_FROM))
    np.testing.assert_array_equal(f[FORCES_FROM:, :, 0].T, expected)
    with pytest.raises(RecordingError, match="experiment 'c' is not in .* holds a, b"):
        rec.positions("c")
    with pytest.raises(RecordingError, match="force kind 'shear' unknown; allowed: membrane"):
        rec.forces("a", "shear")


@pytest.mark.parametrize("fmt", export.FORMATS)
def test_export_writes_the_same_numbers_in_each_format(recorded, tmp_path, fmt):
    import pandas

    export.GROUP_FRAMES, kept = 100, export.GROUP_FRAMES  # several groups: written as it reads
    try:
        written = export.export(recorded, tmp_path / fmt, fmt)
    finally:
        export.GROUP_FRAMES = kept
    names = sorted(p.name for p in written)
    assert names == sorted(
        f"{n}.{fmt}" for n in ("figures", "parameters", "interactions", "vertices-a", "vertices-b")
    )
    vertices = tmp_path / fmt / f"vertices-b.{fmt}"
    if fmt == "npz":
        data = np.load(vertices)
        assert data["frames"].tolist() == list(range(FRAMES))
        np.testing.assert_array_equal(data["positions"][1295], _position(1, 1295))
        assert np.isnan(data["total_force"][:FORCES_FROM]).all()
        np.testing.assert_array_equal(data["total_force"][FORCES_FROM:, 0, 1], 1.0)
        figures = np.load(tmp_path / fmt / "figures.npz")
        assert len(figures["frame"]) == 2 * FRAMES
        return
    read = pandas.read_parquet if fmt == "parquet" else pandas.read_csv
    table = read(vertices)
    assert len(table) == FRAMES * N
    row = table[(table.frame == 1295) & (table.vertex == 3)].iloc[0]
    np.testing.assert_allclose(row[["x", "y", "z"]].to_numpy(float), _position(1, 1295)[3], 1e-6)
    assert row.ftotal_y == 1.0 and row.ftotal_x == 1295.5
    assert np.isnan(table[table.frame == FORCES_FROM - 1].ftotal_x).all()
    assert len(read(tmp_path / fmt / f"figures.{fmt}")) == 2 * FRAMES


def test_the_command_line_exports_and_refuses_a_bad_format(recorded, tmp_path):
    its = [sys.executable, "-m", "its_analysis_node.app.cli"]
    done = subprocess.run(
        [*its, "export", str(recorded), "--to", str(tmp_path / "out"), "--format", "csv"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("its export: wrote") == 5
    bad = subprocess.run(
        [*its, "export", str(recorded), "--to", str(tmp_path / "x"), "--format", "xlsx"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode != 0 and "invalid choice: 'xlsx'" in bad.stderr


def test_the_readmes_example_runs(recorded):
    text = (pathlib.Path(__file__).parents[1] / "README.md").read_text()
    start = text.index("<!-- example: recording-as-data -->")
    block = text[start:].split("```python\n", 1)[1].split("```", 1)[0]
    shipped = 'path = "tests/recordings/before_session.mcap"'
    assert shipped in block
    block = block.replace(shipped, f"path = {str(recorded)!r}")
    scope = {}
    exec(compile(block, "README.md: recording-as-data", "exec"), scope)
    assert scope["figures"].shape[0] == 2 * FRAMES
    assert scope["x"].shape == (50, N, 3) and scope["lowest"].shape == (50,)
    assert scope["slowest"].to_dict() == {"a": 6, "b": 7}


def test_plot_draws_every_experiment_on_one_figure(recorded, tmp_path):
    import matplotlib.image

    from its_analysis_node.data import plot

    out = plot.plot(recorded, "cg_iterations", tmp_path / "cg.png")
    image = matplotlib.image.imread(out)
    assert image.shape[0] > 200 and image.shape[1] > 400
    assert image[..., :3].std() > 0.05  # drawn on, not blank
    force = plot.plot(recorded, "total_force", tmp_path / "f.png", experiments=["b"], vertex=3)
    assert force.stat().st_size > 5000
    with pytest.raises(RecordingError, match="total_force needs --vertex V, a vertex 0..3"):
        plot.plot(recorded, "total_force", tmp_path / "x.png")
    with pytest.raises(RecordingError, match="cannot plot 'energy'; allowed: time_step"):
        plot.plot(recorded, "energy", tmp_path / "x.png")
    with pytest.raises(RecordingError, match="experiment 'c' is not in"):
        plot.plot(recorded, "time_step", tmp_path / "x.png", experiments=["c"])
    with pytest.raises(RecordingError, match="cannot write"):
        plot.plot(recorded, "time_step", tmp_path / "missing" / "x.png")


def test_plot_lines_are_the_recorded_values(recorded, tmp_path, monkeypatch):
    import matplotlib.axes

    from its_analysis_node.data import plot

    drawn, draw = {}, matplotlib.axes.Axes.plot

    def keep(axes, x, y, *, label, **style):
        drawn[label] = (np.asarray(x), np.asarray(y))
        return draw(axes, x, y, label=label, **style)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", keep)
    plot.plot(recorded, "height", tmp_path / "h.png", vertex=1)
    assert sorted(drawn) == ["a", "b"]
    t, z = drawn["b"]
    np.testing.assert_allclose(t[:3], [0.0, 0.01, 0.02])
    np.testing.assert_allclose(z[7], _position(1, 7)[1, 2], rtol=1e-6)
