"""The multigrid preconditioner: its hierarchy partitions the mesh, its coarse matrices are
Galerkin products, the matrix it smooths is the system lumped onto the edges, its V-cycle is
symmetric positive definite, and CG preconditioned by it solves the constrained system as the
dense solve does; the step that uses it agrees with block Jacobi's, repeats bit for bit, falls
back to the system's own matrix where the lumped one is not positive definite, and "auto"
chooses it only for large stiff systems."""

import dataclasses

import numba
import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph
import threadpoolctl

from its_sim_node.errors import ParameterError
from its_sim_node.physics import (
    Control,
    Evaluation,
    Material,
    Settings,
    Simulation,
    generators,
    integrator,
    kernels,
    multigrid,
)
from its_sim_node.physics.contacts import Contacts
from its_sim_node.physics.integrator import constraint_filter
from its_sim_node.physics.model import Model
from its_sim_node.physics import threads as threads_module
from its_sim_node.physics.solver import solve
from oracles import dense_constrained_solve

COLUMNS = 17  # 289 vertices
COARSEST = 8  # below the default so that the small sheet has several levels


@pytest.fixture(scope="module")
def model():
    return Model.build(generators.sheet(columns=COLUMNS))


@pytest.fixture(scope="module")
def system(model):
    """A perturbed, moving sheet's step at a stiff ratio, with pins of 3, 1 and 2 removed
    directions and a contact: (evaluation, h, filter)."""
    rng = np.random.default_rng(5)
    n = model.vertex_count
    x = np.array(model.rest_positions) + rng.normal(scale=0.01, size=(n, 3))
    v = rng.normal(scale=0.5, size=(n, 3))
    control = Control(np.array([0, 16, 144]), np.array([7, 1, 6], np.uint8))
    contacts = Contacts(np.array([200]), np.array([[0.0, 0.6, 0.8]]), np.array([0]))
    material = Material(1e4, 1.0, 1e-2, 1e-4, "discrete_shells")
    evaluation = Evaluation(model, material, Settings(), control, x, v, jacobian=True)
    return evaluation, 1.0 / 60.0, constraint_filter(control, contacts)


def _prolongation(aggregate: np.ndarray, count: int) -> np.ndarray:
    P = np.zeros((len(aggregate), count))
    P[np.arange(len(aggregate)), aggregate] = 1.0
    return np.kron(P, np.eye(3))


def test_hierarchy_partitions_each_level_into_connected_aggregates(model):
    levels = multigrid.hierarchy(model.pattern, COARSEST)
    assert multigrid.hierarchy(model.pattern, COARSEST) is levels  # built once per mesh
    assert len(levels) >= 2
    fine = model.pattern
    for level in levels:
        count = level.pattern.vertex_count
        assert count < fine.vertex_count
        assert np.array_equal(np.unique(level.aggregate), np.arange(count))
        graph = scipy.sparse.csr_matrix(
            (np.ones(len(fine.indices)), fine.indices, fine.indptr),
            shape=(fine.vertex_count, fine.vertex_count),
        )
        for a in range(count):
            members = np.flatnonzero(level.aggregate == a)
            pieces, _ = scipy.sparse.csgraph.connected_components(graph[members][:, members])
            assert pieces == 1, f"aggregate {a} of {members} is not connected"
        fine = level.pattern
    assert fine.vertex_count <= COARSEST


def test_coarse_matrices_are_galerkin_products(model, system):
    evaluation, h, S = system
    grid = multigrid.Multigrid(model.pattern, evaluation.matrix(h), S, coarsest=COARSEST)
    for depth, level in enumerate(grid.levels):
        fine = grid.patterns[depth].matrix(grid.values[depth]).toarray()
        coarse = grid.patterns[depth + 1].matrix(grid.values[depth + 1]).toarray()
        P = _prolongation(level.aggregate, level.pattern.vertex_count)
        np.testing.assert_allclose(coarse, P.T @ fine @ P, rtol=1e-12, atol=1e-12 * abs(fine).max())


