"""Peers side by side (performance issue, item 3): MuJoCo 4 (2D flex shell, its `discrete`
integrator) and Newton 1.8 (Warp on the CPU: VBD, XPBD and semi-implicit, each with the cloth
mesh's triangle membrane and bending, `add_cloth_mesh` with `tri_ke` / `edge_ke`; Style3D with
its own stretch and quadratic bending, `style3d.add_cloth_mesh`), on the same sheet and machine,
every run pinned to one core, each engine's free settings searched (PEERS; ours, CG's tolerance:
OUR_TOLERANCES).

The peers live in their own environment, build/peers-venv, which this script creates from
peers/requirements.txt on first use; `make test` never needs them. Each peer run is a
subprocess (peers/run_peer.py) given the scene as arrays: our vertices, triangles, area-lumped
masses and pins, so every engine simulates the same mesh and mass distribution with its own
membrane and bending model (E = 1e7 Pa, t = 1 mm, nu = 0: E t = 1e4 N/m, D = 8.3e-4 N m), and
none with self-contact (ours has none; Newton's particle-particle and brute-force
triangle-particle contacts, on by default, took 96 % of its semi-implicit step at 21 x 21).

Accuracy: the accuracy benchmark's tilted hanging sheet at 11 x 11 and 21 x 21 against its
Radau reference over the first 0.4 s (before nearby trajectories separate), each engine at
several steps. Timing: the benchmark sheet released horizontal, wall time per simulated second,
at dt = 1 ms and at the interactive dt = 1/60 s for every engine, and at equal accuracy: every
peer at each of its steps against our largest step that is at least as accurate.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from its_sim_node.physics import Settings
from its_sim_node.validation import figures as readme
from its_sim_node.validation import work_precision as wp
from scenes import PLATE_BENDING, sampled_run, swinging_sheet

ROOT = pathlib.Path(__file__).resolve().parents[1]
VENV = ROOT / "build" / "peers-venv"
RUNNER = pathlib.Path(__file__).resolve().parent / "peers" / "run_peer.py"
REQUIREMENTS = RUNNER.with_name("requirements.txt")
CORE = os.environ.get("ITS_BENCH_CORE", "0")  # the core every timed run is pinned to
# engine, its free settings: solver steps per step and iterations. Each is set as a user would
# tune it for this sheet, searched over its choices, never fixed at one engine's example:
# - STABLE substeps (Newton's semi-implicit solver, explicit): the fewest per millisecond of
#   simulated time (SUBSTEP_CHOICES) that keep the sheet bounded at that size
#   (stable_substeps); a fixed count is too many on small sheets and diverges on large ones;
# - ACCURATE settings (the iterative solvers, whose error depends on them as much as on dt): at
#   each step, the cheapest of LADDERS[engine] whose error on the reference sheets is within
#   ACCURATE_WITHIN of the least error any of them reaches at that step (_search).
STABLE, ACCURATE = "stable", "accurate"
PEERS = {
    "MuJoCo 4.0 flex, discrete": ("mujoco", 1, 1),
    "Newton 1.8 VBD": ("vbd", ACCURATE, ACCURATE),
    "Newton 1.8 XPBD": ("xpbd", ACCURATE, 1),
    "Newton 1.8 Style3D": ("style3d", 1, ACCURATE),
    "Newton 1.8 semi-implicit (fewest stable substeps per ms)": ("semi_implicit", STABLE, 1),
}
# (substeps, iterations) an ACCURATE engine is searched over: VBD's and Style3D's iterations a
# step (their examples: 10); XPBD's substeps per ms at one iteration each (small steps, Macklin
# et al. 2019: its examples' 5 substeps x 10 iterations a step went non-finite at 21 x 21 from
# dt = 1/480 s), its stability also found at every size (stable_substeps)
LADDERS = {
    "vbd": [(1, k) for k in (5, 10, 20, 40)],
    "style3d": [(1, k) for k in (5, 10, 20, 40)],
    "xpbd": [(k, 1) for k in (2, 4, 8, 16)],
}
ACCURATE_WITHIN = 1.25  # a setting this many times the least error of its ladder is as good
SUBSTEP_CHOICES = (1, 2, 4, 8, 16, 32, 64)  # per ms, the stability search's
SEARCH_DURATION = 0.2  # [s] a candidate must stay bounded over (the sheet's first fall)
BOUNDED = 10.0  # [m] the 1 m sheet, pinned at two corners, stays within this of the origin
_searched: dict = {}  # (engine, n, tilted, at least) -> substeps per ms
_chosen: dict = {}  # (peer, steps per second) -> (substeps, iterations) found by _search
PER_MILLISECOND = {"semi_implicit", "xpbd"}  # engines whose substeps are per ms, not per step


def substeps_of(engine: str, substeps: int, dt: float) -> int:
    """The solver steps a peer takes per step of dt."""
    if engine in PER_MILLISECOND:
        return max(1, round(substeps * dt / 1e-3))
    return substeps


WARNINGS: dict[str, set] = {}  # engine -> the first warning of each run that had one


def ensure_environment(progress) -> pathlib.Path:
    python = VENV / "bin" / "python"
    stamp = VENV / ".requirements"
    wanted = REQUIREMENTS.read_text()
    if python.exists() and stamp.exists() and stamp.read_text() == wanted:
        return python
    progress(f"bench: installing the peers into {VENV} (once)")
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(VENV)], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", "-r", str(REQUIREMENTS)], check=True)
    stamp.write_text(wanted)
    return python


def scene_arrays(sim, path: pathlib.Path):
    m = sim.model
    n = int(round(np.sqrt(m.vertex_count)))
    np.savez(
        path,
        rest=m.rest_positions,
        start=sim.experiments[0].state.positions,
        masses=m.masses(sim.settings.total_mass),
        triangles=m.triangles,
        pinned=np.array([0, n - 1]),
        young=1e7,
        thickness=1e-3,
        bending_d=PLATE_BENDING,
        gravity=9.81,
    )


def run_peer(
    python, engine, substeps, iterations, scene, *, duration, sample=0.0, dt=1e-3, limit=3600.0
):
    """(samples, wall per simulated second) of a peer's run; subprocess.TimeoutExpired after
    `limit` seconds."""
    with tempfile.TemporaryDirectory() as folder:
        out = pathlib.Path(folder) / "out.npy"
        command = ["taskset", "-c", CORE, str(python), str(RUNNER), str(scene), str(out)]
        command += ["--engine", engine, "--duration", str(duration), "--sample", str(sample)]
        command += ["--dt", repr(dt)]
        command += ["--substeps", str(substeps_of(engine, substeps, dt))]
        command += ["--iterations", str(iterations)]
        subprocess.run(command, check=True, capture_output=True, timeout=limit, cwd=folder)
        info = json.loads(pathlib.Path(str(out) + ".json").read_text())
        log = pathlib.Path(folder) / "MUJOCO_LOG.TXT"  # MuJoCo's warnings, if it had any
        if log.exists():
            warning = next((w for w in log.read_text().splitlines() if "WARNING" in w), "")
            WARNINGS.setdefault(engine, set()).add(warning.split(": ", 1)[-1][:300])
        return np.load(out), info["wall"] / duration


def stable_substeps(
    python, engine: str, n: int, scene, *, tilted: bool = False, least: int = 1
) -> int:
    """The fewest substeps per ms, at least `least`, of SUBSTEP_CHOICES (and `least` itself)
    whose run at dt = 1 ms (one iteration a substep) stays finite and within BOUNDED over
    SEARCH_DURATION on the sheet `scene` (n x n); the largest choice if none does. The
    stability bound of these solvers is per solver step, so the count per ms found at 1 ms
    holds at any dt."""
    key = (engine, n, tilted, least)
    if key not in _searched:
        choices = sorted({least, *(k for k in SUBSTEP_CHOICES if k > least)})
        _searched[key] = choices[-1]
        for substeps in choices:
            samples, _ = run_peer(python, engine, substeps, 1, scene, duration=SEARCH_DURATION)
            if np.isfinite(samples).all() and np.abs(samples).max() <= BOUNDED:
                _searched[key] = substeps
                break
    return _searched[key]


def _nearest_step(name: str, dt: float) -> int:
    """The step (steps per second) of STEPS[name] nearest dt: where a setting was searched."""
    return min(STEPS[name], key=lambda rate: abs(np.log(rate * dt)))


def settings_of(python, name: str, n: int, scene, dt: float, *, tilted: bool = False) -> tuple:
    """(engine, substeps, iterations) of a peer on an n x n sheet at step dt, its searched
    settings found (ACCURATE ones by _search at the step nearest dt, which must have run)."""
    engine, substeps, iterations = PEERS[name]
    if ACCURATE in (substeps, iterations):
        substeps, iterations = _chosen[(name, _nearest_step(name, dt))]
    if substeps == STABLE:
        substeps = stable_substeps(python, engine, n, scene, tilted=tilted)
    elif engine in PER_MILLISECOND:  # as accurate as searched, and at least as many as stable
        substeps = stable_substeps(python, engine, n, scene, tilted=tilted, least=substeps)
    return engine, substeps, iterations


def ours(n: int, *, duration: float, cg_tolerance=None, tilted: bool = False, sample=0.0, dt=1e-3):
    """(samples, wall per simulated second) of our implicit Euler at step dt (CG at the given
    tolerance, or the default)."""
    make = wp.tilted_sheet if tilted else swinging_sheet
    options = {} if cg_tolerance is None else dict(cg_tolerance=cg_tolerance)
    sim = make(n, time_step=dt, **options)
    samples, wall, _ = sampled_run(sim, duration, sample)
    return samples, wall


OURS, TIGHT = "ours", "ours, CG 1e-6"
# our free setting, searched as the peers' ACCURATE ones are: CG's relative tolerance (looser is
# cheaper: fewer iterations a step); the default first, then the looser ones the accuracy page's
# CG table measures (its largest move of the trajectory there: 8 % of the step's own error)
OUR_TOLERANCES = (Settings.cg_tolerance, 0.03, 0.1)
TIMING_SIZES, EQUAL_ACCURACY_SIZES = (11, 21, 41, 101), (41, 101)  # N
SIMULATED = 1.0  # [s] per timed run (Newton's solvers: SHORT from 41 x 41 on)
SHORT = 0.05
INTERACTIVE_SHORT = 0.25  # [s] Newton's solvers at the interactive step: 15 steps
RUN_BUDGET = 120.0  # [s] a peer's run that takes longer is not repeated on larger sheets
RUN_LIMIT = 300.0  # [s] a peer's timed run still going then is stopped and counts as inf
# the steps each engine's accuracy is measured at: the Radau reference's samples (1/30 s
# apart) fall on them; every engine at the interactive 1/60 s too; ours on a finer ladder (and
# at 1/30 s), so that the step matched to a peer's error at equal accuracy is not up to twice
# as small as it need be
STEPS = {
    OURS: (960, 720, 480, 360, 240, 180, 120, 90, 60, 30),
    TIGHT: (960,),
    **{name: (960, 480, 240, 60) for name in PEERS},
}
INTERACTIVE = 60  # steps per second of the interactive step, the second timing table


def _step_label(per_second: int) -> str:
    return f"1/{per_second} s"


CONVERGED = 16  # the converged run of an engine: its finest step / 16 (substeps x 16)


def _accuracy(python, progress) -> tuple[dict, dict]:
    """({(engine, steps per second): (error at 11 x 11, at 21 x 21)} [m], RMS over the first
    0.4 s against the Radau reference; the same against the engine's own converged run, its
    finest step divided by CONVERGED: its own time-stepping error, the model difference left
    out). The ACCURATE engines' settings are searched here first (_search)."""
    interval = wp.DURATION / wp.FRAMES
    early = wp.EARLY_FRAMES * interval
    errors: dict = {}
    own: dict = {}
    with tempfile.TemporaryDirectory() as folder:
        references, scenes = {}, {}
        for n in (11, 21):
            references[n] = wp.reference(n)[: wp.EARLY_FRAMES + 1]
            scenes[n] = pathlib.Path(folder) / f"tilted{n}.npz"
            scene_arrays(wp.tilted_sheet(n), scenes[n])

        def peer(engine, substeps, iterations, n, dt):
            return run_peer(
                python,
                engine,
                substeps,
                iterations,
                scenes[n],
                duration=early,
                sample=interval,
                dt=dt,
            )[0]

        def mine(tolerance, n, dt):
            return ours(
                n, duration=early, cg_tolerance=tolerance, tilted=True, sample=interval, dt=dt
            )[0]

        def searched(name, setting, n, dt):
            if name == OURS:
                return mine(setting, n, dt)
            return peer(PEERS[name][0], *setting, n, dt)

        kept = _search(searched, references, progress)
        for n in (11, 21):

            def run(name, rate, finer=1, n=n):
                if name == OURS and finer == 1:
                    return kept[(OURS, rate, our_tolerance(1.0 / rate), n)]  # run by the search
                if name in (OURS, TIGHT):
                    tolerance = 1e-6 if name == TIGHT else our_tolerance(1.0 / rate)
                    return mine(tolerance, n, 1.0 / (rate * finer))
                dt = 1.0 / (rate * finer)
                engine, substeps, iterations = settings_of(
                    python, name, n, scenes[n], 1.0 / rate, tilted=True
                )
                if finer == 1 and (name, rate, (substeps, iterations), n) in kept:
                    return kept[(name, rate, (substeps, iterations), n)]  # run by the search
                if engine in PER_MILLISECOND:  # its step is its substeps': finer by more of them
                    substeps, dt = substeps * finer, 1.0 / rate
                return peer(engine, substeps, iterations, n, dt)

            for name, rates in STEPS.items():
                progress(f"bench: peers accuracy {n} x {n} {name}, its converged run")
                converged = run(name, max(rates), CONVERGED)
                for rate in rates:
                    progress(f"bench: peers accuracy {n} x {n} {name} dt {_step_label(rate)}")
                    samples = run(name, rate)
                    errors.setdefault((name, rate), []).append(_error(samples, references[n]))
                    own.setdefault((name, rate), []).append(_error(samples, converged))
    return (
        {key: tuple(value) for key, value in errors.items()},
        {key: tuple(value) for key, value in own.items()},
    )


