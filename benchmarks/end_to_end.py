"""The node and the wire: the frame rate of `its launch` with the simulation, analysis and
recorder running (headless, --fast), on the benchmark sheet.

The rate is the recorded states per second of log time from the WARM_UP-th to the last state
(start-up and the first frames' loading of compiled kernels excluded). The processes share
the machine's two cores, as they do for a user.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time

from its_sim_node.recording import bag
from its_sim_node.physics import Settings
from scenes import MEMBRANE_STIFFNESS, PLATE_BENDING

ROOT = pathlib.Path(__file__).resolve().parents[1]
WORK = ROOT / "build" / "bench"
WARM_UP = 10  # frames left out of the rate


def scene_file(
    n: int,
    cg_tolerance: float = Settings.cg_tolerance,
    *,
    time_step: float = 0.001,
    experiments: int = 1,
) -> pathlib.Path:
    """The benchmark sheet as a scene file (the same scene as scenes.swinging_sheet); several
    experiments are the same sheet side by side (named sheet, sheet1, ...)."""
    WORK.mkdir(parents=True, exist_ok=True)
    path = WORK / f"sheet{n}-{experiments}-{time_step:g}.yaml"
    entries = "\n".join(
        f"""  - {{name: sheet{k or ""}, membrane_stiffness: {MEMBRANE_STIFFNESS},
      membrane_damping: 0.0, bending_stiffness: {PLATE_BENDING / 6.0}, bending_damping: 0.0,
      bending_model: discrete_shells}}"""
        for k in range(experiments)
    )
    path.write_text(
        f"""name: bench_sheet_{n}
description: the performance benchmark's sheet, {n} x {n}
mesh: {{generator: sheet, width: 1.0, height: 1.0, columns: {n}, rows: {n}}}
globals: {{gravity: [0.0, 0.0, -9.81], time_step: {time_step}, total_mass: 1.0,
  integrator: implicit, adaptive: false, cg_tolerance: {cg_tolerance}}}
experiments:
{entries}
pins:
  - {{vertex: 0}}
  - {{vertex: {n - 1}}}
display: {{spacing: [1.3, 0.0, 0.0]}}
"""
    )
    return path


def launch_rate(
    n: int,
    *,
    duration: float,
    cg_tolerance: float = Settings.cg_tolerance,
    time_step: float = 0.001,
    experiments: int = 1,
    sim_nodes: int = 1,
    ui: bool = False,
) -> dict:
    """Run `its launch` to `duration` simulated seconds (with --sim-nodes, and with `ui` the
    page's bridge, no page open); frames per second of the recording (of the first
    experiment's state: every experiment steps once a frame)."""
    record = WORK / f"sheet{n}-{experiments}-{time_step:g}-{sim_nodes}.mcap"
    record.unlink(missing_ok=True)
    its = pathlib.Path(sys.executable).with_name("its")
    every_core = f"0-{(os.cpu_count() or 1) - 1}"  # make bench pins itself to one core
    command = [
        "taskset",
        "-c",
        every_core,
        str(its),
        "launch",
        str(scene_file(n, cg_tolerance, time_step=time_step, experiments=experiments)),
        "--headless",
        "--fast",
        "--duration",
        str(duration),
        "--record",
        str(record),
        "--sim-nodes",
        str(sim_nodes),
    ]
    if ui:
        command += ["--ui", "--ui-port", "0", "--ui-ws-port", "0"]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"its launch failed ({done.returncode}): {done.stderr[-2000:]}")
    times = [
        r.log_time for r in bag.read_records(record) if r.topic == "/its/experiments/sheet/state"
    ]
    warm = min(WARM_UP, len(times) // 4)  # start-up: compiled kernels loading in each thread
    span = (times[-1] - times[warm]) / 1e9
    return {
        "frames": len(times),
        "rate": (len(times) - 1 - warm) / span if span > 0 else float("nan"),
        "wall": wall,
        "bytes": record.stat().st_size,
    }
