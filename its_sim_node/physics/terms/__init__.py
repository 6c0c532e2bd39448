"""The element terms: every membrane and bending model is one module of this package.

A material names its two models (`membrane_model`, `bending_model`); the registries
(registry.py) map each allowed value to the module that computes it, and nothing outside this
package names a model (tests/physics/test_terms.py checks). A term module has

    PART: "membrane" or "bending", the part of the force breakdown its forces go to
    evaluate(at: At, force) -> tuple of forms: adds its forces at (x, v) to `force` (n, 3)
        and returns its linearisation (forms.py: the Jacobian's shapes the compiled product,
        diagonal blocks, assembly and the multigrid's lumped matrix are written for), or ()
        when `at.jacobian` is false
    energy(at: At) -> float: its elastic energy at at.x [J] (damping stores none)

and its damping is part of its forms (each carries the df/dv coefficients beside the df/dx
ones). Evaluation, the integrators, the solver and the multigrid loop over `of(material,
model)`. A new model is a new module here, a registry line and its tests and docs.

The registries are read by the parameter specs (model.py) and the command line, which must not
load the compiled kernels: a term module is imported only when a material using it is stepped.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import TYPE_CHECKING

import numpy as np

from .registry import (
    BENDINGS,
    DEFAULT_BENDING,
    DEFAULT_MEMBRANE,
    MEMBRANES,
    PLATE_BENDING,
    Entry,
)

if TYPE_CHECKING:
    from ..model import Material, Model
    from .forms import Elements

__all__ = [
    "At",
    "BENDINGS",
    "DEFAULT_BENDING",
    "DEFAULT_MEMBRANE",
    "MEMBRANES",
    "PLATE_BENDING",
    "Entry",
]


@dataclasses.dataclass(frozen=True)
class At:
    """Where a term is evaluated: the model and its element arrays, the material, positions and
    velocities x, v (n, 3) contiguous [m], [m/s] (v only for forces); jacobian: return the
    linearisation too; clamp: clamp the Jacobians under compression (Settings.clamp_compression);
    pinned: (n,) bool, the vertices held in all three directions, or None for none (a triangle
    whose corners are all pinned is held rigid: terms/shape_operator.py).
    """

    model: Model
    elements: Elements
    material: Material
    x: np.ndarray
    v: np.ndarray | None = None
    jacobian: bool = False
    clamp: bool = True
    pinned: np.ndarray | None = None


def module(registry: dict[str, Entry], name: str):
    return importlib.import_module(f".{registry[name].module}", __name__)


def of(material: Material, model: Model) -> tuple:
    """The term modules an experiment of this material on this model is stepped with, in the
    order their forces are summed: its membrane, then its bending where there is any (some
    stiffness or damping, and interior edges to bend about)."""
    membrane = module(MEMBRANES, material.membrane_model)
    if not (material.has_bending and model.hinge_count):
        return (membrane,)
    return (membrane, module(BENDINGS, material.bending_model))


def elastic_energy(at: At) -> float:
    """Membrane and bending energy at at.x [J], summed over the terms."""
    energy = 0.0
    for term in of(at.material, at.model):
        energy += term.energy(at)
    return energy
