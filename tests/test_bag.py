"""MCAP files: rosbag2 layout, round trips, an independent decoder, damaged files."""

import errno
import inspect
import io

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message

import its_msgs.msg
from its_sim_node.recording import bag
from rosfill import filled

MESSAGES = [
    c
    for n, c in inspect.getmembers(its_msgs.msg, inspect.isclass)
    if not n.startswith("_") and hasattr(c, "get_fields_and_field_types")
]


def _type_name(cls) -> str:
    return f"its_msgs/msg/{cls.__name__}"


def _write(stream, items, **kwargs):
    with bag.BagWriter(stream, **kwargs) as writer:
        for i, (topic, cls, message) in enumerate(items):
            channel = writer.channel(topic, _type_name(cls), [bag.qos_dict()])
            writer.write(
                channel, serialize_message(message), log_time=1000 + i, publish_time=1000 + i
            )


def test_every_message_type_round_trips_through_a_file():
    items = [(f"/its/test/{c.__name__}", c, filled(c)) for c in MESSAGES]
    stream = io.BytesIO()
    _write(stream, items)
    stream.seek(0)
    records = list(bag.read_records(stream))
    assert [r.topic for r in records] == [t for t, _, _ in items]
    for record, (_, cls, message) in zip(records, items):
        assert record.type_name == _type_name(cls)
        assert deserialize_message(record.data, cls) == message


def test_file_has_the_rosbag2_layout():
    stream = io.BytesIO()
    _write(
        stream, [("/its/topology", its_msgs.msg.MeshTopology, filled(its_msgs.msg.MeshTopology))]
    )
    stream.seek(0)
    reader = make_reader(stream)
    assert reader.get_header().profile == "ros2"
    summary = reader.get_summary()
    (schema,) = summary.schemas.values()
    assert schema.name == "its_msgs/msg/MeshTopology" and schema.encoding == "ros2msg"
    text = schema.data.decode()
    assert text.startswith("# The mesh every experiment")  # the .msg text, comments kept
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert "MSG: builtin_interfaces/Time" in text
    (channel,) = summary.channels.values()
    assert channel.message_encoding == "cdr"
    qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
    assert qos[0]["reliability"] == "reliable" and qos[0]["deadline"]["sec"] == 9223372036
    assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    assert summary.chunk_indexes[0].compression == "lz4"


