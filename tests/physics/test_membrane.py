"""The membranes of a material's constants: St. Venant-Kirchhoff triangles (`stvk`) and Discrete
Shells' edge-length and area energies (`discrete_shells`). Their forces against their energies,
their Jacobians against finite differences (exact in tension or at rest, positive semi-definite
always), the compiled kernels against their numpy twins, the continuum's answers to uniform
strains, and a simulation that steps with each on either preconditioner and repeats bit for
bit."""

import dataclasses

import numpy as np
import pytest

from its_sim_node.errors import ParameterError
from its_sim_node.physics import (
    Control,
    Evaluation,
    Material,
    Settings,
    Simulation,
    generators,
    kernels,
)
from its_sim_node.physics.integrator import elastic_energy
from its_sim_node.physics.model import Model
from its_sim_node.physics.terms import discrete_shells_membrane as ds_membrane
from oracles import area_terms, numeric_jacobian, stvk_energy, stvk_terms

EPS = 1e-6
E, NU, T = 2.0e6, 0.3, 2.0e-3
STVK = Material(
    membrane_model="stvk",
    young_modulus=E,
    poisson_ratio=NU,
    thickness=T,
    membrane_damping=0.0,
    bending_stiffness=0.0,
    bending_damping=0.0,
)
STILL = Settings(gravity=(0.0, 0.0, 0.0))


def _model(columns=5, seed=3):
    """A sheet whose rest shape is randomly curved (triangles of every shape and in every
    plane)."""
    rng = np.random.default_rng(seed)
    mesh = generators.sheet(1.0, 1.0, columns=columns)
    rest = mesh.positions + rng.normal(scale=0.04, size=mesh.positions.shape)
    return Model.build(type(mesh)(rest, mesh.triangles))


def _terms(model, material, x, v):
    mu, lam = material.lame
    return stvk_terms(
        x,
        v,
        model.triangles,
        model.triangle_gradients,
        model.triangle_area,
        mu,
        lam,
        material.membrane_damping,
    )


def _vertex_forces(terms, model):
    f = np.zeros((model.vertex_count, 3))
    np.add.at(f, model.triangles.reshape(-1), terms.force.reshape(-1, 3))
    return f


def _dense(blocks, model):
    n = model.vertex_count
    J = np.zeros((3 * n, 3 * n))
    for t, b in zip(model.triangles, blocks):
        for k in range(3):
            for m in range(3):
                J[3 * t[k] : 3 * t[k] + 3, 3 * t[m] : 3 * t[m] + 3] += b[k, m]
    return J


def _assert_kernels_apply(evaluation, assembled, h, rng, scale):
    """The matrix-free product and the diagonal blocks of the kernels equal the assembled A."""
    n = evaluation.model.vertex_count
    d = rng.normal(size=3 * n)
    product = np.empty_like(d)
    kernels.element_product(evaluation.elements(), 1.0, h, h * h, d, product)
    np.testing.assert_allclose(product, assembled @ d, atol=1e-12 * np.abs(product).max())
    blocks = np.empty((n, 3, 3))
    kernels.element_blocks(evaluation.elements(), h, blocks)
    diagonal = [assembled[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] for i in range(n)]
    np.testing.assert_allclose(blocks, np.array(diagonal), atol=1e-12 * scale)


def _stretched(model, factor=1.3, seed=5):
    """Positions stretched in every direction (every triangle in tension) and velocities."""
    rng = np.random.default_rng(seed)
    x = np.array(model.rest_positions) * factor + rng.normal(
        scale=0.005, size=(model.vertex_count, 3)
    )
    return x, rng.normal(size=x.shape)


def _crushed(model, seed=7):
    rng = np.random.default_rng(seed)
    x = np.array(model.rest_positions) * [0.7, 1.1, 1.0]
    return x + rng.normal(scale=0.03, size=x.shape), rng.normal(size=x.shape)


