"""Bad input, as a hostile user gives it, against one launched system (`its launch --record`:
simulation, analysis and recorder): every parameter with every kind of bad value, each
service's bad requests, the drag topic, the command line, scene and mesh files, recordings.

Each case asserts one clear line naming what was wrong, and afterwards that every node lives,
the parameters are as before and frames still advance. The recording of the whole session is
checked at the end: intact, and holding every frame the simulation published.
"""

import dataclasses
import math
import os
import pathlib
import subprocess
import sys

import pytest
import yaml
from geometry_msgs.msg import Point, PointStamped
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from its_analysis_node.app import cli
from its_msgs.msg import ExperimentState, Interaction
from its_msgs.srv import Drag, LoadScene, NavigateCache, PinVertex, RestoreFrame, SetHistogram
from its_sim_node.physics import Cube, Material, Settings, Sphere
from its_sim_node.physics.parameters import Spec, specs
from its_sim_node.recording import bag
from its_sim_node.ros import topics
from its_sim_node.ros.client import Client, ClientError
from its_sim_node.scene.options import RunOptions

from .conftest import SCENE, NodeProcess

EXPERIMENTS = ["springs", "shells"]
FRAMES = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@dataclasses.dataclass
class System:
    launcher: NodeProcess
    client: Client
    recording: pathlib.Path
    folder: pathlib.Path
    before: dict  # parameter values at the start
    frames: dict  # experiment -> every frame number received

    def alive(self) -> None:
        assert self.launcher.alive(), f"the system died:\n{self.launcher.output()[-3000:]}"

    def unchanged(self) -> None:
        """Every node up, the parameters as at the start, the frames advancing."""
        self.alive()
        now = self.client.get_parameters(sorted(self.before))
        changed = {n: (self.before[n], v) for n, v in now.items() if v != self.before[n]}
        assert not changed, f"changed by a refused request: {changed}"
        received = {e: len(self.frames[e]) for e in EXPERIMENTS}  # (a reset numbers anew)
        assert self.client.spin_until(
            lambda: all(len(self.frames[e]) > received[e] for e in EXPERIMENTS), 15.0
        ), "frames stopped"


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bad_input")
    scene = folder / "probe_scene.yaml"
    scene.write_text(SCENE)
    recording = folder / "session.mcap"
    launcher = NodeProcess(
        [sys.executable, "-m", "its_analysis_node.app.cli", "launch", str(scene), "--headless"]
        + ["--record", str(recording)],
        folder / "launch.log",
    )
    client = Client("its_bad_input_probe", timeout=20.0)  # a hang: README, Reliability
    frames = {e: [] for e in EXPERIMENTS}
    subscriptions = [
        client.node.create_subscription(
            ExperimentState, topics.state(e), lambda m, e=e: frames[e].append(m.frame), FRAMES
        )
        for e in EXPERIMENTS
    ]
    try:
        assert list(client.topology().experiments) == EXPERIMENTS
        names = client.list_parameters()
        state = System(launcher, client, recording, folder, client.get_parameters(names), frames)
        state.unchanged()
        yield state
        # the whole session, stopped with Ctrl-C, is recorded intact with every frame
        client.call(Trigger, topics.trigger("pause"))
        code = launcher.stop(timeout=30.0)
        assert code == 0, f"its launch ended with {code}:\n{launcher.output()[-3000:]}"
        bag.check(recording)
        recorded = {e: set() for e in EXPERIMENTS}
        for record in bag.read_records(recording):
            if topics.is_state(record.topic):
                recorded[topics.experiment_of(record.topic)].add(
                    record.decode(ExperimentState).frame
                )
        for e in EXPERIMENTS:
            missing = set(frames[e]) - recorded[e]
            assert not missing, f"{e}: {len(missing)} published frames not recorded"
    finally:
        for s in subscriptions:
            client.node.destroy_subscription(s)
        client.close()
        if launcher.alive():
            launcher.stop(timeout=30.0)


