"""BDF2 (integrator "bdf2"): its coefficients, its order against an exact solution, and what it
keeps from backward Euler (the first step, the pins)."""

import numpy as np
import pytest
import scipy.linalg

from its_sim_node.physics import Material, Settings, Simulation, generators, integrator
from its_sim_node.physics.integrator import bdf2_coefficients
from its_sim_node.physics.reference import FirstOrderSystem

# A 5 x 5 sheet held at its corners, without gravity or damping, started a small distance along
# its slowest mode: at that amplitude its motion is linear to 1e-8, so x(t) = exp(J t) y0 exactly
AMPLITUDE = 1e-4  # [m]
SIDE = 5


def test_at_a_constant_step_the_coefficients_are_the_classic_ones():
    assert bdf2_coefficients(1.0) == pytest.approx((4 / 3, -1 / 3, 2 / 3), rel=1e-15)


@pytest.mark.parametrize("ratio", [0.25, 0.5, 1.0, 1.5, 2.0])
def test_variable_step_coefficients_are_exact_for_quadratics(ratio):
    a1, a2, beta = bdf2_coefficients(ratio)
    h_before, h = 0.3, 0.3 * ratio
    t_before, t0 = -h_before, 0.0
    t1 = h

    def y(t):
        return 0.7 - 1.3 * t + 2.9 * t * t

    def dy(t):
        return -1.3 + 5.8 * t

    assert a1 + a2 == pytest.approx(1.0, abs=1e-15)
    assert y(t1) == pytest.approx(a1 * y(t0) + a2 * y(t_before) + beta * h * dy(t1), abs=1e-14)


def _linear_sheet(integrator: str, dt: float):
    mesh = generators.sheet(1.0, 1.0, columns=SIDE)
    material = Material(membrane_damping=0.0, bending_damping=0.0)
    settings = Settings(
        gravity=(0.0, 0.0, 0.0),
        time_step=dt,
        adaptive=False,
        integrator=integrator,
        cg_tolerance=1e-13,
        cg_max_iterations=10_000,
    )
    sim = Simulation(mesh, {"e": material}, settings)
    x = sim.model.rest_positions
    corners = [
        int(np.argmin(np.abs(x[:, 0] - cx) + np.abs(x[:, 1] - cy)))
        for cx in (0, 1)
        for cy in (0, 1)
    ]
    for c in corners:
        sim.pin(c)
    return sim, corners


@pytest.fixture(scope="module")
def slowest_mode():
    """(start positions, the exact positions at the end time, the end time): one period."""
    sim, corners = _linear_sheet("implicit", 1.0)
    rest = np.array(sim.model.rest_positions, float)
    ode = FirstOrderSystem(sim.model, sim.experiments[0].material, sim.settings, corners, rest)
    jacobian = ode.jacobian(0.0, ode.state(rest, np.zeros_like(rest))).toarray()
    m = jacobian.shape[0] // 2
    stiffness = -jacobian[m:, :m]  # M^-1 K, similar to a symmetric positive definite matrix
    values, vectors = np.linalg.eig(stiffness)
    slowest = int(np.argmin(values.real))
    omega = float(np.sqrt(values[slowest].real))
    mode = vectors[:, slowest].real
    y0 = np.concatenate([AMPLITUDE * mode / np.abs(mode).max(), np.zeros(m)])
    period = 2 * np.pi / omega
    y1 = scipy.linalg.expm(jacobian * period) @ y0
    start = ode.unpack(ode.state(rest, np.zeros_like(rest)) + y0)[0]
    end = ode.unpack(ode.state(rest, np.zeros_like(rest)) + y1)[0]
    return start, end, period


def _error(integrator: str, steps: int, slowest_mode) -> float:
    start, end, period = slowest_mode
    sim, _ = _linear_sheet(integrator, period / steps)
    sim.experiments[0].state.positions = start.copy()
    for _ in range(steps):
        sim.step()
    return float(np.abs(sim.experiments[0].state.positions - end).max() / AMPLITUDE)


@pytest.mark.parametrize("integrator, order", [("bdf2", 2.0), ("implicit", 1.0)])
def test_the_observed_order_on_a_linear_system_matches_the_formula(integrator, order, slowest_mode):
    errors = [_error(integrator, steps, slowest_mode) for steps in (64, 128, 256)]
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert observed == pytest.approx([order, order], abs=0.15), errors


def test_bdf2_is_more_accurate_than_backward_euler_at_the_same_step(slowest_mode):
    assert _error("bdf2", 32, slowest_mode) < 0.1 * _error("implicit", 32, slowest_mode)


def _swinging(integrator: str):
    sim = Simulation(
        generators.sheet(1.0, 1.0, columns=6),
        {"e": Material()},
        Settings(integrator=integrator, time_step=1 / 60),
    )
    sim.pin(0)
    sim.pin(5)
    return sim


