"""The frame cache: wrap-around, the percentage mapping, the packing's accuracy and size."""

import numpy as np
import pytest

from its_analysis_node.analysis.cache import Frame, FrameCache
from its_sim_node.errors import ControlError
from layering import PARAMETERS, run_without_ros


def _frame(frame, n=50, *, rng, drag=-1):
    positions = rng.normal(size=(n, 3)).astype(np.float32)
    membrane = rng.normal(size=(n, 3)).astype(np.float32)
    bending = (0.01 * rng.normal(size=(n, 3))).astype(np.float32)
    fraction = np.full(n, 1.0 / n)
    total = membrane + bending + (2.0 * fraction)[:, None] * np.array([0, 0, -9.81])
    if drag >= 0:
        total[drag] += [0.0, 3.0, 1.0]
    return Frame(
        frame=frame,
        sim_time=frame * 0.01,
        time_step=0.01,
        requested_time_step=0.01,
        interaction_count=0,
        positions=positions,
        membrane=membrane,
        bending=bending,
        total=total.astype(np.float32),
        parameters=PARAMETERS,
        pins={3: 7},
        drag_vertex=drag,
        drag_target=(0, 1, 2),
    )


def _cache(capacity=5, n=50):
    return FrameCache(n, ["a", "b"], np.full(n, 1.0 / n), capacity=capacity)


def test_ring_overwrites_the_oldest_frame_when_full():
    rng = np.random.default_rng(0)
    cache = _cache()
    for f in range(8):
        for e in ("a", "b"):
            cache.add(e, _frame(f, rng=rng))
    assert cache.count == 5 and cache.frame_numbers() == [3, 4, 5, 6, 7]


def test_percentage_maps_onto_the_circular_buffer_at_both_ends():
    rng = np.random.default_rng(0)
    cache = _cache()
    for f in range(8):  # wrapped: the oldest is in the middle of the ring
        for e in ("a", "b"):
            cache.add(e, _frame(f, rng=rng))
    assert cache.get(cache.position_at_percent(0.0), "a").frame == 3
    assert cache.get(cache.position_at_percent(100.0), "a").frame == 7
    assert cache.get(cache.position_at_percent(50.0), "b").frame == 5
    assert cache.percent_of(0) == 0.0 and cache.percent_of(4) == 100.0
    with pytest.raises(ControlError, match="percent = 101"):
        cache.position_at_percent(101.0)


def test_a_frame_enters_only_when_every_experiment_delivered_it():
    rng = np.random.default_rng(0)
    cache = _cache()
    assert not cache.add("a", _frame(0, rng=rng))
    assert cache.count == 0
    assert not cache.add("a", _frame(1, rng=rng))  # a's next frame overtakes b's frame 0
    assert cache.add("b", _frame(0, rng=rng))
    assert cache.add("b", _frame(1, rng=rng))
    assert cache.frame_numbers() == [0, 1]
    assert not cache.add("a", _frame(2, rng=rng))  # b's frame 2 never comes
    assert not cache.add("a", _frame(3, rng=rng))
    assert cache.add("b", _frame(3, rng=rng))
    assert cache.frame_numbers() == [0, 1, 3] and not cache._pending
    assert not cache.add("a", _frame(3, rng=rng)) and not cache.add("b", _frame(3, rng=rng))
    assert cache.frame_numbers() == [0, 1, 3]  # a repeated frame is kept once
    update = _frame(3, rng=rng)
    update.interaction_count, update.pins = 1, {9: 1}  # the same frame after a pin
    cache.add("a", update)
    cache.add("b", update)
    assert cache.frame_numbers() == [0, 1, 3] and cache.get(2, "a").pins == {9: 1}


def test_unpacked_frame_reproduces_every_view():
    rng = np.random.default_rng(4)
    cache = _cache()
    original = _frame(0, rng=rng, drag=7)
    cache.add("a", original)
    cache.add("b", _frame(0, rng=rng))
    got = cache.get(0, "a")
    extent = np.ptp(original.positions, axis=0)
    assert np.all(np.abs(got.positions - original.positions) <= extent / 131070 + 1e-7)
    for name in ("membrane", "bending", "total"):
        want = getattr(original, name).astype(float)
        scale = np.abs(want).max()
        np.testing.assert_allclose(getattr(got, name), want, atol=2e-3 * scale)
    np.testing.assert_allclose(got.total[7], original.total[7], atol=2e-3)  # the dragged vertex
    assert got.pins == {3: 7} and got.drag_vertex == 7 and got.parameters == PARAMETERS


def test_forces_keep_float16_precision_far_below_a_newton_and_name_what_they_drop():
    """Each frame's forces are stored times a power of two: a sheet's bending forces of 1e-9 N
    beside a pinned corner's 1 N keep 11 bits (float16's own subnormals would keep a few),
    forces under 2^-28 of the frame's largest become zero, and infinities stay infinite."""
    n = 8
    cache = FrameCache(n, ["a"], np.full(n, 1.0 / n), capacity=2)
    membrane = np.zeros((n, 3), np.float32)
    membrane[:, 0] = [1.0, 3e-5, 1e-7, 1e-8, 3e-9, 1e-9, -2.5e-6, 0.0]  # 1e-9 is 2^-29.9 of 1
    bending = np.full((n, 3), 1e-9, np.float32)
    bending[2] = [np.inf, -np.inf, np.nan]
    frame = _frame(0, n=n, rng=np.random.default_rng(0))
    frame.membrane, frame.bending, frame.total = membrane, bending, membrane + bending
    cache.add("a", frame)
    got = cache.get(0, "a")
    kept = np.abs(membrane[:, 0]) >= 2.0**-28
    np.testing.assert_allclose(got.membrane[kept, 0], membrane[kept, 0], rtol=2.0**-11)
    assert np.all(got.membrane[~kept, 0] == 0.0) and np.all(got.membrane[:, 1:] == 0.0)
    np.testing.assert_allclose(got.bending[[0, 1, 3]], bending[[0, 1, 3]], rtol=2.0**-11)
    assert got.bending[2, 0] == np.inf and got.bending[2, 1] == -np.inf
    assert np.isnan(got.bending[2, 2])


def test_bytes_per_vertex_and_frame_are_measured():
    n, capacity = 1000, 20
    cache = FrameCache(n, ["a", "b", "c"], np.full(n, 1.0 / n), capacity=capacity)
    assert cache.nbytes / (capacity * 3 * n) == cache.bytes_per_vertex_per_frame == 18


def test_memory_bound_lowers_the_capacity():
    cache = FrameCache(10_000, ["a"], np.full(10_000, 1e-4), capacity=1300, max_bytes=10 * 2**20)
    assert cache.capacity == 10 * 2**20 // (18 * 10_000)
    assert cache.nbytes <= 10 * 2**20


def test_histograms_and_cache_import_nothing_from_ros_mcap_or_rerun():
    run_without_ros(
        "import numpy as np\n"
        "from its_analysis_node.analysis import cache, histogram\n"
        "histogram.compress(np.arange(10.0), 0.0, 9.0, 4)\n"
        "cache.FrameCache(3, ['a'], np.full(3, 1 / 3), capacity=2)\n"
    )
