"""Force terms, vectorised over their elements: forces and 3x3 Jacobian blocks.

Springs (membrane edges, and the thesis's bending springs between the opposite vertices of
adjacent triangles) and Discrete Shells hinges (Grinspun et al. 2003). Each term returns per
element the force on its vertices and the Jacobian blocks df/dx and df/dv; `system.py`
scatters the blocks into the sparse matrix and the forces into per-vertex sums.
"""

from __future__ import annotations

import dataclasses

import numpy as np

_I3 = np.eye(3)
_TINY = 1e-9  # relative size below which an edge or triangle is treated as collapsed


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


@dataclasses.dataclass
class SpringTerms:
    """Spring p-q forces and Jacobian blocks, s springs.

    force: (s, 3) force on p [N]; q receives -force
    stiffness: (s, 3, 3) df_p/dx_p [N/m]; df_p/dx_q = -stiffness, likewise for q
    damping: (s, 3, 3) df_p/dv_p [N s/m]; same sign pattern
    """

    force: np.ndarray
    stiffness: np.ndarray | None = None
    damping: np.ndarray | None = None


def spring_terms(
    x, v, pairs, rest_length, stiffness, damping, *, jacobian: bool = True, clamp: bool = True
) -> SpringTerms:
    """Damped linear springs between vertex pairs.

    f_p = -(k (l - L) + c (v_p - v_q).u) u,  with d = x_p - x_q, l = |d|, u = d / l
    df_p/dx_p = -k (u u^T + b (I - u u^T)),  b = 1 - L / l
    df_p/dv_p = -c u u^T
    clamp: under compression (l < L) b < 0 makes the block indefinite; clamping b at 0 keeps the
    system matrix positive definite (Choi & Ko 2002) at the cost of an inexact Jacobian there.
    x, v: (n, 3) [m], [m/s]; pairs: (s, 2); rest_length: (s,) [m]; stiffness: scalar or (s,)
    [N/m]; damping: scalar or (s,) [N s/m].
    """
    p, q = pairs[:, 0], pairs[:, 1]
    d = x[p] - x[q]
    # A contact projection can put two vertices on one point; then u = 0 (no direction, no
    # force) instead of 0/0, and the neighbours' forces pull them apart.
    length = np.maximum(_norm(d), _TINY * rest_length)
    u = d / length[:, None]
    rate = _dot(v[p] - v[q], u)
    force = -(stiffness * (length - rest_length) + damping * rate)[:, None] * u
    if not jacobian:
        return SpringTerms(force)
    b = 1.0 - rest_length / length
    if clamp:
        b = np.maximum(b, 0.0)
    uu = u[:, :, None] * u[:, None, :]
    k = np.broadcast_to(stiffness, length.shape)[:, None, None]
    c = np.broadcast_to(damping, length.shape)[:, None, None]
    block_k = -k * (b[:, None, None] * _I3 + (1.0 - b)[:, None, None] * uu)
    return SpringTerms(force, block_k, -c * uu)


@dataclasses.dataclass
class HingeGeometry:
    """Dihedral angles of h hinges [i, j, a, b] and their gradients.

    angle: (h,) signed angle between the two triangle normals [rad], 0 when flat
    gradient: (h, 4, 3) d angle / d x for x_i, x_j, x_a, x_b [1/m]
    """

    angle: np.ndarray
    gradient: np.ndarray


def hinge_geometry(x: np.ndarray, hinges: np.ndarray) -> HingeGeometry:
    """Dihedral angle theta = atan2((n1 x n2).e/|e|, n1.n2) over the edge e = x_j - x_i.

    n1 = (x_a - x_i) x (x_a - x_j), n2 = (x_b - x_j) x (x_b - x_i), built from the vertices
    alone so that the orientation of the triangles in the file does not matter. The gradient
    is exact (Bridson et al. 2003, Tamstorf & Grinspun 2013 eq. 7):
      dtheta/dx_a = -|e| n1/|n1|^2,  dtheta/dx_b = -|e| n2/|n2|^2,
      dtheta/dx_i = -((x_a-x_j).e/|e| n1/|n1|^2 + (x_b-x_j).e/|e| n2/|n2|^2),  and x_j so that
      the four sum to zero (translation invariance).
    """
    i, j, a, b = hinges.T
    xi, xj, xa, xb = x[i], x[j], x[a], x[b]
    e = xj - xi
    # collapsed edges or triangles (see spring_terms) get a tiny finite size, not 0/0
    e_sq = _dot(e, e)
    scale_sq = _dot(xa - xi, xa - xi) + _dot(xb - xi, xb - xi) + e_sq
    e_length = np.sqrt(np.maximum(e_sq, np.maximum(_TINY**2 * scale_sq, np.finfo(float).tiny)))
    n1 = np.cross(xa - xi, xa - xj)
    n2 = np.cross(xb - xj, xb - xi)
    # four vertices in one point
    floor = np.maximum(_TINY**4 * scale_sq**2, np.finfo(float).tiny)
    n1_sq, n2_sq = np.maximum(_dot(n1, n1), floor), np.maximum(_dot(n2, n2), floor)
    # atan2 needs no normalisation: |n1| |n2| |e| scales both of its arguments alike
    angle = np.arctan2(_dot(np.cross(n1, n2), e), _dot(n1, n2) * e_length)
    inv_e = 1.0 / e_length
    m1 = n1 / n1_sq[:, None]
    m2 = n2 / n2_sq[:, None]
    g = np.empty((len(hinges), 4, 3))
    g[:, 2] = -e_length[:, None] * m1
    g[:, 3] = -e_length[:, None] * m2
    g[:, 0] = -((_dot(xa - xj, e) * inv_e)[:, None] * m1 + (_dot(xb - xj, e) * inv_e)[:, None] * m2)
    g[:, 1] = -(g[:, 0] + g[:, 2] + g[:, 3])
    return HingeGeometry(angle, g)


