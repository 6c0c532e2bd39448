"""Stability: the stress matrix (accuracy issue, "Stress matrix").

Each case is a small scene run for a fixed simulated time; per case we record NaN (a
non-finite value in the state; the integrator must never let one in), blow-up (energy past
BLOW_UP times the scene's energy scale, or a vertex 100 m away), energy growth, frames whose
CG did not converge, rejected steps, the smallest step, divergence the integrator reported,
and the deepest vertex penetration into a collider.

Pass: the implicit integrators (backward Euler and BDF2) never produce NaN or unbounded energy;
the explicit one is either stable or reports divergence (never a silent NaN or a silent blow-up).
Stiffness is in units of m g / L (1 kg, 9.81 m/s^2, 1 m: 9.81 N/m per unit).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from its_sim_node.physics import Cube, Material, Settings, Simulation, Sphere, generators
from its_sim_node.physics.contacts import penetration_depth
from its_sim_node.physics.integrator import mechanical_energy

UNIT = 1.0 * 9.81 / 1.0  # m g / L [N/m]
STIFFNESSES = (1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7)
TIME_STEPS = (1e-4, 1e-3, 1e-2, 1.0 / 30.0)
BLOW_UP = 100.0  # energy growth (in units of the scene's energy scale) that counts as unbounded
WALL_LIMIT = 4.0  # [s] a case stops after this much wall time and says how far it got
GRID = 9  # vertices per side of the sheets


@dataclasses.dataclass(frozen=True)
class Case:
    group: str
    name: str
    integrator: str  # implicit, bdf2, explicit, explicit-adaptive
    stiffness: float  # [m g / L]
    time_step: float  # [s]
    duration: float = 0.5  # simulated [s]
    setup: tuple = ()  # group-specific (key, value) pairs


@dataclasses.dataclass
class Outcome:
    case: Case
    simulated: float = 0.0  # [s] reached
    nan: bool = False
    blow_up: bool = False
    energy_growth: float = 0.0  # largest E(t) - E(reference), over the energy scale
    cg_failures: int = 0  # frames whose last CG solve did not converge
    rejected: int = 0
    smallest_step: float = math.inf
    diverged: bool = False  # the integrator reported it
    penetration: float = 0.0  # deepest vertex, edge midpoint or centroid in a collider [m]
    clamped_steps: int = 0  # unclamped systems found indefinite and solved with the clamp
    wall: float = 0.0
    last_integrator: str = ""  # the one running when the case ended (cases switch)

    @property
    def passed(self) -> bool:
        if self.nan:
            return False
        if self.last_integrator in IMPLICIT:
            return not self.blow_up
        return not self.blow_up or self.diverged

    @property
    def verdict(self) -> str:
        if not self.passed:
            return "FAIL"
        if self.blow_up:
            return "diverged (reported)"
        if self.diverged:
            return "stable, divergence reported"
        return "stable"


def _material(stiffness: float, **changes) -> Material:
    k = stiffness * UNIT
    values = dict(
        membrane_stiffness=k,
        membrane_damping=0.0,
        bending_stiffness=1e-3 * k * 0.1**2,  # a plate as thin as 1/10 of a cell
        bending_damping=0.0,
        bending_model="discrete_shells",
    )
    values.update(changes)
    return Material(**values)


def _bending(model: str, stiffness: float) -> dict:
    """The material changes of a case's bending model: shape_operator with the plate's D
    whose Discrete Shells k_b on equilateral triangles (D / 6) is the default's."""
    if model == "discrete_shells":
        return {}
    k_b = _material(stiffness).bending_stiffness
    return dict(bending_model=model, bending_stiffness=6.0 * k_b, poisson_ratio=0.3)


def _settings(case: Case, **changes) -> Settings:
    values = dict(
        gravity=(0.0, 0.0, -9.81),
        time_step=case.time_step,
        total_mass=1.0,
        integrator=case.integrator if case.integrator in IMPLICIT else "explicit",
        adaptive=case.integrator != "explicit",
        min_time_step=case.time_step / 1000.0,
        max_position_change=0.05,
        max_velocity_change=2.0,
    )
    values.update(changes)
    return Settings(**values)