@pytest.fixture(autouse=True)
def _fail_fast(request):
    """Once the system died, every later case fails at once (not after a client timeout)."""
    if "system" in request.fixturenames:
        request.getfixturevalue("system").alive()


def one_line(text: str) -> str:
    assert text and "\n" not in text.strip() and "Traceback" not in text, text
    return text


# -- parameters: every one, with every kind of bad value --------------------------------------


def _spec(name: str) -> Spec:
    parts = name.split(".")
    if parts[0] == "experiments":
        return specs(Material)[parts[2]]
    if parts[0] == "colliders":
        return {**specs(Cube), **specs(Sphere)}[parts[2]]
    return {**specs(Settings), **specs(RunOptions)}[name]


def _bad_values(spec: Spec) -> list:
    """Values outside what the Spec allows, as a user types them (YAML text)."""
    if spec.kind is bool:
        return ["maybe", "2", "[true]", "1.5"]
    if spec.kind is str:
        return ["nonsense", "5", "''", "[spring]"]
    if spec.kind is tuple:
        out = ["[0, 0]", "[0, 0, 0, 0]", "[.nan, 0, 0]", "[0, .inf, 0]", "'123'", "5", "abc"]
        if spec.maximum:
            out.append(f"[0, 0, {spec.maximum * 10:g}]")
        return out
    out = [".nan", ".inf", "-.inf", "abc", "[1, 2, 3]", "true"]
    if spec.kind is int:
        out += ["1.5", "99999999999999999999999"]
    if spec.minimum is not None:
        below = spec.minimum if spec.above_minimum else spec.minimum - max(1, abs(spec.minimum))
        out.append(repr(below if spec.kind is float else int(below)))
    if spec.maximum is not None:
        above = spec.maximum * 10 if spec.maximum > 0 else spec.maximum + 1
        out.append(repr(above if spec.kind is float else int(above)))
    return out


def _parameter_cases():
    names = [n for n, _ in _template_names()]
    return [(n, v) for n in names for v in _bad_values(_spec(n))]


def _template_names():
    """The probe scene's parameter names (experiments springs/shells, collider ball)."""
    out = [(n, s) for n, s in specs(RunOptions).items() if not s.read_only]
    out += list(specs(Settings).items())
    out += [(f"experiments.springs.{n}", s) for n, s in specs(Material).items()]
    out += [(f"colliders.ball.{n}", s) for n, s in specs(Sphere).items()]
    return out


@pytest.mark.parametrize("name, value", _parameter_cases())
def test_a_bad_parameter_value_is_refused_with_its_reason(system, name, value):
    with pytest.raises(ClientError) as refused:
        system.client.set_parameter(name, value)
    reason = one_line(str(refused.value))
    assert name.split(".")[-1] in reason, reason
    # ITS's own words, or rclpy's for a value outside the descriptor's range ("out of range Min:")
    assert any(w in reason for w in ("must", "allowed", "out of range", "three numbers")), reason
    system.unchanged()


def test_read_only_and_unknown_parameters_are_refused(system):
    read_only = [n for n, s in specs(RunOptions).items() if s.read_only]
    for name in read_only:
        with pytest.raises(ClientError, match="read-only"):
            system.client.set_parameter(name, str(system.before[name]))
    for name in ("no_such_parameter", "experiments.ghost.membrane_stiffness"):
        with pytest.raises(ClientError, match="unknown parameter"):
            system.client.set_parameter(name, "1")
    system.unchanged()


def _raw(kind: str, **value) -> ParameterValue:
    return ParameterValue(type=getattr(ParameterType, f"PARAMETER_{kind}"), **value)


