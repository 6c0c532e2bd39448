"""`its plot FILE.mcap WHAT [--experiment E ...] [--vertex V] [--out FILE.png]`: a recording's
per-frame figure, or one vertex's force or position, over simulated time, every experiment on
one figure (the thesis's comparisons side by side), drawn with matplotlib.
"""

from __future__ import annotations

import pathlib

import numpy as np

from its_sim_node.errors import RecordingError

from .names import PER_FRAME, PER_VERTEX, PLOTTED
from .recording import Recording


def plot(path, what: str, out, *, experiments=None, vertex: int | None = None) -> pathlib.Path:
    """Draw `what` (names.PLOTTED) of the recording at `path` for `experiments` (None: every
    one) into the PNG `out`; returns its path."""
    if what not in PLOTTED:
        raise RecordingError(f"cannot plot {what!r}; allowed: {', '.join(PLOTTED)}")
    recording = Recording(path)
    names = list(experiments or recording.experiments)
    for name in names:
        recording._experiment(name)  # a RecordingError naming the recording's experiments
    if what in PER_VERTEX:
        n = recording.topology.vertex_count
        if vertex is None or not 0 <= vertex < n:
            raise RecordingError(f"{what} needs --vertex V, a vertex 0..{n - 1}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(9, 4.5), layout="constrained")
    if what in PER_FRAME:
        label, scale = PER_FRAME[what]
        table = recording.figures()
        for name in names:
            rows = table[table.experiment == name]
            axes.plot(rows.sim_time, rows[what] * scale, label=name, linewidth=1.4)
    else:
        label = PER_VERTEX[what].format(v=vertex)
        for name in names:
            axes.plot(*_vertex_series(recording, name, what, vertex), label=name, linewidth=1.4)
    axes.set_xlabel("simulated time [s]")
    axes.set_ylabel(label)
    axes.set_title(f"{recording.topology.scene}: {label}")
    axes.grid(alpha=0.3)
    axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)  # beside the data
    target = pathlib.Path(out)
    try:
        figure.savefig(target, dpi=120)
    except OSError as error:
        raise RecordingError(f"cannot write {target}: {error.strerror}") from None
    finally:
        plt.close(figure)
    return target


def _vertex_series(recording: Recording, name: str, what: str, vertex: int):
    """(simulated times, the vertex's value at each) of a per-vertex WHAT, in one pass."""
    field = "positions" if what == "height" else "velocities" if what == "speed" else what
    times, values = [], []
    for state, arrays in recording._vertex_frames(name, (field,)):
        times.append(state.sim_time)
        point = arrays[field][vertex]
        values.append(point[2] if what == "height" else np.linalg.norm(point))
    return np.asarray(times), np.asarray(values)
