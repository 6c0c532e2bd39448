"""Bending `shape_operator`: the Kirchhoff plate's bending energy on each triangle's change of
curvature, with the plate's own Poisson response (docs/physics.md, "Shape-operator bending").

Each triangle's curvature is Morley's: the quadratic over the triangle that vanishes at its
corners and has given slopes sigma_l across the midpoints of its three edges (outward, against
the triangle's own plane) has the Hessian K = B sigma (B fixed by the rest triangle). Across an
inner edge, the two triangles' slopes add up to the hinge's turn u = theta - theta0: each takes
half of it, plus or minus a share psi of its own (sigma = s u / 2 +- psi, s the turn's sense in
the triangle); across a boundary edge the slope is free. A triangle pinned at its three corners
(terms.At.pinned) is rigid: it stores nothing and its neighbours take the whole turn (a clamp).
The energy is the plate's, (D / 2) A [nu tr(K)^2 + (1 - nu) tr(K^2)] summed over the triangles,
with D = `bending_stiffness` [N m] (from young_modulus, poisson_ratio and thickness when a scene
gives those) and nu = `poisson_ratio`, at its minimum over the shares and the free slopes:
quadratic in the turns, u^T S u with S the Schur complement of a fixed matrix over (u, psi, free
slopes), so that E = D u^T S u, its moments dE/du = 2 D S u cost one solve with a factorisation
made once for the rest shape, and rigid motions are force-free. Splitting each turn half and
half (psi = 0) is Grinspun et al.'s mid-edge shape operator, exact only on equilateral
triangles; relaxing the shares is what converges on any triangulation (Morley's element).

The Jacobian is each hinge's Gauss-Newton block at psi = 0 (2 D A_hh grad theta grad theta^T,
positive semi-definite; the relaxed S_hh is smaller, by 0.72 inside a regular mesh); damping
`bending_damping` [N m s] on each angle's rate, weighted as Discrete Shells' (|e| / h_e).
"""

from __future__ import annotations

import dataclasses
import functools
import threading

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from .. import kernels
from . import forms

PART = "bending"


@dataclasses.dataclass(frozen=True)
class Coupling:
    """E / D = u^T S u over the turns u, S = A - C R^-1 C^T: A (h, h) over the turns, C over
    the turns and the relaxed slopes, R over the relaxed slopes (factorised); diagonal: A's."""

    a: scipy.sparse.csr_matrix
    c: scipy.sparse.csr_matrix
    factor: object  # scipy.sparse.linalg.SuperLU of R
    diagonal: np.ndarray
    lock: threading.Lock = dataclasses.field(default_factory=threading.Lock, compare=False)

    def moments(self, u: np.ndarray) -> np.ndarray:
        """S u (h,)."""
        if self.factor is None:  # nothing to relax: no free triangle has a share
            return self.a @ u
        with self.lock:  # one SuperLU factor, solved from the experiments' threads
            relaxed = self.factor.solve(-(self.c.T @ u))
        return self.a @ u + self.c @ relaxed

    def dense(self) -> np.ndarray:
        """S (h, h), for the tests on small meshes."""
        if self.factor is None:
            return self.a.toarray()
        return self.a.toarray() - self.c.toarray() @ self.factor.solve(self.c.T.toarray())


@functools.lru_cache(maxsize=16)
def coupling(model, poisson_ratio: float, rigid: bytes = b"") -> Coupling:
    """The coupling of a model's turns for D = 1 and Poisson's ratio nu (module docstring);
    rigid: the indices (int64 bytes) of triangles held rigid, which store nothing and take no
    share of their edges' turns (their free neighbours take all of it: a clamp)."""
    triangles = np.asarray(model.triangles, np.int64)
    count, m = model.hinge_count, len(triangles)
    held = np.zeros(m, bool)
    held[np.frombuffer(rigid, np.int64)] = True
    hinge_of, sense = _edges(model)
    curvature = _slope_curvature(_rest_corners(model))  # (m, 3, 3): K per unit slope
    area = np.where(held, 0.0, np.asarray(model.triangle_area, float))
    nu = float(poisson_ratio)
    plate = 0.5 * (
        nu * np.outer([1.0, 1.0, 0.0], [1.0, 1.0, 0.0]) + (1.0 - nu) * np.diag([1, 1, 2])
    )
    form = area[:, None, None] * np.einsum("mkl,kq,mqr->mlr", curvature, plate, curvature)

    index, coefficient = _slopes(hinge_of, sense, held, count)
    values = (
        form[:, :, :, None, None]
        * coefficient[:, :, None, :, None]
        * coefficient[:, None, :, None, :]
    )
    size = 2 * count + int((hinge_of < 0).sum())
    full = scipy.sparse.coo_matrix(
        (
            values.ravel(),
            (
                np.broadcast_to(index[:, :, None, :, None], values.shape).ravel(),
                np.broadcast_to(index[:, None, :, None, :], values.shape).ravel(),
            ),
        ),
        shape=(size, size),
    ).tocsr()
    full.sum_duplicates()
    # the shares and slopes some free triangle has (a rigid one's are not unknowns)
    used = np.zeros(size, bool)
    used[index[coefficient != 0.0]] = True
    relaxed = count + np.flatnonzero(used[count:])
    a = full[:count, :count].tocsr()
    c = full[:count][:, relaxed].tocsr()
    r = full[relaxed][:, relaxed].tocsc()
    factor = scipy.sparse.linalg.splu(r, permc_spec="MMD_AT_PLUS_A") if r.shape[0] else None
    return Coupling(a, c, factor, a.diagonal().astype(float))


