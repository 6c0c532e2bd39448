"""Several experiments of one mesh, stepped together (thesis 3.2, 4.2.3).

Each experiment has its own `Material` and `State`; they share the `Model`, the `Settings`,
the colliders and bounds, and the user's controls: a pin or a drag applies to the same vertex
in every experiment, the drag target carried into each experiment by its offset from the
grabbed vertex.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ControlError, ParameterError
from .integrator import advance, force_breakdown
from .mesh import COORDINATE_LIMIT, Mesh
from .model import Bounds, Cube, Material, Model, Settings, Sphere
from . import threads
from .parameters import check, spec
from .state import Control, Environment, ForceBreakdown, State, StepReport, Workspace


@dataclasses.dataclass
class Experiment:
    """One experiment: its name, material, state, the report of its last frame and the
    integrator's workspace (what it keeps between steps to save work)."""

    name: str
    material: Material
    state: State
    report: StepReport | None = None
    workspace: Workspace = dataclasses.field(default_factory=Workspace)


@dataclasses.dataclass
class _Drag:
    vertex: int
    anchors: np.ndarray  # (experiments, 3) each experiment's vertex position at grab time [m]
    point: np.ndarray  # the target [m] ...
    given_in: int  # ... in this experiment's frame
    stiffness: float
    grabbed_in: int  # the experiment it was grabbed in: a move names its frame by default

    @property
    def offset(self) -> np.ndarray:
        """target - anchor of the experiment the target is given in [m]"""
        return self.point - self.anchors[self.given_in]

    def copy(self) -> "_Drag":
        return dataclasses.replace(self, anchors=self.anchors.copy(), point=self.point.copy())


@dataclasses.dataclass(frozen=True)
class Snapshot:
    """Everything needed to continue exactly from a frame: states, materials, settings,
    colliders, pins and drag."""

    states: tuple
    materials: tuple
    settings: Settings
    colliders: tuple
    bounds: Bounds | None
    pins: tuple
    drag: _Drag | None


