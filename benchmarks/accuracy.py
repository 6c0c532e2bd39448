"""`make bench` (accuracy part): validation, run time against error, the stress matrix.

Writes docs/benchmarks/accuracy.md, work-precision.png and stress.png. Progress goes to
stderr. `python accuracy.py validation|precision|stress` runs one section (the others keep
their last output in the page only when run together).
"""

from __future__ import annotations

import math
import sys

import numpy as np

import cantilever
import stress
import work_precision as wp
from run import OUT, machine, progress

PRECISION_SWEEPS = {
    "implicit": [1 / 30 / 2**k for k in range(1, 8)],  # dt [s]: 1/60 .. 1/3840
    "implicit-cg": [1e-1, 1e-2, 1e-3, 1e-4, 1e-6],  # CG tolerance at dt = 1/960 s
    "adaptive": [3e-2, 1e-2, 3e-3, 1e-3, 3e-4],  # max position change per step [m]
    "explicit": [1 / 30 / 2**k for k in (9, 10, 11)],  # dt [s]
}
LABELS = {
    "implicit": "implicit Euler, fixed dt",
    "implicit-cg": "implicit Euler, dt = 1/960 s, CG tolerance",
    "adaptive": "implicit Euler, adaptive step (position bound)",
    "explicit": "explicit Euler, fixed dt",
}
TARGET = 1e-3  # [m] RMS


def precision_section() -> list[str]:
    lines = [
        "## Run time against error",
        "",
        "The performance benchmark's sheet, hanging from its two pinned corners and released "
        "30 degrees off the vertical, 2 s without damping. Reference: scipy's Radau, "
        "rtol = atol = 1e-10, with the model's own sparse Jacobian. Error: RMS vertex distance at "
        "2 s, and over 60 frames 1/30 s apart. Wall time: the 2 s of simulation, one core.",
        "",
    ]
    curves = {}
    for n in (11, 21):
        progress(f"bench: reference {n} x {n} (Radau, cached in build/reference/)")
        reference = wp.reference(n)
        lines += [
            f"### {n} x {n}",
            "",
            "| method | dt / tolerance / bound | wall [s] | error at 2 s [m] | over frames [m] "
            "| diverged |",
            "|---|---|---|---|---|---|",
        ]
        for method, knobs in PRECISION_SWEEPS.items():
            runs = []
            for knob in knobs:
                if method == "explicit" and n > 11 and knob < knobs[1]:
                    continue  # minutes of forward Euler that only diverge the same way
                progress(f"bench: {n} x {n} {method} {knob:.3g}")
                run = wp.measure(n, method, knob, reference)
                runs.append(run)
                lines.append(
                    f"| {LABELS[method]} | {knob:.3g} | {run.wall:.2f} | "
                    f"{run.final_error:.3g} | {run.frame_error:.3g} | "
                    f"{'yes' if run.diverged else 'no'} |"
                )
            curves[(n, method)] = runs
        lines += [""]
        lines += _orders(n, curves)
    _plot_precision(curves)
    lines += ["![error against wall time](work-precision.png)", ""]
    return lines


def _orders(n: int, curves) -> list[str]:
    lines = []
    implicit = [r for r in curves[(n, "implicit")] if r.frame_error > 0]
    order = wp.slope([r.knob for r in implicit[-4:]], [r.frame_error for r in implicit[-4:]])
    cost = wp.slope([r.wall for r in implicit[-4:]], [r.frame_error for r in implicit[-4:]])
    lines.append(
        f"Order of implicit Euler over the four smallest steps: error ~ dt^{order:.2f}, "
        f"~ wall^{cost:.2f} (first order: 1 and -1)."
    )
    best = []
    for method in PRECISION_SWEEPS:
        reached = wp.time_to_reach(curves[(n, method)], TARGET)
        best.append((math.inf if reached is None else reached, method))
        lines.append(
            f"- {LABELS[method]}: "
            + (
                "never reaches 1 mm in the sweep"
                if reached is None
                else f"1 mm after {reached:.2f} s"
            )
        )
    fastest = min(best)
    if math.isfinite(fastest[0]):
        lines.append(f"\nFastest to 1 mm RMS over the frames at {n} x {n}: {LABELS[fastest[1]]}.")
    return lines + [""]


def _plot_precision(curves):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110, sharey=True)
    for ax, n in zip(axes, (11, 21)):
        for method in PRECISION_SWEEPS:
            runs = [r for r in curves.get((n, method), []) if math.isfinite(r.frame_error)]
            if runs:
                errors = [min(r.frame_error, 1e3) for r in runs]
                ax.loglog([r.wall for r in runs], errors, "o-", label=LABELS[method])
        ax.axhline(TARGET, color="gray", ls=":", label="1 mm")
        ax.set_title(f"{n} x {n} sheet, 2 s")
        ax.set_xlabel("wall time [s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("RMS vertex error over 60 frames [m]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "work-precision.png")


