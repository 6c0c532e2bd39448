"""Every force against its energy and every Jacobian against finite differences."""

import numpy as np
import pytest

from its_sim_node.physics import generators
from its_sim_node.physics.geometry import hinge_geometry
from its_sim_node.physics.mesh import rotation_from_degrees
from its_sim_node.physics.model import Model
from oracles import (
    discrete_shell_energy,
    discrete_shell_terms,
    numeric_jacobian,
    spring_energy,
    spring_terms,
)

EPS = 1e-6


def _numeric_gradient(f, x):
    g = np.zeros_like(x)
    for index in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[index] += EPS
        xm[index] -= EPS
        g[index] = (f(xp) - f(xm)) / (2 * EPS)
    return g


def _spring_forces(terms, pairs, n):
    f = np.zeros((n, 3))
    np.add.at(f, pairs[:, 0], terms.force)
    np.add.at(f, pairs[:, 1], -terms.force)
    return f


def _spring_dense(blocks, pairs, n):
    J = np.zeros((3 * n, 3 * n))
    for (p, q), b in zip(pairs, blocks):
        for r, c, s in ((p, p, 1), (q, q, 1), (p, q, -1), (q, p, -1)):
            J[3 * r : 3 * r + 3, 3 * c : 3 * c + 3] += s * b
    return J


def _hinge_forces(terms, hinges, n):
    f = np.zeros((n, 3))
    np.add.at(f, hinges.reshape(-1), terms.force.reshape(-1, 3))
    return f


def _hinge_dense(coefficient, gradient, hinges, n):
    J = np.zeros((3 * n, 3 * n))
    for h, s, g in zip(hinges, coefficient, gradient):
        for k in range(4):
            for m in range(4):
                J[3 * h[k] : 3 * h[k] + 3, 3 * h[m] : 3 * h[m] + 3] -= s * np.outer(g[k], g[m])
    return J


@pytest.fixture
def curved():
    """A small sheet with random rest shape perturbed away from rest."""
    rng = np.random.default_rng(3)
    mesh = generators.sheet(1.0, 1.0, columns=4)
    rest = mesh.positions + rng.normal(scale=0.05, size=mesh.positions.shape)
    model = Model.build(type(mesh)(rest, mesh.triangles))
    x = rest + rng.normal(scale=0.05, size=rest.shape)
    v = rng.normal(size=rest.shape)
    return model, x, v


def test_spring_force_is_minus_energy_gradient(curved):
    model, x, v = curved
    k = 300.0
    terms = spring_terms(x, np.zeros_like(x), model.edges, model.edge_rest_length, k, 0.0)
    expected = -_numeric_gradient(
        lambda y: spring_energy(y, model.edges, model.edge_rest_length, k), x
    )
    np.testing.assert_allclose(_spring_forces(terms, model.edges, len(x)), expected, atol=1e-6)


def test_spring_jacobians_match_finite_differences_unclamped(curved):
    model, x, v = curved
    pairs, rest, n = model.edges, model.edge_rest_length, len(x)
    terms = spring_terms(x, v, pairs, rest, 300.0, 2.0, clamp=False)
    fv = lambda w: _spring_forces(spring_terms(x, w, pairs, rest, 300.0, 2.0), pairs, n)
    # damping's dependence on x is left out of df/dx (Baraff & Witkin 1998); check it without
    fx0 = lambda y: _spring_forces(spring_terms(y, v, pairs, rest, 300.0, 0.0), pairs, n)
    np.testing.assert_allclose(
        _spring_dense(terms.stiffness, pairs, n), numeric_jacobian(fx0, x), atol=1e-4
    )
    np.testing.assert_allclose(
        _spring_dense(terms.damping, pairs, n), numeric_jacobian(fv, v), atol=1e-6
    )


