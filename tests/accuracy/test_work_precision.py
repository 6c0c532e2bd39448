"""Run time against error, small: implicit Euler converges at first order to the Radau reference
(the full sweep is `make bench`, docs/benchmarks/accuracy.md)."""

import numpy as np
import pytest

from its_sim_node.validation import work_precision as wp

N, FRAMES = 6, 6  # a 6 x 6 sheet for 0.2 s


@pytest.fixture(scope="module")
def reference():
    return wp.reference(N, duration=FRAMES / 30, frames=FRAMES, tolerance=1e-7, cache=False)


def _error(method, knob, reference):
    positions, _, diverged = wp.simulate(N, method, knob, duration=FRAMES / 30, frames=FRAMES)
    return wp.errors(positions, reference)[1], diverged


def test_the_reference_starts_at_the_tilted_rest_shape(reference):
    start = wp.tilted_sheet(N).experiments[0].state.positions
    np.testing.assert_array_equal(reference[0], start)
    assert reference[0][N * N - 1, 2] < -0.5  # hanging down, 30 degrees off the vertical


def test_implicit_euler_is_first_order(reference):
    """Asymptotically: the slope over 1/240 .. 1/960 s is still 0.73 (docs/benchmarks)."""
    steps = [1 / 960, 1 / 1920, 1 / 3840]
    errors = [_error("implicit", dt, reference)[0] for dt in steps]
    assert errors[0] > errors[1] > errors[2]
    assert wp.slope(steps, errors) == pytest.approx(1.0, abs=0.15)


def test_a_tighter_cg_tolerance_does_not_hurt(reference):
    loose, _ = _error("implicit-cg", 1e-1, reference)
    tight, _ = _error("implicit-cg", 1e-6, reference)
    assert tight <= loose * 1.01


def test_forward_euler_on_the_undamped_sheet_reports_divergence(reference):
    _, diverged = _error("explicit", 1 / 30 / 64, reference)
    assert diverged


def test_time_to_reach_interpolates_in_log_log():
    runs = [wp.Run("m", 0, 1.0, 0, 1e-2, 0, False), wp.Run("m", 0, 10.0, 0, 1e-4, 0, False)]
    assert wp.time_to_reach(runs, 1e-3) == pytest.approx(10**0.5)
    assert wp.time_to_reach(runs, 1e-5) is None
