"""MCAP files in the layout rosbag2 (Jazzy) writes, and reading them back.

The adapter between ITS and the `mcap` library; it knows no ROS node. A `BagWriter` takes a path
or a binary stream: profile `ros2`, schemas `ros2msg` with the full concatenated definition read
from the installed interface packages, messages `cdr` (the bytes rclpy serializes), channel
metadata `offered_qos_profiles` and `topic_type_hash`, LZ4 chunks (CHUNK_COMPRESSION) flushed at
least every `flush_interval` seconds so that a killed recorder loses at most that much.
Reading checks every CRC (`integrity`): `check` says whether a file is whole and intact and if
not, what is damaged where; `read_records` streams a file's messages (with truncated_ok, the
intact ones of a truncated or damaged file), `recover` rewrites every intact record into a
valid file, `summarize` is what `its info` prints.
"""

from __future__ import annotations

import contextlib
import dataclasses
import mmap
import os
import pathlib
import tempfile
import time

import yaml
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from ..errors import RecordingError
from ..ros.definitions import message_class, message_definition, split_type, type_hash
from . import integrity, schemas, stores

MAGIC = integrity.MAGIC
# A state's float32 vertex arrays hardly compress: on the benchmark sheet's states zstd (the mcap
# library's level 3) took 232 MB/s for 13 % smaller chunks, LZ4 822 MB/s for 3 % (measured
# 2026-12-19, AMD EPYC 2-core VM): a 10,000-vertex frame with its forces costs the recorder
# 0.7 ms to compress instead of 2.6. rosbag2, Foxglove and Rerun read both.
CHUNK_COMPRESSION = CompressionType.LZ4
INFINITE = {"sec": 9223372036, "nsec": 854775807}


class NotMcapError(RecordingError):
    pass


class TruncatedError(RecordingError):
    pass


def qos_yaml(profiles: list[dict]) -> str:
    """offered_qos_profiles as rosbag2 writes it: a YAML list of maps, enums as strings."""
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False)


