"""A fast subset of the stress matrix (the whole matrix is `make bench`): the hard corners."""

import dataclasses

import numpy as np
import pytest

from its_sim_node.physics import Material, Settings, Simulation, generators
from its_sim_node.validation import stress


def _case(group, integrator, stiffness, dt, duration=0.1, **setup):
    return stress.Case(group, group, integrator, stiffness, dt, duration, tuple(setup.items()))


CASES = [
    _case("swing", "implicit", 1e7, 1 / 30, duration=0.5),
    _case("swing", "explicit", 1e4, 1e-3),  # forward Euler blows up: it must say so
    _case("swing", "explicit-adaptive", 1e3, 1e-3),  # grows slowly: the energy watch says so
    _case("drop", "implicit", 1e4, 1 / 30, duration=0.5, collider="cube", speed=8.0),
    _case("drop", "implicit", 1e4, 1e-2, duration=0.3, collider="sphere", speed=8.0),
    _case("shape", "implicit", 1e6, 1 / 30, duration=0.2, shape="crushed"),
    _case("compression", "implicit", 1e7, 1 / 30, duration=0.3, clamp=False, scale=0.6),
    _case("drag", "implicit", 1e4, 1 / 30, duration=0.3, drag=1e6),
    _case("changes", "implicit", 1e4, 1 / 30, duration=0.3, change="to explicit"),
    _case("swing", "bdf2", 1e7, 1 / 30, duration=0.5),
    _case("drop", "bdf2", 1e4, 1 / 30, duration=0.5, collider="cube", speed=8.0),
    _case("compression", "bdf2", 1e7, 1 / 30, duration=0.3, clamp=False, scale=0.6),
    _case("changes", "explicit-adaptive", 1e4, 1 / 30, duration=0.3, change="to bdf2"),
    _case("swing", "implicit", 1e6, 1 / 30, duration=0.5, bending="shape_operator"),
    _case(
        "drop",
        "bdf2",
        1e4,
        1 / 30,
        duration=0.5,
        collider="sphere",
        speed=8.0,
        bending="shape_operator",
    ),
    _case("changes", "implicit", 1e4, 1 / 30, duration=0.3, change="to shape_operator"),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c.group}-{c.integrator}-{c.time_step:.3g}")
def test_the_case_passes(case):
    outcome = stress.run(case, wall_limit=1.5)
    assert not outcome.nan
    assert outcome.passed, outcome


def test_forward_euler_divergence_is_reported_not_silent():
    outcome = stress.run(CASES[1])
    assert outcome.blow_up and outcome.diverged


def test_an_indefinite_unclamped_system_is_solved_with_the_clamp():
    outcome = stress.run(CASES[6])
    assert outcome.clamped_steps > 0
    assert not outcome.blow_up


def test_the_matrix_has_at_least_200_cases_over_the_ranges():
    cases = stress.matrix()
    assert len(cases) >= 200
    stiffness = {c.stiffness for c in cases}
    steps = {c.time_step for c in cases}
    assert min(stiffness) == 1e1 and max(stiffness) == 1e7
    assert min(steps) == 1e-4 and max(steps) == pytest.approx(1 / 30)
    speeds = {dict(c.setup)["speed"] for c in cases if c.group == "drop"}
    assert min(speeds) == 0.5 and max(speeds) == 8.0


def test_a_stable_explicit_frame_does_not_report_divergence():
    sim = Simulation(
        generators.sheet(1.0, 1.0, columns=5),
        {"e": Material(membrane_stiffness=50.0, membrane_damping=0.5, bending_stiffness=0.0)},
        Settings(time_step=1e-3, integrator="explicit", adaptive=False),
    )
    sim.pin(0)
    reports = [sim.step()[0] for _ in range(200)]
    assert not any(r.diverged for r in reports)
    assert np.isfinite(sim.experiments[0].state.positions).all()


def test_a_parameter_change_renews_the_energy_reference():
    case = dataclasses.replace(CASES[0], integrator="explicit-adaptive")
    sim, _ = stress.build(case)
    sim.step()
    before = sim.experiments[0].workspace.energy_reference
    sim.set_material(0, membrane_stiffness=2 * sim.experiments[0].material.membrane_stiffness)
    sim.step()
    assert sim.experiments[0].workspace.energy_reference[1:] != before[1:]
