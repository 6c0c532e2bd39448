"""Parameter sweeps, in runs per minute: `its sweep` of the same combinations of the 41 x 41
benchmark sheet with the lock-step engine (one recorded ROS session, over 1 and 2 simulation
nodes) and with the Dask engine (each combination its own headless run, on a local pool of 1
and 2 worker processes), every run on both cores as a user runs it. Each configuration runs
REPEATS times, alternating, the fastest kept; the wall time is the whole command's (start-up
included: the lock-step session's nodes, the Dask pool's processes). The final states of the
two engines are compared run by run. Writes docs/benchmarks/sweeps.md and the README's block.
"""

from __future__ import annotations

import csv
import pathlib
import statistics
import subprocess
import sys
import time

import end_to_end
from common import OUT, machine, progress
from its_sim_node.validation import figures as readme

N = 41
TIME_STEP = 1 / 60
DURATION = 1.0  # [s] simulated: 60 frames
STIFFNESS = (5e3, 1e4, 2e4, 4e4, 8e4, 1.6e5, 3.2e5, 6.4e5)  # membrane [N/m]
BENDING = (5e-4, 1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2, 3.2e-2, 6.4e-2)  # discrete shells [N m]
CONFIGURATIONS = (
    ("lock step", "1 simulation node", ["--sim-nodes", "1"]),
    ("lock step", "2 simulation nodes", ["--sim-nodes", "2"]),
    ("dask", "1 worker", ["--engine", "dask", "--workers", "1"]),
    ("dask", "2 workers", ["--engine", "dask", "--workers", "2"]),
)
REPEATS = 2
ITS = pathlib.Path(sys.executable).with_name("its")


def _sweep(scene: pathlib.Path, options: list[str], out: pathlib.Path) -> tuple[float, dict]:
    """One sweep: (its wall time [s], {experiment: row})."""
    axes = [
        "membrane_stiffness=" + ",".join(f"{k:g}" for k in STIFFNESS),
        "bending_stiffness=" + ",".join(f"{k:g}" for k in BENDING),
    ]
    command = [str(ITS), "sweep", str(scene), *axes, "--duration", str(DURATION)]
    start = time.perf_counter()
    subprocess.run(
        [*command, *options, "--out", str(out)],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - start
    with open(out / f"{scene.stem}-sweep.csv") as stream:
        return wall, {row["experiment"]: row for row in csv.DictReader(stream)}


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    scene = end_to_end.scene_file(N, time_step=TIME_STEP)
    count = len(STIFFNESS) * len(BENDING)
    walls: dict[int, list[float]] = {k: [] for k in range(len(CONFIGURATIONS))}
    rows: dict[int, dict] = {}
    for repeat in range(REPEATS):
        for k, (engine, setting, options) in enumerate(CONFIGURATIONS):
            progress(f"bench: sweep of {count} runs, {engine}, {setting} ({repeat + 1}/{REPEATS})")
            wall, rows[k] = _sweep(scene, options, end_to_end.WORK / f"sweep{k}")
            walls[k].append(wall)
    best = {k: min(w) for k, w in walls.items()}
    rate = {k: 60 * count / best[k] for k in best}
    reference = rows[0]
    same = {
        k: sum(r["final_state"] == reference[name]["final_state"] for name, r in rows[k].items())
        for k in rows
    }
    own = {  # a run's own time on the Dask workers, the median [s]
        k: statistics.median(float(r["run_seconds"]) for r in rows[k].values()) for k in (2, 3)
    }
    lines = [
        "# Parameter sweeps",
        "",
        f"Machine: {machine()}; every process on both cores.",
        "",
        f"`its sweep` of {count} combinations ({len(STIFFNESS)} membrane stiffnesses x "
        f"{len(BENDING)} discrete-shells bending stiffnesses) of the {N} x {N} benchmark sheet "
        f"(docs/benchmarks/README.md), {DURATION:g} s simulated at dt = 1/60 s "
        f"({round(DURATION / TIME_STEP)} frames each). Wall time of the whole command, start-up "
        f"included, the fastest of {REPEATS} alternating runs.",
        "",
        "| engine | setting | wall [s] | runs per minute | of the lock step's best | "
        "a run's own time, median [s] | final states equal to the lock step's |",
        "|---|---|---|---|---|---|---|",
    ]
    lock_best = max(rate[0], rate[1])
    for k, (engine, setting, _) in enumerate(CONFIGURATIONS):
        lines.append(
            f"| {engine} | {setting} | {best[k]:.1f} | {rate[k]:.0f} | {rate[k] / lock_best:.2f}x "
            f"| {f'{own[k]:.3f}' if k in own else '-'} | {same[k]} of {count} |"
        )
    fixed = best[3] - count * own[3] / 2  # [s] of the 2-worker sweep not spent in runs
    lines += [
        "",
        f"Two Dask workers run {rate[3] / rate[2]:.2f}x the runs a minute of one on these two "
        f"cores. A run takes about as long beside another as alone ({own[3]:.3f} s against "
        f"{own[2]:.3f}), so the runs themselves scale {2 * own[2] / own[3]:.2f}x; what is left "
        f"of the two-worker sweep's wall time, {fixed:.1f} s, is its fixed cost (the command's "
        "start, the pool's processes and their first kernel loads, the table's plot) and the "
        "client's share of the cores, which a longer sweep spreads over more runs. The "
        "lock-step engine steps the experiments side by side on both cores too, but every frame "
        "of every experiment is published, crosses DDS to the analysis node and the recorder, "
        "and waits for the slowest; its numbers are the same, bit for bit. It is the engine "
        "for a linked session (one drag reaching every experiment in the same frame) and a "
        "single recording of all; the Dask engine for independent runs, any number of them, "
        "on any machines.",
        "",
    ]
    readme.headline(
        "sweeps",
        f"- {count} runs of the {N} x {N} sheet, {round(DURATION / TIME_STEP)} frames each, on "
        f"this 2-core machine: lock step {rate[0]:.0f} runs/min on 1 simulation node, "
        f"{rate[1]:.0f} on 2; Dask {rate[2]:.0f} on 1 worker, {rate[3]:.0f} on 2 "
        f"({rate[3] / rate[2]:.2f}x one worker, {rate[3] / lock_best:.2f}x the lock step's "
        f"best); final states equal to the lock step's in {min(same.values())} of {count}",
    )
    text = "\n".join(lines)
    (OUT / "sweeps.md").write_text(text)
    readme.publish("sweeps", ["sweeps"])
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
