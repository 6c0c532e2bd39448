"""The benchmark scenes, shared by every benchmark script (performance issue, accuracy issue),
and the loop that steps one and samples it."""

import time

import numpy as np

from its_sim_node.physics import Material, Settings, Simulation, generators
from its_sim_node.scene import memory

# The steps measured as `its sim` runs them: with the allocator thresholds its session sets
# (scene/memory.py). Without them glibc gives a step's freed arrays back to the system and the
# next step takes them again page by page, which the node's steps do not (101 x 101 at 1/60 s,
# 2026-12-20: 2,559 page faults a step without, none with).
memory.keep_step_memory()

# Material as the peers are set up: membrane E*t = 1e4 N/m, about 6.7e3 N/m per edge spring;
# plate bending D = 8.3e-4 N m, k_b = D/6 for Discrete Shells (docs/physics.md).
MEMBRANE_STIFFNESS = 6.7e3  # [N/m]
PLATE_BENDING = 8.3e-4  # D [N m]


def swinging_sheet(
    n: int,
    *,
    time_step: float = 1e-3,
    integrator: str = "implicit",
    adaptive: bool = False,
    bending: bool = True,
    cg_tolerance: float = Settings.cg_tolerance,
    experiments: int = 1,
    preconditioner: str = Settings.preconditioner,
) -> Simulation:
    """A 1 m x 1 m sheet, n x n vertices, horizontal at rest, corners 0 and n-1 pinned, 1 kg,
    g = 9.81 m/s^2 along -z, no damping."""
    material = Material(
        membrane_stiffness=MEMBRANE_STIFFNESS,
        membrane_damping=0.0,
        bending_stiffness=PLATE_BENDING / 6.0 if bending else 0.0,
        bending_damping=0.0,
        bending_model="discrete_shells",
    )
    settings = Settings(
        gravity=(0.0, 0.0, -9.81),
        time_step=time_step,
        total_mass=1.0,
        integrator=integrator,
        adaptive=adaptive,
        cg_tolerance=cg_tolerance,
        preconditioner=preconditioner,
        min_time_step=min(1e-6, time_step),
    )
    sim = Simulation(
        generators.sheet(1.0, 1.0, columns=n),
        {f"e{i}": material for i in range(experiments)},
        settings,
    )
    sim.pin(0)
    sim.pin(n - 1)
    return sim


def sampled_run(sim: Simulation, duration: float, sample: float = 0.0):
    """Step sim for `duration` simulated seconds: (its first experiment's positions at the start
    and every `sample` seconds, or only at the end without one; wall time per simulated second;
    mean CG iterations a step). The first step is not timed, as the peers' first step (Warp's
    kernel compilation) is not; the wall time is scaled to all the steps."""
    dt = sim.settings.time_step
    steps = round(duration / dt)
    every = max(1, round(sample / dt)) if sample else steps
    samples = [sim.experiments[0].state.positions.copy()]
    iterations = sim.step()[0].cg_iterations
    if every == 1:
        samples.append(sim.experiments[0].state.positions.copy())
    start = time.perf_counter()
    for k in range(2, steps + 1):
        iterations += sim.step()[0].cg_iterations
        if k % every == 0:
            samples.append(sim.experiments[0].state.positions.copy())
    wall = (time.perf_counter() - start) * steps / (steps - 1)
    return np.stack(samples), wall / duration, iterations / steps