class Simulation:
    """Experiments of one mesh under shared settings, colliders and controls.

    mesh: the Mesh (or a built Model); experiments: {name: Material}, in order;
    colliders: Sphere and Cube objects; bounds: the world box or None.
    """

    def __init__(
        self,
        mesh: Mesh | Model,
        experiments: dict[str, Material],
        settings: Settings | None = None,
        *,
        colliders=(),
        bounds: Bounds | None = None,
    ):
        self.model = mesh if isinstance(mesh, Model) else Model.build(mesh)
        if not experiments:
            raise ParameterError("a simulation needs at least one experiment")
        self.settings = settings or Settings()
        self.colliders = tuple(colliders)
        _check_collider_names(self.colliders)
        self.bounds = bounds
        self.experiments = [
            Experiment(name, material, State.at_rest(self.model, self.settings))
            for name, material in experiments.items()
        ]
        self._pins: dict[int, int] = {}
        self._drag: _Drag | None = None
        self._initial = self.save()
        # the threads one experiment's step runs its kernels on when it steps alone (None:
        # one per core the process may use); several experiments step side by side, a core
        # each (the results are the same on any number, only the time differs)
        self.threads: int | None = None
        self._pool = threads.Pool()  # experiments side by side

    # -- stepping --------------------------------------------------------------------------

    def step(self, experiments=None, *, timer=None) -> list[StepReport | None]:
        """Advance every experiment (or those of the indices `experiments`) by one frame
        (settings.time_step simulated seconds); the report of each, None for one not stepped.

        The experiments are independent within a frame, so with several of them and more than
        one core available they step in threads (the compiled kernels release the GIL); one
        experiment alone runs its parallel kernels on `threads` threads instead. Each
        experiment's arithmetic is the same either way, so runs repeat bit for bit.
        timer: a state.PhaseTimer for the phases of the first experiment's steps."""
        environment = Environment(self.colliders, self.bounds)
        controls = [self.control(index) for index in range(len(self.experiments))]

        def one(index: int) -> StepReport:
            experiment = self.experiments[index]
            experiment.report = advance(
                self.model,
                experiment.material,
                self.settings,
                environment,
                controls[index],
                experiment.state,
                workspace=experiment.workspace,
                timer=timer if index == 0 else None,
            )
            return experiment.report

        indices = range(len(self.experiments)) if experiments is None else experiments
        reports: list[StepReport | None] = [None] * len(self.experiments)
        done = self._pool.each(one, indices, self.threads)
        for index, report in zip(indices, done):
            reports[index] = report
        return reports

    def pass_frame(self, index: int) -> None:
        """Count a frame of experiment `index` stepped elsewhere (by another process): its
        clock and frame count move on, its state stays."""
        state = self.experiments[index].state
        state.time += self.settings.time_step
        state.frame += 1

    def control(self, index: int) -> Control:
        """The controls as experiment `index` sees them."""
        vertices = np.array(sorted(self._pins), np.int64)
        masks = np.array([self._pins[v] for v in vertices], np.uint8)
        if self._drag is None:
            return Control(vertices, masks)
        drag = self._drag
        target = tuple(drag.anchors[index] + drag.offset)
        return Control(vertices, masks, drag.vertex, target, drag.stiffness)

    def forces(self, experiment: int | str) -> ForceBreakdown:
        """Membrane, bending and total forces of an experiment (position or name) at its
        current state."""
        index = self.experiment_index(experiment)
        e = self.experiments[index]
        return force_breakdown(
            self.model,
            e.material,
            self.settings,
            self.control(index),
            e.state,
            workspace=e.workspace,
        )

    def forces_of(self, experiments) -> list[ForceBreakdown]:
        """`forces` of several experiments, in their order: side by side in the stepping
        threads when there are several and more than one core (each is its experiment's own
        arithmetic, so the numbers are the same either way)."""
        indices = [self.experiment_index(key) for key in experiments]
        return self._pool.each(self.forces, indices, self.threads)

    def experiment_index(self, key: int | str) -> int:
        """The position of an experiment given by position or name."""
        names = [e.name for e in self.experiments]
        if isinstance(key, str):
            if key not in names:
                raise ControlError(f"unknown experiment {key!r}; experiments: {', '.join(names)}")
            return names.index(key)
        if not _is_index(key, len(names)):
            raise ControlError(
                f"experiment {key!r} out of range; allowed 0..{len(names) - 1} "
                f"or a name: {', '.join(names)}"
            )
        return int(key)

    def _vertex(self, vertex) -> int:
        n = self.model.vertex_count
        if not _is_index(vertex, n):
            raise ControlError(f"vertex {vertex!r} does not exist; allowed 0..{n - 1}")
        return int(vertex)

    @property
    def pins(self) -> dict[int, int]:
        """{vertex: removed-direction mask (x=1, y=2, z=4)}."""
        return dict(self._pins)

    def pin(self, vertex: int, mask: int = 7) -> None:
        """Remove the masked directions of a vertex in every experiment (7: fully pinned).

        Its velocity along them is stopped at the next step; along the free ones it moves on.
        """
        vertex = self._vertex(vertex)
        if isinstance(mask, bool) or not isinstance(mask, (int, np.integer)) or not 1 <= mask <= 7:
            raise ControlError(f"dof mask {mask!r} invalid; allowed 1..7 (x=1, y=2, z=4 summed)")
        self._pins[vertex] = int(mask)

    def unpin(self, vertex: int) -> None:
        vertex = self._vertex(vertex)
        if vertex not in self._pins:
            raise ControlError(
                f"vertex {vertex} is not pinned; pinned: {sorted(self._pins) or 'none'}"
            )
        del self._pins[vertex]

    def grab(
        self, vertex: int, target, *, experiment: int | str = 0, stiffness: float | None = None
    ) -> None:
        """Attach the drag spring (zero rest length) from `vertex` to `target` [m], given in
        the frame of `experiment`; every experiment gets the same offset from its own vertex."""
        vertex = self._vertex(vertex)
        index = self.experiment_index(experiment)
        target = _finite_point(target, "drag target")
        k = self.settings.drag_stiffness
        if stiffness not in (None, 0):
            try:  # the drag_stiffness parameter's range
                k = check("drag stiffness", stiffness, spec(Settings, "drag_stiffness"))
            except ParameterError as error:
                raise ControlError(str(error)) from None
        anchors = np.array([e.state.positions[vertex] for e in self.experiments])
        self._drag = _Drag(vertex, anchors, target, index, k, grabbed_in=index)

    def move_drag(self, target, *, experiment: int | str | None = None) -> None:
        """Move the drag spring's fixed end to `target` [m] in the grabbing experiment's frame."""
        if self._drag is None:
            raise ControlError("no vertex is being dragged; grab one first")
        drag = self._drag
        index = drag.grabbed_in if experiment is None else self.experiment_index(experiment)
        drag.point = _finite_point(target, "drag target")
        drag.given_in = index

    @property
    def drag_anchors(self) -> np.ndarray | None:
        """(experiments, 3) the dragged vertex's position in each experiment when it was
        grabbed [m], or None."""
        return None if self._drag is None else self._drag.anchors.copy()

    def set_drag_anchors(self, anchors) -> None:
        """Set the dragged vertex's grab-time position in each experiment, (experiments, 3)
        [m], from which each experiment's spring end keeps the target's offset: for experiments
        whose states this simulation does not step itself (passed frames), whose positions at
        the grab come from where they are stepped."""
        if self._drag is None:
            raise ControlError("no vertex is being dragged; no anchors to set")
        anchors = np.asarray(anchors, float)
        if anchors.shape != self._drag.anchors.shape or not np.isfinite(anchors).all():
            raise ControlError(
                f"drag anchors of shape {anchors.shape}; the drag needs "
                f"{self._drag.anchors.shape}, finite"
            )
        self._drag.anchors = anchors.copy()

    def release(self) -> None:
        self._drag = None

    @property
    def drag_experiment(self) -> int | None:
        """The experiment the drag was grabbed in, whose frame a move names by default (None:
        no drag)."""
        return None if self._drag is None else self._drag.grabbed_in

    @property
    def drag(self):
        """(vertex, stiffness) of the drag spring or None."""
        return None if self._drag is None else (self._drag.vertex, self._drag.stiffness)

    # -- parameters --------------------------------------------------------------------------

    def set_material(self, experiment: int | str, **changes) -> None:
        """Change an experiment's material constants between steps (validated first)."""
        index = self.experiment_index(experiment)
        exp = self.experiments[index]
        _check_fields(Material, changes)
        exp.material = dataclasses.replace(exp.material, **changes)

    def set_settings(self, **changes) -> None:
        """Change global settings between steps (validated first; motion is not disturbed)."""
        _check_fields(Settings, changes)
        self.settings = dataclasses.replace(self.settings, **changes)

    def set_collider(self, name: str, **changes) -> None:
        """Move (center) or switch (enabled) a collider, or resize it."""
        names = [c.name for c in self.colliders]
        if name not in names:
            raise ControlError(
                f"unknown collider {name!r}; colliders: {', '.join(names) or 'none'}"
            )
        i = names.index(name)
        _check_fields(type(self.colliders[i]), changes, forbidden=("name",))
        colliders = list(self.colliders)
        colliders[i] = dataclasses.replace(colliders[i], **changes)
        self.colliders = tuple(colliders)

    def set_bounds(self, bounds: Bounds | None) -> None:
        self.bounds = bounds

    # -- reset, save, restore ----------------------------------------------------------------

    def save(self) -> Snapshot:
        """An exact copy of everything that determines the next frames."""
        drag = None if self._drag is None else self._drag.copy()
        return Snapshot(
            tuple(e.state.copy() for e in self.experiments),
            tuple(e.material for e in self.experiments),
            self.settings,
            self.colliders,
            self.bounds,
            tuple(sorted(self._pins.items())),
            drag,
        )

    def restore(self, snapshot: Snapshot, *, parameters: bool = True) -> None:
        """Continue exactly from a snapshot; parameters=False keeps the current materials,
        settings, colliders and controls and takes only the states (thesis 7: resume a past
        frame with the current parameters)."""
        if len(snapshot.states) != len(self.experiments):
            raise ControlError(
                f"snapshot has {len(snapshot.states)} experiments, the "
                f"simulation {len(self.experiments)}"
            )
        for experiment, state in zip(self.experiments, snapshot.states):
            if state.positions.shape != (self.model.vertex_count, 3):
                raise ControlError(
                    f"snapshot state has shape {state.positions.shape}, the mesh "
                    f"needs ({self.model.vertex_count}, 3)"
                )
            experiment.state = state.copy()
            experiment.workspace = Workspace()
            if not parameters:
                experiment.state.time_step = min(state.time_step, self.settings.time_step)
        if parameters:
            for experiment, material in zip(self.experiments, snapshot.materials):
                experiment.material = material
            self.settings, self.colliders, self.bounds = (
                snapshot.settings,
                snapshot.colliders,
                snapshot.bounds,
            )
            self._pins = dict(snapshot.pins)
            self._drag = None if snapshot.drag is None else snapshot.drag.copy()

    def reset(self) -> None:
        """Back to the initial conditions: rest positions, no motion, the initial pins and
        parameters (those given at construction)."""
        self.restore(self._initial)
        for experiment in self.experiments:
            experiment.report = None

    def mark_initial(self) -> None:
        """Make the present state, parameters and controls what reset returns to."""
        self._initial = self.save()


