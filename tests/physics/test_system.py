"""The implicit system: A symmetric positive definite, the constraint filter, the modified CG
equal to a dense constrained solve, and CG's first guess at stiff steps the combination of the
last two velocity changes closest to the solution."""

import numpy as np
import pytest

from its_sim_node.physics import (
    Control,
    Evaluation,
    Material,
    Settings,
    Simulation,
    generators,
    kernels,
)
from its_sim_node.physics.contacts import Contacts
from its_sim_node.physics import integrator
from its_sim_node.physics.integrator import constraint_filter, elastic_energy
from its_sim_node.physics.model import Model
from its_sim_node.physics.solver import ConstraintFilter, solve
from oracles import (
    dense_constrained_solve,
    diagonal_scatter,
    discrete_shell_energy,
    discrete_shell_terms,
    hinge_scatter,
    modified_pcg,
    pair_block_values,
    pair_scatter,
    spring_energy,
    spring_terms,
)


def _system(model, material, x, v, h, *, clamp=True, control=None):
    settings = Settings(clamp_compression=clamp)
    control = Control() if control is None else control
    evaluation = Evaluation(model, material, settings, control, x, v, jacobian=True)
    values, b = evaluation.system(h)
    return model.pattern.matrix(values).toarray(), b


@pytest.fixture
def crushed():
    """A sheet squeezed to 60 % in x and randomly perturbed: springs in compression."""
    rng = np.random.default_rng(7)
    model = Model.build(generators.sheet(columns=5))
    x = np.array(model.rest_positions) * [0.6, 1.0, 1.0] + rng.normal(scale=0.02, size=(25, 3))
    v = rng.normal(size=(25, 3))
    return model, x, v


@pytest.mark.parametrize("bending", ["spring", "discrete_shells"])
def test_system_matrix_is_symmetric_positive_definite_with_clamp(crushed, bending):
    model, x, v = crushed
    A, _ = _system(model, Material(1e4, 1.0, 50.0, 0.1, bending), x, v, 0.05)
    np.testing.assert_allclose(A, A.T, atol=1e-9)
    assert np.linalg.eigvalsh(A).min() > 0


def test_system_matrix_turns_indefinite_without_clamp(crushed):
    model, x, v = crushed
    A, _ = _system(model, Material(1e5, 0.0, 0.0, 0.0), x, v, 0.05, clamp=False)
    assert np.linalg.eigvalsh(A).min() < 0


def test_filter_projects_out_removed_directions():
    vertices = np.array([4, 1, 4, 4, 9, 9])
    directions = np.array([[1, 0, 0], [0, 0, 2], [1, 1, 0], [5, 5, 0], [0, 1, 1], [0, 1, 1]], float)
    S = ConstraintFilter.from_directions(vertices, directions)
    np.testing.assert_array_equal(S.index, [1, 4, 9])
    ranks = [round(np.trace(P)) for P in S.projector]
    assert ranks == [2, 1, 2]  # vertex 4: x and the new part of (1,1,0); (5,5,0) adds nothing
    for P in S.projector:
        np.testing.assert_allclose(P @ P, P, atol=1e-12)
        np.testing.assert_allclose(P, P.T, atol=1e-12)
    np.testing.assert_allclose(S.projector[1], np.diag([0, 0, 1]), atol=1e-12)


def _mixed_constraints():
    """Pins of 3, 1 and 2 removed directions and two contacts, one on a pinned vertex."""
    control = Control(np.array([0, 4, 12]), np.array([7, 1, 6], np.uint8))
    contacts = Contacts(
        np.array([20, 12]), np.array([[0, 0, 1.0], [0.6, 0.8, 0]]), np.array([0, 0])
    )
    return control, constraint_filter(control, contacts)