def _slopes(hinge_of, sense, held, count: int) -> tuple:
    """Each triangle's slope across each edge as at most two terms, (index, coefficient)
    (m, 3, 2) over the unknowns (count turns, count shares, one free slope per boundary edge):
    s u / 2 +- psi across an inner edge (the share's sign + in the hinge's first triangle), the
    whole turn s u where the triangle across is rigid, the free slope across a boundary edge;
    a rigid triangle's all zero."""
    m = len(hinge_of)
    inner = hinge_of >= 0
    rows = np.broadcast_to(np.arange(m)[:, None], hinge_of.shape)
    first, last = np.full(count, m), np.full(count, -1)
    np.minimum.at(first, hinge_of[inner], rows[inner])
    np.maximum.at(last, hinge_of[inner], rows[inner])
    h = np.maximum(hinge_of, 0)
    share = np.where(first[h] == rows, 1.0, -1.0)
    across_held = held[np.where(first[h] == rows, last[h], first[h])] & inner
    free_slot = 2 * count + np.cumsum(~inner).reshape(m, 3) - 1
    index = np.stack([np.where(inner, hinge_of, free_slot), np.where(inner, count + h, 0)], 2)
    coefficient = np.stack(
        [
            np.where(inner, np.where(across_held, sense, 0.5 * sense), 1.0),
            np.where(inner & ~across_held, share, 0.0),
        ],
        2,
    )
    coefficient[held] = 0.0
    return index, coefficient


def rigid_triangles(model, pinned) -> bytes:
    """The `coupling` key of the triangles whose three corners are all pinned (n,) bool."""
    if pinned is None:
        return b""
    corners = np.asarray(pinned, bool)[np.asarray(model.triangles, np.int64)]
    return np.flatnonzero(corners.all(axis=1)).astype(np.int64).tobytes()


