"""The benchmark scenes, shared by every benchmark script (performance issue, accuracy issue),
and the loop that steps one and samples it."""

import time

import numpy as np

from its_sim_node.physics import Simulation
from its_sim_node.scene import memory
from its_sim_node.validation.sheets import (  # noqa: F401  (the scripts take them from here)
    MEMBRANE_STIFFNESS,
    PLATE_BENDING,
    swinging_sheet,
)

# The steps measured as `its sim` runs them: with the allocator thresholds its session sets
# (scene/memory.py). Without them glibc gives a step's freed arrays back to the system and the
# next step takes them again page by page, which the node's steps do not (101 x 101 at 1/60 s,
# 2026-12-20: 2,559 page faults a step without, none with).
memory.keep_step_memory()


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


def published_state(sim: Simulation, forces, session: str):
    """The ExperimentState the simulation node would publish of sim's first experiment now, with
    `forces` (a ForceBreakdown, or None), as a benchmark of the wire measures it."""
    from its_sim_node.ros import messages

    e = sim.experiments[0]
    return messages.state_message(
        name=e.name,
        index=0,
        state=e.state,
        report=e.report,
        forces=forces,
        paused=False,
        material=e.material,
        settings=sim.settings,
        pins=sim.pins,
        drag=None,
        session=session,
    )
