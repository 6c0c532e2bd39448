"""Square plates against Timoshenko's coefficients with the shape-operator bending (the full
table is make bench's, docs/benchmarks/accuracy.md): the simply supported and the clamped plate
converge at second order on every triangulation, and pure twist gives back the material's
Poisson ratio."""

import pytest

from its_sim_node.validation import plates, shells


# |error| at n = 16 allowed; measured on 2026-12-21 (right, alternate, irregular): simply
# supported +0.17, +1.31, +0.75 %; clamped +9.1, +8.8, +8.4 % (n = 8: +1.1, +5.1, -3.3 % and
# +33, +33, +29 %)
BOUNDS = {"simply_supported": 0.015, "clamped": 0.095}


@pytest.mark.parametrize("support", sorted(BOUNDS))
@pytest.mark.parametrize("triangulation", plates.TRIANGULATIONS)
def test_the_plate_under_pressure_converges_at_second_order_on_any_triangulation(
    support, triangulation
):
    coarse, fine = (
        shells.solve_problem(
            plates.under_pressure(n, support, triangulation), "stvk", "shape_operator"
        ).ratio
        - 1.0
        for n in (8, 16)
    )
    assert abs(fine) < BOUNDS[support]
    assert abs(coarse) / abs(fine) > 3.3  # 4 at second order


@pytest.mark.parametrize("triangulation", plates.TRIANGULATIONS)
def test_a_twisted_plate_gives_back_the_materials_poisson_ratio(triangulation):
    problem = plates.twisted(8, triangulation)
    ratio = shells.solve_problem(problem, "stvk", "shape_operator").ratio
    assert plates.recovered_poisson_ratio(ratio) == pytest.approx(plates.POISSON, abs=1e-6)