def _is_index(value, count: int) -> bool:
    """Whether value is an integer (not a bool) in 0..count-1."""
    integer = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    return integer and 0 <= value < count


def _finite_point(point, what: str = "point") -> np.ndarray:
    try:
        p = np.asarray(point, float).reshape(3)
    except (TypeError, ValueError):  # numpy's way of saying "not three numbers"
        raise ControlError(f"{what} {point!r} must be three numbers [m]") from None
    if not np.isfinite(p).all():
        raise ControlError(f"{what} {p.tolist()} must be finite [m]")
    if np.abs(p).max() > COORDINATE_LIMIT:
        raise ControlError(
            f"{what} {p.tolist()} is too far: each coordinate must be <= {COORDINATE_LIMIT:g} m "
            "in magnitude"
        )
    return p


def _check_fields(cls, changes: dict, *, forbidden=()) -> None:
    fields = {f.name for f in dataclasses.fields(cls)} - set(forbidden)
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ParameterError(
            f"unknown {cls.__name__.lower()} parameter {unknown[0]!r}; "
            f"allowed: {', '.join(sorted(fields))}"
        )


def _check_collider_names(colliders) -> None:
    names = [c.name for c in colliders]
    for c in colliders:
        if not isinstance(c, (Sphere, Cube)):
            raise ParameterError(f"collider {c!r} is neither a Sphere nor a Cube")
    if len(set(names)) != len(names):
        raise ParameterError(f"collider names must be unique, got {names}")
