"""What the histograms show (HistogramPolicy) and which cached frame is viewed (Navigator),
without ROS."""

import numpy as np
import pytest

from its_analysis_node.analysis.cache import Frame, FrameCache
from its_analysis_node.analysis.navigation import Navigator
from its_analysis_node.analysis.policy import HistogramPolicy
from its_analysis_node.analysis.session import AnalysisSession
from its_sim_node.errors import ControlError
from layering import PARAMETERS


def _frame(number: int, forces: np.ndarray, step: float = 0.01) -> Frame:
    n = len(forces)
    vectors = np.zeros((n, 3), np.float32)
    vectors[:, 0] = forces
    return Frame(
        frame=number,
        sim_time=number * step,
        time_step=step,
        requested_time_step=step,
        interaction_count=0,
        positions=np.zeros((n, 3), np.float32),
        membrane=vectors,
        bending=np.zeros_like(vectors),
        total=vectors,
        parameters={**PARAMETERS, "gravity": (0.0, 0.0, 0.0)},
        pins={},
    )


def test_configure_names_every_bad_field_and_changes_nothing():
    policy = HistogramPolicy()
    before = vars(policy.choice).copy()
    with pytest.raises(ControlError) as error:
        policy.configure(
            force="spin", mode="log", scope="frame", all_experiments=False, segment_count=5000
        )
    text = str(error.value)
    assert "force 'spin' unknown" in text and "mode 'log' unknown" in text
    assert "segment_count 5000; allowed 2..1024" in text
    assert vars(policy.choice) == before


def test_a_fixed_range_stays_where_the_first_frame_put_it():
    policy = HistogramPolicy()
    policy.configure(force="total", mode="fixed", scope="frame", all_experiments=False)
    first = np.linspace(0.0, 10.0, 11)
    h = policy.histogram("a", first, first)
    assert (h.minimum, h.maximum) == (0.0, 10.0)
    later = policy.histogram("a", first * 3, first * 3)
    assert (later.minimum, later.maximum) == (0.0, 10.0)
    assert later.segment[-1] == 15  # beyond the range: the last segment


def test_a_compressed_range_follows_the_forces():
    policy = HistogramPolicy()
    values = np.concatenate([np.full(90, 1.0), np.linspace(1.0, 100.0, 10)])
    wide = policy.histogram("a", values, values)
    tight = wide
    for _ in range(5):
        tight = policy.histogram("a", values, values)
    assert tight.maximum <= wide.maximum


def test_non_finite_forces_fall_into_the_last_segment_and_leave_the_range():
    """A diverged experiment's inf and NaN forces are shown as the strongest, never crash."""
    policy = HistogramPolicy()
    policy.configure(force="total", mode="fixed", scope="frame", all_experiments=False)
    values = np.array([0.0, 1.0, 2.0, np.inf, np.nan, -np.inf])
    h = policy.histogram("a", values, values)
    assert (h.minimum, h.maximum) == (0.0, 2.0)
    assert list(h.segment[3:5]) == [15, 15] and h.segment[5] == 0
    assert h.counts.sum() == 6
    for mode in ("compressed", "equalized"):
        policy.configure(force="total", mode=mode, scope="frame", all_experiments=False)
        h = policy.histogram("a", values, values)
        assert np.isfinite(h.boundaries).all() and h.segment[3] == 15


def _cache_of(frames: int, capacity: int = 5) -> FrameCache:
    cache = FrameCache(4, ["a", "b"], np.full(4, 0.25), capacity=capacity)
    for k in range(frames):
        for name in cache.experiments:
            cache.add(name, _frame(k, np.arange(4.0) + k))
    return cache


def test_navigation_refuses_an_empty_cache_and_unknown_commands():
    navigator = Navigator(FrameCache(4, ["a"], np.full(4, 0.25), capacity=3))
    with pytest.raises(ControlError, match="the cache is empty"):
        navigator.command("first")
    with pytest.raises(ControlError, match="command 'jump' unknown"):
        Navigator(_cache_of(2)).command("jump")


def test_navigation_moves_through_the_ring_and_keeps_its_frame_while_it_fills():
    cache = _cache_of(5)
    navigator = Navigator(cache)
    assert navigator.command("first") == "viewing cached frame 0"
    assert navigator.command("previous") == "viewing cached frame 0"
    assert navigator.command("next") == "viewing cached frame 1"
    assert navigator.command("percent", 100.0) == "viewing cached frame 4"
    with pytest.raises(ControlError, match="percent = nan"):
        navigator.command("percent", float("nan"))
    navigator.command("percent", 50.0)
    shown = cache.get(navigator.viewing, "a").frame
    for name in cache.experiments:  # the full ring drops its oldest frame
        cache.add(name, _frame(5, np.arange(4.0)))
    navigator.stored()
    assert cache.get(navigator.viewing, "a").frame == shown
    assert navigator.command("live") == "following the simulation" and navigator.live


def test_playback_moves_at_the_frame_rate_and_stops_at_the_newest():
    navigator = Navigator(_cache_of(3))
    navigator.command("first")
    navigator.command("play", now=0.0)
    assert not navigator.tick(0.005)  # a frame lasts 0.01 s
    assert navigator.tick(0.011) and navigator.viewing == 1
    assert navigator.tick(0.022) and navigator.viewing == 2
    assert not navigator.tick(0.033) and not navigator.playing
    navigator.command("pause")
    assert not navigator.playing


def test_all_experiments_count_every_experiments_values_at_the_shown_frame():
    analysis = AnalysisSession(_cache_of(2))
    analysis.configure(force="total", mode="fixed", scope="frame", all_experiments=True)
    vectors = np.zeros((4, 3))
    vectors[:, 0] = np.arange(4.0) + 1
    h = analysis.histogram("a", vectors, now=0.0)
    assert h.counts.sum() == 8  # two experiments of four vertices


def test_cache_scope_counts_every_cached_frame():
    analysis = AnalysisSession(_cache_of(3))
    analysis.configure(force="membrane", mode="fixed", scope="cache", all_experiments=False)
    h = analysis.histogram("a", np.zeros((4, 3)), now=0.0)
    assert h.counts.sum() == 12  # three frames of four vertices
