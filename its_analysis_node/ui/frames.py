"""The frames a page pulls, without ROS or sockets: the newest message of each topic the bridge
hands on, numbered as they come; a late subscriber is sent a topic's newest at once, and a page
is handed the per-frame topics' only when it asks for what is newer than it has.

A page that draws slower than the simulation publishes must not be sent every frame: what it
cannot take waits in the socket and the browser, where nothing drops it, and the page shows ever
older frames (seconds behind, and growing, when the bridge pushed every view). So the page asks
once per animation frame, one request in flight; the reply holds the newest message of each
topic that changed since the page's last reply, or waits for one. What the page is shown is then
never more than the frame in flight behind the simulation, however slow the page.

A reply is binary: a little-endian uint32, the length of a JSON header `{"sequence": N,
"messages": [[topic, size], ...]}`, the header, then each message's bytes in the header's order,
each starting on an 8-byte boundary (the header is padded with spaces, a message with zeros), so
that a browser can read the CDR arrays in place.
"""

from __future__ import annotations

import json
import struct
import threading

ALIGN = 8  # [bytes] every message in a reply starts on this boundary


class FrameStore:
    """The newest message of each topic, and the sequence number of the last one put."""

    def __init__(self):
        self._changed = threading.Condition()
        self._sequence = 0
        self._messages: dict[str, tuple[int, bytes]] = {}  # topic -> (sequence, message)

    def put(self, topic: str, data: bytes) -> None:
        with self._changed:
            self._sequence += 1
            self._messages[topic] = (self._sequence, bytes(data))
            self._changed.notify_all()

    def newest(self, topic: str) -> bytes | None:
        """The topic's last message, or None before its first."""
        with self._changed:
            put = self._messages.get(topic)
        return None if put is None else put[1]

    def newer(
        self, after: int, timeout: float, *, under: str = ""
    ) -> tuple[int, list[tuple[str, bytes]]]:
        """(sequence, [(topic, message)]) of the topics starting with `under` put since `after`,
        waiting up to `timeout` seconds for any topic to be put if none has been (the list can
        then be empty). An `after` this store has not reached (the page knew a bridge that has
        restarted) asks for everything."""
        with self._changed:
            if after > self._sequence:
                after = 0
            self._changed.wait_for(lambda: self._sequence > after, timeout)
            return self._sequence, [
                (topic, data)
                for topic, (put, data) in self._messages.items()
                if put > after and topic.startswith(under)
            ]


def pack(sequence: int, messages: list[tuple[str, bytes]]) -> bytes:
    """A reply to a page: the layout in the module's docstring."""
    header = json.dumps(
        {"sequence": sequence, "messages": [[topic, len(data)] for topic, data in messages]}
    ).encode()
    header += b" " * (-(4 + len(header)) % ALIGN)
    parts = [struct.pack("<I", len(header)), header]
    for _, data in messages:
        parts += [data, bytes(-len(data) % ALIGN)]
    return b"".join(parts)


def unpack(reply: bytes) -> tuple[int, list[tuple[str, bytes]]]:
    """The sequence and messages of a reply (what the page does, for the tests and for Python
    clients)."""
    (length,) = struct.unpack_from("<I", reply)
    header = json.loads(reply[4 : 4 + length])
    offset, messages = 4 + length, []
    for topic, size in header["messages"]:
        messages.append((topic, reply[offset : offset + size]))
        offset += size + (-size % ALIGN)
    return header["sequence"], messages
