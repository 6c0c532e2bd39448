"""`its sweep SCENE NAME=V1,V2,... [NAME=...]`: every combination of some experiment
parameters, run side by side as the experiments of one recorded session, summarised.

The scene's first experiment (or --base) is the template: each combination of the given values
becomes one experiment (`<base>_<k>`, in the order of the cartesian product, the last axis
fastest), written as a scene file beside the outputs. `its launch --headless --fast --record`
runs it for the duration, on --sim-nodes simulation nodes, with a progress bar from the frames
it publishes. The recording is then read back into one row per experiment: its parameters,
frames, integrator steps and rejected steps, CG iterations a frame, the frames that diverged,
and the mechanical energy of its last frame, written as CSV and drawn as a plot.

Only experiment parameters vary: the settings (time_step, gravity, ...) are shared by every
experiment of a run, so a sweep over them is several runs, not one.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import pathlib
import re
import subprocess
import sys
import time

import numpy as np
import yaml

from its_sim_node.errors import SceneError, UsageError
from its_sim_node.physics.model import Material, Settings
from its_sim_node.scene import headless

from ..data.names import PER_FRAME, PER_VERTEX

SWEPT = tuple(f.name for f in dataclasses.fields(Material))  # what a sweep may vary
LIMIT = 256  # experiments one sweep may make
COLUMNS = (
    "frames",
    "steps",
    "rejected_steps",
    "cg_iterations_mean",
    "cg_iterations_max",
    "diverged_frames",
    "first_diverged_frame",
    "final_energy_J",
    "final_state",  # headless.digest of the last published state: equal when bit for bit
)


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter and its values, in the order given."""

    name: str
    values: tuple


def parse_axes(texts: list[str]) -> list[Axis]:
    """NAME=V1,V2,... each, the values read as YAML; UsageError naming what is wrong."""
    if not texts:
        raise UsageError(f"give at least one NAME=V1,V2,...; NAME is one of {', '.join(SWEPT)}")
    axes: list[Axis] = []
    for text in texts:
        name, sep, values = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"{text!r}: give NAME=V1,V2,... (e.g. membrane_stiffness=1000,5000)")
        if name not in SWEPT:
            raise UsageError(
                f"{name!r} is not an experiment parameter; a sweep varies "
                f"{', '.join(SWEPT)} (settings such as time_step are shared by every "
                "experiment of a run: sweep them with one run each)"
            )
        if any(a.name == name for a in axes):
            raise UsageError(f"{name} is given twice; give all its values in one NAME=...")
        items = [v.strip() for v in values.split(",")]
        if not all(items):
            raise UsageError(f"{name}={values}: an empty value; give V1,V2,... without gaps")
        try:
            parsed = tuple(yaml.safe_load(v) for v in items)
        except yaml.YAMLError:
            raise UsageError(f"{name}={values}: a value is not valid YAML") from None
        if any(a == b for k, a in enumerate(parsed) for b in parsed[k + 1 :]):
            raise UsageError(f"{name}={values}: a value is given twice")
        axes.append(Axis(name, parsed))
    return axes


@dataclasses.dataclass(frozen=True)
class Figure:
    """A figure of a run's last frame its table gets a column for: a per-frame figure of `its
    plot` (kinetic_energy, cg_iterations, ...) or, with a vertex, a per-vertex one (height:120,
    speed:120, total_force:120: the force's magnitude [N])."""

    name: str
    vertex: int = -1

    @property
    def column(self) -> str:
        return self.name if self.vertex < 0 else f"{self.name}_{self.vertex}"


def parse_figure(text: str, where: str = "--figure") -> Figure:
    """NAME or NAME:VERTEX (where: what gave it, for the error); UsageError naming what is
    allowed."""
    name, _, vertex = text.partition(":")
    if name in PER_FRAME and not vertex:
        return Figure(name)
    if name in PER_VERTEX:
        try:
            index = int(vertex)
        except ValueError:
            index = -1
        if index >= 0:
            return Figure(name, index)
        raise UsageError(f"{where} {text}: {name} is a vertex's; give {name}:VERTEX")
    raise UsageError(
        f"{where} {text}: one of {', '.join(PER_FRAME)}, or VERTEX's "
        f"{', '.join(f'{n}:VERTEX' for n in PER_VERTEX)}"
    )