@pytest.mark.parametrize(
    "name, value",
    [
        ("time_step", _raw("STRING", string_value="0.1")),
        ("integrator", _raw("DOUBLE", double_value=1.0)),
        ("gravity", _raw("DOUBLE_ARRAY", double_array_value=[0.0])),
        ("time_step", _raw("DOUBLE", double_value=math.nan)),
        ("adaptive", _raw("INTEGER", integer_value=1)),
        ("cg_max_iterations", _raw("INTEGER", integer_value=-(2**62))),
        ("time_step", _raw("NOT_SET")),
    ],
)
def test_a_raw_ros_parameter_of_the_wrong_kind_is_refused(system, name, value):
    """What any ROS client (rqt, a script) can send, past the `its` client's own checks."""
    response = system.client.call(
        SetParameters,
        "/its_sim/set_parameters",
        SetParameters.Request(parameters=[Parameter(name=name, value=value)]),
    )
    (result,) = response.results
    assert not result.successful and one_line(result.reason)
    system.unchanged()


# -- services ---------------------------------------------------------------------------------

NAN, INF = math.nan, math.inf


def _pin(vertex, mask=7, pin=True):
    return PinVertex, topics.PIN, PinVertex.Request(vertex=vertex, dof_mask=mask, pin=pin)


def _drag(vertex=3, x=0.5, y=0.5, z=1.5, experiment="", stiffness=0.0):
    target = Point(x=float(x), y=float(y), z=float(z))
    request = Drag.Request(
        grab=True, vertex=vertex, experiment=experiment, target=target, stiffness=stiffness
    )
    return Drag, topics.DRAG, request


def _histogram(force=0, mode=0, scope=0, segments=16):
    request = SetHistogram.Request(force=force, mode=mode, scope=scope, segment_count=segments)
    return SetHistogram, topics.HISTOGRAM_SET, request


SERVICE_CASES = {
    "pin an unknown vertex": (_pin(36), "vertex 36 does not exist"),
    "pin vertex 2^32 - 1": (_pin(2**32 - 1), "does not exist"),
    "pin with no direction": (_pin(1, 0), "dof mask 0 invalid"),
    "pin with an unknown direction": (_pin(1, 8), "dof mask 8 invalid"),
    "pin with every bit": (_pin(1, 255), "dof mask 255 invalid"),
    "unpin an unknown vertex": (_pin(99, pin=False), "vertex 99 does not exist"),
    "drag an unknown vertex": (_drag(vertex=36), "vertex 36 does not exist"),
    "drag toward NaN": (_drag(x=NAN), "must be finite"),
    "drag toward infinity": (_drag(z=INF), "must be finite"),
    "drag toward 1e308": (_drag(y=1e308), "target"),
    "drag in an unknown experiment": (_drag(experiment="ghost"), "unknown experiment 'ghost'"),
    "drag with a negative spring": (_drag(stiffness=-5.0), "stiffness"),
    "drag with a NaN spring": (_drag(stiffness=NAN), "stiffness"),
    "drag with an infinite spring": (_drag(stiffness=INF), "stiffness"),
    "drag with a 1e300 spring": (_drag(stiffness=1e300), "stiffness"),
    "release with nothing held": (
        (Drag, topics.DRAG, Drag.Request(grab=False)),
        "nothing is being dragged",
    ),
    "restore a frame never held": (
        (RestoreFrame, topics.RESTORE_FRAME, RestoreFrame.Request(frame=10**9)),
        "not in the history",
    ),
    "histogram of an unknown force": (_histogram(force=9), "force"),
    "histogram in an unknown mode": (_histogram(mode=9), "mode"),
    "histogram of an unknown scope": (_histogram(scope=9), "scope"),
    "histogram of one segment": (_histogram(segments=1), "segment_count 1"),
    "histogram of 5000 segments": (_histogram(segments=5000), "segment_count 5000"),
    "cache: an unknown command": (
        (NavigateCache, topics.CACHE_NAVIGATE, NavigateCache.Request(command=42)),
        "command",
    ),
    "cache: NaN percent": (
        (NavigateCache, topics.CACHE_NAVIGATE, NavigateCache.Request(command=4, percent=NAN)),
        "percent",
    ),
    "cache: 250 percent": (
        (NavigateCache, topics.CACHE_NAVIGATE, NavigateCache.Request(command=4, percent=250.0)),
        "percent",
    ),
}


