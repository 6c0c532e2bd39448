"""Real time at interactive steps (the real-time issue): CG's iterations by mesh and step for
both preconditioners, the largest sheet that keeps real time, and how close an iteration is to
what the memory allows.

Every figure is a ratio measured in this run: wall time per simulated second (real time is 1),
one preconditioner against the other, an iteration's time against the bytes it moves at the
bandwidth this machine measures now.
"""

from __future__ import annotations

import os
import time

import numba
import numpy as np

import end_to_end
from its_sim_node.validation import work_precision as wp
from its_sim_node.physics import Evaluation, PhaseTimer, kernels, multigrid, threads
from its_sim_node.physics.integrator import constraint_filter, stiffness_ratio, uses_multigrid
from scenes import sampled_run, swinging_sheet

SIZES = (21, 41, 61, 101)  # N of the preconditioner table
STEPS = (1e-3, 1.0 / 240.0, 1.0 / 60.0, 1.0 / 30.0)  # [s]
WINDOW = 0.5  # [s] simulated per run of the preconditioner table: the fall and the first swing
LADDER = (11, 16, 21, 26, 31, 36, 41, 51, 61, 71, 81, 91, 101)  # N tried for real time
REAL_TIME_STEPS = (1.0 / 60.0, 1.0 / 240.0)
REAL_TIME_WINDOW = 2.0  # [s] simulated per real-time run: falling, hanging and swinging
PRECONDITIONERS = ("block_jacobi", "multigrid")
THREAD_SIZES = (41, 61, 81, 101)  # N of the one-thread-against-two table


def _label(dt: float) -> str:
    per_second = round(1.0 / dt)
    return "1 ms" if per_second == 1000 else f"1/{per_second} s"