def test_filtered_matrix_decouples_the_removed_directions(model, system):
    evaluation, h, S = system
    values = evaluation.matrix(h)
    A = model.pattern.matrix(values).toarray()
    grid = multigrid.Multigrid(model.pattern, values, S, coarsest=COARSEST)
    full = np.eye(A.shape[0])
    for k, P in zip(S.index, S.projector):
        full[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = P
    expected = full @ A @ full + np.eye(len(A)) - full
    filtered = grid.patterns[0].matrix(grid.values[0]).toarray()
    np.testing.assert_allclose(filtered, expected, atol=1e-12 * abs(A).max())


def test_the_smoothed_matrix_is_the_system_lumped_onto_the_edges(model, system):
    """A' keeps A's blocks of the mesh's edges, adds the symmetric part of every other block
    (the bending couplings across an edge) to its row's diagonal, and so gives every
    translation the energy A gives it; filtered as A is."""
    evaluation, h, S = system
    A, expected = _lumped_densely(model, evaluation, h)
    edges = model.edge_pattern
    assert edges.block_count < model.pattern.block_count
    lumped = edges.matrix(evaluation.smoothing_matrix(h)).toarray()
    np.testing.assert_allclose(lumped, expected, rtol=1e-14, atol=1e-14 * abs(A).max())
    np.testing.assert_allclose(lumped, lumped.T, atol=1e-14 * abs(A).max())
    for axis in np.eye(3):
        translation = np.tile(axis, model.vertex_count)
        assert translation @ lumped @ translation == pytest.approx(
            translation @ A @ translation, rel=1e-12
        )
    grid = multigrid.Multigrid(edges, evaluation.smoothing_matrix(h), S, coarsest=COARSEST)
    full = np.eye(A.shape[0])
    for k, P in zip(S.index, S.projector):
        full[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = P
    filtered = edges.matrix(grid.values[0]).toarray()
    np.testing.assert_allclose(
        filtered, full @ expected @ full + np.eye(len(A)) - full, atol=1e-12 * abs(A).max()
    )


def _grid(model, evaluation, h, S, lumped: bool, **options) -> multigrid.Multigrid:
    """The cycle of A' (lumped) or of A itself."""
    if lumped:
        return multigrid.Multigrid(model.edge_pattern, evaluation.smoothing_matrix(h), S, **options)
    return multigrid.Multigrid(model.pattern, evaluation.matrix(h), S, **options)


@pytest.mark.parametrize(
    "membrane, bending",
    [("spring", "spring"), ("stvk", "discrete_shells"), ("discrete_shells", "spring")],
)
def test_every_element_kind_is_lumped_as_the_system_is(model, membrane, bending):
    """Spring bending (its springs join the vertices opposite an edge), the StVK triangles and
    Discrete Shells' area terms, with a dragged vertex: smoothing_matrix is A lumped."""
    rng = np.random.default_rng(8)
    n = model.vertex_count
    x = np.array(model.rest_positions) + rng.normal(scale=0.01, size=(n, 3))
    v = rng.normal(scale=0.5, size=(n, 3))
    material = Material(1e4, 1.0, 1e-2, 1e-4, bending, membrane_model=membrane)
    control = Control(np.array([0]), np.array([7], np.uint8), 100, (0.1, 0.2, 0.3), 50.0)
    evaluation = Evaluation(model, material, Settings(), control, x, v, jacobian=True)
    h = 1.0 / 60.0
    A, expected = _lumped_densely(model, evaluation, h)
    lumped = model.edge_pattern.matrix(evaluation.smoothing_matrix(h)).toarray()
    np.testing.assert_allclose(lumped, expected, rtol=1e-14, atol=1e-14 * abs(A).max())


def _lumped_densely(model, evaluation, h) -> tuple[np.ndarray, np.ndarray]:
    """(A, A lumped onto the edges) as dense matrices: each block of A outside the edge pattern
    taken out and its symmetric part added to its row's diagonal block."""
    A = model.pattern.matrix(evaluation.matrix(h)).toarray()
    expected = np.zeros_like(A)
    for i in range(model.vertex_count):
        for k in range(model.pattern.indptr[i], model.pattern.indptr[i + 1]):
            j = model.pattern.indices[k]
            block = A[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
            if _has(model.edge_pattern, i, j):
                expected[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] += block
            else:
                expected[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] += 0.5 * (block + block.T)
    return A, expected


def _has(pattern, i, j) -> bool:
    row = pattern.indices[pattern.indptr[i] : pattern.indptr[i + 1]]
    return bool(np.isin(j, row))


@pytest.mark.parametrize("smoothing", [False, True])
@pytest.mark.parametrize("part_rows", [multigrid.PART_ROWS, 10])
def test_v_cycle_is_symmetric_positive_definite(model, system, part_rows, smoothing):
    """Also with the smoother's rows cut into parts (10 rows a part: 4 parts on the fine
    level of 289, 2 or more on the next), smoothing the system or its lumping onto the edges."""
    evaluation, h, S = system
    grid = _grid(model, evaluation, h, S, smoothing, coarsest=COARSEST, part_rows=part_rows)
    if part_rows < multigrid.PART_ROWS:
        assert len(grid.parts[0]) - 1 == multigrid.PARTS and len(grid.parts[1]) - 1 >= 2
    size = 3 * model.vertex_count
    B = np.column_stack([grid.apply(column) for column in np.eye(size)])
    np.testing.assert_allclose(B, B.T, atol=1e-10 * abs(B).max())
    assert np.linalg.eigvalsh(0.5 * (B + B.T)).min() > 0


@pytest.mark.parametrize("history", [False, True])
@pytest.mark.parametrize("smoothing", [False, True])
@pytest.mark.parametrize("part_rows", [multigrid.PART_ROWS, 10])
@pytest.mark.parametrize("prescribed", [False, True])
def test_multigrid_cg_equals_the_dense_constrained_solve(
    model, system, prescribed, part_rows, smoothing, history
):
    """Also when CG starts from the combination of two earlier velocity changes closest to
    the solution (`history`) instead of from the guess."""
    evaluation, h, S = system
    rng = np.random.default_rng(13)
    values = evaluation.matrix(h)
    A = model.pattern.matrix(values).toarray()
    b = evaluation.rhs(h, evaluation.elements())
    z = S.removed(rng.normal(size=b.size)) if prescribed else np.zeros_like(b)
    guess = rng.normal(size=(model.vertex_count, 3))
    grid = _grid(model, evaluation, h, S, smoothing, coarsest=COARSEST, part_rows=part_rows)
    expected = dense_constrained_solve(A, b, S, z)
    past = tuple(expected + rng.normal(scale=abs(expected).max(), size=(2, b.size)))
    result = multigrid.solve(
        evaluation.elements(),
        h,
        b,
        S,
        z,
        guess,
        grid,
        tolerance=1e-12,
        max_iterations=200,
        history=past if history else None,
    )
    assert result.converged and result.residual_norm <= 1e-12
    if history:  # the start: its error A-orthogonal to both (filtered) earlier changes
        start = multigrid.solve(
            evaluation.elements(), h, b, S, z, guess, grid, tolerance=1e-12, max_iterations=0,
            history=past,
        ).x  # fmt: skip
        error = expected - start
        scale = abs(A).max() * abs(expected).max() ** 2 * b.size
        for u in past:
            assert abs(S.apply(u) @ A @ error) <= 1e-9 * scale
    np.testing.assert_allclose(result.x, expected, rtol=1e-8, atol=1e-10 * abs(expected).max())
    np.testing.assert_allclose(S.removed(result.x), S.removed(z), atol=1e-14)


def test_multigrid_takes_far_fewer_iterations_than_block_jacobi_when_stiff(model, system):
    evaluation, h, S = system
    elements = evaluation.elements()
    b = evaluation.rhs(h, elements)
    z = np.zeros_like(b)
    options = dict(tolerance=1e-8, max_iterations=2000)
    blocks = np.empty((model.vertex_count, 3, 3))
    kernels.element_blocks(elements, h, blocks)
    kernels.invert_blocks(blocks)
    with_blocks = solve(elements, h, b, S, z, None, inverse_blocks=blocks, **options)
    assert with_blocks.converged
    for lumped in (False, True):
        grid = _grid(model, evaluation, h, S, lumped, coarsest=COARSEST)
        with_grid = multigrid.solve(elements, h, b, S, z, None, grid, **options)
        assert with_grid.converged
        assert with_grid.iteration_count * 4 < with_blocks.iteration_count


def _sheet(preconditioner: str, tolerance: float = 1e-10) -> Simulation:
    material = Material(5e3, 0.0, 1e-3, 0.0, "discrete_shells")
    settings = Settings(
        time_step=1.0 / 60.0,
        adaptive=False,
        cg_tolerance=tolerance,
        preconditioner=preconditioner,
    )
    sim = Simulation(generators.sheet(1.0, 1.0, columns=COLUMNS), {"a": material}, settings)
    sim.pin(0)
    sim.pin(COLUMNS - 1)
    return sim


def test_steps_with_multigrid_agree_with_block_jacobi_and_repeat_bit_for_bit():
    runs = {}
    for name in ("block_jacobi", "multigrid", "multigrid again"):
        sim = _sheet(name.split()[0])
        for _ in range(12):
            report = sim.step()[0]
            assert report.cg_converged
        runs[name] = sim.experiments[0].state.positions
    scale = np.ptp(runs["block_jacobi"], axis=0).max()
    np.testing.assert_allclose(runs["multigrid"], runs["block_jacobi"], atol=1e-7 * scale)
    assert np.array_equal(runs["multigrid"], runs["multigrid again"])


def test_a_step_smooths_the_system_itself_where_its_lumping_is_not_positive_definite(
    monkeypatch,
):
    """Lumping could in principle lower a diagonal block below positive definite; the step then
    smooths A itself and takes exactly the steps that smoothing A from the start takes."""

    def run() -> tuple:
        sim = _sheet("multigrid", tolerance=1e-6)
        iterations = [sim.step()[0].cg_iterations for _ in range(6)]
        return iterations, sim.experiments[0].state.positions.copy()

    smoothings = integrator._smoothings
    monkeypatch.setattr(integrator, "_smoothings", lambda evaluation: smoothings(evaluation)[1:])
    expected = run()
    monkeypatch.undo()
    lumped = Evaluation.smoothing_matrix
    # every block negated: the coarsest matrix has no Cholesky factor
    monkeypatch.setattr(Evaluation, "smoothing_matrix", lambda self, h: -lumped(self, h))
    fell_back = run()
    assert fell_back[0] == expected[0]
    assert np.array_equal(fell_back[1], expected[1])


def test_sweeps_in_either_layout_are_block_gauss_seidel(model, system):
    """A forward sweep in the pattern's layout and a backward one in the rows-last-first copy
    (backward_layout) each equal the dense block Gauss-Seidel sweep, within two parts (each
    reading the other's values from before the sweep)."""
    evaluation, h, _ = system
    pattern = model.pattern
    values = evaluation.matrix(h)
    A = pattern.matrix(values).toarray()
    n = pattern.vertex_count
    blocks = np.stack([A[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] for i in range(n)])
    inverse = np.linalg.inv(blocks)
    offset, indices = multigrid.backward_layout(pattern)
    stored = np.empty_like(values)
    multigrid._reverse_rows(pattern.indptr, offset, values, 9, stored)
    starts = np.array([0, n // 2, n])
    rng = np.random.default_rng(3)
    b, start = rng.normal(size=3 * n), rng.normal(size=3 * n)
    vertex = np.arange(3 * n) // 3
    for forward in (True, False):
        expected = start.copy()
        for lower, upper in zip(starts[:-1], starts[1:]):
            inside = (vertex >= lower) & (vertex < upper)
            rows = range(lower, upper) if forward else range(upper - 1, lower - 1, -1)
            for i in rows:
                source = np.where(inside, expected, start)
                row = A[3 * i : 3 * i + 3]
                rest = b[3 * i : 3 * i + 3] - row @ source + blocks[i] @ source[3 * i : 3 * i + 3]
                expected[3 * i : 3 * i + 3] = inverse[i] @ rest
        x = start.copy()
        layout = (pattern.indptr, pattern.indices, values) if forward else (offset, indices, stored)
        multigrid.gauss_seidel_serial(pattern.indptr, *layout, inverse, b, x, forward, starts)
        np.testing.assert_allclose(x, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())


def test_partition_cuts_a_level_into_equal_strips_by_its_size_alone():
    assert multigrid.partition(10201).tolist() == [0, 2550, 5100, 7651, 10201]
    assert multigrid.partition(2500).tolist() == [0, 1250, 2500]
    assert multigrid.partition(999).tolist() == [0, 999]
    assert multigrid.partition(7, part_rows=1).tolist() == [0, 2, 4, 5, 7]


@pytest.mark.skipif(
    numba.config.NUMBA_NUM_THREADS < 2, reason="numba may start one thread only in this process"
)
@pytest.mark.parametrize("bending", ["discrete_shells", "shape_operator"])
def test_a_step_is_the_same_on_one_thread_as_on_two(bending):
    """A sheet large enough for the smoother's four parts (4,096 vertices), forced to the
    multigrid, stepped on one thread and on two: the same numbers, bit for bit."""
    runs = []
    for threads in (1, 2):
        material = Material(5e3, 0.0, 1e-3, 0.0, bending)
        settings = Settings(time_step=1.0 / 60.0, preconditioner="multigrid")
        sim = Simulation(generators.sheet(1.0, 1.0, columns=64), {"a": material}, settings)
        sim.pin(0)
        sim.pin(63)
        sim.threads = threads
        for _ in range(4):
            sim.step()
        assert numba.get_num_threads() == threads
        state = sim.experiments[0].state
        runs.append((state.positions.copy(), state.velocities.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_blas_runs_on_one_thread_after_steps_that_call_it():
    """The coarsest level's Cholesky factor and block Jacobi's dot products call OpenBLAS; in a
    process set up as the entry points set it up (threads.configure()), both of the libraries the
    step loads (numpy's and scipy's) stay on one thread."""
    threads_module.configure()
    for preconditioner in ("multigrid", "block_jacobi"):
        settings = Settings(time_step=1.0 / 60.0, preconditioner=preconditioner)
        sim = Simulation(generators.sheet(1.0, 1.0, columns=21), {"a": Material()}, settings)
        sim.pin(0)
        sim.step()
    blas = threadpoolctl.threadpool_info()
    assert {info["internal_api"] for info in blas if info["user_api"] == "blas"} == {"openblas"}
    assert [info["num_threads"] for info in blas if info["user_api"] == "blas"] == [1, 1]


def test_auto_chooses_multigrid_only_for_large_stiff_systems():
    def blocks(n, ratio):
        return np.repeat(((1.0 + ratio) * np.eye(3))[None], n, axis=0)

    auto = Settings()
    large = integrator.MULTIGRID_MIN_VERTICES
    stiff = 2 * integrator.MULTIGRID_MIN_RATIO
    soft = 0.5 * integrator.MULTIGRID_MIN_RATIO
    assert integrator.uses_multigrid(auto, blocks(large, stiff), np.ones(large))
    assert not integrator.uses_multigrid(auto, blocks(large, soft), np.ones(large))
    assert not integrator.uses_multigrid(auto, blocks(large - 1, stiff), np.ones(large - 1))
    forced = dataclasses.replace(auto, preconditioner="multigrid")
    assert integrator.uses_multigrid(forced, blocks(10, 0.0), np.ones(10))
    never = dataclasses.replace(auto, preconditioner="block_jacobi")
    assert not integrator.uses_multigrid(never, blocks(large, stiff), np.ones(large))
    assert integrator.stiffness_ratio(blocks(5, 7.0), np.ones(5)) == pytest.approx(7.0)


def test_the_stiffness_ratio_is_np_medians_to_the_bit():
    """Its median by one partition (a tenth of np.median's time on a small sheet) gives
    np.median's value exactly, odd and even counts, and NaN where any value is."""
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 120, 121, 10_201):
        traces = rng.standard_normal((n, 3, 3)) * 10.0 ** rng.uniform(-4, 4, (n, 1, 1))
        masses = rng.uniform(0.1, 2.0, n)
        trace = traces[:, 0, 0] + traces[:, 1, 1] + traces[:, 2, 2]
        expected = float(np.median(trace / (3.0 * masses))) - 1.0
        assert integrator.stiffness_ratio(traces, masses) == expected
    traces[0, 0, 0] = np.nan
    assert np.isnan(integrator.stiffness_ratio(traces, masses))


def test_an_unknown_preconditioner_is_refused_with_the_choices():
    with pytest.raises(ParameterError, match="block_jacobi"):
        Settings(preconditioner="ilu")
