"""The thesis's findings (section 5.5) as measurements."""

import numpy as np
import pytest
import yaml

from its_sim_node.scene import SCENES_DIR, build_simulation, parse_scene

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