def build(case: Case) -> tuple[Simulation, list]:
    """The scene of a case and its timed events [(time, callable(sim))]."""
    setup = dict(case.setup)
    group = setup.get("like", case.group)  # the multigrid group repeats others' scenes
    events = []
    clamp = setup.get("clamp", True)
    settings = _settings(
        case, clamp_compression=clamp, preconditioner=setup.get("preconditioner", "auto")
    )
    material = _material(
        case.stiffness, **_bending(setup.get("bending", "discrete_shells"), case.stiffness)
    )
    colliders = ()
    mesh = generators.sheet(1.0, 1.0, columns=GRID)
    if group == "drop":
        shape = setup["collider"]
        colliders = (
            (Sphere("sphere", (0.5, 0.5, -0.35), 0.3),)
            if shape == "sphere"
            else (Cube("cube", (0.5, 0.5, -0.3), 0.25),)
        )
    sim = Simulation(mesh, {"e": material}, settings, colliders=colliders)
    state = sim.experiments[0].state
    x = state.positions
    n = sim.model.vertex_count
    if group in ("swing", "drag", "changes"):
        sim.pin(0)
        sim.pin(GRID - 1)
    if group == "drop":
        state.velocities[:, 2] = -setup["speed"]
    elif group == "shape":
        rng = np.random.default_rng(7)
        if setup["shape"] == "random":
            state.positions = x + rng.uniform(-0.3, 0.3, x.shape)
        else:  # crushed flat: the sheet squeezed to a quarter of its size in its plane
            crushed = x.copy()
            crushed[:, 0] *= 0.25
            crushed[:, 1] *= 0.25
            state.positions = crushed
        sim.pin(0)
    elif group == "compression":
        squeezed = x.copy()
        squeezed[:, :2] = 0.5 + (x[:, :2] - 0.5) * setup["scale"]
        squeezed[:, 2] = 1e-3 * np.sin(7.0 * x[:, 0]) * np.sin(5.0 * x[:, 1])  # off the plane
        state.positions = squeezed
    elif group == "drag":
        k = setup["drag"] * UNIT
        corner = n - 1
        events.append((0.0, lambda s: s.grab(corner, (1.0, 1.5, 1.0), stiffness=k)))
    elif group == "changes":
        events += _changes(setup["change"], case)
    return sim, events


def _changes(kind: str, case: Case) -> list:
    half = case.duration / 2
    if kind == "stiffen":
        return [(half, lambda s: s.set_material(0, membrane_stiffness=1e3 * case.stiffness * UNIT))]
    if kind == "soften":
        return [
            (half, lambda s: s.set_material(0, membrane_stiffness=1e-3 * case.stiffness * UNIT))
        ]
    if kind == "bending model":
        return [
            (
                half,
                lambda s: s.set_material(
                    0, bending_model="spring", bending_stiffness=case.stiffness * UNIT
                ),
            )
        ]
    if kind == "to shape_operator":
        return [(half, lambda s: s.set_material(0, **_bending(kind[3:], case.stiffness)))]
    if kind == "to explicit":
        return [(half, lambda s: s.set_settings(integrator="explicit", adaptive=True))]
    if kind in ("to implicit", "to bdf2"):
        return [(half, lambda s: s.set_settings(integrator=kind[3:]))]
    if kind == "mass":
        return [(half, lambda s: s.set_settings(total_mass=1e-3))]
    raise ValueError(kind)


def energy(sim: Simulation) -> float:
    """Kinetic + elastic + gravity + drag spring energy of the experiment [J]."""
    e = sim.experiments[0]
    return mechanical_energy(
        sim.model, e.material, sim.settings, sim.control(0), e.state.positions, e.state.velocities
    )


def penetration(sim: Simulation) -> float:
    """The deepest point inside a collider [m] among the vertices (which contacts project onto
    the surface), the edge midpoints and the triangle centroids (which nothing projects)."""
    x = sim.experiments[0].state.positions
    m = sim.model
    points = np.concatenate(
        [x, 0.5 * (x[m.edges[:, 0]] + x[m.edges[:, 1]]), x[m.triangles].mean(axis=1)]
    )
    return penetration_depth(points, sim.colliders, None)


def run(case: Case, wall_limit: float = WALL_LIMIT) -> Outcome:
    sim, events = build(case)
    outcome = Outcome(case)
    scale = 1.0 * 9.81 * 1.0 + abs(energy(sim) - _floor_energy(sim))
    reference = energy(sim)
    start = time.perf_counter()
    frames = round(case.duration / case.time_step)
    with np.errstate(all="ignore"):
        for frame in range(frames):
            t = frame * case.time_step
            fired = False
            while events and events[0][0] <= t + 1e-12:
                events.pop(0)[1](sim)
                fired = True
            if fired:
                reference = energy(sim)  # a change of parameters moves the energy; measure from it
                scale = max(scale, abs(reference - _floor_energy(sim)))
            (report,) = sim.step()
            state = sim.experiments[0].state
            outcome.rejected += report.rejected_step_count
            outcome.smallest_step = min(outcome.smallest_step, report.smallest_step)
            outcome.diverged |= report.diverged
            outcome.cg_failures += not report.cg_converged
            outcome.clamped_steps += report.clamped_step_count
            if not (np.isfinite(state.positions).all() and np.isfinite(state.velocities).all()):
                outcome.nan = True
                break
            growth = (energy(sim) - reference) / scale
            outcome.energy_growth = max(outcome.energy_growth, growth)
            if growth > BLOW_UP or np.abs(state.positions).max() > 100.0:
                outcome.blow_up = True
                break
            outcome.penetration = max(outcome.penetration, penetration(sim))
            outcome.simulated = (frame + 1) * case.time_step
            if time.perf_counter() - start > wall_limit:
                break
    outcome.wall = time.perf_counter() - start
    outcome.last_integrator = sim.settings.integrator
    return outcome