def _rest_corners(model) -> np.ndarray:
    """Each triangle's corners in its own rest plane (m, 3, 2)."""
    x = np.asarray(model.rest_positions, float)
    corners = x[np.asarray(model.triangles, np.int64)]
    e1 = corners[:, 1] - corners[:, 0]
    normal = np.cross(e1, corners[:, 2] - corners[:, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    frame = np.stack([e1, np.cross(normal, e1)], axis=1)  # (m, 2, 3)
    return np.einsum("mac,mkc->mka", frame, corners - corners[:, :1])


def _slope_curvature(p: np.ndarray) -> np.ndarray:
    """(m, 3, 3): column l the Hessian (K_xx, K_yy, K_xy) of the quadratic over the triangle
    with corners p (m, 3, 2) that vanishes at the corners and has a unit outward slope across
    the midpoint of edge l (opposite corner l) and none across the other two."""
    m = len(p)
    ones, zeros = np.ones(m), np.zeros(m)
    # q = K_xx x^2 / 2 + K_yy y^2 / 2 + K_xy x y + b_x x + b_y y + c
    conditions = [
        np.stack([0.5 * x * x, 0.5 * y * y, x * y, x, y, ones], 1)
        for x, y in (p[:, k].T for k in range(3))
    ]
    for edge in range(3):
        a, b, opposite = p[:, (edge + 1) % 3], p[:, (edge + 2) % 3], p[:, edge]
        middle = 0.5 * (a + b)
        normal = np.stack([b[:, 1] - a[:, 1], a[:, 0] - b[:, 0]], 1)
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        inward = np.einsum("mc,mc->m", normal, opposite - middle) > 0
        normal[inward] *= -1.0
        (mx, my), (nx, ny) = middle.T, normal.T
        conditions.append(np.stack([mx * nx, my * ny, my * nx + mx * ny, nx, ny, zeros], 1))
    system = np.stack(conditions, 1)  # (m, 6, 6)
    unit = np.zeros((m, 6, 3))
    unit[:, 3:] = np.eye(3)
    return np.linalg.solve(system, unit)[:, :3]


def _edges(model) -> tuple:
    """Edge k of every triangle (opposite corner k, traversed i -> j): its hinge or -1 on the
    boundary (m, 3), and the sense (+-1) in which the hinge's turn folds the triangle's
    neighbour up out of the triangle's plane."""
    triangles = np.asarray(model.triangles, np.int64)
    hinges = np.asarray(model.hinges, np.int64)
    lookup = _EdgeLookup(hinges, model.vertex_count)
    hinge_of, sense = np.empty(triangles.shape, np.int64), np.empty(triangles.shape)
    for k in range(3):
        i, j, o = triangles[:, (k + 1) % 3], triangles[:, (k + 2) % 3], triangles[:, k]
        h = lookup(i, j)
        hi, hj, ha, _ = hinges[np.maximum(h, 0)].T if len(hinges) else (i, j, o, o)
        # the hinge's angle is measured on the side of (i, j, a): the same sense as this
        # triangle's where it is that face traversed i -> j, or the other face j -> i
        same = np.where(ha == o, (hi == i) & (hj == j), (hi == j) & (hj == i))
        hinge_of[:, k], sense[:, k] = h, np.where(same, 1.0, -1.0)
    return hinge_of, sense


class _EdgeLookup:
    """The hinge of an edge (i, j), by its vertices in either order."""

    def __init__(self, hinges, vertex_count: int):
        self.n = vertex_count
        keys = self._key(hinges[:, 0], hinges[:, 1])
        self.order = np.argsort(keys)
        self.keys = keys[self.order]

    def _key(self, i, j):
        return np.minimum(i, j) * self.n + np.maximum(i, j)

    def __call__(self, i, j) -> np.ndarray:
        """(m,) the hinges of edges (i, j) or -1 where an edge is on the boundary."""
        if not len(self.keys):
            return np.full(len(i), -1)
        key = self._key(i, j)
        found = np.minimum(np.searchsorted(self.keys, key), len(self.keys) - 1)
        return np.where(self.keys[found] == key, self.order[found], -1)


def _turns(at, with_gradient: bool) -> tuple:
    count = at.model.hinge_count
    gradient = np.empty((count, 4, 3) if with_gradient else (0, 4, 3))
    u = np.empty(count)
    rest = np.asarray(at.model.hinge_rest_angle, float)
    kernels.hinge_turns(at.x, at.elements.hinges, rest, with_gradient, gradient, u)
    return u, gradient


def evaluate(at, force) -> tuple:
    m, model = at.material, at.model
    q = coupling(model, m.poisson_ratio, rigid_triangles(model, at.pinned))
    u, gradient = _turns(at, with_gradient=True)
    count = model.hinge_count
    s_k, s_c = np.empty(count), np.empty(count)
    kernels.hinge_moment_forces(
        at.v,
        at.elements.hinges,
        gradient,
        2.0 * m.bending_stiffness * q.moments(u),
        m.bending_damping * np.asarray(model.hinge_weight, float),
        2.0 * m.bending_stiffness * q.diagonal,
        at.jacobian,
        force,
        s_k,
        s_c,
    )
    return forms.hinge_rank_one(at, gradient, s_k, s_c)


def energy(at) -> float:
    u, _ = _turns(at, with_gradient=False)
    q = coupling(at.model, at.material.poisson_ratio, rigid_triangles(at.model, at.pinned))
    return float(at.material.bending_stiffness * u @ q.moments(u))


def omitted_stiffness(model, material, x, pinned=None) -> np.ndarray:
    """What the linearisation leaves out of -df/dx at a state where every turn is zero (the
    rest shape, moved rigidly): 2 D G^T (S - diag(A)) G over the turns' gradients G, the
    couplings of different hinges and the relaxation of each hinge's own, dense (3n, 3n); for
    the tests on small meshes."""
    from ..geometry import hinge_geometry

    q = coupling(model, material.poisson_ratio, rigid_triangles(model, pinned))
    hinges = np.asarray(model.hinges, np.int64)
    gradient = hinge_geometry(np.asarray(x, float), hinges).gradient  # (h, 4, 3)
    full = np.zeros((len(hinges), 3 * model.vertex_count))
    for h, quad in enumerate(hinges):
        for k, vertex in enumerate(quad):
            full[h, 3 * vertex : 3 * vertex + 3] += gradient[h, k]
    left = q.dense() - np.diag(q.diagonal)
    return 2.0 * material.bending_stiffness * full.T @ left @ full


def plate_stiffness(model, material) -> float:
    """D = E t^3 / (12 (1 - nu^2)) [N m]: the model's constant is the plate's own."""
    return material.plate_rigidity