def preconditioner_table(progress) -> tuple[list[str], dict]:
    """CG iterations a step and wall time per simulated second, each preconditioner, every
    size and step; returns the lines and {(n, dt, preconditioner): (iterations, wall)}."""
    results = {}
    for n in SIZES:
        for dt in STEPS:
            for name in PRECONDITIONERS:
                progress(f"bench: preconditioners {n} x {n} dt {_label(dt)} {name}")
                sim = swinging_sheet(n, time_step=dt, preconditioner=name)
                _, wall, iterations = sampled_run(sim, WINDOW)
                results[(n, dt, name)] = (iterations, wall)
    lines = [
        "## CG's iterations by mesh and step",
        "",
        f"The benchmark sheet released horizontal, the first {WINDOW:g} s simulated (the fall "
        "and the first swing), one core. Per preconditioner: CG iterations a step (mean) and "
        "wall time per simulated second; `auto` is what the default setting takes there (by "
        "the median h^2 k / m, docs/physics.md).",
        "",
        "| N x N | dt | median h^2 k / m | block Jacobi: iterations | wall [s/s] | "
        "multigrid: iterations | wall [s/s] | multigrid / block Jacobi wall | auto takes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for n in SIZES:
        for dt in STEPS:
            (bj_it, bj_wall), (mg_it, mg_wall) = (results[(n, dt, p)] for p in PRECONDITIONERS)
            ratio, chosen = _auto(n, dt)
            lines.append(
                f"| {n} x {n} | {_label(dt)} | {ratio:.3g} | {bj_it:.1f} | {bj_wall:.3g} | "
                f"{mg_it:.1f} | {mg_wall:.3g} | {mg_wall / bj_wall:.2f} | {chosen} |"
            )
    return lines + [""], results


def _auto(n: int, dt: float) -> tuple[float, str]:
    """The stiffness ratio of the sheet's first step and what `auto` takes for it."""
    sim = swinging_sheet(n, time_step=dt)
    evaluation = _evaluation(sim)
    blocks = np.empty((sim.model.vertex_count, 3, 3))
    kernels.element_blocks(evaluation.elements(), dt, blocks)
    ratio = stiffness_ratio(blocks, evaluation.masses)
    chosen = uses_multigrid(sim.settings, blocks, evaluation.masses)
    return ratio, "multigrid" if chosen else "block Jacobi"


def _evaluation(sim) -> Evaluation:
    """The first experiment's evaluation at its state, with the implicit system's terms."""
    e = sim.experiments[0]
    state = e.state
    return Evaluation(
        sim.model,
        e.material,
        sim.settings,
        sim.control(0),
        state.positions,
        state.velocities,
        jacobian=True,
    )


def _real_time_alone(n: int, dt: float, experiments: int) -> float:
    sim = swinging_sheet(n, time_step=dt, experiments=experiments)
    return sampled_run(sim, REAL_TIME_WINDOW)[1]


def _largest(measure, progress, what: str, start: int | None = None) -> tuple[int | None, dict]:
    """Up the ladder (or down from `start`) to the largest N whose wall time per simulated
    second `measure(n)` is at most 1; (that N or None, {n: measured}) of the sizes tried."""
    tried: dict = {}
    if start is None:
        best = None
        for n in LADDER:
            progress(f"bench: real time {what}, {n} x {n}")
            tried[n] = measure(n)
            if tried[n] > 1.0:
                break
            best = n
        return best, tried
    for n in reversed([m for m in LADDER if m <= start]):
        progress(f"bench: real time {what}, {n} x {n}")
        tried[n] = measure(n)
        if tried[n] <= 1.0:
            return n, tried
    return None, tried


def real_time_table(progress, headline) -> list[str]:
    """The largest real-time sheet at each interactive step: alone (the step loop in one
    process) on one and on two cores, and in the full system, with one and four experiments."""
    pinned = os.sched_getaffinity(0)
    every = set(range(os.cpu_count() or 1))
    lines = [
        "## Real time",
        "",
        f"The largest benchmark sheet (N x N from {', '.join(map(str, LADDER))}) whose wall "
        f"time per simulated second over {REAL_TIME_WINDOW:g} s (falling, hanging, swinging) is "
        "at most 1, at the default settings (`auto` preconditioner). Alone: the step loop in "
        "one process; on two cores several experiments step in threads, one experiment runs "
        "its parallel kernels on both (the multigrid's; block Jacobi's are sequential). "
        "Full system: `its launch "
        "--headless --fast --record --ui` with simulation, analysis, recorder and the "
        "page's bridge on both cores (no page open: the interaction page's section measures "
        "one; one experiment's kernels on the threads the others leave, `--threads` by "
        "default: one here; four experiments a core each); "
        "real time there is at least 1/dt recorded frames per second. In brackets: the "
        "measured wall time per simulated second at that N and at the next size tried.",
        "",
        "| dt | experiments | alone, 1 core | alone, 2 cores | full system |",
        "|---|---|---|---|---|",
    ]

    def cell(found, tried):
        # that N and the next size tried above it (the search may have come down to it), or
        # with none the two smallest tried
        sizes = sorted(tried)
        shown = [n for n in sizes if n >= found][:2] if found else sizes[:2]
        text = ", ".join(f"{n}: {tried[n]:.2f}" for n in shown)
        return f"{found} x {found} ({text})" if found else f"none ({text})"

    for dt in REAL_TIME_STEPS:
        for experiments in (1, 4):
            found = {}
            for label, cores in (("1 core", pinned), ("2 cores", every)):
                os.sched_setaffinity(0, cores)
                found[label] = _largest(
                    lambda n, dt=dt, experiments=experiments: _real_time_alone(n, dt, experiments),
                    progress,
                    f"dt {_label(dt)}, {experiments} experiment(s), alone on {label}",
                )
            os.sched_setaffinity(0, pinned)

            def full(n, dt=dt, experiments=experiments):
                result = end_to_end.launch_rate(
                    n, duration=REAL_TIME_WINDOW, time_step=dt, experiments=experiments, ui=True
                )
                return (1.0 / dt) / result["rate"]  # wall per simulated second

            start = found["2 cores"][0] or LADDER[0]
            system = _largest(
                full, progress, f"dt {_label(dt)}, {experiments} experiment(s), full", start
            )
            lines.append(
                f"| {_label(dt)} | {experiments} | {cell(*found['1 core'])} | "
                f"{cell(*found['2 cores'])} | {cell(*system)} |"
            )
            headline(
                "largest real-time sheet",
                f"- largest real-time sheet at dt = {_label(dt)}, {experiments} experiment(s): "
                f"alone {_size(found['2 cores'][0])} (2 cores), "
                f"full system {_size(system[0])}",
            )
    return lines + [""]


def start_kernel_threads() -> None:
    """Start numba's kernel threads while the process may use every core: they keep the
    affinity they are born with, and make bench pins the process to one core (only the main
    thread is pinned after this)."""
    pinned = os.sched_getaffinity(0)
    os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    threads.configure()  # as the simulation node: experiments side by side, BLAS on one thread
    threads.use()
    multigrid.dot(np.ones(6), np.ones(6), np.array([0, 1, 2]))  # a parallel loop of two parts
    os.sched_setaffinity(0, pinned)


def threads_table(progress, headline) -> list[str]:
    """One experiment on one kernel thread and on two, at the interactive steps: wall time per
    simulated second over the real-time window, and whether both end on the same numbers."""
    pinned = os.sched_getaffinity(0)
    available = min(os.cpu_count() or 1, numba.config.NUMBA_NUM_THREADS)
    lines = [
        "## One thread against two",
        "",
        f"One experiment of the benchmark sheet, {REAL_TIME_WINDOW:g} s simulated, `auto` "
        "preconditioner: its step's kernels on one thread (pinned to one core) and on two (both "
        "cores). The multigrid's smoother, residuals and sums run in parallel over parts fixed "
        "by the mesh, so the two runs must end on the same positions and velocities, bit for "
        "bit (last column); CG's product with A (from the element terms) is sequential, and so "
        "is block Jacobi's whole step (where `auto` takes it).",
        "",
    ]
    if available < 2:
        return lines + [
            f"Not measured: this run may start {available} kernel thread(s) "
            "(NUMBA_NUM_THREADS; make bench sets it to the machine's cores).",
            "",
        ]
    lines += [
        "| N x N | dt | preconditioner | 1 thread [s/s] | 2 threads [s/s] | speed-up | "
        "same numbers |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in THREAD_SIZES:
        for dt in REAL_TIME_STEPS:
            runs = []
            for count, cores in ((1, pinned), (2, set(range(os.cpu_count() or 1)))):
                progress(f"bench: {n} x {n} dt {_label(dt)} on {count} thread(s)")
                os.sched_setaffinity(0, cores)
                sim = swinging_sheet(n, time_step=dt)
                sim.threads = count
                _, wall, _ = sampled_run(sim, REAL_TIME_WINDOW)
                state = sim.experiments[0].state
                runs.append((wall, state.positions.copy(), state.velocities.copy()))
            os.sched_setaffinity(0, pinned)
            (one, x1, v1), (two, x2, v2) = runs
            same = np.array_equal(x1, x2) and np.array_equal(v1, v2)
            chosen = _auto(n, dt)[1]
            lines.append(
                f"| {n} x {n} | {_label(dt)} | {chosen} | {one:.3g} | {two:.3g} | "
                f"{one / two:.2f} x | {'yes' if same else '**no**'} |"
            )
            if n == 101:
                headline(
                    "real time",
                    f"- 101 x 101, dt = {_label(dt)}, one experiment: {one:.2f} s per simulated "
                    f"second on one thread, {two:.2f} on two ({one / two:.2f}x), "
                    f"{'the same numbers' if same else 'DIFFERENT numbers'} bit for bit",
                )
    return lines + [""]


def _size(n: int | None) -> str:
    return f"{n} x {n} ({n * n} vertices)" if n else "none of the sizes tried"


def bandwidth(megabytes: float, repeats: int = 20) -> float:
    """A STREAM-like copy: bytes read and written per second [B/s], the fastest of `repeats`
    copies of a `megabytes` array."""
    source = np.ones(int(megabytes * 1e6 / 8))
    target = np.empty_like(source)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        np.copyto(target, source)
        best = min(best, time.perf_counter() - start)
    return 2 * source.nbytes / best


def iteration_bytes(sim, name: str) -> float:
    """The bytes one CG iteration reads and writes at least on the sheet's current step: the
    product's (the element terms, matrix-free, for either preconditioner), the CG vectors, and
    for block Jacobi its inverse blocks, for multigrid the V-cycle's passes over each level's
    blocks (the fine level's the system lumped onto the edges; two forward and two backward
    sweeps and a residual a level, as multigrid.SWEEPS says) and vectors."""
    e = sim.experiments[0]
    dt = sim.settings.time_step
    evaluation = _evaluation(sim)
    elements = evaluation.elements()
    n = sim.model.vertex_count
    terms = sum(_nbytes(part) for part in elements)
    vector = 3 * n * 8
    # product (read d, write q), d.q, the fused pass (read x, d, r, q and the preconditioner's
    # result; write x, r), the direction update (read s, d; write d)
    total = terms + 12 * vector
    if name == "block_jacobi":
        return total + 9 * n * 8  # and the inverse blocks
    grid = multigrid.Multigrid(
        sim.model.edge_pattern,
        evaluation.smoothing_matrix(dt),
        constraint_filter(sim.control(0), e.state.contacts),
    )
    passes = 2 * multigrid.SWEEPS + 1
    for pattern, values, inverse in zip(grid.patterns, grid.values, grid.inverses):
        index = pattern.indices.nbytes + pattern.indptr.nbytes
        level_vector = 3 * pattern.vertex_count * 8
        total += passes * (values.nbytes + index) + 2 * multigrid.SWEEPS * inverse.nbytes
        total += (4 * passes + 4) * level_vector  # b, x, residual and the transfers
    return total


def _nbytes(value) -> int:
    if isinstance(value, np.ndarray):
        return value.nbytes
    if isinstance(value, tuple):
        return sum(_nbytes(v) for v in value)
    return 0


def physical_limit(progress, headline) -> list[str]:
    """An iteration's time against the bytes it moves at the machine's measured bandwidth."""
    progress("bench: memory bandwidth and bytes per CG iteration")
    memory = bandwidth(400.0)
    lines = [
        "## The physical limit",
        "",
        f"This machine's copy bandwidth, measured now (numpy copy, read + write, fastest of "
        f"20): {memory / 1e9:.1f} GB/s for 400 MB arrays (main memory), "
        f"{bandwidth(10.0, 200) / 1e9:.1f} GB/s for 10 MB (the caches). An iteration's bytes "
        "are what it must read and write at least (its element terms, matrix blocks and "
        "vectors, each once a pass); its time is the CG phase over the iterations "
        "(`PhaseTimer`), over the window of the preconditioner table, at dt = 1/60 s.",
        "",
        "| N x N | preconditioner | MB an iteration | ms an iteration | GB/s moved | "
        "share of main-memory bandwidth |",
        "|---|---|---|---|---|---|",
    ]
    for n in (41, 101):
        for name in PRECONDITIONERS:
            sim = swinging_sheet(n, time_step=1.0 / 60.0, preconditioner=name)
            sim.step()
            timer = PhaseTimer()
            for _ in range(round(WINDOW * 60)):
                sim.step(timer=timer)
            seconds = timer.seconds["cg"] / timer.cg_iterations
            moved = iteration_bytes(sim, name)
            rate = moved / seconds
            lines.append(
                f"| {n} x {n} | {name.replace('_', ' ')} | {moved / 1e6:.1f} | "
                f"{1e3 * seconds:.2f} | {rate / 1e9:.1f} | {100 * rate / memory:.0f} % |"
            )
            if n == 101:
                headline(
                    "real time",
                    f"- a CG iteration at 101 x 101 with {name.replace('_', ' ')}: "
                    f"{moved / 1e6:.1f} MB in {1e3 * seconds:.2f} ms, {rate / 1e9:.1f} GB/s, "
                    f"{100 * rate / memory:.0f} % of the measured main-memory bandwidth",
                )
    return lines + [""]


def accuracy_at_the_interactive_step(progress) -> list[str]:
    """Both preconditioners against the Radau reference at dt = 1/60 s (21 x 21)."""
    n, dt = 21, 1.0 / 60.0
    reference = wp.reference(n)
    interval = wp.DURATION / wp.FRAMES
    lines = [
        "## Accuracy at the interactive step",
        "",
        f"The accuracy benchmark's tilted hanging sheet at {n} x {n}, dt = 1/60 s, 2 s, "
        "against its Radau reference (accuracy.md): RMS vertex error over the first 0.4 s and "
        "over the 60 frames. The preconditioner only changes where CG stops within its "
        "tolerance.",
        "",
        "| preconditioner | CG iterations a step | error, first 0.4 s [mm] | error, 2 s [mm] |",
        "|---|---|---|---|",
    ]
    for name in PRECONDITIONERS:
        progress(f"bench: accuracy at 1/60 s, {name}")
        sim = wp.tilted_sheet(n, time_step=dt, preconditioner=name)
        samples, _, iterations = sampled_run(sim, wp.DURATION, interval)
        early = wp.errors(samples[: wp.EARLY_FRAMES + 1], reference[: wp.EARLY_FRAMES + 1])[1]
        _, frames = wp.errors(samples, reference)
        lines.append(
            f"| {name.replace('_', ' ')} | {iterations:.1f} | {1e3 * early:.3g} | "
            f"{1e3 * frames:.3g} |"
        )
    return lines + [""]


def section(progress, headline) -> list[str]:
    lines, results = preconditioner_table(progress)
    for n in (41, 101):
        dt = 1.0 / 60.0
        (bj_it, bj_wall), (mg_it, mg_wall) = (results[(n, dt, p)] for p in PRECONDITIONERS)
        headline(
            "real time",
            f"- {n} x {n}, dt = 1/60 s: block Jacobi {bj_it:.0f} CG iterations a step "
            f"({bj_wall:.2f} s per simulated second), multigrid {mg_it:.0f} ({mg_wall:.2f} s): "
            f"{bj_wall / mg_wall:.1f}x",
        )
    lines += threads_table(progress, headline)
    lines += real_time_table(progress, headline)
    lines += physical_limit(progress, headline)
    lines += accuracy_at_the_interactive_step(progress)
    return lines


if __name__ == "__main__":
    # this section printed (make bench publishes it); `real-time`: its real-time table alone,
    # written into the performance page and the README's headlines
    import sys

    from its_sim_node.validation import figures as readme
    from common import progress, write_alone

    threads.configure()  # as the simulation node: experiments side by side, BLAS on one thread
    if sys.argv[1:] == ["real-time"]:
        start_kernel_threads()
        lines = real_time_table(progress, readme.headline)
        write_alone("## Real time", lines, "realtime.py real-time")
    elif sys.argv[1:]:
        sys.exit(f"usage: {sys.argv[0]} [real-time]")
    else:
        lines = section(progress, readme.headline)
    print("\n".join(lines))
    sys.exit(0)