def test_clamped_spring_jacobian_is_exact_in_tension_and_semidefinite_in_compression():
    x = np.array([[0.0, 0, 0], [1.0, 0.3, 0.1]])
    pairs = np.array([[0, 1]])
    length = np.linalg.norm(x[1] - x[0])
    stretched = spring_terms(x, np.zeros_like(x), pairs, np.array([0.5 * length]), 10.0, 0.0)
    exact = spring_terms(
        x, np.zeros_like(x), pairs, np.array([0.5 * length]), 10.0, 0.0, clamp=False
    )
    np.testing.assert_array_equal(stretched.stiffness, exact.stiffness)
    compressed = spring_terms(x, np.zeros_like(x), pairs, np.array([2 * length]), 10.0, 0.0)
    unclamped = spring_terms(
        x, np.zeros_like(x), pairs, np.array([2 * length]), 10.0, 0.0, clamp=False
    )
    assert np.linalg.eigvalsh(-compressed.stiffness[0]).min() >= -1e-12
    assert np.linalg.eigvalsh(-unclamped.stiffness[0]).min() < -1.0  # indefinite without clamp


def test_dihedral_gradient_matches_finite_differences(curved):
    model, x, _ = curved
    g = hinge_geometry(x, model.hinges).gradient
    for h in range(model.hinge_count):
        one = model.hinges[h : h + 1]
        numeric = _numeric_gradient(lambda y, one=one: hinge_geometry(y, one).angle[0], x)
        np.testing.assert_allclose(numeric[one[0]], g[h], atol=1e-6)


def test_discrete_shell_force_is_minus_energy_gradient(curved):
    model, x, _ = curved
    args = (model.hinges, model.hinge_rest_angle, model.hinge_weight, 0.7)
    terms = discrete_shell_terms(x, np.zeros_like(x), *args, 0.0)
    expected = -_numeric_gradient(lambda y: discrete_shell_energy(y, *args), x)
    np.testing.assert_allclose(_hinge_forces(terms, model.hinges, len(x)), expected, atol=1e-6)


def test_discrete_shell_jacobian_is_exact_at_rest_and_positive_semidefinite(curved):
    model, x, v = curved
    rest = np.array(model.rest_positions)
    args = (model.hinges, model.hinge_rest_angle, model.hinge_weight, 0.7)
    n = len(x)
    terms = discrete_shell_terms(rest, v, *args, 0.3)
    f = lambda y: _hinge_forces(
        discrete_shell_terms(y, np.zeros_like(y), *args, 0.0), model.hinges, n
    )
    dense = _hinge_dense(terms.stiffness, terms.gradient, model.hinges, n)
    np.testing.assert_allclose(dense, numeric_jacobian(f, rest), atol=1e-5)
    # away from rest the Gauss-Newton Hessian stays positive semi-definite
    away = discrete_shell_terms(x, v, *args, 0.3)
    stiffness = -_hinge_dense(away.stiffness, away.gradient, model.hinges, n)
    assert np.linalg.eigvalsh(stiffness).min() >= -1e-9
    # the damping Jacobian is exact everywhere
    fv = lambda w: _hinge_forces(discrete_shell_terms(x, w, *args, 0.3), model.hinges, n)
    np.testing.assert_allclose(
        _hinge_dense(away.damping, away.gradient, model.hinges, n),
        numeric_jacobian(fv, v),
        atol=1e-6,
    )


@pytest.mark.parametrize("shape", ["sheet", "cylinder", "half_sphere", "half_torus", "v_beam"])
def test_rigid_motion_produces_zero_elastic_force(shape):
    model = Model.build(generators.GENERATORS[shape]())
    rotation = rotation_from_degrees([30.0, -50.0, 110.0])
    x = model.rest_positions @ rotation.T + [0.3, -2.0, 5.0]
    zero = np.zeros_like(x)
    membrane = spring_terms(x, zero, model.edges, model.edge_rest_length, 1e4, 1.0)
    springs = spring_terms(x, zero, model.hinges[:, 2:], model.hinge_rest_length, 1e3, 1.0)
    shells = discrete_shell_terms(
        x, zero, model.hinges, model.hinge_rest_angle, model.hinge_weight, 1e3, 1.0
    )
    for force in (membrane.force, springs.force, shells.force):
        assert np.abs(force).max() < 1e-8
    # a rigid rotation's velocity field produces no damping force either
    omega = np.array([0.3, -1.0, 2.0])
    spin = np.cross(omega, x)
    assert (
        np.abs(spring_terms(x, spin, model.edges, model.edge_rest_length, 0, 5.0).force).max()
        < 1e-9
    )
    assert (
        np.abs(
            discrete_shell_terms(
                x, spin, model.hinges, model.hinge_rest_angle, model.hinge_weight, 0, 5.0
            ).force
        ).max()
        < 1e-9
    )
