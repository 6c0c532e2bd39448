"""`make bench` (accuracy part): validation, run time against error, CG's tolerance, stress,
the undamped sheet's energy.

Writes docs/benchmarks/accuracy.md, work-precision.png, stress.png and energy.png. Progress goes
to stderr. `python accuracy.py validation|shells|precision|tolerance|stress|energy` runs those
sections and keeps the page's others as they were.
"""

from __future__ import annotations

import math
import sys

import numpy as np

import cantilever
import cg_tolerance
import shells
from its_sim_node.physics import statics, threads
from its_sim_node.validation import stress
from its_sim_node.validation import work_precision as wp
from its_sim_node.validation import figures as readme
from common import OUT, machine, progress, pyplot

PRECISION_SWEEPS = {
    "implicit": [1 / 30 / 2**k for k in range(1, 10)],  # dt [s]: 1/60 .. 1/15360
    "bdf2": [1 / 30 / 2**k for k in range(1, 10)],
    "implicit-cg": [1e-1, 1e-2, 1e-3, 1e-4, 1e-6],  # CG tolerance at dt = 1/960 s
    "adaptive": [3e-2, 1e-2, 3e-3, 1e-3, 3e-4],  # max position change per step [m]
    "explicit": [1 / 30 / 2**k for k in (9, 10, 11)],  # dt [s]
}
LABELS = {
    "implicit": "implicit Euler, fixed dt",
    "bdf2": "BDF2, fixed dt",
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
        "2 s, over the 60 frames 1/30 s apart, and over the first 12 frames (0.4 s). Wall time: "
        "the 2 s of simulation, one core.",
        "",
    ]
    curves = {}
    for n in (11, 21):
        progress(f"bench: reference {n} x {n} (Radau, cached in build/reference/)")
        reference = wp.reference(n)
        lines += [
            f"### {n} x {n}",
            "",
            "| method | dt / tolerance / bound | wall [s] | error at 2 s [m] | over 60 frames [m] "
            "| over the first 0.4 s [m] | diverged |",
            "|---|---|---|---|---|---|---|",
        ]
        rows = {method: [] for method in PRECISION_SWEEPS}
        for method, knob in _sweep_order(n):
            progress(f"bench: {n} x {n} {method} {knob:.3g}")
            if _compared(method, knob):
                run = _alternated(n, method, knob, reference)
            else:
                run = wp.measure(n, method, knob, reference)
            curves.setdefault((n, method), []).append(run)
            rows[method].append(
                f"| {LABELS[method]} | {knob:.3g} | {run.wall:.2f} | "
                f"{run.final_error:.3g} | {run.frame_error:.3g} | {run.early_error:.3g} | "
                f"{'yes' if run.diverged else 'no'} |"
            )
        lines += [row for method in PRECISION_SWEEPS for row in rows[method]] + [""]
        lines += _order_check(n, reference)
        lines += _orders(n, curves)
    _plot_precision(curves)
    lines += [
        "![error against wall time, and error against simulated time](work-precision.png)",
        "",
        "The undamped sheet is sensitive to small differences: two runs of one integrator at "
        "dt and dt/4 separate as far from each other as from the reference after about a "
        "second (right panel: the error of every step size grows to the same few millimetres). "
        "Over the first 0.4 s the errors are the integrators' own; implicit Euler's approach "
        "first order once the step resolves the membrane's vibrations (the order checks: "
        "above about 1e-4 s it damps vibrations the reference keeps, an error that shrinks "
        "more slowly than the step). Over "
        "the whole 2 s they are mostly this separation, which no step size removes (Radau "
        "itself at rtol 1e-8 is 0.5 mm from rtol 1e-10 there).",
        "",
    ]
    return lines


def _sweep_order(n: int) -> list[tuple[str, float]]:
    """The sweeps' (method, knob) runs in the order they are made: implicit Euler and BDF2
    alternating step by step (their wall times are compared, and the machine's speed drifts
    from minute to minute), then the others."""
    pairs = [
        (method, step)
        for step in PRECISION_SWEEPS["implicit"]
        for method in ("implicit", "bdf2")
        if step in PRECISION_SWEEPS[method]
    ]
    for method, knobs in PRECISION_SWEEPS.items():
        for knob in knobs:
            if method == "explicit" and n > 11 and knob < knobs[1]:
                continue  # minutes of forward Euler that only diverge the same way
            if (method, knob) not in pairs:
                pairs.append((method, knob))
    return pairs


ROUNDS = 5  # alternating rounds of the runs BDF2 and implicit Euler are compared by
_rounds: dict = {}  # (n, dt) -> {method: (positions, walls, diverged)}


