"""Experiments stepped together: contacts, drag, pins, adaptive steps, parameter changes,
determinism, the work skipped when a scene does not need it, and errors for bad requests."""

import numpy as np
import pytest

from its_sim_node.physics import (
    Bounds,
    ControlError,
    Cube,
    Material,
    ParameterError,
    Settings,
    Simulation,
    Sphere,
    generators,
)
from its_sim_node.physics import contacts as contact_module
from its_sim_node.physics import integrator as integrator_module
from its_sim_node.physics import threads as threads_module
from its_sim_node.physics.contacts import penetration_depth
from its_sim_node.scene.session import Session
from its_sim_node.scene.spec import SCENES_DIR
from layering import run_without_ros

SOFT = Material(
    membrane_stiffness=2e3, membrane_damping=1.0, bending_stiffness=0.05, bending_damping=0.01
)


def _sheet(columns=9, **settings):
    mesh = generators.sheet(1.0, 1.0, columns=columns).transformed(translation=(-0.5, -0.5, 0.5))
    return Simulation(
        mesh,
        {"shells": SOFT, "springs": Material(2e3, 1.0, 20.0, 0.1, "spring")},
        Settings(time_step=0.01, **settings),
        colliders=[Sphere("ball", (0, 0, 0), 0.3)],
        bounds=Bounds((-2, -2, -0.5), (2, 2, 3)),
    )


def test_sheet_drapes_over_sphere_without_penetrating():
    sim = _sheet()
    for _ in range(120):
        sim.step()
    for experiment in sim.experiments:
        x = experiment.state.positions
        assert penetration_depth(x, sim.colliders, sim.bounds) < 1e-9
        assert experiment.state.contacts.count > 0
        # the centre rests on top of the ball, the corners hang below its top
        assert np.linalg.norm(x[40]) == pytest.approx(0.3, abs=1e-6)
        assert x[[0, 8, 72, 80], 2].max() < 0.25


def test_floor_holds_and_a_drag_pulls_a_vertex_off_it():
    sim = _sheet()
    sim.set_collider("ball", enabled=False)
    for _ in range(150):
        sim.step()
    x = sim.experiments[0].state.positions
    assert x[:, 2].min() >= -0.5 and np.allclose(x[:, 2], -0.5, atol=1e-6)
    on_floor = sim.experiments[0].state.contacts.count
    assert on_floor == sim.model.vertex_count
    sim.grab(40, x[40] + [0, 0, 0.5], stiffness=200.0)
    for _ in range(60):
        sim.step()
    for experiment in sim.experiments:
        assert experiment.state.positions[40, 2] > -0.3
        assert 40 not in experiment.state.contacts.vertex


def test_an_impact_adds_no_energy():
    """The demo's stiff cylinder (membrane 1e5 N/m) falls onto the floor under backward Euler:
    the vertices that go in are landed on it within the step's solve, not projected there after
    it, which stretched the stiff springs around them (the mechanical energy went from 5.8 J to
    61 J at the impact). Now it rises at most a fifth above its value before the impact and
    falls after it. (BDF2's steps are still projected: integrator.BDF2.position_step.)"""
    session = Session.of(SCENES_DIR / "cylinder_drop.yaml")
    sim = session.sim
    stiff = sim.experiment_index("stiff")
    energies, touched = [], None
    for frame in range(45):
        session.advance()
        state = sim.experiments[stiff].state
        energies.append(
            integrator_module.mechanical_energy(
                sim.model,
                sim.experiments[stiff].material,
                sim.settings,
                sim.control(stiff),
                state.positions,
                state.velocities,
            )
        )
        if touched is None and state.contacts.count:
            touched = frame
    assert touched is not None, "the cylinder never reached the floor"
    before = energies[touched - 1]
    assert max(energies[touched:]) < 1.2 * before, (before, max(energies[touched:]))
    assert energies[-1] < 0.7 * before  # the impact and the damping took energy out


def test_cube_collider_stops_a_falling_dome():
    dome = generators.half_sphere(0.3, rings=5).transformed(translation=(0, 0, 0.4))
    sim = Simulation(
        dome, {"a": SOFT}, Settings(time_step=0.01), colliders=[Cube("block", (0, 0, 0), 0.2)]
    )
    for _ in range(150):
        sim.step()
    state = sim.experiments[0].state
    assert penetration_depth(state.positions, sim.colliders, None) < 1e-9
    # it comes to rest on the cube (nothing else holds it) with its pole above the top face
    assert state.contacts.count > 0 and state.positions[0, 2] > 0.2
    assert np.abs(state.velocities.mean(axis=0)).max() < 0.05