def qos_dict(
    *,
    reliability: str = "reliable",
    durability: str = "volatile",
    history: str = "unknown",
    depth: int = 0,
    liveliness: str = "automatic",
) -> dict:
    return {
        "history": history,
        "depth": depth,
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(INFINITE),
        "lifespan": dict(INFINITE),
        "liveliness": liveliness,
        "liveliness_lease_duration": dict(INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


# -- writing ----------------------------------------------------------------------------------


class BagWriter:
    """Write a rosbag2-compatible MCAP file. `output`: a path or a binary stream.

    Opening a path that cannot be written raises RecordingError at once; so does any write
    error later (a full disk), never a silent loss.
    """

    def __init__(
        self,
        output,
        *,
        flush_interval: float = 1.0,
        chunk_size: int = 4 * 2**20,
        clock=time.monotonic,
    ):
        self._own = isinstance(output, (str, os.PathLike))
        self.name = str(output) if self._own else getattr(output, "name", "<stream>")
        try:
            self._stream = open(output, "wb") if self._own else output
        except OSError as error:
            raise RecordingError(f"cannot write {self.name}: {error.strerror}") from None
        self._writer = Writer(
            self._stream,
            chunk_size=chunk_size,
            compression=CHUNK_COMPRESSION,
            enable_data_crcs=True,  # so that a damaged schema, channel or index is found too
        )
        self._guard(lambda: self._writer.start(profile="ros2", library="its (mcap python)"))
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._counts: dict[int, int] = {}
        self._clock, self._flush_interval = clock, flush_interval
        self._last_flush = None  # no flush yet: the first message is flushed at once
        self._unflushed = 0  # messages written since the last flush
        self.closed = False

    def _guard(self, action):
        try:
            return action()
        except OSError as error:
            raise RecordingError(
                f"writing {self.name} failed: {error.strerror or error}; the recording ends here"
            ) from None

    def channel(self, topic: str, type_name: str, qos_profiles: list[dict]) -> int:
        """The channel id of a topic, registered on first use with its schema and QoS."""
        if topic in self._channels:
            return self._channels[topic]
        if type_name not in self._schemas:
            package, name = split_type(type_name)
            self._schemas[type_name] = self._guard(
                lambda: self._writer.register_schema(
                    name=f"{package}/msg/{name}",
                    encoding="ros2msg",
                    data=message_definition(type_name).encode(),
                )
            )
        metadata = {
            "offered_qos_profiles": qos_yaml(qos_profiles),
            "topic_type_hash": type_hash(type_name),
        }
        channel_id = self._guard(
            lambda: self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=self._schemas[type_name],
                metadata=metadata,
            )
        )
        self._channels[topic] = channel_id
        self._counts[channel_id] = 0
        return channel_id

    def write(self, channel_id: int, data: bytes, *, log_time: int, publish_time: int) -> None:
        """One serialized message (CDR with its 4-byte header); times in ns."""
        sequence = self._counts[channel_id]
        self._counts[channel_id] = sequence + 1
        self._unflushed += 1
        self._guard(
            lambda: self._writer.add_message(
                channel_id=channel_id,
                log_time=log_time,
                data=data,
                publish_time=publish_time,
                sequence=sequence,
            )
        )
        self.flush_if_due()

    def attach(
        self, name: str, data: bytes, *, media_type: str = "text/plain", log_time: int | None = None
    ) -> None:
        now = time.time_ns() if log_time is None else log_time
        self._guard(
            lambda: self._writer.add_attachment(
                create_time=now, log_time=now, name=name, media_type=media_type, data=data
            )
        )

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self._guard(lambda: self._writer.add_metadata(name, values))

    def flush_if_due(self) -> None:
        """Flush when messages wait and the last flush is flush_interval old; the first message
        is flushed at once, so the latched topology survives a crash at any moment."""
        if not self._unflushed:
            return
        if self._last_flush is None or self._clock() - self._last_flush >= self._flush_interval:
            self.flush()

    def flush(self) -> None:
        """End the chunk in progress and hand everything to the operating system. The next
        flush is due flush_interval after this one began (counted from its end, the time a
        flush takes, longer on a loaded machine, was added to every interval)."""
        began = self._clock()
        self._guard(self._writer.flush)
        self._last_flush = began
        self._unflushed = 0

    @property
    def flush_interval(self) -> float:
        return self._flush_interval

    @property
    def message_count(self) -> int:
        return sum(self._counts.values())

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._guard(self._writer.finish)
        if self._own:
            self._stream.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# -- reading ----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Record:
    """A message as read back: topic, ROS type (pkg/msg/Type), times [ns], CDR bytes, and the
    type's definition as the recording holds it (its ros2msg schema text)."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes
    definition: str = ""

    def decode(self, cls):
        """The message as this ITS's `cls` (its_msgs.msg.ExperimentState, ...): deserialised,
        or, where the recording's definition of it differs from this ITS's, decoded by that
        definition (schemas.py)."""
        from rclpy.serialization import deserialize_message

        if self.type_name == stores.PACKED_TYPE and cls.__name__ == "ExperimentState":
            return stores.unpack(self.decode(message_class(stores.PACKED_TYPE)))
        if self.definition and schemas.difference(self.type_name, self.definition):
            return schemas.decode(self.type_name, self.definition, self.data, cls)
        try:
            return deserialize_message(self.data, cls)
        except Exception as error:  # rclpy raises its RMWError for bytes that are not a cls
            raise RecordingError(
                f"a {self.type_name} message on {self.topic} cannot be read as this ITS's "
                f"{cls.__name__} ({type(error).__name__}): the record is damaged"
            ) from None

    def in_current_layout(self) -> "Record":
        """This record with its bytes laid out as this ITS's messages of its type are (itself
        where they are already): what a publisher of this ITS's type may send. A packed state
        becomes the ExperimentState it was packed from."""
        type_name = stores.STATE_TYPE if self.type_name == stores.PACKED_TYPE else self.type_name
        if type_name == self.type_name and not (
            self.definition and schemas.difference(self.type_name, self.definition)
        ):
            return self
        from rclpy.serialization import serialize_message

        message = self.decode(message_class(type_name))
        return dataclasses.replace(
            self,
            type_name=type_name,
            data=serialize_message(message),
            definition=message_definition(type_name),
        )


def _open(source):
    if isinstance(source, (str, os.PathLike)):
        try:
            return open(source, "rb"), True, str(source)
        except OSError as error:
            raise RecordingError(f"cannot read {source}: {error.strerror}") from None
    return source, False, getattr(source, "name", "<stream>")


@contextlib.contextmanager
def _bytes(source):
    """(the file's bytes, its name): a path mapped into memory, or a stream's content."""
    stream, own, name = _open(source)
    try:
        if not own:
            stream.seek(0)
            data = stream.read()
            stream.seek(0)
            yield data, name
            return
        size = os.fstat(stream.fileno()).st_size
        if size == 0:
            yield b"", name
            return
        with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as mapped:
            view = memoryview(mapped)
            try:
                yield view, name
            finally:
                view.release()
    finally:
        if own:
            stream.close()


def _start(data, name: str) -> None:
    if len(data) == 0:
        raise RecordingError(f"{name} is empty (0 bytes); nothing was recorded")
    head = bytes(data[: len(MAGIC)])
    if head != MAGIC:
        raise NotMcapError(
            f"{name} is not an MCAP file (it starts with {head[:8]!r}, an MCAP file with {MAGIC!r})"
        )


def _verdict(scan: integrity.Scan, name: str) -> RecordingError | None:
    """The error a reader raises for what the scan found, None for a whole, intact file."""
    fix = f"`its recover {name} OUT.mcap` keeps every intact chunk"
    if scan.damage:
        more = f" (and {len(scan.damage) - 1} more)" if len(scan.damage) > 1 else ""
        return RecordingError(f"{name} is damaged {scan.damage[0]}{more}; {fix}")
    if not scan.complete:
        return TruncatedError(
            f"{name} is truncated at byte {scan.end} (no end record, the recorder was stopped "
            f"abruptly); {fix} into a valid file"
        )
    return None


def check(source) -> None:
    """Raise NotMcapError, TruncatedError or RecordingError (naming the damage and where it
    is) for a file that is not a whole, intact MCAP file; return for one that is. Every CRC is
    checked: this reads the whole file."""
    with _bytes(source) as (data, name):
        _start(data, name)
        scan = integrity.Scan()
        for _ in integrity.walk(data, scan):
            pass
        error = _verdict(scan, name)
    if error is not None:
        raise error


def read_records(source, *, truncated_ok: bool = False, checked: bool = False):
    """Yield every message as a Record, in file order (log time order for ITS recordings).

    A file that is not whole and intact raises (check) before anything is yielded, unless
    truncated_ok: then every intact record is yielded, around any damage. checked: the caller
    has just checked the file whole (check, summarize, attachments), so it is not read twice."""
    if not (truncated_ok or checked):
        check(source)
    with _bytes(source) as (data, name):
        if len(data) < len(MAGIC) and MAGIC.startswith(bytes(data)):
            return  # killed before its first bytes reached the disk: nothing to read yet
        _start(data, name)
        types: dict[int, tuple[str, str]] = {}  # schema id -> (type name, definition)
        channels: dict[int, Channel] = {}
        for record in integrity.walk(data, integrity.Scan()):
            if isinstance(record, Schema):
                definition = bytes(record.data).decode("utf-8", "replace")
                types[record.id] = (record.name, definition)
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                known = types.get(channel.schema_id) if channel else None
                if known is None:
                    continue  # its channel was in a damaged chunk (only when truncated_ok)
                yield Record(
                    channel.topic,
                    known[0],
                    record.log_time,
                    record.publish_time,
                    record.data,
                    known[1],
                )


def recover(source, output, *, progress=None) -> dict:
    """Rewrite every intact record of a truncated or damaged recording into a valid file.

    The output is written beside its final name and renamed into place when complete, so
    nothing is left behind on an error, and it may not be the input itself. progress(messages
    so far) is called every 10,000 messages. Returns counts: messages, attachments, the log
    time span [ns] (first, last), damage (a description of each skipped stretch) and complete
    (False: the input ended early)."""
    if isinstance(output, (str, os.PathLike)):
        target = _writable(pathlib.Path(output), source)
        with _bytes(source) as (data, name):
            _start(data, name)
            handle, temporary = tempfile.mkstemp(
                prefix=f".{target.name}.", suffix=".partial", dir=target.parent
            )
            try:
                with os.fdopen(handle, "wb") as stream:
                    counts = _rewrite(data, stream, progress)
                os.replace(temporary, target)
            except BaseException:
                pathlib.Path(temporary).unlink(missing_ok=True)
                raise
        return counts
    with _bytes(source) as (data, name):
        _start(data, name)
        return _rewrite(data, output, progress)


def _writable(target: pathlib.Path, source) -> pathlib.Path:
    """The output path if a recovered file can be written there, else RecordingError."""
    if target.is_dir():
        raise RecordingError(f"{target} is a folder; give the recovered file's name")
    if not target.parent.is_dir():
        raise RecordingError(f"cannot write {target}: the folder {target.parent} does not exist")
    if isinstance(source, (str, os.PathLike)):
        given = pathlib.Path(source)
        same = target.resolve() == given.resolve() or (
            target.exists() and given.exists() and os.path.samefile(target, given)
        )
        if same:
            raise RecordingError(
                f"{target} is the recording being recovered; write the recovered file under "
                "another name (the input is never changed)"
            )
    return target


def _rewrite(data, stream, progress) -> dict:
    out = Writer(stream, compression=CHUNK_COMPRESSION, enable_data_crcs=True)
    out.start(profile="ros2", library="its recover (mcap python)")
    counts = {"messages": 0, "attachments": 0, "first": None, "last": None}
    new_schema: dict[int, int] = {}
    new_channel: dict[int, int] = {}
    scan = integrity.Scan()
    for record in integrity.walk(data, scan):
        if isinstance(record, Schema) and record.id not in new_schema:
            new_schema[record.id] = out.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel) and record.id not in new_channel:
            if record.schema_id not in new_schema:
                continue  # its schema was lost with a damaged chunk
            new_channel[record.id] = out.register_channel(
                record.topic,
                record.message_encoding,
                new_schema[record.schema_id],
                dict(record.metadata),
            )
        elif isinstance(record, Message):
            if record.channel_id not in new_channel:
                continue
            out.add_message(
                new_channel[record.channel_id],
                record.log_time,
                record.data,
                record.publish_time,
                record.sequence,
            )
            counts["messages"] += 1
            if counts["first"] is None:
                counts["first"] = record.log_time
            counts["last"] = record.log_time
            if progress is not None and counts["messages"] % 10_000 == 0:
                progress(counts["messages"])
        elif isinstance(record, Attachment):
            out.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )
            counts["attachments"] += 1
        elif isinstance(record, Metadata):
            out.add_metadata(record.name, dict(record.metadata))
    out.finish()
    counts["damage"] = [str(d) for d in scan.damage]
    counts["complete"] = scan.complete
    counts["end"] = scan.end
    return counts


def attachments(source) -> dict[str, bytes]:
    """{name: data} of a complete recording's attachments."""
    check(source)
    stream, own, _ = _open(source)
    try:
        reader = make_reader(stream)
        return {a.name: a.data for a in reader.iter_attachments()}
    finally:
        if own:
            stream.close()


def metadata(source, *, checked: bool = False) -> dict[str, dict[str, str]]:
    """{name: {key: value}} of a complete recording's metadata records (a later record of a name
    adds to an earlier one); checked: `check` already passed."""
    if not checked:
        check(source)
    stream, own, _ = _open(source)
    try:
        found: dict[str, dict[str, str]] = {}
        for record in make_reader(stream).iter_metadata():
            found.setdefault(record.name, {}).update(record.metadata)
        return found
    finally:
        if own:
            stream.close()


def store_of(source, *, checked: bool = False) -> str:
    """What the recorder kept of each state (a name of stores.STORES, as its metadata says):
    "full" for a recording made before the stores were offered, which kept every field."""
    return metadata(source, checked=checked).get("its", {}).get("store", "full")


def carry_over(
    source, writer: BagWriter, *, store: str, checked: bool = False
) -> dict[str, list[dict]]:
    """Copy a complete recording's attachments and metadata into `writer` (the metadata saying
    `store`, what the new file keeps of its states); return its topics' offered QoS profiles,
    {topic: profiles}, for the channels written anew. checked: as for read_records."""
    if not checked:
        check(source)
    stream, own, _ = _open(source)
    try:
        reader = make_reader(stream)
        for a in reader.iter_attachments():
            writer.attach(a.name, a.data, media_type=a.media_type, log_time=a.log_time)
        for m in reader.iter_metadata():
            values = dict(m.metadata)
            if m.name == "its":
                values["store"] = store
            writer.metadata(m.name, values)
        summary = reader.get_summary()
        return {
            channel.topic: yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]")) or []
            for channel in summary.channels.values()
        }
    finally:
        if own:
            stream.close()


