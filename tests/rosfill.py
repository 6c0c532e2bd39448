"""Fill any generated ROS message with distinct, exactly representable non-default values."""

import array
import itertools

from its_sim_node.ros import definitions

_counter = itertools.count(1)

_SEQUENCE_CODES = {
    "float": "f",
    "double": "d",
    "int8": "b",
    "uint8": "B",
    "int16": "h",
    "uint16": "H",
    "int32": "i",
    "uint32": "I",
    "int64": "q",
    "uint64": "Q",
}


def _scalar(kind):
    n = next(_counter)
    if kind in ("float", "double"):
        return n + 0.5
    if kind == "boolean":
        return True
    if kind == "string":
        return f"value-{n}"
    if kind in ("octet", "char"):
        return bytes([n % 256]) if kind == "octet" else n % 128
    return n % 100 + 1


def filled(message_class):
    """An instance of message_class with every field set to a non-default value."""
    message = message_class()
    for field, kind in message_class.get_fields_and_field_types().items():
        setattr(message, field, _value(kind))
    return message


def _value(kind):
    if kind.startswith("sequence<"):
        inner = kind[len("sequence<") : -1].split(",")[0]
        if inner in _SEQUENCE_CODES:
            return array.array(_SEQUENCE_CODES[inner], [_scalar(inner) for _ in range(3)])
        if "/" in inner:
            return [filled(definitions.message_class(inner)) for _ in range(2)]
        return [_scalar(inner) for _ in range(3)]
    if kind.endswith("]"):
        inner, size = kind[:-1].split("[")
        return [_scalar(inner) for _ in range(int(size))]
    if "/" in kind:
        return filled(definitions.message_class(kind))
    return _scalar(kind)
