"""The Rerun view of an ITS session: the one module that talks to Rerun.

Takes an explicit `rr.RecordingStream` (testable in memory) and plain numpy data. Entities:
    world/<exp>                 transform: the experiment's display offset
    world/<exp>/mesh            Mesh3D, topology static; positions and histogram colours per frame
    world/<exp>/wireframe       LineStrips3D of the edges (optional)
    world/<exp>/forces          Arrows3D of the histogram's force kind (optional)
    world/<exp>/points          Points3D control points (optional); world/<exp>/pinned: pins
    world/<exp>/drag            the drag spring while dragging
    world/<exp>/colliders/<c>   Ellipsoids3D / Boxes3D while enabled
    histogram/<exp>/bars        LineStrips2D: a bar a segment, in its colour (2D view)
    histogram/<exp>/axis        Points2D labels: the range's ends [N], the tallest count
    time_step/<exp>/{current,requested}   Scalars [ms] (thesis Fig. 7, region I)
    parameters/<exp>            TextDocument: parameters in force, histogram range, status
Timelines: `sim_time` (seconds) and `frame`.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from its_sim_node.physics import terms

from ..analysis.histogram import segment_colors

PIN_COLOR = (40, 90, 255)
POINT_COLOR = (40, 200, 60)
DRAG_COLOR = (255, 40, 40)
COLLIDER_COLOR = (150, 150, 150, 120)
# The histogram's drawing: segments over HISTOGRAM_WIDTH, the tallest bar 1 high (y down in a 2D
# view: bars are drawn upward from 0 to -height), the labels beneath the axis
HISTOGRAM_WIDTH = 2.0
AXIS_COLOR = (200, 200, 200)
SCOPE_TEXT = {"frame": "this frame", "cache": "all cached frames"}


def blueprint(
    experiments: list[str], *, center=(0.0, 0.0, 0.0), extent: float = 1.0
) -> rrb.Blueprint:
    """The experiments side by side (thesis Figs. 7, 9, 11, 14), each with its histogram (or
    parameters) and time-step plot beneath it (`_panels`). Each 3D view looks at the rest mesh
    (centre [m], largest extent [m]) from the front, a little from the side and above, z up."""
    c = np.asarray(center, float)
    eye = rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=c + extent * np.array([0.7, -1.9, 1.1]),
        look_target=c,
        eye_up=(0.0, 0.0, 1.0),
    )
    views = [rrb.Spatial3DView(origin=f"world/{e}", name=e, eye_controls=eye) for e in experiments]
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(*views),
            rrb.Horizontal(*[_panels(e) for e in experiments]),
            row_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _panels(experiment: str) -> rrb.Vertical:
    """Beneath an experiment's 3D view: its histogram (bars in their segments' colours, the
    colour legend of the mesh) or its parameters, and its time steps; no legend over the data
    (the titles say which line is which)."""
    histogram = rrb.Spatial2DView(
        origin=f"histogram/{experiment}",
        name=f"{experiment}: force histogram",
        visual_bounds=rrb.VisualBounds2D(
            x_range=(-0.05 * HISTOGRAM_WIDTH, 1.05 * HISTOGRAM_WIDTH), y_range=(-1.5, 0.3)
        ),
    )
    parameters = rrb.TextDocumentView(
        origin=f"parameters/{experiment}", name=f"{experiment}: parameters"
    )
    time_step = rrb.TimeSeriesView(
        origin=f"time_step/{experiment}",
        name="time step [ms]: current (thick), requested (thin)",
        plot_legend=rrb.PlotLegend(visible=False),
    )
    return rrb.Vertical(rrb.Tabs(histogram, parameters), time_step, row_shares=[3, 2])


class RerunView:
    """Logs an ITS session to `recording`.

    wireframe: draw the edges; arrows: draw the force vectors of the histogram's kind;
    points: draw every vertex's control point (pins are always drawn).
    """

    def __init__(
        self,
        recording: rr.RecordingStream,
        *,
        wireframe: bool = False,
        arrows: bool = True,
        points: bool = False,
    ):
        self.rec = recording
        self.wireframe, self.arrows, self.points = wireframe, arrows, points
        self.experiments: list[str] = []
        self.center = np.zeros(3)
        self._edges = None
        self.extent = 1.0
        self._forces: dict[str, np.ndarray] = {}
        self._positions: dict[str, np.ndarray] = {}
        self._parameters: dict[str, str] = {}
        self._histogram_text: dict[str, str] = {}
        self._logged_text: dict[str, str] = {}
        self._axis_labels: dict[str, list[str]] = {}  # the histogram's labels as logged last

    def _time(self, frame: int, sim_time: float):
        self.rec.set_time("frame", sequence=int(frame))
        self.rec.set_time("sim_time", duration=float(sim_time))

    def topology(self, *, experiments, triangles, rest_positions, edges, color, spacing):
        """The mesh every experiment shares, logged once as static data."""
        self.experiments = list(experiments)
        triangles = np.asarray(triangles, np.uint32).reshape(-1, 3)
        rest = np.asarray(rest_positions, np.float32).reshape(-1, 3)
        self._edges = np.asarray(edges, np.int64).reshape(-1, 2)
        self.extent = float(np.ptp(rest, axis=0).max()) or 1.0
        self.center = (rest.min(axis=0) + rest.max(axis=0)) / 2
        rgb = tuple(int(round(255 * c)) for c in color)
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for index, name in enumerate(self.experiments):
            self.rec.log(
                f"world/{name}",
                rr.Transform3D(translation=[index * float(s) for s in spacing]),
                static=True,
            )
            self.rec.log(
                f"world/{name}/mesh",
                rr.Mesh3D(vertex_positions=rest, triangle_indices=triangles, albedo_factor=rgb),
                static=True,
            )
            self.rec.log(
                f"time_step/{name}/current",
                rr.SeriesLines(names=f"{name} current", widths=2.5, colors=(255, 170, 40)),
                static=True,
            )
            self.rec.log(
                f"time_step/{name}/requested",
                rr.SeriesLines(names=f"{name} requested", widths=1.0, colors=(170, 170, 170)),
                static=True,
            )

    def frame(
        self,
        name: str,
        *,
        frame: int,
        sim_time: float,
        positions,
        forces=None,
        pins=None,
        drag=None,
        time_step: float,
        requested_time_step: float,
        parameters: dict | None = None,
        status: str = "",
    ):
        """One experiment's frame: positions, pins, drag, time step, parameter panel.
        forces: (n, 3) of the histogram's kind [N], drawn as arrows when colours arrive."""
        self._time(frame, sim_time)
        x = np.asarray(positions, np.float32).reshape(-1, 3)
        self._positions[name] = x
        self.rec.log(f"world/{name}/mesh", rr.Mesh3D.from_fields(vertex_positions=x))
        if self.wireframe and self._edges is not None:
            self.rec.log(
                f"world/{name}/wireframe",
                rr.LineStrips3D(x[self._edges], radii=0.001, colors=(30, 30, 30)),
            )
        if self.points:
            self.rec.log(f"world/{name}/points", rr.Points3D(x, radii=0.006, colors=POINT_COLOR))
        pinned = sorted(pins or {})
        self.rec.log(
            f"world/{name}/pinned",
            rr.Points3D(x[pinned] if pinned else np.zeros((0, 3)), radii=0.015, colors=PIN_COLOR),
        )
        if drag is not None:
            vertex, target = drag
            self.rec.log(
                f"world/{name}/drag",
                rr.LineStrips3D([[x[vertex], target]], radii=0.004, colors=DRAG_COLOR),
            )
        else:
            self.rec.log(f"world/{name}/drag", rr.Clear(recursive=False))
        self._forces[name] = None if forces is None else np.asarray(forces, np.float32)
        self.rec.log(f"time_step/{name}/current", rr.Scalars(1e3 * time_step))
        self.rec.log(f"time_step/{name}/requested", rr.Scalars(1e3 * requested_time_step))
        if parameters is not None:
            self._parameters[name] = _parameter_table(parameters, status)
        self._log_text(name)

    def histogram(
        self,
        name: str,
        *,
        frame: int,
        sim_time: float,
        boundaries,
        counts,
        segments,
        force: str,
        mode: str,
        scope: str,
        all_experiments: bool,
    ):
        """The frame's histogram: vertex colours by segment, the bars, the arrows.
        force, mode, scope: the names of the policy's tables (analysis/policy.py)."""
        self._time(frame, sim_time)
        boundaries = np.asarray(boundaries, float)
        counts = np.asarray(counts, float)
        palette = segment_colors(len(counts))
        colors = palette[np.asarray(segments, np.int64)]
        self.rec.log(f"world/{name}/mesh", rr.Mesh3D.from_fields(vertex_colors=colors))
        self._log_bars(name, boundaries, counts, palette)
        forces = self._forces.get(name)
        x = self._positions.get(name)
        if self.arrows and forces is not None and x is not None and len(forces) == len(x):
            longest = float(np.linalg.norm(forces, axis=1).max()) or 1.0
            scale = 0.12 * self.extent / longest
            self.rec.log(
                f"world/{name}/forces",
                rr.Arrows3D(origins=x, vectors=forces * scale, colors=colors, radii=0.002),
            )
        scope_text = SCOPE_TEXT.get(scope, scope) + (", all experiments" if all_experiments else "")
        self._histogram_text[name] = (
            f"\n\n**Histogram**: {force} force, {mode}, {scope_text}\n\n"
            f"range {boundaries[0]:.4g} .. {boundaries[-1]:.4g} N in {len(counts)} segments "
            f"(blue weak, red strong)"
        )
        self._log_text(name)

    def _log_bars(self, name: str, boundaries, counts, palette):
        """The histogram as coloured boxes, one a segment (Rerun's bar chart has one colour),
        the range's ends and the tallest count written beneath and above."""
        scale = HISTOGRAM_WIDTH / ((boundaries[-1] - boundaries[0]) or 1.0)
        left = (boundaries[:-1] - boundaries[0]) * scale
        width = np.diff(boundaries) * scale
        tallest = float(counts.max()) if len(counts) else 0.0
        height = counts / (tallest or 1.0)
        middle = left + width / 2
        self.rec.log(  # a bar: a line as wide as its segment (Rerun's boxes are outlines)
            f"histogram/{name}/bars",
            rr.LineStrips2D(
                np.stack(
                    [np.column_stack([middle, 0 * height]), np.column_stack([middle, -height])], 1
                ),
                radii=0.45 * width,
                colors=palette,
            ),
        )
        labels = [f"{boundaries[0]:.3g} N", f"{boundaries[-1]:.3g} N", f"{tallest:.0f} vertices"]
        if labels == self._axis_labels.get(name):
            return  # as logged last: the latest stays in force
        self._axis_labels[name] = labels
        self.rec.log(
            f"histogram/{name}/axis",
            rr.Points2D(
                [[0.0, 0.12], [HISTOGRAM_WIDTH, 0.12], [0.5 * HISTOGRAM_WIDTH, -1.42]],
                radii=0.0,
                colors=AXIS_COLOR,
                labels=labels,
                show_labels=True,
            ),
        )

    def _log_text(self, name: str):
        text = self._parameters.get(name, "") + self._histogram_text.get(name, "")
        if text and text != self._logged_text.get(name):
            self._logged_text[name] = text
            self.rec.log(f"parameters/{name}", rr.TextDocument(text, media_type="text/markdown"))

    def colliders(self, colliders, *, frame: int = 0, sim_time: float = 0.0):
        """colliders: (name, shape 'sphere'|'cube', centre [m], size [m], enabled)."""
        self._time(frame, sim_time)
        for experiment in self.experiments:
            for name, shape, center, size, enabled in colliders:
                path = f"world/{experiment}/colliders/{name}"
                if not enabled:
                    self.rec.log(path, rr.Clear(recursive=False))
                    continue
                shape_type = rr.Ellipsoids3D if shape == "sphere" else rr.Boxes3D
                self.rec.log(
                    path,
                    shape_type(
                        centers=[center],
                        half_sizes=[[size] * 3],
                        colors=COLLIDER_COLOR,
                        fill_mode="solid",
                    ),
                )


def _parameter_table(p: dict, status: str) -> str:
    rows = [
        ("membrane stiffness", f"{p['membrane_stiffness']:g} N/m"),
        ("membrane damping", f"{p['membrane_damping']:g} N s/m"),
        ("bending model", p["bending_model"]),
        (
            "bending stiffness",
            f"{p['bending_stiffness']:g} " + terms.BENDINGS[p["bending_model"]].stiffness_unit,
        ),
        ("bending damping", f"{p['bending_damping']:g}"),
        ("integrator", p["integrator"]),
        (
            "requested time step",
            f"{p['requested_time_step']:g} s" + (" (adaptive)" if p["adaptive_time_step"] else ""),
        ),
        ("total mass", f"{p['total_mass']:g} kg"),
        ("gravity", "(" + ", ".join(f"{g:g}" for g in p["gravity"]) + ") m/s^2"),
    ]
    table = "| parameter | value |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)
    return table + (f"\n\n{status}" if status else "")
