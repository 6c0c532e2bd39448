"""Time integration: exact discrete sequences, constraints, equilibrium, save/restore."""

import numpy as np
import pytest
import scipy.optimize

from its_sim_node.physics import Material, Settings, Simulation, generators
from oracles import discrete_shell_energy, discrete_shell_terms, spring_terms
from its_sim_node.physics.mesh import Mesh, triangle_areas
from its_sim_node.physics.model import Model

G = np.array([0.0, 0.0, -9.81])


def _sheet_sim(columns=5, integrator_name="implicit", **material):
    mesh = generators.sheet(1.0, 1.0, columns=columns)
    settings = Settings(
        time_step=0.01,
        integrator=integrator_name,
        adaptive=False,
        cg_tolerance=1e-12,
        cg_max_iterations=2000,
    )
    return Simulation(mesh, {"a": Material(**material)}, settings)


# Explicit Euler is exact up to rounding given a material it is stable for (otherwise it
# amplifies the rounding noise of the elastic forces); implicit up to the CG tolerance.
@pytest.mark.parametrize(
    "name, material, offset, rtol",
    [
        (
            "explicit",
            dict(
                membrane_stiffness=10.0,
                membrane_damping=0.01,
                bending_stiffness=1e-3,
                bending_damping=0.0,
            ),
            -1,
            1e-12,
        ),
        (
            "implicit",
            dict(membrane_stiffness=1e4, membrane_damping=1.0, bending_stiffness=1.0),
            1,
            1e-8,
        ),
    ],
)
def test_free_fall_follows_the_exact_discrete_euler_sequence(name, material, offset, rtol):
    sim = _sheet_sim(integrator_name=name, **material)
    h = sim.settings.time_step
    x0 = np.array(sim.model.rest_positions)
    for n in range(1, 31):
        sim.step()
        state = sim.experiments[0].state
        # explicit: x_n = x0 + h^2 g n(n-1)/2; implicit: x_n = x0 + h^2 g n(n+1)/2; v_n = n h g
        np.testing.assert_allclose(
            state.velocities, np.tile(n * h * G, (25, 1)), rtol=rtol, atol=1e-15
        )
        np.testing.assert_allclose(
            state.positions, x0 + h * h * G * n * (n + offset) / 2, rtol=rtol, atol=1e-15
        )


@pytest.mark.parametrize("name", ["explicit", "implicit"])
def test_constrained_vertices_move_only_along_free_directions(name):
    sim = _sheet_sim(columns=7, integrator_name=name, bending_stiffness=0.5)
    sim.set_settings(time_step=0.001 if name == "explicit" else 0.01)
    sim.pin(0)  # fully pinned
    sim.pin(6, 7)
    sim.pin(42, 1 | 2)  # only z free
    sim.pin(48, 4)  # x and y free
    sim.pin(24, 2)  # y removed
    start = sim.experiments[0].state.positions.copy()
    for _ in range(40):
        sim.step()
    x = sim.experiments[0].state.positions
    moved = x - start
    np.testing.assert_array_equal(moved[[0, 6]], 0.0)
    np.testing.assert_array_equal(moved[42, :2], 0.0)
    assert abs(moved[42, 2]) > 1e-3
    assert moved[48, 2] == 0.0 and np.abs(moved[48, :2]).max() > 1e-6
    assert moved[24, 1] == 0.0 and abs(moved[24, 2]) > 1e-3
    assert np.isfinite(x).all()


def _potential(model, material, masses, pinned, x_pinned):
    free = np.setdiff1d(np.arange(model.vertex_count), pinned)

    def energy_and_gradient(y):
        x = np.empty((model.vertex_count, 3))
        x[pinned] = x_pinned
        x[free] = y.reshape(-1, 3)
        zero = np.zeros_like(x)
        membrane = spring_terms(
            x,
            zero,
            model.edges,
            model.edge_rest_length,
            material.membrane_stiffness,
            0.0,
            jacobian=False,
        )
        shells = discrete_shell_terms(
            x,
            zero,
            model.hinges,
            model.hinge_rest_angle,
            model.hinge_weight,
            material.bending_stiffness,
            0.0,
            jacobian=False,
        )
        force = masses[:, None] * G
        np.add.at(force, model.edges[:, 0], membrane.force)
        np.add.at(force, model.edges[:, 1], -membrane.force)
        np.add.at(force, model.hinges.reshape(-1), shells.force.reshape(-1, 3))
        length = np.linalg.norm(x[model.edges[:, 0]] - x[model.edges[:, 1]], axis=1)
        energy = (
            0.5 * material.membrane_stiffness * np.sum((length - model.edge_rest_length) ** 2)
            + discrete_shell_energy(
                x,
                model.hinges,
                model.hinge_rest_angle,
                model.hinge_weight,
                material.bending_stiffness,
            )
            - np.sum(masses * (x @ G))
        )
        return energy, -force[free].reshape(-1)

    return free, energy_and_gradient


