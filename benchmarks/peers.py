"""Peers side by side (performance issue, item 3): MuJoCo 4 (2D flex shell, its `discrete`
integrator) and Newton 1.8 (Warp on the CPU: VBD, XPBD), on the same sheet and machine, every
run pinned to one core.

The peers live in their own environment, build/peers-venv, which this script creates from
peers/requirements.txt on first use; `make test` never needs them. Each peer run is a
subprocess (peers/run_peer.py) given the scene as arrays: our vertices, triangles, area-lumped
masses and pins, so every engine simulates the same mesh and mass distribution with its own
membrane and bending model (E = 1e7 Pa, t = 1 mm, nu = 0: E t = 1e4 N/m, D = 8.3e-4 N m).

Timing: the benchmark sheet released horizontal, wall time per simulated second at dt = 1 ms.
Accuracy: the accuracy benchmark's tilted hanging sheet at 11 x 11 and 21 x 21 against its
Radau reference over the first 0.4 s (before nearby trajectories separate).
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

import work_precision as wp
from scenes import PLATE_BENDING, swinging_sheet

ROOT = pathlib.Path(__file__).resolve().parents[1]
VENV = ROOT / "build" / "peers-venv"
RUNNER = pathlib.Path(__file__).resolve().parent / "peers" / "run_peer.py"
REQUIREMENTS = RUNNER.with_name("requirements.txt")
CORE = os.environ.get("ITS_BENCH_CORE", "0")  # the core every timed run is pinned to
# engine, its settings: solver steps per 1 ms step and iterations, as the engines' own examples
# set them up for cloth (semi-implicit Newton is left out: set up like this it did not follow
# the reference even at 50 substeps, 0.76 m RMS, so its numbers would measure a mistake)
PEERS = {
    "MuJoCo 4.0 flex, discrete": ("mujoco", 1, 1),
    "Newton 1.8 VBD (10 iterations)": ("vbd", 1, 10),
    "Newton 1.8 XPBD (5 substeps x 10 iterations)": ("xpbd", 5, 10),
}


WARNINGS: dict[str, set] = {}  # engine -> the first warning of each run that had one


def ensure_environment(progress) -> pathlib.Path:
    python = VENV / "bin" / "python"
    stamp = VENV / ".requirements"
    wanted = REQUIREMENTS.read_text()
    if python.exists() and stamp.exists() and stamp.read_text() == wanted:
        return python
    progress(f"bench: installing the peers into {VENV} (once)")
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(VENV)], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", "-r", str(REQUIREMENTS)], check=True)
    stamp.write_text(wanted)
    return python


def scene_arrays(sim, path: pathlib.Path):
    m = sim.model
    n = int(round(np.sqrt(m.vertex_count)))
    np.savez(
        path,
        rest=m.rest_positions,
        start=sim.experiments[0].state.positions,
        masses=m.masses(sim.settings.total_mass),
        triangles=m.triangles,
        pinned=np.array([0, n - 1]),
        young=1e7,
        thickness=1e-3,
        bending_d=PLATE_BENDING,
        gravity=9.81,
    )


def run_peer(python, engine, substeps, iterations, scene, *, duration, sample=0.0, dt=1e-3):
    with tempfile.TemporaryDirectory() as folder:
        out = pathlib.Path(folder) / "out.npy"
        command = ["taskset", "-c", CORE, str(python), str(RUNNER), str(scene), str(out)]
        command += ["--engine", engine, "--duration", str(duration), "--sample", str(sample)]
        command += ["--dt", repr(dt)]
        command += ["--substeps", str(substeps), "--iterations", str(iterations)]
        subprocess.run(command, check=True, capture_output=True, timeout=3600, cwd=folder)
        info = json.loads(pathlib.Path(str(out) + ".json").read_text())
        log = pathlib.Path(folder) / "MUJOCO_LOG.TXT"  # MuJoCo's warnings, if it had any
        if log.exists():
            warning = next((w for w in log.read_text().splitlines() if "WARNING" in w), "")
            WARNINGS.setdefault(engine, set()).add(warning.split(": ", 1)[-1][:300])
        return np.load(out), info["wall"] / duration


def ours(
    n: int, *, duration: float, cg_tolerance: float, tilted: bool = False, sample=0.0, dt=1e-3
):
    """(samples, wall per simulated second) of our implicit Euler at step dt."""
    make = wp.tilted_sheet if tilted else swinging_sheet
    sim = make(n, cg_tolerance=cg_tolerance, time_step=dt)
    steps = round(duration / dt)
    every = max(1, round(sample / dt)) if sample else steps
    samples = [sim.experiments[0].state.positions.copy()]
    sim.step()  # the first step compiles nothing here, but count it like the peers' warm-up
    if every == 1:
        samples.append(sim.experiments[0].state.positions.copy())
    start = time.perf_counter()
    for k in range(2, steps + 1):
        sim.step()
        if k % every == 0:
            samples.append(sim.experiments[0].state.positions.copy())
    wall = (time.perf_counter() - start) * steps / (steps - 1)
    return np.stack(samples), wall / duration


def report(progress) -> list[str]:
    python = ensure_environment(progress)
    lines = [
        "## Peers side by side",
        "",
        "Same mesh, masses and pins; each engine's own membrane and bending model for "
        "E t = 1e4 N/m and D = 8.3e-4 N m; dt = 1 ms; one core each (`taskset -c 0`). "
        "Ours: implicit Euler with the CG tolerance shown. The peers' first step (Warp's "
        "kernel compilation) is not timed; each time is the fastest of two alternating rounds.",
        "",
        "### Accuracy: RMS vertex error over the first 0.4 s against the Radau reference "
        "(tilted hanging sheet, dt = 1/960 s so that the reference's samples fall on steps)",
        "",
        "| engine | 11 x 11 [m] | 21 x 21 [m] |",
        "|---|---|---|",
    ]
    interval = wp.DURATION / wp.FRAMES
    early = wp.EARLY_FRAMES * interval
    step = interval / 32  # 1/960 s: the reference's samples fall on steps
    accuracy = {}
    with tempfile.TemporaryDirectory() as folder:
        for n in (11, 21):
            reference = wp.reference(n)[: wp.EARLY_FRAMES + 1]
            scene = pathlib.Path(folder) / f"tilted{n}.npz"
            scene_arrays(wp.tilted_sheet(n), scene)
            for tolerance in (1e-3, 1e-6):
                samples, _ = ours(
                    n,
                    duration=early,
                    cg_tolerance=tolerance,
                    tilted=True,
                    sample=interval,
                    dt=step,
                )
                accuracy[(f"ours, CG {tolerance:g}", n)] = wp.errors(samples, reference)[1]
            for name, (engine, substeps, iterations) in PEERS.items():
                progress(f"bench: peers accuracy {n} x {n} {name}")
                samples, _ = run_peer(
                    python,
                    engine,
                    substeps,
                    iterations,
                    scene,
                    duration=early,
                    sample=interval,
                    dt=step,
                )
                accuracy[(name, n)] = wp.errors(samples, reference)[1]
    names = ["ours, CG 0.001", "ours, CG 1e-06", *PEERS]
    for name in names:
        lines.append(f"| {name} | {accuracy[(name, 11)]:.3g} | {accuracy[(name, 21)]:.3g} |")
    lines += [
        "",
        "### Wall time per simulated second (the benchmark sheet released horizontal)",
        "",
        "| N x N | " + " | ".join(names) + " | best peer / ours (CG 1e-3) |",
        "|---|" + "---|" * (len(names) + 1),
    ]
    with tempfile.TemporaryDirectory() as folder:
        for n in (11, 21, 41, 101):
            duration = 1.0 if n <= 41 else 0.2
            scene = pathlib.Path(folder) / f"sheet{n}.npz"
            scene_arrays(swinging_sheet(n), scene)
            # the fastest of two alternating rounds of every engine (this VM's speed drifts)
            row = {name: float("inf") for name in names}
            for _ in range(2):
                for tolerance in (1e-3, 1e-6):
                    progress(f"bench: peers timing {n} x {n} ours CG {tolerance:g}")
                    name = f"ours, CG {tolerance:g}"
                    wall = ours(n, duration=duration, cg_tolerance=tolerance)[1]
                    row[name] = min(row[name], wall)
                for name, (engine, substeps, iterations) in PEERS.items():
                    progress(f"bench: peers timing {n} x {n} {name}")
                    peer_duration = duration if engine == "mujoco" or n <= 21 else 0.05
                    samples, wall = run_peer(
                        python, engine, substeps, iterations, scene, duration=peer_duration
                    )
                    row[name] = min(row[name], wall if np.isfinite(samples).all() else np.inf)
            best = min(row[name] for name in PEERS)
            cells = " | ".join(f"{row[name]:.3g} s" for name in names)
            lines.append(f"| {n} x {n} | {cells} | {best / row['ours, CG 0.001']:.2f} |")
    lines += [""]
    for engine, warnings in sorted(WARNINGS.items()):
        for warning in sorted(warnings):
            lines += [f"{engine} warned: {warning}", ""]
    return lines
