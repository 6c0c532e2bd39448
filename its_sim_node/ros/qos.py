"""The QoS profiles of the ITS topics, shared by every node that publishes or reads them."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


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
# New frames only: the analysis node's inputs and outputs, and the viewer's.
LIVE = _reliable(100, DurabilityPolicy.VOLATILE)
# Between the simulation nodes of one scene: a lost command would leave the parts out of step,
# so every one is kept until acknowledged (part 0 never runs far ahead: it waits for answers).
PARTS = _reliable(1000, DurabilityPolicy.VOLATILE)