@dataclasses.dataclass
class HingeTerms:
    """Discrete Shells forces of h hinges and the coefficients of their rank-one Jacobians.

    force: (h, 4, 3) force on i, j, a, b [N]
    gradient: (h, 4, 3) d theta / d x [1/m]
    stiffness: (h,) s_k with df/dx ~= -s_k g g^T [N m]
    damping: (h,) s_c with df/dv = -s_c g g^T [N m s]
    """

    force: np.ndarray
    gradient: np.ndarray
    stiffness: np.ndarray | None = None
    damping: np.ndarray | None = None


def discrete_shell_terms(
    x, v, hinges, rest_angle, weight, stiffness, damping, *, jacobian: bool = True
) -> HingeTerms:
    """Discrete Shells bending E = k_b (theta - theta0)^2 w with w = |e0|/h_e0 (rest values).

    f = -(2 k_b w (theta - theta0) + c_b w dtheta/dt) grad theta
    df/dx ~= -2 k_b w grad theta grad theta^T  (Gauss-Newton: the curvature term
      2 k_b w (theta - theta0) Hess theta is dropped, which keeps the Hessian positive
      semi-definite and is exact at the rest angle)
    df/dv = -c_b w grad theta grad theta^T
    weight: (h,) |e0|/h_e0 [1]; stiffness k_b [N m]; damping c_b [N m s].
    """
    geometry = hinge_geometry(x, hinges)
    g = geometry.gradient
    rate = np.einsum("hkc,hkc->h", g, v[hinges])
    delta = np.angle(np.exp(1j * (geometry.angle - rest_angle)))  # wrapped to (-pi, pi]
    s_k = 2.0 * stiffness * weight
    s_c = damping * weight
    force = -(s_k * delta + s_c * rate)[:, None, None] * g
    if not jacobian:
        return HingeTerms(force, g)
    return HingeTerms(force, g, s_k, s_c)


def discrete_shell_energy(x, hinges, rest_angle, weight, stiffness) -> float:
    """Total Discrete Shells bending energy sum k_b (theta - theta0)^2 w [J]."""
    delta = np.angle(np.exp(1j * (hinge_geometry(x, hinges).angle - rest_angle)))
    return float(np.sum(stiffness * weight * delta * delta))


def spring_energy(x, pairs, rest_length, stiffness) -> float:
    """Total elastic energy sum k/2 (l - L)^2 of springs [J]."""
    length = _norm(x[pairs[:, 0]] - x[pairs[:, 1]])
    return float(np.sum(0.5 * stiffness * (length - rest_length) ** 2))


def shell_stiffness_equivalent_to_springs(x, hinges, spring_stiffness: float) -> np.ndarray:
    """Per hinge, the Discrete Shells k_b [N m] whose energy near the present angle equals the
    thesis's bending spring of constant k_s [N/m] (both scaled by the same |e|/h_e):
    1/2 k_s (dl/dtheta)^2 dtheta^2 = k_b dtheta^2, so k_b = 1/2 k_s (dl/dtheta)^2, with l the
    distance of the opposite vertices. Near flat dl/dtheta -> 0: the springs' weakness (thesis
    Fig. 4) in numbers."""
    i, j, a, b = hinges.T
    e = x[j] - x[i]
    e = e / _norm(e)[:, None]
    turn = np.cross(e, x[b] - x[i])  # moving b about the edge changes theta alone
    ab = x[b] - x[a]
    dl = _dot(ab / _norm(ab)[:, None], turn)
    dtheta = _dot(hinge_geometry(x, hinges).gradient[:, 3], turn)
    return 0.5 * spring_stiffness * (dl / dtheta) ** 2