def _compared(method: str, knob: float) -> bool:
    return method in ("implicit", "bdf2") and (
        COMPARED_STEPS[1] * 0.999 <= knob <= COMPARED_STEPS[0] * 1.001
    )


def _alternated(n: int, method: str, knob: float, reference):
    """The Run of a compared method at a step, its wall time the median of ROUNDS runs made
    alternating with the other method's at that step (the machine's speed drifts from minute
    to minute; a single run's time says little of a fifth of a second)."""
    key = (n, knob)
    if key not in _rounds:
        made = {m: [None, [], False] for m in ("implicit", "bdf2")}
        for _ in range(ROUNDS):
            for m, kept in made.items():
                positions, wall, diverged = wp.simulate(n, m, knob)
                kept[0], kept[2] = positions, kept[2] or diverged  # deterministic: the same
                kept[1].append(wall)
        _rounds[key] = made
    positions, walls, diverged = _rounds[key][method]
    return wp.assess(method, knob, positions, float(np.median(walls)), diverged, reference)


ORDER_STEPS = [1 / 30 / 2**k for k in range(5, 13)]  # 1/960 .. 1/122880 s


def _order_check(n: int, reference) -> list[str]:
    """Implicit Euler over the first 0.4 s down to dt = 8 us: the ratio of successive errors
    tends to 2 (first order) once dt resolves the membrane's vibrations (w dt << 1)."""
    lines = [
        f"Order of implicit Euler at {n} x {n} over the first 0.4 s, down to small steps:",
        "",
        "| dt [s] | error [m] | ratio to the next larger step |",
        "|---|---|---|",
    ]
    previous = None
    errors = []
    for dt in ORDER_STEPS:
        progress(f"bench: {n} x {n} order check dt = {dt:.3g}")
        positions, _, _ = wp.simulate(
            n,
            "implicit",
            dt,
            duration=wp.EARLY_FRAMES * wp.DURATION / wp.FRAMES,
            frames=wp.EARLY_FRAMES,
        )
        error = wp.errors(positions, reference[: wp.EARLY_FRAMES + 1])[1]
        errors.append(error)
        ratio = "" if previous is None else f"{previous / error:.2f}"
        lines.append(f"| {dt:.3g} | {error:.3g} | {ratio} |")
        previous = error
    order = wp.slope(ORDER_STEPS[-3:], errors[-3:])
    lines += ["", f"Slope over the three smallest steps: error ~ dt^{order:.2f}.", ""]
    readme.headline(
        "precision",
        f"- {n} x {n}: implicit Euler converges at first order (error ~ dt^{order:.2f} over the "
        f"first 0.4 s, dt {ORDER_STEPS[-3]:.2g} to {ORDER_STEPS[-1]:.2g} s)",
    )
    return lines


ORDER_NAMES = {
    "implicit": ("Implicit Euler", "first order: 1 and -1"),
    "bdf2": ("BDF2", "second order: 2 and -2"),
}
COMPARED_STEPS = (1 / 60, 1 / 960)  # BDF2 against implicit Euler over these steps


def _orders(n: int, curves) -> list[str]:
    lines = []
    for method, (name, expected) in ORDER_NAMES.items():
        runs = [r for r in curves[(n, method)] if r.frame_error > 0]
        for label, key, tail in (
            ("the first 0.4 s", "early_error", runs[:5]),
            ("the 60 frames", "frame_error", runs[-4:]),
        ):
            errors = [getattr(r, key) for r in tail]
            order = wp.slope([r.knob for r in tail], errors)
            cost = wp.slope([r.wall for r in tail], errors)
            lines.append(
                f"{name} over {label}, steps {tail[0].knob:.3g} to {tail[-1].knob:.3g} s: "
                f"error ~ dt^{order:.2f}, ~ wall^{cost:.2f} ({expected})."
            )
            if key == "early_error":
                readme.headline(
                    "precision",
                    f"- {n} x {n}: {name} over {label}, dt 1/60 to 1/960 s: error ~ dt^{order:.2f}",
                )
        lines.append("")
    lines += _against_backward_euler(n, curves)
    for early, window in ((True, "the first 0.4 s"), (False, "the 60 frames")):
        best = []
        for method in PRECISION_SWEEPS:
            reached = wp.time_to_reach(curves[(n, method)], TARGET, early=early)
            best.append((math.inf if reached is None else reached, method))
            lines.append(
                f"- {window}, {LABELS[method]}: "
                + (
                    "never reaches 1 mm in the sweep"
                    if reached is None
                    else f"1 mm in {reached:.2f} s"
                )
            )
        fastest = min(best)
        readme.headline(
            "precision",
            f"- {n} x {n}, to 1 mm RMS over {window}: "
            + (
                f"fastest {LABELS[fastest[1]]}, {fastest[0]:.2f} s of wall time"
                if math.isfinite(fastest[0])
                else "no method of the sweep gets there"
            ),
        )
        lines.append(
            f"- **fastest to 1 mm RMS over {window}: {LABELS[fastest[1]]}**"
            if math.isfinite(fastest[0])
            else f"- **no method reaches 1 mm RMS over {window}**"
        )
    return lines + [""]