def _error(samples, reference) -> float:
    """RMS over the samples' distance to the reference's; inf where a run went non-finite."""
    error = wp.errors(samples, reference)[1]
    return error if np.isfinite(error) else float("inf")


def _search(run, references, progress) -> dict:
    """The searched settings (_chosen) at each step: the ACCURATE engines' ladders and our
    OUR_TOLERANCES (_ladder), run(name, setting, n, dt) running one. Returns the runs' samples,
    {(name, rate, setting, n): samples}."""
    kept = {}
    for name, (engine, substeps, iterations) in PEERS.items():
        if ACCURATE in (substeps, iterations):
            _ladder(name, LADDERS[engine], run, references, progress, kept)
    _ladder(OURS, OUR_TOLERANCES, run, references, progress, kept)
    return kept


def _cost(name: str, setting) -> float:
    """How much a setting costs against the others of its ladder: a peer's substeps x
    iterations; our CG's inverse tolerance (looser takes fewer iterations)."""
    return 1.0 / setting if name == OURS else setting[0] * setting[1]


def _ladder(name, settings, run, references, progress, kept) -> None:
    """At each of name's steps, every setting run on both reference sheets (their samples into
    kept); the cheapest (_cost) whose larger error of the two is within ACCURATE_WITHIN of the
    least any setting reached there goes into _chosen, every setting's error into
    SEARCH_ERRORS."""
    for rate in STEPS[name]:
        found = []
        for setting in settings:
            worst = 0.0
            for n, reference in references.items():
                words = _words(name, setting)
                progress(f"bench: peers search {name} {words} {n} x {n} {_step_label(rate)}")
                samples = run(name, setting, n, 1.0 / rate)
                kept[(name, rate, setting, n)] = samples
                worst = max(worst, _error(samples, reference))
            found.append((worst, setting))
        least = min(worst for worst, _ in found)
        good = [setting for worst, setting in found if worst <= ACCURATE_WITHIN * least]
        _chosen[(name, rate)] = min(good, key=lambda setting: _cost(name, setting))
        SEARCH_ERRORS[(name, rate)] = found