def stress_section() -> list[str]:
    cases = stress.matrix()
    outcomes = []
    for index, case in enumerate(cases):
        if index % 10 == 0:
            progress(f"bench: stress case {index + 1} / {len(cases)}")
        outcomes.append(stress.run(case))
    failed = [o for o in outcomes if not o.passed]
    lines = [
        "## Stress matrix",
        "",
        f"{len(outcomes)} cases, {len(failed)} failed. Stiffness in m g / L "
        "(9.81 N/m per unit); each case 0.5 s simulated or "
        f"{stress.WALL_LIMIT:g} s of wall time, whichever comes first. Pass: implicit never "
        "NaN or unbounded energy; explicit stable or divergence reported. Energy growth: the "
        "largest rise above the energy at the start (or at a parameter change), in units of "
        "the scene's energy scale (m g L plus the kinetic and elastic energy at the start).",
        "",
        "![stress matrix](stress.png)",
        "",
        "| group | case | integrator | stiffness | dt [s] | simulated [s] | NaN | energy growth "
        "| CG failures | clamped steps | rejected | smallest step [s] | penetration [m] "
        "| verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        c = o.case
        lines.append(
            f"| {c.group} | {c.name} | {c.integrator} | {c.stiffness:g} | {c.time_step:.3g} | "
            f"{o.simulated:.3f} | {'NaN' if o.nan else '-'} | {o.energy_growth:.3g} | "
            f"{o.cg_failures} | {o.clamped_steps} | {o.rejected} | {o.smallest_step:.2g} | "
            f"{o.penetration:.2g} | {o.verdict} |"
        )
    _plot_stress(outcomes)
    return lines + [""]


VERDICTS = ("stable", "stable, divergence reported", "diverged (reported)", "FAIL")


def _plot_stress(outcomes):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    colors = ListedColormap(["#4caf50", "#ffc107", "#ff7043", "#b71c1c"])
    swing = [o for o in outcomes if o.case.group == "swing"]
    fig, axes = plt.subplots(
        1, 4, figsize=(15, 4), dpi=110, gridspec_kw=dict(width_ratios=[1, 1, 1, 1.3])
    )
    for ax, integrator in zip(axes, stress.INTEGRATORS):
        grid = np.full((len(stress.STIFFNESSES), len(stress.TIME_STEPS)), np.nan)
        for o in swing:
            if o.case.integrator == integrator:
                i = stress.STIFFNESSES.index(o.case.stiffness)
                j = stress.TIME_STEPS.index(o.case.time_step)
                grid[i, j] = VERDICTS.index(o.verdict)
        ax.imshow(grid, cmap=colors, vmin=-0.5, vmax=3.5, origin="lower", aspect="auto")
        ax.set_xticks(range(len(stress.TIME_STEPS)), [f"{dt:.2g}" for dt in stress.TIME_STEPS])
        ax.set_yticks(range(len(stress.STIFFNESSES)), [f"{k:.0e}" for k in stress.STIFFNESSES])
        ax.set_xlabel("dt [s]")
        ax.set_title(f"swinging sheet: {integrator}", fontsize=9)
    axes[0].set_ylabel("stiffness [m g / L]")
    others = [o for o in outcomes if o.case.group != "swing"]
    groups = sorted({o.case.group for o in others})
    counts = np.array(
        [
            [sum(1 for o in others if o.case.group == g and o.verdict == v) for v in VERDICTS]
            for g in groups
        ]
    )
    left = np.zeros(len(groups))
    ax = axes[3]
    for k, verdict in enumerate(VERDICTS):
        ax.barh(groups, counts[:, k], left=left, color=colors.colors[k], label=verdict)
        left += counts[:, k]
    ax.set_xlabel("cases")
    ax.set_title("other groups", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(OUT / "stress.png")


def main(argv) -> int:
    sections = argv[1:] or ["validation", "precision", "stress"]
    OUT.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Accuracy and stability",
        "",
        f"Machine: {machine()}; one core (`taskset -c 0`).",
        "",
    ]
    for section in sections:
        if section == "validation":
            lines += cantilever.report(progress)
        elif section == "precision":
            lines += precision_section()
        elif section == "stress":
            lines += stress_section()
        else:
            print(
                f"unknown section {section!r}; allowed: validation, precision, stress",
                file=sys.stderr,
            )
            return 2
    (OUT / "accuracy.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