def _against_backward_euler(n: int, curves) -> list[str]:
    """BDF2's error over its implicit Euler's at the same step and at the same wall time (on
    implicit Euler's curve, interpolated in log-log), for the steps of COMPARED_STEPS."""
    euler = {r.knob: r for r in curves[(n, "implicit")]}
    lines = [
        f"BDF2 against implicit Euler at {n} x {n} (error ratio: BDF2's over implicit Euler's; at "
        "equal wall time, implicit Euler's error interpolated on its curve at BDF2's wall time):",
        "",
        "| dt [s] | BDF2 wall [s] | implicit Euler wall [s] | window | ratio at the same dt "
        "| ratio at the same wall time |",
        "|---|---|---|---|---|---|",
    ]
    worst, largest_step = {}, {}
    for run in curves[(n, "bdf2")]:
        if not COMPARED_STEPS[1] * 0.999 <= run.knob <= COMPARED_STEPS[0] * 1.001:
            continue
        same_step = euler[run.knob]
        for window, key in (("first 0.4 s", "early_error"), ("60 frames", "frame_error")):
            at_wall, faster = _interpolated_error(curves[(n, "implicit")], run.wall, key)
            ratios = (getattr(run, key) / getattr(same_step, key), getattr(run, key) / at_wall)
            worst[window] = max(worst.get(window, 0.0), ratios[1])
            if abs(run.knob - COMPARED_STEPS[0]) < 1e-9:
                largest_step[window] = ratios[0]
            lines.append(
                f"| 1/{round(1 / run.knob)} | {run.wall:.3f} | {same_step.wall:.3f} | {window} "
                f"| {ratios[0]:.3f} | {ratios[1]:.3f}{' *' if faster else ''} |"
            )
    lines += [
        "",
        f"Wall times: the median of {ROUNDS} runs, BDF2's and implicit Euler's alternating at "
        "each step. * BDF2 ran faster than implicit Euler's fastest run: the ratio is to the "
        "error of that run, which took longer.",
        "",
    ]
    for window, wall in worst.items():
        readme.headline(
            "precision",
            f"- {n} x {n}, {window}: BDF2's error {largest_step[window]:.2f} of implicit Euler's "
            f"at dt = 1/60 s, at most {wall:.2f} of it at equal wall time (dt 1/60 to 1/960 s)",
        )
    return lines


def _interpolated_error(runs, wall: float, key: str) -> tuple[float, bool]:
    """The error of a method's curve (runs) at a wall time, log-log between the runs around it,
    and whether the wall time is below the curve's fastest run (then that run's error: less
    time would only have given a larger one). Beyond its slowest run, the last two runs' slope."""
    points = sorted((r.wall, getattr(r, key)) for r in runs if getattr(r, key) > 0)
    # the fastest run to each error: a run both slower and less accurate than another is off
    # the curve (at the largest steps a step's cost is mostly fixed)
    curve = [p for k, p in enumerate(points) if all(q[1] > p[1] for q in points[:k])]
    if wall <= curve[0][0]:
        return curve[0][1], True
    walls = np.log([p[0] for p in curve])
    errors = np.log([p[1] for p in curve])
    if len(curve) == 1:
        return curve[0][1], False
    i = int(np.clip(np.searchsorted(walls, math.log(wall)), 1, len(curve) - 1))
    f = (math.log(wall) - walls[i - 1]) / (walls[i] - walls[i - 1])
    return float(math.exp(errors[i - 1] + f * (errors[i] - errors[i - 1]))), False


