"""The shell obstacle course section of docs/benchmarks/accuracy.md and shells.png (the
problems and their solution: its_sim_node/validation/shells.py)."""

from __future__ import annotations

import math

from its_sim_node.validation import shells
from its_sim_node.validation.shells import MODELS, SHELLS, Result, solve, solve_problem

# (membrane, bending) pairs of the table: every membrane with Discrete Shells' hinges, and the
# continuum membrane with the shape-operator bending
PAIRS = [(membrane, "discrete_shells") for membrane in MODELS] + [("stvk", "shape_operator")]


def _order(coarse: Result, fine: Result) -> str:
    """The observed order of convergence between two refinements (n doubled)."""
    e0, e1 = abs(coarse.ratio - 1.0), abs(fine.ratio - 1.0)
    if not (math.isfinite(e0) and math.isfinite(e1)) or e1 == 0.0 or e0 == 0.0:
        return "-"
    return f"{math.log2(e0 / e1):.2f}"


def report(progress) -> list[str]:
    """The shell obstacle course section of docs/benchmarks/accuracy.md (and shells.png), its
    finest results as README headlines."""
    from its_sim_node.validation import figures as readme

    lines = [
        "## Physics validation: the shell obstacle course",
        "",
        shells.__doc__.split("\n\n", 1)[1].replace("\n", " ").strip(),
        "",
        "Goal: within 5 % of each reference at the finest mesh. Order: log2 of the error's fall "
        "from the previous refinement (n doubled).",
        "",
    ]
    results: dict[tuple[str, str], list[Result]] = {}
    for shell, (build, sizes) in SHELLS.items():
        problem = build(sizes[0])
        lines += [
            f"### {problem.name} (reference {problem.reference:g})",
            "",
            "| membrane | bending | n | vertices | displacement | / reference | error | order "
            "| Newton | seconds |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for membrane, bending in PAIRS:
            runs = []
            for n in sizes:
                progress(f"bench: {problem.name}, n = {n}, {membrane} membrane, {bending}")
                runs.append(solve(shell, n, membrane, bending))
            results[(shell, membrane, bending)] = runs
            for k, r in enumerate(runs):
                order = _order(runs[k - 1], r) if k else "-"
                shown = (
                    f"{r.displacement:.5g} | {r.ratio:.4f} | {100 * (r.ratio - 1):+.1f} %"
                    if math.isfinite(r.displacement)
                    else f"no equilibrium: {r.failure} | - | -"
                )
                lines.append(
                    f"| {membrane} | {bending} | {r.n} | {r.vertices} | {shown} | {order} | "
                    f"{r.newton} | {r.seconds:.2f} |"
                )
            finest = runs[-1]
            readme.headline(
                "shells",
                f"- {problem.name}, {membrane} membrane, {bending} bending, {finest.vertices} "
                f"vertices: {100 * (finest.ratio - 1):+.1f} % of the reference",
            )
        lines.append("")
    lines += _course_verdict(results)
    _plot(results)
    return lines + [
        "![the shell obstacle course: displacement over reference by mesh](shells.png)",
        "",
    ]


def _course_verdict(results: dict) -> list[str]:
    """What the finest meshes say, from the results: which pairs are within the 5 % goal."""
    lines = ["Within 5 % of every reference at the finest mesh:", ""]
    for membrane, bending in PAIRS:
        finest = [results[(shell, membrane, bending)][-1] for shell in SHELLS]
        errors = ", ".join(f"{r.shell} {100 * (r.ratio - 1):+.1f} %" for r in finest)
        met = all(math.isfinite(r.ratio) and abs(r.ratio - 1) <= 0.05 for r in finest)
        lines.append(
            f"- {membrane} membrane, {bending} bending: {'yes' if met else 'no'} ({errors})"
        )
    lines += [
        "",
        'Why (docs/physics.md, "The shell obstacle course"): Discrete Shells\' hinge energy has '
        "one stiffness, calibrated on cylindrical bending, and an implied Poisson ratio of its "
        "own whatever the material's, so twist and anticlastic bending cost up to "
        "(1 + 1/3) / (1 - nu) times the plate's; the edge-based membranes lock on the roof. The "
        "shape-operator bending is the plate's energy with its Poisson ratio on Morley's "
        "triangle, which converges on any triangulation (the plate table below).",
        "",
    ]
    return lines


PLATE_SIZES = (8, 16, 32, 64)


def plates_report(progress) -> list[str]:
    """The plate section: Timoshenko's square plates with the shape-operator bending on each
    triangulation (its_sim_node/validation/plates.py), and Discrete Shells on the same."""
    from its_sim_node.validation import figures as readme
    from its_sim_node.validation import plates

    lines = [
        "## Physics validation: square plates",
        "",
        plates.__doc__.replace("\n", " ").strip(),
        "",
        "Goal: within 2 % of Timoshenko's coefficients. Order: log2 of the error's fall from "
        "the previous n. Discrete Shells: k_b from the plate's D on each mesh.",
        "",
        "| support | triangulation | bending | n | w / reference | error | order | Newton |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for support in ("simply_supported", "clamped"):
        for triangulation in plates.TRIANGULATIONS:
            for bending in ("shape_operator", "discrete_shells"):
                runs = []
                for n in PLATE_SIZES:
                    progress(f"bench: {support} plate, {triangulation}, n = {n}, {bending}")
                    problem = plates.under_pressure(n, support, triangulation)
                    runs.append(solve_problem(problem, "stvk", bending, support, n))
                for k, r in enumerate(runs):
                    order = _order(runs[k - 1], r) if k else "-"
                    lines.append(
                        f"| {support.replace('_', ' ')} | {triangulation} | {bending} | {r.n} | "
                        f"{r.ratio:.4f} | {100 * (r.ratio - 1):+.2f} % | {order} | {r.newton} |"
                    )
                if bending == "shape_operator":
                    readme.headline(
                        "plates",
                        f"- {support.replace('_', ' ')} plate, {triangulation} triangles, "
                        f"n = {runs[-1].n}: {100 * (runs[-1].ratio - 1):+.2f} % of Timoshenko's",
                    )
    lines += [
        "",
        "Pure twist (corner load; w = P a^2 / (2 D (1 - nu))), the Poisson ratio it gives back "
        f"(the material's: {plates.POISSON}):",
        "",
        "| triangulation | bending | n | w / reference | nu recovered |",
        "|---|---|---|---|---|",
    ]
    for triangulation in plates.TRIANGULATIONS:
        for bending in ("shape_operator", "discrete_shells"):
            for n in PLATE_SIZES[:2]:
                progress(f"bench: twisted plate, {triangulation}, n = {n}, {bending}")
                r = solve_problem(plates.twisted(n, triangulation), "stvk", bending, "twist", n)
                nu = plates.recovered_poisson_ratio(r.ratio)
                lines.append(f"| {triangulation} | {bending} | {n} | {r.ratio:.4f} | {nu:.4f} |")
    return lines + [""]


def cost_report(progress, n: int = 101, rounds: int = 5, steps: int = 10) -> list[str]:
    """The step cost of the shape-operator bending against Discrete Shells: the benchmark sheet
    of n x n at dt = 1/60 s, the two stepped in alternating rounds in one process."""
    import statistics
    import time

    from its_sim_node.physics import threads
    from its_sim_node.validation import figures as readme
    from its_sim_node.validation.sheets import PLATE_BENDING, swinging_sheet

    threads.configure()
    sims = {"discrete_shells": swinging_sheet(n, time_step=1 / 60)}
    sims["shape_operator"] = swinging_sheet(n, time_step=1 / 60)
    start = time.perf_counter()
    sims["shape_operator"].set_material(
        0, bending_model="shape_operator", bending_stiffness=PLATE_BENDING, poisson_ratio=0.3
    )
    sims["shape_operator"].step()  # builds and factorises the coupling
    build = time.perf_counter() - start
    for sim in sims.values():
        for _ in range(3):
            sim.step()
    times = {name: [] for name in sims}
    for r in range(rounds):
        progress(f"bench: step cost at {n} x {n}, round {r + 1} of {rounds}")
        for name, sim in sims.items():
            t = time.perf_counter()
            for _ in range(steps):
                sim.step()
            times[name].append((time.perf_counter() - t) / steps)
    ds, so = (statistics.median(times[k]) for k in ("discrete_shells", "shape_operator"))
    ratio = so / ds
    readme.headline(
        "shell_cost",
        f"- a step of the {n} x {n} sheet at dt = 1/60 s with the shape-operator bending: "
        f"{ratio:.2f} times the Discrete Shells step",
    )
    return [
        "## Step cost of the shape-operator bending",
        "",
        f"The benchmark sheet, {n} x {n} vertices, dt = 1/60 s, implicit Euler, each bending "
        f"model stepped {steps} steps a round in {rounds} alternating rounds (medians).",
        "",
        "| bending | step [ms] | / Discrete Shells |",
        "|---|---|---|",
        f"| discrete_shells | {1e3 * ds:.1f} | 1.00 |",
        f"| shape_operator | {1e3 * so:.1f} | {ratio:.2f} |",
        "",
        f"Building and factorising its coupling once for the mesh (on the first step after the "
        f"switch, with that step): {build:.2f} s. Goal: at most 1.3 times.",
        "",
    ]


def _plot(results: dict) -> None:
    from common import OUT, pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, len(SHELLS), figsize=(12, 3.8))
    for ax, shell in zip(axes, SHELLS):
        for membrane, bending in PAIRS:
            runs = [r for r in results[(shell, membrane, bending)] if math.isfinite(r.ratio)]
            label = membrane if bending == "discrete_shells" else f"{membrane} + {bending}"
            ax.plot([r.vertices for r in runs], [r.ratio for r in runs], "o-", label=label)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axhspan(0.95, 1.05, color="0.9")
        ax.set_xscale("log")
        ax.set_xlabel("vertices")
        ax.set_title(SHELLS[shell][0](SHELLS[shell][1][0]).name, fontsize=10)
    axes[0].set_ylabel("displacement / reference")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "shells.png")
    plt.close(fig)
