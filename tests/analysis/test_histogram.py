"""Histograms on hand-made distributions: counts, ends, compression, its weakness, its
oscillation stop, equalization."""

import numpy as np
import pytest

from its_analysis_node.analysis import histogram as H
import oracles


def test_fixed_counts_and_the_ends_catch_values_beyond_the_range():
    values = np.array([-5.0, 0.0, 0.5, 1.0, 1.5, 2.5, 3.99, 4.0, 100.0])
    h = H.fixed(values, 0.0, 4.0, 4)
    np.testing.assert_array_equal(h.boundaries, [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(h.counts, [3, 2, 1, 3])  # -5, 0, .5 | 1, 1.5 | 2.5 | 3.99, 4, 100
    np.testing.assert_array_equal(h.segment, [0, 0, 0, 1, 1, 2, 3, 3, 3])
    assert h.counts.sum() == len(values)


def test_compression_spreads_a_skewed_distribution():
    rng = np.random.default_rng(1)
    values = rng.exponential(1.0, 5000)
    start = H.fixed(values, 0.0, values.max(), 16)
    result = H.compress(values, 0.0, values.max(), 16)
    after = H.fixed(values, result.minimum, result.maximum, 16)
    assert result.maximum < 0.5 * values.max()  # the sparse tail was cut away
    assert np.count_nonzero(after.counts > 0.2 * len(values) / 16) > np.count_nonzero(
        start.counts > 0.2 * len(values) / 16
    )
    assert np.diff(after.boundaries) == pytest.approx(np.diff(after.boundaries)[0])  # equal widths


def test_compression_leaves_two_clusters_with_an_empty_middle_uneven():
    """4.3.1's named weakness: the clusters end up in the end segments, the middle empty."""
    rng = np.random.default_rng(2)
    values = np.concatenate([rng.normal(1.0, 0.01, 500), rng.normal(9.0, 0.01, 500)])
    result = H.compress(values, 0.0, 20.0, 10)
    counts = H.fixed(values, result.minimum, result.maximum, 10).counts
    assert counts[0] + counts[-1] == 1000 and counts[1:-1].sum() == 0
    equalized = H.equalized(values, 10).counts
    # equalization evens it out: floor(10 n_k / N) puts 99 ranks in the first level, 101 last
    np.testing.assert_array_equal(equalized, [99] + [100] * 8 + [101])


def test_expansion_follows_values_beyond_the_range():
    values = np.linspace(0.0, 10.0, 1000)
    result = H.compress(values, 4.0, 6.0, 10)  # most values pile up in the end segments
    assert result.minimum < 4.0 and result.maximum > 6.0


@pytest.mark.parametrize(
    "values, start, segments, window, passes",
    [
        (np.random.default_rng(0).exponential(1.0, 2000), (0.0, 100.0), 16, 50, 10_000),
        (np.random.default_rng(1).exponential(1.0, 5000), (0.0, 9.0), 16, 50, 500),
        (np.linspace(0.0, 10.0, 1000), (4.0, 6.0), 10, 50, 500),  # expansion at both ends
        (np.concatenate([np.full(500, 1.0), np.full(500, 9.0)]), (0.0, 20.0), 10, 50, 500),
        (np.random.default_rng(3).normal(5.0, 1.0, 10201), (0.0, 12.0), 20, 50, 50),
        (np.random.default_rng(4).exponential(1.0, 300), (0.0, 50.0), 16, 7, 400),  # a short ring
        (np.array([2.0]), (0.0, 1.0), 4, 50, 500),  # one value, beyond the range
        (np.random.default_rng(5).uniform(0.0, 1.0, 100), (0.0, 1.0), 1, 50, 100),  # one segment
    ],
)
def test_compiled_compression_takes_the_plain_twins_passes(values, start, segments, window, passes):
    """The compiled passes end where the thesis's algorithm written afresh (tests/oracles.py)
    does: on the same pass, for the same reason, at the same boundaries but for the rounding
    of two ways of summing a segment's values (prefix sums here, numpy's mean there)."""
    got = H.compress(values, *start, segments, window=window, max_iterations=passes)
    low, high, iterations, oscillation = oracles.compress(
        values, *start, segments, window=window, max_iterations=passes
    )
    assert (got.iterations, got.stopped_by_oscillation) == (iterations, oscillation)
    assert got.minimum == pytest.approx(low, rel=1e-12, abs=1e-12 * abs(high - low))
    assert got.maximum == pytest.approx(high, rel=1e-12, abs=1e-12 * abs(high - low))


def test_oscillation_stops_the_compression():
    """On an exponential distribution the upper boundary ends up stepping back and forth
    around the tail; the 50-adjustment window detects it long before the iteration limit."""
    values = np.random.default_rng(0).exponential(1.0, 2000)
    result = H.compress(values, 0.0, 100.0, 16, max_iterations=10_000)
    assert result.stopped_by_oscillation
    assert 50 <= result.iterations < 300
    window = H.compress(values, 0.0, 100.0, 16, window=10_001, max_iterations=2_000)
    assert not window.stopped_by_oscillation and window.iterations == 2_000  # it would go on


def test_equalization_is_the_discrete_cumulative_mapping_of_fig_6():
    values = np.array([5.0, 1.0, 3.0, 2.0, 4.0, 4.0, 0.0, 9.0])
    h = H.equalized(values, 4)
    n = len(values)
    ranks = np.array([np.count_nonzero(values <= v) for v in values])  # n_k
    np.testing.assert_array_equal(h.segment, np.minimum(4 * ranks // n, 3))
    assert h.counts.sum() == n
    assert np.all(np.diff(h.boundaries) >= 0)


def test_hue_ramp_runs_from_blue_to_red():
    colors = H.segment_colors(16)
    np.testing.assert_array_equal(colors[0], [0, 0, 255])
    np.testing.assert_array_equal(colors[-1], [255, 0, 0])
    assert len({tuple(c) for c in colors}) == 16
