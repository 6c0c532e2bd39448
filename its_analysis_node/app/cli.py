"""`its`: the user's hand on a running ITS system (there is no `ros2` command here).

Every subcommand has --help. Errors are one line on stderr and a non-zero exit code:
1 for a refused or failed request, 2 for bad usage or input.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import math
import os
import pathlib
import sys
import tempfile
import textwrap

from its_sim_node.errors import ITSError, UsageError
from its_sim_node.physics.threads import cores
from its_sim_node.ros import topics
from its_sim_node.scene.options import add_run_arguments, sim_node_count

from its_sim_node.recording.stores import STORES

from ..data.names import PER_FRAME as PER_FRAME_NAMES
from ..data.names import PER_VERTEX as PER_VERTEX_NAMES
from ..data.names import PLOTTED as PLOT_WHATS
from ..ui.options import add_ui_arguments

EPILOG = """\
examples:
  its launch cylinder_drop                 run a shipped scene (real time, until Ctrl-C)
  its launch sheet_on_sphere --headless --duration 3 --fast
  its pause; its pin 12 --dof z; its play  remove z from vertex 12 in every experiment
  its drag 120 0.5 0.5 1.2                 pull vertex 120 toward (0.5, 0.5, 1.2) m
  its set experiments.stiff.bending_stiffness 500
  its status