def test_hanging_sheet_settles_to_the_static_equilibrium():
    material = Material(
        membrane_stiffness=500.0, membrane_damping=2.0, bending_stiffness=0.05, bending_damping=0.01
    )
    sim = Simulation(
        generators.sheet(1.0, 1.0, columns=6),
        {"a": material},
        Settings(time_step=0.1, adaptive=False, cg_tolerance=1e-10),
    )
    pinned = np.array([0, 5])
    for v in pinned:
        sim.pin(int(v))
    # backward Euler's numerical damping stops the swing within 80 s of simulated time
    for _ in range(800):
        sim.step()
    x_sim = sim.experiments[0].state.positions
    model = sim.model
    free, fun = _potential(model, material, model.masses(1.0), pinned, x_sim[pinned])
    start = x_sim[free].reshape(-1)
    solution = scipy.optimize.minimize(
        fun,
        start,
        jac=True,
        method="L-BFGS-B",
        options={"gtol": 1e-12, "ftol": 1e-15, "maxiter": 10000},
    )
    x_static = solution.x.reshape(-1, 3)
    assert np.abs(x_sim[free] - x_static).max() < 1e-5
    # and the equilibrium is a real sag, not the rest shape
    assert x_sim[:, 2].min() < -0.05
    # residual force at the simulated state is tiny compared to the weight
    _, gradient = fun(start)
    assert np.abs(gradient).max() < 1e-4 * 9.81 / 36


def _equilateral_strip(columns: int, radius: float, length: float):
    """A flat equilateral lattice whose straight rows run along x, sized to roll onto half a
    cylinder of the given radius about the x axis: (mesh, rolled positions).

    The rows lie on the cylinder's straight generators, so rolling it bends it without folds
    across any edge other than those the curvature makes."""
    H = np.pi * radius / (columns - 1)
    a = 2 * H / np.sqrt(3)
    rows = int(length / a) + 1
    c, r = np.meshgrid(np.arange(columns), np.arange(rows), indexing="ij")
    flat = np.column_stack([((r + 0.5 * (c % 2)) * a).ravel(), (c * H).ravel(), np.zeros(c.size)])
    index = lambda col, row: col * rows + row
    triangles = []
    for col in range(columns - 1):
        for row in range(rows - 1):
            if col % 2 == 0:
                triangles += [
                    (index(col, row), index(col, row + 1), index(col + 1, row)),
                    (index(col, row + 1), index(col + 1, row + 1), index(col + 1, row)),
                ]
            else:
                triangles += [
                    (index(col, row), index(col + 1, row + 1), index(col + 1, row)),
                    (index(col, row), index(col, row + 1), index(col + 1, row + 1)),
                ]
    phi = flat[:, 1] / radius
    rolled = np.column_stack([flat[:, 0], radius * np.cos(phi), radius * np.sin(phi)])
    return Mesh(flat, np.array(triangles)), rolled


@pytest.mark.parametrize("columns, tolerance", [(40, 0.03), (80, 0.015)])
def test_discrete_shell_energy_of_a_cylinder_matches_the_continuum(columns, tolerance):
    """A flat equilateral strip rolled to radius R: sum k_b theta^2 |e|/h_e with k_b = D/6
    approaches the plate energy D/2 * A / R^2; the error is the strip's boundary hinges,
    O(1/columns) (docs/physics.md derives the calibration)."""
    radius, D = 0.5, 2.0
    mesh, rolled = _equilateral_strip(columns, radius, 1.0)
    model = Model.build(mesh)
    energy = discrete_shell_energy(
        rolled, model.hinges, model.hinge_rest_angle, model.hinge_weight, D / 6.0
    )
    continuum = 0.5 * D * triangle_areas(mesh.positions, mesh.triangles).sum() / radius**2
    assert energy == pytest.approx(continuum, rel=tolerance)
    assert energy < continuum  # the missing boundary hinges can only lower it
