"""A recording as data: the tables and arrays an analyst takes from an ITS session.

    from its_analysis_node import Recording
    rec = Recording("out/demo/cylinder_drop.mcap")
    rec.experiments                      # ['stiff', 'stiff_flexible', ...]
    rec.figures()                        # a DataFrame: one row per experiment and frame
    rec.parameters("stiff")              # what each frame was stepped with
    rec.interactions()                   # pins, drags, parameter changes, in order
    frames, x = rec.positions("stiff", frames=range(0, 100))   # (k,), (k, vertices, 3)
    frames, f = rec.forces("stiff", "total")

Every call streams the file (memory-mapped, chunk by chunk, each message decoded as it comes,
by the definitions the file embeds: recording/schemas.py), so a recording larger than memory
works and only what is asked for is kept. A frame published more than once (a paused session
publishes its frame again) is taken once, as first recorded. Only the first ITS session the file
holds is read (as `its resim` re-runs it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from its_msgs.msg import ExperimentState, Interaction, MeshTopology
from its_sim_node.errors import RecordingError
from its_sim_node.recording import bag
from its_sim_node.ros import topics

from .names import FORCE_KINDS

FORCES = {kind: f"{kind}_force" for kind in FORCE_KINDS}  # kind -> ExperimentState field
VERTEX_FIELDS = ("positions", "velocities", *FORCES.values())  # per vertex, xyz
FIGURES = (
    "sim_time",
    "time_step",
    "requested_time_step",
    "step_count",
    "rejected_step_count",
    "cg_iterations",
    "cg_residual",
    "cg_converged",
    "diverged",
    "paused",
    "contact_count",
    "drag_vertex",
)


@dataclasses.dataclass(frozen=True)
class Topology:
    """The mesh the experiments share: triangles (t, 3), rest positions (n, 3) [m], the lumped
    vertex masses (n,) [kg]; the ITS session the recording's first topology names."""

    scene: str
    triangles: np.ndarray
    rest_positions: np.ndarray
    vertex_masses: np.ndarray
    session: str

    @property
    def vertex_count(self) -> int:
        return len(self.rest_positions)


