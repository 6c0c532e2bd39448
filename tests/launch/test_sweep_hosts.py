"""`its sweep --engine dask --scheduler` beyond one machine: a Dask scheduler and two workers,
each on its own host (a network namespace, as tests/launch/test_hosts.py makes them), the sweep
started from a fourth. One worker is killed mid-run; the sweep still finishes with every run once
and every number what one process alone gives. The workers run in folders without the scene:
its mesh file travels with the job."""

import csv
import os
import subprocess
import sys

import pytest

from its_analysis_node.app import sweep_dask
from its_analysis_node.app.sweep import parse_axes

from waiting import until

from .test_hosts import Hosts, _unavailable, kill_all

DASK = os.path.join(os.path.dirname(sys.executable), "dask")
ITS = os.path.join(os.path.dirname(sys.executable), "its")
HOSTS = ("scheduler", "worker0", "worker1", "user")
PORT = 8786
AXES = ["membrane_stiffness=1000,2000,3000,4000,6000,8000"]
AXES += ["bending_stiffness=0.005,0.01,0.02,0.04,0.08,0.16"]
SIDE = 12  # vertices along each side of the sheet's mesh file
pytestmark = pytest.mark.usefixtures("stop_leftovers")


@pytest.fixture(scope="module")
def hosts():
    reason = _unavailable()
    if reason:
        pytest.skip(reason)
    made = Hosts(HOSTS, salt=5000)
    try:
        yield made
    finally:
        for host in HOSTS:
            kill_all(made, host)
        made.close()


def _scene(folder):
    """A sheet hanging from two corners, its mesh an OBJ file beside the scene."""
    rows = [f"v {i / (SIDE - 1)} {j / (SIDE - 1)} 1.0" for j in range(SIDE) for i in range(SIDE)]
    for j in range(SIDE - 1):
        for i in range(SIDE - 1):
            a = j * SIDE + i + 1
            rows += [f"f {a} {a + 1} {a + SIDE + 1}", f"f {a} {a + SIDE + 1} {a + SIDE}"]
    (folder / "sheet.obj").write_text("\n".join(rows) + "\n")
    scene = folder / "hanging.yaml"
    scene.write_text(
        "name: hanging\nmesh: {file: sheet.obj}\n"
        "globals: {time_step: 0.01, total_mass: 0.3}\n"
        "experiments:\n  - {name: h, membrane_stiffness: 2000.0, bending_stiffness: 0.02}\n"
        f"pins:\n  - {{vertex: 0}}\n  - {{vertex: {SIDE - 1}}}\n"
    )
    return scene


def _start(hosts, host, argv, log, cwd):
    stream = open(log, "w")
    return subprocess.Popen(
        hosts.command(host, argv),
        stdout=stream,
        stderr=subprocess.STDOUT,
        cwd=cwd,
        start_new_session=True,
    )


def _rows(path) -> list[dict]:
    if not path.exists():
        return []
    with open(path) as stream:
        return [r for r in csv.DictReader(stream) if r.get("run_seconds")]  # whole lines


def test_a_sweep_over_two_worker_hosts_finishes_with_one_killed_mid_run(hosts, tmp_path):
    client_folder = tmp_path / "client"
    client_folder.mkdir()
    scene = _scene(client_folder)
    address = f"tcp://{hosts.addresses['scheduler']}:{PORT}"
    logs = {h: tmp_path / f"{h}.log" for h in HOSTS}
    _start(
        hosts,
        "scheduler",
        [DASK, "scheduler", "--host", hosts.addresses["scheduler"], "--port", str(PORT)]
        + ["--no-dashboard"],
        logs["scheduler"],
        tmp_path,
    )
    until(lambda: "Scheduler at:" in logs["scheduler"].read_text(), "the scheduler to listen")
    workers = {}
    for host in ("worker0", "worker1"):
        folder = tmp_path / host  # no scene, no mesh file here
        folder.mkdir()
        _start(
            hosts,
            host,
            [DASK, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"]
            + ["--host", hosts.addresses[host], "--name", host],
            logs[host],
            folder,
        )
    for host in ("worker0", "worker1"):
        joined = lambda log=logs[host]: "Registered to:" in log.read_text()  # noqa: E731
        until(joined, f"{host} to join", timeout=30)
        workers[host] = f"tcp://{hosts.addresses[host]}:"
    out = tmp_path / "out"
    sweep = _start(
        hosts,
        "user",
        [ITS, "sweep", str(scene), *AXES, "--engine", "dask", "--scheduler", address]
        + ["--duration", "1.0", "--chunk", "1", "--out", str(out)],
        logs["user"],
        client_folder,
    )
    table = out / "hanging-sweep.csv"

    def ran_by(host, rows):
        return [r for r in rows if r["worker"].startswith(workers[host])]

    seen = until(
        lambda: (lambda rows: rows if len(ran_by("worker1", rows)) >= 2 else None)(_rows(table)),
        lambda: "worker1 to finish two runs: " + logs["user"].read_text()[-500:],
        timeout=60,
    )
    kill_all(hosts, "worker1")  # the worker and its nanny, at once
    count = len(AXES[0].split(",")) * len(AXES[1].split(","))
    assert len(seen) < count, "the sweep ended before worker1 was killed"
    assert sweep.wait(timeout=120) == 0, logs["user"].read_text()
    rows = _rows(table)
    assert sorted(int(r["run"]) for r in rows) == list(range(count))  # each once
    before = {r["run"] for r in ran_by("worker1", seen)}
    assert {r["run"] for r in ran_by("worker1", rows)} >= before
    assert len(ran_by("worker0", rows)) > count // 2  # it took over worker1's share
    scheduler_log = logs["scheduler"].read_text()
    assert "Remove worker" in scheduler_log and "worker1" in scheduler_log
    print(
        f"worker1 killed after {len(ran_by('worker1', seen))} of its runs ({len(seen)} of "
        f"{count} done); the sweep finished with worker0 running {len(ran_by('worker0', rows))}"
    )
    job = sweep_dask.make_job(scene, parse_axes(AXES), duration=1.0)
    by_run = {int(r["run"]): r for r in rows}
    checked = sorted({int(r["run"]) for r in ran_by("worker1", rows)} | set(range(0, count, 7)))
    for k in checked:  # one process alone gives the cluster's numbers bit for bit
        row, _ = sweep_dask.run_one(job, k)
        assert by_run[k]["final_state"] == row["final_state"], k
        assert float(by_run[k]["final_energy_J"]) == row["final_energy_J"], k
