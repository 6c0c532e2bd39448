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
