"""A running scene and every request a user can make of it, without ROS.

`Session` holds the scene, its `Simulation`, the run options, whether it is paused, the recent
history for restores, and the log of interactions carried out. The simulation node converts
each ROS request into one call here and the result back into a reply; `its resim` replays a
recording's interactions through the very same calls (`replay`), which is what makes a
re-simulation reproduce the session bit for bit.

Requests raise an `ITSError` (ControlError, ParameterError, SceneError, MeshError) naming what
was wrong, and then change nothing; on success they return the reply's message. What the node
must do afterwards (publish the frame, re-declare parameters, ...) is collected in `changes`.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import pathlib

import numpy as np
import yaml

from ..errors import ControlError
from ..physics import Simulation, State, StepReport, load_mesh
from ..physics.mesh import COORDINATE_LIMIT, MESH_SUFFIXES, rotation_from_degrees
from . import memory, parameters
from .options import RunOptions
from .spec import SceneSpec, build_simulation, load_scene
from .text import format_dof

# Interaction kinds, in the order of the Interaction message's KIND_* constants (tested)
KINDS = (
    "play",
    "pause",
    "step",
    "reset",
    "pin",
    "unpin",
    "drag_start",
    "drag_move",
    "drag_end",
    "set_parameter",
    "load_scene",
    "restore",
)
# What a request leaves for the node to do, in the order it does it
CHANGES = ("declarations", "values", "publishers", "topology", "colliders", "pacing", "frame")


@dataclasses.dataclass(frozen=True)
class Interaction:
    """One request as carried out (the Interaction message's fields): kind (KINDS), its
    0-based sequence number, the frame it took effect after and the simulation time [s], and
    what it named (experiment, vertex, dof_mask, point [m], stiffness [N/m], name, value)."""

    kind: str
    sequence: int
    frame: int
    time: float
    experiment: str = ""
    vertex: int = -1
    dof_mask: int = 0
    point: tuple = (0.0, 0.0, 0.0)
    stiffness: float = 0.0
    name: str = ""
    value: str = ""


@dataclasses.dataclass(frozen=True)
class FrameResult:
    """What `advance` did: each experiment's report, the names of those that diverged, and
    whether the run's duration was reached with it."""

    reports: list[StepReport]
    diverged: list[str]
    ended: bool


class Session:
    """A scene being run: spec and simulation, options, pause, history, interactions.

    spec: the parsed scene; options: how it runs (its `scene` is the file's path); part:
    (index, count) when the experiments are shared among `count` simulation nodes and this
    is the `index`th (0: the one users talk to): it steps experiments index, index + count, ...
    and keeps only the clock of the others (`own`, `Simulation.pass_frame`, ros/parts.py);
    model: the scene's Model when built already (runs of one scene share it).
    """

    def __init__(
        self,
        spec: SceneSpec,
        options: RunOptions,
        *,
        paused: bool = False,
        part: tuple[int, int] = (0, 1),
        model=None,
    ):
        index, count = part
        if not 0 <= index < count:
            raise ControlError(f"part {index} of {count}: must be 0 <= part < count")
        self.part = part
        self.spec = spec
        self.sim = build_simulation(spec, model)
        self.options = options
        self.paused = paused
        self.finished = False  # a scripted run (exit_at_end) reached its duration
        self.history: collections.deque = collections.deque(maxlen=options.history_frames)
        if options.history_frames:
            memory.keep_step_memory()  # a history beside the steps' arrays (memory.py)
        self.reports: list[StepReport | None] = [None] * len(self.sim.experiments)
        self.interaction_count = 0
        self.drag_sequence = -1  # the interaction that grabbed the vertex dragged now
        self.outbox: list[Interaction] = []  # carried out, not yet published
        self.changes: set[str] = set()

    @classmethod
    def of(cls, path, **options) -> "Session":
        """A session of the scene file `path` with RunOptions fields as keywords (paused and
        part too; a duration of None: run until stopped, whatever the scene's scripted
        duration)."""
        paused = options.pop("paused", False)
        part = options.pop("part", (0, 1))
        if options.get("duration") is None:
            options["duration"] = 0.0
        options = RunOptions(scene=str(path), **options)
        return cls(load_scene(path), options, paused=paused, part=part)

    @property
    def own(self) -> tuple[int, ...]:
        """The experiments this session steps: every one, or a part's share of them (every
        count-th from its index)."""
        index, count = self.part
        return tuple(range(index, len(self.sim.experiments), count))

    # -- what the node reads ---------------------------------------------------------------

    @property
    def frame(self) -> int:
        return self.sim.experiments[0].state.frame

    @property
    def time(self) -> float:
        return self.sim.experiments[0].state.time

    @property
    def running(self) -> bool:
        return not self.paused and not self.finished

    @property
    def vertex_count(self) -> int:
        return self.sim.model.vertex_count

    @property
    def experiment_names(self) -> list[str]:
        return [e.name for e in self.sim.experiments]

    @property
    def frame_period(self) -> float:
        """[s] of wall time between frames when run in real time."""
        return self.sim.settings.time_step / self.options.real_time_factor

    def take(self) -> tuple[list[Interaction], list[str]]:
        """The interactions carried out and the changes made since the last take, in the
        order the node handles them."""
        done, self.outbox = self.outbox, []
        changes = [c for c in CHANGES if c in self.changes]
        self.changes = set()
        return done, changes

    def describe(self) -> str:
        return (
            f"scene {self.spec.name!r}: {self.vertex_count} vertices, experiments "
            f"{', '.join(self.experiment_names)}"
        )

    # -- stepping ----------------------------------------------------------------------------

    def advance(self) -> FrameResult:
        """One frame of every experiment; keeps it in the history, pauses at the duration."""
        sim = self.sim
        sim.threads = self.options.threads or None  # a run option, changeable while running
        own = self.own
        self.reports = sim.step(own)
        for index in set(range(len(sim.experiments))) - set(own):
            sim.pass_frame(index)  # another part's: only its clock moves here
        if self.history.maxlen:
            self.history.append((self.frame, sim.save()))
        diverged = [e.name for e, r in zip(sim.experiments, self.reports) if r and r.diverged]
        duration = self.options.duration
        ended = duration > 0 and self.time >= duration - 1e-9 and not self.paused
        if ended:
            self.paused = True
            self.finished = self.options.exit_at_end
        self.changes.add("frame")
        return FrameResult(self.reports, diverged, ended)

    # -- requests ------------------------------------------------------------------------------

    def play(self) -> str:
        self.paused, self.finished = False, False
        self._record("play")
        return f"playing from frame {self.frame}"

    def pause(self) -> str:
        self.paused = True
        self._record("pause")
        self.changes.add("frame")  # the paused frame is published latched
        return f"paused at frame {self.frame}"

    def step(self) -> str:
        """Advance exactly one frame, pausing first."""
        was_running = not self.paused
        self.paused = True
        self._record("step")
        self.advance()
        return f"stepped to frame {self.frame}" + (" (paused first)" if was_running else "")

    def reset(self) -> str:
        self.sim.reset()
        self._forget()
        self._record("reset")
        self.changes |= {"values", "topology", "frame"}
        return "reset to the initial conditions"

    def pin(self, vertex: int, mask: int) -> str:
        self.sim.pin(vertex, mask)
        self._record("pin", vertex=int(vertex), dof_mask=int(mask))
        return f"vertex {vertex} pinned ({format_dof(mask)} removed)"

    def unpin(self, vertex: int) -> str:
        self.sim.unpin(vertex)
        self._record("unpin", vertex=int(vertex))
        return f"vertex {vertex} unpinned"

    def drag(self, vertex: int, target, *, experiment: str = "", stiffness: float = 0.0) -> str:
        """Grab `vertex` with the drag spring toward `target` [m] given in `experiment`'s frame
        (empty: the first), or move the target when that vertex is held already with the same
        stiffness (0: the drag_stiffness setting)."""
        sim = self.sim
        name = experiment or sim.experiments[0].name
        stiffness = stiffness or None
        held = sim.drag is not None and sim.drag[0] == vertex
        if held and (stiffness is None or stiffness == sim.drag[1]):
            sim.move_drag(target, experiment=name)
            kind = "drag_move"
        else:
            sim.grab(vertex, target, experiment=name, stiffness=stiffness)
            kind = "drag_start"
            self.drag_sequence = self.interaction_count
        target = tuple(float(c) for c in target)
        # the resolved experiment, so that a re-simulation applies exactly this
        self._record(kind, vertex=int(vertex), point=target, experiment=name, stiffness=sim.drag[1])
        return (
            f"dragging vertex {vertex} toward ({target[0]:g}, {target[1]:g}, {target[2]:g}) m "
            f"with {sim.drag[1]:g} N/m"
        )

    def move_drag(self, target, *, experiment: str = "") -> None:
        """Move the held drag spring's fixed end to `target` [m] in `experiment`'s frame
        (empty: the grabbing experiment's)."""
        sim = self.sim
        sim.move_drag(target, experiment=experiment or None)
        name = experiment or sim.experiments[sim.drag_experiment].name
        point = tuple(float(c) for c in target)
        self._record("drag_move", vertex=sim.drag[0], point=point, experiment=name)

    def release(self) -> str:
        if self.sim.drag is None:
            raise ControlError("nothing is being dragged")
        vertex = self.sim.drag[0]
        self.sim.release()
        self._record("drag_end", vertex=vertex)
        return f"released vertex {vertex}"

    def set_parameters(self, values: dict) -> str:
        """Validate the changes {name: value} as a whole, then carry them out between two
        frames (one interaction each); ParameterError and nothing changed otherwise."""
        plan = parameters.plan(self.sim, self.options, values)
        if parameters.apply(self.sim, plan):
            self.changes.add("colliders")
        pacing = {"real_time", "real_time_factor", "time_step"}
        if pacing & set(values):
            self.changes.add("pacing")
        self.options = plan.options
        for name, value in values.items():
            shown = list(value) if isinstance(value, tuple) else value
            text = yaml.safe_dump(shown, default_flow_style=True).strip()
            if text.endswith("\n..."):  # PyYAML ends a bare scalar document this way
                text = text[: -len("\n...")]
            self._record("set_parameter", name=name, value=text)
        return f"set {', '.join(values)}"

    def load(self, path: str) -> str:
        """A scene file, or a mesh file put into the running scene's experiments (its
        rotation, translation and the pins that still exist are kept). On any error the
        running scene is untouched."""
        return self.apply_load(path, *self.build(path))

    def build(self, path: str) -> tuple[SceneSpec, Simulation]:
        """What loading `path` would run (the slow half of `load`, which reads nothing the
        running scene changes: it may run beside the frames, on another thread)."""
        if pathlib.Path(path).suffix.lower() in MESH_SUFFIXES:
            mesh = load_mesh(path)
            m = self.spec.mesh
            mesh = mesh.transformed(
                rotation=rotation_from_degrees(m.rotate), translation=m.translate
            )
            spec = dataclasses.replace(
                self.spec, pins=tuple(p for p in self.spec.pins if p.vertex < mesh.vertex_count)
            )
            return spec, build_simulation(spec, mesh)
        spec = load_scene(path)
        return spec, build_simulation(spec)

    def apply_load(self, path: str, spec: SceneSpec, sim: Simulation) -> str:
        """Run what `build(path)` made, between two frames."""
        self.spec, self.sim = spec, sim
        self._forget()
        self._record("load_scene", name=path)
        self.changes |= {"declarations", "publishers", "topology", "pacing", "frame"}
        return (
            f"loaded {spec.name!r} ({sim.model.vertex_count} vertices, "
            f"{len(sim.experiments)} experiments)"
        )

    def restore(self, *, frame: int | None = None, states: list[State] | None = None) -> str:
        """Continue from a frame of the history, or from the given states (one per experiment,
        in order), with the current parameters (thesis 7). A state is checked as strictly as a
        parameter change: finite, of the mesh's size, a time >= 0 and a step > 0."""
        sim = self.sim
        if states is not None:
            if len(states) != len(sim.experiments):
                raise ControlError(
                    f"{len(states)} states given; the scene has {len(sim.experiments)} experiments"
                )
            for experiment, state in zip(sim.experiments, states):
                _check_state(experiment.name, state, sim.model.vertex_count)
            snapshot = dataclasses.replace(sim.save(), states=tuple(states))
            how = "states"
        else:
            held = dict(self.history)
            if frame not in held:
                span = f"{self.history[0][0]}..{self.history[-1][0]}" if self.history else "none"
                raise ControlError(
                    f"frame {frame} is not in the history (held: {span}); send the states to "
                    "restore an older one"
                )
            snapshot = held[frame]
            how = "history"
        sim.restore(snapshot, parameters=False)
        self.reports = [None] * len(sim.experiments)
        self._record("restore", value=how)
        self.changes.add("frame")
        return f"restored frame {self.frame}; continuing with the current parameters"

    # -- helpers -------------------------------------------------------------------------------

    def _record(self, kind: str, **fields) -> None:
        self.outbox.append(
            Interaction(kind, self.interaction_count, self.frame, self.time, **fields)
        )
        self.interaction_count += 1
        if self.paused:
            # the paused frame is published again, so that what changed shows at once (a pin)
            self.changes.add("frame")

    def _forget(self) -> None:
        """After a reset or a load: no history, no reports."""
        self.history.clear()
        self.reports = [None] * len(self.sim.experiments)


def replay(session: Session, i: Interaction) -> None:
    """Carry out a recorded interaction on a session as the node did (re-simulation: its
    resim, the simulation parts). Play, pause and step only pace the run (the caller steps to
    each recorded frame); a restore from states is the caller's, since the states are in the
    recorded frames, not the interaction."""
    kind = i.kind
    if kind in ("play", "pause", "step"):
        return
    if kind == "reset":
        session.reset()
    elif kind == "pin":
        session.pin(i.vertex, i.dof_mask)
    elif kind == "unpin":
        session.unpin(i.vertex)
    elif kind in ("drag_start", "drag_move"):
        session.drag(i.vertex, i.point, experiment=i.experiment, stiffness=i.stiffness)
    elif kind == "drag_end":
        session.release()
    elif kind == "set_parameter":
        session.set_parameters({i.name: yaml.safe_load(i.value)})
    elif kind == "load_scene":
        session.load(i.name)
    elif kind == "restore" and i.value == "history":
        session.restore(frame=i.frame)
    else:
        raise ControlError(f"interaction {kind!r} cannot be replayed; known: {KINDS}")


def _check_state(name: str, state: State, vertex_count: int) -> None:
    shape = (vertex_count, 3)
    if state.positions.shape != shape or state.velocities.shape != shape:
        raise ControlError(
            f"experiment {name!r}: state has {state.positions.size} position and "
            f"{state.velocities.size} velocity values; the mesh needs {3 * vertex_count} of each"
        )
    finite = np.isfinite(state.positions).all() and np.isfinite(state.velocities).all()
    if not finite or np.abs(state.positions).max() > COORDINATE_LIMIT:
        raise ControlError(
            f"experiment {name!r}: state holds non-finite values or coordinates beyond "
            f"{COORDINATE_LIMIT:g} m"
        )
    if not (math.isfinite(state.time) and state.time >= 0):
        raise ControlError(f"experiment {name!r}: sim_time = {state.time}; must be finite, >= 0")
    if not (math.isfinite(state.time_step) and state.time_step > 0):
        raise ControlError(
            f"experiment {name!r}: time_step = {state.time_step}; must be finite and > 0 (the "
            "frame's current step)"
        )


__all__ = ["KINDS", "FrameResult", "Interaction", "RunOptions", "Session", "Simulation"]