def test_a_restored_drag_is_moved_in_the_experiment_it_was_grabbed_in():
    """The grabbing experiment is part of the drag a snapshot keeps: restored over a drag
    grabbed elsewhere, or into a simulation that never grabbed, a move without an experiment
    is still given in its frame."""
    sim = _sheet()
    for index in (0, 1):  # both experiments' states apart, so their frames differ
        sim.experiments[index].state.positions[4] += (0.0, 0.0, 0.1 * index)
    sim.grab(4, (0.0, 0.0, 1.0), experiment="springs")
    grabbed = sim.save()
    sim.grab(4, (0.0, 0.0, 1.0), experiment="shells")
    fresh = _sheet()
    for restored in (sim, fresh):
        restored.restore(grabbed)
        assert restored.drag_experiment == 1
        restored.move_drag((0.1, 0.2, 0.9))
        np.testing.assert_allclose(restored.control(1).drag_target, (0.1, 0.2, 0.9), atol=1e-12)
        assert not np.allclose(restored.control(0).drag_target, (0.1, 0.2, 0.9))


def test_drag_moves_the_vertex_toward_the_target_in_every_experiment():
    sim = _sheet()
    sim.set_collider("ball", enabled=False)
    sim.set_settings(gravity=(0, 0, 0))
    start = [e.state.positions[0].copy() for e in sim.experiments]
    offset = np.array([0.0, 0.0, 0.4])
    sim.grab(0, start[1] + offset, experiment="springs", stiffness=100.0)
    for _ in range(100):
        sim.step()
    for experiment, x0 in zip(sim.experiments, start):
        moved = experiment.state.positions[0] - x0
        assert moved @ offset / (offset @ offset) > 0.5  # well on its way, same offset
    sim.move_drag(start[1] + 2 * offset)
    for _ in range(100):
        sim.step()
    assert all(e.state.positions[0, 2] - x0[2] > 0.5 for e, x0 in zip(sim.experiments, start))
    sim.release()
    assert sim.drag is None


def test_parameter_and_integrator_changes_do_not_jump():
    sim = _sheet(adaptive=True)
    sim.set_collider("ball", enabled=False)
    for _ in range(30):
        sim.step()

    def largest_frame_motion():
        before = sim.experiments[0].state.positions.copy()
        sim.step()
        return np.abs(sim.experiments[0].state.positions - before).max()

    usual = largest_frame_motion()
    sim.set_material("shells", membrane_stiffness=8e3, bending_stiffness=0.5)
    sim.set_settings(total_mass=2.0, gravity=(0, 0, -5.0))
    assert largest_frame_motion() < 2 * usual
    sim.set_settings(integrator="explicit", time_step=0.0005)
    assert largest_frame_motion() < usual
    sim.set_settings(integrator="implicit", time_step=0.01)
    assert largest_frame_motion() < 2 * usual
    assert all(np.isfinite(e.state.positions).all() for e in sim.experiments)


def test_save_restore_continues_bit_for_bit_and_reset_returns_to_rest():
    sim = _sheet()
    sim.pin(3)
    for _ in range(20):
        sim.step()
    snapshot = sim.save()
    for _ in range(15):
        sim.step()
    first = [e.state.positions.copy() for e in sim.experiments]
    sim.restore(snapshot)
    for _ in range(15):
        sim.step()
    for experiment, x in zip(sim.experiments, first):
        np.testing.assert_array_equal(experiment.state.positions, x)
    sim.reset()
    assert sim.pins == {}
    for experiment in sim.experiments:
        np.testing.assert_array_equal(experiment.state.positions, sim.model.rest_positions)
        assert experiment.state.time == 0.0 and experiment.state.frame == 0


def test_experiments_give_the_same_numbers_side_by_side_and_alone_on_any_threads():
    """Two experiments stepped together (side by side where the process has two cores) with
    threads 1, 2 and None, and each stepped alone in a simulation of its own on one and on two
    threads: the same positions and velocities, bit for bit."""
    assert threads_module.configure()  # as the simulation node: side by side where it can
    materials = {"shells": SOFT, "springs": Material(2e3, 1.0, 20.0, 0.1, "spring")}

    def run(experiments, threads):
        mesh = generators.sheet(1.0, 1.0, columns=9)
        sim = Simulation(mesh, experiments, Settings(time_step=0.01))
        sim.pin(0)
        sim.threads = threads
        for _ in range(5):
            sim.step()
        return [(e.state.positions.copy(), e.state.velocities.copy()) for e in sim.experiments]

    together = [run(materials, threads) for threads in (1, 2, None)]
    for threads in (1, 2):
        alone = [run({name: m}, threads)[0] for name, m in materials.items()]
        together.append(alone)
    for other in together[1:]:
        for (x, v), (y, w) in zip(together[0], other):
            assert np.array_equal(x, y) and np.array_equal(v, w)


