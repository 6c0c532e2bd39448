"""its_msgs: every type serializes and deserializes to an equal value; the replies follow the
success/message convention; the .msg sources document every field."""

import inspect
import pathlib

import pytest
from rclpy.serialization import deserialize_message, serialize_message

import its_msgs.msg
import its_msgs.srv
from rosfill import filled

ROOT = pathlib.Path(__file__).resolve().parents[1] / "its_msgs"


def _classes(module, attribute):
    return [
        c
        for name, c in inspect.getmembers(module, inspect.isclass)
        if not name.startswith("_") and hasattr(c, attribute)
    ]


MESSAGES = _classes(its_msgs.msg, "get_fields_and_field_types")
SERVICES = _classes(its_msgs.srv, "Request")


def test_every_interface_file_is_generated():
    names = {c.__name__ for c in MESSAGES} | {c.__name__ for c in SERVICES}
    files = {p.stem for p in ROOT.glob("msg/*.msg")} | {p.stem for p in ROOT.glob("srv/*.srv")}
    assert files and files <= names


@pytest.mark.parametrize(
    "message_class",
    MESSAGES + [s.Request for s in SERVICES] + [s.Response for s in SERVICES],
    ids=lambda c: c.__qualname__ if hasattr(c, "__qualname__") else str(c),
)
def test_serialization_round_trip_is_identity(message_class):
    message = filled(message_class)
    assert message != message_class(), "the filler must change every type"
    assert deserialize_message(serialize_message(message), message_class) == message


@pytest.mark.parametrize("service", SERVICES, ids=lambda s: s.__name__)
def test_every_reply_has_success_and_message(service):
    fields = service.Response.get_fields_and_field_types()
    assert fields.get("success") == "boolean"
    assert fields.get("message") == "string"


@pytest.mark.parametrize("path", sorted(ROOT.glob("*/*.*")), ids=lambda p: p.name)
def test_every_field_has_a_comment(path):
    for line in path.read_text().splitlines():
        stripped = line.strip()
        constant = "=" in stripped.split("#")[0]
        if not stripped or stripped.startswith("#") or stripped == "---" or constant:
            continue
        assert "#" in stripped, f"{path.name}: field without a comment: {stripped!r}"
