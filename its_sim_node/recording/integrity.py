"""Reading an MCAP file record by record with every checksum checked, and past damage.

The `mcap` library's stream reader stops at the first bad byte and checks no CRC unless asked;
a recording cut short by a crash or damaged on disk must instead say what is wrong and where,
and `its recover` must keep every intact chunk on both sides of a damaged one. `walk` reads
the file's top-level records itself (opcode, length, body), so that one bad record costs only
that record: a chunk whose CRC, compression or contents do not check out is reported with its
offset and log time span and skipped by its length; a length that runs past the end of the
file either ends the file (the crash case: an unfinished tail) or, when a valid chunk or the
closing summary follows, is skipped up to it.

Checked: each chunk's CRC of its uncompressed records, each attachment's CRC, the data
section's CRC (everything from the file's start to the DataEnd record: schemas, channels,
message indexes; ITS writes it, files from other writers may hold 0, meaning none) and the
summary's CRC in the footer. The result is a `Scan`: the records in file order (a chunk's
contents in its place), the damage found, and whether the file ends as a whole MCAP file.
"""

from __future__ import annotations

import dataclasses
import io
import struct
import zlib

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Message, Metadata, Schema

MAGIC = b"\x89MCAP0\r\n"
PREFIX = 9  # a record's opcode (1 byte) and length (8 bytes)
FOOTER_LENGTH = 20  # summary start (8), summary offset start (8), summary CRC (4)
COMPRESSIONS = ("", "zstd", "lz4")
# what a damaged body raises while it is parsed
PARSE_ERRORS = (
    McapError,
    EOFError,
    ValueError,  # also UnicodeDecodeError
    KeyError,
    IndexError,
    struct.error,
    zstandard.ZstdError,
)
_READERS = {  # read(stream, the body's length)
    Opcode.SCHEMA: lambda stream, _: Schema.read(stream),
    Opcode.CHANNEL: lambda stream, _: Channel.read(stream),
    Opcode.ATTACHMENT: lambda stream, _: Attachment.read(stream),
    Opcode.METADATA: lambda stream, _: Metadata.read(stream),
}


@dataclasses.dataclass(frozen=True)
class Damage:
    """One damaged stretch: its byte offset in the file and what is wrong with it (and what
    it held, when that is known: a chunk's log time span)."""

    offset: int
    what: str

    def __str__(self) -> str:
        return f"at byte {self.offset}: {self.what}"


@dataclasses.dataclass
class Scan:
    """What reading found, filled in as the records are read: damage: what did not check out;
    complete: the footer and the closing magic were reached (False: the file ends early, as a
    killed recorder leaves it); end: where reading stopped; chunks: chunks read intact."""

    damage: list[Damage] = dataclasses.field(default_factory=list)
    complete: bool = False
    end: int = len(MAGIC)
    chunks: int = 0
    first_time: int | None = None  # [ns] the log time of the first intact chunk's messages

    def span(self, start: int, end: int) -> str:
        """A chunk's log times in words, from the recording's first message when known."""
        if self.first_time is None:
            return f"log times {start}..{end} ns"
        return f"{(start - self.first_time) / 1e9:.3f}..{(end - self.first_time) / 1e9:.3f} s in"

    @property
    def intact(self) -> bool:
        return self.complete and not self.damage


def walk(data, scan: Scan):
    """Yield every Schema, Channel, Message, Attachment and Metadata record of an MCAP file's
    bytes in file order (a chunk's contents in its place), noting in `scan` the damage found
    (see the module's text). `data` starts with the MCAP magic (the caller says otherwise in
    its own words)."""
    data = memoryview(data)
    size = len(data)
    position = len(MAGIC)
    in_summary = False
    while True:
        if size - position < PREFIX:
            break  # an unfinished tail (or nothing at all) after the last whole record
        opcode = data[position]
        (length,) = struct.unpack_from("<Q", data, position + 1)
        body_start = position + PREFIX
        end = body_start + length
        if end > size:
            resumed = _resync(data, position + 1)
            if resumed is None:
                break  # the tail a crash leaves: the records before it are whole
            scan.damage.append(
                Damage(position, f"a record (opcode {opcode:#04x}) whose length runs past the end")
            )
            position, in_summary = resumed, False
            continue
        body = data[body_start:end]
        if opcode == Opcode.FOOTER:
            _footer(data, position, body, scan)
            scan.end = end
            break
        if opcode == Opcode.DATA_END:
            in_summary = True
            _data_end(data, position, body, scan)
        elif in_summary:
            pass  # the summary repeats the schemas and channels and indexes the chunks
        elif opcode == Opcode.CHUNK:
            yield from _chunk(position, body, scan)
        elif opcode == Opcode.MESSAGE:
            yield from _record(position, body, scan, Message.read, "message")
        elif opcode in _READERS:
            if opcode == Opcode.ATTACHMENT and not _attachment_crc_ok(body):
                scan.damage.append(Damage(position, "an attachment whose CRC does not match"))
            else:
                kind = Opcode(opcode).name.lower()
                yield from _record(position, body, scan, _READERS[opcode], kind)
        position = end
        scan.end = position


def _record(position, body, scan: Scan, read, kind: str) -> list:
    try:
        return [read(ReadDataStream(io.BytesIO(body)), len(body))]
    except PARSE_ERRORS as error:
        scan.damage.append(Damage(position, f"a {kind} record that cannot be read ({error})"))
        return []


