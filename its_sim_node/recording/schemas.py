"""Recorded messages read by the definitions their recording embeds.

A recording holds the full definition of every message type it has (its `ros2msg` schema). Where
that definition lays the message out as this ITS's does (the same fields, types and order;
comments and constants aside), a message is deserialised as usual. Where it does not (a file
written by an earlier its_msgs: fewer fields, or fields in another order), the message is decoded
by the recorded definition (mcap_ros2's CDR decoder) and copied field by field, by name, into this
ITS's message: a field the recording lacks keeps its default, a field this ITS no longer has is
left out. `difference` names both, for the readers to say.
"""

from __future__ import annotations

import dataclasses
import functools

from ..errors import RecordingError
from ..ros.definitions import message_class, message_definition

SEPARATOR = "=" * 80


@dataclasses.dataclass(frozen=True)
class Difference:
    """How a recorded type's layout differs from this ITS's: its fields (dotted for those of
    nested types) that the recording lacks, and the recording's that this ITS has no more."""

    type_name: str
    absent: tuple[str, ...]
    dropped: tuple[str, ...]

    def describe(self) -> str:
        return f"{self.type_name} {self.what()}"

    def what(self) -> str:
        """What differs, in words, without the type's name."""
        said = []
        if self.absent:
            said.append(f"no field {', '.join(self.absent)} (read as this ITS's default)")
        if self.dropped:
            said.append(f"field {', '.join(self.dropped)} that this ITS has no more (left out)")
        if not said:
            said.append("the fields in another order (read by name)")
        return "; ".join(said)


def described(differences: list[Difference]) -> list[str]:
    """One line for each way the types differ, naming every type that differs so."""
    ways: dict[str, list[str]] = {}
    for changed in differences:
        ways.setdefault(changed.what(), []).append(changed.type_name.rpartition("/")[2])
    return [f"{', '.join(names)}: {what}" for what, names in ways.items()]


def layout(definition: str) -> dict[str, tuple[tuple[str, str], ...]]:
    """{type: ((field type, field name), ...)} of a ros2msg schema text, in field order; the
    first section, the type itself, under the key ""."""
    sections: dict[str, tuple[tuple[str, str], ...]] = {}
    for index, text in enumerate(definition.split(SEPARATOR)):
        lines = text.strip().splitlines()
        name = ""
        if index and lines and lines[0].startswith("MSG:"):
            name, lines = lines[0].removeprefix("MSG:").strip(), lines[1:]
        fields = []
        for line in lines:
            words = line.split("#", 1)[0].split()
            if len(words) < 2 or "=" in words[1] or (len(words) > 2 and words[2] == "="):
                continue  # a blank line, a comment or a constant: no field of the layout
            fields.append((words[0], words[1]))
        sections[name] = tuple(fields)
    return sections


@functools.lru_cache(maxsize=64)
def difference(type_name: str, definition: str) -> Difference | None:
    """None where the recorded definition lays the type out as this ITS's does, else how it
    differs (None too for a type this ITS has no definition of: its bytes are passed on as they
    are). type_name: pkg/msg/Type; definition: the recorded schema text."""
    try:
        ours = layout(message_definition(type_name))
    except (RecordingError, ValueError):
        return None
    theirs = layout(definition)
    if ours == theirs:
        return None
    absent, dropped = [], []
    for section, fields in ours.items():
        prefix = "" if not section else f"{section.rpartition('/')[2]}."
        recorded = {name for _, name in theirs.get(section, fields)}
        absent += [prefix + name for _, name in fields if name not in recorded]
        if section in theirs:
            kept = {name for _, name in fields}
            dropped += [prefix + name for _, name in theirs[section] if name not in kept]
    return Difference(type_name, tuple(absent), tuple(dropped))


@functools.lru_cache(maxsize=64)
def _decoder(type_name: str, definition: str):
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=0, name=type_name, encoding="ros2msg", data=definition.encode())
    try:
        return DecoderFactory().decoder_for("cdr", schema)
    except Exception as error:  # its vendored parser raises several kinds
        raise RecordingError(
            f"the recording's definition of {type_name} cannot be parsed "
            f"({type(error).__name__}: {error})"
        ) from None


def decode(type_name: str, definition: str, data, cls):
    """A message of this ITS's class `cls` from CDR bytes laid out by the recorded definition."""
    try:
        recorded = _decoder(type_name, definition)(bytes(data))
    except RecordingError:
        raise
    except Exception as error:
        raise RecordingError(
            f"a {type_name} message does not decode by the definition its recording holds "
            f"({type(error).__name__}): the record is damaged"
        ) from None
    message = cls()
    _fill(message, recorded)
    return message


def _fill(message, recorded) -> None:
    """Copy the recorded message's fields into `message` by name (recursively)."""
    present = set(getattr(recorded, "__slots__", ()))
    for (name, _), slot in zip(message.get_fields_and_field_types().items(), message.SLOT_TYPES):
        if name not in present:
            continue  # the recording lacks it: the default stays
        value = getattr(recorded, name)
        current = getattr(message, name)
        if hasattr(current, "get_fields_and_field_types"):  # a nested message
            _fill(current, value)
        elif hasattr(slot, "value_type") and hasattr(slot.value_type, "namespaces"):
            element = message_class("/".join([*slot.value_type.namespaces, slot.value_type.name]))
            items = []
            for item in value:
                items.append(element())
                _fill(items[-1], item)
            setattr(message, name, items)
        else:
            setattr(message, name, value)
