"""Bending `discrete_shells`: the dihedral-angle energy of Discrete Shells (Grinspun et al.
2003), E = k_b (theta - theta0)^2 |e|/h_e per interior edge, damping bending_damping on the
angle's rate; its Jacobian the Gauss-Newton part 2 k_b w g g^T (positive semi-definite). A
scene may give the plate's constants instead of k_b: `plate_stiffness` calibrates k_b on the
mesh (statics.plate_bending_stiffness)."""

from __future__ import annotations

import numpy as np

from .. import kernels
from . import forms

PART = "bending"


def evaluate(at, force) -> tuple:
    m, model = at.material, at.model
    count = model.hinge_count
    shape = (count, 4, 3) if at.jacobian else (0, 4, 3)
    gradient, s_k, s_c = np.empty(shape), np.empty(shape[0]), np.empty(shape[0])
    kernels.hinge_forces(
        at.x,
        at.v,
        at.elements.hinges,
        model.hinge_rest_angle,
        model.hinge_weight,
        m.bending_stiffness,
        m.bending_damping,
        at.jacobian,
        force,
        gradient,
        s_k,
        s_c,
    )
    return forms.hinge_rank_one(at, gradient, s_k, s_c)


def energy(at) -> float:
    model = at.model
    return kernels.hinge_energy(
        at.x,
        at.elements.hinges,
        model.hinge_rest_angle,
        model.hinge_weight,
        at.material.bending_stiffness,
    )


def plate_stiffness(model, material) -> float:
    """The k_b [N m] of a plate of the material's E, nu and thickness on this mesh."""
    from ..statics import plate_bending_stiffness

    return plate_bending_stiffness(model, material.plate_rigidity)
