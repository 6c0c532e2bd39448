"""The analysis node's use of recordings (thesis 7: buffering to disk): fill the cache from a
file, and give cache-scope histograms every recorded frame, not only those the ring holds."""

from __future__ import annotations

import functools

import numpy as np
from its_msgs.msg import ExperimentState, MeshTopology
from its_sim_node.recording import bag
from its_sim_node.ros import messages, topics

from .conversions import frame_input


def _states(path):
    # fill_cache checks the file whole before anything else reads it
    for record in bag.read_records(path, checked=True):
        if topics.is_state(record.topic):
            yield record.decode(ExperimentState)


def fill_cache(node, path) -> int:
    """Load the recording's topology and frames into the node's cache; the newest frames stay
    when the file holds more than the ring. Returns the frames stored."""
    bag.check(path)  # once: every CRC; the reads below then only decode
    if bag.store_of(path, checked=True) == "no-forces":
        node.get_logger().warn(
            f"{path} was recorded with --store no-forces: its frames have no forces to colour "
            f"or count in histograms; `its resim {path} --to FULL.mcap` writes it again with them"
        )
    topology = None
    for record in bag.read_records(path, checked=True):
        if record.topic == topics.TOPOLOGY:
            topology = record.decode(MeshTopology)
            break
    if topology is None:
        raise bag.RecordingError(f"{path} holds no /its/topology; not an ITS recording")
    node.on_topology(topology)
    analysis = node.analysis
    stored = 0
    for state in _states(path):
        if node.belongs(state):  # the topology's session and scene
            stored += analysis.add(state.experiment, frame_input(state))
    return stored


@functools.lru_cache(maxsize=8)
def recorded_magnitudes(path, kind: str, names: tuple | None = None) -> np.ndarray:
    """|force kind| of every recorded frame of the experiments (all when None) [N]."""
    wanted = None if names is None else set(names)
    chunks, seen = [], set()
    for state in _states(path):
        key = (state.experiment, state.interaction_count, state.frame)
        if (wanted is not None and state.experiment not in wanted) or key in seen:
            continue
        seen.add(key)
        field = getattr(state, messages.force_field(kind))
        if len(field):
            chunks.append(np.linalg.norm(np.frombuffer(field, np.float32).reshape(-1, 3), axis=1))
    return np.concatenate(chunks) if chunks else np.zeros(0)
