"""Scene files: every shipped scene loads and runs; bad scenes name the key and the fix."""

import numpy as np
import pytest
import yaml

from its_sim_node.errors import SceneError
from its_sim_node.scene.spec import SCENES_DIR, build_simulation, load_scene, parse_scene

SHIPPED = sorted(SCENES_DIR.glob("*.yaml"))
BASE = {"mesh": {"generator": "sheet", "columns": 4}, "experiments": [{"name": "a"}]}


def test_the_thesis_scenes_are_shipped():
    names = {p.stem for p in SHIPPED}
    assert {
        "cylinder_drop",
        "v_beam_pinned",
        "half_sphere_cube",
        "half_torus_hanging",
        "sheet_corner_pin",
        "sheet_on_sphere",
    } <= names


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scene_loads_and_runs_finite(path):
    spec = load_scene(path)
    sim = build_simulation(spec)
    assert spec.duration > 0 and spec.description
    for _ in range(5):
        reports = sim.step()
    assert not any(r.diverged for r in reports)
    for e in sim.experiments:
        assert np.isfinite(e.state.positions).all()
    assert set(sim.pins) == {p.vertex for p in spec.pins}


def test_scene_by_name_and_numbers_written_without_a_dot():
    spec = parse_scene({**BASE, "globals": {"min_time_step": "1e-7", "time_step": 0.01}})
    assert spec.settings.min_time_step == 1e-7
    assert load_scene("cylinder_drop").name == "cylinder_drop"


def test_mesh_file_is_relative_to_the_scene(tmp_path):
    (tmp_path / "tri.m").write_text(
        "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\n"
        "Vertex 4 1 1 0\nFace 1 1 2 3\nFace 2 2 4 3\n"
    )
    scene = tmp_path / "s.yaml"
    scene.write_text(
        yaml.safe_dump(
            {"mesh": {"file": "tri.m", "translate": [0, 0, 1]}, "experiments": [{"name": "a"}]}
        )
    )
    sim = build_simulation(load_scene(scene))
    assert sim.model.vertex_count == 4 and sim.model.rest_positions[0, 2] == 1.0


@pytest.mark.parametrize(
    "change, message",
    [
        ({"experiments": []}, "needs at least one entry in experiments"),
        (
            {"experiments": [{"name": "a"}, {"name": "a"}]},
            r"experiments\[1\].name = 'a' is used twice",
        ),
        (
            {"experiments": [{"name": "a", "bending_stiffness": -1.0}]},
            r"experiments\[0\]: bending_stiffness = -1; must be >= 0 and <= 1e\+11",
        ),
        ({"experiments": [{"name": "a", "stiffnes": 3}]}, r"unknown key experiments\[0\].stiffnes"),
        (
            {"experiments": [{"name": "bad name"}]},
            r"experiments\[0\].name = 'bad name'; must start",
        ),
        ({"globals": {"time_step": "fast"}}, r"globals.time_step = 'fast'; must be a number"),
        ({"globals": {"gravity": [0, 0]}}, r"globals.gravity = \[0, 0\]; must be a list of three"),
        ({"mesh": {"generator": "teapot"}}, r"mesh.generator = 'teapot'; allowed: cylinder"),
        ({"mesh": {"generator": "sheet", "colums": 4}}, r"unknown key mesh.colums"),
        (
            {"mesh": {"generator": "sheet", "columns": 1}},
            r"mesh: columns = 1; must be an integer >= 2",
        ),
        ({"mesh": {"file": "missing.m"}}, r"mesh: .*missing.m: cannot read"),
        (
            {"colliders": [{"name": "c", "shape": "cone", "center": [0, 0, 0]}]},
            r"colliders\[0\].shape = 'cone'; allowed: sphere, cube",
        ),
        (
            {"colliders": [{"name": "c", "shape": "sphere", "center": [0, 0, 0]}]},
            r"colliders\[0\] needs radius",
        ),
        ({"bounds": {"lower": [0, 0, 0], "upper": [1, 1, -1]}}, r"bounds: .* must be below"),
        (
            {"pins": [{"vertex": 99}]},
            r"pins: vertex 99 does not exist; the mesh has vertices 0..15",
        ),
        ({"pins": [{"vertex": 1, "dof": "xq"}]}, r"pins\[0\].dof: dof 'xq' invalid"),
        ({"duration": -2}, r"duration = -2; must be >= 0"),
        (
            {"globals": {"density": 1000, "total_mass": 2}},
            r"globals gives both density and total_mass; give one",
        ),
        ({"globals": {"density": 0}}, r"globals.density = 0; must be > 0 and <= 100000 kg/m\^3"),
        (
            {
                "globals": {"density": 1000},
                "experiments": [{"name": "a", "thickness": 0.01}, {"name": "b"}],
            },
            r"globals.density needs one thickness for every experiment .* 0.001, 0.01 m",
        ),
        (
            {"experiments": [{"name": "a", "young_modulus": 1e6, "bending_model": "spring"}]},
            r"experiments\[0\] bending_stiffness follows from young_modulus, poisson_ratio and "
            r"thickness only for bending_model discrete_shells",
        ),
        ({"gravity": 3}, r"unknown key gravity; allowed: bounds"),
    ],
)
def test_bad_scene_raises_one_clear_error(change, message, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**BASE, **change}))
    with pytest.raises(SceneError, match=message) as error:
        build_simulation(load_scene(path))
    assert str(path) in str(error.value)


def test_unparsable_yaml_and_missing_file_are_named(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("mesh: [unclosed\n")
    with pytest.raises(SceneError, match="not valid YAML"):
        load_scene(path)
    with pytest.raises(SceneError, match="no such scene file; shipped scenes: cylinder_drop"):
        load_scene(tmp_path / "absent.yaml")


def test_a_material_by_its_constants_bends_as_its_plate_and_weighs_by_its_density():
    """young_modulus, poisson_ratio and thickness without bending_stiffness: the plate's own
    bending (shape_operator, D = E t^3 / (12 (1 - nu^2))) unless the entry names another model,
    whose constant then follows from D on the scene's mesh (Discrete Shells' k_b); density
    instead of total_mass."""
    from its_sim_node.physics.statics import plate_bending_stiffness

    constants = {"membrane_model": "stvk", "young_modulus": 3e9, "thickness": 0.002}
    scene = {
        "mesh": {"generator": "sheet", "width": 2.0, "height": 1.0, "columns": 9, "rows": 5},
        "globals": {"density": 1200.0},
        "experiments": [
            {"name": "plate", **constants},
            {"name": "hinges", "bending_model": "discrete_shells", **constants},
            {"name": "given", "thickness": 0.002, "bending_stiffness": 0.5},
        ],
    }
    sim = build_simulation(parse_scene(scene, source="plate.yaml"))
    plate, hinges, given = (e.material for e in sim.experiments)
    rigidity = 3e9 * 0.002**3 / (12 * (1 - 0.3**2))
    assert plate.bending_model == "shape_operator"
    assert plate.plate_rigidity == pytest.approx(rigidity)
    assert plate.bending_stiffness == pytest.approx(rigidity)
    assert hinges.bending_stiffness == pytest.approx(plate_bending_stiffness(sim.model, rigidity))
    assert given.bending_model == "discrete_shells" and given.bending_stiffness == 0.5
    assert sim.settings.total_mass == pytest.approx(1200.0 * 2.0 * 0.002)
