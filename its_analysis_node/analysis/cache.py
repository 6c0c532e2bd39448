"""The animation cache (thesis 3.3.2, 4.3.3): a fixed-size ring of past frames, packed.

Plain numpy, no ROS. Per frame and experiment it keeps everything a view needs: the vertex
positions, the membrane, bending and total force vectors, the experiment's parameters, the time
step and gravity, the pins and the drag. When full, the newest frame overwrites the oldest.

Packing, per vertex, frame and experiment (the thesis needed about 125 B), as
its_sim_node.recording.packing describes it:
- positions: 3 x uint16 in the frame's bounding box (6 B)
- membrane and bending forces: 3 x float16 each, scaled by a power of two per frame (12 B)
- total force: not stored; total = membrane + bending + m g exactly as the simulation sums it,
  plus a stored correction for the one vertex that the drag spring pulls.
18 B in all. Recomputing forces from float32 positions instead would not do: a 1e5 N/m edge
spring turns float32 rounding (6e-8 m at 0.5 m) into 0.006 N of noise, a tenth of a vertex's
weight in the thesis's scenes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from its_sim_node.errors import ControlError
from its_sim_node.recording.packing import pack_half, pack_positions, unpack_positions


@dataclasses.dataclass
class Frame:
    """One experiment at one frame: what the cache takes (float32 arrays as received) and what
    it gives back unpacked (float64). Vectors (n, 3) [m], [N]; forces None when the frame came
    without them."""

    frame: int
    sim_time: float
    time_step: float
    requested_time_step: float
    interaction_count: int
    positions: np.ndarray
    membrane: np.ndarray | None
    bending: np.ndarray | None
    total: np.ndarray | None
    parameters: dict
    pins: dict[int, int]
    drag_vertex: int = -1
    drag_target: tuple = (0.0, 0.0, 0.0)
    diverged: bool = False
    cg_iterations: int = 0


class FrameCache:
    """A ring of frames for `experiments` of a mesh with `vertex_count` vertices.

    vertex_mass_fraction: (n,) share of the total mass at each vertex (for total = membrane
    + bending + m g); capacity: frames; max_bytes: the packed arrays' bound, which may lower
    the capacity.
    """

    def __init__(
        self,
        vertex_count: int,
        experiments: list[str],
        vertex_mass_fraction,
        *,
        capacity: int = 1300,
        max_bytes: int = 512 * 2**20,
    ):
        self.vertex_count = vertex_count
        self.experiments = list(experiments)
        e, n = len(self.experiments), vertex_count
        per_frame = e * n * self.bytes_per_vertex_per_frame
        self.capacity = max(1, min(int(capacity), int(max_bytes // max(per_frame, 1))))
        c = self.capacity
        self._fraction = np.asarray(vertex_mass_fraction, float)
        self._positions = np.zeros((c, e, n, 3), np.uint16)
        self._membrane = np.zeros((c, e, n, 3), np.float16)
        self._bending = np.zeros((c, e, n, 3), np.float16)
        self._box = np.zeros((c, e, 2, 3))  # lower corner, step per unit [m]
        self._force_scale = np.ones((c, e, 2))  # membrane, bending: stored = force * scale
        self._has_forces = np.zeros((c, e), bool)
        self._residual = np.zeros((c, e, 3))  # total - (membrane + bending + m g) at the drag
        self._meta: list[list[dict | None]] = [[None] * e for _ in range(c)]
        self._start = 0  # slot of the oldest frame
        self.count = 0
        self._pending: dict[tuple, dict[int, Frame]] = {}
        self._last_key = None

    bytes_per_vertex_per_frame = 6 + 6 + 6

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self._positions, self._membrane, self._bending))

    # -- filling ----------------------------------------------------------------------------

    def add(self, experiment: str, item: Frame) -> bool:
        """Add one experiment's frame; a frame enters the ring once every experiment has
        delivered it. Returns True when a whole frame was stored."""
        index = self.experiments.index(experiment)
        key = (item.interaction_count, item.frame)  # grows along the simulation's timeline
        if key == self._last_key:
            return False  # a repeat (the paused frame is published again, latched)
        parts = self._pending.setdefault(key, {})
        parts[index] = item
        if len(parts) < len(self.experiments):
            return False
        # experiments arrive on separate topics, so a later frame of one may come first;
        # frames older than a complete one will not complete any more
        for older in [k for k in self._pending if k <= key]:
            del self._pending[older]
        if self._last_key is not None and key[1] == self._last_key[1]:
            # the same frame again after an interaction (a pause, a pin): it updates that
            # frame rather than adding one
            slot = (self._start + self.count - 1) % self.capacity
        else:
            slot = (self._start + self.count) % self.capacity
            if self.count == self.capacity:
                self._start = (self._start + 1) % self.capacity
            else:
                self.count += 1
        for e, frame in parts.items():
            self._store(slot, e, frame)
        self._last_key = key
        return True

    def _store(self, slot: int, e: int, f: Frame):
        self._positions[slot, e], lower, step = pack_positions(f.positions)
        self._box[slot, e] = (lower, step)
        has = f.membrane is not None and len(f.membrane) and f.total is not None and len(f.total)
        self._has_forces[slot, e] = bool(has)
        if has:
            for k, (packed, vectors) in enumerate(
                ((self._membrane, f.membrane), (self._bending, f.bending))
            ):
                packed[slot, e], self._force_scale[slot, e, k] = pack_half(vectors)
            self._residual[slot, e] = 0.0
            if f.drag_vertex >= 0:
                v = f.drag_vertex
                weight = self._weight(f.parameters)[v]
                membrane, bending = self._forces(slot, e, v)
                packed = membrane + bending + weight
                self._residual[slot, e] = np.asarray(f.total, float).reshape(-1, 3)[v] - packed
        self._meta[slot][e] = dict(
            frame=f.frame,
            sim_time=f.sim_time,
            time_step=f.time_step,
            requested_time_step=f.requested_time_step,
            interaction_count=f.interaction_count,
            parameters=dict(f.parameters),
            pins=dict(f.pins),
            drag_vertex=f.drag_vertex,
            drag_target=tuple(f.drag_target),
            diverged=f.diverged,
            cg_iterations=f.cg_iterations,
        )

    def _forces(self, slot: int, e: int, vertex=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """The membrane and bending forces stored at a slot for an experiment [N] (float64)."""
        membrane_scale, bending_scale = self._force_scale[slot, e]
        return (
            self._membrane[slot, e, vertex].astype(float) / membrane_scale,
            self._bending[slot, e, vertex].astype(float) / bending_scale,
        )

    def _weight(self, parameters: dict) -> np.ndarray:
        """(n, 3) m g [N] of every vertex under the frame's total mass and gravity."""
        mass = parameters.get("total_mass", 1.0) * self._fraction
        return mass[:, None] * np.asarray(parameters.get("gravity", (0, 0, -9.81)), float)

    # -- navigation (thesis 4.3.3) -----------------------------------------------------------

    def slot(self, position: int) -> int:
        """The ring slot of the frame `position` frames after the oldest (0..count-1)."""
        if not 0 <= position < self.count:
            raise IndexError(f"cache position {position} out of range 0..{self.count - 1}")
        return (self._start + position) % self.capacity

    def position_at_percent(self, percent: float) -> int:
        """0 % is the oldest frame, 100 % the newest, linearly between."""
        if self.count == 0:
            raise IndexError("the cache is empty")
        if not 0.0 <= percent <= 100.0 or percent != percent:
            raise ControlError(f"percent = {percent}; must be within 0..100")
        return int(round(percent / 100.0 * (self.count - 1)))

    def percent_of(self, position: int) -> float:
        return 100.0 if self.count <= 1 else 100.0 * position / (self.count - 1)

    def get(self, position: int, experiment: str) -> Frame:
        """One experiment of a cached frame, unpacked."""
        s = self.slot(position)
        e = self.experiments.index(experiment)
        x = unpack_positions(self._positions[s, e], *self._box[s, e])
        meta = self._meta[s][e]
        membrane = bending = total = None
        if self._has_forces[s, e]:
            membrane, bending = self._forces(s, e)
            total = membrane + bending + self._weight(meta["parameters"])
            if meta["drag_vertex"] >= 0:
                total[meta["drag_vertex"]] += self._residual[s, e]
        return Frame(positions=x, membrane=membrane, bending=bending, total=total, **meta)

    def frame_numbers(self) -> list[int]:
        return [self._meta[self.slot(p)][0]["frame"] for p in range(self.count)]

    def magnitudes(self, kind: str, experiments: list[str] | None = None) -> np.ndarray:
        """Every cached value of |force kind| (membrane, bending or total) of the experiments,
        all frames, as one float32 array [N] (the histogram's cache scope)."""
        chunks = []
        for name in experiments or self.experiments:
            for position in range(self.count):
                frame = self.get(position, name)
                vectors = getattr(frame, kind)
                if vectors is not None:
                    chunks.append(np.linalg.norm(vectors, axis=1).astype(np.float32))
        return np.concatenate(chunks) if chunks else np.zeros(0, np.float32)
