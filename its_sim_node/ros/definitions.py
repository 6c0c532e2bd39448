"""ROS 2 message definitions as recorders and bridges hand them on: the concatenated `ros2msg`
schema text rosbag2 writes (and Foxglove reads), and the RIHS01 type hash, both read from the
installed interface packages. No rclpy needed."""

from __future__ import annotations

import importlib
import json
import os
import pathlib
import re
import sys

from ..errors import RecordingError

PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}


def share_directories() -> list[pathlib.Path]:
    """Where interface packages are installed: AMENT_PREFIX_PATH, then this interpreter's
    prefix (the PyPI ROS wheels install there and leave AMENT_PREFIX_PATH unset)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix]
    return [pathlib.Path(p) / "share" for p in prefixes]


def _interface_file(package: str, name: str, suffix: str) -> pathlib.Path:
    for share in share_directories():
        path = share / package / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise RecordingError(
        f"message {package}/msg/{name}: {name}{suffix} not found under "
        f"{', '.join(str(s) for s in share_directories())}"
    )


def split_type(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise RecordingError(f"type {type_name!r} is not of the form pkg/msg/Type")


def message_class(type_name: str):
    """The Python class of message type "pkg/msg/Type" (or a field's "pkg/Type") from its
    installed package; ImportError or AttributeError where it has none."""
    package, name = split_type(type_name)
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _dependencies(package: str, text: str) -> list[str]:
    """The non-primitive types a .msg text uses, as pkg/Type, sorted."""
    found = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        token = re.split(r"[\[<]", line.split()[0])[0]  # float32[3], string<=8 -> base type
        if token in PRIMITIVES:  # constants are always primitive
            continue
        if token == "Header":
            token = "std_msgs/Header"
        found.add(token if "/" in token else f"{package}/{token}")
    return sorted(found)


def message_definition(type_name: str) -> str:
    """The rosbag2 `ros2msg` schema text: the type's .msg text, then every type it depends on
    once, depth first, dependencies in sorted order, each after a line of 80 '=' and
    `MSG: pkg/Type`."""
    package, name = split_type(type_name)
    seen: set[str] = set()

    def expand(pkg: str, text: str) -> str:
        result = text
        for dependency in _dependencies(pkg, text):
            if dependency in seen:
                continue
            seen.add(dependency)
            dep_pkg, dep_name = split_type(dependency)
            dep_text = _interface_file(dep_pkg, dep_name, ".msg").read_text()
            result += "\n" + "=" * 80 + "\nMSG: " + dependency + "\n" + expand(dep_pkg, dep_text)
        return result

    return expand(package, _interface_file(package, name, ".msg").read_text())


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash from the installed package's <Type>.json."""
    package, name = split_type(type_name)
    data = json.loads(_interface_file(package, name, ".json").read_text())
    full = f"{package}/msg/{name}"
    for entry in data["type_hashes"]:
        if entry["type_name"] == full:
            return entry["hash_string"]
    raise RecordingError(f"no type hash for {full} in its .json")
