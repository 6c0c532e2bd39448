"""Membrane `discrete_shells`: the edge-length and triangle-area energies of Discrete Shells
(Grinspun et al. 2003) from young_modulus, poisson_ratio and thickness, Rayleigh damping of
time membrane_damping (beta k on the edges, beta k_A on the areas)."""

from __future__ import annotations

import numpy as np

from .. import kernels
from . import forms

PART = "membrane"


def constants(material) -> tuple[float, float]:
    """(k_s, k_A): the edge springs' constant [N/m] and the area energy's k_A [N/m] for these
    constants. Its edge-length energy k_L (1 - l/L)^2 L is a spring of constant 2 k_L / L,
    which a triangle lattice needs to be 4 mu t / sqrt 3 for the continuum's shear modulus
    whatever the edge length (so k_L = 2 mu t L / sqrt 3 per edge); the lattice's lambda is
    then mu, and the area energy adds 2 k_A: k_A = (lambda t - mu t) / 2, which is negative
    below nu = 1/3 and is then 0 (the lattice's bulk stiffness is the least these two energies
    can have)."""
    mu, lam = material.lame
    return 4.0 * mu / np.sqrt(3.0), max(0.0, 0.5 * (lam - mu))


def evaluate(at, force) -> tuple:
    m, model = at.material, at.model
    k_scale, k_a = constants(m)
    count = model.triangle_count if at.jacobian else 0
    gradient, s_k, s_c = np.empty((count, 4, 3)), np.empty(count), np.empty(count)
    kernels.area_forces(
        at.x,
        at.v,
        at.elements.triangles,
        model.triangle_area,
        k_a,
        m.membrane_damping,
        at.jacobian,
        force,
        gradient,
        s_k,
        s_c,
    )
    edges = _edges(at, k_scale).evaluate(at, force)
    if not at.jacobian:
        return ()
    return (forms.RankOne(at.elements.area_hinges, gradient, s_k, s_c, "area_slots"), *edges)


def _edges(at, k_scale) -> forms.SpringSet:
    model = at.model
    return forms.SpringSet(
        model.edges,
        model.edge_rest_length,
        at.elements.edge_weight,
        k_scale,
        at.material.membrane_damping * k_scale,  # Rayleigh: beta k
        "edge_slots",
    )


def energy(at) -> float:
    model = at.model
    k_scale, k_a = constants(at.material)
    edges = _edges(at, k_scale).energy(at)
    return edges + kernels.area_energy(at.x, at.elements.triangles, model.triangle_area, k_a)