def test_force_is_minus_the_energy_gradient_and_the_kernels_equal_the_oracle():
    model = _model()
    x, v = _crushed(model)
    mu, lam = STVK.lame
    args = (model.triangles, model.triangle_gradients, model.triangle_area, mu, lam)
    gradient = np.zeros_like(x)
    for index in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[index] += EPS
        xm[index] -= EPS
        gradient[index] = (stvk_energy(xp, *args) - stvk_energy(xm, *args)) / (2 * EPS)
    oracle = _vertex_forces(_terms(model, STVK, x, v), model)
    np.testing.assert_allclose(oracle, -gradient, atol=1e-6 * np.abs(gradient).max())
    compiled = Evaluation(model, STVK, STILL, Control(), x, v, jacobian=False).force
    np.testing.assert_allclose(compiled, oracle, rtol=1e-12, atol=1e-12 * np.abs(oracle).max())
    assert elastic_energy(model, STVK, x) == pytest.approx(stvk_energy(x, *args), rel=1e-12)


def test_jacobians_are_exact_in_tension():
    model = _model()
    x, v = _stretched(model)
    damped = dataclasses.replace(STVK, membrane_damping=0.02)
    terms = _terms(model, damped, x, v)
    force_of_x = lambda y: _vertex_forces(_terms(model, STVK, y, v), model)  # noqa: E731
    force_of_v = lambda w: _vertex_forces(_terms(model, damped, x, w), model)  # noqa: E731
    stiffness = _dense(terms.stiffness, model)
    numeric = numeric_jacobian(force_of_x, x)
    np.testing.assert_allclose(stiffness, numeric, atol=1e-6 * np.abs(numeric).max())
    numeric_v = numeric_jacobian(force_of_v, v)
    np.testing.assert_allclose(
        _dense(terms.damping, model), numeric_v, atol=1e-6 * np.abs(numeric_v).max()
    )


def test_jacobian_is_positive_semidefinite_in_compression_where_the_exact_one_is_not():
    model = _model()
    x, v = _crushed(model)
    stiffness = _dense(_terms(model, STVK, x, v).stiffness, model)
    force_of_x = lambda y: _vertex_forces(_terms(model, STVK, y, v), model)  # noqa: E731
    exact = numeric_jacobian(force_of_x, x)
    scale = np.abs(exact).max()
    assert np.linalg.eigvalsh(-0.5 * (exact + exact.T)).min() < -1e-3 * scale
    assert np.linalg.eigvalsh(-stiffness).min() > -1e-9 * scale


@pytest.mark.parametrize("shape", ["crushed", "stretched"])
def test_the_compiled_system_equals_the_oracle(shape):
    """The assembled A, the matrix-free product and the diagonal blocks, from the kernels, against
    M - h D - h^2 K from the oracle's blocks."""
    model = _model()
    x, v = (_crushed if shape == "crushed" else _stretched)(model)
    material = dataclasses.replace(STVK, membrane_damping=0.01)
    h = 1.0 / 60.0
    evaluation = Evaluation(model, material, STILL, Control(), x, v, jacobian=True)
    terms = _terms(model, material, x, v)
    mass = np.kron(np.diag(evaluation.masses), np.eye(3))
    expected = mass - h * _dense(terms.damping, model) - h * h * _dense(terms.stiffness, model)
    scale = np.abs(expected).max()
    assembled = model.pattern.matrix(evaluation.matrix(h)).toarray()
    np.testing.assert_allclose(assembled, expected, atol=1e-12 * scale)
    _assert_kernels_apply(evaluation, assembled, h, np.random.default_rng(2), scale)


def test_rigid_motion_and_spin_produce_no_force():
    model = Model.build(generators.GENERATORS["half_sphere"]())
    angle = 0.7
    rotation = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    x = model.rest_positions @ rotation.T + [0.3, -2.0, 5.0]
    spin = np.cross([0.3, -1.0, 2.0], x)
    damped = dataclasses.replace(STVK, membrane_damping=0.1)
    force = Evaluation(model, damped, STILL, Control(), x, spin, jacobian=False).force
    assert np.abs(force).max() < 1e-9 * E * T


