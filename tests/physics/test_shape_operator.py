"""Bending `shape_operator` (physics/terms/shape_operator.py): the compiled kernel against its
numpy twin, the plate's energy under uniform curvature on both triangulations, and a step with
either preconditioner. (Energy, gradient, rigid motions and the linearisation: test_terms.py.)"""

import numpy as np
import pytest

from its_sim_node.physics import Material, Settings, Simulation, generators, terms
from its_sim_node.physics.evaluation import helpers
from its_sim_node.physics.model import Model
from tests.oracles import plate_energy, plate_terms

TERM = terms.module(terms.BENDINGS, "shape_operator")


def test_the_kernel_is_its_numpy_twin():
    model = Model.build(generators.half_sphere(1.0))
    _, elements = helpers(model)
    rng = np.random.default_rng(3)
    x = np.array(model.rest_positions) + 0.03 * rng.standard_normal((model.vertex_count, 3))
    v = rng.standard_normal(x.shape)
    material = Material(bending_model="shape_operator", bending_stiffness=0.7, bending_damping=0.2)
    at = terms.At(model, elements, material, x, v, jacobian=True)
    force = np.zeros_like(x)
    (form,) = TERM.evaluate(at, force)
    coupling = TERM.coupling(model, material.poisson_ratio)
    q = coupling.dense()
    damping = 0.2 * np.asarray(model.hinge_weight)
    rest = np.asarray(model.hinge_rest_angle)
    twin = plate_terms(x, v, np.asarray(model.hinges), rest, q, coupling.diagonal, 0.7, damping)
    expected = np.zeros_like(x)
    np.add.at(expected, np.asarray(model.hinges), twin.force)
    np.testing.assert_allclose(force, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(form.s_k, twin.stiffness, rtol=1e-13)
    np.testing.assert_allclose(form.s_c, twin.damping, rtol=1e-13)
    energy = TERM.energy(at)
    assert energy == pytest.approx(plate_energy(x, np.asarray(model.hinges), rest, q, 0.7), 1e-12)


def _curvature_energy_ratio(columns: int, diagonal: str, curvature) -> float:
    """The term's energy of a flat sheet bent to z = x^T K x / 2 (small), over the plate's
    D/2 [nu tr(K)^2 + (1 - nu) tr(K^2)] A."""
    model = Model.build(generators.sheet(1.0, 1.0, columns=columns, diagonal=diagonal))
    _, elements = helpers(model)
    nu, eps = 0.3, 1e-4
    k = np.array(curvature, float)
    x = np.array(model.rest_positions)
    r = x[:, :2] - 0.5
    x[:, 2] = 0.5 * eps * np.einsum("ni,ij,nj->n", r, k, r)
    material = Material(bending_model="shape_operator", bending_stiffness=1.0, poisson_ratio=nu)
    energy = TERM.energy(terms.At(model, elements, material, np.ascontiguousarray(x)))
    plate = 0.5 * (nu * np.trace(k) ** 2 + (1 - nu) * np.trace(k @ k)) * eps**2
    return energy / plate


@pytest.mark.parametrize("diagonal", ["right", "alternate"])
def test_uniform_curvature_has_the_plates_energy_with_its_poisson_ratio(diagonal):
    """Exact for twist (no boundary edge carries it); cylindrical, spherical and saddle bending
    within the free edges' relaxation, a layer of one triangle that halves with the cell."""
    assert _curvature_energy_ratio(21, diagonal, [[0, 1], [1, 0]]) == pytest.approx(1.0, abs=1e-5)
    for curvature in ([[1, 0], [0, 0]], [[1, 0], [0, 1]], [[1, 0], [0, -1]]):
        coarse = 1.0 - _curvature_energy_ratio(21, diagonal, curvature)
        fine = 1.0 - _curvature_energy_ratio(41, diagonal, curvature)
        assert 0.0 < fine < 0.05 and fine == pytest.approx(coarse / 2, rel=0.1), curvature


@pytest.mark.parametrize("preconditioner", ["block_jacobi", "multigrid"])
def test_a_curved_shell_steps_with_either_preconditioner(preconditioner):
    material = Material(
        membrane_model="stvk",
        bending_model="shape_operator",
        bending_stiffness=Material(thickness=2e-3).plate_rigidity,
        thickness=2e-3,
        bending_damping=0.0,
    )
    sim = Simulation(
        generators.half_sphere(0.5, rings=6),
        {"e": material},
        Settings(time_step=1 / 60, preconditioner=preconditioner, cg_max_iterations=5000),
    )
    sim.pin(0)
    for _ in range(5):
        (report,) = sim.step()
        assert report.cg_converged and not report.diverged
    assert np.isfinite(sim.experiments[0].state.positions).all()


def test_mid_edge_slopes_give_a_quadratics_hessian_on_any_triangle():
    """Morley's curvature: the slopes across the edges' midpoints of a quadratic that vanishes
    at the corners give back its Hessian, whatever the triangle's shape."""
    rng = np.random.default_rng(5)
    corners = rng.uniform(-1.0, 1.0, (20, 3, 2))
    hessian = rng.standard_normal((20, 3))  # K_xx, K_yy, K_xy
    k = np.stack(
        [
            np.stack([hessian[:, 0], hessian[:, 2]], 1),
            np.stack([hessian[:, 2], hessian[:, 1]], 1),
        ],
        1,
    )
    # the quadratic's linear part that makes it vanish at the corners
    values = -0.5 * np.einsum("mki,mij,mkj->mk", corners, k, corners)
    plane = np.linalg.solve(np.concatenate([corners, np.ones((20, 3, 1))], 2), values[..., None])[
        ..., 0
    ]
    slopes = np.empty((20, 3))
    for edge in range(3):
        a, b = corners[:, (edge + 1) % 3], corners[:, (edge + 2) % 3]
        middle, along = 0.5 * (a + b), b - a
        normal = np.stack([along[:, 1], -along[:, 0]], 1) / np.linalg.norm(along, axis=1)[:, None]
        inward = np.einsum("mc,mc->m", normal, corners[:, edge] - middle) > 0
        normal[inward] *= -1.0
        gradient = np.einsum("mij,mj->mi", k, middle) + plane[:, :2]
        slopes[:, edge] = np.einsum("mc,mc->m", gradient, normal)
    curvature = TERM._slope_curvature(corners)
    np.testing.assert_allclose(np.einsum("mkl,ml->mk", curvature, slopes), hessian, atol=1e-9)


def test_a_triangle_pinned_at_its_corners_is_rigid_and_the_forces_are_its_energys_gradient():
    """Two pinned rows make the triangles between them rigid: the hinges along the second row
    clamp (more energy for the same bent shape), and the forces stay -dE/dx."""
    model = Model.build(generators.sheet(1.0, 0.5, columns=5, rows=4))
    _, elements = helpers(model)
    material = Material(bending_model="shape_operator", bending_stiffness=1.0, poisson_ratio=0.3)
    x = np.array(model.rest_positions)
    x[:, 2] = 0.2 * x[:, 1] ** 2 + 0.05 * np.sin(3.0 * x[:, 0])
    pinned = np.asarray(model.rest_positions)[:, 1] < 0.2  # rows 0 and 1
    x[pinned, 2] = 0.0

    def at(shape, which):
        return terms.At(
            model, elements, material, np.ascontiguousarray(shape), np.zeros_like(x), pinned=which
        )

    assert TERM.energy(at(x, pinned)) > TERM.energy(at(x, None))
    force = np.zeros_like(x)
    TERM.evaluate(at(x, pinned), force)
    eps = 1e-6
    for vertex in np.flatnonzero(~pinned)[:6]:
        for k in range(3):
            up, down = x.copy(), x.copy()
            up[vertex, k] += eps
            down[vertex, k] -= eps
            gradient = (TERM.energy(at(up, pinned)) - TERM.energy(at(down, pinned))) / (2 * eps)
            assert force[vertex, k] == pytest.approx(-gradient, rel=1e-5, abs=1e-9)
