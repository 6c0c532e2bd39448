"""The cantilever validation section of docs/benchmarks/accuracy.md (the problem and its
measurements: its_sim_node/validation/cantilever.py)."""

from __future__ import annotations

from its_sim_node.validation import figures as readme
from its_sim_node.errors import SolverError
from its_sim_node.validation.cantilever import (
    P_MAX,
    SZE,
    THICKNESS,
    YOUNG,
    calibrated_bending,
    large_deflection,
    small_deflection_ratio,
    tip_path,
)


def report(progress) -> list[str]:
    """The validation section of docs/benchmarks/accuracy.md."""
    lines = [
        "## Physics validation: cantilever strip",
        "",
        "L = 10, b = 1, t = 0.1, E = 1.2e6, nu = 0 (EI = 100), clamped at x = 0, tip load; "
        "static equilibrium by Newton's method with the model's own forces and stiffness "
        "(`its_sim_node.physics.statics`). Discrete Shells k_b calibrated from EI through the "
        "strip's curvature tensor (docs/physics.md), not fitted. Columns: quads along the "
        "strip; rows: quads across.",
        "",
        "### Small deflection (P = 1e-3 N) against Euler-Bernoulli P L^3 / 3EI",
        "",
        "| columns x rows | calibrated k_b [N m] | tip / Euler-Bernoulli | error |",
        "|---|---|---|---|",
    ]
    for columns, rows in [(10, 1), (20, 1), (40, 1), (80, 1), (20, 2), (40, 2), (40, 4)]:
        progress(f"bench: cantilever small deflection {columns} x {rows}")
        k_b = calibrated_bending(columns, rows + 1)
        ratio = small_deflection_ratio(columns, rows + 1)
        lines.append(
            f"| {columns} x {rows} | {k_b:.2f} | {ratio:.4f} | {100 * (ratio - 1):+.2f} % |"
        )
        if (columns, rows) in ((40, 1), (80, 1)):
            readme.headline(
                "validation",
                f"- cantilever strip, {columns} x {rows} cells: small deflection "
                f"{100 * (ratio - 1):+.2f} % of Euler-Bernoulli",
            )
    lines += [
        "",
        "The error falls as 1/columns (first order: the hinges lump the curvature).",
        "",
        "### Large deflection against Sze, Liu & Lo (2004), P_max = 4 N",
        "",
        "| columns x rows | P / P_max | -u (ref) | -u | error | w (ref) | w | error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for columns, rows in [(20, 1), (40, 1), (80, 1), (40, 4)]:
        progress(f"bench: cantilever large deflection {columns} x {rows}")
        worst = 0.0
        for fraction, tip in large_deflection(columns, rows + 1).items():
            u, w = SZE[fraction]
            lines.append(
                f"| {columns} x {rows} | {fraction:g} | {u:.3f} | {tip.shortening:.3f} | "
                f"{100 * (tip.shortening / u - 1):+.1f} % | {w:.3f} | {tip.deflection:.3f} | "
                f"{100 * (tip.deflection / w - 1):+.1f} % |"
            )
            worst = max(worst, abs(tip.shortening / u - 1), abs(tip.deflection / w - 1))
        if (columns, rows) in ((40, 1), (80, 1)):
            readme.headline(
                "validation",
                f"- cantilever strip, {columns} x {rows} cells: large deflections within "
                f"{100 * worst:.1f} % of Sze, Liu & Lo (2004)",
            )
    lines += [
        "",
        "### Each membrane model (40 x 2)",
        "",
        "The same strip and calibrated bending with the membrane of the material's constants "
        "(E = 1.2e6, nu = 0, t = 0.1) instead of edge springs of E t: the strip bends almost "
        "without stretching, so the membrane model should barely matter.",
        "",
        "| membrane | small deflection / Euler-Bernoulli | worst large-deflection error |",
        "|---|---|---|",
    ]
    for membrane in ("spring", "discrete_shells", "stvk"):
        progress(f"bench: cantilever with the {membrane} membrane")
        ratio = small_deflection_ratio(40, 3, membrane_model=membrane)
        worst = 0.0
        for fraction, tip in large_deflection(40, 3, membrane_model=membrane).items():
            u, w = SZE[fraction]
            worst = max(worst, abs(tip.shortening / u - 1), abs(tip.deflection / w - 1))
        lines.append(f"| {membrane} | {ratio:.4f} | {100 * worst:.1f} % |")
        if membrane == "stvk":
            readme.headline(
                "validation",
                f"- cantilever strip, 40 x 2 cells, stvk membrane: small deflection "
                f"{100 * (ratio - 1):+.2f} % of Euler-Bernoulli, large deflections within "
                f"{100 * worst:.1f} % of Sze, Liu & Lo",
            )
    lines += [
        "",
        "### The shape-operator bending (stvk membrane)",
        "",
        "The plate's own D = E t^3 / 12 (nu = 0), nothing calibrated; the clamp's two held "
        "columns make rigid triangles, which the edge's hinges turn against.",
        "",
        "| columns x rows | small deflection / Euler-Bernoulli | worst large-deflection error |",
        "|---|---|---|",
    ]
    rigidity = YOUNG * THICKNESS**3 / 12.0
    for columns, rows in [(20, 1), (40, 1), (80, 1), (40, 4)]:
        progress(f"bench: cantilever {columns} x {rows}, shape_operator bending")
        options = dict(
            bending_model="shape_operator", bending_stiffness=rigidity, membrane_model="stvk"
        )
        ratio = small_deflection_ratio(columns, rows + 1, **options)
        worst = 0.0
        for fraction, tip in large_deflection(columns, rows + 1, **options).items():
            u, w = SZE[fraction]
            worst = max(worst, abs(tip.shortening / u - 1), abs(tip.deflection / w - 1))
        lines.append(f"| {columns} x {rows} | {ratio:.4f} | {100 * worst:.1f} % |")
        if (columns, rows) == (40, 1):
            readme.headline(
                "validation",
                f"- cantilever strip, 40 x 1 cells, shape_operator bending: small deflection "
                f"{100 * (ratio - 1):+.2f} % of Euler-Bernoulli, large deflections within "
                f"{100 * worst:.1f} % of Sze, Liu & Lo",
            )
    lines += [
        "",
        "### The thesis's spring bending on the same strip (40 x 1)",
        "",
        "A bending spring joins the two vertices opposite a hinge; on a flat strip its length "
        "changes only to second order in the fold angle, so it has no stiffness against a "
        "small deflection and no k_s can be calibrated from EI "
        "(`forces.shell_stiffness_equivalent_to_springs` is 0 at 0 degrees).",
        "",
        "| k_s [N/m] | tip w at P = 1e-3 N (Euler-Bernoulli 0.0033) | w at P_max / 4 "
        "(ref 3.015) | w at P_max (ref 6.698) |",
        "|---|---|---|---|",
    ]
    for k_s in (1e3, 1e5, 1e6):
        progress(f"bench: cantilever spring bending k_s = {k_s:g}")
        row = [f"{k_s:g}"]
        for loads in ([1e-3], [P_MAX / 8, P_MAX / 4, P_MAX]):
            try:
                path = tip_path(
                    40,
                    2,
                    loads,
                    bending_model="spring",
                    bending_stiffness=k_s,
                    tolerance=1e-6,
                    max_iterations=3000,
                )
                values = [path[0]] if len(loads) == 1 else [path[1], path[2]]
                row += [f"{t.deflection:.3f}" for t in values]
            except SolverError as error:  # a failed solve is a result here, not a crash
                row += [f"no equilibrium ({type(error).__name__})"] * (1 if len(loads) == 1 else 2)
        lines.append("| " + " | ".join(row) + " |")
    lines += [""]
    return lines