def figures_of(spec, given=()) -> tuple[Figure, ...]:
    """The figures the scene names (its figures: list) and then those given, each once;
    UsageError for an unknown one or a vertex the mesh lacks."""
    figures = [parse_figure(text, f"{spec.path}: figures:") for text in spec.figures]
    figures += [f for f in given if f not in figures]
    vertices = None
    for f in figures:
        if f.vertex < 0:
            continue
        if vertices is None:
            from its_sim_node.scene.spec import build_mesh

            vertices = build_mesh(spec).vertex_count
        if f.vertex >= vertices:
            raise UsageError(
                f"figure {f.name}:{f.vertex}: the mesh has {vertices} vertices (0..{vertices - 1})"
            )
    return tuple(dict.fromkeys(figures))


def figure_value(figure: Figure, *, x, v, masses, fields: dict, force) -> float:
    """A figure of a last frame: x, v its published positions and velocities (n, 3), masses
    the vertices' (n,), fields its per-frame figures by name (time_step, cg_iterations, ...),
    force(kind) the (n, 3) forces of a kind (membrane, bending, total)."""
    name, i = figure.name, figure.vertex
    if name == "kinetic_energy":
        return 0.5 * float(masses @ np.einsum("ij,ij->i", v, v))
    if name in PER_FRAME:
        return float(fields[name])
    if name == "height":
        return float(x[i, 2])
    if name == "speed":
        return float(np.linalg.norm(v[i]))
    return float(np.linalg.norm(force(name.removesuffix("_force"))[i]))


@dataclasses.dataclass(frozen=True)
class Plan:
    """The sweep's scene (as YAML data), its experiments' names and their parameters."""

    data: dict
    names: tuple[str, ...]
    parameters: tuple[dict, ...]
    base: str
    figures: tuple[Figure, ...] = ()


def template(scene: pathlib.Path, base: str | None = None) -> tuple[dict, dict, str]:
    """The scene file's data (its mesh file's path made absolute, its duration dropped), its
    base experiment (the first, or `base`) and that experiment's name."""
    try:
        data = yaml.safe_load(scene.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise SceneError(f"{scene}: cannot be read as a scene ({error})") from None
    if not isinstance(data, dict) or not isinstance(data.get("experiments"), list):
        raise SceneError(f"{scene}: needs a mapping with a list of experiments")
    templates = {e.get("name"): e for e in data["experiments"] if isinstance(e, dict)}
    if base is None:
        base = next(iter(templates), None)
    if base not in templates:
        known = ", ".join(map(str, templates))
        raise UsageError(f"--base {base}: the scene has no such experiment; it has {known}")
    data = dict(data)
    mesh = data.get("mesh")
    if isinstance(mesh, dict) and isinstance(mesh.get("file"), str):  # from the new place too
        path = pathlib.Path(mesh["file"])
        if not path.is_absolute():
            data["mesh"] = {**mesh, "file": str((scene.parent / path).resolve())}
    data.pop("duration", None)
    return data, templates[base], base


def plan(scene: pathlib.Path, axes: list[Axis], *, base: str | None = None, figures=()) -> Plan:
    """The scene whose experiments are the combinations, validated as a scene file is; its
    figures the scene's and then `figures`."""
    from its_sim_node.scene.spec import parse_scene

    data, experiment, base = template(scene, base)
    count = math.prod(len(a.values) for a in axes)
    if count > LIMIT:
        raise UsageError(f"{count} combinations; a sweep makes at most {LIMIT} experiments")
    width = len(str(count - 1))
    names, parameters, experiments = [], [], []
    for k, combination in enumerate(itertools.product(*(a.values for a in axes))):
        values = dict(zip((a.name for a in axes), combination))
        name = f"{base}_{k:0{width}d}"
        names.append(name)
        parameters.append(values)
        experiments.append({**experiment, **values, "name": name})
    data = {**data, "name": f"{data.get('name', scene.stem)}_sweep", "experiments": experiments}
    try:  # the same checks as a scene file's, the experiment named by its combination
        spec = parse_scene(data, source=f"the sweep of {scene}")
    except SceneError as error:

        def named(match):
            k = int(match.group(1))
            given = ", ".join(f"{n}={v}" for n, v in parameters[k].items())
            return f"experiment {names[k]} ({given})"

        raise SceneError(re.sub(r"experiments\[(\d+)\]", named, str(error))) from None
    return Plan(data, tuple(names), tuple(parameters), base, figures_of(spec, figures))


def run(
    scene: pathlib.Path,
    axes: list[Axis],
    *,
    duration: float,
    out: pathlib.Path,
    sim_nodes: int = 1,
    base: str | None = None,
    figures=(),
    stream=sys.stderr,
) -> dict:
    """Run the sweep, write its scene, recording, log, CSV and plot into `out`; the paths."""
    sweep = plan(scene, axes, base=base, figures=figures)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{scene.stem}-sweep"
    paths = {kind: out / f"{stem}.{kind}" for kind in ("yaml", "mcap", "log", "csv", "png")}
    paths["yaml"].write_text(yaml.safe_dump(sweep.data, sort_keys=False))
    paths["mcap"].unlink(missing_ok=True)
    its = pathlib.Path(sys.executable).with_name("its")
    command = [str(its), "launch", str(paths["yaml"]), "--headless", "--fast", "--no-ui"]
    command += ["--duration", str(duration), "--record", str(paths["mcap"])]
    command += ["--sim-nodes", str(min(sim_nodes, len(sweep.names)))]
    frames = frames_in(sweep.data, duration)
    with open(paths["log"], "w") as log:
        launcher = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, text=True)
        try:
            _follow(launcher, sweep.names[0], frames, len(sweep.names), stream)
        finally:
            if launcher.poll() is None:
                launcher.terminate()
                launcher.wait(timeout=30)
    if launcher.returncode != 0:
        tail = paths["log"].read_text().strip().splitlines()[-3:]
        raise UsageError(
            f"the sweep's run failed (exit {launcher.returncode}); {paths['log']} ends: "
            + " | ".join(tail)
        )
    rows = summarize(paths["mcap"], sweep)
    write_csv(paths["csv"], rows, axes, extra=[f.column for f in sweep.figures])
    plot(paths["png"], rows, axes, title=f"{scene.stem}: {len(rows)} experiments, {duration:g} s")
    return {"rows": rows, "figures": sweep.figures, **paths}


