"""`make bench`'s command-line page: how long each command takes from the shell's start to its
exit (docs/benchmarks/cli.md), the median of REPEATS runs alternating between the commands.

Alone: `its --help` and `its parameters` (goal: 0.3 s each). Against a running `its sim` of a
small scene on a domain of this run's own: `its set`, `its pin` and `its drag` (goal: 1 s each:
each imports only what it needs and waits for the one service it calls).
"""

from __future__ import annotations

import os
import pathlib
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from common import OUT, machine, progress

ITS = str(pathlib.Path(sys.executable).with_name("its"))
REPEATS = 7
SCENE = """\
name: cli_bench
mesh: {generator: sheet, width: 1.0, height: 1.0, columns: 11, translate: [0, 0, 1.0]}
globals: {time_step: 0.01, total_mass: 0.5}
experiments:
  - {name: a, membrane_stiffness: 2000.0, bending_stiffness: 0.05}
bounds: {lower: [-3, -3, 0], upper: [3, 3, 4]}
"""
ALONE = {
    "its --help": ["--help"],
    "its parameters": ["parameters"],
}
AGAINST = {
    "its set": ["set", "experiments.a.membrane_stiffness", "2500"],
    "its pin": ["pin", "5"],
    "its drag": ["drag", "60", "0.5", "0.5", "1.2"],
}
GOALS = {"its --help": 0.3, "its parameters": 0.3, "its set": 1.0, "its pin": 1.0, "its drag": 1.0}


def _time(argv, env) -> float:
    start = time.perf_counter()
    done = subprocess.run([ITS, *argv], env=env, capture_output=True, text=True)
    took = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"its {' '.join(argv)} failed: {done.stderr.strip()}")
    return took


def _medians(commands: dict, env) -> dict[str, float]:
    times = {name: [] for name in commands}
    for _ in range(REPEATS):
        for name, argv in commands.items():  # alternating: the machine's drift hits all alike
            times[name].append(_time(argv, env))
    return {name: statistics.median(t) for name, t in times.items()}


def measure() -> dict[str, float]:
    env = {**os.environ, "ROS_DOMAIN_ID": str(random.SystemRandom().randint(150, 200))}
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    result = _medians(ALONE, env)
    with tempfile.TemporaryDirectory() as folder:
        scene = pathlib.Path(folder) / "cli_bench.yaml"
        scene.write_text(SCENE)
        sim = subprocess.Popen(
            [ITS, "sim", str(scene)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            _time(["status"], env)  # the first command waits for the simulation: not timed
            result.update(_medians(AGAINST, env))
        finally:
            os.killpg(sim.pid, signal.SIGINT)
            sim.wait(timeout=30)
    return result


def main() -> int:
    progress("cli: timing the commands")
    result = measure()
    lines = [
        "# The command line: time from start to exit",
        "",
        machine(),
        "",
        f"Median of {REPEATS} runs of each, alternating; `its set`, `its pin` and `its drag`"
        " against a running `its sim` (an 11 x 11 sheet). Written by `make bench`"
        " (benchmarks/cli.py).",
        "",
        "| command | time [s] | goal [s] | |",
        "|---|---|---|---|",
    ]
    for name, seconds in result.items():
        goal = GOALS[name]
        verdict = "met" if seconds <= goal else f"{seconds / goal:.1f}x the goal"
        lines.append(f"| `{name}` | {seconds:.2f} | {goal:g} | {verdict} |")
    (OUT / "cli.md").write_text("\n".join(lines) + "\n")
    progress("cli: wrote docs/benchmarks/cli.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
