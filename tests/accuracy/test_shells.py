"""The shell obstacle course, coarse (the full tables are make bench's, docs/benchmarks/
accuracy.md): each shell on its coarsest mesh with the continuum membrane, bounded a little above
the error make bench measures there, so that a change that makes the shells worse fails here."""

import math

import numpy as np
import pytest

from its_sim_node.validation import cantilever, shells


# (shell, n): the largest error allowed [fraction of the reference]; measured on 2026-12-15:
# roof 16: -18.5 %, cylinder 8: +26.4 %, hemisphere 8: -36.3 %
BOUNDS = {("roof", 16): 0.20, ("cylinder", 8): 0.28, ("hemisphere", 8): 0.38}
# the same with the shape-operator bending, measured on 2026-12-21: roof 16: -11.8 %,
# cylinder 8: +30.1 %, hemisphere 8: +7.2 %
SHAPE_OPERATOR_BOUNDS = {("roof", 16): 0.13, ("cylinder", 8): 0.32, ("hemisphere", 8): 0.08}


@pytest.mark.parametrize(
    "shell, n, bending",
    [(*key, "discrete_shells") for key in sorted(BOUNDS)]
    + [(*key, "shape_operator") for key in sorted(SHAPE_OPERATOR_BOUNDS)],
)
def test_each_shell_is_within_its_bound_of_the_reference(shell, n, bending):
    result = shells.solve(shell, n, "stvk", bending)
    assert math.isfinite(result.ratio), result.failure
    bounds = BOUNDS if bending == "discrete_shells" else SHAPE_OPERATOR_BOUNDS
    assert abs(result.ratio - 1.0) <= bounds[(shell, n)]


def test_the_roof_converges_and_the_continuum_membrane_beats_the_edge_springs_there():
    coarse, fine = (shells.solve("roof", n, "stvk") for n in (8, 16))
    assert abs(fine.ratio - 1) < 0.6 * abs(coarse.ratio - 1)
    springs = shells.solve("roof", 16, "spring")
    assert abs(fine.ratio - 1) < abs(springs.ratio - 1)


def test_the_problems_hold_only_what_their_references_hold():
    """The roof: both diaphragms (u_y, u_z) and the mid-span plane's u_x; the hemisphere: six
    directions (the rigid motions); loads that balance."""
    roof = shells.roof(8)
    assert roof.held[:, 1:].sum() == 2 * 2 * 9 and roof.held[:, 0].sum() == 9
    hemisphere = shells.pinched_hemisphere(8)
    assert hemisphere.held.sum() == 6
    for problem in (hemisphere, shells.pinched_cylinder(8)):
        np.testing.assert_allclose(problem.loads.sum(axis=0), 0.0, atol=1e-12)


def test_the_cantilever_with_the_continuum_membrane_matches_euler_bernoulli():
    ratio = cantilever.small_deflection_ratio(40, 3, membrane_model="stvk")
    assert ratio == pytest.approx(1.0, abs=0.05)


def test_the_cantilever_with_the_shape_operator_bending_matches_euler_bernoulli():
    """The plate's own D, nothing calibrated: +0.22 % on 20 x 2 cells (2026-12-21)."""
    rigidity = cantilever.YOUNG * cantilever.THICKNESS**3 / 12.0
    ratio = cantilever.small_deflection_ratio(
        20, 3, bending_model="shape_operator", bending_stiffness=rigidity, membrane_model="stvk"
    )
    assert ratio == pytest.approx(1.0, abs=0.005)