def test_its_first_step_and_the_first_after_a_switch_are_backward_eulers():
    bdf2, euler = _swinging("bdf2"), _swinging("implicit")
    bdf2.step(), euler.step()
    np.testing.assert_array_equal(
        bdf2.experiments[0].state.positions, euler.experiments[0].state.positions
    )
    bdf2.set_settings(integrator="implicit")
    for _ in range(3):
        bdf2.step(), euler.step()
    bdf2.set_settings(integrator="bdf2")
    euler_copy_positions = euler.experiments[0].state.positions
    bdf2.step(), euler.step()
    np.testing.assert_array_equal(
        bdf2.experiments[0].state.positions, euler.experiments[0].state.positions
    )
    assert not np.array_equal(euler_copy_positions, euler.experiments[0].state.positions)
    bdf2.step(), euler.step()  # now with a step before it: no longer the same
    assert not np.array_equal(
        bdf2.experiments[0].state.positions, euler.experiments[0].state.positions
    )


def test_a_vertex_pinned_while_it_moves_stays_where_it_was_pinned():
    sim = _swinging("bdf2")
    for _ in range(5):
        sim.step()
    moving = 35  # the free corner, swinging
    assert np.abs(sim.experiments[0].state.velocities[moving]).max() > 0.1
    sim.pin(moving)
    held = sim.experiments[0].state.positions[moving].copy()
    for _ in range(3):
        sim.step()
        np.testing.assert_array_equal(sim.experiments[0].state.positions[moving], held)


def test_a_rejected_step_is_retried_by_backward_euler(monkeypatch):
    bdf2 = integrator.INTEGRATORS["bdf2"]
    fresh = []  # per trial: whether it had no step before it (and so was backward Euler's)

    class Watched:
        name, jacobian, watches_energy = bdf2.name, bdf2.jacobian, bdf2.watches_energy
        accepted = bdf2.accepted

        def trial(self, start, h, constraints, prescribed, state, settings, timer):
            fresh.append(state.previous is None)
            return bdf2.trial(start, h, constraints, prescribed, state, settings, timer)

    monkeypatch.setitem(integrator.INTEGRATORS, "bdf2", Watched())
    sim = _swinging("bdf2")
    for _ in range(3):
        sim.step()
    assert fresh == [True, False, False]
    sim.set_settings(max_position_change=1e-3)  # the next trial moves further: halved
    (report,) = sim.step()
    assert report.rejected_step_count >= 1
    assert fresh[3:5] == [False, True]


def test_the_step_start_and_positions_kernels_are_the_formulas():
    """kernels.bdf2_prediction and bdf2_positions against BDF2's docstring read in numpy, with a
    pinned vertex, one held to a plane and one to a line."""
    from its_sim_node.physics import kernels
    from its_sim_node.physics.solver import ConstraintFilter

    rng = np.random.default_rng(7)
    n = 9
    x0, v0, xb, vb, v1 = (rng.standard_normal((n, 3)) for _ in range(5))
    masses = rng.uniform(0.5, 2.0, n)
    directions = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0.6, 0.8, 0), (0, 0, 1), (0, 0.6, 0.8)]
    S = ConstraintFilter.from_directions([2, 2, 2, 5, 7, 7], directions)
    a2, big_h = -0.3, 0.01
    out = np.empty((3, 3 * n))
    flat = [a.reshape(-1) for a in (x0, v0, xb, vb)]
    kernels.bdf2_prediction(*flat, masses, a2, big_h, out)
    shift, x_p, inertia = (o.reshape(n, 3) for o in out)
    np.testing.assert_allclose(shift, a2 * (xb - x0), rtol=1e-15)
    np.testing.assert_allclose(x_p, x0 + shift + big_h * v0, rtol=1e-14)
    np.testing.assert_allclose(inertia, a2 * masses[:, None] * (vb - v0), rtol=1e-15)
    x1 = np.empty(3 * n)
    kernels.bdf2_positions(x0.reshape(-1), out[0], v1.reshape(-1), big_h, S.index, S.projector, x1)
    expected = x0 + shift + big_h * v1 - S.removed(shift)
    np.testing.assert_allclose(x1.reshape(n, 3), expected, rtol=1e-14, atol=1e-15)
    free = np.setdiff1d(np.arange(n), S.index)
    np.testing.assert_array_equal(x1.reshape(n, 3)[free], (x0 + shift + big_h * v1)[free])


@pytest.mark.parametrize(("n", "dt", "seconds"), [(11, 1 / 30, 20.0), (21, 1 / 60, 10.0)])
def test_the_undamped_sheet_never_gains_energy_over_a_long_swing(n, dt, seconds):
    """The accuracy benchmark's tilted sheet, undamped, swinging long at large steps: BDF2's
    mechanical energy stays at or below where it started (a prediction along the velocity's
    extrapolation, tried for accuracy, more than doubled it here within 20 s)."""
    from its_sim_node.validation import stress
    from its_sim_node.validation import work_precision as wp

    sim = wp.tilted_sheet(n, integrator="bdf2", time_step=dt)
    start = stress.energy(sim)
    highest = -np.inf
    for frame in range(round(seconds / dt)):
        sim.step()
        if frame % 10 == 9:
            highest = max(highest, stress.energy(sim))
    assert highest <= start, (highest, start)