def _floor_energy(sim: Simulation) -> float:
    """The energy of the mesh at rest at its lowest point (gravity's zero for the scale)."""
    x = sim.experiments[0].state.positions
    masses = sim.model.masses(sim.settings.total_mass)
    return float(np.sum(masses) * -sim.settings.gravity[2] * x[:, 2].min())


IMPLICIT = ("implicit", "bdf2")
INTEGRATORS = IMPLICIT + ("explicit", "explicit-adaptive")


def matrix() -> list[Case]:
    """Every case of the matrix (at least 200)."""
    cases = []
    for integrator in INTEGRATORS:
        for k in STIFFNESSES:
            for dt in TIME_STEPS:
                cases.append(Case("swing", "sheet swinging", integrator, k, dt))
    for integrator in IMPLICIT + ("explicit-adaptive",):
        for collider in ("sphere", "cube"):
            for speed in (0.5, 1.0, 2.0, 4.0, 8.0):
                for dt in (1e-3, 1e-2, 1.0 / 30.0):
                    cases.append(
                        Case(
                            "drop",
                            f"drop on {collider} at {speed:g} m/s",
                            integrator,
                            1e4,
                            dt,
                            setup=(("collider", collider), ("speed", speed)),
                        )
                    )
        for shape in ("random", "crushed"):
            for k in (1e2, 1e4, 1e6):
                for dt in (1e-3, 1.0 / 30.0):
                    cases.append(
                        Case(
                            "shape", f"{shape} start", integrator, k, dt, setup=(("shape", shape),)
                        )
                    )
        for drag in (1e1, 1e2, 1e3, 1e4, 1e5, 1e6):
            for dt in (1e-3, 1.0 / 30.0):
                cases.append(
                    Case(
                        "drag", f"drag {drag:g} m g/L", integrator, 1e4, dt, setup=(("drag", drag),)
                    )
                )
    for integrator in IMPLICIT:
        for clamp in (True, False):
            for k in (1e3, 1e5, 1e7):
                for dt in (1e-3, 1e-2, 1.0 / 30.0):
                    cases.append(
                        Case(
                            "compression",
                            f"squeezed to 60 %, clamp {'on' if clamp else 'off'}",
                            integrator,
                            k,
                            dt,
                            setup=(("clamp", clamp), ("scale", 0.6)),
                        )
                    )
    for integrator in INTEGRATORS:
        for k in (1e2, 1e4, 1e6):
            for dt in (1e-3, 1.0 / 30.0):
                shell = (("bending", "shape_operator"),)
                cases.append(
                    Case("swing", "swinging, shape_operator", integrator, k, dt, setup=shell)
                )
    for integrator in IMPLICIT:
        for dt in (1e-2, 1.0 / 30.0):
            setup = (("collider", "sphere"), ("speed", 8.0), ("bending", "shape_operator"))
            cases.append(
                Case("drop", "drop at 8 m/s, shape_operator", integrator, 1e4, dt, setup=setup)
            )
    kinds = ("stiffen", "soften", "bending model", "to shape_operator", "mass")
    changes = [(c, i) for i in IMPLICIT for c in kinds]
    changes += [
        ("to explicit", "implicit"),
        ("to bdf2", "implicit"),
        ("to explicit", "bdf2"),
        ("to implicit", "bdf2"),
        ("to implicit", "explicit-adaptive"),
        ("to bdf2", "explicit-adaptive"),
    ]
    for change, integrator in changes:
        for dt in (1e-3, 1.0 / 30.0):
            cases.append(Case("changes", change, integrator, 1e4, dt, setup=(("change", change),)))
    return cases + _multigrid_cases(cases)


def _multigrid_cases(cases: list[Case]) -> list[Case]:
    """The implicit swing, compression and drop cases again with the multigrid preconditioner
    (on a sheet this small "auto" takes block Jacobi)."""
    out = []
    for case in cases:
        setup = dict(case.setup)
        chosen = case.group in ("swing", "compression") or (
            case.group == "drop" and setup["speed"] in (1.0, 4.0)
        )
        if case.integrator in IMPLICIT and chosen:
            setup.update(like=case.group, preconditioner="multigrid")
            out.append(dataclasses.replace(case, group="multigrid", setup=tuple(setup.items())))
    return out
