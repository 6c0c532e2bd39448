"""`its launch`: processes started together, stopped together, a death named."""

import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from its_analysis_node.app.launcher import Launcher, ProcessSpec
from its_sim_node.ros.client import Client
from waiting import SYSTEM_DEADLINE, until

ITS = os.path.join(os.path.dirname(sys.executable), "its")


@pytest.fixture
def launched():
    """Start `its launch`; whatever a test leaves running is stopped afterwards."""
    started = []

    def launch(scene_file, *extra):
        process = subprocess.Popen(
            [ITS, "launch", str(scene_file), "--headless", *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        started.append(process)
        return process

    yield launch
    for process in started:
        _kill_tree(process)


def _kill_tree(process):
    try:
        tree = [psutil.Process(process.pid), *psutil.Process(process.pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return
    for p in tree:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    process.wait(timeout=10)


def _children(process, timeout=10.0):
    return until(
        lambda: psutil.Process(process.pid).children(),
        "a process the launcher started",
        timeout=timeout,
    )


def test_killing_a_node_makes_the_launcher_exit_nonzero_and_name_it(scene_file, launched):
    launcher = launched(scene_file)
    with Client("its_test_launch_probe", timeout=SYSTEM_DEADLINE) as client:
        client.topology()  # the sim is up
    children = _children(launcher)
    (sim,) = [c for c in children if " sim " in " ".join(c.cmdline()) + " "]
    sim.send_signal(signal.SIGKILL)
    output, _ = launcher.communicate(timeout=20)
    assert launcher.returncode == 1
    assert "its launch: sim died (signal 9)" in output
    assert "[sim]" in output  # its output was prefixed with its name


def test_ctrl_c_stops_every_node_cleanly(scene_file, launched):
    launcher = launched(scene_file)
    with Client("its_test_launch_probe2", timeout=15.0) as client:
        client.topology()
    children = _children(launcher)
    launcher.send_signal(signal.SIGINT)
    output, _ = launcher.communicate(timeout=20)
    assert launcher.returncode == 0, output
    assert not any(c.is_running() and c.status() != psutil.STATUS_ZOMBIE for c in children)


def test_a_scripted_run_ends_when_its_duration_is_reached(scene_file, launched):
    launcher = launched(scene_file, "--duration", "0.3", "--fast")
    output, _ = launcher.communicate(timeout=30)
    assert launcher.returncode == 0, output
    assert "duration 0.3 s reached at frame 30" in output


def test_launcher_stops_the_rest_when_one_process_fails(tmp_path):
    specs = [
        ProcessSpec("sleeper", [sys.executable, "-c", "import time; time.sleep(60)"]),
        ProcessSpec(
            "crasher", [sys.executable, "-c", "import sys; print('bad input'); sys.exit(3)"]
        ),
    ]
    log = tmp_path / "out.txt"
    with open(log, "w") as out:
        started = time.monotonic()
        code = Launcher(specs, out=out, grace=2.0).run()
    text = log.read_text()
    assert code == 1 and time.monotonic() - started < 10
    assert "[crasher] bad input" in text
    assert "its launch: crasher died (exit code 3); stopped the others" in text


def test_unknown_scene_is_one_clear_line():
    result = subprocess.run([ITS, "launch", "no_such_scene"], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.startswith("its launch: no_such_scene: no such scene file; shipped")


def test_only_starts_the_named_processes_and_refuses_one_the_session_lacks():
    """--only: the sim still waits for the nodes that run elsewhere; a process the options do
    not make is refused with the option it needs."""
    import argparse

    from its_analysis_node.app.cli import _launch_specs
    from its_sim_node.errors import UsageError

    def specs(**options):
        args = dict(scene="cylinder_drop", headless=True, duration=None, fast=False, paused=False)
        args.update(record=None, rerun=None, ui=None, only=None, ui_host="127.0.0.1")
        args.update(ui_port=0, ui_ws_port=0)
        args.update(options)
        return _launch_specs(argparse.Namespace(**args))

    (sim,) = specs(record="run.mcap", only=["sim"])
    assert sim.name == "sim" and sim.argv[-2:] == ["its_analysis", "its_recorder"]
    assert [s.name for s in specs(record="run.mcap", only=["recorder", "analysis"])] == [
        "analysis",
        "recorder",
    ]
    assert [s.name for s in specs(only=["ui"])] == ["ui"]  # --only ui implies --ui
    for only, needs in (("recorder", "--record FILE.mcap"), ("viewer", "--rerun")):
        with pytest.raises(
            UsageError, match=f"--only {only}: this session has no {only}; .*{needs}"
        ):
            specs(only=[only])
    # --sim-nodes: the other parts are processes of their own, each startable on its own host
    shared = specs(sim_nodes=3, fast=True)
    assert [s.name for s in shared] == ["analysis", "sim", "sim1", "sim2"]
    assert all(s.stops_first for s in shared[1:])  # every producer before the readers
    assert shared[1].argv[-4:] == ["--sim-nodes", "3", "--wait-for", "its_analysis"]
    assert shared[3].argv[-5:] == ["--fast", "--part", "2", "--sim-nodes", "3"]
    (part,) = specs(sim_nodes=3, only=["sim2"])
    assert part.name == "sim2"
    with pytest.raises(UsageError, match="--only sim3: .*needs --sim-nodes 4 or more"):
        specs(sim_nodes=3, only=["sim3"])


def test_each_simulation_node_gets_the_cores_the_other_processes_leave(monkeypatch):
    """--threads by default: the cores (this process's affinity) less one per other process,
    shared by the simulation nodes started here, at least one each; --threads N as given."""
    import argparse

    from its_analysis_node.app import cli

    def threads(cores, **options):
        monkeypatch.setattr(cli, "cores", lambda: cores)
        args = dict(scene="cylinder_drop", headless=True, duration=None, fast=False, paused=False)
        args.update(record=None, rerun=None, ui=None, only=None, ui_host="127.0.0.1")
        args.update(ui_port=0, ui_ws_port=0, sim_nodes=1)
        args.update(options)
        specs = cli._launch_specs(argparse.Namespace(**args))
        taken = {}
        for spec in specs:
            if "--threads" in spec.argv:
                taken[spec.name] = int(spec.argv[spec.argv.index("--threads") + 1])
        return taken

    assert threads(2) == {"sim": 1}  # beside the analysis node
    assert threads(2, record="run.mcap") == {"sim": 1}
    assert threads(8, record="run.mcap") == {"sim": 6}
    assert threads(8, record="run.mcap", sim_nodes=2) == {"sim": 3, "sim1": 3}
    assert threads(8, only=["sim"]) == {"sim": 8}  # the others run elsewhere
    assert threads(2, threads=2) == {"sim": 2}
    assert threads(2, threads=0) == {"sim": 0}
