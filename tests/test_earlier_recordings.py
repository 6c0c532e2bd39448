"""Recordings written by an earlier its_msgs open: every reader decodes a message by the
definition its file embeds (recording/schemas.py), fields the file lacks at their defaults.

tests/recordings/before_session.mcap was recorded by the commit before every message got its
`session` field (e85f476, `git worktree add ... e85f476`, `make setup` there): the scene of
tests/recordings/README.md, launched paused with `--record`, stepped, pinned, set, dragged and
released through `its` commands, then stopped with Ctrl-C.
"""

import io
import pathlib

import numpy as np
import pytest
import rclpy
from mcap_ros2.writer import Writer
from rclpy.serialization import deserialize_message

from its_msgs.msg import ExperimentState, Interaction
from its_analysis_node.nodes import recording
from its_analysis_node.nodes.analysis import AnalysisNode
from its_sim_node.recording import bag, info, resim, schemas
from its_sim_node.recording.replayer import ReplayNode
from its_sim_node.ros.definitions import message_definition

EARLIER = pathlib.Path(__file__).parent / "recordings" / "before_session.mcap"
EARLIER_TYPES = [
    "ColliderArray",
    "ExperimentState",
    "ForceHistogram",
    "Interaction",
    "MeshTopology",
]


def test_info_reads_an_earlier_recording_and_says_what_it_lacks():
    said = info.info(EARLIER)
    assert "written by an earlier ITS" in said
    assert f"{', '.join(EARLIER_TYPES)}: no field session" in said
    assert "session:    none named (an earlier ITS)" in said
    assert "shells: frames 0..7" in said and "springs: frames 0..7" in said
    assert "frame      3  experiments.shells.bending_stiffness = 0.1" in said
    assert "frame      4  drag_start vertex 10" in said
    differences = bag.summarize(EARLIER)["differences"]
    assert [d.type_name for d in differences] == [f"its_msgs/msg/{t}" for t in EARLIER_TYPES]
    assert all(d.absent == ("session",) and not d.dropped for d in differences)


def test_an_earlier_recording_resimulates_bit_for_bit():
    report = resim.resim(EARLIER)
    assert report.frames == 26 and not report.skipped
    assert report.deviation == 0.0


def test_its_records_are_laid_out_anew_for_this_its_publishers():
    """What `its replay` publishes: this ITS's bytes, the recorded values."""
    states = 0
    for record in bag.read_records(EARLIER):
        if record.type_name != "its_msgs/msg/ExperimentState":
            continue
        decoded = record.decode(ExperimentState)
        current = record.in_current_layout()
        assert current.definition == message_definition(record.type_name)
        again = deserialize_message(current.data, ExperimentState)
        assert again.session == "" and again.frame == decoded.frame
        np.testing.assert_array_equal(again.positions, decoded.positions)
        assert again.parameters.bending_model == decoded.parameters.bending_model
        assert current.in_current_layout() is current  # laid out so already: itself
        states += 1
    assert states == 26


@pytest.fixture
def context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def test_the_analysis_node_fills_its_cache_from_an_earlier_recording(context):
    node = AnalysisNode(context=context, capacity=100)
    try:
        assert recording.fill_cache(node, EARLIER) == 13  # states of both experiments together
        assert node.topology.vertex_count == 16 and node.topology.session == ""
        assert node.cache.frame_numbers() == list(range(8))  # a paused frame sent again: once
    finally:
        node.destroy_node()


def test_replay_lays_an_earlier_recording_out_anew_and_refuses_a_start_past_its_end(context):
    said = io.StringIO()
    node = ReplayNode(EARLIER, context=context, out=said)
    try:
        assert "note: written by an earlier ITS" in said.getvalue()
        states = [r for r in node._records if r.type_name.endswith("ExperimentState")]
        assert all(deserialize_message(r.data, ExperimentState).session == "" for r in states)
    finally:
        node.destroy_node()
    with pytest.raises(bag.RecordingError, match=r"--start 1e\+09 s is outside .* allowed 0\.\."):
        ReplayNode(EARLIER, context=context, start=1e9)


def _earlier_interaction() -> str:
    """Interaction's definition as an imagined earlier ITS had it: no session, vertex before
    kind, and a field this ITS has no more."""
    lines = message_definition("its_msgs/msg/Interaction").splitlines()
    body = [line for line in lines if not line.startswith("string session")]
    kind = next(i for i, line in enumerate(body) if line.startswith("string kind "))
    vertex = next(i for i, line in enumerate(body) if line.startswith("int64 vertex "))
    body[kind], body[vertex] = body[vertex], body[kind]
    body.insert(vertex + 1, "float64 retired_weight  # gone since")
    return "\n".join(body)


def test_fields_in_another_order_are_read_by_name_and_a_retired_one_left_out(tmp_path):
    definition = _earlier_interaction()
    values = {
        "header": {"stamp": {"sec": 3, "nanosec": 5}, "frame_id": "world"},
        "sequence": 7,
        "frame": 11,
        "vertex": 4,
        "kind": "pin",
        "retired_weight": 2.5,
        "experiment": "shells",
        "dof_mask": 5,
        "point": [0.5, 0.25, 1.0],
        "stiffness": 0.0,
        "name": "",
        "value": "",
    }
    path = tmp_path / "earlier.mcap"
    with open(path, "wb") as stream:  # as another ROS 2 writer would lay the file out
        writer = Writer(stream)
        schema = writer.register_msgdef("its_msgs/msg/Interaction", definition)
        writer.write_message("/its/interactions", schema, values, log_time=1, publish_time=1)
        writer.finish()
    (record,) = bag.read_records(path)
    message = record.decode(Interaction)
    assert (message.sequence, message.frame, message.kind, message.vertex) == (7, 11, "pin", 4)
    assert (message.experiment, message.dof_mask) == ("shells", 5)
    assert list(message.point) == [0.5, 0.25, 1.0]
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (3, 5)
    assert message.session == ""
    difference = schemas.difference("its_msgs/msg/Interaction", definition)
    assert difference.absent == ("session",) and difference.dropped == ("retired_weight",)
    assert "retired_weight" in difference.describe()
    assert bag.summarize(path)["differences"] == [difference]


def test_the_same_layout_with_other_comments_is_this_its_own():
    definition = message_definition("its_msgs/msg/Interaction").replace("# ", "# said otherwise: ")
    assert schemas.difference("its_msgs/msg/Interaction", definition) is None


def test_a_record_that_does_not_decode_by_its_definition_is_refused_in_words():
    record = bag.Record(
        "/its/interactions",
        "its_msgs/msg/Interaction",
        0,
        0,
        b"\x00\x01\x00\x00\x07",
        _earlier_interaction(),
    )
    with pytest.raises(bag.RecordingError, match="does not decode by the definition"):
        record.decode(Interaction)


def test_info_says_whether_every_published_frame_is_recorded():
    assert info._completeness([0, 1, 2, 3]) == " (whole)"
    assert info._completeness([0, 1, 1, 2]) == " (whole)"  # a paused frame published again
    assert info._completeness([0, 1, 2, 0, 1]) == " (whole, 2 runs from resets, restores or loads)"
    assert info._completeness([0, 1, 5, 6, 9]) == " (5 published frames missing: 2..4, 7..8)"
    gaps = [0, 2, 4, 6, 8, 10]
    assert info._completeness(gaps) == " (5 published frames missing: 1, 3, 5 and 2 more gaps)"