def test_a_step_leaves_the_model_unchanged():
    sim = _sheet()
    model = sim.model
    copies = {
        name: np.array(getattr(model, name))
        for name in (
            "rest_positions",
            "edges",
            "edge_rest_length",
            "hinges",
            "hinge_rest_angle",
            "hinge_weight",
            "mass_fraction",
        )
    }
    for _ in range(5):
        sim.step()
    for name, value in copies.items():
        np.testing.assert_array_equal(getattr(model, name), value)
        assert not getattr(model, name).flags.writeable


def test_adaptive_step_cuts_an_explicit_stiff_step_and_regrows():
    sim = Simulation(
        generators.sheet(columns=7),
        {"a": Material(5e3, 0.5, 0.0, 0.0)},
        Settings(
            time_step=0.005, integrator="explicit", max_velocity_change=0.5, min_time_step=1e-6
        ),
    )
    sim.pin(0)
    sim.pin(6)
    rejected = 0
    for _ in range(60):
        rejected += sim.step()[0].rejected_step_count
    state = sim.experiments[0].state
    assert rejected > 0 and state.time_step < 0.005
    assert np.isfinite(state.positions).all()
    assert state.time == pytest.approx(60 * 0.005)


def test_divergence_is_reported_never_a_silent_nan():
    sim = Simulation(
        generators.sheet(columns=7),
        {"a": Material(1e6, 0.0, 0.0, 0.0)},
        Settings(time_step=0.01, integrator="explicit", min_time_step=0.005),
    )
    sim.pin(0)
    diverged = False
    for _ in range(200):
        diverged |= sim.step()[0].diverged
        assert np.isfinite(sim.experiments[0].state.positions).all()
    assert diverged


