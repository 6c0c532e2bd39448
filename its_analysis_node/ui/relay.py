"""What the interaction bridge decides, without ROS or sockets: JSON from a browser checked and
turned into ROS messages, drag targets paced to the simulation, parameters described for the
page's panel.

A browser is untrusted input: every request is checked field by field against the ROS type it
stands for, and refused with the field, the value and what is allowed; a client that floods
drag targets gets the newest one forwarded once per simulated frame, never more.
"""

from __future__ import annotations

import array
import dataclasses
import json
import math
import re
import threading

from its_sim_node.errors import ControlError
from its_sim_node.ros.definitions import message_class

_INTEGERS = {
    "octet": (0, 2**8 - 1),
    "uint8": (0, 2**8 - 1),
    "int8": (-(2**7), 2**7 - 1),
    "uint16": (0, 2**16 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint32": (0, 2**32 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint64": (0, 2**64 - 1),
    "int64": (-(2**63), 2**63 - 1),
}
_FLOATS = {"float", "double"}


def parse_json(data: bytes, what: str) -> dict:
    """A JSON object from a client, or ControlError saying why not."""
    try:
        value = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as error:
        raise ControlError(f"{what}: not JSON ({error})") from None
    if not isinstance(value, dict):
        raise ControlError(f"{what}: must be a JSON object, got {type(value).__name__}")
    return value


def from_json(cls, data: dict, *, path: str = ""):
    """An instance of the ROS message class `cls` with the fields of `data` (the others keep
    their defaults); ControlError names the first field that is unknown or of the wrong type."""
    fields = cls.get_fields_and_field_types()
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ControlError(
            f"{path}{unknown[0]}: unknown field of {cls.__name__}; fields: {', '.join(fields)}"
        )
    message = cls()
    for name, value in data.items():
        setattr(message, name, _value(fields[name], value, f"{path}{name}"))
    return message


def _value(kind: str, value, where: str):
    if kind == "boolean":
        if not isinstance(value, bool):
            raise ControlError(f"{where} = {value!r}; must be true or false")
        return value
    if kind in _INTEGERS:
        low, high = _INTEGERS[kind]
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ControlError(f"{where} = {value!r}; must be an integer in {low}..{high}")
        return value
    if kind in _FLOATS:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ControlError(f"{where} = {value!r}; must be a number")
        return float(value)
    if kind == "string" or kind.startswith("string<"):
        if not isinstance(value, str):
            raise ControlError(f"{where} = {value!r}; must be a string")
        return value
    if kind.startswith("sequence<") or kind.endswith("]"):
        inner = kind[len("sequence<") : -1].split(",")[0] if kind.startswith("sequence<") else kind
        inner = inner.split("[")[0]
        if not isinstance(value, list):
            raise ControlError(f"{where} = {value!r}; must be a list")
        return [_value(inner, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if "/" in kind:
        if not isinstance(value, dict):
            raise ControlError(f"{where} = {value!r}; must be an object")
        return from_json(message_class(kind), value, path=f"{where}.")
    raise ControlError(f"{where}: field type {kind} is not supported from JSON")


def to_json(message) -> dict:
    """A ROS message as a JSON-ready dict (arrays as lists)."""
    out = {}
    for name in message.get_fields_and_field_types():
        out[name] = _plain(getattr(message, name))
    return out


def _plain(value):
    if hasattr(value, "get_fields_and_field_types"):
        return to_json(value)
    if isinstance(value, (list, tuple, array.array)) or hasattr(value, "tolist"):
        return [_plain(v) for v in (value.tolist() if hasattr(value, "tolist") else value)]
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no inf or NaN
    return value


@dataclasses.dataclass(frozen=True)
class Target:
    """A drag target from a browser: the point [m] in the named experiment's frame."""

    experiment: str
    point: tuple[float, float, float]


def target_from_json(data: dict) -> Target:
    """A geometry_msgs/PointStamped given as JSON ({header: {frame_id}, point: {x, y, z}}),
    checked: finite coordinates and an experiment name."""
    header = data.get("header", {})
    point = data.get("point")
    if not isinstance(header, dict) or not isinstance(point, dict):
        raise ControlError("drag target: needs {header: {frame_id: EXPERIMENT}, point: {x, y, z}}")
    name = header.get("frame_id", "")
    if not isinstance(name, str) or not name:
        raise ControlError("drag target: header.frame_id must name the experiment")
    coordinates = []
    for axis in "xyz":
        c = point.get(axis)
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
            raise ControlError(f"drag target: point.{axis} = {c!r}; must be a finite number [m]")
        coordinates.append(float(c))
    return Target(name, tuple(coordinates))


class TargetRelay:
    """Drag targets paced to the simulation: the newest target offered is forwarded at once if
    nothing was forwarded since the simulation's last frame, else when its next frame arrives.
    Older targets offered in between are dropped (the newest is what the pointer means)."""

    def __init__(self, forward):
        self._forward = forward  # forward(Target) publishes it to the simulation
        self._lock = threading.Lock()
        self._pending: Target | None = None
        self._experiment = None  # whose frames pace the targets: the one they are given in
        self._sent_since_frame = False
        self.offered = 0
        self.forwarded = 0

    def offer(self, target: Target) -> None:
        with self._lock:
            self.offered += 1
            self._pending, self._experiment = target, target.experiment
            send = not self._sent_since_frame
            if send:
                target, self._pending, self._sent_since_frame = self._pending, None, True
        if send:
            self._send(target)

    def frame(self, experiment: str) -> None:
        """The simulation published a frame of `experiment`."""
        with self._lock:
            if experiment != self._experiment:
                return
            target, self._pending = self._pending, None
            self._sent_since_frame = target is not None
        if target is not None:
            self._send(target)

    def _send(self, target: Target) -> None:
        self.forwarded += 1
        self._forward(target)


_UNIT = re.compile(r"\[([^\]]+)\](?:;|$)")
_CHOICES = "one of: "


def describe_parameter(name: str, value, descriptor, kind: str) -> dict:
    """One parameter as the page's panel shows it: value, type (bool, int, float, string,
    vector), unit, range, choices, read-only and the help text, from its ROS descriptor (whose
    description the simulation writes as `help [unit]; allowed: ...`)."""
    text = descriptor.description
    unit = _UNIT.search(text)
    minimum = maximum = None
    if descriptor.floating_point_range:
        r = descriptor.floating_point_range[0]
        minimum, maximum = r.from_value, r.to_value
    elif descriptor.integer_range:
        r = descriptor.integer_range[0]
        minimum, maximum = r.from_value, r.to_value
    big = 1e300
    constraints = descriptor.additional_constraints
    return {
        "name": name,
        "value": _plain(value),
        "type": kind,
        "unit": unit.group(1) if unit else "",
        "minimum": minimum if minimum is not None and abs(minimum) < big else None,
        "maximum": maximum if maximum is not None and abs(maximum) < big else None,
        "choices": constraints[len(_CHOICES) :].split(", ")
        if constraints.startswith(_CHOICES)
        else [],
        "read_only": bool(descriptor.read_only),
        "description": text,
    }