def frames_in(data: dict, duration: float) -> int:
    """The frames a run of scene data lasts for `duration` simulated seconds (at least one)."""
    step = float((data.get("globals") or {}).get("time_step", Settings.time_step))
    return max(1, round(duration / step))


def _follow(launcher, first: str, frames: int, count: int, stream) -> None:
    """Show the progress of the run from its first experiment's frames until it ends."""
    from its_msgs.msg import ExperimentState
    from its_sim_node.ros import topics
    from its_sim_node.ros.client import Client
    from its_sim_node.ros.qos import STATES

    seen = {"frame": 0}
    started = None
    bar = _Bar(stream, frames, unit="frame", note=f"{count} experiments")
    with Client("its_sweep_progress", timeout=5.0) as client:
        client.node.create_subscription(
            ExperimentState,
            topics.state(first),
            lambda m: seen.__setitem__("frame", max(seen["frame"], m.frame)),
            STATES,  # the last frames too, when the run is ahead of this subscription
        )
        while launcher.poll() is None:
            client.spin_until(lambda: False, timeout=0.2)
            if seen["frame"] and started is None:
                started = (time.monotonic(), seen["frame"])
            bar.show(seen["frame"], started)
    if launcher.returncode == 0:  # a scripted run ends at its duration: every frame is done
        bar.show(frames, started)
    bar.done(launcher.returncode == 0)


class _Bar:
    """A progress bar on a terminal (redrawn in place), a line every tenth otherwise: `unit`s
    done of `total`, the rate and the time left."""

    WIDTH = 30

    def __init__(self, stream, total: int, *, unit: str, note: str):
        self.stream, self.total, self.unit, self.note = stream, total, unit, note
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._shown = -1

    def show(self, done: int, started) -> None:
        """started: (monotonic time, units done then) the rate counts from, or None."""
        fraction = min(done / self.total, 1.0)
        rate = ""
        if started is not None and done > started[1]:
            per = (done - started[1]) / max(time.monotonic() - started[0], 1e-9)
            rate = f", {per:.1f} {self.unit}s/s, {(self.total - done) / per:.0f} s left"
        text = (
            f"its sweep: [{'#' * round(self.WIDTH * fraction):<{self.WIDTH}}] "
            f"{100 * fraction:3.0f} % {self.unit} {done}/{self.total} ({self.note}{rate})"
        )
        if self.tty:
            self.stream.write(f"\r{text}\033[K")
            self.stream.flush()
        elif int(10 * fraction) > self._shown:
            self._shown = int(10 * fraction)
            print(text, file=self.stream, flush=True)

    def done(self, ok: bool) -> None:
        if self.tty:
            self.stream.write("\n" if ok else "\r\033[K")
            self.stream.flush()


