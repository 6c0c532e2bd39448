"""Membrane `spring`: the thesis's membrane, a spring of constant membrane_stiffness and damping
membrane_damping along it on every edge of the mesh, its rest length the edge's."""

from __future__ import annotations

from . import forms

PART = "membrane"


def _springs(at) -> forms.SpringSet:
    m, model = at.material, at.model
    return forms.SpringSet(
        model.edges,
        model.edge_rest_length,
        at.elements.edge_weight,
        m.membrane_stiffness,
        m.membrane_damping,
        "edge_slots",
    )


def evaluate(at, force) -> tuple:
    return _springs(at).evaluate(at, force)


def energy(at) -> float:
    return _springs(at).energy(at)
