"""Membrane `stvk`: St. Venant-Kirchhoff constant-strain triangles in plane stress, from
young_modulus, poisson_ratio and thickness (Material.lame), Rayleigh damping of time
membrane_damping; the geometric stiffness of a compressed triangle clamped with the springs'."""

from __future__ import annotations

import numpy as np

from .. import kernels
from . import forms

PART = "membrane"


def evaluate(at, force) -> tuple:
    m, model = at.material, at.model
    count = model.triangle_count if at.jacobian else 0
    deformation, stress = np.empty((count, 3, 2)), np.empty((count, 2, 2))
    mu, lam = m.lame
    beta = m.membrane_damping
    triangles = at.elements.triangles
    kernels.stvk_forces(
        at.x,
        at.v,
        triangles,
        model.triangle_gradients,
        model.triangle_area,
        mu,
        lam,
        beta,
        at.jacobian,
        at.clamp,
        force,
        deformation,
        stress,
    )
    if not at.jacobian:
        return ()
    g, area = model.triangle_gradients, model.triangle_area
    return (forms.Triangles(triangles, g, area, mu, lam, beta, deformation, stress),)


def energy(at) -> float:
    mu, lam = at.material.lame
    model = at.model
    return kernels.stvk_energy(
        at.x, at.elements.triangles, model.triangle_gradients, model.triangle_area, mu, lam
    )
