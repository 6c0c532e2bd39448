"""The QoS profiles of the ITS topics, shared by every node that publishes or reads them."""

from __future__ import annotations

import math

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# The event handlers of the per-frame endpoints (a state, view or histogram topic for each
# experiment): none. rclpy gives every publisher and subscription two by default, the warnings
# of an incompatible QoS or type, and the executor adds each to every wait it makes: a node with
# four experiments' topics took twice as long to take a message (benchmarks/executor.py).
# ITS's nodes take these topics' QoS from this module and so always match; a node of someone
# else's that offers or asks for an incompatible one still warns on its side.
QUIET_PUBLISHER = PublisherEventCallbacks(use_default_callbacks=False)
QUIET_SUBSCRIPTION = SubscriptionEventCallbacks(use_default_callbacks=False)


def _reliable(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


# The topology and the colliders: the last one reaches late subscribers.
LATCHED = _reliable(1, DurabilityPolicy.TRANSIENT_LOCAL)
# Interactions: latched deep enough that a recorder joining late still gets the session's.
INTERACTIONS = _reliable(1000, DurabilityPolicy.TRANSIENT_LOCAL)
# States: the last frames stay available to late subscribers that ask for transient_local
# (`its status` while paused); those that want only new frames subscribe volatile (LIVE).
# 50 deep: a reader that stalls for up to 50 frames (a recorder compressing a chunk on a busy
# machine) catches up instead of losing them; and a run as fast as possible never gets more
# than ACKNOWLEDGE_EVERY frames ahead of its reliable readers (it waits for their
# acknowledgements, up to ACKNOWLEDGE_TIMEOUT), so that it cannot overwrite frames a recorder
# has not received yet.
STATES = _reliable(50, DurabilityPolicy.TRANSIENT_LOCAL)
ACKNOWLEDGE_EVERY = STATES.depth // 2  # frames
ACKNOWLEDGE_TIMEOUT = 2.0  # [s]
# In real time the simulation does not wait for its readers, so its state topics keep frames by
# time: HISTORY_SECONDS of them (a recorder starved on a loaded machine lost 2 frames at 100
# frames/s with the 50 of STATES), within HISTORY_BYTES a topic.
HISTORY_SECONDS = 2.0  # [s] of wall time
HISTORY_BYTES = 64 * 2**20


def states(frame_rate: float | None, frame_bytes: int) -> QoSProfile:
    """The state topics' QoS for a run of `frame_rate` frames per wall-clock second (None: as
    fast as the readers take them, which STATES's depth serves) of about frame_bytes each."""
    if frame_rate is None:
        return STATES
    wanted = math.ceil(HISTORY_SECONDS * frame_rate)
    depth = max(STATES.depth, min(wanted, HISTORY_BYTES // max(frame_bytes, 1)))
    return _reliable(depth, DurabilityPolicy.TRANSIENT_LOCAL)


# New frames only: the analysis node's inputs and outputs, and the viewer's.
LIVE = _reliable(100, DurabilityPolicy.VOLATILE)
# The last few frames of a topic, those published before this reader came included: what its_sim
# keeps of the other parts' states, to restore the session from when a part comes back
# (ros/parts.py; a part lost at its first frame has published only that one, latched).
RECENT = _reliable(4, DurabilityPolicy.TRANSIENT_LOCAL)
# Between the simulation nodes of one scene: a lost command would leave the parts out of step,
# so every one is kept until acknowledged (part 0 never runs far ahead: it waits for answers).
PARTS = _reliable(1000, DurabilityPolicy.VOLATILE)
