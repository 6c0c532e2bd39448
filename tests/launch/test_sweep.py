"""`its sweep`: every combination of experiment parameters as the experiments of one recorded
run over two simulation nodes, summarised as CSV and a plot; bad sweeps refused in one line."""

import csv
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from its_analysis_node import Recording

from its_analysis_node.app.sweep import Axis, parse_axes, plan
from its_sim_node.errors import SceneError, UsageError
from its_sim_node.recording.resim import resim
from its_sim_node.scene.headless import digest

ITS = os.path.join(os.path.dirname(sys.executable), "its")
pytestmark = pytest.mark.usefixtures("stop_leftovers")


@pytest.mark.parametrize(
    "texts, message",
    [
        ([], "at least one NAME=V1,V2"),
        (["membrane_stiffness"], "give NAME=V1,V2"),
        (["=1,2"], "give NAME=V1,V2"),
        (["time_step=0.01,0.02"], "'time_step' is not an experiment parameter.*one run each"),
        (["membrane_stiffness=1,,2"], "an empty value"),
        (["membrane_stiffness=1,2", "membrane_stiffness=3"], "given twice"),
        (["membrane_stiffness=1,1.0"], "a value is given twice"),
        (["bending_model=[spring"], "not valid YAML"),
    ],
)
def test_a_bad_sweep_is_refused_with_its_reason(texts, message):
    with pytest.raises(UsageError, match=message):
        parse_axes(texts)


def test_the_plan_is_the_cartesian_product_of_the_base_experiment(scene_file):
    axes = parse_axes(["membrane_stiffness=1000,4000", "bending_model=spring,discrete_shells"])
    sweep = plan(scene_file, axes, base="shells")
    assert sweep.names == ("shells_0", "shells_1", "shells_2", "shells_3")
    assert [tuple(p.values()) for p in sweep.parameters] == [
        (1000, "spring"),
        (1000, "discrete_shells"),
        (4000, "spring"),
        (4000, "discrete_shells"),
    ]
    experiments = sweep.data["experiments"]
    assert all(e["bending_stiffness"] == 0.05 for e in experiments)  # the base's own
    with pytest.raises(UsageError, match="--base nope: .*it has springs, shells"):
        plan(scene_file, axes, base="nope")
    with pytest.raises(UsageError, match="300 combinations; .* at most 256"):
        plan(scene_file, [Axis("membrane_stiffness", tuple(range(1, 301)))])
    refused = (
        r"sweep of .*: experiment springs_1 \(membrane_stiffness=-5\): membrane_stiffness = -5"
    )
    with pytest.raises(SceneError, match=refused):
        plan(scene_file, parse_axes(["membrane_stiffness=100,-5"]))


AXES = ["membrane_stiffness=1000,4000", "bending_model=spring,discrete_shells"]
FIGURES = ["--figure", "height:35", "--figure", "total_force:7", "--figure", "cg_iterations"]


@pytest.fixture(scope="module")
def pinned(scene_file, tmp_path_factory):
    """The probe scene hanging from a corner: each material bends it its own way."""
    path = tmp_path_factory.mktemp("pinned") / scene_file.name
    path.write_text(scene_file.read_text() + "pins:\n  - {vertex: 0}\n")
    return path


@pytest.fixture(scope="module")
def lock_step(pinned, tmp_path_factory):
    """The sweep of AXES over two simulation nodes in lock step: (its run, its folder)."""
    out = tmp_path_factory.mktemp("sweep")
    done = subprocess.run(
        [ITS, "sweep", str(pinned), *AXES, "--duration", "0.2", "--sim-nodes", "2", *FIGURES]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    return done, out


def test_sweep_runs_every_combination_on_two_sim_nodes_and_summarises(lock_step):
    done, out = lock_step
    assert done.returncode == 0, done.stdout + done.stderr
    assert "100 % frame 20/20 (4 experiments" in done.stderr  # the progress bar's last line
    with open(out / "probe_scene-sweep.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [(r["experiment"], r["membrane_stiffness"], r["bending_model"]) for r in rows] == [
        ("springs_0", "1000", "spring"),
        ("springs_1", "1000", "discrete_shells"),
        ("springs_2", "4000", "spring"),
        ("springs_3", "4000", "discrete_shells"),
    ]
    for row in rows:
        assert int(row["frames"]) == 21 and int(row["steps"]) >= 20
        assert int(row["diverged_frames"]) == 0 and row["first_diverged_frame"] == ""
        assert float(row["cg_iterations_mean"]) > 0
        assert math.isfinite(float(row["final_energy_J"]))
    assert len({row["final_energy_J"] for row in rows}) == 4  # each ran its own material
    assert (out / "probe_scene-sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "springs_3" in done.stdout and "final_energy_J" in done.stdout
    report = resim(out / "probe_scene-sweep.mcap")
    assert report.skipped == "" and report.deviation == 0.0


def test_a_dask_sweep_has_the_lock_step_sweeps_numbers_and_recordings_every_reader_opens(
    lock_step, pinned, tmp_path
):
    """Each combination alone in one worker process: every row's figures and last state are
    those of the same experiment stepped by a simulation node beside the others."""
    done, ros = lock_step
    assert done.returncode == 0, done.stdout + done.stderr
    out = tmp_path / "dask"
    ran = subprocess.run(
        [ITS, "sweep", str(pinned), *AXES, "--duration", "0.2", "--engine", "dask", *FIGURES]
        + ["--workers", "1", "--record-runs", "no-forces", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert ran.returncode == 0, ran.stdout + ran.stderr
    with open(ros / "probe_scene-sweep.csv") as stream:
        expected = list(csv.DictReader(stream))
    with open(out / "probe_scene-sweep.csv") as stream:
        rows = sorted(csv.DictReader(stream), key=lambda r: int(r["run"]))
    assert [r["experiment"] for r in rows] == [r["experiment"] for r in expected]
    assert {"height_35", "total_force_7", "cg_iterations"} <= set(expected[0])
    for row, other in zip(rows, expected):
        assert {k: row[k] for k in other} == other  # final_state and figures: bit for bit
    assert len({r["final_state"] for r in rows}) == 4
    run = out / "probe_scene-runs" / "springs_2.mcap"
    report = resim(run)
    assert report.skipped == "" and report.deviation == 0.0 and report.frames == 21
    recording = Recording(run)
    assert recording.vertex_fields == ("positions", "velocities")  # --record-runs no-forces
    frames, positions = recording.positions("springs_2")
    assert list(frames) == list(range(21))
    x = positions[-1].astype(np.float32)
    v = recording.velocities("springs_2")[1][-1].astype(np.float32)
    assert digest(x, v) == rows[2]["final_state"]
    info = subprocess.run([ITS, "info", str(run)], capture_output=True, text=True, timeout=30)
    assert info.returncode == 0 and "springs_2: frames 0..20 (whole)" in info.stdout