@pytest.mark.parametrize("case", SERVICE_CASES)
def test_a_bad_request_is_answered_with_its_reason(system, case):
    (kind, name, request), reason = SERVICE_CASES[case]
    answer = system.client.call(kind, name, request, check=False)
    assert not answer.success and reason in one_line(answer.message), answer.message
    system.unchanged()


def _state_message(system, **change) -> ExperimentState:
    """A state of the shells experiment as the simulation published it, with `change` made."""
    state = system.client.latest_states(EXPERIMENTS)["shells"]
    for field, value in change.items():
        setattr(state, field, value)
    return state


RESTORE_CASES = {
    # a time step 0 (the message's default) means "the requested one"; with that 0 too, none
    "time step 0": (dict(time_step=0.0, requested_time_step=0.0), "time_step = 0.0"),
    "time step -1": (dict(time_step=-1.0), "time_step = -1.0"),
    "time step NaN": (dict(time_step=NAN), "time_step = nan"),
    "time step infinite": (dict(time_step=INF), "time_step = inf"),
    "sim time NaN": (dict(sim_time=NAN), "sim_time = nan"),
    "sim time -1": (dict(sim_time=-1.0), "sim_time = -1.0"),
    "positions of 1e38": (dict(positions=[1e38] * 108), "beyond"),
    "NaN velocities": (dict(velocities=[NAN] * 108), "non-finite"),
    "too few positions": (dict(positions=[0.0] * 5), "the mesh needs 108"),
    "too many velocities": (dict(velocities=[0.0] * 300), "the mesh needs 108"),
}


@pytest.mark.parametrize("case", RESTORE_CASES)
def test_a_restore_to_a_state_that_cannot_run_is_refused(system, case):
    change, reason = RESTORE_CASES[case]
    good = _state_message(system)
    bad = _state_message(system, **change)
    request = RestoreFrame.Request(frame=bad.frame, states=[good, bad])
    answer = system.client.call(RestoreFrame, topics.RESTORE_FRAME, request, check=False)
    assert not answer.success and reason in one_line(answer.message), answer.message
    system.unchanged()


def test_a_restore_with_the_wrong_number_of_states_is_refused(system):
    good = _state_message(system)
    for states in ([good], [good, good, good]):
        request = RestoreFrame.Request(frame=good.frame, states=states)
        answer = system.client.call(RestoreFrame, topics.RESTORE_FRAME, request, check=False)
        assert not answer.success and "the scene has 2 experiments" in one_line(answer.message)
    system.unchanged()


def test_a_bad_drag_target_on_the_topic_is_ignored(system):
    client = system.client
    held, last = [1.0, 1.0, 1.2], [1.0, 1.0, 1.3]
    client.call(*_drag(vertex=35, x=held[0], y=held[1], z=held[2]))
    moves = []  # the drag targets the node carried out from now on
    carried = client.node.create_subscription(
        Interaction,
        topics.INTERACTIONS,
        lambda m: moves.append(list(m.point)) if m.kind == Interaction.KIND_DRAG_MOVE else None,
        FRAMES,
    )
    try:
        publisher = client.node.create_publisher(PointStamped, topics.DRAG_TARGET, 10)
        assert client.spin_until(
            lambda: publisher.get_subscription_count() > 0 and carried.get_publisher_count() > 0
        )
        # the bad targets, then a good one: the node takes them in order, so once it has
        # carried out the good one it has had the bad ones
        for x, y, z, frame in (
            (NAN, 0.5, 1.0, ""),
            (INF, 0.5, 1.0, ""),
            (1e308, 0.5, 1.0, ""),
            (0.5, 0.5, 1.0, "ghost"),
            (*last, ""),
        ):
            message = PointStamped()
            message.header.frame_id = frame
            message.point = Point(x=x, y=y, z=z)
            publisher.publish(message)
        assert client.spin_until(lambda: moves), "the good target after the bad ones"
        assert moves == [last]  # none of the bad ones
        client.node.destroy_publisher(publisher)
        assert list(client.latest_states(EXPERIMENTS)["springs"].drag_target) == last
    finally:
        client.node.destroy_subscription(carried)
        client.call(Drag, topics.DRAG, Drag.Request(grab=False))
    system.unchanged()


