"""`make bench`: the performance measurements, written to docs/benchmarks/ (tables and a plot).

1. Scaling: implicit and explicit step time of the swinging sheet against vertex count, split
   into forces and Jacobians, the right-hand side (no matrix is assembled), the preconditioner
   (block Jacobi), CG (matrix-free) and contacts, with CG iterations per step; the implicit
   step over the scene's whole simulated second.
2. Features: the step time with colliders, bending, force decomposition and adaptive stepping
   each on and off (41 x 41).
3. Several experiments: four experiments of a 41 x 41 sheet against one.
4. The node and the wire: publish cost at 10k vertices, the end-to-end rate of `its launch`
   with the simulation, analysis and recorder, the analysis cache's bytes per vertex and frame.
5. The peers side by side (peers.py): MuJoCo 4 and Newton 1.8, in their own environment, at
   equal step and at equal accuracy.
Run pinned to one core (the Makefile uses taskset -c 0): unpinned runs vary by 15-25 % here.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from its_sim_node.physics import Bounds, PhaseTimer, Settings, Sphere
import end_to_end
from common import OUT, PERFORMANCE_SECTIONS, machine, progress, pyplot
import executor
import peers
import publish_cost
from its_sim_node.validation import figures as readme
import realtime
import ui_latency
from its_analysis_node.analysis.cache import FrameCache
from scenes import swinging_sheet

SECOND = 1000  # steps: the benchmark scene's whole simulated second at dt = 1 ms


def phases(n: int, steps: int) -> dict:
    """Mean time per implicit step of each phase [ms] over the first `steps` steps, timed by
    the step itself (`PhaseTimer`), with a sphere collider and world bounds that the sheet never
    touches so that the contact phase is measured too."""
    sim = swinging_sheet(n)
    sim.colliders = (Sphere("s", (0.5, 0.5, -5.0), 0.1),)
    sim.bounds = Bounds((-9, -9, -9), (9, 9, 9))
    sim.step()  # loads the compiled kernels
    timer = PhaseTimer()
    for _ in range(steps):
        sim.step(timer=timer)
    out = {k: 1e3 * v / timer.steps for k, v in timer.seconds.items()}
    out["iterations"] = timer.cg_iterations / timer.steps
    return out


def step_time(make, steps: int, repeats: int = 1) -> float:
    """Mean wall time of Simulation.step() [ms] after a warm-up, each repeat on a fresh
    simulation over the same simulated interval; the fastest repeat (the least disturbed)."""
    best = float("inf")
    for _ in range(repeats):
        sim = make()
        for _ in range(5):
            sim.step()
        start = time.perf_counter()
        for _ in range(steps):
            sim.step()
        best = min(best, 1e3 * (time.perf_counter() - start) / steps)
    return best


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    realtime.start_kernel_threads()
    lines = [
        "# Benchmarks",
        "",
        f"Machine: {machine()}; one core (`taskset -c 0`).",
        "",
        "Scene: 1 m x 1 m sheet, N x N vertices, corners pinned, 1 kg, g = 9.81 m/s^2, "
        "no damping, dt = 1 ms, membrane 6.7e3 N/m per edge, Discrete Shells "
        f"k_b = D/6 with D = 8.3e-4 N m, CG tolerance {Settings.cg_tolerance:g} (the default; "
        "accuracy.md, CG's tolerance: it moves the trajectory by 2.5 % of the time step's own "
        "error at most).",
        "",
    ]
    sizes = [11, 21, 41, 81, 101]
    rows = []
    lines += [
        "## Scaling (implicit)",
        "",
        f"Means over the scene's whole simulated second ({SECOND} steps; CG's iterations grow "
        "as the sheet falls, hangs and swings), the fastest of two runs. The parts are timed "
        "by the step itself (`PhaseTimer`) in a separate run of the same second, with a sphere "
        "and world bounds the sheet never reaches (so contacts are resolved and timed).",
        "",
        "| N x N | vertices | step [ms] | forces+Jacobians | right-hand side | "
        "preconditioner | CG | contacts | CG iterations | explicit step [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n in sizes:
        progress(f"bench: scaling {n} x {n}")
        total = step_time(lambda n=n: swinging_sheet(n), SECOND - 5, repeats=2)
        part = phases(n, SECOND)
        explicit = step_time(
            lambda n=n: swinging_sheet(n, integrator="explicit", time_step=1e-5),
            max(10, 3000 // n),
        )
        rows.append((n * n, total, explicit))
        lines.append(
            f"| {n} x {n} | {n * n} | {total:.2f} | {part['forces']:.2f} | "
            f"{part['rhs']:.2f} | {part['preconditioner']:.2f} | {part['cg']:.2f} | "
            f"{part['contacts']:.2f} | {part['iterations']:.1f} | {explicit:.3f} |"
        )
    steps_per_second = {int(round(v**0.5)): 1e3 / t for v, t, _ in rows}
    for n in (41, 101):
        t = 1e3 / steps_per_second[n]
        readme.headline(
            "scaling",
            f"- implicit step, dt = 1 ms, {n} x {n} ({n * n} vertices): {t:.2f} ms "
            f"({steps_per_second[n]:.0f} steps/s), mean over the benchmark sheet's simulated "
            f"second on one core",
        )
    lines += [
        "",
        f"Targets (implicit, dt = 1 ms, one core): 41 x 41 at least 400 steps/s: "
        f"**{steps_per_second[41]:.0f}**; 101 x 101 at least 50 steps/s: "
        f"**{steps_per_second[101]:.0f}**.",
        "",
        "Contacts: one sphere collider and world bounds resolved on the step's result "
        "(the scene itself has none, so its steps skip them). Explicit: dt = 10 us, the first "
        "steps.",
        "",
    ]

    progress("bench: features at 41 x 41")

    def plain():
        return swinging_sheet(41)

    def with_colliders():
        sim = swinging_sheet(41)
        sim.colliders = (Sphere("far", (0.5, 0.5, -5.0), 0.1),)
        return sim

    def decomposing():
        sim = swinging_sheet(41)
        original = sim.step

        def step():
            reports = original()
            sim.forces(0)
            return reports

        sim.step = step
        return sim

    configurations = [
        ("plain scene (no colliders, bending on, no decomposition, fixed step)", plain),
        ("a sphere collider (never touched)", with_colliders),
        ("no bending", lambda: swinging_sheet(41, bending=False)),
        ("force decomposition every step", decomposing),
        ("adaptive step on", lambda: swinging_sheet(41, adaptive=True)),
    ]
    # round robin, the fastest of seven rounds each: this VM's speed drifts by 10 % over
    # minutes, which one configuration after another would read as a cost
    best = [float("inf")] * len(configurations)
    for _ in range(7):
        for k, (_, make) in enumerate(configurations):
            best[k] = min(best[k], step_time(make, 150))
    base = best[0]
    lines += [
        "## What each feature costs (41 x 41)",
        "",
        "| configuration | step [ms] | vs the plain scene |",
        "|---|---|---|",
        f"| {configurations[0][0]} | {base:.2f} | |",
    ]
    for (name, _), t in zip(configurations[1:], best[1:]):
        lines.append(f"| {name} | {t:.2f} | {100 * (t - base) / base:+.1f} % |")
    readme.headline(
        "features",
        "- the 41 x 41 step with each feature on, against the plain scene: "
        + "; ".join(
            f"{name} {100 * (t - base) / base:+.1f} %"
            for (name, _), t in zip(configurations[1:], best[1:])
        ),
    )

    lines += _several_experiments()
    _plot(rows)
    lines += ["![step time against vertex count](scaling.png)", ""]
    lines += _node_and_wire(rows[-1][1])
    lines += ui_latency.section(progress, readme.headline)
    lines += realtime.section(progress, readme.headline)
    lines += peers.report(progress)
    (OUT / "README.md").write_text("\n".join(lines))
    readme.publish("performance", PERFORMANCE_SECTIONS)
    print("\n".join(lines))
    return 0


def _several_experiments() -> list[str]:
    """Four experiments against one over the same 60 frames, alternating rounds: on the one
    core the other measurements use, and on every core (the experiments step in threads)."""
    progress("bench: four experiments at 41 x 41")
    pinned = os.sched_getaffinity(0)
    lines = ["## Several experiments (41 x 41)", "", "| cores | one [ms/frame] | four | ratio |"]
    lines.append("|---|---|---|---|")
    for cores in (pinned, set(range(os.cpu_count() or 1))):
        os.sched_setaffinity(0, cores)
        one = four = float("inf")
        for _ in range(3):
            one = min(one, step_time(lambda: swinging_sheet(41), 60))
            four = min(four, step_time(lambda: swinging_sheet(41, experiments=4), 60))
        lines.append(f"| {len(cores)} | {one:.2f} | {four:.2f} | {four / one:.2f} x |")
        readme.headline(
            "experiments",
            f"- four experiments of the 41 x 41 sheet on {len(cores)} core(s): "
            f"{four / one:.2f}x the time of one",
        )
    os.sched_setaffinity(0, pinned)
    return lines + [""]


def _node_and_wire(step_101: float) -> list[str]:
    """step_101: the scaling table's mean step at 101 x 101 [ms], what a frame's publishing
    is compared with."""
    progress("bench: publish cost at 101 x 101")
    lines = [
        "## The node and the wire",
        "",
        "Publishing one frame (building the ExperimentState with all force fields and "
        "serializing it as rclpy does), against the mean step of the scaling table; the force "
        "decomposition's cost from ten early steps with and without it:",
        "",
        publish_cost.measure(101, typical_step=step_101),
        "",
        "End-to-end: `its launch --headless --fast --record` with the simulation, analysis and "
        "recorder processes (on both cores, as a user runs them), dt = 1 ms, 2 s simulated at "
        "41 x 41 and 0.5 s at 101 x 101:",
        "",
        "| N x N | frames | frames per second | step alone [steps/s] | recording [MB] |",
        "|---|---|---|---|---|",
    ]
    for n in (41, 101):
        progress(f"bench: its launch at {n} x {n}")
        result = end_to_end.launch_rate(n, duration=2.0 if n == 41 else 0.5)
        alone = 1e3 / step_time(lambda n=n: swinging_sheet(n), 100 if n == 41 else 20)
        lines.append(
            f"| {n} x {n} | {result['frames']} | {result['rate']:.0f} | {alone:.0f} | "
            f"{result['bytes'] / 1e6:.0f} |"
        )
        readme.headline(
            "end to end",
            f"- `its launch --fast --record` (simulation, analysis, recorder on both cores), "
            f"{n} x {n}, dt = 1 ms: {result['rate']:.0f} frames/s, {result['frames']} frames "
            "recorded",
        )
    progress("bench: the executor's cost of a message")
    taking = executor.measure()
    lines += [
        "",
        "Taking a message: rclpy's executor, a node with the analysis node's endpoints for four "
        "experiments (8 subscriptions, 8 publishers), a thousand queued messages, the fastest "
        "of five rounds (benchmarks/executor.py): with rclpy's default event handlers on every "
        f"endpoint {taking['default']:.0f} us a message, with none (ITS's per-frame topics, "
        f"ros/qos.py) {taking['none']:.0f} us ({taking['default'] / taking['none']:.1f}x).",
    ]
    cache = FrameCache(41 * 41, ["e"], np.full(41 * 41, 1 / 41**2), capacity=100)
    per = cache.nbytes / (cache.capacity * cache.vertex_count)
    lines += [
        "",
        f"The analysis cache holds {per:.0f} B per vertex and frame (uint16 positions in the "
        "frame's box, float16 membrane and bending forces; the total is rebuilt).",
        "",
    ]
    return lines


def _plot(rows):
    plt = pyplot()

    vertices, implicit, explicit = (np.array(c, float) for c in zip(*rows))
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    ax.loglog(vertices, implicit, "o-", label="implicit step (dt = 1 ms)")
    ax.loglog(vertices, explicit, "s-", label="explicit step (dt = 10 us)")
    ax.loglog(
        vertices,
        implicit[0] * vertices / vertices[0],
        ":",
        color="gray",
        label="linear in vertices",
    )
    ax.set_xlabel("vertices")
    ax.set_ylabel("wall time per step [ms]")
    ax.set_title("Swinging sheet, one core")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / "scaling.png")


if __name__ == "__main__":
    sys.exit(main())