def differences(recorded_schemas) -> list[schemas.Difference]:
    """How the recorded its_msgs types' layouts differ from this ITS's (schemas.difference), for
    the mcap Schema records given; types of other packages are their packages' to keep."""
    found = []
    for schema in recorded_schemas:
        if schema.encoding == "ros2msg" and schema.name.startswith("its_msgs/"):
            changed = schemas.difference(schema.name, bytes(schema.data).decode("utf-8", "replace"))
            if changed is not None:
                found.append(changed)
    return sorted(found, key=lambda d: d.type_name)


def summarize(source) -> dict:
    """Topics (type, message count, QoS durability), how the recorded message types differ from
    this ITS's (`differences`), duration [s], start and end [ns] of a complete recording, from
    its summary section."""
    check(source)
    stream, own, name = _open(source)
    try:
        summary = make_reader(stream).get_summary()
        if summary is None or summary.statistics is None:
            raise RecordingError(f"{name} has no summary section; `its recover` rewrites it")
        stats = summary.statistics
        topics = {}
        for channel_id, channel in summary.channels.items():
            qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]")) or []
            topics[channel.topic] = {
                "type": summary.schemas[channel.schema_id].name,
                "count": stats.channel_message_counts.get(channel_id, 0),
                "durability": sorted({q.get("durability", "?") for q in qos}) or ["?"],
            }
        return {
            "topics": topics,
            "differences": differences(summary.schemas.values()),
            "start": stats.message_start_time,
            "end": stats.message_end_time,
            "duration": (stats.message_end_time - stats.message_start_time) / 1e9,
            "messages": stats.message_count,
            "attachments": stats.attachment_count,
        }
    finally:
        if own:
            stream.close()
