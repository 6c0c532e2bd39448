"""Bending `shape_operator`: the Kirchhoff plate's bending energy on a discrete shape operator
per triangle, with the plate's own Poisson response (docs/physics.md, "Shape-operator bending").

Each triangle's shape operator is built from its three edges' mid-edge normals (the bisectors of
the face normals on either side): S = sum over its edges l of (u_l / h_l) t_l t_l^T, with
u_l = 2 sin(theta_l / 2) the in-plane turn of edge l's mid-edge normal, h_l the triangle's
height over that edge and t_l the edge's in-plane normal, all three at the rest shape. Its
energy is the plate's, (D / 2) A [nu tr(dS)^2 + (1 - nu) tr(dS^2)] with dS = S - S_rest and
D = `bending_stiffness` [N m] (from young_modulus, poisson_ratio and thickness when a scene gives
those), nu = `poisson_ratio`: a quadratic form u^T Q u in the hinges' u, Q fixed by the rest
shape. An edge on the boundary has a free mid-edge normal (no moment across a free or simply
supported edge): its u is eliminated from the triangle's form. The Jacobian is the Gauss-Newton
part of each hinge alone (Q's diagonal; positive semi-definite); damping `bending_damping`
[N m s] on each angle's rate, weighted as Discrete Shells' (|e| / h_e).
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.sparse

from .. import kernels
from . import forms

PART = "bending"


@functools.lru_cache(maxsize=16)
def coupling(model, poisson_ratio: float) -> tuple:
    """(Q as CSR (indptr, indices, values), Q's diagonal) of a model for D = 1 (see
    _triangle_forms)."""
    hinge, sign, form = _triangle_forms(model, poisson_ratio)
    inner = hinge >= 0  # (m, 3)
    rows = np.broadcast_to(hinge[:, :, None], form.shape)
    cols = np.broadcast_to(hinge[:, None, :], form.shape)
    keep = inner[:, :, None] & inner[:, None, :]
    values = (form * sign[:, :, None] * sign[:, None, :])[keep]
    count = model.hinge_count
    q = scipy.sparse.csr_matrix((values, (rows[keep], cols[keep])), shape=(count, count))
    q.sum_duplicates()
    q.sort_indices()
    return (
        (q.indptr.astype(np.int64), q.indices.astype(np.int64), q.data.astype(float)),
        q.diagonal().astype(float),
    )


def _triangle_forms(model, nu) -> tuple:
    """Every triangle's part of Q: (the hinge of each edge or -1 (m, 3), the hinge angle's sense
    in the triangle (m, 3), the form over the edges' turns (m, 3, 3), a boundary edge's
    eliminated). Edge k is the one opposite corner k, traversed i -> j in the triangle's order.

    In the triangle's rest plane (2D frame p), a quadratic z = q(p) = p^T K p / 2 that vanishes
    at the triangle's corners puts the opposite vertex o_l of edge l at the height
    z_l = q(o_l) - sum_k lambda_k(o_l) q(p_k) (lambda: o_l's barycentric coordinates): z = M K,
    exact for any quadratic. A turn u_l of the hinge lifts o_l by h'_l u_l (h'_l its rest height
    over the edge), so K = M^-1 (h' u), and the plate's energy A D/2 [nu tr(K)^2 + (1 - nu)
    tr(K^2)] is u^T C u. A boundary edge has a mirrored neighbour stand in, and its turn is
    eliminated (minimised over: a free or simply supported edge carries no moment)."""
    x = np.asarray(model.rest_positions, float)
    triangles = np.asarray(model.triangles, np.int64)
    hinges = np.asarray(model.hinges, np.int64)
    corners = x[triangles]  # (m, 3, 3)
    e1 = corners[:, 1] - corners[:, 0]
    normal = np.cross(e1, corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    normal /= 2.0 * area[:, None]
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    frame = np.stack([e1, np.cross(normal, e1)], axis=1)  # (m, 2, 3)

    def plane(points):  # (m, 3) -> (m, 2)
        return np.einsum("mac,mc->ma", frame, points - corners[:, 0])

    p = np.stack([plane(corners[:, k]) for k in range(3)], axis=1)  # (m, 3, 2)
    basis = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # (m, 2, 2)
    m = np.empty((len(triangles), 3, 3))
    hinge_of = np.full((len(triangles), 3), -1, np.int64)
    sign, lift = np.ones((len(triangles), 3)), np.empty((len(triangles), 3))
    lookup = _EdgeLookup(hinges, len(x))
    for k in range(3):
        h, same, opposite, height = _across(x, triangles, hinges, lookup, k, p, area, plane)
        st = np.linalg.solve(basis, (opposite - p[:, 0])[:, :, None])[:, :, 0]
        weights = np.stack([1.0 - st[:, 0] - st[:, 1], st[:, 0], st[:, 1]], axis=1)
        # q's coefficient of each K_ab at o minus its interpolation from the corners
        lifted = [
            opposite[:, a] * opposite[:, b]
            - np.einsum("mc,mc->m", weights, p[:, :, a] * p[:, :, b])
            for a, b in ((0, 0), (1, 1), (0, 1))
        ]
        m[:, k] = np.stack([0.5 * lifted[0], 0.5 * lifted[1], lifted[2]], axis=1)
        hinge_of[:, k] = h
        sign[:, k] = np.where(same, 1.0, -1.0)
        lift[:, k] = height
    curvature = np.linalg.solve(m, lift[:, :, None] * np.eye(3))  # column l: K per unit turn
    kxx, kyy, kxy = curvature[:, 0], curvature[:, 1], curvature[:, 2]  # (m, 3) each
    trace = kxx + kyy

    def outer(a, b):
        return a[:, :, None] * b[:, None, :]

    squares = outer(kxx, kxx) + outer(kyy, kyy) + 2.0 * outer(kxy, kxy)
    form = 0.5 * area[:, None, None] * (nu * outer(trace, trace) + (1.0 - nu) * squares)
    _eliminate_boundary_turns(form, hinge_of)
    return hinge_of, sign, form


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


def _across(x, triangles, hinges, lookup, k, p, area, plane) -> tuple:
    """Edge k of every triangle (opposite corner k, traversed i -> j): (its hinge or -1, whether
    the hinge's angle has the triangle's sense, the vertex across it in the triangle's plane
    (m, 2), its rest height over the edge); a boundary edge has a mirrored vertex stand in."""
    i, j, o = triangles[:, (k + 1) % 3], triangles[:, (k + 2) % 3], triangles[:, k]
    h = lookup(i, j)
    inner = h >= 0
    hi, hj, ha, hb = hinges[np.maximum(h, 0)].T if len(hinges) else (i, j, o, o)
    a_side = ha == o
    other = np.where(a_side, hb, ha)
    # the hinge's angle is measured on the side of (i, j, a): the same sense as this
    # triangle's where it is that face traversed i -> j, or the other face j -> i
    same = np.where(a_side, (hi == i) & (hj == j), (hi == j) & (hj == i))
    length = np.linalg.norm(x[j] - x[i], axis=1)
    mirrored = p[:, (k + 1) % 3] + p[:, (k + 2) % 3] - p[:, k]
    opposite = np.where(inner[:, None], plane(x[other]), mirrored)
    across = np.linalg.norm(np.cross(x[j] - x[i], x[other] - x[i]), axis=1) / length
    height = np.where(inner, across, 2.0 * area / length)
    return h, same, opposite, height


def _eliminate_boundary_turns(form, hinge_of) -> None:
    """Each triangle's form with its boundary edges' turns minimised over (in place)."""
    for t in np.nonzero((hinge_of < 0).any(axis=1))[0]:
        free = hinge_of[t] < 0
        kept = ~free
        c = form[t]
        reduced = np.zeros((3, 3))
        if kept.any():
            c_kf = c[np.ix_(kept, free)]
            part = c[np.ix_(kept, kept)] - c_kf @ np.linalg.pinv(c[np.ix_(free, free)]) @ c_kf.T
            reduced[np.ix_(kept, kept)] = part
        form[t] = reduced


def evaluate(at, force) -> tuple:
    m, model = at.material, at.model
    q, diagonal = coupling(model, m.poisson_ratio)
    count = model.hinge_count
    gradient = np.empty((count, 4, 3))
    s_k, s_c = np.empty(count), np.empty(count)
    damping = m.bending_damping * np.asarray(model.hinge_weight, float)
    kernels.plate_forces(
        at.x,
        at.v,
        at.elements.hinges,
        np.asarray(model.hinge_rest_angle, float),
        *q,
        diagonal,
        m.bending_stiffness,
        damping,
        at.jacobian,
        force,
        gradient,
        s_k,
        s_c,
    )
    return forms.hinge_rank_one(at, gradient, s_k, s_c)


def energy(at) -> float:
    q, _ = coupling(at.model, at.material.poisson_ratio)
    rest = np.asarray(at.model.hinge_rest_angle, float)
    return kernels.plate_energy(at.x, at.elements.hinges, rest, *q, at.material.bending_stiffness)


def omitted_stiffness(model, material, x) -> np.ndarray:
    """What the linearisation leaves out of -df/dx at a state where every turn is zero (the
    rest shape, moved rigidly): the couplings of different hinges of one triangle,
    2 D sum over l != m of Q_lm g_l g_m^T, dense (3n, 3n); for the tests on small meshes."""
    from ..geometry import hinge_geometry

    (ptr, index, value), _ = coupling(model, material.poisson_ratio)
    hinges = np.asarray(model.hinges, np.int64)
    gradient = hinge_geometry(np.asarray(x, float), hinges).gradient  # (h, 4, 3)
    n = model.vertex_count
    full = np.zeros((len(hinges), 3 * n))
    for h, quad in enumerate(hinges):
        for k, vertex in enumerate(quad):
            full[h, 3 * vertex : 3 * vertex + 3] += gradient[h, k]
    q = scipy.sparse.csr_matrix((value, index, ptr), shape=(len(hinges), len(hinges))).toarray()
    np.fill_diagonal(q, 0.0)
    return 2.0 * material.bending_stiffness * full.T @ q @ full


def plate_stiffness(model, material) -> float:
    """D = E t^3 / (12 (1 - nu^2)) [N m]: the model's constant is the plate's own."""
    return material.plate_rigidity