# -- scene and mesh files ---------------------------------------------------------------------

GOOD_SCENE = yaml.safe_load(SCENE)


def _scene(**change) -> str:
    data = {**GOOD_SCENE, **change}
    return yaml.safe_dump(data)


FILE_CASES = {
    "empty path": (None, "", "no scene given"),
    "missing file": (None, "no_such_scene", "no such scene file"),
    "a folder": (None, "/tmp", "is a folder"),
    "the current folder": (None, ".", "is a folder"),
    "empty scene": ("empty.yaml", "", "needs a mesh"),
    "not YAML": ("broken.yaml", "mesh: [unclosed", "not valid YAML"),
    "a list": ("list.yaml", "- 1\n- 2\n", "mapping"),
    "unknown key": ("key.yaml", _scene(meshes=1), "meshes"),
    "columns abc": (
        "columns.yaml",
        _scene(mesh={"generator": "sheet", "columns": "abc"}),
        "columns",
    ),
    "columns 1": ("columns1.yaml", _scene(mesh={"generator": "sheet", "columns": 1}), "columns"),
    "huge sheet": (
        "huge.yaml",
        _scene(mesh={"generator": "sheet", "columns": 100000}),
        "makes 10,000,000,000 vertices; at most 250,000",
    ),
    "no experiments": ("none.yaml", _scene(experiments=[]), "at least one entry"),
    "NaN stiffness": (
        "nan.yaml",
        _scene(experiments=[{"name": "a", "membrane_stiffness": float("nan")}]),
        "membrane_stiffness",
    ),
    "duplicate experiments": (
        "twice.yaml",
        _scene(experiments=[{"name": "a"}, {"name": "a"}]),
        "'a'",
    ),
    "unknown generator": ("gen.yaml", _scene(mesh={"generator": "torus"}), "torus"),
    "pin beyond the mesh": ("pin.yaml", _scene(pins=[{"vertex": 500}]), "500"),
    "a .m with rgb": ("rgb.m", "Vertex 1 0 0 0 {rgb=(1 0 0)}\n", "rgb.m"),
    "a .m degenerate face": (
        "degenerate.m",
        "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nFace 1 1 2 3\nFace 2 2 2 3\n",
        "line 5",
    ),
    "a .m with a NaN": ("nan.m", "Vertex 1 nan 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\n", "nan"),
    "a .m at 1e200": (
        "far.m",
        "Vertex 1 1e200 0 0\nVertex 2 0 1e200 0\nVertex 3 0 0 1e200\nFace 1 1 2 3\n",
        "far.m",
    ),
    "a .m of unknown vertices": ("ids.m", "Vertex 1 0 0 0\nFace 1 1 2 3\n", "vertex id 2"),
    "an empty .obj": ("empty.obj", "", "empty.obj"),
    "binary .ply": ("garbage.ply", "\x00\x01\x02 not a ply", "garbage.ply"),
}


@pytest.mark.parametrize("case", FILE_CASES)
def test_a_bad_scene_or_mesh_file_is_refused_by_load_scene(system, case):
    file, text, reason = FILE_CASES[case]
    path = text
    if file is not None:
        path = str(system.folder / file)
        pathlib.Path(path).write_text(text)
    answer = system.client.call(
        LoadScene, topics.LOAD_SCENE, LoadScene.Request(path=path), check=False
    )
    assert not answer.success and reason in one_line(answer.message), answer.message
    assert answer.vertex_count == 36 and list(answer.experiments) == EXPERIMENTS
    system.unchanged()


# -- the command line -------------------------------------------------------------------------

