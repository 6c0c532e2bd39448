"""The Discrete Shells calibration and the cantilever validation (docs/benchmarks/accuracy.md)."""

import numpy as np
import pytest

from its_sim_node.physics import Mesh, Model, generators
from its_sim_node.validation import cantilever
from oracles import discrete_shell_energy
from its_sim_node.physics.statics import curvature_tensor, plate_bending_stiffness


def _equilateral(rows: int, columns: int) -> Model:
    """A patch of equilateral triangles (side 1), odd rows shifted by half a side."""
    height = np.sqrt(3.0) / 2.0
    positions = [(j + 0.5 * (i % 2), i * height, 0.0) for i in range(rows) for j in range(columns)]
    triangles = []
    for i in range(rows - 1):
        for j in range(columns - 1):
            a, b = i * columns + j, i * columns + j + 1
            c, d = a + columns, b + columns
            triangles += [(a, b, d), (a, d, c)] if i % 2 else [(a, b, c), (b, d, c)]
    return Model.build(Mesh(np.array(positions), np.array(triangles)))


def _bent(model: Model, k) -> np.ndarray:
    x = np.array(model.rest_positions)
    p = x[:, :2] - x[:, :2].mean(axis=0)
    x[:, 2] = 0.5 * k[0] * p[:, 0] ** 2 + 0.5 * k[1] * p[:, 1] ** 2 + k[2] * p[:, 0] * p[:, 1]
    return x


def test_the_tensor_predicts_the_energy_of_a_small_uniform_curvature():
    model = Model.build(generators.sheet(1.0, 0.6, columns=15, rows=9))
    tensor = curvature_tensor(model)
    rng = np.random.default_rng(3)
    for _ in range(5):
        k = 1e-3 * rng.standard_normal(3)
        energy = discrete_shell_energy(
            _bent(model, k), model.hinges, model.hinge_rest_angle, model.hinge_weight, 1.0
        )
        assert energy == pytest.approx(k @ tensor @ k, rel=1e-4)


def test_on_equilateral_meshes_kb_is_d_over_6_with_nu_minus_one_third():
    """The plate energy D/2 [kxx^2 + kyy^2 + 2 nu kxx kyy + 2 (1 - nu) kxy^2] per area with
    D = 6 k_b and nu = -1/3, i.e. S / A = 3 [[1, -1/3, 0], [-1/3, 1, 0], [0, 0, 8/3]]: isotropic,
    up to the patch's boundary (its three edge directions are not equally often interior)."""
    model = _equilateral(41, 41)
    hinge_area = 0.0
    x = model.rest_positions
    for i, j, a, b in model.hinges:
        for c in (a, b):
            hinge_area += 0.5 * abs(np.cross(x[j] - x[i], x[c] - x[i])[2]) / 3.0
    per_area = curvature_tensor(model) / hinge_area
    expected = 3.0 * np.array([[1, -1 / 3, 0], [-1 / 3, 1, 0], [0, 0, 8 / 3]])
    np.testing.assert_allclose(per_area, expected, rtol=0.02, atol=0.03)


def test_the_plate_calibration_gives_d_over_6_on_equilateral_meshes_and_ignores_curving():
    """plate_bending_stiffness: D/6 on the equilateral patch; about the same on a right-triangle
    grid flat and rolled onto a cylinder (the unfolded hinges differ only by the chords being
    shorter than the arcs), and there the mean over directions of the tensor's cylindrical
    bending."""
    assert plate_bending_stiffness(_equilateral(21, 21), 6.0) == pytest.approx(1.0, rel=1e-12)
    flat = Model.build(generators.sheet(1.0, 0.5, columns=21, rows=11))
    x = np.array(flat.rest_positions)
    radius = 0.4
    rolled = np.stack(
        [radius * np.sin(x[:, 1] / radius), x[:, 0], radius * (1 - np.cos(x[:, 1] / radius))], 1
    )
    curved = Model.build(Mesh(rolled, flat.triangles))
    k_flat = plate_bending_stiffness(flat, 1.0)
    assert plate_bending_stiffness(curved, 1.0) == pytest.approx(k_flat, rel=1e-4)
    s = curvature_tensor(flat)
    edges = np.linalg.norm(x[flat.hinges[:, 1]] - x[flat.hinges[:, 0]], axis=1)
    hinge_area = float(np.sum(edges**2 / flat.hinge_weight))  # sum of (A_1 + A_2) / 3
    mean = (3 * s[0, 0] + 3 * s[1, 1] + 2 * s[0, 1] + s[2, 2]) / 8
    assert k_flat * mean == pytest.approx(0.5 * hinge_area, rel=1e-6)


def test_the_calibration_depends_on_the_triangulation():
    # the right-triangle strip's k_b differs with the cell's aspect ratio
    assert cantilever.calibrated_bending(20, 2) != pytest.approx(
        cantilever.calibrated_bending(40, 2), rel=0.1
    )


@pytest.mark.parametrize("columns, rows", [(40, 1), (40, 2), (40, 4)])
def test_small_deflection_within_5_percent_of_euler_bernoulli(columns, rows):
    ratio = cantilever.small_deflection_ratio(columns, rows + 1)
    assert ratio == pytest.approx(1.0, abs=0.05)


def test_large_deflection_within_5_percent_of_sze_liu_lo():
    for fraction, tip in cantilever.large_deflection(40, 2).items():
        u, w = cantilever.SZE[fraction]
        assert tip.shortening == pytest.approx(u, rel=0.05)
        assert tip.deflection == pytest.approx(w, rel=0.05)


def test_spring_bending_has_no_stiffness_against_a_small_deflection():
    """The thesis's bending springs on the flat strip: a milli-newton folds it (Euler-Bernoulli
    says 3.3 mm), whatever the spring constant."""
    (tip,) = cantilever.tip_path(
        40,
        2,
        [1e-3],
        bending_model="spring",
        bending_stiffness=1e5,
        tolerance=1e-6,
        max_iterations=3000,
    )
    assert tip.deflection > 100 * 1e-3 * cantilever.LENGTH**3 / (3 * cantilever.EI)
