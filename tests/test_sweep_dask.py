"""`its sweep --engine dask`: every combination its own headless run on a local Dask process
pool; ten thousand of them streamed into the tables, each run's numbers those of one process
alone, the scene's mesh file travelling with the job, bad requests refused in one line."""

import csv
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys

import pyarrow.parquet as pq
import pytest

from its_analysis_node.app import sweep, sweep_dask
from its_analysis_node.app.cli import main
from its_analysis_node.app.sweep import parse_axes
from its_sim_node.errors import SceneError, UsageError

from waiting import until

ITS = os.path.join(os.path.dirname(sys.executable), "its")
DASK = os.path.join(os.path.dirname(sys.executable), "dask")
TINY = """\
name: tiny
mesh: {generator: sheet, width: 1.0, height: 1.0, columns: 3, rows: 3}
globals: {time_step: 0.01, total_mass: 0.1}
experiments:
  - {name: t, membrane_stiffness: 1000.0, bending_stiffness: 0.01}
pins:
  - {vertex: 8}
"""
QUAD = "v 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nv 2 0 1\nv 2 1 1\nf 1 2 3\nf 1 3 4\nf 2 5 6\nf 2 6 3\n"


@pytest.fixture
def tiny(tmp_path) -> pathlib.Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


def test_ten_thousand_runs_stream_into_the_tables_each_as_one_process_alone(tiny, tmp_path):
    out = tmp_path / "out"
    stiffness = ",".join(str(1000 + i) for i in range(100))
    bending = ",".join(f"{0.01 + 0.001 * i:.3f}" for i in range(100))
    done = subprocess.run(
        [ITS, "sweep", str(tiny), f"membrane_stiffness={stiffness}", f"bending_stiffness={bending}"]
        + ["--engine", "dask", "--workers", "2", "--duration", "0.01", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "100 % run 10000/10000 (1 frames each" in done.stderr
    assert " s left)" in done.stderr  # the estimate of the time left
    assert "its sweep: 10000 runs in" in done.stdout and "runs/min" in done.stdout
    with open(out / "tiny-sweep.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert sorted(int(r["run"]) for r in rows) == list(range(10_000))
    parquet = pq.ParquetFile(out / "tiny-sweep.parquet")
    assert parquet.metadata.num_rows == 10_000
    assert parquet.metadata.num_row_groups >= 10_000 // sweep_dask.ROW_GROUP  # as they came
    assert len({r["worker"] for r in rows}) == 2  # both processes ran some
    assert not (out / "tiny-sweep.png").exists()  # ten thousand lines would say nothing
    axes = parse_axes([f"membrane_stiffness={stiffness}", f"bending_stiffness={bending}"])
    job = sweep_dask.make_job(tiny, axes, duration=0.01)
    by_run = {int(r["run"]): r for r in rows}
    for k in (0, 1, 4321, 9999):  # this process alone gives the pool's numbers bit for bit
        row, _ = sweep_dask.run_one(job, k)
        got = by_run[k]
        assert got["experiment"] == row["experiment"] == f"t_{k:04d}"
        assert float(got["membrane_stiffness"]) == row["membrane_stiffness"] == 1000 + k // 100
        assert got["final_state"] == row["final_state"]
        assert float(got["final_energy_J"]) == row["final_energy_J"]
        assert int(got["frames"]) == 2 and int(got["steps"]) == row["steps"] >= 1


def test_the_mesh_file_travels_with_the_job_and_figures_come_from_the_last_frame(tmp_path):
    mesh = tmp_path / "quads.obj"
    mesh.write_text(QUAD)
    scene = tmp_path / "scene.yaml"
    scene.write_text(
        TINY.replace(
            "{generator: sheet, width: 1.0, height: 1.0, columns: 3, rows: 3}", "{file: quads.obj}"
        ).replace("vertex: 8", "vertex: 0")
    )
    axes = parse_axes(["membrane_stiffness=500,1000"])
    figures = [sweep.parse_figure(t) for t in ("height:5", "kinetic_energy", "speed:0")]
    job = sweep_dask.make_job(scene, axes, duration=0.05, figures=figures)
    mesh.unlink()  # a worker has the file's bytes, never the client's path
    row, recording = sweep_dask.run_one(job, 1)
    assert row["experiment"] == "t_1" and row["membrane_stiffness"] == 1000
    assert row["frames"] == 6 and recording is None
    assert row["height_5"] < 1.0  # it fell under gravity
    assert row["kinetic_energy"] > 0.0 and row["speed_0"] == 0.0  # vertex 0 is pinned


@pytest.mark.parametrize(
    "axis, options, message",
    [
        ("membrane_stiffness=100", ["--figure", "nope"], "--figure nope: one of time_step, "),
        ("membrane_stiffness=100", ["--figure", "height"], "height is a vertex's; give height:V"),
        ("membrane_stiffness=100", ["--figure", "height:9"], r"has 9 vertices \(0..8\)"),
        ("membrane_stiffness=100", ["--sim-nodes", "2"], "--engine dask takes --workers"),
        (
            "membrane_stiffness=100",
            ["--scheduler", "tcp://127.0.0.1:9", "--workers", "2"],
            "--workers sizes the local pool",
        ),
        ("membrane_stiffness=100,-1", [], r"experiment t_1 \(membrane_stiffness=-1\)"),
    ],
)
def test_a_bad_dask_sweep_is_refused_in_one_line(tiny, tmp_path, capsys, axis, options, message):
    argv = [str(tiny), axis, "--engine", "dask", "--duration", "0.01", *options]
    assert main(["sweep", *argv, "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("its sweep: "), lines
    assert re.search(message, lines[0]), lines[0]
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_the_lock_step_engine_refuses_the_dask_options(tiny, capsys):
    assert (
        main(["sweep", str(tiny), "membrane_stiffness=1,2", "--workers", "2", "--duration", "1"])
        == 2
    )
    assert "--workers: only with --engine dask" in capsys.readouterr().err


def test_make_job_names_what_is_wrong(tiny):
    with pytest.raises(UsageError, match="--base nope: the scene has no such experiment"):
        sweep_dask.make_job(tiny, parse_axes(["membrane_stiffness=1,2"]), duration=0.1, base="nope")
    with pytest.raises(SceneError, match=r"experiment t_0 \(bending_model=hinge\)"):
        sweep_dask.make_job(tiny, parse_axes(["bending_model=hinge"]), duration=0.1)


def _started(argv, log: pathlib.Path):
    stream = open(log, "w")
    return subprocess.Popen(argv, stdout=stream, stderr=subprocess.STDOUT, start_new_session=True)


@pytest.mark.skipif(shutil.which("openssl") is None, reason="no openssl to make a certificate")
def test_a_tls_scheduler_takes_the_users_tls_configuration_and_refuses_others(tiny, tmp_path):
    """A scheduler and a worker speaking TLS only, their certificate made here; the sweep's
    client connects with Dask's own TLS settings (the environment's DASK_... variables) and
    is refused, in one line, without them or over plain TCP."""
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1"]
        + ["-keyout", str(key), "-out", str(cert), "-subj", "/CN=its-test"]
        + ["-addext", "subjectAltName=IP:127.0.0.1"],
        check=True,
        capture_output=True,
    )
    tls = ["--tls-ca-file", str(cert), "--tls-cert", str(cert), "--tls-key", str(key)]
    logs = {name: tmp_path / f"{name}.log" for name in ("scheduler", "worker")}
    processes = [
        _started(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--protocol", "tls"]
            + ["--no-dashboard", *tls],
            logs["scheduler"],
        )
    ]
    try:
        found = until(
            lambda: re.search(r"Scheduler at:\s+(tls://\S+)", logs["scheduler"].read_text()),
            "the scheduler to listen",
        )
        address = found.group(1)
        configured = {
            **os.environ,
            "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(cert),
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(cert),
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(key),
        }
        argv = [ITS, "sweep", str(tiny), "membrane_stiffness=1000,2000", "--engine", "dask"]
        argv += ["--duration", "0.02", "--out", str(tmp_path / "out")]
        said = tmp_path / "sweep.log"
        with open(said, "w") as log:  # started before any worker: its runs wait for one
            sweep = subprocess.Popen(
                [*argv, "--scheduler", address],
                env=configured,
                stdout=log,
                stderr=log,
                start_new_session=True,
            )
        processes.append(sweep)
        until(lambda: "has no workers yet" in said.read_text(), "the sweep to say it waits")
        processes.append(
            _started(
                [DASK, "worker", address, "--nthreads", "1", "--no-dashboard", *tls],
                logs["worker"],
            )
        )
        assert sweep.wait(timeout=60) == 0, said.read_text()
        assert "its sweep: 2 runs in" in said.read_text()
        assert "Registered to:" in logs["worker"].read_text()
        refused = subprocess.run([*argv, "--scheduler", address], capture_output=True, text=True)
        assert refused.returncode == 2
        assert refused.stderr.strip().splitlines() == [
            f"its sweep: --scheduler {address}: a TLS address needs Dask's TLS configuration "
            "(distributed.comm.tls.ca-file, .client.cert and .client.key, or the "
            "DASK_DISTRIBUTED__COMM__TLS__... variables; README, Parameter sweeps)"
        ]
        plain = address.replace("tls://", "tcp://")
        refused = subprocess.run([*argv, "--scheduler", plain], capture_output=True, text=True)
        assert refused.returncode == 2 and "cannot connect" in refused.stderr
    finally:
        for process in processes:
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:  # ended already
                pass
            process.wait()


def test_the_scene_names_figures_and_a_bad_one_is_refused(tiny, tmp_path):
    named = tmp_path / "named.yaml"
    named.write_text(TINY + "figures: [kinetic_energy, height:4]\n")
    axes = parse_axes(["membrane_stiffness=500,1000"])
    given = [sweep.parse_figure("height:4"), sweep.parse_figure("speed:2")]
    job = sweep_dask.make_job(named, axes, duration=0.03, figures=given)
    assert [f.column for f in job.figures] == ["kinetic_energy", "height_4", "speed_2"]
    row, _ = sweep_dask.run_one(job, 0)
    assert row["kinetic_energy"] > 0 and row["height_4"] < 0 and row["speed_2"] > 0
    named.write_text(TINY + "figures: [nope]\n")
    with pytest.raises(UsageError, match=r"named.yaml: figures: nope: one of time_step"):
        sweep_dask.make_job(named, axes, duration=0.03)
    named.write_text(TINY + "figures: [3]\n")
    with pytest.raises(SceneError, match=r"figures\[0\] = 3; give a figure's name"):
        sweep_dask.make_job(named, axes, duration=0.03)