"""


VERTEX_LIMIT = 2**32  # vertex indices travel as uint32
LAUNCHED = ("sim", "analysis", "recorder", "viewer", "ui")  # the processes of `its launch`


def _vertex(text: str) -> int:
    """A vertex index as argparse reads it: an integer 0 <= v < 2^32 (the node says whether
    the mesh has it)."""
    try:
        vertex = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"vertex {text!r} is not an integer") from None
    if not 0 <= vertex < VERTEX_LIMIT:
        raise argparse.ArgumentTypeError(f"vertex {vertex} must be >= 0 and < 2^32")
    return vertex


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text} must be finite")
    return value


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value


def _seconds(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"timeout {text} must be > 0 seconds")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="its",
        description="Interactive Thin Shells: run, drive and inspect simulations.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--timeout",
        type=_seconds,
        default=5.0,
        help="seconds to wait for the simulation to answer (default 5)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "launch",
        help="start the nodes of a session",
        description=(
            "Start the simulation node (and the others asked for) as separate processes, prefix "
            "their output with their names, stop all of them on Ctrl-C or when one ends. Exits "
            "non-zero and names the process when one dies."
        ),
    )
    p.add_argument("scene", help="scene file or shipped scene name (its scenes lists them)")
    p.add_argument("--headless", action="store_true", help="start no viewer")
    add_run_arguments(p)
    p.add_argument("--record", metavar="FILE.mcap", help="record the session to an MCAP file")
    p.add_argument(
        "--store",
        choices=list(STORES),
        default="full",
        help="what --record keeps of each state: full, no-forces or packed (its record --help)",
    )
    p.add_argument(
        "--ui",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="start the interaction page's bridge and print its URL (default: when there is a "
        "display and not --headless)",
    )
    add_ui_arguments(p, prefix="ui-")
    p.add_argument(
        "--rerun",
        nargs="+",
        metavar="MODE",
        help="Rerun view: spawn (a viewer; the default without --headless), save FILE.rrd, "
        "or serve (gRPC)",
    )
    p.add_argument(
        "--sim-nodes",
        type=sim_node_count,
        default=1,
        metavar="N",
        help="share the experiments among N simulation nodes stepping in lock step (processes "
        "sim, sim1, ..., sim<N-1>; experiment i is stepped by node i mod N)",
    )
    p.add_argument(
        "--only",
        nargs="+",
        metavar="NODE",
        help="start only these of the session's processes on this host ("
        + ", ".join(LAUNCHED)
        + ", and sim1 ... with --sim-nodes): give every host the same command with its own "
        "--only; the simulation waits for the others wherever they run (README, Running on "
        "several machines)",
    )

    for name, text in (
        ("sim", "run the simulation node alone"),
        ("record", "record every ITS topic to an MCAP file"),
        ("replay", "republish a recording with its timing"),
        ("analysis", "run the analysis node (histograms, cache) alone"),
        ("view", "show a session in Rerun (spawn, save an .rrd, or serve)"),
        ("ui", "the interaction page: pull and pin the shell with the mouse, in a browser"),
    ):
        p = sub.add_parser(name, help=text, add_help=False)
        p.add_argument("args", nargs=argparse.REMAINDER)

    for name, text in (
        ("play", "resume stepping"),
        ("pause", "stop stepping"),
        ("step", "advance exactly one frame (pauses first)"),
        ("reset", "return to the scene's initial conditions"),
    ):
        sub.add_parser(name, help=text, description=text.capitalize() + ".")

    p = sub.add_parser(
        "pin",
        help="pin or unpin a vertex in every experiment",
        description=(
            "Remove degrees of freedom of a vertex in every experiment (thesis 4.2.2; allowed "
            "while running too), or with --off release them."
        ),
    )
    p.add_argument("vertex", type=_vertex, help="vertex index")
    p.add_argument(
        "--dof",
        default="xyz",
        help="removed directions: any of x, y, z (default xyz, fully pinned)",
    )
    p.add_argument("--off", action="store_true", help="unpin instead")

    p = sub.add_parser(
        "drag",
        help="pull a vertex toward a point with the drag spring",
        description="Grab a vertex with a zero-rest-length spring toward "
        "X Y Z [m]; again with the same vertex moves the target.",
    )
    p.add_argument("vertex", type=_vertex, help="vertex index")
    for axis in "xyz":
        p.add_argument(axis, type=_finite, help=f"target {axis} [m]")
    p.add_argument(
        "--experiment", default="", help="experiment the target is given in (default: the first)"
    )
    p.add_argument(
        "--stiffness",
        type=_finite,
        default=0.0,
        help="spring constant [N/m] (default: the drag_stiffness parameter)",
    )
    sub.add_parser(
        "release", help="let go of the dragged vertex", description="Release the drag spring."
    )

    p = sub.add_parser(
        "set",
        help="set a parameter",
        description=(
            "Set a parameter of the simulation node; VALUE is read as YAML (5, 0.01, true, "
            "[0, 0, -9.81], spring). An invalid value is refused with the reason."
        ),
    )
    p.add_argument(
        "name", help="parameter name, e.g. time_step or experiments.NAME.membrane_stiffness"
    )
    p.add_argument("value")
    p = sub.add_parser(
        "get",
        help="show parameters",
        description=("Show one parameter, or all of them with their descriptions."),
    )
    p.add_argument("name", nargs="?")

    p = sub.add_parser(
        "info",
        help="what a recording holds",
        description="Topics, message counts, duration, experiments and their parameter history.",
    )
    p.add_argument("file")
    p = sub.add_parser(
        "recover",
        help="rewrite a truncated recording into a valid file",
        description="Keep every complete record of IN (e.g. after kill -9) and write a valid "
        "MCAP file OUT.",
    )
    p.add_argument("input")
    p.add_argument("output")
    p = sub.add_parser(
        "export",
        help="a recording as tables and arrays for other tools",
        description="Write a recording's per-frame figures, parameters and interactions, and "
        "each experiment's vertices (positions, velocities, recorded forces) over its frames, "
        "into DIR as Parquet, CSV or NumPy npz files (its_analysis_node.Recording gives the "
        "same in Python).",
    )
    p.add_argument("file")
    p.add_argument("--to", required=True, metavar="DIR", help="folder to write into")
    p.add_argument(
        "--format", default="parquet", choices=("parquet", "csv", "npz"), help="default parquet"
    )
    p = sub.add_parser(
        "plot",
        help="a recording's figure or a vertex's force over time, every experiment on one plot",
        description="Draw a per-frame figure of a recording (time_step, cg_iterations, "
        "kinetic_energy, ...) or, with --vertex, one vertex's force, height or speed over "
        "simulated time, every experiment (or those named) on one figure, into a PNG.",
    )
    p.add_argument("file")
    p.add_argument("what", help="one of: " + ", ".join(PLOT_WHATS))
    p.add_argument("--experiment", action="append", help="only this one (again for more)")
    p.add_argument("--vertex", type=_vertex, help="the vertex of a force, height or speed")
    p.add_argument("--out", help="the PNG to write (default FILE-WHAT.png beside FILE)")
    p = sub.add_parser(
        "resim",
        help="re-run a recording and report its deviation",
        description="Re-run the recorded scene with the recorded interactions and report the "
        "largest deviation from the recorded positions (0 on the same machine: the simulation "
        "is deterministic).",
    )
    p.add_argument("file")
    p.add_argument(
        "--to",
        metavar="OUT.mcap",
        help="also write the recording again with the re-simulation's forces in every state "
        "(what --store no-forces left out; a packed recording's states unpacked)",
    )
    sub.add_parser(
        "status",
        help="per experiment: frame, time, step, CG, divergence",
        description="Print one line per experiment from its latest state.",
    )
    sub.add_parser("scenes", help="list the shipped scenes", description="List scenes/*.yaml.")
    p = sub.add_parser(
        "parameters",
        help="every parameter a scene has: unit, allowed values, meaning",
        description="List every parameter name (experiments.<experiment>.* once per "
        "experiment, colliders.<collider>.* once per collider) with its unit, allowed values "
        "and meaning; no simulation needs to run. `its get` shows a running one's values.",
    )
    p.add_argument("--markdown", action="store_true", help="as the README's Markdown table")
    p = sub.add_parser(
        "sweep",
        help="every combination of experiment parameters, run and summarised",
        description=textwrap.fill(
            "Run every combination of the given experiment parameter values (the "
            "scene's first experiment, or --base, with each combination) and write per run its "
            "parameters, frames, steps, CG iterations, divergence and final energy as a table and "
            "a plot, with a progress bar. --engine ros (the default): the combinations are the "
            "experiments of one recorded session, over --sim-nodes simulation nodes in lock step "
            "(at most 256). --engine dask: each combination is its own headless run, a Dask task "
            "on a local process pool (--workers) or a cluster (--scheduler), any number of them, "
            "results streamed into CSV and Parquet as they finish.",
            width=79,
        ),
        epilog="examples:\n  its sweep sheet_on_sphere membrane_stiffness=500,2000,8000 "
        "bending_model=spring,discrete_shells --duration 2\n  its sweep sheet_corner_pin "
        "membrane_stiffness=1000,2000,4000 bending_stiffness=0.01,0.02 --engine dask "
        "--figure height:0",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", help="scene file or shipped scene name")
    p.add_argument("axes", nargs="+", metavar="NAME=V1,V2,...", help="an experiment parameter")
    p.add_argument(
        "--duration",
        type=_seconds,
        default=None,
        help="simulated seconds (default: the scene's duration)",
    )
    p.add_argument(
        "--sim-nodes",
        type=sim_node_count,
        default=1,
        metavar="N",
        help="simulation nodes to spread the experiments over (default 1)",
    )
    p.add_argument(
        "--base", default=None, help="the experiment the sweep varies (default: the first)"
    )
    p.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    p.add_argument(
        "--engine",
        choices=("ros", "dask"),
        default="ros",
        help="ros: one session in lock step (default); dask: independent headless runs",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="dask: the scheduler to run on (tcp://HOST:8786, or tls://... with Dask's TLS "
        "configuration); default a local process pool",
    )
    p.add_argument(
        "--workers",
        type=_positive,
        metavar="N",
        help="dask, local pool: worker processes (default one per core)",
    )
    p.add_argument(
        "--chunk",
        type=_positive,
        metavar="N",
        help="dask: runs per task (default: about 2 s of work each)",
    )
    p.add_argument(
        "--figure",
        action="append",
        default=[],
        metavar="NAME[:VERTEX]",
        help="a column of each run's last frame's figure (besides those the scene's figures: "
        "list names): "
        + ", ".join(PER_FRAME_NAMES)
        + ", or VERTEX's "
        + ", ".join(f"{n}:VERTEX" for n in PER_VERTEX_NAMES)
        + " (again for more)",
    )
    p.add_argument(
        "--record-runs",
        choices=list(STORES),
        metavar="STORE",
        help="dask: write every run's recording into OUT/SCENE-runs/ keeping "
        + ", ".join(STORES)
        + " (its record --store)",
    )

    p = sub.add_parser(
        "demo",
        help="run the default scene headless and write its outputs",
        description="What `make demo` runs.",
    )
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--scene", default="cylinder_drop", help="scene (default cylinder_drop)")
    return parser


# commands that only send requests through a ros.client.Client and print the answers
REQUESTS = {"play", "pause", "step", "reset", "pin", "drag", "release", "set", "get", "status"}


def main(argv=None) -> int:
    """The `its` command (argv: its arguments; None: the process's, as the script). Run as the
    script, a request command ends the process when it has printed, without Python's
    finalisation: the DDS participant's teardown there costs about a second."""
    if argv is not None:
        return _run(argv)
    argv = sys.argv[1:]
    code = _run(argv)
    if argv[:1] and argv[0] in REQUESTS:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _run(argv) -> int:
    if argv[:1] == ["sim"]:
        from its_sim_node.ros.node import main as sim_main

        return sim_main(argv[1:])
    if argv[:1] == ["record"]:
        from its_sim_node.recording.recorder import main as record_main

        return record_main(argv[1:])
    if argv[:1] == ["replay"]:
        from its_sim_node.recording.replayer import main as replay_main

        return replay_main(argv[1:])
    if argv[:1] == ["analysis"]:
        from ..nodes.analysis import main as analysis_main

        return analysis_main(argv[1:])
    if argv[:1] == ["ui"]:
        from ..ui.bridge import main as ui_main

        return ui_main(argv[1:])
    if argv[:1] == ["view"]:
        from ..nodes.viewer import main as view_main

        return view_main(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except ITSError as error:
        # a request the simulation refused or did not answer: 1; bad usage or input: 2
        from its_sim_node.ros.client import ClientError

        print(f"its {args.command}: {error}", file=sys.stderr)
        return 1 if isinstance(error, ClientError) else 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # its output piped into `head`, say, which has read enough
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _launch_specs(args) -> list:
    """The processes of a session: the simulation and the analysis node, the recorder and
    the Rerun bridge when asked for."""
    from its_sim_node.scene.spec import resolve_path

    from .launcher import ProcessSpec

    scene = str(resolve_path(args.scene))
    rerun = getattr(args, "rerun", None)
    if rerun is None and not args.headless:
        if _display():
            rerun = ["spawn"]
        else:
            print(
                "its launch: no display, so no Rerun viewer; --rerun save FILE.rrd or "
                "--rerun serve show the session elsewhere",
                file=sys.stderr,
            )
    rerun = rerun or []
    if rerun:
        if (
            rerun[0] not in ("spawn", "save", "serve")
            or (rerun[0] == "save") != (len(rerun) == 2)
            or len(rerun) > 2
        ):
            raise UsageError(f"--rerun {' '.join(rerun)}: use spawn, save FILE.rrd or serve")
        if rerun[0] == "spawn" and args.headless:
            raise UsageError("--rerun spawn starts a viewer; --headless allows save or serve")
    module = [sys.executable, "-m", "its_analysis_node.app.cli"]
    run = []
    if args.duration is not None:
        run += ["--duration", str(args.duration)]
    if args.fast:
        run.append("--fast")
    if getattr(args, "speed", 1.0) != 1.0:
        run += ["--speed", str(args.speed)]
    if args.paused:
        run.append("--paused")
    count = getattr(args, "sim_nodes", 1)
    sim = [*module, "sim", scene, *run]
    if args.duration is not None:
        sim.append("--exit-at-end")
    if count > 1:
        sim += ["--sim-nodes", str(count)]
    specs = [ProcessSpec("analysis", [*module, "analysis"])]
    nodes = ["its_analysis"]
    if getattr(args, "record", None):
        specs.append(
            ProcessSpec(
                "recorder",
                [*module, "record", args.record, "--store", getattr(args, "store", "full")],
            )
        )
        nodes.append("its_recorder")
    if rerun:
        view = [*module, "view", f"--{rerun[0]}", *rerun[1:]]
        specs.append(ProcessSpec("viewer", view))
        nodes.append("its_viewer")
    ui = getattr(args, "ui", None)
    if ui is None:
        ui = "ui" in (getattr(args, "only", None) or ()) or (_display() and not args.headless)
    if ui:
        where = ["--host", args.ui_host, "--port", str(args.ui_port)]
        where += ["--token", args.ui_token] if getattr(args, "ui_token", None) else []
        specs.append(ProcessSpec("ui", [*module, "ui", *where, "--ws-port", str(args.ui_ws_port)]))
    # no frame before all listen; at the end it stops first, so the others get all it sent
    specs.append(ProcessSpec("sim", [*sim, "--wait-for", *nodes], stops_first=True))
    for part in range(1, count):  # the others of --sim-nodes (ros/parts.py)
        argv = [*module, "sim", scene, *run, "--part", str(part), "--sim-nodes", str(count)]
        specs.append(ProcessSpec(f"sim{part}", argv, stops_first=True))
    only = getattr(args, "only", None)
    if only:
        missing = [name for name in only if name not in {s.name for s in specs}]
        if missing:
            needs = {
                "recorder": "--record FILE.mcap",
                "viewer": "--rerun save FILE.rrd or --rerun serve",
                "ui": "--ui",
            }
            name = missing[0]
            if name.startswith("sim") and name[3:].isdigit():
                needs[name] = f"--sim-nodes {int(name[3:]) + 1} or more"
            allowed = ", ".join(s.name for s in specs)
            raise UsageError(
                f"--only {name}: this session has no {name}; it needs "
                f"{needs.get(name, 'another option')} (this one has {allowed})"
            )
        specs = [s for s in specs if s.name in only]
    sims = [s for s in specs if s.name.startswith("sim")]
    threads = getattr(args, "threads", None)
    if threads is None:  # the cores the other processes leave, shared by the simulation nodes
        threads = max(1, (cores() - (len(specs) - len(sims))) // max(1, len(sims)))
    for spec in sims:
        spec.argv[len(module) + 2 : len(module) + 2] = ["--threads", str(threads)]
    return specs


def _display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


DISCOVERY = 1.0  # [s] how long `its launch` looks for a running ITS system on its domain


@contextlib.contextmanager
def _one_system_per_domain():
    """Hold this machine's lock on the ROS domain while a system runs, and refuse to start a
    second one: two systems on one domain mix their topics, services and recordings without a
    word. The lock (a file the kernel unlocks when its holder dies) settles it on this machine
    at once; a simulation node on another machine is looked for by discovery, for DISCOVERY."""
    from its_sim_node.ros.client import NODE, Client, ClientError

    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    other = f"ROS_DOMAIN_ID={(int(domain) + 1) % 102 if domain.isdigit() else 1}"
    path = pathlib.Path(tempfile.gettempdir()) / f"its-ros-domain-{domain}.lock"
    with open(path, "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            holder = lock.read().strip() or "another process"
            raise UsageError(
                f"an ITS system already runs on ROS_DOMAIN_ID {domain} (its launch, pid "
                f"{holder}); stop it, or start this one on another domain: {other} its launch ..."
            ) from None
        with Client("its_launch_check", timeout=5.0) as client:
            found = client.spin_until(lambda: NODE in client.node.get_node_names(), DISCOVERY)
            if found:
                try:  # alive, not the memory of one killed a moment ago
                    client.list_parameters()
                except ClientError:
                    found = False
        if found:
            raise UsageError(
                f"an ITS system already runs on ROS_DOMAIN_ID {domain} (node {NODE}, on another "
                f"machine); stop it, or start this one on another domain: {other} its launch ..."
            )
        lock.seek(0)
        lock.truncate()
        lock.write(str(os.getpid()))
        lock.flush()
        yield


def cmd_launch(args) -> int:
    from .launcher import Launcher

    specs = _launch_specs(args)
    if not any(s.name == "sim" for s in specs):  # joining a system whose simulation runs elsewhere
        return Launcher(specs).run()
    with _one_system_per_domain():
        return Launcher(specs).run()


def _trigger(name: str):
    def run(args) -> int:
        from std_srvs.srv import Trigger

        from its_sim_node.ros.client import Client

        with Client(timeout=args.timeout) as client:
            print(client.call(Trigger, topics.trigger(name)).message)
        return 0

    return run


def cmd_pin(args) -> int:
    from its_msgs.srv import PinVertex

    from its_sim_node.ros.client import Client
    from its_sim_node.scene.text import parse_dof

    mask = 0 if args.off else parse_dof(args.dof)
    with Client(timeout=args.timeout) as client:
        print(
            client.call(
                PinVertex,
                topics.PIN,
                PinVertex.Request(vertex=args.vertex, dof_mask=mask, pin=not args.off),
            ).message
        )
    return 0


def cmd_drag(args) -> int:
    from geometry_msgs.msg import Point

    from its_msgs.srv import Drag

    from its_sim_node.ros.client import Client

    with Client(timeout=args.timeout) as client:
        request = Drag.Request(
            grab=True,
            vertex=args.vertex,
            experiment=args.experiment,
            target=Point(x=args.x, y=args.y, z=args.z),
            stiffness=args.stiffness,
        )
        print(client.call(Drag, topics.DRAG, request).message)
    return 0


def cmd_release(args) -> int:
    from its_msgs.srv import Drag

    from its_sim_node.ros.client import Client

    with Client(timeout=args.timeout) as client:
        print(client.call(Drag, topics.DRAG, Drag.Request(grab=False)).message)
    return 0


def cmd_set(args) -> int:
    from its_sim_node.ros.client import Client

    with Client(timeout=args.timeout) as client:
        client.set_parameter(args.name, args.value)
        value = client.get_parameters([args.name])[args.name]
    print(f"{args.name} = {value}")
    return 0


def cmd_get(args) -> int:
    from its_sim_node.ros.client import Client, ClientError

    with Client(timeout=args.timeout) as client:
        names = client.list_parameters()
        if args.name:
            if args.name not in names:
                raise ClientError(f"unknown parameter {args.name!r}; `its get` lists them")
            names = [args.name]
        values = client.get_parameters(names)
        descriptors = client.describe(names)
    width = max(len(n) for n in names)
    for name in names:
        d = descriptors[name]
        note = f"  # {d.description}" if d.description else ""
        note += " (read-only)" if d.read_only else ""
        print(f"{name.ljust(width)}  {values[name]}{note}")
    return 0


def cmd_status(args) -> int:
    from its_sim_node.ros.client import Client

    with Client(timeout=args.timeout) as client:
        topology = client.topology()
        health = client.health()
        experiments = list(topology.experiments)
        absent = {}  # experiment -> why it has no state: its part is gone
        for status in health:
            values = {v.key: v.value for v in status.values}
            if status.level == status.ERROR and "steps" in values:
                part = status.name.split("part ", 1)[-1]
                absent.update(
                    {name: f"no state: {part} is gone" for name in values["steps"].split(",")}
                )
        states = client.latest_states([e for e in experiments if e not in absent])
    held = any(s.name.endswith(": session") and s.message.startswith("held") for s in health)
    print(
        f"{'experiment':16s} {'frame':>7s} {'time [s]':>9s} {'step [s]':>10s} "
        f"{'requested':>10s} {'CG it':>6s} {'residual':>9s}  state"
    )
    for name in experiments:
        if name in absent:
            blank = " ".join(f"{'-':>{width}s}" for width in (7, 9, 10, 10, 6, 9))
            print(f"{name:16s} {blank}  {absent[name]}")
            continue
        s = states[name]
        flags = ["held" if held else "paused" if s.paused else "running"]
        if s.diverged:
            flags.append("DIVERGED")
        if not s.cg_converged:
            flags.append("CG not converged")
        if s.rejected_step_count:
            flags.append(f"{s.rejected_step_count} steps rejected")
        if s.session != topology.session:
            flags.append(f"OF ANOTHER ITS SYSTEM ({s.session}): two share this ROS domain")
        print(
            f"{name:16s} {s.frame:7d} {s.sim_time:9.3f} {s.time_step:10.3g} "
            f"{s.requested_time_step:10.3g} {s.cg_iterations:6d} {s.cg_residual:9.2e}  "
            f"{', '.join(flags)}"
        )
    print(f"session {topology.session}")
    levels = {0: "ok", 1: "WARNING", 2: "ERROR", 3: "STALE"}
    for status in health:  # the simulation's account of its parts and readers (ros/health.py)
        level = levels.get(int.from_bytes(status.level, "little"), "?")
        print(f"{level:7s}  {status.name}: {status.message}")
    return 0


def cmd_info(args) -> int:
    from its_sim_node.recording.info import info

    print(info(args.file))
    return 0


def cmd_export(args) -> int:
    from ..data.export import export

    for path in export(args.file, args.to, args.format):
        print(f"its export: wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def cmd_plot(args) -> int:
    from ..data.plot import plot

    source = pathlib.Path(args.file)
    out = args.out or source.with_name(f"{source.stem}-{args.what}.png")
    written = plot(args.file, args.what, out, experiments=args.experiment, vertex=args.vertex)
    print(f"its plot: wrote {written}")
    return 0


def cmd_recover(args) -> int:
    from its_sim_node.recording.bag import recover

    counts = recover(
        args.input,
        args.output,
        progress=lambda n: print(f"its recover: {n} messages", file=sys.stderr),
    )
    for damage in counts["damage"]:
        print(f"its recover: skipped the damaged record {damage}", file=sys.stderr)
    if not counts["complete"]:
        print(
            f"its recover: {args.input} ends early, at byte {counts['end']} (nothing after its "
            "last whole record could be read)",
            file=sys.stderr,
        )
    span = 0.0 if counts["first"] is None else (counts["last"] - counts["first"]) / 1e9
    print(
        f"its recover: {counts['messages']} messages ({span:.2f} s) and "
        f"{counts['attachments']} attachments written to {args.output}"
    )
    return 0


def cmd_resim(args) -> int:
    from its_sim_node.physics import threads
    from its_sim_node.recording import bag, schemas
    from its_sim_node.recording.resim import progress_printer, resim

    threads.configure()  # as the simulation node stepped: experiments side by side
    report = resim(args.file, progress=progress_printer("its resim"), to=args.to)
    for line in schemas.described(bag.summarize(args.file)["differences"]):
        print(f"its resim: note: written by an earlier ITS: {line}", file=sys.stderr)
    print(
        f"its resim: {report.frames} frames compared; largest deviation "
        f"{report.deviation:.3g} m (frame {report.worst_frame})"
    )
    if report.ignored:
        print(
            f"its resim: the recording also holds {len(report.ignored)} other ITS session(s) "
            f"({', '.join(report.ignored)}: two systems shared its ROS domain); re-simulated "
            "the first recorded, only",
            file=sys.stderr,
        )
    if report.skipped:
        unwritten = f"; {args.to} not written" if args.to else ""
        print(f"its resim: stopped early: {report.skipped}{unwritten}", file=sys.stderr)
        return 1
    if args.to:
        print(f"its resim: wrote {args.to}, every state with the re-simulation's forces")
    return 0 if report.deviation == 0.0 else 1


def cmd_parameters(args) -> int:
    from .reference import parameter_table

    print(parameter_table(markdown=args.markdown))
    return 0


def cmd_scenes(args) -> int:
    import yaml

    from its_sim_node.scene.spec import SCENES_DIR

    for path in sorted(SCENES_DIR.glob("*.yaml")):
        data = yaml.safe_load(path.read_text()) or {}
        print(f"{path.stem:20s} {data.get('description', '')}")
    return 0


def cmd_sweep(args) -> int:
    from its_sim_node.scene.spec import load_scene, resolve_path

    from . import sweep

    scene = resolve_path(args.scene)
    axes = sweep.parse_axes(args.axes)
    duration = args.duration or load_scene(scene).duration
    if not duration:
        raise UsageError(f"{scene.name} has no duration; give --duration T (simulated seconds)")
    if args.engine == "dask":
        return _sweep_dask(args, scene, axes, duration)
    given = [f"--{o.replace('_', '-')}" for o in DASK_ONLY if getattr(args, o)]
    if given:
        raise UsageError(f"{', '.join(given)}: only with --engine dask")
    result = sweep.run(  # its launch refuses a second system on the domain
        scene,
        axes,
        duration=duration,
        out=pathlib.Path(args.out),
        sim_nodes=args.sim_nodes,
        base=args.base,
        figures=[sweep.parse_figure(text) for text in args.figure],
    )
    print(sweep.table(result["rows"], axes, extra=[f.column for f in result["figures"]]))
    print(
        f"its sweep: {len(result['rows'])} experiments; table {result['csv']}, plot "
        f"{result['png']}, recording {result['mcap']} (its info, its resim), scene {result['yaml']}"
    )
    return 0


DASK_ONLY = ("scheduler", "workers", "chunk", "record_runs")
SHOWN_ROWS = 64  # runs whose table `its sweep --engine dask` prints in full


def _sweep_dask(args, scene, axes, duration) -> int:
    from . import sweep, sweep_dask

    if args.sim_nodes != 1:
        raise UsageError("--sim-nodes is the ros engine's; --engine dask takes --workers")
    if args.scheduler and args.workers:
        raise UsageError("--workers sizes the local pool; a --scheduler has its own workers")
    figures = [sweep.parse_figure(text) for text in args.figure]
    result = sweep_dask.run(
        scene,
        axes,
        duration=duration,
        out=pathlib.Path(args.out),
        base=args.base,
        scheduler=args.scheduler,
        workers=args.workers,
        chunk=args.chunk,
        figures=figures,
        store=args.record_runs,
    )
    rows = result.get("rows")
    if rows is not None and len(rows) <= SHOWN_ROWS:
        print(sweep.table(rows, axes, extra=[f.column for f in result["figures"]]))
    rate = 60 * result["count"] / max(result["seconds"], 1e-9)
    made = [f"table {result['csv']} and {result['parquet']}"]
    if result["png"] is not None:
        made.append(f"plot {result['png']}")
    if result["runs"] is not None:
        made.append(f"recordings in {result['runs']}/ (its info, its resim)")
    print(
        f"its sweep: {result['count']} runs in {result['seconds']:.1f} s ({rate:.0f} runs/min); "
        + ", ".join(made)
    )
    return 0


def cmd_demo(args) -> int:
    from its_sim_node.scene.spec import load_scene, resolve_path

    from .launcher import Launcher

    spec = load_scene(resolve_path(args.scene))
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap, rrd = out / f"{spec.name}.mcap", out / f"{spec.name}.rrd"
    for stale in (mcap, rrd):
        stale.unlink(missing_ok=True)
    duration = spec.duration or 3.0
    launch = argparse.Namespace(
        scene=args.scene,
        duration=duration,
        fast=False,
        speed=0.25,  # a quarter of real time: the analysis node and the viewer keep up
        paused=False,
        headless=True,
        record=str(mcap),
        rerun=["save", str(rrd)],
    )
    print(
        f"its demo: {spec.name}: {spec.description}; {duration:g} s simulated at a quarter "
        "of real time, headless"
    )
    with _one_system_per_domain():
        code = Launcher(_launch_specs(launch)).run()
    if code != 0:
        return code
    print(
        f"\nits demo: recorded {mcap} ({mcap.stat().st_size / 1e6:.1f} MB) and "
        f"{rrd} ({rrd.stat().st_size / 1e6:.1f} MB)"
    )
    print(f"  open the Rerun view:      .venv/bin/rerun {rrd}")
    print(f"  what the recording holds: .venv/bin/its info {mcap}")
    print(
        f"  replay it:                .venv/bin/its replay {mcap}   (with its launch-free nodes:"
        " its analysis, its view --spawn)"
    )
    print(f"  re-simulate and compare:  .venv/bin/its resim {mcap}")
    return 0


COMMANDS = {
    "launch": cmd_launch,
    "play": _trigger("play"),
    "pause": _trigger("pause"),
    "step": _trigger("step"),
    "reset": _trigger("reset"),
    "pin": cmd_pin,
    "drag": cmd_drag,
    "release": cmd_release,
    "set": cmd_set,
    "get": cmd_get,
    "status": cmd_status,
    "scenes": cmd_scenes,
    "parameters": cmd_parameters,
    "demo": cmd_demo,
    "sweep": cmd_sweep,
    "info": cmd_info,
    "recover": cmd_recover,
    "export": cmd_export,
    "plot": cmd_plot,
    "resim": cmd_resim,
}

if __name__ == "__main__":
    sys.exit(main())
