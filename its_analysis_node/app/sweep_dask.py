"""`its sweep SCENE NAME=V1,V2,... --engine dask`: every combination as its own headless run,
spread by Dask over a local process pool or a cluster.

A parameter study's runs are independent, so none waits for another and no state crosses DDS:
each combination is the scene with its base experiment alone, given the combination's values
and named `<base>_<k>` as in the lock-step sweep, run by `scene.headless.run` exactly as the
simulation node steps it (so its final state is that of `its sim` bit for bit, on any worker
count). Runs travel in chunks (`--chunk`, a Dask task each), with the scene's data and its mesh
file's bytes, so a worker needs ITS installed and nothing of the client's files. A worker lost
mid-run costs its chunk, which Dask runs again elsewhere; the numbers do not change.

The client keeps only a few chunks per worker in flight and writes each result as it arrives:
a row per run into the CSV and Parquet tables (completion order; `run` is the combination's
index), and with `--record-runs` the run's MCAP (ITS's layout: `its info`, `its resim` and the
Recording API read it) into OUT/<scene>-runs/. Its memory does not grow with the sweep.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import math
import os
import pathlib
import socket
import sys
import tempfile
import time

import numpy as np
import yaml

from its_sim_node.errors import ITSError, SceneError, UsageError

from .sweep import COLUMNS, Axis, Figure, _Bar, figure_value, figures_of, frames_in, template

LIMIT = 1_000_000  # runs one sweep may make (a bound on a typo, not on the engine)
IN_FLIGHT = 4  # chunks per worker submitted ahead: each worker always has the next at hand
CHUNK_SECONDS = 2.0  # [s of one core] a chunk of an automatic --chunk should take at least
ROW_GROUP = 1000  # rows the Parquet file is written in at a time
EXTRA = ("worker", "run_seconds")  # what the runs say beyond the lock-step sweep's columns


@dataclasses.dataclass(frozen=True)
class Job:
    """What every chunk of a sweep needs, sent with it: the template scene's YAML data (its
    mesh file's path replaced by the file's name), the file's bytes, the base experiment, the
    axes, the duration, the figures, what to record (a store, or None), and the scene file's and
    mesh file's paths on the client (what a run's recording names: `its resim` reads the mesh
    there, as for a recorded session)."""

    scene: dict
    mesh: tuple[str, bytes] | None
    base: str
    axes: tuple[Axis, ...]
    duration: float
    figures: tuple[Figure, ...] = ()
    store: str | None = None
    source: str = "scene.yaml"
    mesh_source: str | None = None

    @property
    def count(self) -> int:
        return math.prod(len(a.values) for a in self.axes)

    def values(self, k: int) -> dict:
        """The values of combination k, the last axis fastest (as itertools.product)."""
        values = {}
        for axis in reversed(self.axes):
            k, digit = divmod(k, len(axis.values))
            values[axis.name] = axis.values[digit]
        return {a.name: values[a.name] for a in self.axes}

    def name(self, k: int) -> str:
        return f"{self.base}_{k:0{len(str(self.count - 1))}d}"

    def scene_of(self, k: int, mesh_path: str | None = None) -> dict:
        """The one-experiment scene of combination k (its mesh at mesh_path when a file)."""
        template = self.scene["experiments"][0]  # the base experiment alone (make_job)
        data = {**self.scene, "experiments": [{**template, **self.values(k), "name": self.name(k)}]}
        if mesh_path is not None:
            data["mesh"] = {**data["mesh"], "file": mesh_path}
        return data


def make_job(
    scene: pathlib.Path,
    axes: list[Axis],
    *,
    duration: float,
    base: str | None = None,
    figures=(),
    store: str | None = None,
) -> Job:
    """The sweep's job, every combination checked as a scene file is (SceneError naming the
    first that is not valid, UsageError for a bad axis, base or figure); its figures the
    scene's (figures:) and then `figures`."""
    from its_sim_node.scene.spec import build_simulation, parse_experiment, parse_scene

    count = math.prod(len(a.values) for a in axes)
    if count > LIMIT:
        raise UsageError(f"{count} combinations; a sweep makes at most {LIMIT}")
    data, experiment, base = template(scene, base)
    data["experiments"] = [experiment]
    mesh = None
    if isinstance(data.get("mesh"), dict) and "file" in data["mesh"]:
        path = pathlib.Path(data["mesh"]["file"])
        try:
            mesh = (path.name, path.read_bytes())
        except OSError as error:
            raise SceneError(f"{scene}: mesh file {path}: {error.strerror}") from None
        data["mesh"] = {**data["mesh"], "file": path.name}
    job = Job(
        data,
        mesh,
        base,
        tuple(axes),
        duration,
        tuple(figures),
        store,
        str(scene.resolve()),
        str(path) if mesh is not None else None,
    )
    source = f"the sweep of {scene}"
    with _mesh_file(job) as mesh_path:
        for k in range(count):  # every combination's experiment, as the lock-step plan checks
            try:
                if k == 0:  # the scene and its mesh, once: the runs share them
                    spec = parse_scene(job.scene_of(k, mesh_path), source=source)
                    build_simulation(spec)
                    job = dataclasses.replace(job, figures=figures_of(spec, figures))
                else:  # the rest of the scene is the same for every run
                    parse_experiment(job.scene_of(k)["experiments"][0], source=source)
            except SceneError as error:
                given = ", ".join(f"{n}={v}" for n, v in job.values(k).items())
                raise SceneError(
                    str(error).replace("experiments[0]", f"experiment {job.name(k)} ({given})")
                ) from None
    return job