def summarize(path: pathlib.Path, sweep: Plan) -> list[dict]:
    """One row per experiment of the recording: its parameters and what its run did."""
    from its_msgs.msg import ExperimentState
    from its_sim_node.physics.state import Control
    from its_sim_node.recording import bag
    from its_sim_node.ros import topics
    from its_sim_node.scene.spec import build_simulation, parse_scene

    last: dict[str, dict[int, ExperimentState]] = {name: {} for name in sweep.names}
    for record in bag.read_records(path, checked=True):
        if topics.is_state(record.topic):
            state = record.decode(ExperimentState)
            if state.experiment in last:
                last[state.experiment][state.frame] = state  # a paused frame's last repeat
    sim = build_simulation(parse_scene(sweep.data, source=str(path)))
    rows = []
    for index, (name, values) in enumerate(zip(sweep.names, sweep.parameters)):
        frames = [last[name][f] for f in sorted(last[name])]
        if not frames:
            raise UsageError(f"{path}: no frame of experiment {name} was recorded")
        tally = headless.Tally()
        for m in frames:
            tally.add(m.frame, m)
        end = frames[-1]
        x = np.frombuffer(end.positions, np.float32).reshape(-1, 3)
        v = np.frombuffer(end.velocities, np.float32).reshape(-1, 3)
        control = Control(
            np.array(end.constrained_vertices, np.int64),
            np.array(end.constrained_dof_masks, np.uint8),
        )
        energy = headless.final_energy(sim, index, x.astype(float), v.astype(float), control)
        row = {
            "experiment": name,
            **values,
            **tally.row(),
            "final_energy_J": energy,
            "final_state": headless.digest(x, v),
        }
        for figure in sweep.figures:
            row[figure.column] = _recorded_figure(figure, end, sim, x, v, path)
        rows.append(row)
    return rows


def _recorded_figure(figure: Figure, end, sim, x, v, path) -> float:
    """A figure of a recorded last state (ExperimentState `end`)."""

    def force(kind: str) -> np.ndarray:
        values = np.frombuffer(getattr(end, f"{kind}_force"), np.float32)
        if not values.size:
            raise UsageError(f"{path}: the last state of {end.experiment} holds no forces")
        return values.reshape(-1, 3).astype(float)

    fields = {name: getattr(end, name) for name in PER_FRAME if name != "kinetic_energy"}
    masses = sim.model.masses(sim.settings.total_mass)
    return figure_value(
        figure, x=x.astype(float), v=v.astype(float), masses=masses, fields=fields, force=force
    )


def write_csv(path: pathlib.Path, rows: list[dict], axes: list[Axis], *, extra=()) -> None:
    fields = ["experiment", *(a.name for a in axes), *COLUMNS, *extra]
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)


def table(rows: list[dict], axes: list[Axis], *, extra=()) -> str:
    """The summary as aligned text (what `its sweep` prints); extra: more columns after."""
    fields = ["experiment", *(a.name for a in axes), *COLUMNS, *extra]
    cells = [fields] + [[_cell(row[f]) for f in fields] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(fields))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells)


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def plot(path: pathlib.Path, rows: list[dict], axes: list[Axis], *, title: str) -> None:
    """Final energy, CG iterations a frame and steps a frame against the first swept
    parameter, one line per combination of the others; diverged experiments marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first, others = axes[0], axes[1:]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in first.values)
    positions = {v: (v if numeric else k) for k, v in enumerate(first.values)}
    panels = (
        ("final_energy_J", "final mechanical energy [J]"),
        ("cg_iterations_mean", "CG iterations a frame"),
        ("steps", "integrator steps"),
    )
    fig, axs = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6), dpi=110)
    groups = itertools.product(*(a.values for a in others)) if others else [()]
    for group in groups:
        label = ", ".join(f"{a.name}={v}" for a, v in zip(others, group)) or None
        members = [r for r in rows if all(r[a.name] == v for a, v in zip(others, group))]
        xs = [positions[r[first.name]] for r in members]
        for ax, (key, _) in zip(axs, panels):
            ys = [r[key] if math.isfinite(r[key]) else np.nan for r in members]
            ax.plot(xs, ys, "o-", label=label)
            bad = [(x, y) for x, y, r in zip(xs, ys, members) if r["diverged_frames"]]
            if bad:
                ax.plot(*zip(*bad), "x", color="red", markersize=10, label=None)
    for ax, (_, ylabel) in zip(axs, panels):
        ax.set_xlabel(first.name)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if numeric and min(first.values) > 0 and max(first.values) / min(first.values) >= 10:
            ax.set_xscale("log")
            ax.minorticks_off()
        ticks = list(first.values) if numeric else list(range(len(first.values)))
        ax.set_xticks(ticks, [f"{v:g}" if numeric else str(v) for v in first.values])
    if others:
        axs[0].legend(fontsize=7)
    fig.suptitle(title + " (red x: diverged)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