SEARCH_ERRORS: dict = {}  # (name, rate) -> [(larger error of the two sheets, setting)]


def our_tolerance(dt: float) -> float:
    """Our CG tolerance at step dt: the one searched at our step nearest dt."""
    return _chosen[(OURS, _nearest_step(OURS, dt))]


def _wall(python, name, n, scene, dt, duration) -> float:
    """Wall time per simulated second of one run (inf if a peer's run went non-finite)."""
    if name == OURS:
        return ours(n, duration=duration, cg_tolerance=our_tolerance(dt), dt=dt)[1]
    engine, substeps, iterations = settings_of(python, name, n, scene, dt)
    try:
        samples, wall = run_peer(
            python, engine, substeps, iterations, scene, duration=duration, dt=dt, limit=RUN_LIMIT
        )
    except subprocess.TimeoutExpired:  # seconds a step: not a speed worth waiting for
        return float("inf")
    return wall if np.isfinite(samples).all() else float("inf")


def _fastest(python, progress, runs, scene_of) -> dict:
    """{run: fastest wall per simulated second of two alternating rounds} for runs given as
    (name, n, dt, duration): this VM's speed drifts by 10-20 % over minutes."""
    best = {run: float("inf") for run in runs}
    # (name, dt) that went non-finite, or whose run took over RUN_BUDGET: the larger sheets are
    # not run (inf): they diverge as well, or would take many minutes a run
    given_up = set()
    for round_ in (1, 2):
        for run in sorted(runs, key=lambda r: r[1]):
            name, n, dt, duration = run
            if (name, dt) in given_up:
                continue
            progress(f"bench: peers timing {n} x {n} {name} dt {dt:.3g} s (round {round_})")
            started = time.monotonic()
            best[run] = min(best[run], _wall(python, name, n, scene_of(n), dt, duration))
            if not np.isfinite(best[run]) or time.monotonic() - started > RUN_BUDGET:
                given_up.add((name, dt))
    return best