def _diagonal_blocks(A):
    """The 3 x 3 diagonal blocks (n, 3, 3) of a dense 3n x 3n matrix."""
    return np.array([A[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] for i in range(len(A) // 3)])


@pytest.mark.parametrize("prescribed", [False, True])
def test_modified_cg_equals_dense_constrained_solve(crushed, prescribed):
    model, x, v = crushed
    rng = np.random.default_rng(11)
    _, S = _mixed_constraints()
    A, b = _system(model, Material(1e4, 1.0, 50.0, 0.1), x, v, 0.02)
    z = S.removed(rng.normal(size=b.size)) if prescribed else np.zeros_like(b)
    result = modified_pcg(
        A,
        b,
        constraints=S,
        prescribed=z,
        inverse_blocks=np.linalg.inv(_diagonal_blocks(A)),
        tolerance=1e-12,
        max_iterations=1000,
    )
    assert result.converged
    expected = dense_constrained_solve(A, b, S, z)
    np.testing.assert_allclose(result.x, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())
    np.testing.assert_allclose(S.removed(result.x), S.removed(z), atol=1e-14)


def test_modified_cg_reports_iterations_residual_and_nonconvergence(crushed):
    model, x, v = crushed
    A, b = _system(model, Material(1e4, 1.0, 50.0, 0.1), x, v, 0.02)
    S = ConstraintFilter.none()
    short = modified_pcg(A, b, constraints=S, tolerance=1e-12, max_iterations=3)
    assert (short.iteration_count, short.converged) == (3, False)
    assert short.residual_norm > 1e-12
    full = modified_pcg(A, b, constraints=S, tolerance=1e-10, max_iterations=1000)
    assert full.converged and full.residual_norm <= 1e-10
    assert np.linalg.norm(b - A @ full.x) <= 1e-10 * np.linalg.norm(b) * 1.0001
    warm = modified_pcg(A, b, constraints=S, x0=full.x, tolerance=1e-10, max_iterations=1000)
    assert warm.iteration_count == 0


@pytest.mark.parametrize("prescribed", [False, True])
def test_compiled_pcg_equals_the_dense_constrained_solve(crushed, prescribed):
    model, x, v = crushed
    rng = np.random.default_rng(12)
    control, S = _mixed_constraints()
    settings = Settings()
    evaluation = Evaluation(
        model, Material(1e4, 1.0, 50.0, 0.1), settings, control, x, v, jacobian=True
    )
    h = 0.02
    values, b = evaluation.system(h)
    A = model.pattern.matrix(values).toarray()
    z = S.removed(rng.normal(size=b.size)) if prescribed else np.zeros_like(b)
    guess = rng.normal(size=(len(x), 3))
    result = solve(evaluation.elements(), h, b, S, z, guess, tolerance=1e-12, max_iterations=1000)
    assert result.converged and result.residual_norm <= 1e-12
    expected = dense_constrained_solve(A, b, S, z)
    np.testing.assert_allclose(result.x, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())


@pytest.mark.parametrize("prescribed", [False, True])
def test_projected_guess_is_the_combination_of_the_history_closest_in_energy(crushed, prescribed):
    """The Galerkin condition: the guess's error is A-orthogonal to both filtered history
    vectors, its removed directions are the prescribed ones, and no combination (the
    extrapolation among them) is closer to the solution in A's energy norm."""
    model, x, v = crushed
    rng = np.random.default_rng(21)
    control, S = _mixed_constraints()
    evaluation = Evaluation(
        model, Material(1e4, 1.0, 50.0, 0.1), Settings(), control, x, v, jacobian=True
    )
    h = 0.02
    values, b = evaluation.system(h)
    A = model.pattern.matrix(values).toarray()
    z = S.removed(rng.normal(size=b.size)) if prescribed else np.zeros_like(b)
    solution = dense_constrained_solve(A, b, S, z)
    history = tuple(solution + rng.normal(scale=0.3 * abs(solution).max(), size=(2, b.size)))
    guess = integrator._projected_guess(lambda w: S.apply(A @ w), np.dot, history, b, S, z)
    error = solution - guess
    np.testing.assert_allclose(S.removed(guess), S.removed(z), atol=1e-14)
    scale = abs(S.apply(A @ solution)).max() * abs(solution).max() * b.size
    for u in history:
        assert abs(S.apply(u) @ A @ error) <= 1e-10 * scale

    def energy(e):
        return e @ A @ e

    for c in ([2.0, -1.0], [1.0, 0.0], [0.5, 0.5], [0.9, 0.3]):
        other = S.apply(c[0] * history[0] + c[1] * history[1]) + z
        assert energy(error) <= energy(solution - other)


def test_stiff_steps_start_from_the_projection_and_take_fewer_iterations(monkeypatch):
    """The swinging sheet at dt = 1/60 s (stiffness ratio far above PROJECTION_MIN_RATIO):
    fewer CG iterations than from the extrapolation; at dt = 1 ms (below it) the projection is
    never made."""

    def iterations(time_step: float) -> int:
        settings = Settings(time_step=time_step, adaptive=False, preconditioner="block_jacobi")
        material = Material(2e4, 0.0, 1e-3, 0.0, "discrete_shells")
        sim = Simulation(generators.sheet(1.0, 1.0, columns=15), {"a": material}, settings)
        sim.pin(0)
        sim.pin(14)
        return sum(sim.step()[0].cg_iterations for _ in range(30))

    projected = iterations(1.0 / 60.0)
    with monkeypatch.context() as patch:
        patch.setattr(integrator, "PROJECTION_MIN_RATIO", float("inf"))
        extrapolated = iterations(1.0 / 60.0)
    assert projected < 0.85 * extrapolated

    def refuse(*_):
        raise AssertionError("projected at a soft step")

    monkeypatch.setattr(integrator, "_projected_guess", refuse)
    assert iterations(1e-3) > 0


@pytest.mark.parametrize("bending", ["spring", "discrete_shells"])
@pytest.mark.parametrize("clamp", [True, False])
def test_compiled_evaluation_equals_its_numpy_twin(crushed, bending, clamp):
    """The kernels' forces, block values and right-hand side equal the numpy oracles' element
    terms summed with the incidence matrices and scattered with bincount."""
    model, x, v = crushed
    material = Material(1e4, 1.0, 50.0, 0.1, bending)
    settings = Settings(clamp_compression=clamp)
    evaluation = Evaluation(
        model, material, settings, Control(), x, v, jacobian=True, decompose=True
    )
    h = 0.02
    values, b = evaluation.system(h)
    pattern = model.pattern
    n, size = model.vertex_count, pattern.block_count * 9
    masses = model.masses(1.0)
    expected = np.bincount(
        diagonal_scatter(pattern),
        np.repeat(masses, 9) * np.tile(np.eye(3).ravel(), len(masses)),
        minlength=size,
    )

    def pair_sum(pairs, force):
        out = np.zeros((n, 3))
        np.add.at(out, pairs[:, 0], force)
        np.add.at(out, pairs[:, 1], -force)
        return out

    m = spring_terms(x, v, model.edges, model.edge_rest_length, 1e4, 1.0, clamp=clamp)
    expected += np.bincount(
        pair_scatter(pattern, model.edges),
        pair_block_values(-(h * m.damping + h * h * m.stiffness)),
        minlength=size,
    )
    f_membrane = pair_sum(model.edges, m.force)
    kv = pair_sum(
        model.edges,
        np.einsum("sij,sj->si", m.stiffness, v[model.edges[:, 0]] - v[model.edges[:, 1]]),
    )
    if bending == "spring":
        pairs = model.hinges[:, 2:]
        t = spring_terms(
            x,
            v,
            pairs,
            model.hinge_rest_length,
            50.0 * model.hinge_weight,
            0.1 * model.hinge_weight,
            clamp=clamp,
        )
        expected += np.bincount(
            pair_scatter(pattern, pairs),
            pair_block_values(-(h * t.damping + h * h * t.stiffness)),
            minlength=size,
        )
        f_bending = pair_sum(pairs, t.force)
        kv += pair_sum(pairs, np.einsum("sij,sj->si", t.stiffness, v[pairs[:, 0]] - v[pairs[:, 1]]))
    else:
        t = discrete_shell_terms(
            x, v, model.hinges, model.hinge_rest_angle, model.hinge_weight, 50.0, 0.1
        )
        g, c = t.gradient, h * t.damping + h * h * t.stiffness
        blocks = c[:, None, None, None, None] * (g[:, :, None, :, None] * g[:, None, :, None, :])
        expected += np.bincount(
            hinge_scatter(pattern, model.hinges), blocks.reshape(-1), minlength=size
        )
        f_bending = np.zeros((n, 3))
        np.add.at(f_bending, model.hinges.ravel(), t.force.reshape(-1, 3))
        rate = np.einsum("hkc,hkc->h", g, v[model.hinges])
        np.add.at(
            kv, model.hinges.ravel(), (-(t.stiffness * rate)[:, None, None] * g).reshape(-1, 3)
        )
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
    parts = evaluation.breakdown
    scale = np.abs(f_membrane).max()
    np.testing.assert_allclose(parts.membrane, f_membrane, rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(parts.bending, f_bending, rtol=1e-10, atol=1e-12 * scale)
    total = f_membrane + f_bending + masses[:, None] * np.asarray(settings.gravity)
    expected_b = (h * (total + h * kv)).reshape(-1)
    np.testing.assert_allclose(b, expected_b, rtol=1e-10, atol=1e-12 * np.abs(expected_b).max())


@pytest.mark.parametrize("bending", ["spring", "discrete_shells"])
def test_matrix_free_product_and_solve_equal_the_assembled_ones(crushed, bending):
    """kernels.element_product, element_blocks and Evaluation.rhs against the assembled
    matrix, and the matrix-free solve against the numpy oracle's on the assembled matrix, with
    pins, a drag and damping."""
    model, x, v = crushed
    control = Control(np.array([0, 3]), np.array([7, 5], np.uint8), 12, (0.1, 0.2, 0.3), 40.0)
    evaluation = Evaluation(
        model, Material(1e4, 1.0, 50.0, 0.1, bending), Settings(), control, x, v, jacobian=True
    )
    h = 0.02
    values, b = evaluation.system(h)
    A = model.pattern.matrix(values).toarray()
    elements = evaluation.elements()
    d = np.random.default_rng(4).normal(size=b.size)
    product = np.empty_like(d)
    kernels.element_product(elements, 1.0, h, h * h, d, product)
    np.testing.assert_allclose(product, A @ d, rtol=1e-12, atol=1e-12 * np.abs(A @ d).max())
    blocks = np.empty((len(x), 3, 3))
    kernels.element_blocks(elements, h, blocks)
    expected = _diagonal_blocks(A)
    np.testing.assert_allclose(blocks, expected, rtol=1e-12, atol=1e-14 * abs(expected).max())
    np.testing.assert_allclose(
        evaluation.rhs(h, elements), b, rtol=1e-12, atol=1e-12 * abs(b).max()
    )
    S = constraint_filter(control, Contacts.empty())
    z = S.removed(-v.reshape(-1))
    assembled = modified_pcg(
        A,
        b,
        constraints=S,
        prescribed=z,
        inverse_blocks=np.linalg.inv(expected),
        tolerance=1e-12,
        max_iterations=1000,
    )
    free = solve(elements, h, b, S, z, None, tolerance=1e-12, max_iterations=1000)
    assert assembled.converged and free.converged
    np.testing.assert_allclose(free.x, assembled.x, rtol=1e-8, atol=1e-10 * abs(assembled.x).max())


@pytest.mark.parametrize("bending", ["spring", "discrete_shells"])
def test_compiled_elastic_energy_equals_its_numpy_twin(crushed, bending):
    model, x, _ = crushed
    material = Material(1e4, 1.0, 50.0, 0.1, bending)
    expected = spring_energy(x, model.edges, model.edge_rest_length, 1e4)
    if bending == "spring":
        expected += spring_energy(
            x, model.hinges[:, 2:], model.hinge_rest_length, 50.0 * model.hinge_weight
        )
    else:
        expected += discrete_shell_energy(
            x, model.hinges, model.hinge_rest_angle, model.hinge_weight, 50.0
        )
    assert elastic_energy(model, material, x) == pytest.approx(expected, rel=1e-12)


def test_block_preconditioner_inverts_positive_blocks_and_stays_positive_on_the_others():
    """kernels.invert_blocks: the exact inverse of a positive definite block; an indefinite
    block (an unclamped compressed spring) becomes the inverse of its diagonal's positive part,
    so the preconditioner stays positive definite."""
    rng = np.random.default_rng(5)
    g = rng.normal(size=(50, 3, 3))
    positive = g @ g.transpose(0, 2, 1) + 1e-3 * np.eye(3)
    indefinite = np.array([[[2.0, 3.0, 0.0], [3.0, 2.0, 0.0], [0.0, 0.0, -1.0]]])
    blocks = np.concatenate([positive, indefinite])
    inverse = blocks.copy()
    kernels.invert_blocks(inverse)
    np.testing.assert_allclose(
        inverse[:-1] @ positive, np.broadcast_to(np.eye(3), (50, 3, 3)), atol=1e-8
    )
    np.testing.assert_array_equal(inverse[-1], np.diag([0.5, 0.5, 1.0]))
    assert (np.linalg.eigvalsh(inverse) > 0).all()
