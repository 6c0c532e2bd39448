"""The geometry of bending, in numpy: the dihedral angle of a hinge and its gradient (the rest
angles of a model and the static solver's curvature use it; kernels.py evaluates the same
formula per hinge in the step), and what the thesis's bending springs amount to in Discrete
Shells terms (thesis Fig. 4, measured in tests/physics/test_thesis_findings.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

_TINY = 1e-9  # relative size below which an edge or triangle is treated as collapsed


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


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
    # collapsed edges or triangles get a tiny finite size, not 0/0 (as kernels._dihedral)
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
