"""The shell obstacle course section of docs/benchmarks/accuracy.md and shells.png (the
problems and their solution: its_sim_node/validation/shells.py)."""

from __future__ import annotations

import math

from its_sim_node.validation import shells
from its_sim_node.validation.shells import MODELS, SHELLS, Result, solve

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
    lines += [
        'Why the goal is not met (docs/physics.md, "The shell obstacle course"). Discrete '
        "Shells' hinge energy has one stiffness, calibrated on cylindrical bending, and an "
        "implied Poisson ratio of its own (-1/3 on equilateral meshes) whatever the material's: "
        "twist and anticlastic bending cost up to (1 + 1/3) / (1 - nu) times the plate's, 1.9 "
        "at nu = 0.3. The hemisphere bends almost only that way: all three membranes give the "
        "same answer, 40 % too stiff, on every mesh. On the roof the membrane matters too: the "
        "edge-based membranes lock (too stiff, barely converging), the continuum's converges "
        "to about 8 % too stiff, where the bending's error is left. The pinched cylinder is too "
        "soft and falls toward the reference slowly. The shape-operator bending has the plate's "
        "Poisson term: it takes the hemisphere to the reference; it measures the change of "
        "curvature at the rest lengths, so a change of curvature made by stretching stores "
        "nothing, and the roof and the cylinder, carried by membrane and bending together, come "
        "out too soft.",
        "",
    ]
    _plot(results)
    return lines + [
        "![the shell obstacle course: displacement over reference by mesh](shells.png)",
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
