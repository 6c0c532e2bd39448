"""Square plates against Timoshenko's coefficients with the shape-operator bending (the full
table is make bench's, docs/benchmarks/accuracy.md): the simply supported plate converges at
second order on every triangulation, and pure twist gives back the material's Poisson ratio."""

import pytest

from its_sim_node.validation import plates, shells


@pytest.mark.parametrize("triangulation", plates.TRIANGULATIONS)
def test_the_simply_supported_plate_converges_at_second_order_on_any_triangulation(
    triangulation,
):
    """Measured on 2026-12-21: +5.2, +5.1, +4.8 % at n = 8; +1.36, +1.31, +1.34 % at 16."""
    coarse, fine = (
        shells.solve_problem(
            plates.under_pressure(n, "simply_supported", triangulation), "stvk", "shape_operator"
        ).ratio
        - 1.0
        for n in (8, 16)
    )
    assert 0.0 < fine < 0.015
    assert coarse / fine > 3.3  # 4 at second order


@pytest.mark.parametrize("triangulation", plates.TRIANGULATIONS)
def test_a_twisted_plate_gives_back_the_materials_poisson_ratio(triangulation):
    problem = plates.twisted(8, triangulation)
    ratio = shells.solve_problem(problem, "stvk", "shape_operator").ratio
    assert plates.recovered_poisson_ratio(ratio) == pytest.approx(plates.POISSON, abs=1e-6)
