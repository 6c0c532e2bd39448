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
    assert summary.chunk_indexes[0].compression == "zstd"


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
