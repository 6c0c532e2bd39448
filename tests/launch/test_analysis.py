"""The analysis node as a process: it colours a live run and navigates its cache."""

import sys

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from its_msgs.msg import ExperimentState, ForceHistogram
from its_msgs.srv import NavigateCache, SetHistogram

from waiting import until

from .conftest import NodeProcess

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope="module")
def analysis(sim, tmp_path_factory):
    node = NodeProcess(
        [sys.executable, "-m", "its_analysis_node", "--cache-frames", "40"],
        tmp_path_factory.mktemp("logs") / "analysis.log",
    )
    _, client = sim
    until(
        lambda: "its_analysis" in client.node.get_node_names() or not node.alive(),
        "the analysis node in the graph",
        client=client,
    )
    assert node.alive(), node.output()
    yield node
    assert node.stop() == 0, node.output()


def _listen(client, topic, cls, count, timeout=15.0):
    got = []
    sub = client.node.create_subscription(cls, topic, got.append, QOS)
    try:
        assert client.spin_until(lambda: len(got) >= count, timeout), f"{topic}: {len(got)}"
    finally:
        client.node.destroy_subscription(sub)
    return got


def test_analysis_colours_every_vertex_of_a_live_run(probe, analysis):
    from its_msgs.srv import PinVertex

    probe.call(Trigger, "/its/pause")  # pinned from the start, the sheet hangs from the corner
    probe.call(Trigger, "/its/reset")
    probe.call(PinVertex, "/its/pin", PinVertex.Request(vertex=0, dof_mask=7, pin=True))
    probe.call(Trigger, "/its/play")
    histograms = _listen(probe, "/its/experiments/shells/histogram", ForceHistogram, 5)
    h = histograms[-1]
    assert len(h.vertex_segments) == 36 and sum(h.counts) == 36
    assert len(h.boundaries) == len(h.counts) + 1 == 17
    assert max(h.vertex_segments) < len(h.counts)
    assert (h.force, h.mode, h.scope) == (
        ForceHistogram.FORCE_TOTAL,
        ForceHistogram.MODE_COMPRESSED,
        ForceHistogram.SCOPE_FRAME,
    )
    reply = probe.call(
        SetHistogram,
        "/its/histogram/set",
        SetHistogram.Request(
            force=ForceHistogram.FORCE_MEMBRANE,
            mode=ForceHistogram.MODE_EQUALIZED,
            scope=ForceHistogram.SCOPE_FRAME,
            segment_count=6,
        ),
    )
    assert "membrane force, equalized" in reply.message
    later = _listen(probe, "/its/experiments/springs/histogram", ForceHistogram, 3)[-1]
    assert later.mode == ForceHistogram.MODE_EQUALIZED and len(later.counts) == 6
    # equalized: every colour in use, none dominating (ties of the symmetric sheet's equal
    # forces keep it from being exactly even)
    assert min(later.counts) >= 3 and max(later.counts) <= 9
    bad = probe.call(
        SetHistogram,
        "/its/histogram/set",
        SetHistogram.Request(force=9, mode=1, scope=0),
        check=False,
    )
    assert not bad.success and "force 9 unknown" in bad.message
    probe.call(
        SetHistogram,
        "/its/histogram/set",
        SetHistogram.Request(
            force=ForceHistogram.FORCE_TOTAL,
            mode=ForceHistogram.MODE_COMPRESSED,
            scope=ForceHistogram.SCOPE_CACHE,
            segment_count=16,
            reset_range=True,
        ),
    )
    cached = _listen(probe, "/its/experiments/springs/histogram", ForceHistogram, 3)[-1]
    assert cached.scope == ForceHistogram.SCOPE_CACHE and sum(cached.counts) > 36


def test_cache_navigation_shows_past_frames_as_live_ones(probe, analysis):
    views = []
    sub = probe.node.create_subscription(
        ExperimentState, "/its/experiments/springs/view", views.append, QOS
    )
    assert probe.spin_until(lambda: len(views) >= 45), "the ring full"
    probe.call(Trigger, "/its/pause")
    paused = probe.latest_states(["springs"])["springs"].frame
    # the analysis node has cached every frame up to the paused one once it shows that one
    until(lambda: any(v.frame == paused for v in views), f"a view of frame {paused}", client=probe)
    probe.node.destroy_subscription(sub)
    first = probe.call(
        NavigateCache,
        "/its/cache/navigate",
        NavigateCache.Request(command=NavigateCache.Request.FIRST),
    )
    assert first.frame_count == 40 and first.percent == 0.0 and not first.live
    last = probe.call(
        NavigateCache,
        "/its/cache/navigate",
        NavigateCache.Request(command=NavigateCache.Request.PERCENT, percent=100.0),
    )
    assert last.frame == first.frame + 39 and last.percent == 100.0
    views = []
    sub = probe.node.create_subscription(
        ExperimentState, "/its/experiments/shells/view", views.append, QOS
    )
    assert probe.spin_until(lambda: sub.get_publisher_count() > 0)
    back = probe.call(
        NavigateCache,
        "/its/cache/navigate",
        NavigateCache.Request(command=NavigateCache.Request.PREVIOUS),
    )
    assert back.frame == last.frame - 1
    assert probe.spin_until(lambda: any(v.frame == back.frame for v in views))
    shown = next(v for v in views if v.frame == back.frame)
    assert len(shown.positions) == 3 * 36
    # a view carries the force of the histograms' kind, and no velocities
    forces = [shown.membrane_force, shown.bending_force, shown.total_force]
    assert sorted(len(f) for f in forces) == [0, 0, 3 * 36] and len(shown.velocities) == 0
    assert np.isfinite(np.frombuffer(shown.positions, np.float32)).all()
    probe.node.destroy_subscription(sub)
    out_of_range = probe.call(
        NavigateCache,
        "/its/cache/navigate",
        NavigateCache.Request(command=NavigateCache.Request.PERCENT, percent=150.0),
        check=False,
    )
    assert not out_of_range.success and "within 0..100" in out_of_range.message
    live = probe.call(
        NavigateCache,
        "/its/cache/navigate",
        NavigateCache.Request(command=NavigateCache.Request.LIVE),
    )
    assert live.live