CLI_CASES = {
    "pin -1": (["pin", "-1"], "vertex -1"),
    "pin 2^32": (["pin", "4294967296"], "vertex 4294967296"),
    "pin a word": (["pin", "corner"], "corner"),
    "pin --dof w": (["pin", "3", "--dof", "w"], "dof"),
    "drag 2^32 + 10": (["drag", "4294967306", "0", "0", "1"], "vertex 4294967306"),
    "drag -3": (["drag", "-3", "0", "0", "1"], "vertex -3"),
    "drag to nan": (["drag", "3", "nan", "0", "1"], "finite"),
    "set .inf iterations": (["set", "cg_max_iterations", ".inf"], "cg_max_iterations"),
    "set 1e23 iterations": (["set", "cg_max_iterations", "99999999999999999999999"], "cg_max"),
    "set a broken list": (["set", "time_step", "[1,"], "time_step"),
    "set gravity '123'": (["set", "gravity", "'123'"], "gravity"),
    "set an unknown name": (["set", "stiffness", "5"], "unknown parameter"),
    "get an unknown name": (["get", "stiffness"], "unknown parameter"),
    "timeout -1": (["--timeout", "-1", "status"], "timeout"),
    "timeout nan": (["--timeout", "nan", "status"], "timeout"),
    "launch on 0 sim nodes": (["launch", "cylinder_drop", "--sim-nodes", "0"], "--sim-nodes"),
    "launch a part it lacks": (
        ["launch", "cylinder_drop", "--headless", "--sim-nodes", "2", "--only", "sim5"],
        "needs --sim-nodes 6",
    ),
    "sweep a setting": (["sweep", "cylinder_drop", "time_step=0.1,0.2"], "not an experiment"),
    "sweep an empty value": (["sweep", "cylinder_drop", "membrane_stiffness=1,,2"], "empty value"),
    "sweep a negative stiffness": (
        ["sweep", "cylinder_drop", "membrane_stiffness=-1", "--duration", "0.1"],
        "membrane_stiffness = -1",
    ),
}


@pytest.mark.parametrize("case", CLI_CASES)
def test_the_command_line_refuses_bad_input_in_one_line(system, case, capsys):
    argv, reason = CLI_CASES[case]
    code = _run_cli(argv)
    err = capsys.readouterr().err.strip()
    assert code in (1, 2), (code, err)
    assert reason in err.splitlines()[-1] and "Traceback" not in err, err
    system.unchanged()


def _run_cli(argv) -> int:
    try:
        return cli.main(argv)
    except SystemExit as exit:  # argparse's own refusals
        return exit.code


def test_a_second_system_on_the_same_domain_is_refused(system):
    scene = system.folder / "probe_scene.yaml"
    code, err = _run_process(["launch", str(scene), "--headless"])
    assert code == 2 and "an ITS system already runs on ROS_DOMAIN_ID" in err, err
    assert "its launch, pid" in err  # this machine's lock, at once
    assert "Traceback" not in err
    system.unchanged()


RECORDING_CASES = {
    "info of a missing file": (["info", "missing.mcap"], "cannot read"),
    "info of a text file": (["info", "notes.mcap"], "not an MCAP file"),
    "info of an empty file": (["info", "empty.mcap"], "is empty"),
    "info of a cut file": (["info", "cut.mcap"], "truncated"),
    "info of a flipped byte": (["info", "flipped.mcap"], "damaged at byte"),
    "resim of a flipped byte": (["resim", "flipped.mcap"], "damaged at byte"),
    "resim of a cut file": (["resim", "cut.mcap"], "truncated"),
    "replay of a flipped byte": (["replay", "flipped.mcap"], "damaged at byte"),
    "replay of a text file": (["replay", "notes.mcap"], "not an MCAP file"),
    "recover onto itself": (["recover", "good.mcap", "good.mcap"], "being recovered"),
    "recover into a folder": (["recover", "good.mcap", "."], "is a folder"),
    "recover to a missing folder": (["recover", "good.mcap", "no/x.mcap"], "does not exist"),
    "recover a text file": (["recover", "notes.mcap", "out.mcap"], "not an MCAP file"),
    "recover a missing file": (["recover", "missing.mcap", "out.mcap"], "cannot read"),
}


