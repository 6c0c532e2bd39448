"""A scene run to its duration without ROS, and what a run is summarised by.

`run` steps a `Session` exactly as the simulation node does under `its launch --headless
--fast --duration T` (frame 0, then one `advance` a frame until the duration is reached), so
its states are the node's bit for bit; `its sweep --engine dask` runs every combination this
way, one process each. `Tally` sums up a run's frames the same way for both engines: from the
node's recorded states there, from the step reports here.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from ..physics import threads
from ..physics.integrator import mechanical_energy
from ..physics.state import Control
from .options import RunOptions
from .session import Session
from .spec import SceneSpec


@dataclasses.dataclass
class Tally:
    """What one experiment's frames did: frames seen (frame 0 included), integrator steps and
    rejected steps, CG iterations of each stepped frame, the frames that diverged."""

    frames: int = 0
    steps: int = 0
    rejected_steps: int = 0
    iterations: list[int] = dataclasses.field(default_factory=list)
    diverged: list[int] = dataclasses.field(default_factory=list)

    def add(self, frame: int, report) -> None:
        """Frame `frame` and what stepping it did: `report` a StepReport or a recorded
        ExperimentState (the same fields: step_count, rejected_step_count, cg_iterations,
        diverged); None for the initial state."""
        self.frames += 1
        if frame == 0 or report is None:  # the initial state: nothing was stepped
            return
        self.steps += report.step_count
        self.rejected_steps += report.rejected_step_count
        self.iterations.append(report.cg_iterations)
        if report.diverged:
            self.diverged.append(frame)

    def row(self) -> dict:
        """The summary columns (sweep.COLUMNS but the energy)."""
        iterations = self.iterations or [0]
        return {
            "frames": self.frames,
            "steps": self.steps,
            "rejected_steps": self.rejected_steps,
            "cg_iterations_mean": float(np.mean(iterations)),
            "cg_iterations_max": int(max(iterations)),
            "diverged_frames": len(self.diverged),
            "first_diverged_frame": self.diverged[0] if self.diverged else "",
        }


def published(array: np.ndarray) -> np.ndarray:
    """An (n, 3) array as a state message carries it: float32, read back as float64."""
    return np.asarray(array, np.float32).astype(float)


def digest(positions, velocities) -> str:
    """A short fingerprint of a state as published (float32 positions, then velocities): equal
    for two runs exactly when their published states are equal bit for bit."""
    h = hashlib.blake2b(digest_size=8)
    h.update(np.ascontiguousarray(positions, np.float32).tobytes())
    h.update(np.ascontiguousarray(velocities, np.float32).tobytes())
    return h.hexdigest()


def final_energy(sim, index: int, x: np.ndarray, v: np.ndarray, control: Control) -> float:
    """The mechanical energy [J] of experiment `index` at the published state (x, v); inf for a
    diverged one, as it says."""
    experiment = sim.experiments[index]
    with np.errstate(all="ignore"):
        return float(mechanical_energy(sim.model, experiment.material, sim.settings, control, x, v))


def run(spec: SceneSpec, *, duration: float, source: str = "", on_frame=None, model=None):
    """Run every experiment of `spec` for `duration` simulated seconds; (session, tallies).

    on_frame(session): called with frame 0 and after every frame stepped (to record it);
    model: the scene's Model, when runs of the scene share one."""
    if not duration > 0:
        raise ValueError(f"duration {duration}: a headless run needs one > 0 s")
    threads.configure()  # BLAS on one thread: its idle threads would take the other cores
    options = RunOptions(scene=source, duration=duration, history_frames=0, threads=1)
    session = Session(spec, options, model=model)
    tallies = [Tally() for _ in session.sim.experiments]

    def seen():
        for tally, report in zip(tallies, session.reports):
            tally.add(session.frame, report)
        if on_frame is not None:
            on_frame(session)

    seen()
    while not session.advance().ended:
        seen()
    seen()
    return session, tallies