@contextlib.contextmanager
def _mesh_file(job: Job):
    """The job's mesh file written into a temporary folder (its path), or None without one."""
    if job.mesh is None:
        yield None
        return
    with tempfile.TemporaryDirectory(prefix="its-sweep-") as folder:
        path = pathlib.Path(folder) / job.mesh[0]
        path.write_bytes(job.mesh[1])
        yield str(path)


# -- on a worker -------------------------------------------------------------------------------


def run_chunk(job: Job, first: int, stop: int) -> list[tuple[dict, bytes | None]]:
    """Runs first..stop-1 of the job: (row, the run's MCAP bytes or None) each. What a Dask
    task does; it imports ITS's physics on the worker."""
    from its_sim_node.scene.spec import build_simulation, parse_scene

    with _mesh_file(job) as mesh_path:
        # the runs differ in their experiment alone: they share the scene and its Model
        spec = parse_scene(job.scene_of(first, mesh_path), source=job.source)
        model = build_simulation(spec).model
        return [run_one(job, k, mesh_path, model, spec) for k in range(first, stop)]


def run_one(job: Job, k: int, mesh_path: str | None = None, model=None, scene=None):
    """Run combination k; (its row of the table, with job.store its recording's bytes else
    None). mesh_path: where the job's mesh file is written already (None: written for this
    run); model, scene: the scene's Model and SceneSpec (of any combination), built already."""
    from its_sim_node.scene import headless
    from its_sim_node.scene.spec import parse_experiment, parse_scene

    if job.mesh is not None and mesh_path is None:
        with _mesh_file(job) as written:
            return run_one(job, k, written, model, scene)
    started = time.perf_counter()
    data = job.scene_of(k, mesh_path)
    if scene is None:
        spec = parse_scene(data, source=job.source)
    else:  # the scene's the same for every combination but its experiment
        experiment = parse_experiment(data["experiments"][0], source=job.source)
        spec = dataclasses.replace(scene, experiments=(experiment,))
    recorder, folder = None, None
    if job.store is not None:
        from its_sim_node.recording.headless import RunRecorder

        folder = tempfile.TemporaryDirectory(prefix="its-run-")
        path = pathlib.Path(folder.name) / "run.mcap"
        recorded = {**job.scene_of(k, job.mesh_source), "duration": job.duration}
        scene = yaml.safe_dump(recorded, sort_keys=False)
        recorder = RunRecorder(path, scene=scene.encode(), scene_path=job.source, store=job.store)
    try:
        session, (tally,) = headless.run(
            spec,
            duration=job.duration,
            source=job.source,
            on_frame=recorder.frame if recorder else None,
            model=model,
        )
        recording = None
        if recorder is not None:
            recorder.close()
            recording = path.read_bytes()
    finally:
        if folder is not None:
            folder.cleanup()
    sim = session.sim
    state = sim.experiments[0].state
    x, v = headless.published(state.positions), headless.published(state.velocities)
    row = {
        "run": k,
        "experiment": job.name(k),
        **job.values(k),
        **tally.row(),
        "final_energy_J": headless.final_energy(sim, 0, x, v, sim.control(0)),
        "final_state": headless.digest(x, v),
    }
    for figure in job.figures:
        row[figure.column] = _figure(figure, session, x, v)
    row["worker"] = _worker()
    row["run_seconds"] = time.perf_counter() - started
    return row, recording