def test_uniform_strains_store_the_continuum_energy():
    """A flat sheet deformed by F = diag(a, b) stores its area times mu E:E + lam tr(E)^2 / 2
    with the plane-stress constants of E, nu and t: whatever the triangulation, exactly."""
    model = Model.build(generators.sheet(2.0, 1.0, columns=7, rows=4))
    a, b = 1.1, 0.95
    x = np.array(model.rest_positions) * [a, b, 1.0]
    mu = E * T / (2 * (1 + NU))
    lam = E * T * NU / (1 - NU**2)
    strain = np.array([0.5 * (a * a - 1), 0.5 * (b * b - 1)])
    expected = 2.0 * (mu * np.sum(strain**2) + 0.5 * lam * np.sum(strain) ** 2)
    assert elastic_energy(model, STVK, x) == pytest.approx(expected, rel=1e-12)
    assert STVK.lame == pytest.approx((mu, lam))


def test_a_pulled_strip_narrows_by_poissons_ratio():
    """Uniaxial tension: the plane-stress membrane's equilibrium under a small stretch of its
    ends has a lateral strain of -nu times the axial one, away from the clamped ends."""
    from its_sim_node.physics import statics

    mesh = generators.sheet(4.0, 1.0, columns=25, rows=7)
    model = Model.build(mesh)
    x0 = np.array(model.rest_positions)
    left = np.flatnonzero(np.isclose(x0[:, 0], x0[:, 0].min()))
    right = np.flatnonzero(np.isclose(x0[:, 0], x0[:, 0].max()))
    stretch = 1e-3
    start = x0.copy()
    start[right, 0] += stretch * 4.0
    settings = Settings(gravity=(0.0, 0.0, 0.0))
    result = statics.equilibrium(
        model, STVK, settings, np.concatenate([left, right]), start=start, tolerance=1e-10
    )
    middle = np.flatnonzero(np.isclose(x0[:, 0], 2.0))
    width = np.ptp(result.positions[middle, 1])
    lateral = width / np.ptp(x0[middle, 1]) - 1.0
    # the clamped ends hold the strip's width; at its middle, four widths away, they do not
    assert lateral == pytest.approx(-NU * stretch, rel=0.05)


@pytest.mark.parametrize("membrane", ["stvk", "discrete_shells"])
@pytest.mark.parametrize("preconditioner", ["block_jacobi", "multigrid"])
def test_a_sheet_with_each_membrane_swings_and_repeats_bit_for_bit(preconditioner, membrane):
    runs = []
    for _ in range(2):
        material = dataclasses.replace(
            STVK,
            membrane_model=membrane,
            bending_stiffness=1e-4,
            bending_damping=0.0,
            membrane_damping=1e-3,
        )
        settings = Settings(time_step=1.0 / 60.0, preconditioner=preconditioner)
        sim = Simulation(generators.sheet(1.0, 1.0, columns=17), {"a": material}, settings)
        sim.pin(0)
        sim.pin(16)
        for _ in range(30):
            report = sim.step()[0]
            assert report.cg_converged and not report.diverged
        runs.append(sim.experiments[0].state.positions.copy())
    assert np.array_equal(runs[0], runs[1])
    drop = np.array(sim.model.rest_positions)[:, 2].mean() - runs[0][:, 2].mean()
    assert 0.1 < drop < 1.0  # it fell and hangs from its corners, not through them
    edges = sim.model.edges
    strain = np.linalg.norm(runs[0][edges[:, 0]] - runs[0][edges[:, 1]], axis=1)
    assert np.max(strain / sim.model.edge_rest_length) < 1.2


def test_the_membrane_constants_are_checked_by_range():
    with pytest.raises(ParameterError, match="poisson_ratio"):
        Material(poisson_ratio=0.7)
    with pytest.raises(ParameterError, match="young_modulus"):
        Material(young_modulus=-1.0)
    with pytest.raises(ParameterError, match="membrane_model"):
        Material(membrane_model="neo_hookean")


DISCRETE_SHELLS = dataclasses.replace(STVK, membrane_model="discrete_shells", poisson_ratio=0.45)


