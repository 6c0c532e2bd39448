"""`its export FILE.mcap --to DIR [--format parquet|csv|npz]`: a recording as files other tools
read.

DIR gets the tables of `Recording` (figures, parameters, interactions) and, per experiment, its
vertices over the frames: `vertices-<experiment>` in long form for parquet and csv (frame,
vertex, x, y, z, vx, vy, vz and the recorded forces' components), as arrays for npz (frames
(k,), positions and velocities (k, vertices, 3), the recorded forces likewise). The vertices are
written frame by frame (parquet: a row group every GROUP_FRAMES frames; npz: from a disk-backed
array), so a recording larger than memory exports.
"""

from __future__ import annotations

import pathlib
import tempfile
import zipfile

import numpy as np

from its_sim_node.errors import RecordingError
from its_sim_node.ros import topics

from .recording import Recording

FORMATS = ("parquet", "csv", "npz")
GROUP_FRAMES = 256  # frames of vertices per parquet row group and csv write


def export(path, out_dir, fmt: str = "parquet") -> list[pathlib.Path]:
    """Write the recording at `path` into `out_dir` (made if missing) in `fmt`; the files
    written, in order."""
    if fmt not in FORMATS:
        raise RecordingError(f"export format {fmt!r} unknown; allowed: {', '.join(FORMATS)}")
    recording = Recording(path)
    out = pathlib.Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RecordingError(f"cannot make {out}: {error.strerror}") from None
    written = []
    for name, table in (
        ("figures", recording.figures()),
        ("parameters", recording.parameters()),
        ("interactions", recording.interactions()),
    ):
        written.append(_table(table, out / f"{name}.{fmt}", fmt))
    counts = {t: c["count"] for t, c in recording.summary["topics"].items()}
    for experiment in recording.experiments:
        target = out / f"vertices-{experiment}.{fmt}"
        states = counts.get(topics.state(experiment), 0)
        if fmt == "npz":
            written.append(_vertices_npz(recording, experiment, target, states))
        else:
            written.append(_vertices_long(recording, experiment, target, fmt))
    return written


def _table(table, target: pathlib.Path, fmt: str) -> pathlib.Path:
    if fmt == "parquet":
        table.to_parquet(target, index=False)
    elif fmt == "csv":
        table.to_csv(target, index=False)
    else:
        np.savez(target, **{c: table[c].to_numpy() for c in table.columns})
    return target


COLUMNS = {"positions": ("x", "y", "z"), "velocities": ("vx", "vy", "vz")}


def _columns(field: str) -> tuple[str, str, str]:
    if field in COLUMNS:
        return COLUMNS[field]
    kind = field.removesuffix("_force")
    return (f"f{kind}_x", f"f{kind}_y", f"f{kind}_z")


def _vertices_long(recording, experiment, target: pathlib.Path, fmt: str) -> pathlib.Path:
    import pandas

    n = recording.topology.vertex_count
    group, written, parquet = [], 0, None
    target.unlink(missing_ok=True)

    def flush():
        nonlocal written, parquet
        if not group:
            return
        frame_numbers = np.repeat([int(state.frame) for state, _ in group], n)
        table = {"frame": frame_numbers, "vertex": np.tile(np.arange(n), len(group))}
        for field in recording.vertex_fields:
            block = np.concatenate([arrays[field] for _, arrays in group])
            table.update(dict(zip(_columns(field), block.T)))
        frame = pandas.DataFrame(table)
        if fmt == "csv":
            frame.to_csv(target, mode="a", header=not written, index=False)
        else:
            import pyarrow
            import pyarrow.parquet

            batch = pyarrow.Table.from_pandas(frame, preserve_index=False)
            if parquet is None:
                parquet = pyarrow.parquet.ParquetWriter(target, batch.schema)
            parquet.write_table(batch)
        written += len(group)
        group.clear()

    for state, arrays in recording._vertex_frames(experiment):
        group.append((state, arrays))
        if len(group) == GROUP_FRAMES:
            flush()
    flush()
    if parquet is not None:
        parquet.close()
    if not written:  # no frame: the columns alone
        columns = ["frame", "vertex", *(c for f in recording.vertex_fields for c in _columns(f))]
        _table(pandas.DataFrame(columns=columns), target, fmt)
    return target


def _vertices_npz(recording, experiment, target: pathlib.Path, states: int) -> pathlib.Path:
    """The experiment's frames into disk-backed arrays (at most `states` frames: the state
    messages recorded on its topic), then each array's recorded frames into the npz."""
    n = recording.topology.vertex_count
    with tempfile.TemporaryDirectory(dir=target.parent) as scratch:
        arrays = {
            field: np.lib.format.open_memmap(
                pathlib.Path(scratch) / f"{field}.npy",
                mode="w+",
                dtype=np.float32,
                shape=(max(states, 1), n, 3),
            )
            for field in recording.vertex_fields
        }
        numbers = []
        for state, frame in recording._vertex_frames(experiment):
            for field, values in frame.items():
                arrays[field][len(numbers)] = values
            numbers.append(int(state.frame))
        with zipfile.ZipFile(target, "w", zipfile.ZIP_STORED, allowZip64=True) as archive:
            with archive.open("frames.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asarray(numbers, np.int64))
            for field, values in arrays.items():
                with archive.open(f"{field}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, values[: len(numbers)])
                values.flush()
        del arrays
    return target
