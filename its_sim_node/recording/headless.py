"""A headless run (scene/headless.py) written as the recording `its record` makes of the same
run under ROS: the scene attached, the latched topology and colliders, the (empty) interactions
and every experiment's state each frame with its forces, on the topics, types and QoS the
simulation node offers. `its info`, `its resim`, `its export` and the Recording API read it as
they read a recorded session.

The log and publish times are the simulated time after `start` (wall-clock ns), as if every
frame had been published in real time.
"""

from __future__ import annotations

import pathlib
import time

from rclpy.serialization import serialize_message

from ..ros import messages, topics
from . import stores
from .bag import BagWriter, qos_dict

LATCHED = [qos_dict(durability="transient_local", history="keep_last", depth=1)]
INTERACTIONS = [qos_dict(durability="transient_local", history="keep_last", depth=1000)]
STATES = [qos_dict(durability="transient_local", history="keep_last", depth=50)]


class RunRecorder:
    """Write a headless run's frames into `path` (call `frame(session)` with each, then
    `close`). scene: the scene file's bytes (attached as scene.yaml); scene_path: its name;
    store: what each state keeps (stores.STORES)."""

    def __init__(self, path, *, scene: bytes, scene_path: str, store: str = "full", start=None):
        if store not in stores.STORES:
            raise ValueError(f"store {store!r}: one of {', '.join(stores.STORES)}")
        self.path = pathlib.Path(path)
        self.store = store
        self.start = time.time_ns() if start is None else int(start)
        self.session_id = messages.session_id()
        self._writer = BagWriter(self.path, flush_interval=float("inf"))
        self._writer.attach("scene.yaml", scene, media_type="application/yaml")
        self._writer.metadata("its", {"scene_path": scene_path, "store": store})
        self._scene_written = False

    def _write(self, topic: str, type_name: str, profiles, message, when: float) -> None:
        channel = self._writer.channel(topic, type_name, profiles)
        stamp = self.start + round(when * 1e9)
        self._writer.write(channel, serialize_message(message), log_time=stamp, publish_time=stamp)

    def frame(self, session) -> None:
        sim = session.sim
        if not self._scene_written:
            self._scene_written = True
            topology = messages.session_topology(session, self.session_id)
            self._write(topics.TOPOLOGY, "its_msgs/msg/MeshTopology", LATCHED, topology, 0.0)
            colliders = messages.colliders_message(sim.colliders, session.time, self.session_id)
            self._write(topics.COLLIDERS, "its_msgs/msg/ColliderArray", LATCHED, colliders, 0.0)
            self._writer.channel(topics.INTERACTIONS, "its_msgs/msg/Interaction", INTERACTIONS)
        every = list(range(len(sim.experiments)))
        forces = sim.forces_of(every) if self.store != "no-forces" else [None] * len(every)
        for index, experiment in enumerate(sim.experiments):
            state = messages.session_state(session, index, forces[index], self.session_id)
            kind = stores.STATE_TYPE
            if self.store == "packed":
                state, kind = stores.pack(state), stores.PACKED_TYPE
            self._write(topics.state(experiment.name), kind, STATES, state, session.time)

    def close(self) -> None:
        self._writer.close()
