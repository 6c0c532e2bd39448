"""Square plates against Timoshenko & Woinowsky-Krieger ("Theory of Plates and Shells", 1959):
under uniform pressure q, simply supported (w_max = 0.00406 q a^4 / D, tables 8) and clamped
(0.00126 q a^4 / D, table 35), at nu = 0.3; and a free plate twisted by corner loads (pure
twist, w = P x y / (2 D (1 - nu)): the one answer that sees Poisson's ratio, so the ratio it
gives recovers nu).

a = 1 m, t = 0.01 m, E = 2.1e11 Pa, nu = 0.3; each on three triangulations of n cells a side:
`right` diagonals (every vertex of valence 6), `alternate` diagonals (valences 4 and 8) and
`irregular` (the plate's interior vertices of the grid jittered by up to 0.3 of a cell, a fixed
seed, Delaunay-triangulated). Simply supported: the edges' vertices held in all directions.
Clamped: a ring of one cell outside the plate held too: its triangles, held at all three
corners, are rigid, and the edge's hinges turn against them (as the cantilever's clamp).
Twisted: three corners held vertically, the load P at the fourth, in-plane rigid motions held
at two corners.
"""

from __future__ import annotations

import numpy as np
import scipy.spatial

from its_sim_node.physics import Model, generators
from its_sim_node.physics.mesh import Mesh

from .shells import Problem

SIDE, THICKNESS, YOUNG, POISSON = 1.0, 0.01, 2.1e11, 0.3
RIGIDITY = YOUNG * THICKNESS**3 / (12.0 * (1.0 - POISSON**2))  # D [N m]
PRESSURE = 1e3  # q [Pa]
CORNER_LOAD = 1e2  # P [N]
COEFFICIENT = {"simply_supported": 0.00406, "clamped": 0.00126}
TRIANGULATIONS = ("right", "alternate", "irregular")


def square(n: int, triangulation: str, margin: int = 0) -> Model:
    """A square of n + 2 margin cells a side, its plate the middle n x n cells from 0 to SIDE."""
    cells = n + 2 * margin
    h = SIDE / n
    low, high = -margin * h, SIDE + margin * h
    if triangulation == "irregular":
        grid = np.linspace(low, high, cells + 1)
        y, x = np.meshgrid(grid, grid, indexing="ij")
        points = np.column_stack([x.ravel(), y.ravel()])
        inside = ((points > 0.5 * h) & (points < SIDE - 0.5 * h)).all(axis=1)  # the plate's
        jitter = np.random.default_rng(7).uniform(-0.3, 0.3, (int(inside.sum()), 2))
        points[inside] += h * jitter
        triangles = scipy.spatial.Delaunay(points).simplices
        mesh = Mesh(np.column_stack([points, np.zeros(len(points))]), triangles)
        return Model.build(mesh)
    mesh = generators.sheet(high - low, high - low, columns=cells + 1, diagonal=triangulation)
    positions = np.array(mesh.positions)
    positions[:, :2] += low
    return Model.build(Mesh(positions, np.array(mesh.triangles)))


def under_pressure(n: int, support: str, triangulation: str) -> Problem:
    """The plate under PRESSURE, `support` simply_supported or clamped; the measure: the
    deflection at the vertex nearest the centre."""
    clamped = support == "clamped"
    model = square(n, triangulation, margin=1 if clamped else 0)
    x = np.asarray(model.rest_positions, float)
    tolerance = 1e-9 * SIDE
    outside = (x[:, :2] < tolerance).any(axis=1) | (x[:, :2] > SIDE - tolerance).any(axis=1)
    held = np.zeros(x.shape, bool)
    held[outside] = True
    loads = np.zeros_like(x)
    loads[:, 2] = -PRESSURE * float(np.sum(model.triangle_area)) * np.asarray(model.mass_fraction)
    loads[outside] = 0.0
    centre = int(np.argmin(np.linalg.norm(x[:, :2] - SIDE / 2, axis=1)))

    def measure(shape):
        return float(-(shape[centre, 2] - x[centre, 2]))

    reference = COEFFICIENT[support] * PRESSURE * SIDE**4 / RIGIDITY
    name = f"{support.replace('_', ' ')} plate, {triangulation}"
    return Problem(name, model, YOUNG, POISSON, THICKNESS, held, loads, measure, reference)


def twisted(n: int, triangulation: str) -> Problem:
    """The free plate loaded by CORNER_LOAD at (a, a), held vertically at the other three
    corners (whose reactions make the corner loads of pure twist); the measure: the loaded
    corner's deflection, against P a^2 / (2 D (1 - nu))."""
    model = square(n, triangulation)
    x = np.asarray(model.rest_positions, float)

    def corner(cx, cy):
        return int(np.argmin(np.linalg.norm(x[:, :2] - (cx, cy), axis=1)))

    origin, right, top, far = corner(0, 0), corner(SIDE, 0), corner(0, SIDE), corner(SIDE, SIDE)
    held = np.zeros(x.shape, bool)
    held[[origin, right, top], 2] = True
    held[origin, :2] = True
    held[right, 1] = True
    loads = np.zeros_like(x)
    loads[far, 2] = CORNER_LOAD

    def measure(shape):
        return float(shape[far, 2] - x[far, 2])

    reference = CORNER_LOAD * SIDE**2 / (2.0 * RIGIDITY * (1.0 - POISSON))
    name = f"twisted plate, {triangulation}"
    return Problem(name, model, YOUNG, POISSON, THICKNESS, held, loads, measure, reference)


def recovered_poisson_ratio(ratio: float) -> float:
    """The nu a twisted plate's deflection / reference implies: w = P a^2 / (2 D (1 - nu))."""
    return 1.0 - (1.0 - POISSON) / ratio