def test_discrete_shells_membrane_constants_follow_from_e_nu_t():
    mu, lam = DISCRETE_SHELLS.lame
    k_s, k_a = ds_membrane.constants(DISCRETE_SHELLS)
    assert k_s == pytest.approx(4 * mu / np.sqrt(3)) and k_a == pytest.approx(0.5 * (lam - mu))
    assert ds_membrane.constants(dataclasses.replace(DISCRETE_SHELLS, poisson_ratio=0.2))[1] == 0


def test_discrete_shells_membrane_force_energy_and_oracle():
    model = _model()
    x, v = _crushed(model)
    beta = 0.01
    material = dataclasses.replace(DISCRETE_SHELLS, membrane_damping=beta)
    still = dataclasses.replace(material, membrane_damping=0.0)
    gradient = np.zeros_like(x)
    for index in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[index] += EPS
        xm[index] -= EPS
        gradient[index] = (elastic_energy(model, still, xp) - elastic_energy(model, still, xm)) / (
            2 * EPS
        )
    force = Evaluation(model, still, STILL, Control(), x, v, jacobian=False).force
    np.testing.assert_allclose(force, -gradient, atol=1e-6 * np.abs(gradient).max())
    # the area part against its numpy twin, damping included
    k_s, k_a = ds_membrane.constants(material)
    area_force, _, _ = area_terms(x, v, model.triangles, model.triangle_area, k_a, beta)
    expected = np.zeros_like(x)
    np.add.at(expected, model.triangles.reshape(-1), area_force.reshape(-1, 3))
    pairs, rest = model.edges, model.edge_rest_length
    from oracles import spring_terms

    springs = spring_terms(x, v, pairs, rest, k_s, beta * k_s)
    np.add.at(expected, pairs[:, 0], springs.force)
    np.add.at(expected, pairs[:, 1], -springs.force)
    damped = Evaluation(model, material, STILL, Control(), x, v, jacobian=False).force
    np.testing.assert_allclose(damped, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())


def test_discrete_shells_membrane_jacobian_is_exact_at_rest_and_semidefinite_crushed():
    model = _model()
    h = 1.0 / 60.0
    rng = np.random.default_rng(4)
    at_rest = np.array(model.rest_positions)
    v = rng.normal(size=at_rest.shape)
    force_of_x = lambda y: (
        Evaluation(  # noqa: E731
            model, DISCRETE_SHELLS, STILL, Control(), y, v, jacobian=False
        ).force
    )
    evaluation = Evaluation(model, DISCRETE_SHELLS, STILL, Control(), at_rest, v, jacobian=True)
    mass = np.kron(np.diag(evaluation.masses), np.eye(3))
    stiffness = -(model.pattern.matrix(evaluation.matrix(h)).toarray() - mass) / (h * h)
    numeric = numeric_jacobian(force_of_x, at_rest)
    np.testing.assert_allclose(stiffness, numeric, atol=1e-6 * np.abs(numeric).max())
    x, _ = _crushed(model)
    crushed = Evaluation(model, DISCRETE_SHELLS, STILL, Control(), x, v, jacobian=True)
    a = model.pattern.matrix(crushed.matrix(h)).toarray()
    np.testing.assert_allclose(a, a.T, atol=1e-12 * np.abs(a).max())
    assert np.linalg.eigvalsh(a - mass).min() > -1e-9 * np.abs(a).max()
    _assert_kernels_apply(crushed, a, h, rng, np.abs(a).max())


def test_without_the_clamp_the_system_takes_the_exact_jacobian_in_compression():
    model = _model()
    x, v = _crushed(model)
    h = 1.0 / 60.0
    exact = Settings(gravity=(0.0, 0.0, 0.0), clamp_compression=False)
    evaluation = Evaluation(model, STVK, exact, Control(), x, v, jacobian=True)
    mass = np.kron(np.diag(evaluation.masses), np.eye(3))
    stiffness = -(model.pattern.matrix(evaluation.matrix(h)).toarray() - mass) / (h * h)
    force_of_x = lambda y: (
        Evaluation(  # noqa: E731
            model, STVK, exact, Control(), y, v, jacobian=False
        ).force
    )
    numeric = numeric_jacobian(force_of_x, x)
    np.testing.assert_allclose(stiffness, numeric, atol=1e-6 * np.abs(numeric).max())
