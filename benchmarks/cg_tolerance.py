"""CG's tolerance at the performance benchmark's sizes: how far a loose tolerance moves the
trajectory, against how far the time step itself is from converged; and at the interactive
step, each integrator's error against the Radau reference with each tolerance.

The benchmark sheet (scenes.swinging_sheet) released horizontal, 0.6 s sampled every 0.05 s at
41 x 41 and 101 x 101. Per tolerance: the RMS vertex distance from the same step solved to
1e-8 (what the tolerance costs in accuracy), divided by the distance of that 1e-8 run from one
at a quarter of the step (the time step's own error); the largest ratio over the samples is
what the table shows. The sheet's behaviour hardly depends on its resolution (the table's
"step's own error" column), so the ratio says whether CG's work is wasted.
"""

from __future__ import annotations

import numpy as np

from its_sim_node.validation import figures as readme
from its_sim_node.validation import work_precision as wp
from common import progress
from its_sim_node.physics import Settings
from scenes import sampled_run, swinging_sheet
from its_sim_node.validation.work_precision import distances

DURATION, INTERVAL, STEP = 0.6, 0.05, 1e-3
TOLERANCES = (1e-1, 1e-2, 1e-3, 1e-4)
TIGHT = 1e-8


def trajectory(n: int, tolerance: float, dt: float):
    """(positions every INTERVAL after the start, wall [s], mean CG iterations per step)."""
    sim = swinging_sheet(n, cg_tolerance=tolerance, time_step=dt)
    samples, wall, iterations = sampled_run(sim, DURATION, INTERVAL)
    return samples[1:], wall * DURATION, iterations


def section() -> list[str]:
    lines = [
        "## CG's tolerance at the benchmark sizes",
        "",
        f"The benchmark sheet released horizontal, {DURATION} s at dt = {STEP * 1e3:g} ms, "
        f"sampled every {INTERVAL} s. Cost in accuracy: the RMS vertex distance from the same "
        f"step solved to {TIGHT:g}, as a fraction of the step's own error (that run against "
        f"one at dt/4), the largest fraction over the samples. Wall time on one core.",
        "",
        "| N x N | tolerance | CG iterations a step | wall [s] | distance from CG 1e-8 at "
        f"{DURATION} s [m] | step's own error at {DURATION} s [m] | largest fraction |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in (41, 101):
        progress(f"bench: CG tolerance {n} x {n}, the references (dt/4 and CG {TIGHT:g})")
        quarter, _, _ = trajectory(n, TIGHT, STEP / 4)
        tight, wall, iterations = trajectory(n, TIGHT, STEP)
        own = distances(tight, quarter)
        lines.append(
            f"| {n} x {n} | {TIGHT:g} | {iterations:.1f} | {wall:.1f} | 0 | {own[-1]:.3g} | 0 |"
        )
        for tolerance in TOLERANCES:
            progress(f"bench: CG tolerance {n} x {n}, {tolerance:g}")
            samples, wall, iterations = trajectory(n, tolerance, STEP)
            moved = distances(samples, tight)
            lines.append(
                f"| {n} x {n} | {tolerance:g} | {iterations:.1f} | {wall:.1f} | {moved[-1]:.3g} "
                f"| {own[-1]:.3g} | {(moved / own).max():.3f} |"
            )
            if tolerance == Settings.cg_tolerance:
                readme.headline(
                    "tolerance",
                    f"- {n} x {n}: CG's default tolerance {tolerance:g} moves the trajectory by "
                    f"at most {100 * (moved / own).max():.1f} % of the time step's own error, "
                    f"{iterations:.1f} CG iterations a step",
                )
    lines += [""]
    return lines + _interactive()


INTERACTIVE = 1.0 / 60.0  # [s] the step of an interactive session
INTERACTIVE_TOLERANCES = (1e-6, Settings.cg_tolerance, 0.03, 0.1)
INTEGRATORS = {"implicit": "implicit Euler", "bdf2": "BDF2"}


def _interactive() -> list[str]:
    """Each integrator at the interactive step with each tolerance, on the reference sheets of
    the run time against error section: the error over its first 0.4 s and over all 60 frames."""
    interval = wp.DURATION / wp.FRAMES
    references = {n: wp.reference(n) for n in (11, 21)}
    lines = [
        f"At the interactive step, dt = 1/{round(1 / INTERACTIVE)} s: the sheets of the run time "
        f"against error section (tilted, {wp.DURATION:g} s undamped) against their Radau "
        f"reference, RMS vertex distance over the first {wp.EARLY_FRAMES * interval:g} s and over "
        f"all {wp.FRAMES} frames, 11 x 11 / 21 x 21 [mm].",
        "",
        "| integrator | tolerance | CG iterations a step | first "
        f"{wp.EARLY_FRAMES * interval:g} s [mm] | {wp.FRAMES} frames [mm] |",
        "|---|---|---|---|---|",
    ]
    for method, name in INTEGRATORS.items():
        for tolerance in INTERACTIVE_TOLERANCES:
            progress(f"bench: CG tolerance at 1/60 s, {name}, {tolerance:g}")
            first, whole, iterations = [], [], []
            for n, reference in references.items():
                sim = wp.tilted_sheet(
                    n, time_step=INTERACTIVE, integrator=method, cg_tolerance=tolerance
                )
                samples, wall, mean = sampled_run(sim, wp.DURATION, interval)
                run = wp.assess(method, tolerance, np.stack(samples), wall, False, reference)
                first.append(run.early_error)
                whole.append(run.frame_error)
                iterations.append(mean)
            lines.append(
                f"| {name} | {tolerance:g} | {'/'.join(f'{i:.1f}' for i in iterations)} | "
                + " | ".join(
                    "/".join(f"{1e3 * e:.3g}" for e in errors) for errors in (first, whole)
                )
                + " |"
            )
    lines += [""]
    return lines
