"""The names of the ITS topics and services, written once for every node, client and test."""

from __future__ import annotations

PREFIX = "/its"
TOPOLOGY = "/its/topology"
COLLIDERS = "/its/colliders"
INTERACTIONS = "/its/interactions"
DRAG_TARGET = "/its/drag_target"
READY = "/its/ready"  # no message is sent: a subscription says "my inputs are connected"
EXPERIMENTS = "/its/experiments/"


def state(experiment: str) -> str:
    """What the simulation publishes every frame."""
    return f"{EXPERIMENTS}{experiment}/state"


def view(experiment: str) -> str:
    """The frame the analysis node shows (live or from its cache)."""
    return f"{EXPERIMENTS}{experiment}/view"


def histogram(experiment: str) -> str:
    return f"{EXPERIMENTS}{experiment}/histogram"


def is_state(topic: str) -> bool:
    """/its/experiments/<name>/state (not the histograms or views beside it)."""
    return topic.startswith(EXPERIMENTS) and topic.endswith("/state")


def experiment_of(topic: str) -> str:
    """The experiment name in /its/experiments/<name>/..."""
    return topic[len(EXPERIMENTS) :].split("/", 1)[0]


# Services of the simulation node
TRIGGERS = ("play", "pause", "step", "reset")  # std_srvs/Trigger, each /its/<name>
PIN = "/its/pin"
DRAG = "/its/drag"
LOAD_SCENE = "/its/load_scene"
RESTORE_FRAME = "/its/restore_frame"
# ... of the analysis node
HISTOGRAM_SET = "/its/histogram/set"
CACHE_NAVIGATE = "/its/cache/navigate"


def trigger(name: str) -> str:
    """/its/play, /its/pause, /its/step, /its/reset."""
    return f"{PREFIX}/{name}"


# Between the simulation nodes of a scene whose experiments several step (ros/parts.py)
PARTS = "/its/parts/"
PART_COMMAND = "/its/parts/command"
PART_REPORT = "/its/parts/report"