def _chunk(position: int, body, scan: Scan) -> list:
    header = _chunk_header(body)
    if header is None:
        scan.damage.append(Damage(position, "a chunk whose header cannot be read"))
        return []
    try:
        records = _chunk_records(body, header)
    except PARSE_ERRORS as error:
        span = scan.span(header[0], header[1])
        scan.damage.append(Damage(position, f"the chunk of messages {span}: {error}"))
        return []
    scan.chunks += 1
    if scan.first_time is None and any(isinstance(r, Message) for r in records):
        scan.first_time = header[0]
    return records


def _chunk_header(body):
    """(start, end, uncompressed size, CRC, compression, offset of the compressed records,
    their length), or None when the header itself does not parse."""
    if len(body) < 8 * 3 + 4 + 4:
        return None
    start, end, size, crc, name_length = struct.unpack_from("<QQQII", body, 0)
    at = 8 * 3 + 4 + 4
    if name_length > 8 or at + name_length + 8 > len(body):
        return None
    compression = bytes(body[at : at + name_length]).decode("ascii", "replace")
    if compression not in COMPRESSIONS:
        return None
    at += name_length
    (records_length,) = struct.unpack_from("<Q", body, at)
    at += 8
    if at + records_length > len(body):
        return None
    return start, end, size, crc, compression, at, records_length


def _chunk_records(body, header) -> list:
    _, _, size, crc, compression, at, length = header
    raw = bytes(body[at : at + length])
    if compression == "zstd":
        data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
    elif compression == "lz4":
        try:
            data = lz4.frame.decompress(raw)
        except RuntimeError as error:  # what lz4.frame raises for a damaged frame
            raise McapError(f"its LZ4 data is damaged ({error})") from None
    else:
        data = raw
    if len(data) != size:
        raise McapError(f"{len(data)} bytes decompressed where the chunk says {size}")
    if crc and zlib.crc32(data) != crc:
        raise McapError("its CRC does not match (the chunk's bytes are damaged)")
    records, position = [], 0
    stream = memoryview(data)
    while position < size:
        if size - position < PREFIX:
            raise McapError("a record cut off at the chunk's end")
        opcode = stream[position]
        (record_length,) = struct.unpack_from("<Q", stream, position + 1)
        start, stop = position + PREFIX, position + PREFIX + record_length
        if stop > size:
            raise McapError("a record longer than its chunk")
        inner = ReadDataStream(io.BytesIO(stream[start:stop]))
        if opcode == Opcode.MESSAGE:
            records.append(Message.read(inner, record_length))
        elif opcode == Opcode.SCHEMA:
            records.append(Schema.read(inner))
        elif opcode == Opcode.CHANNEL:
            records.append(Channel.read(inner))
        position = stop
    return records


def _attachment_crc_ok(body) -> bool:
    if len(body) < 4:
        return False
    (crc,) = struct.unpack_from("<I", body, len(body) - 4)
    return crc == 0 or zlib.crc32(body[:-4]) == crc


def _data_end(data, position: int, body, scan: Scan) -> None:
    if len(body) < 4:
        scan.damage.append(Damage(position, "a DataEnd record too short for its CRC"))
        return
    (crc,) = struct.unpack_from("<I", body, 0)
    if crc and zlib.crc32(data[:position]) != crc and not scan.damage:
        # every chunk checked out: the damage is in a record without a CRC of its own
        scan.damage.append(
            Damage(
                position,
                "the data section's CRC does not match (a schema, channel, chunk header or "
                "index record is damaged)",
            )
        )


def _footer(data, position: int, body, scan: Scan) -> None:
    end = position + PREFIX + len(body)
    if len(body) != FOOTER_LENGTH:
        scan.damage.append(Damage(position, f"a footer of {len(body)} bytes (it has 20)"))
        return
    summary_start, _, crc = struct.unpack_from("<QQI", body, 0)
    if bytes(data[end : end + len(MAGIC)]) != MAGIC:
        return  # no closing magic: not complete
    scan.complete = True
    if crc:
        first = summary_start if summary_start else position
        if first > position or zlib.crc32(data[first : end - 4]) != crc:
            scan.damage.append(Damage(first, "the summary's CRC does not match"))


def _resync(data, start: int) -> int | None:
    """The offset of the next record that reading can continue from after a damaged length:
    a chunk whose CRC checks out, or the DataEnd record the footer points to; None if none."""
    size = len(data)
    summary = _summary_start(data)
    limit = size if summary is None else summary
    raw = bytes(data[start:limit])
    at = raw.find(bytes([Opcode.CHUNK]))
    while at >= 0:
        offset = start + at
        if offset + PREFIX <= limit:
            (length,) = struct.unpack_from("<Q", data, offset + 1)
            if offset + PREFIX + length <= limit:
                body = data[offset + PREFIX : offset + PREFIX + length]
                header = _chunk_header(body)
                if header is not None and header[3]:
                    try:
                        _chunk_records(body, header)
                        return offset
                    except PARSE_ERRORS:
                        pass
        at = raw.find(bytes([Opcode.CHUNK]), at + 1)
    if summary is not None:
        data_end = summary - PREFIX - 4
        if data_end >= start and data[data_end] == Opcode.DATA_END:
            return data_end
    return None


def _summary_start(data) -> int | None:
    """Where the summary section starts, from a whole footer at the file's end; None without."""
    size = len(data)
    footer = size - len(MAGIC) - PREFIX - FOOTER_LENGTH
    if footer < len(MAGIC) or bytes(data[size - len(MAGIC) :]) != MAGIC:
        return None
    if data[footer] != Opcode.FOOTER:
        return None
    (summary_start,) = struct.unpack_from("<Q", data, footer + PREFIX)
    return summary_start if 0 < summary_start <= footer else footer