def _worker() -> str:
    """Who ran a run: the Dask worker's address, or host:pid outside one."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # not in a worker's task
        return f"{socket.gethostname()}:{os.getpid()}"


def _figure(figure: Figure, session, x: np.ndarray, v: np.ndarray) -> float:
    """The figure's value at the run's last frame, as the published state gives it."""
    from its_sim_node.scene import headless

    sim, report, state = session.sim, session.reports[0], session.sim.experiments[0].state
    fields = {
        "time_step": state.time_step,
        "requested_time_step": sim.settings.time_step,
        "contact_count": state.contacts.count,
    }
    for name in ("cg_iterations", "cg_residual", "step_count", "rejected_step_count"):
        fields[name] = getattr(report, name) if report is not None else 0
    forces = {}

    def force(kind: str) -> np.ndarray:
        if not forces:
            forces.update(dataclasses.asdict(sim.forces(0)))
        return headless.published(forces[kind])

    masses = sim.model.masses(sim.settings.total_mass)
    return figure_value(figure, x=x, v=v, masses=masses, fields=fields, force=force)


# -- on the client -----------------------------------------------------------------------------


def fields(job: Job) -> list[str]:
    return [
        "run",
        "experiment",
        *(a.name for a in job.axes),
        *COLUMNS,
        *(f.column for f in job.figures),
        *EXTRA,
    ]


def _schema(job: Job):
    import pyarrow as pa

    def axis_type(axis: Axis):
        values = axis.values
        if all(isinstance(x, bool) for x in values):
            return pa.bool_()
        if all(isinstance(x, int) and not isinstance(x, bool) for x in values):
            return pa.int64()
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in values):
            return pa.float64()
        return pa.string()

    types = {
        "run": pa.int64(),
        "experiment": pa.string(),
        **{a.name: axis_type(a) for a in job.axes},
        "frames": pa.int64(),
        "steps": pa.int64(),
        "rejected_steps": pa.int64(),
        "cg_iterations_mean": pa.float64(),
        "cg_iterations_max": pa.int64(),
        "diverged_frames": pa.int64(),
        "first_diverged_frame": pa.int64(),  # null: none diverged
        "final_energy_J": pa.float64(),
        "final_state": pa.string(),
        **{f.column: pa.float64() for f in job.figures},
        "worker": pa.string(),
        "run_seconds": pa.float64(),
    }
    return pa.schema([(name, types[name]) for name in fields(job)])


class _Tables:
    """The CSV and Parquet tables, written row by row as runs finish."""

    def __init__(self, job: Job, csv_path: pathlib.Path, parquet_path: pathlib.Path):
        import pyarrow.parquet as pq

        self.job, self.schema = job, _schema(job)
        self._csv = open(csv_path, "w", newline="")
        self._rows = csv.DictWriter(self._csv, fieldnames=fields(job))
        self._rows.writeheader()
        self._parquet = pq.ParquetWriter(parquet_path, self.schema)
        self._pending: list[dict] = []
        self.count = 0

    def add(self, row: dict) -> None:
        self._rows.writerow(row)
        typed = {**row, "first_diverged_frame": row["first_diverged_frame"] or None}
        for axis in self.job.axes:
            if self.schema.field(axis.name).type == "string":
                typed[axis.name] = str(row[axis.name])
        self._pending.append(typed)
        self.count += 1
        if len(self._pending) >= ROW_GROUP:
            self._flush()

    def sync(self) -> None:
        """The CSV's rows so far to the file (readable while the sweep runs)."""
        self._csv.flush()

    def _flush(self) -> None:
        import pyarrow as pa

        if self._pending:
            self._parquet.write_table(pa.Table.from_pylist(self._pending, schema=self.schema))
            self._pending = []
        self.sync()

    def close(self) -> None:
        self._flush()
        self._parquet.close()
        self._csv.close()


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int | None):
    """A Dask client: of the scheduler at `scheduler` (its security from Dask's configuration:
    TLS where the user's distributed.comm.tls settings give it), or of a local cluster of
    `workers` processes of one thread each (default: one per core this process may use)."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as error:
            raise UsageError(f"--scheduler {scheduler}: cannot connect ({error})") from None
        except TypeError as error:  # a tls:// address without a TLS configuration
            if "TLS" not in str(error):
                raise
            raise UsageError(
                f"--scheduler {scheduler}: a TLS address needs Dask's TLS configuration "
                "(distributed.comm.tls.ca-file, .client.cert and .client.key, or the "
                "DASK_DISTRIBUTED__COMM__TLS__... variables; README, Parameter sweeps)"
            ) from None
        with client:
            yield client
        return
    from its_sim_node.physics.threads import cores

    count = workers or cores()
    with (
        LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def _chunk_size(job: Job, slots: int, seconds_per_run: float) -> int:
    """Runs per task: enough that a task takes CHUNK_SECONDS (Dask's per-task cost is a few
    milliseconds), few enough that every worker gets IN_FLIGHT of them."""
    by_time = max(1, int(CHUNK_SECONDS / max(seconds_per_run, 1e-6)))
    by_share = max(1, job.count // (slots * IN_FLIGHT))
    return min(by_time, by_share)


def run(
    scene: pathlib.Path,
    axes: list[Axis],
    *,
    duration: float,
    out: pathlib.Path,
    base: str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int | None = None,
    figures=(),
    store: str | None = None,
    stream=sys.stderr,
) -> dict:
    """Run the sweep on Dask; write its tables (CSV, Parquet), plot and, with `store`, each
    run's recording into `out`; the paths, the rows (sorted by run) when at most
    sweep.LIMIT, and the counts."""
    from distributed import as_completed

    from .sweep import LIMIT as PLOTTED_LIMIT
    from .sweep import plot

    job = make_job(scene, axes, duration=duration, base=base, figures=figures, store=store)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{scene.stem}-sweep"
    paths = {kind: out / f"{stem}.{kind}" for kind in ("csv", "parquet", "png")}
    runs = out / f"{scene.stem}-runs"
    if store is not None:
        runs.mkdir(exist_ok=True)
    frames = frames_in(job.scene, duration)
    tables = _Tables(job, paths["csv"], paths["parquet"])
    bar = _Bar(stream, job.count, unit="run", note=f"{frames} frames each")
    started = time.monotonic()
    try:
        with _client(scheduler, workers) as client:
            slots = sum(client.nthreads().values())
            if not slots:  # a cluster whose workers are not up yet: its tasks wait for them
                print(
                    f"its sweep: the scheduler at {scheduler} has no workers yet; the runs "
                    f"start when one joins (dask worker {scheduler})",
                    file=stream,
                    flush=True,
                )
            slots = max(1, slots)
            # Without --chunk every worker starts with two runs (the second a warm worker's),
            # and the first of them back tells how long a run takes, and so the chunk size.
            size, after, first = chunk, 0, []
            while after < job.count and len(first) < slots:
                stop = min(after + (chunk or 2), job.count)
                first.append(client.submit(run_chunk, job, after, stop, pure=False))
                after = stop
            pending = as_completed(first)
            bar.show(0, None)
            for future in pending:
                results = _result(future)
                for row, recording in results:
                    tables.add(row)
                    if recording is not None:
                        (runs / f"{row['experiment']}.mcap").write_bytes(recording)
                tables.sync()
                bar.show(tables.count, (started, 0))
                if size is None:
                    size = _chunk_size(job, slots, min(r["run_seconds"] for r, _ in results))
                while after < job.count and pending.count() < slots * IN_FLIGHT:
                    stop = min(after + size, job.count)
                    pending.add(client.submit(run_chunk, job, after, stop, pure=False))
                    after = stop
    finally:
        tables.close()
    elapsed = time.monotonic() - started
    bar.done(True)
    result = {**paths, "runs": runs if store else None, "count": tables.count}
    result["figures"] = job.figures
    result["seconds"] = elapsed
    if job.count <= PLOTTED_LIMIT:
        import pyarrow.parquet as pq

        rows = sorted(pq.read_table(paths["parquet"]).to_pylist(), key=lambda r: r["run"])
        for row in rows:
            row["first_diverged_frame"] = row["first_diverged_frame"] or ""
        result["rows"] = rows
        title = f"{scene.stem}: {len(rows)} runs, {duration:g} s"
        plot(paths["png"], rows, list(axes), title=title)
    else:
        paths["png"].unlink(missing_ok=True)  # a plot of an earlier sweep there is not this one's
        result["png"] = None
    return result


def _result(future):
    """The chunk's results, or an error naming its runs and what went wrong."""
    from distributed import CancelledError

    try:
        return future.result()
    except CancelledError:
        raise UsageError("the sweep's tasks were cancelled (the scheduler went away?)") from None
    except ITSError as error:
        raise UsageError(f"a run of the sweep failed: {error}") from None
    except Exception as error:  # a worker lost three times over (KilledWorker), or a defect
        kind = type(error).__name__
        raise UsageError(f"a chunk of the sweep failed on its workers: {kind}: {error}") from None