def report(progress) -> list[str]:
    python = ensure_environment(progress)
    accuracy, own = _accuracy(python, progress)
    lines = [
        "## Peers side by side",
        "",
        "Same mesh, masses and pins; each engine's own membrane and bending model for "
        "E t = 1e4 N/m and D = 8.3e-4 N m; one core each (`taskset -c 0`). Ours: implicit "
        "Euler, its CG tolerance searched at each step as the peers' settings are (of "
        f"{', '.join(f'{t:g}' for t in OUR_TOLERANCES)}; {Settings.cg_tolerance:g} is its "
        "default) and shown with each of our rows. The peers' first step (Warp's "
        "kernel compilation) is not timed; every time is the fastest of two alternating "
        "rounds.",
        "",
        "### Accuracy: RMS vertex error over the first 0.4 s against the Radau reference",
        "",
        "The accuracy benchmark's tilted hanging sheet (accuracy.md), at steps on which the "
        "reference's samples fall; beside it, against the engine's own converged run (its "
        f"finest step divided by {CONVERGED}, or {CONVERGED} times the substeps): its own "
        "time-stepping error, without the difference between its membrane and bending and "
        "ours, which is the rest of the first.",
        "",
        "| engine | dt | setting | 11 x 11 [m] | 21 x 21 [m] | own converged run: 11 x 11 [m] "
        "| 21 x 21 [m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, rates in STEPS.items():
        for rate in rates:
            small, large = accuracy[(name, rate)]
            mine_small, mine_large = own[(name, rate)]
            lines.append(
                f"| {name} | {_step_label(rate)} | {_setting(name, rate)} | {small:.3g} | "
                f"{large:.3g} | {mine_small:.3g} | {mine_large:.3g} |"
            )
    lines += ["", *_search_lines()]
    names = [OURS, *PEERS]
    lines += [
        "",
        "### Wall time per simulated second at dt = 1 ms",
        "",
        f"The benchmark sheet released horizontal, {SIMULATED:g} s simulated (Newton's solvers, "
        f"whose cost per step is fixed, {SHORT:g} s from 41 x 41 on), each engine at the "
        "settings searched at 1/960 s (ours: CG's tolerance; the accuracy table). inf: the "
        f"run went non-finite or was stopped after {RUN_LIMIT:g} s, or one at a smaller "
        f"sheet did or took over {RUN_BUDGET:g} s (larger sheets are then not run).",
        "",
        "| N x N | " + " | ".join(names) + " | best peer / ours |",
        "|---|" + "---|" * (len(names) + 1),
    ]
    with tempfile.TemporaryDirectory() as folder:

        def scene_of(n):
            scene = pathlib.Path(folder) / f"sheet{n}.npz"
            if not scene.exists():
                scene_arrays(swinging_sheet(n), scene)
            return scene

        def duration(name, n):
            long = name == OURS or PEERS[name][0] == "mujoco" or n <= 21
            return SIMULATED if long else SHORT

        runs = [(name, n, 1e-3, duration(name, n)) for n in TIMING_SIZES for name in names]
        wall = _fastest(python, progress, runs, scene_of)
        for n in TIMING_SIZES:
            row = {name: wall[(name, n, 1e-3, duration(name, n))] for name in names}
            best = min(row[name] for name in PEERS)
            cells = " | ".join(f"{row[name]:.3g} s" for name in names)
            lines.append(f"| {n} x {n} | {cells} | {best / row[OURS]:.2f} |")
            for name in PEERS:  # where a peer is ahead, the headlines say so too
                if row[name] < row[OURS]:
                    readme.headline(
                        "peers",
                        f"- dt = 1 ms, {n} x {n}: **{name} is ahead**, {row[name]:.3g} s per "
                        f"simulated second against ours {row[OURS]:.3g} s "
                        f"({row[OURS] / row[name]:.2f}x faster than ours)",
                    )
            if n in EQUAL_ACCURACY_SIZES:
                fastest = min(PEERS, key=lambda name: row[name])
                readme.headline(
                    "peers",
                    f"- dt = 1 ms, {n} x {n}: ours ({_setting(OURS, _nearest_step(OURS, 1e-3))}) "
                    f"{row[OURS]:.3g} s per simulated second, "
                    f"the fastest peer ({fastest}) {row[fastest]:.3g} s: "
                    f"**{row[fastest] / row[OURS]:.1f}x**",
                )
        lines += _interactive(python, progress, accuracy, scene_of)
        lines += _equal_accuracy(python, progress, accuracy, scene_of)
    if _searched:
        found = ", ".join(
            f"{engine} {n} x {n}{' (tilted)' if tilted else ''}"
            f"{f' (at least {least})' if least > 1 else ''}: {k}"
            for (engine, n, tilted, least), k in sorted(_searched.items())
        )
        lines += [
            f"Substeps per ms of Newton's semi-implicit solver and XPBD, the fewest of "
            f"{SUBSTEP_CHOICES} (XPBD: at least as many as its accuracy search took) that kept "
            f"the sheet within {BOUNDED:g} m over its first {SEARCH_DURATION:g} s: {found}.",
            "",
        ]
    for engine, warnings in sorted(WARNINGS.items()):
        for warning in sorted(warnings):
            lines += [f"{engine} warned: {warning}", ""]
    return lines


def _interactive(python, progress, accuracy, scene_of) -> list[str]:
    """Wall time per simulated second at the interactive step, 41 x 41 and 101 x 101, with
    each engine's accuracy at that step; the ratio is taken to the fastest peer that is at
    least as accurate as we are at both reference sizes."""
    dt = 1.0 / INTERACTIVE
    names = [OURS, *PEERS]

    def duration(name):
        if name == OURS or PEERS[name][0] == "mujoco":
            return SIMULATED
        # the explicit solver takes 67 solver steps a step here: three steps are enough
        return SHORT if PEERS[name][0] in PER_MILLISECOND else INTERACTIVE_SHORT

    runs = [(name, n, dt, duration(name)) for n in EQUAL_ACCURACY_SIZES for name in names]
    wall = _fastest(python, progress, runs, scene_of)
    mine = accuracy[(OURS, INTERACTIVE)]
    as_accurate = [
        name
        for name in PEERS
        if all(theirs <= ours for theirs, ours in zip(accuracy[(name, INTERACTIVE)], mine))
    ]
    lines = [
        "",
        f"### Wall time per simulated second at dt = {_step_label(INTERACTIVE)}",
        "",
        f"The interactive step (one step a displayed frame). The benchmark sheet released "
        f"horizontal, {SIMULATED:g} s simulated (Newton's solvers {INTERACTIVE_SHORT:g} s, its "
        f"semi-implicit one {SHORT:g} s); "
        "below each engine, its error at this step over the first 0.4 s at 11 x 11 / 21 x 21 "
        "[mm] (the accuracy table, with the settings searched at this step). The ratio is to "
        "the fastest peer at least as accurate as ours at both sizes; inf: the run went "
        f"non-finite or was stopped after {RUN_LIMIT:g} s, "
        "or it (or the one at a smaller sheet) "
        f"did, or took over {RUN_BUDGET:g} s, so larger sheets are not run.",
        "",
        "| N x N | " + " | ".join(names) + " | fastest as accurate peer / ours |",
        "|---|" + "---|" * (len(names) + 1),
        "| error 11 / 21 [mm] | "
        + " | ".join(
            "/".join(f"{1e3 * e:.3g}" for e in accuracy[(name, INTERACTIVE)]) for name in names
        )
        + " | |",
    ]
    for n in EQUAL_ACCURACY_SIZES:
        row = {name: wall[(name, n, dt, duration(name))] for name in names}
        cells = " | ".join(f"{row[name]:.3g} s" for name in names)
        if as_accurate:
            fastest = min(as_accurate, key=lambda name: row[name])
            ratio = f"{row[fastest] / row[OURS]:.2f} ({fastest})"
            said = f"the fastest peer as accurate ({fastest}) {row[fastest]:.3g} s: "
            said += f"**{row[fastest] / row[OURS]:.1f}x**"
        else:
            ratio = "no peer is as accurate"
            said = "no peer is as accurate at this step; the fastest peer "
            fastest = min(PEERS, key=lambda name: row[name])
            said += f"({fastest}) {row[fastest]:.3g} s"
        lines.append(f"| {n} x {n} | {cells} | {ratio} |")
        readme.headline(
            "peers",
            f"- dt = {_step_label(INTERACTIVE)}, {n} x {n}: ours ({_setting(OURS, INTERACTIVE)}) "
            f"{row[OURS]:.3g} s per simulated second, {said}",
        )
    return lines + [""]


def _equal_accuracy(python, progress, accuracy, scene_of) -> list[str]:
    """Every peer at each of its steps (at the settings searched there) against our largest
    step that is at least as accurate at both sizes, timed at 41 x 41 and 101 x 101; the
    README's headline per peer and size is its most favourable step."""
    pairs = {}  # peer -> [(its rate, our rate or None)]
    for name in PEERS:
        for rate in STEPS[name]:
            level = accuracy[(name, rate)]
            if not all(np.isfinite(level)):
                continue  # went non-finite: no accuracy to match
            ours_rates = [
                r for r in STEPS[OURS] if all(a <= b for a, b in zip(accuracy[(OURS, r)], level))
            ]
            pairs.setdefault(name, []).append((rate, min(ours_rates) if ours_rates else None))
    lines = [
        "",
        "### At equal accuracy",
        "",
        "Every peer at each step it was measured at (with the settings searched there), "
        "against our largest step whose error is at most the peer's at both 11 x 11 and "
        "21 x 21 (the accuracy table); wall time per simulated second on the benchmark sheet "
        f"(ours {SIMULATED:g} s simulated; the peers {SHORT:g} s, {INTERACTIVE_SHORT:g} s at "
        f"1/60 s, MuJoCo {SIMULATED:g} s at 41 x 41 and {INTERACTIVE_SHORT:g} s at "
        "101 x 101: their cost a step is fixed). The accuracy comes from the smaller sheets "
        "because the reference does: the sheet's motion hardly depends on its resolution "
        "(accuracy.md, CG's tolerance: a step's own error is nearly the same at 41 x 41 and "
        "101 x 101). A peer whose run went non-finite at a step has no row there.",
        "",
        "| N x N | peer | peer's dt | peer's error 11 / 21 [mm] | peer [s] | our dt, CG | "
        "our error 11 / 21 [mm] | ours [s] | peer / ours |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def duration(name, n, rate):
        if name == OURS:
            return SIMULATED
        if PEERS[name][0] == "mujoco":
            return SIMULATED if n <= 41 else INTERACTIVE_SHORT
        if rate == INTERACTIVE and PEERS[name][0] not in PER_MILLISECOND:
            return INTERACTIVE_SHORT
        return SHORT

    runs = []
    for n in EQUAL_ACCURACY_SIZES:
        for name, matched in pairs.items():
            for rate, ours_rate in matched:
                runs.append((name, n, 1.0 / rate, duration(name, n, rate)))
                if ours_rate is not None:
                    runs.append((OURS, n, 1.0 / ours_rate, SIMULATED))
    wall = _fastest(python, progress, list(dict.fromkeys(runs)), scene_of)
    for n in EQUAL_ACCURACY_SIZES:
        for name, matched in pairs.items():
            ratios = []
            for rate, ours_rate in matched:
                peer = wall[(name, n, 1.0 / rate, duration(name, n, rate))]
                theirs = "/".join(f"{1e3 * e:.3g}" for e in accuracy[(name, rate)])
                head = f"| {n} x {n} | {name} | {_step_label(rate)} | {theirs} | {peer:.3g} |"
                if ours_rate is None:
                    lines.append(f"{head} none of ours is as accurate | | | |")
                    ratios.append((0.0, rate, None, peer, None))
                    continue
                mine = wall[(OURS, n, 1.0 / ours_rate, SIMULATED)]
                error = "/".join(f"{1e3 * e:.3g}" for e in accuracy[(OURS, ours_rate)])
                setting = _setting(OURS, ours_rate)
                lines.append(
                    f"{head} {_step_label(ours_rate)}, {setting} | {error} | {mine:.3g} | "
                    f"{peer / mine:.1f} |"
                )
                ratios.append((peer / mine, rate, ours_rate, peer, mine))
            ratio, rate, ours_rate, peer, mine = min(ratios)
            theirs = "/".join(f"{1e3 * e:.3g}" for e in accuracy[(name, rate)])
            if ours_rate is None:
                said = f"{peer:.3g} s, **more accurate than any step of ours**"
            else:
                error = "/".join(f"{1e3 * e:.3g}" for e in accuracy[(OURS, ours_rate)])
                said = (
                    f"{peer:.3g} s, ours at {_step_label(ours_rate)} with "
                    f"{_setting(OURS, ours_rate)} ({error} mm) {mine:.3g} s: "
                    f"**{ratio:.1f}x**" + (" (**the peer is ahead**)" if ratio < 1 else "")
                )
            readme.headline(
                "peers",
                f"- at equal accuracy, {n} x {n}, {name} at its most favourable step, "
                f"{_step_label(rate)} ({theirs} mm): {said}",
            )
    return lines + [""]


def _setting(name: str, rate: int) -> str:
    """The settings a row of the accuracy table ran with, in words."""
    if name == TIGHT:
        return "CG 1e-6"
    if name == OURS:
        return _words(OURS, _chosen[(OURS, rate)])
    engine, substeps, iterations = PEERS[name]
    return _words(name, _chosen.get((name, rate), (substeps, iterations)))


def _words(name: str, setting) -> str:
    """A setting of ours (CG's tolerance) or of a peer ((substeps, iterations)), in words."""
    if name == OURS:
        default = " (its default)" if setting == Settings.cg_tolerance else ""
        return f"CG {setting:g}{default}"
    return _setting_words(PEERS[name][0], *setting)


def _setting_words(engine: str, substeps, iterations) -> str:
    """A peer's (substeps, iterations), in words."""
    words = []
    if substeps == STABLE:
        words.append("fewest stable substeps per ms")
    elif engine in PER_MILLISECOND:
        words.append(f"{substeps} substeps per ms")
    elif substeps > 1:
        words.append(f"{substeps} substeps")
    if engine in LADDERS:
        words.append(f"{iterations} iteration{'' if iterations == 1 else 's'}")
    return " x ".join(words) or "its defaults"


def _search_lines() -> list[str]:
    """What the settings searches found: the accuracy ladders (_search) and stability
    (stable_substeps)."""
    lines = []
    if SEARCH_ERRORS:
        lines.append(
            "The iterative solvers' settings, ours included (CG's tolerance), searched at each "
            "step on the accuracy sheets: every setting's larger error of 11 x 11 and 21 x 21 "
            "[mm]; taken (in bold): the cheapest (substeps x iterations; ours: the loosest "
            f"tolerance) within {ACCURATE_WITHIN:g} times the least (inf: non-finite)."
        )
        lines.append("")
        for (name, rate), found in SEARCH_ERRORS.items():
            cells = []
            for worst, setting in found:
                cell = f"{_words(name, setting)}: {1e3 * worst:.3g}"
                cells.append(f"**{cell}**" if setting == _chosen[(name, rate)] else cell)
            lines.append(f"- {name}, {_step_label(rate)}: " + ", ".join(cells))
        lines += [
            "",
            "Two peers do not converge to a model as their steps shrink: Style3D multiplies "
            "every velocity by 0.998 at the end of each step (its update kernel), a damping "
            "per step, not per second, so its finer steps damp the swing more (its error "
            "grows again below 1/240 s, and its own converged run is a damped one); XPBD's "
            "error is not monotonic in its substeps (the ladder above), and its own converged "
            "run is farther from its runs than the reference is.",
            "",
        ]
    return lines


def main() -> int:
    """The peers' section alone (`make bench` runs it within run.py): written into the
    performance page in place of its own section (common.write_alone), with the README's peers
    headlines."""
    from common import progress, write_alone

    lines = report(progress)
    write_alone("## Peers side by side", lines, "peers.py")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
