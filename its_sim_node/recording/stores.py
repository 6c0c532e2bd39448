"""What a recording keeps of each experiment state (`its record --store`), and the packing and
unpacking of states for it.

Every reader in ITS decodes a state through `bag.Record.decode`, which unpacks packed states, so
each store opens everywhere; readers of other tools see the packed message by the definition
the recording holds (its_msgs/PackedExperimentState).
"""

from __future__ import annotations

import typing

if typing.TYPE_CHECKING:
    from its_msgs.msg import ExperimentState, PackedExperimentState

# The names and their meaning are imported by the command line, which starts without numpy and
# the messages: the functions import those.
STORES = {
    "full": "every field as published",
    "no-forces": (
        "positions and velocities as published, the force arrays left out "
        "(`its resim FILE --to FULL.mcap` computes them again)"
    ),
    "packed": (
        "every field, vertex arrays packed: positions to 1/131070 of the frame's box, "
        "velocities and forces to 2^-11 of their value"
    ),
}
STATE_TYPE = "its_msgs/msg/ExperimentState"
PACKED_TYPE = "its_msgs/msg/PackedExperimentState"
FORCE_FIELDS = ("membrane_force", "bending_force", "total_force")
HALF_FIELDS = ("velocities", *FORCE_FIELDS)  # packed as half-precision floats


def without_forces(state: ExperimentState) -> ExperimentState:
    """The state with its three force arrays emptied (in place)."""
    from ..ros.messages import floats

    for field in FORCE_FIELDS:
        setattr(state, field, floats(()))
    return state


def pack(state: ExperimentState) -> PackedExperimentState:
    """The state packed (packing.py); the state itself loses its vertex arrays to it."""
    import numpy as np

    from its_msgs.msg import PackedExperimentState

    from ..ros.messages import floats, uints
    from . import packing

    packed = PackedExperimentState()
    steps, packed.position_origin, packed.position_step = packing.pack_positions(
        np.frombuffer(state.positions, np.float32)
    )
    packed.positions = uints(steps, "H")
    for field in HALF_FIELDS:
        values = np.frombuffer(getattr(state, field), np.float32)
        if values.size:
            half, scale = packing.pack_half(values)
            setattr(packed, field, uints(half.view(np.uint16), "H"))
            setattr(packed, _scale(field), scale)
        setattr(state, field, floats(()))
    state.positions = floats(())
    packed.state = state
    return packed


def unpack(packed: PackedExperimentState) -> ExperimentState:
    """The ExperimentState a packed one was made from, to the packing's precision."""
    import numpy as np

    from ..ros.messages import floats
    from . import packing

    state = packed.state
    steps = np.frombuffer(packed.positions, np.uint16)
    state.positions = floats(
        packing.unpack_positions(steps, packed.position_origin, packed.position_step)
    )
    for field in HALF_FIELDS:
        half = np.frombuffer(getattr(packed, field), np.uint16).view(np.float16)
        if half.size:
            values = packing.unpack_half(half, getattr(packed, _scale(field)))
            setattr(state, field, floats(values))
    return state


def _scale(field: str) -> str:
    return "velocity_scale" if field == "velocities" else f"{field}_scale"
