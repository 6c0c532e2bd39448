"""What the interaction bridge does with a browser's input, without ROS or sockets: every field
checked against its ROS type, drag targets paced to the simulation, descriptors read back."""

import json

import pytest
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

from its_analysis_node.ui import relay
from its_msgs.srv import Drag, PinVertex
from its_sim_node.errors import ControlError
from its_sim_node.physics import Settings
from its_sim_node.physics.parameters import spec
from its_sim_node.ros.parameters import descriptor


def test_a_request_becomes_its_ros_message():
    request = relay.from_json(
        Drag.Request,
        {"grab": True, "vertex": 12, "experiment": "b", "target": {"x": 1, "y": 0.5, "z": -2}},
    )
    assert (request.grab, request.vertex, request.experiment) == (True, 12, "b")
    assert (request.target.x, request.target.y, request.target.z) == (1.0, 0.5, -2.0)
    assert relay.to_json(request)["target"] == {"x": 1.0, "y": 0.5, "z": -2.0}


@pytest.mark.parametrize(
    "data, message",
    [
        ({"vertex": 4294967296}, r"vertex = 4294967296; must be an integer in 0..4294967295"),
        ({"vertex": -1}, r"vertex = -1; must be an integer in 0..4294967295"),
        ({"vertex": 1.5}, r"vertex = 1.5; must be an integer"),
        ({"vertex": True}, r"vertex = True; must be an integer"),
        ({"pin": "yes"}, r"pin = 'yes'; must be true or false"),
        ({"dof_mask": 300}, r"dof_mask = 300; must be an integer in 0..255"),
        (
            {"wobble": 1},
            r"wobble: unknown field of PinVertex_Request; fields: vertex, dof_mask, pin",
        ),
    ],
)
def test_a_bad_field_is_refused_by_name(data, message):
    with pytest.raises(ControlError, match=message):
        relay.from_json(PinVertex.Request, data)


def test_a_target_coordinate_that_is_not_a_finite_number_is_refused():
    # a browser's JSON.stringify writes NaN and Infinity as null
    for bad in (None, "1", float("nan"), float("inf"), True):
        with pytest.raises(ControlError, match=r"point.y = .*; must be a finite number \[m\]"):
            relay.target_from_json(
                {"header": {"frame_id": "a"}, "point": {"x": 0, "y": bad, "z": 0}}
            )
    with pytest.raises(ControlError, match="header.frame_id must name the experiment"):
        relay.target_from_json({"point": {"x": 0, "y": 0, "z": 0}})


def test_malformed_json_is_refused_with_the_reason():
    with pytest.raises(ControlError, match="drag target: not JSON"):
        relay.parse_json(b"{not json", "drag target")
    with pytest.raises(ControlError, match="must be a JSON object, got list"):
        relay.parse_json(b"[1, 2]", "drag target")
    with pytest.raises(ControlError, match="not JSON"):
        relay.parse_json(b"\xff\xfe", "drag target")


def _target(z: float, experiment: str = "a") -> relay.Target:
    return relay.Target(experiment, (0.0, 0.0, z))


def test_a_target_goes_at_once_then_at_most_one_per_frame():
    sent = []
    r = relay.TargetRelay(sent.append)
    r.offer(_target(1))
    assert [t.point[2] for t in sent] == [1]  # nothing sent since the last frame: at once
    for z in range(2, 1002):  # a flood between two frames
        r.offer(_target(z))
    assert len(sent) == 1
    r.frame("b")  # another experiment's frame does not pace this drag
    assert len(sent) == 1
    r.frame("a")
    assert [t.point[2] for t in sent] == [1, 1001]  # the newest, the others dropped
    r.frame("a")  # nothing was waiting: the next target may go at once again
    r.offer(_target(5))
    assert [t.point[2] for t in sent] == [1, 1001, 5]
    assert (r.offered, r.forwarded) == (1002, 3)


def test_a_parameter_is_described_from_its_ros_descriptor():
    d = descriptor(spec(Settings, "time_step"))
    p = relay.describe_parameter("time_step", 0.01, d, "float")
    assert (p["unit"], p["minimum"], p["maximum"], p["read_only"]) == ("s", 0.0, 1.0, False)
    assert p["choices"] == [] and "requested time step" in p["description"]
    choice = relay.describe_parameter(
        "integrator", "implicit", descriptor(spec(Settings, "integrator")), "string"
    )
    assert choice["choices"] == ["implicit", "explicit", "bdf2"] and choice["unit"] == ""
    open_range = ParameterDescriptor(
        floating_point_range=[FloatingPointRange(from_value=-1.7e308, to_value=1.7e308)]
    )
    p = relay.describe_parameter("x", float("inf"), open_range, "float")
    assert p["minimum"] is None and p["maximum"] is None and p["value"] is None
    json.dumps(p)  # the page receives it as JSON
