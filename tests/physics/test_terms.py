"""The element terms (physics/terms/): every registered model behind the one interface, its
forces the gradient of its energy, free of rigid motions, its linearisation the forces' exact
derivative at rest; and no module outside the terms naming a model."""

import ast
import dataclasses
import pathlib

import numpy as np
import pytest

from its_sim_node.physics import Control, Evaluation, Material, Settings, generators, terms
from its_sim_node.physics.model import Model
from its_sim_node.physics.terms import forms

ROOT = pathlib.Path(__file__).resolve().parents[2]
# what may name a model: the terms themselves, and the validation cases, which choose models
# for the benchmarks' experiments as a scene file does
NAMERS = ("its_sim_node/physics/terms", "its_sim_node/validation")
NAMES = set(terms.MEMBRANES) | set(terms.BENDINGS)


def _sources():
    for package in ("its_sim_node", "its_analysis_node"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if not str(path.relative_to(ROOT)).startswith(NAMERS):
                yield path


@pytest.mark.parametrize("path", list(_sources()), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_outside_the_terms_names_a_model(path):
    named = [
        f"{node.lineno}: {node.value!r}"
        for node in ast.walk(ast.parse(path.read_text(), str(path)))
        if isinstance(node, ast.Constant) and node.value in NAMES
    ]
    assert not named, f"names a model outside physics/terms/ (ask the registry): {named}"


def test_every_registered_term_has_the_interface():
    for part, registry in (("membrane", terms.MEMBRANES), ("bending", terms.BENDINGS)):
        for name, entry in registry.items():
            term = terms.module(registry, name)
            assert term.PART == part, name
            assert callable(term.evaluate) and callable(term.energy), name
            assert not entry.from_plate or callable(term.plate_stiffness), name
    assert all(e.stiffness_unit for e in terms.BENDINGS.values())
    assert terms.DEFAULT_MEMBRANE in terms.MEMBRANES and terms.DEFAULT_BENDING in terms.BENDINGS


def _curved():
    """A small sheet bent into a saddle with a twist: every element strained and bent."""
    model = Model.build(generators.sheet(0.4, 0.3, columns=5, rows=4))
    x = np.array(model.rest_positions)
    x[:, 2] += 0.6 * x[:, 0] ** 2 - 0.4 * x[:, 1] ** 2 + 0.5 * x[:, 0] * x[:, 1]
    x[:, 0] *= 1.03
    return model, x


def _cases():
    return list(_case_params())


def _case_params():
    for membrane in terms.MEMBRANES:
        for bending in terms.BENDINGS:
            yield pytest.param(membrane, bending, id=f"{membrane}-{bending}")


def _material(membrane, bending) -> Material:
    return Material(
        membrane_model=membrane,
        bending_model=bending,
        membrane_stiffness=700.0,
        bending_stiffness=0.3 if terms.BENDINGS[bending].stiffness_unit == "N/m" else 2e-3,
        young_modulus=3e5,
        poisson_ratio=0.4,  # above 1/3: the Discrete Shells area energy is on
        thickness=1e-3,
        membrane_damping=0.0,
        bending_damping=0.0,
    )


def _at(model, material, x, *, jacobian=False):
    return terms.At(model, forms.elements(model), material, x, np.zeros_like(x), jacobian)


def _term_forces(model, material, x):
    force = np.zeros_like(x)
    for term in terms.of(material, model):
        term.evaluate(_at(model, material, x), force)
    return force


@pytest.mark.parametrize("membrane, bending", _cases())
def test_forces_are_minus_the_gradient_of_the_energy(membrane, bending):
    model, x = _curved()
    material = _material(membrane, bending)
    force = _term_forces(model, material, x)
    eps = 1e-6
    gradient = np.empty_like(x)
    for i in range(x.shape[0]):
        for k in range(3):
            up, down = x.copy(), x.copy()
            up[i, k] += eps
            down[i, k] -= eps
            gradient[i, k] = (
                terms.elastic_energy(_at(model, material, up))
                - terms.elastic_energy(_at(model, material, down))
            ) / (2 * eps)
    scale = np.abs(force).max()
    assert scale > 1e-3  # strained: the check has something to compare
    np.testing.assert_allclose(force, -gradient, atol=1e-6 * scale)


@pytest.mark.parametrize("membrane, bending", _cases())
def test_rigid_motions_leave_energy_and_forces_unchanged(membrane, bending):
    model, x = _curved()
    material = _material(membrane, bending)
    angle = 0.7
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    )
    moved = x @ rotation.T + np.array([0.3, -1.2, 2.0])
    before = terms.elastic_energy(_at(model, material, x))
    after = terms.elastic_energy(_at(model, material, moved))
    assert after == pytest.approx(before, rel=1e-10)
    force = _term_forces(model, material, x)
    np.testing.assert_allclose(
        _term_forces(model, material, moved), force @ rotation.T, atol=1e-9 * np.abs(force).max()
    )
    assert np.abs(force.sum(axis=0)).max() <= 1e-9 * np.abs(force).max()  # no net force


@pytest.mark.parametrize("membrane, bending", _cases())
def test_the_linearisation_is_the_forces_derivative_at_rest(membrane, bending):
    """At rest (here rotated, so that no axis is special) every term's Jacobian form is exact,
    Gauss-Newton or not: the assembled K = -df/dx matches the forces' central differences, with
    what a term says its linearisation leaves out (`omitted_stiffness`) added back."""
    sheet = generators.sheet(0.4, 0.3, columns=4, rows=3)
    curved = np.array(sheet.positions, float)
    curved[:, 2] += 0.8 * curved[:, 0] ** 2  # a curved rest shape: rest angles not zero
    model = Model.build(dataclasses.replace(sheet, positions=curved))
    material = _material(membrane, bending)
    c, s = np.cos(0.5), np.sin(0.5)
    x = np.array(model.rest_positions) @ np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    settings = Settings(gravity=(0.0, 0.0, 0.0), clamp_compression=False)
    v = np.zeros_like(x)
    evaluation = Evaluation(model, material, settings, Control(), x, v, jacobian=True)
    values = evaluation.matrix(1.0)  # M + K at h = 1, no damping
    d = model.pattern.diagonal * 9
    for k in (0, 4, 8):
        values[d + k] -= evaluation.masses
    stiffness = model.pattern.matrix(values).toarray()
    omitted = getattr(terms.module(terms.BENDINGS, bending), "omitted_stiffness", None)
    if omitted is not None:  # a term whose linearisation drops couplings says which
        stiffness += omitted(model, material, x)
    eps = 1e-6
    numeric = np.empty_like(stiffness)
    for j in range(x.size):
        up, down = x.copy().reshape(-1), x.copy().reshape(-1)
        up[j] += eps
        down[j] -= eps
        numeric[:, j] = -(
            _term_forces(model, material, up.reshape(-1, 3))
            - _term_forces(model, material, down.reshape(-1, 3))
        ).reshape(-1) / (2 * eps)
    np.testing.assert_allclose(stiffness, numeric, atol=1e-6 * np.abs(numeric).max())
