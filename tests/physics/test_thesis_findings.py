"""The thesis's findings (section 5.5) as measurements."""

import numpy as np
import pytest
import yaml

from its_sim_node.physics.geometry import hinge_geometry, shell_stiffness_equivalent_to_springs
from its_sim_node.scene.spec import SCENES_DIR, build_simulation, parse_scene

ACROSS, ALONG = 7, 21  # the v_beam_pinned scene's grid


def _settled_v_beam(diagonal: str):
    data = yaml.safe_load((SCENES_DIR / "v_beam_pinned.yaml").read_text())
    data["mesh"] = dict(data["mesh"], diagonal=diagonal)
    data["experiments"] = [data["experiments"][0]]  # kb = km = 100000: the stiff beam
    sim = build_simulation(parse_scene(data, source=str(SCENES_DIR / "v_beam_pinned.yaml")))
    for _ in range(200):  # 2 s: the swing has died down
        sim.step()
    return sim


@pytest.mark.parametrize("kind", ["membrane", "bending"])
def test_fig_17_free_corners_differ_only_under_an_asymmetric_triangulation(kind):
    """Pinned at one end, the v-beam's two free corners carry forces that differ by a factor
    of three under the thesis's one-sided diagonals, and agree (within the 1 % left by a slowly
    decaying twist) when the triangulation is mirror-symmetric about the crease."""
    corners = [(ALONG - 1) * ACROSS, (ALONG - 1) * ACROSS + ACROSS - 1]
    ratios = {}
    for diagonal in ("right", "mirror"):
        forces = getattr(_settled_v_beam(diagonal).forces(0), kind)
        magnitude = np.linalg.norm(forces[corners], axis=1)
        ratios[diagonal] = magnitude[0] / magnitude[1]
    assert ratios["right"] < 0.6
    assert ratios["mirror"] == pytest.approx(1.0, abs=0.02)


def _dropped_cylinder(experiment: dict):
    data = yaml.safe_load((SCENES_DIR / "cylinder_drop.yaml").read_text())
    data["experiments"] = [experiment]
    sim = build_simulation(parse_scene(data, source=str(SCENES_DIR / "cylinder_drop.yaml")))
    for _ in range(300):  # 3 s: dropped, landed, settled
        sim.step()
    return sim


def test_fig_16_spring_bending_lets_the_top_invert_discrete_shells_do_not():
    """Low membrane stiffness (1562 N/m): with the thesis's springs most dihedral angles along
    the top of the dropped cylinder flip sign and it flattens; Discrete Shells with the
    stiffness equivalent to those springs near the rest angle keep every one."""
    data = yaml.safe_load((SCENES_DIR / "cylinder_drop.yaml").read_text())
    springs = data["experiments"][2]  # soft_stiff: km = kb = 1562, spring bending
    assert springs["bending_model"] == "spring" and springs["membrane_stiffness"] < 2000
    spring_sim = _dropped_cylinder(springs)
    model = spring_sim.model
    rest = np.array(model.rest_positions)
    middle = (rest[model.hinges[:, 0]] + rest[model.hinges[:, 1]]) / 2
    top = middle[:, 2] > middle[:, 2].max() - 0.05
    equivalent = shell_stiffness_equivalent_to_springs(
        rest, model.hinges, springs["bending_stiffness"]
    )
    shells = dict(
        springs,
        bending_model="discrete_shells",
        bending_stiffness=float(np.mean(equivalent[top])),
        bending_damping=0.001,
    )
    shell_sim = _dropped_cylinder(shells)

    def inverted(sim):
        angle = hinge_geometry(sim.experiments[0].state.positions, model.hinges).angle
        return int(np.sum(np.sign(angle[top]) != np.sign(model.hinge_rest_angle[top])))

    assert inverted(spring_sim) > 0.4 * top.sum()
    assert inverted(shell_sim) == 0
    heights = [s.experiments[0].state.positions[:, 2].max() for s in (spring_sim, shell_sim)]
    assert heights[0] < 0.45 < 0.5 < heights[1]  # flattened vs holding near its 0.6 m


def test_spring_equivalent_vanishes_as_the_hinge_flattens():
    """Thesis Fig. 4: the opposite-vertex spring resists bending less the flatter the hinge."""
    hinge = np.array([[0, 1, 2, 3]])
    stiffness = []
    for angle in (0.6, 0.3, 0.1, 0.01):
        x = np.array(
            [[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -np.cos(angle), np.sin(angle)]], float
        )
        stiffness.append(float(shell_stiffness_equivalent_to_springs(x, hinge, 100.0)[0]))
    assert stiffness == sorted(stiffness, reverse=True) and stiffness[-1] < 1e-3 * stiffness[0]