@pytest.mark.parametrize("shape", sorted(generators.GENERATORS))
@pytest.mark.parametrize("integrator_name", ["implicit", "explicit"])
def test_no_nan_in_any_shape_with_every_collider(shape, integrator_name):
    rng = np.random.default_rng(5)
    mesh = generators.GENERATORS[shape]()
    mesh = mesh.transformed(translation=-mesh.positions.mean(axis=0))
    extent = float(np.ptp(mesh.positions, axis=0).max())
    scale = min(1.0, 1.5 / extent)  # the roof panel's default is 50 m long: among the colliders
    mesh = type(mesh)(
        scale * mesh.positions + [0, 0, 0.6] + rng.normal(scale=0.01, size=mesh.positions.shape),
        mesh.triangles,
    )
    sim = Simulation(
        mesh,
        {"shells": SOFT, "springs": Material(2e3, 1.0, 20.0, 0.1, "spring")},
        Settings(
            time_step=0.01 if integrator_name == "implicit" else 0.002,
            integrator=integrator_name,
            min_time_step=2e-5,
        ),
        colliders=[
            Sphere("s1", (0.2, 0, 0), 0.25),
            Sphere("s2", (-0.4, 0, -0.2), 0.2),
            Cube("c", (0, 0.3, 0), 0.2),
        ],
        bounds=Bounds((-3, -3, -0.6), (3, 3, 3)),
    )
    sim.pin(0)
    sim.grab(mesh.vertex_count // 2, [0, 0, 1.5], stiffness=50.0)
    for _ in range(25):
        sim.step()
    for experiment in sim.experiments:
        assert np.isfinite(experiment.state.positions).all()
        assert np.isfinite(experiment.state.velocities).all()
        forces = sim.forces(experiment.name)
        assert np.isfinite(forces.total).all()


def test_work_a_scene_does_not_need_is_skipped(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("called although the scene does not need it")

    mesh = generators.sheet(columns=5)
    sim = Simulation(
        mesh,
        {"flat": Material(bending_stiffness=0.0, bending_damping=0.0)},
        Settings(integrator="explicit", time_step=0.001),
    )
    monkeypatch.setattr(contact_module, "resolve", forbidden)
    monkeypatch.setattr(integrator_module.kernels, "hinge_forces", forbidden)
    monkeypatch.setattr(integrator_module.kernels, "add_spring_system", forbidden)
    monkeypatch.setattr(integrator_module.Evaluation, "system", forbidden)
    monkeypatch.setattr(integrator_module.ForceBreakdown, "__init__", forbidden)
    sim.step()


def test_the_forces_of_several_experiments_are_each_ones_own_in_the_order_asked():
    materials = {name: Material(bending_stiffness=k) for name, k in (("a", 0.0), ("b", 5e-3))}
    apart, together = (
        Simulation(generators.sheet(columns=9), materials, Settings()) for _ in range(2)
    )
    for sim in (apart, together):
        sim.pin(0)
        for _ in range(3):
            sim.step()
    one_by_one = [apart.forces(key) for key in ("b", 0)]
    for alone, side_by_side in zip(one_by_one, together.forces_of(["b", 0])):
        for part in ("membrane", "bending", "total"):
            assert np.array_equal(getattr(alone, part), getattr(side_by_side, part))
    assert not np.array_equal(one_by_one[0].bending, one_by_one[1].bending)
    assert together.forces_of([]) == []
    with pytest.raises(ControlError, match="unknown experiment 'c'"):
        together.forces_of(["a", "c"])


def test_force_breakdown_sums_to_total_without_gravity_and_drag():
    sim = _sheet()
    sim.set_settings(gravity=(0, 0, 0))
    for _ in range(10):
        sim.step()
    sim.experiments[0].state.velocities[:] = 0.0
    parts = sim.forces(0)
    np.testing.assert_allclose(parts.membrane + parts.bending, parts.total, atol=1e-9)


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda s: s.pin(999), ControlError, r"vertex 999 does not exist; allowed 0\.\.80"),
        (lambda s: s.pin(3, 9), ControlError, r"dof mask 9 invalid; allowed 1\.\.7"),
        (lambda s: s.unpin(3), ControlError, r"vertex 3 is not pinned"),
        (lambda s: s.grab(2, [0, float("nan"), 0]), ControlError, r"must be finite"),
        (lambda s: s.grab(2, [0, 0, 0], stiffness=-5), ControlError, r"drag stiffness = -5"),
        (lambda s: s.move_drag([0, 0, 1]), ControlError, r"no vertex is being dragged"),
        (
            lambda s: s.set_material("nope", membrane_stiffness=1),
            ControlError,
            r"unknown experiment 'nope'; experiments: shells, springs",
        ),
        (
            lambda s: s.set_material(0, membrane_stiffness=-1.0),
            ParameterError,
            r"membrane_stiffness = -1 N/m; must be >= 0 and <= 1e\+11",
        ),
        (
            lambda s: s.set_material(0, bending_model="fancy"),
            ParameterError,
            r"bending_model = 'fancy'; allowed: spring, discrete_shells",
        ),
        (lambda s: s.set_settings(time_step=float("nan")), ParameterError, r"time_step = nan s"),
        (lambda s: s.set_settings(warp=2), ParameterError, r"unknown settings parameter 'warp'"),
        (lambda s: s.set_collider("moon", enabled=False), ControlError, r"unknown collider 'moon'"),
    ],
)
def test_bad_requests_raise_clear_errors_and_change_nothing(call, error, message):
    sim = _sheet()
    sim.step()
    before = sim.save()
    with pytest.raises(error, match=message):
        call(sim)
    after = sim.save()
    assert after.materials == before.materials and after.settings == before.settings
    assert after.pins == before.pins and after.drag == before.drag


def test_physics_core_imports_nothing_from_ros_mcap_or_rerun():
    run_without_ros(
        "import its_sim_node.physics\n"
        "from its_sim_node.physics import generators, Simulation, Material\n"
        "sim = Simulation(generators.sheet(columns=4), {'a': Material()})\n"
        "sim.step()\n"
    )


def test_asking_for_forces_changes_nothing_bit_for_bit():
    """forces() keeps its evaluation for the next step; that step must equal one that
    evaluated anew, also when a parameter or a pin changed in between."""
    plain, observed = _sheet(), _sheet()
    for frame in range(30):
        if frame == 10:
            for sim in (plain, observed):
                sim.set_material("shells", membrane_stiffness=3e3)
        if frame == 20:
            for sim in (plain, observed):
                sim.pin(7)
        plain.step()
        observed.step()
        observed.forces(0)  # kept for the next step, which may see a change first
        observed.forces("springs")
    for a, b in zip(plain.experiments, observed.experiments):
        np.testing.assert_array_equal(a.state.positions, b.state.positions)
        np.testing.assert_array_equal(a.state.velocities, b.state.velocities)
