"""Physics validation: a cantilever strip against Euler-Bernoulli and Sze, Liu & Lo (2004).

The strip: L = 10, b = 1, t = 0.1, E = 1.2e6, nu = 0 (EI = 100), one short edge clamped, a
tip load P shared by the tip vertices, static equilibrium by Newton's method
(its_sim_node.physics.statics). The mesh runs from x = -h to L, the column at -h and the one
at 0 fixed: the clamp holds the slope at x = 0. Discrete Shells k_b is calibrated from EI
through the strip's curvature tensor (statics.beam_bending_coefficient), not fitted to the
answer. The membrane's spring constant is E t.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import readme
from its_sim_node.errors import SolverError
from its_sim_node.physics import Material, Model, Settings, generators
from its_sim_node.physics.mesh import Mesh
from its_sim_node.physics.statics import (
    beam_bending_coefficient,
    curvature_tensor,
    equilibrium,
)

LENGTH, WIDTH, THICKNESS, YOUNG = 10.0, 1.0, 0.1, 1.2e6
EI = YOUNG * WIDTH * THICKNESS**3 / 12.0  # 100 N m^2
P_MAX = 4.0  # [N]
# Sze, Liu & Lo 2004, cantilever strip under an end shear force: P / P_max -> (-u, w) [m]
SZE = {0.25: (0.563, 3.015), 0.5: (1.604, 4.933), 1.0: (3.286, 6.698)}


def strip(cells: int, h: float, rows: int, x0: float = 0.0) -> Model:
    """A strip `cells` quads long (spacing h) and WIDTH wide with `rows` vertex rows."""
    mesh = generators.sheet(cells * h, WIDTH, columns=cells + 1, rows=rows, diagonal="right")
    x = np.array(mesh.positions)
    x[:, 0] += x0
    return Model.build(Mesh(x, mesh.triangles, source=f"cantilever strip {cells} x {rows - 1}"))


def calibrated_bending(columns: int, rows: int) -> float:
    """k_b [N m] that gives the strip of `columns` quads over LENGTH the stiffness EI.

    The curvature tensor of a periodic stretch: the difference of two long strips of the same
    triangulation is exactly two cells, free of end effects."""
    h = LENGTH / columns
    cells = strip(42, h, rows)
    fewer = strip(40, h, rows)
    per_two_cells = curvature_tensor(cells) - curvature_tensor(fewer)
    return EI / beam_bending_coefficient(per_two_cells, 2 * h)


@dataclasses.dataclass(frozen=True)
class Tip:
    load: float  # P [N]
    shortening: float  # -u [m]
    deflection: float  # w [m]
    iterations: int  # Newton steps


def tip_path(
    columns: int,
    rows: int,
    loads,
    *,
    bending_model: str = "discrete_shells",
    bending_stiffness: float | None = None,
    membrane_model: str = "spring",
    tolerance: float = 1e-9,
    max_iterations: int = 300,
) -> list[Tip]:
    """Tip displacement at each load of the increasing sequence `loads` [N], each equilibrium
    started from the previous one (load stepping). The membrane: springs of E t per edge, or
    either model of the material's constants (E, nu = 0, t)."""
    h = LENGTH / columns
    model = strip(columns + 1, h, rows, x0=-h)
    if bending_stiffness is None:
        bending_stiffness = calibrated_bending(columns, rows)
    material = Material(
        membrane_stiffness=YOUNG * THICKNESS,
        membrane_damping=0.0,
        bending_stiffness=bending_stiffness,
        bending_damping=0.0,
        bending_model=bending_model,
        membrane_model=membrane_model,
        young_modulus=YOUNG,
        poisson_ratio=0.0,
        thickness=THICKNESS,
    )
    settings = Settings(gravity=(0.0, 0.0, 0.0), clamp_compression=False)
    x = model.rest_positions
    fixed = np.nonzero(x[:, 0] <= 1e-9 * LENGTH)[0]
    tip = np.nonzero(np.abs(x[:, 0] - LENGTH) <= 1e-9 * LENGTH)[0]
    shape, path = None, []
    for load in loads:
        forces = np.zeros_like(x)
        forces[tip, 2] = -load / len(tip)
        result = equilibrium(
            model,
            material,
            settings,
            fixed,
            loads=forces,
            start=shape,
            tolerance=tolerance,
            max_iterations=max_iterations,
        )
        shape = result.positions
        moved = shape[tip].mean(axis=0) - x[tip].mean(axis=0)
        path.append(Tip(load, -moved[0], -moved[2], result.iterations))
    return path


def small_deflection_ratio(columns: int, rows: int, **kwargs) -> float:
    """Tip deflection under P = 1e-3 N over Euler-Bernoulli's P L^3 / 3 EI."""
    load = 1e-3
    (tip,) = tip_path(columns, rows, [load], **kwargs)
    return tip.deflection / (load * LENGTH**3 / (3.0 * EI))


def large_deflection(columns: int, rows: int, **kwargs) -> dict[float, Tip]:
    """Tips at the three loads of SZE, reached in eight load steps."""
    fractions = np.linspace(0.0, 1.0, 9)[1:]
    path = tip_path(columns, rows, P_MAX * fractions, **kwargs)
    return {float(f): t for f, t in zip(fractions, path) if float(f) in SZE}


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