class Recording:
    """An ITS recording (an MCAP file `its record` or `its launch --record` wrote) as data."""

    def __init__(self, path):
        self.path = path
        # topics and counts; whole and intact, or a RecordingError naming what is wrong
        self.summary = bag.summarize(path)
        # what the recorder kept of each state (stores.STORES; earlier ITS kept every field)
        self.store = bag.store_of(path, checked=True)
        topology = None
        for record in self._records():
            if record.topic == topics.TOPOLOGY:
                topology = record.decode(MeshTopology)
                break
        if topology is None:
            raise RecordingError(f"{path} holds no {topics.TOPOLOGY}; not an ITS recording")
        self.experiments: list[str] = list(topology.experiments)
        self.topology = Topology(
            scene=topology.scene,
            triangles=np.asarray(topology.triangles, np.int64).reshape(-1, 3),
            rest_positions=np.asarray(topology.rest_positions, np.float64).reshape(-1, 3),
            vertex_masses=np.asarray(topology.vertex_masses, np.float64),
            session=topology.session,
        )

    def __repr__(self) -> str:
        return (
            f"Recording({str(self.path)!r}: scene {self.topology.scene!r}, "
            f"{self.topology.vertex_count} vertices, experiments {', '.join(self.experiments)}, "
            f"store {self.store})"
        )

    # -- tables ------------------------------------------------------------------------------

    def figures(self, experiment: str | None = None):
        """A DataFrame, one row per experiment and frame (in the order recorded): experiment,
        frame, the step's figures (FIGURES: time, steps, CG, divergence, contacts, drag) and the
        kinetic energy [J] (the topology's lumped vertex masses)."""
        import pandas

        masses = self.topology.vertex_masses
        rows = []
        for state in self._states(experiment):
            v = np.asarray(state.velocities, np.float64).reshape(-1, 3)
            row = {"experiment": state.experiment, "frame": int(state.frame)}
            row.update({name: getattr(state, name) for name in FIGURES})
            row["kinetic_energy"] = (
                0.5 * float(masses @ np.einsum("ij,ij->i", v, v)) if len(v) else math.nan
            )
            rows.append(row)
        return pandas.DataFrame(rows, columns=["experiment", "frame", *FIGURES, "kinetic_energy"])

    def parameters(self, experiment: str | None = None):
        """A DataFrame of the parameters each frame was stepped with, one row per experiment and
        frame (a change shows as the first frame with the new value)."""
        import pandas

        rows = []
        for state in self._states(experiment):
            p = state.parameters
            row = {"experiment": state.experiment, "frame": int(state.frame)}
            for name in p.get_fields_and_field_types():
                value = getattr(p, name)
                if name == "gravity":
                    row.update({f"gravity_{a}": float(g) for a, g in zip("xyz", value)})
                else:
                    row[name] = value
            rows.append(row)
        return pandas.DataFrame(rows)

    def interactions(self):
        """A DataFrame of every interaction and parameter change, in the order carried out:
        sequence, frame (frames stepped before it), kind, experiment, vertex, dof_mask, point
        (x, y, z) [m], stiffness [N/m], name and value (set_parameter: the parameter, YAML)."""
        import pandas

        rows = []
        for record in self._records():
            if record.topic != topics.INTERACTIONS:
                continue
            i = record.decode(Interaction)
            if i.session != self.topology.session:
                continue
            row = {
                "sequence": int(i.sequence),
                "frame": int(i.frame),
                "kind": i.kind,
                "experiment": i.experiment,
                "vertex": int(i.vertex),
                "dof_mask": int(i.dof_mask),
            }
            row.update({f"point_{a}": float(c) for a, c in zip("xyz", i.point)})
            row.update({"stiffness": float(i.stiffness), "name": i.name, "value": i.value})
            rows.append(row)
        table = pandas.DataFrame(rows)
        return table.sort_values("sequence", ignore_index=True) if rows else table

    # -- per vertex --------------------------------------------------------------------------

    def positions(self, experiment: str, frames=None) -> tuple[np.ndarray, np.ndarray]:
        """(frame numbers (k,), positions (k, vertices, 3) [m]) of an experiment, for the
        recorded frames among `frames` (any iterable of frame numbers; None: all)."""
        return self._vertex_arrays(experiment, "positions", frames)

    def velocities(self, experiment: str, frames=None) -> tuple[np.ndarray, np.ndarray]:
        """As positions, the vertices' velocities [m/s]."""
        return self._vertex_arrays(experiment, "velocities", frames)

    def forces(self, experiment: str, kind: str = "total", frames=None):
        """As positions, the force of `kind` on every vertex [N] (membrane, bending or total;
        frames recorded without forces give NaN)."""
        if kind not in FORCES:
            raise RecordingError(f"force kind {kind!r} unknown; allowed: {', '.join(FORCES)}")
        return self._vertex_arrays(experiment, FORCES[kind], frames)

    # -- reading -----------------------------------------------------------------------------

    def _records(self):
        return bag.read_records(self.path, checked=True)

    def _experiment(self, experiment: str | None) -> str | None:
        if experiment is not None and experiment not in self.experiments:
            raise RecordingError(
                f"experiment {experiment!r} is not in {self.path}; it holds "
                f"{', '.join(self.experiments)}"
            )
        return experiment

    def _states(self, experiment: str | None = None, frames=None):
        """The session's states of `experiment` (None: every one), each frame once, as
        recorded; with `frames`, only those frame numbers."""
        experiment = self._experiment(experiment)
        wanted = None if frames is None else {int(f) for f in frames}
        topic = None if experiment is None else topics.state(experiment)
        seen: set[tuple[str, int]] = set()
        for record in self._records():
            if not topics.is_state(record.topic) or (topic and record.topic != topic):
                continue
            state = record.decode(ExperimentState)
            key = (state.experiment, int(state.frame))
            if state.session != self.topology.session or key in seen:
                continue
            if wanted is not None and key[1] not in wanted:
                continue
            seen.add(key)
            yield state

    @property
    def vertex_fields(self) -> tuple[str, ...]:
        """The per-vertex fields (of VERTEX_FIELDS) its states were recorded with."""
        if self.store == "no-forces":
            return tuple(f for f in VERTEX_FIELDS if f not in FORCES.values())
        return VERTEX_FIELDS

    def _vertex_frames(self, experiment: str, fields=None, frames=None):
        """(state, {field: (vertices, 3) float32}) of each of the experiment's frames (as
        _states), for `fields` of VERTEX_FIELDS (None: vertex_fields): NaN where a frame was
        recorded without one."""
        if experiment is None:
            raise RecordingError(f"name an experiment; {self.path} holds {self.experiments}")
        fields = self.vertex_fields if fields is None else fields
        if set(fields) - set(self.vertex_fields):
            raise RecordingError(
                f"{self.path} was recorded with --store no-forces: its states carry no forces; "
                f"`its resim {self.path} --to FULL.mcap` writes it again with them"
            )
        n = self.topology.vertex_count
        absent = np.full((n, 3), np.nan, np.float32)
        for state in self._states(experiment, frames):
            arrays = {}
            for field in fields:
                values = np.asarray(getattr(state, field), np.float32)
                arrays[field] = values.reshape(n, 3) if len(values) else absent
            yield state, arrays

    def _vertex_arrays(self, experiment: str, field: str, frames):
        numbers, blocks = [], []
        for state, arrays in self._vertex_frames(experiment, (field,), frames):
            numbers.append(int(state.frame))
            blocks.append(arrays[field])
        if not blocks:
            n = self.topology.vertex_count
            return np.zeros(0, np.int64), np.zeros((0, n, 3), np.float32)
        return np.asarray(numbers, np.int64), np.stack(blocks)