def test_an_independent_decoder_reads_every_value():
    state = filled(its_msgs.msg.ExperimentState)
    stream = io.BytesIO()
    _write(stream, [("/its/experiments/a/state", its_msgs.msg.ExperimentState, state)])
    stream.seek(0)
    decoded = [
        m
        for _, _, _, m in make_reader(
            stream, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages()
    ]
    (d,) = decoded
    assert d.experiment == state.experiment and d.frame == state.frame
    np.testing.assert_array_equal(d.positions, np.asarray(state.positions))
    assert d.parameters.bending_model == state.parameters.bending_model
    assert list(d.parameters.gravity) == list(state.parameters.gravity)
    assert d.header.stamp.sec == state.header.stamp.sec


def test_flushes_at_the_interval_so_a_crash_loses_little():
    now = [0.0]
    stream = io.BytesIO()
    writer = bag.BagWriter(stream, flush_interval=1.0, clock=lambda: now[0])
    channel = writer.channel("/its/x", "its_msgs/msg/Collider", [bag.qos_dict()])
    data = serialize_message(filled(its_msgs.msg.Collider))
    writer.write(channel, data, log_time=0, publish_time=0)
    first = stream.getvalue()  # kill -9 right after the first message: it is kept
    assert len(list(bag.read_records(io.BytesIO(first), truncated_ok=True))) == 1
    for i in range(1, 30):
        now[0] = i * 0.1  # 3 s of messages at 10 Hz
        writer.write(channel, data, log_time=i, publish_time=i)
    crashed = stream.getvalue()  # kill -9 now: no end record
    with pytest.raises(bag.TruncatedError, match="truncated.*its recover"):
        list(bag.read_records(io.BytesIO(crashed)))
    kept = list(bag.read_records(io.BytesIO(crashed), truncated_ok=True))
    assert len(kept) >= 20  # everything up to the last flush, at most 1 s behind
    out = io.BytesIO()
    counts = bag.recover(io.BytesIO(crashed), out)
    assert counts["messages"] == len(kept)
    out.seek(0)
    assert len(list(bag.read_records(out))) == len(kept)


def test_damaged_files_give_clear_errors(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    other = tmp_path / "notes.mcap"
    other.write_text("not a recording\n")
    with pytest.raises(bag.RecordingError, match="is empty"):
        bag.summarize(empty)
    with pytest.raises(bag.NotMcapError, match="is not an MCAP file"):
        bag.summarize(other)
    with pytest.raises(bag.RecordingError, match="cannot read .*missing.mcap"):
        bag.summarize(tmp_path / "missing.mcap")
    with pytest.raises(bag.NotMcapError):
        bag.recover(other, tmp_path / "out.mcap")


def test_unwritable_path_and_full_disk_fail_at_once(tmp_path):
    with pytest.raises(bag.RecordingError, match="cannot write .*: No such file or directory"):
        bag.BagWriter(tmp_path / "no" / "such" / "dir.mcap")

    class FullDisk(io.BytesIO):
        def write(self, data):
            if self.tell() > 200:
                raise OSError(errno.ENOSPC, "No space left on device")
            return super().write(data)

    writer = bag.BagWriter(FullDisk(), flush_interval=0.0)
    channel = writer.channel("/its/x", "its_msgs/msg/Collider", [bag.qos_dict()])
    with pytest.raises(bag.RecordingError, match="No space left on device"):
        for i in range(100):
            writer.write(channel, b"\x00\x01\x00\x00" + bytes(64), log_time=i, publish_time=i)


def test_definition_of_every_dependency_once():
    text = bag.message_definition("its_msgs/msg/ExperimentState")
    names = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert names == ["its_msgs/ExperimentParameters", "std_msgs/Header", "builtin_interfaces/Time"]


def _many_chunks(path, messages=400):
    """A recording of `messages` messages in chunks of about 20 (flushed every 20 clock ticks);
    the byte offsets of its chunks."""
    now = [0.0]
    data = serialize_message(filled(its_msgs.msg.Collider))
    with bag.BagWriter(path, flush_interval=1.0, clock=lambda: now[0]) as writer:
        channel = writer.channel("/its/x", "its_msgs/msg/Collider", [bag.qos_dict()])
        for i in range(messages):
            now[0] = i / 20
            writer.write(channel, data, log_time=10**9 + i * 10**7, publish_time=i)
    with open(path, "rb") as stream:
        return [c.chunk_start_offset for c in make_reader(stream).get_summary().chunk_indexes]


def _flip(path, offset, out):
    damaged = bytearray(path.read_bytes())
    damaged[offset] ^= 0xFF
    out.write_bytes(bytes(damaged))
    return out


def test_a_flipped_byte_is_found_named_and_recovered_around(tmp_path):
    good = tmp_path / "good.mcap"
    chunks = _many_chunks(good)
    assert len(chunks) >= 10
    bag.check(good)
    middle = chunks[len(chunks) // 2]
    damaged = _flip(good, middle + 60, tmp_path / "damaged.mcap")  # inside the compressed data
    for read in (bag.check, bag.summarize, bag.attachments, lambda p: list(bag.read_records(p))):
        with pytest.raises(bag.RecordingError, match=f"damaged at byte {middle}: the chunk of "):
            read(damaged)
    out = tmp_path / "recovered.mcap"
    counts = bag.recover(damaged, out)
    (damage,) = counts["damage"]
    assert damage.startswith(f"at byte {middle}: the chunk of messages ") and " s in: " in damage
    lost = 400 - counts["messages"]
    assert 0 < lost <= 2 * 400 // len(chunks)  # one chunk's messages, every other chunk kept
    assert len(list(bag.read_records(out))) == counts["messages"]
    bag.check(out)


def test_a_damaged_length_is_skipped_up_to_the_next_intact_chunk(tmp_path):
    good = tmp_path / "good.mcap"
    chunks = _many_chunks(good)
    damaged = _flip(good, chunks[3] + 8, tmp_path / "damaged.mcap")  # the length's top byte
    with pytest.raises(bag.RecordingError, match="length runs past the end"):
        bag.check(damaged)
    counts = bag.recover(damaged, tmp_path / "recovered.mcap")
    assert counts["complete"] and 0 < 400 - counts["messages"] <= 2 * 400 // len(chunks)


def test_damage_outside_the_chunks_fails_the_data_or_summary_crc(tmp_path):
    good = tmp_path / "good.mcap"
    _many_chunks(good)
    with open(good, "rb") as stream:
        summary = make_reader(stream).get_summary()
    chunk = summary.chunk_indexes[2]
    index = chunk.chunk_start_offset + chunk.chunk_length  # a message index: no CRC of its own
    damaged = _flip(good, index + 9 + 12, tmp_path / "damaged.mcap")
    with pytest.raises(bag.RecordingError, match="data section's CRC does not match"):
        bag.check(damaged)
    topic = good.read_bytes().rindex(b"/its/x")  # the summary's copy of the channel
    damaged = _flip(good, topic + 1, tmp_path / "damaged.mcap")
    with pytest.raises(bag.RecordingError, match="summary's CRC does not match"):
        bag.check(damaged)


def test_recover_never_writes_over_its_input_or_leaves_a_bad_output(tmp_path):
    good = tmp_path / "good.mcap"
    _many_chunks(good, messages=40)
    size = good.stat().st_size
    (tmp_path / "link.mcap").symlink_to(good)
    for same in (good, tmp_path / "." / "good.mcap", tmp_path / "link.mcap"):
        with pytest.raises(bag.RecordingError, match="is the recording being recovered"):
            bag.recover(good, same)
    assert good.stat().st_size == size
    with pytest.raises(bag.RecordingError, match="is a folder"):
        bag.recover(good, tmp_path)
    with pytest.raises(bag.RecordingError, match="the folder .*missing does not exist"):
        bag.recover(good, tmp_path / "missing" / "out.mcap")
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    for bad, reason in ((text, "is not an MCAP file"), (empty, "is empty")):
        with pytest.raises(bag.RecordingError, match=reason):
            bag.recover(bad, tmp_path / "out.mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "empty.mcap",
        "good.mcap",
        "link.mcap",
        "notes.mcap",
    ]


def test_a_file_cut_anywhere_is_recovered_to_its_whole_records(tmp_path):
    good = tmp_path / "good.mcap"
    _many_chunks(good, messages=60)
    content = good.read_bytes()
    previous = -1
    for cut in (10, 17, 40, len(content) // 2, len(content) - 30, len(content) - 10):
        cut_file = tmp_path / "cut.mcap"
        cut_file.write_bytes(content[:cut])
        with pytest.raises(bag.TruncatedError, match="truncated at byte \\d+"):
            bag.check(cut_file)
        counts = bag.recover(cut_file, tmp_path / "out.mcap")
        assert counts["messages"] >= previous and not counts["complete"]
        previous = counts["messages"]
        bag.check(tmp_path / "out.mcap")
    assert previous == 60  # cut inside the summary: every message is before it
