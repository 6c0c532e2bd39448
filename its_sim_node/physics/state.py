"""What changes while an experiment runs, what the user puts in, and what a step reports.

`State` is the per-experiment data a step reads and writes; `Control` the user's inputs (pins
and the drag); `Environment` the colliders and bounds; `StepReport` what one frame did;
`ForceBreakdown` the per-vertex forces shown to the user. `Workspace` holds what the integrator
keeps between steps only to save work (never anything that changes a result), and
`PhaseTimer` is the optional hook that times the step's phases for the benchmarks.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import contacts as contact
from .model import Bounds, Model, Settings

PHASES = ("forces", "rhs", "preconditioner", "cg", "contacts", "other")


@dataclasses.dataclass
class State:
    """One experiment's dynamic state.

    positions, velocities: (n, 3) [m], [m/s]; time: simulation time [s];
    time_step: the current adaptive step [s]; contacts: vertices held by a surface;
    acceleration, previous_acceleration: (n, 3) dv/h of the last two implicit steps [m/s^2],
    from which the next solve's first guess is extrapolated (so they are part of what makes a
    run repeat bit for bit); previous: the step before, which BDF2 builds on (None where the
    next step starts afresh: after a start, a reset, another integrator's step or a rejected
    step); frame: frames advanced since the start.
    """

    positions: np.ndarray
    velocities: np.ndarray
    time: float
    time_step: float
    contacts: contact.Contacts = dataclasses.field(default_factory=contact.Contacts.empty)
    acceleration: np.ndarray | None = None
    previous_acceleration: np.ndarray | None = None
    previous: "Previous | None" = None
    frame: int = 0

    @classmethod
    def at_rest(cls, model: Model, settings: Settings) -> "State":
        x = np.array(model.rest_positions, dtype=float)
        return cls(x, np.zeros_like(x), 0.0, settings.time_step)

    def copy(self) -> "State":
        return dataclasses.replace(
            self,
            positions=self.positions.copy(),
            velocities=self.velocities.copy(),
            acceleration=None if self.acceleration is None else self.acceleration.copy(),
            previous_acceleration=None
            if self.previous_acceleration is None
            else self.previous_acceleration.copy(),
            previous=None if self.previous is None else self.previous.copy(),
        )


@dataclasses.dataclass(frozen=True)
class Previous:
    """Where an experiment was one step ago: positions and velocities (n, 3) [m], [m/s] at the
    start of its last accepted step, and that step's length [s]."""

    positions: np.ndarray
    velocities: np.ndarray
    step: float

    def copy(self) -> "Previous":
        return Previous(self.positions.copy(), self.velocities.copy(), self.step)


@dataclasses.dataclass(frozen=True)
class Control:
    """User inputs shared by the experiments.

    constrained: (k,) vertices with removed directions; masks: (k,) bits x=1, y=2, z=4;
    drag_vertex: held vertex or -1; drag_target: its spring's fixed end in this experiment [m];
    drag_stiffness [N/m].
    """

    constrained: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    masks: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.uint8))
    drag_vertex: int = -1
    drag_target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_stiffness: float = 0.0

    def fully_pinned(self, n: int) -> np.ndarray:
        """(n,) bool: vertices with all three directions removed."""
        pinned = np.zeros(n, bool)
        pinned[self.constrained[self.masks == 7]] = True
        return pinned

    def same_as(self, other: "Control") -> bool:
        return (
            np.array_equal(self.constrained, other.constrained)
            and np.array_equal(self.masks, other.masks)
            and self.drag_vertex == other.drag_vertex
            and tuple(self.drag_target) == tuple(other.drag_target)
            and self.drag_stiffness == other.drag_stiffness
        )


@dataclasses.dataclass(frozen=True)
class Environment:
    """The colliders (spheres and cubes) and the world bounds (None: unbounded)."""

    colliders: tuple = ()
    bounds: Bounds | None = None

    @property
    def active(self) -> bool:
        return self.bounds is not None or any(c.enabled for c in self.colliders)


@dataclasses.dataclass(frozen=True)
class StepReport:
    """What advancing one frame did.

    step_count: steps taken; rejected_step_count: steps retried with half the step;
    smallest_step: the smallest adaptive step tried [s] (a step shortened only to land on
    the frame time does not count); diverged: a step at the floor still exceeded the bounds,
    or produced non-finite values (then it was not applied), or an explicit frame gained
    energy (forward Euler's instability: see `integrator.advance`);
    cg_*: the last implicit solve (0, 0.0, True for explicit);
    clamped_step_count: steps whose unclamped system was indefinite and were solved again with
    the compression clamp (only with clamp_compression off).
    """

    step_count: int
    rejected_step_count: int
    smallest_step: float
    diverged: bool
    cg_iterations: int
    cg_residual: float
    cg_converged: bool
    clamped_step_count: int = 0


@dataclasses.dataclass(frozen=True)
class ForceBreakdown:
    """Per-vertex forces at one state, (n, 3) each [N]: membrane and bending springs or hinges
    with their damping; total adds gravity and the drag spring."""

    membrane: np.ndarray
    bending: np.ndarray
    total: np.ndarray


FORCE_KINDS = tuple(f.name for f in dataclasses.fields(ForceBreakdown))


@dataclasses.dataclass
class Workspace:
    """What the integrator keeps between the steps of one experiment to save work, never
    anything a result depends on: dropping it gives the same numbers.

    kept: (inputs, evaluation) made by `force_breakdown` at the state the next step starts
    from, taken by that step instead of evaluating the forces again;
    energy_reference: (inputs, energy [J], scale [J]) from which the explicit integrator's
    divergence watch measures energy growth, renewed whenever the inputs change.
    """

    kept: tuple | None = None
    energy_reference: tuple | None = None


class NoTimer:
    """The timer of an untimed step: marks nothing, reads no clock (a step always times itself
    through one of these or a PhaseTimer, never through guards of its own)."""

    def __init__(self):
        self.steps = 0
        self.cg_iterations = 0

    def start(self) -> None:
        pass

    def mark(self, phase: str) -> None:
        pass


class PhaseTimer:
    """Seconds spent in each phase of the steps it is handed to (`PHASES`), for the benchmarks:
    `advance(..., timer=PhaseTimer())`. The clock is a parameter, so the core reads no clock
    unless one is given."""

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self.steps = 0
        self.cg_iterations = 0
        self._last = None

    def start(self) -> None:
        self._last = self.clock()

    def mark(self, phase: str) -> None:
        """The time since the previous mark (or start) was spent in `phase`."""
        now = self.clock()
        self.seconds[phase] += now - self._last
        self._last = now