@pytest.fixture(scope="module")
def recordings(system):
    """Damaged copies of the session's recording so far, in the case's folder."""
    folder = system.folder / "recordings"
    folder.mkdir()
    # the recorder is still writing: its file so far is a cut file; recover makes a good one
    cut = (folder / "cut.mcap").write_bytes(system.recording.read_bytes()) and folder / "cut.mcap"
    bag.recover(cut, folder / "good.mcap")
    good = (folder / "good.mcap").read_bytes()
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    (folder / "flipped.mcap").write_bytes(bytes(flipped))
    (folder / "notes.mcap").write_text("not a recording\n")
    (folder / "empty.mcap").write_bytes(b"")
    return folder


@pytest.mark.parametrize("case", RECORDING_CASES)
def test_a_bad_recording_is_refused_in_one_line(system, recordings, case, capsys, monkeypatch):
    argv, reason = RECORDING_CASES[case]
    monkeypatch.chdir(recordings)
    before = {p.name: p.stat().st_size for p in recordings.iterdir()}
    if argv[0] == "replay":  # a node of its own: run it as `its replay` runs
        code, err = _run_process(argv)
    else:
        code = _run_cli(argv)
        err = capsys.readouterr().err.strip()
    assert code in (1, 2), (code, err)
    assert reason in err.splitlines()[-1] and "Traceback" not in err, err
    assert {p.name: p.stat().st_size for p in recordings.iterdir()} == before  # nothing written
    system.unchanged()


def _run_process(argv):
    its = os.path.join(os.path.dirname(sys.executable), "its")
    result = subprocess.run([its, *argv], capture_output=True, text=True, timeout=60)
    return result.returncode, result.stderr.strip()


# -- valid values that make the simulation blow up --------------------------------------------


def test_a_diverging_experiment_is_reported_and_no_reader_dies(system):
    """Explicit Euler with a fixed large step and a stiff drag: the experiments diverge (forces
    overflow to inf and NaN). It is reported as diverged, the analysis node keeps colouring it, the
    recorder keeps recording, and a reset brings the scene back."""
    from its_msgs.msg import ForceHistogram

    client = system.client
    histograms = []
    subscription = client.node.create_subscription(
        ForceHistogram, topics.histogram("springs"), histograms.append, FRAMES
    )
    states = []
    watch = client.node.create_subscription(
        ExperimentState, topics.state("springs"), states.append, FRAMES
    )
    try:
        client.set_parameter("integrator", "explicit")
        client.set_parameter("adaptive", "false")
        client.call(*_drag(vertex=35, x=1.5, y=1.5, z=2.0, stiffness=5000.0))  # stretch it
        assert client.spin_until(lambda: any(s.diverged for s in states), 20.0), "no divergence"
        seen = len(histograms)
        assert client.spin_until(lambda: len(histograms) > seen + 5, 20.0), "no histograms"
        system.alive()
    finally:
        client.node.destroy_subscription(subscription)
        client.node.destroy_subscription(watch)
        client.call(Drag, topics.DRAG, Drag.Request(grab=False), check=False)
        for name in ("integrator", "adaptive"):
            client.set_parameter(name, system.before[name])
        client.call(Trigger, topics.trigger("reset"))
    # the frames sent after the reset: a new, volatile subscription gets only those (a latched
    # one gets the diverged frames before it first, and may stop at one of them)
    after = {}
    fresh = [
        client.node.create_subscription(
            ExperimentState, topics.state(e), lambda m: after.setdefault(m.experiment, m), FRAMES
        )
        for e in EXPERIMENTS
    ]
    try:
        assert client.spin_until(lambda: len(after) == len(EXPERIMENTS), 20.0), "no frame"
    finally:
        for sub in fresh:
            client.node.destroy_subscription(sub)
    assert not any(s.diverged for s in after.values()), after
    system.unchanged()