def _plot_precision(curves):
    plt = pyplot()

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), dpi=110)
    for ax, n in zip(axes, (11, 21)):
        for index, method in enumerate(PRECISION_SWEEPS):
            runs = [r for r in curves.get((n, method), []) if math.isfinite(r.frame_error)]
            if not runs:
                continue
            color = f"C{index}"
            walls = [r.wall for r in runs]
            ax.loglog(
                walls,
                [min(r.frame_error, 1e3) for r in runs],
                "o-",
                color=color,
                label=f"{LABELS[method]}: 60 frames",
            )
            ax.loglog(
                walls,
                [min(r.early_error, 1e3) for r in runs],
                "s--",
                color=color,
                alpha=0.6,
                label="  first 0.4 s",
            )
        ax.axhline(TARGET, color="gray", ls=":", label="1 mm")
        ax.set_title(f"{n} x {n} sheet, 2 s")
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel("RMS vertex error [m]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=6)
    ax = axes[2]
    times = wp.sample_times()
    for r in curves.get((11, "implicit"), []):
        ax.semilogy(times[1:], np.maximum(r.history[1:], 1e-12), label=f"dt = {r.knob:.2g} s")
    ax.set_title("11 x 11, implicit Euler: error against simulated time")
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("RMS vertex error [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "work-precision.png")


ENERGY_STEPS = (1 / 60, 1 / 240)  # [s]
ENERGY_DURATION = 10.0  # [s]
ENERGY_SIDE = 11


def energy_section() -> list[str]:
    """Backward Euler and BDF2 on the undamped tilted sheet: the energy the swing keeps."""
    n = ENERGY_SIDE
    sim = wp.tilted_sheet(n)
    model, material = sim.model, sim.experiments[0].material
    start = sim.experiments[0].state.positions
    hanging = statics.equilibrium(
        model, material, sim.settings, [0, n - 1], start=start, tolerance=1e-4
    )  # 1e-4 of a vertex's weight left (Newton stalls near 1e-5 on the nearly slack sheet):
    # the hanging energy to far more digits than the table shows
    rest = statics.potential_energy(
        model, material, sim.settings, hanging.positions, np.zeros((model.vertex_count, 3))
    )
    kept = {}
    for method in ("implicit", "bdf2"):
        for dt in ENERGY_STEPS:
            progress(f"bench: energy {method} dt = {dt:.3g}")
            kept[(method, dt)] = _energy_kept(n, method, dt, rest)
    _plot_energy(kept)
    marks = (1.0, 5.0, 10.0)
    lines = [
        "## Energy of the undamped swinging sheet",
        "",
        f"The run-time-against-error sheet ({n} x {n}, no damping) swinging for "
        f"{ENERGY_DURATION:g} s. Energy kept: (E(t) - E_hang) / (E(0) - E_hang), E the "
        "mechanical energy (kinetic, elastic, gravity) and E_hang that of the sheet hanging at "
        "rest (statics.equilibrium). The exact motion keeps all of it; what an integrator loses "
        "is its numerical damping.",
        "",
        "| integrator | dt [s] | " + " | ".join(f"kept at {t:g} s" for t in marks) + " |",
        "|---|---|" + "---|" * len(marks),
    ]
    for (method, dt), (times, fraction) in kept.items():
        at = [float(np.interp(t, times, fraction)) for t in marks]
        lines.append(
            f"| {_integrator(method)} | 1/{round(1 / dt)} | "
            + " | ".join(f"{a:.3f}" for a in at)
            + " |"
        )
        readme.headline(
            "energy",
            f"- undamped {n} x {n} sheet at dt = 1/{round(1 / dt)} s: "
            f"{_integrator(method)} keeps {at[-1]:.1%} of the swing's energy after "
            f"{ENERGY_DURATION:g} s",
        )
    return lines + ["", "![energy kept against time](energy.png)", ""]


def _integrator(method: str) -> str:
    """The integrator a sweep's method runs ("implicit Euler" of "implicit Euler, fixed dt")."""
    return LABELS[method].split(",")[0]


def _energy_kept(n: int, method: str, dt: float, rest: float):
    """(times, energy kept) every 1/30 s of a run."""
    sim = wp.tilted_sheet(n, integrator=method, time_step=dt)
    start = stress.energy(sim) - rest
    per_sample = max(1, round((1 / 30) / dt))
    times, fraction = [0.0], [1.0]
    for sample in range(round(ENERGY_DURATION * 30)):
        for _ in range(per_sample):
            sim.step()
        times.append((sample + 1) * per_sample * dt)
        fraction.append((stress.energy(sim) - rest) / start)
    return np.array(times), np.array(fraction)


def _plot_energy(kept):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for (method, dt), (times, fraction) in kept.items():
        style = "-" if method == "bdf2" else "--"
        ax.plot(
            times,
            fraction,
            style,
            label=f"{_integrator(method)}, dt = 1/{round(1 / dt)} s",
        )
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("energy kept")
    ax.set_ylim(0, 1.1)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(f"undamped {ENERGY_SIDE} x {ENERGY_SIDE} sheet")
    fig.tight_layout()
    fig.savefig(OUT / "energy.png")


def stress_section() -> list[str]:
    cases = stress.matrix()
    outcomes = []
    for index, case in enumerate(cases):
        if index % 10 == 0:
            progress(f"bench: stress case {index + 1} / {len(cases)}")
        outcomes.append(stress.run(case))
    failed = [o for o in outcomes if not o.passed]
    growths = {
        i: max((o.energy_growth for o in outcomes if o.last_integrator == i), default=0)
        for i in stress.IMPLICIT
    }
    readme.headline(
        "stress",
        f"- stress matrix: {len(outcomes)} cases, {len(failed)} failed; largest energy growth "
        + ", ".join(f"{i} {g:.3g}" for i, g in growths.items())
        + " energy scales",
    )
    lines = [
        "## Stress matrix",
        "",
        f"{len(outcomes)} cases, {len(failed)} failed. Stiffness in m g / L "
        "(9.81 N/m per unit); each case 0.5 s simulated or "
        f"{stress.WALL_LIMIT:g} s of wall time, whichever comes first. Pass: implicit "
        "(backward Euler, BDF2) never NaN or unbounded energy; explicit stable or divergence "
        "reported. Energy growth: the "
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
    plt = pyplot()
    from matplotlib.colors import ListedColormap

    colors = ListedColormap(["#4caf50", "#ffc107", "#ff7043", "#b71c1c"])
    swing = [o for o in outcomes if o.case.group == "swing"]
    count = len(stress.INTEGRATORS)
    fig, axes = plt.subplots(
        1,
        count + 1,
        figsize=(4 * count + 3, 4),
        dpi=110,
        gridspec_kw=dict(width_ratios=[1] * count + [1.3]),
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
    ax = axes[-1]
    for k, verdict in enumerate(VERDICTS):
        ax.barh(groups, counts[:, k], left=left, color=colors.colors[k], label=verdict)
        left += counts[:, k]
    ax.set_xlabel("cases")
    ax.set_title("other groups", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(OUT / "stress.png")


def main(argv) -> int:
    threads.configure()  # as the simulation node: BLAS on one thread
    sections = argv[1:] or list(SECTIONS)
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        print(
            f"unknown section {unknown[0]!r}; allowed: {', '.join(SECTIONS)}",
            file=sys.stderr,
        )
        return 2
    OUT.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Accuracy and stability",
        "",
        f"Machine: {machine()}; one core (`taskset -c 0`).",
        "",
    ]
    partial = set(sections) != set(SECTIONS)
    for section in sections:
        measured = SECTIONS[section][1]()
        if partial:  # the page's first line keeps the date of the sections not measured now
            measured[1:1] = ["", f"Measured alone: {machine()}."]
        lines += measured
    page = OUT / "accuracy.md"
    text = "\n".join(lines)
    if partial and page.exists():
        text = _merged(page.read_text(), text)
    page.write_text(text)
    readme.publish("accuracy", list(SECTIONS))
    print(text)
    return 0


def _merged(old: str, new: str) -> str:
    """The old page with the sections present in the new one replaced (a partial run)."""

    def parts(text):
        head, *rest = text.split("\n## ")
        return head, {p.split("\n", 1)[0]: "## " + p for p in rest}

    head, old_parts = parts(old)
    _, new_parts = parts(new)
    old_parts.update(new_parts)
    body = [old_parts[title] for title, _ in SECTIONS.values() if title in old_parts]
    return "\n".join([head.rstrip("\n"), ""] + [b.rstrip("\n") + "\n" for b in body])


SECTIONS = {  # name on the command line: (the page's heading, what writes it)
    "validation": ("Physics validation: cantilever strip", lambda: cantilever.report(progress)),
    "shells": ("Physics validation: the shell obstacle course", lambda: shells.report(progress)),
    "plates": ("Physics validation: square plates", lambda: shells.plates_report(progress)),
    "shell_cost": (
        "Step cost of the shape-operator bending",
        lambda: shells.cost_report(progress),
    ),
    "precision": ("Run time against error", precision_section),
    "tolerance": ("CG's tolerance at the benchmark sizes", cg_tolerance.section),
    "stress": ("Stress matrix", stress_section),
    "energy": ("Energy of the undamped swinging sheet", lambda: energy_section()),
}


if __name__ == "__main__":
    sys.exit(main(sys.argv))
