"""Bending `spring`: the thesis's bending springs (Fig. 3), one between the two vertices
opposite each interior edge, of constant bending_stiffness scaled per hinge by |e|/h_e and
damping bending_damping, its rest length their rest distance."""

from __future__ import annotations

from . import forms

PART = "bending"


def _springs(at) -> forms.SpringSet:
    m, model = at.material, at.model
    return forms.SpringSet(
        at.elements.opposite,
        model.hinge_rest_length,
        model.hinge_weight,
        m.bending_stiffness,
        m.bending_damping,
        "opposite_slots",
    )


def evaluate(at, force) -> tuple:
    return _springs(at).evaluate(at, force)


def energy(at) -> float:
    return _springs(at).energy(at)
