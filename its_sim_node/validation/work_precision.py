"""Run time against error (accuracy issue, "Run time against error").

The contact-free sheet of the performance benchmark (N x N, corners 0 and N-1 pinned, 1 kg,
membrane 6.7e3 N/m, Discrete Shells D = 8.3e-4 N m, no damping), released from its rest shape
hanging from the pinned edge and tilted 30 degrees off the vertical, swinging for 2 s. The
reference is the same ODE solved by scipy's Radau (rtol = atol = 1e-10) with the model's own
sparse Jacobian (its_sim_node.physics.reference), cached in build/reference/ since it takes
minutes. Error: RMS vertex distance to the reference at the final time, and over 60 evenly
spaced frames (1/30 s apart).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import pathlib
import time

import numpy as np
import scipy
import scipy.integrate

from its_sim_node.physics.reference import FirstOrderSystem
from .sheets import swinging_sheet

ROOT = pathlib.Path(__file__).resolve().parents[2]  # the checkout (an editable install)
CACHE = ROOT / "build" / "reference"
DURATION = 2.0  # [s]
FRAMES = 60
TILT = math.radians(-60.0)  # from the horizontal: 30 degrees off hanging straight down
REFERENCE_TOLERANCE = 1e-10
EARLY_FRAMES = 12  # the first 0.4 s, before nearby trajectories of the undamped sheet separate


def tilted_sheet(n: int, **settings):
    """The swinging sheet, its rest shape turned by TILT about the pinned edge (y = 0)."""
    sim = swinging_sheet(n, **settings)
    x = np.array(sim.model.rest_positions)
    y = x[:, 1].copy()
    x[:, 1] = y * math.cos(TILT)
    x[:, 2] = y * math.sin(TILT)
    for experiment in sim.experiments:
        experiment.state.positions = x.copy()
    return sim


def sample_times(frames: int = FRAMES, duration: float = DURATION) -> np.ndarray:
    return np.linspace(0.0, duration, frames + 1)


def reference(
    n: int,
    *,
    duration: float = DURATION,
    frames: int = FRAMES,
    tolerance: float = REFERENCE_TOLERANCE,
    cache: bool = True,
) -> np.ndarray:
    """(frames + 1, n*n, 3) reference positions at sample_times(frames, duration)."""
    ode, x = _tilted_ode(n)
    path = CACHE / f"sheet{n}-{_reference_key(ode, x, n, duration, frames, tolerance)}.npy"
    if cache and path.exists():
        return np.load(path)
    solution = scipy.integrate.solve_ivp(
        ode,
        (0.0, duration),
        ode.state(x, np.zeros_like(x)),
        method="Radau",
        t_eval=sample_times(frames, duration),
        rtol=tolerance,
        atol=tolerance,
        jac=ode.jacobian,
    )
    if solution.status != 0:
        raise RuntimeError(f"reference for {n} x {n}: {solution.message}")
    positions = np.stack([ode.unpack(y)[0] for y in solution.y.T])
    if cache:
        CACHE.mkdir(parents=True, exist_ok=True)
        np.save(path, positions)
    return positions


def _tilted_ode(n: int):
    """The tilted sheet's ODE and its start positions."""
    sim = tilted_sheet(n)
    x = sim.experiments[0].state.positions
    ode = FirstOrderSystem(sim.model, sim.experiments[0].material, sim.settings, [0, n - 1], x)
    return ode, x


def _reference_key(ode, x, n, duration, frames, tolerance) -> str:
    """What the reference depends on: the ODE's values (its right-hand side and Jacobian at the
    start and at a disturbed state, rounded to 7 digits of their largest entry, so that a
    refactoring that changes only rounding keeps the cache), the scene and scipy's version."""
    y0 = ode.state(x, np.zeros_like(x))
    y1 = y0 + 1e-2 * np.random.default_rng(0).standard_normal(y0.size)
    digest = hashlib.sha256()

    def add(values):
        largest = float(np.abs(values).max()) or 1.0
        digest.update(np.round(values / largest * 1e7).astype(np.int64).tobytes())

    for y in (y0, y1):
        add(ode(0.0, y))
        jacobian = ode.jacobian(0.0, y).tocsr()
        jacobian.sort_indices()
        add(jacobian.data)
        digest.update(jacobian.indices.tobytes() + jacobian.indptr.tobytes())
    digest.update(repr((n, duration, frames, tolerance, TILT, scipy.__version__)).encode())
    return digest.hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class Run:
    method: str  # explicit, implicit, bdf2, implicit-cg, adaptive
    knob: float  # dt [s], CG tolerance, or the adaptive position bound [m]
    wall: float  # [s] for the 2 s
    final_error: float  # RMS vertex distance at the final time [m]
    frame_error: float  # RMS over the 60 frames [m]
    early_error: float  # RMS over the first EARLY_FRAMES frames [m]
    diverged: bool  # the integrator reported divergence on some frame
    history: tuple = ()  # RMS vertex distance at every frame [m]


def simulate(n: int, method: str, knob: float, *, duration: float = DURATION, frames: int = FRAMES):
    """(positions at the sample times, wall time [s], diverged) of one configuration."""
    interval = duration / frames
    if method in ("explicit", "implicit", "bdf2"):
        settings = dict(integrator=method, time_step=knob)
    elif method == "implicit-cg":
        settings = dict(time_step=interval / 32, cg_tolerance=knob)
    elif method == "adaptive":
        settings = dict(time_step=interval, adaptive=True)
    else:
        raise ValueError(method)
    sim = tilted_sheet(n, **settings)
    if method == "adaptive":
        sim.set_settings(max_position_change=knob, max_velocity_change=1e3, min_time_step=1e-7)
    per_sample = round(interval / sim.settings.time_step)
    if abs(per_sample * sim.settings.time_step - interval) > 1e-9 * interval:
        raise ValueError(f"time step {sim.settings.time_step} does not divide {interval}")
    out = [sim.experiments[0].state.positions.copy()]
    diverged = False
    start = time.perf_counter()
    for _ in range(frames):
        for _ in range(per_sample):
            (report,) = sim.step()
            diverged |= report.diverged
        out.append(sim.experiments[0].state.positions.copy())
    return np.stack(out), time.perf_counter() - start, diverged


def distances(positions: np.ndarray, reference_positions: np.ndarray) -> np.ndarray:
    """RMS vertex distance at every sample [m] (samples, vertices, 3 in both)."""
    return np.sqrt(np.mean(np.sum((positions - reference_positions) ** 2, axis=2), axis=1))


def errors(positions: np.ndarray, reference_positions: np.ndarray) -> tuple[float, float]:
    """(RMS vertex distance at the last sample, RMS over all samples after the first) [m]."""
    distance = distances(positions, reference_positions)
    return float(distance[-1]), math.sqrt(float(np.mean(distance[1:] ** 2)))


def error_history(positions: np.ndarray, reference_positions: np.ndarray) -> np.ndarray:
    """RMS vertex distance at every sample [m]."""
    return np.sqrt(np.mean(np.sum((positions - reference_positions) ** 2, axis=2), axis=1))


def measure(n: int, method: str, knob: float, reference_positions) -> Run:
    return assess(method, knob, *simulate(n, method, knob), reference_positions)


def assess(method: str, knob: float, positions, wall: float, diverged: bool, reference_positions):
    """The Run of a simulation's positions (simulate's), wall time and divergence."""
    final, over = errors(positions, reference_positions)
    early = errors(positions[: EARLY_FRAMES + 1], reference_positions[: EARLY_FRAMES + 1])[1]
    history = tuple(error_history(positions, reference_positions))
    return Run(method, knob, wall, final, over, early, diverged, history)


def slope(x, y) -> float:
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def time_to_reach(runs: list[Run], target: float, *, early: bool = False) -> float | None:
    """Wall time [s] at which the error over frames (or over the early frames) falls to
    target, interpolated in log-log between the runs that bracket it; None if none reaches it."""
    points = sorted(
        (r.wall, r.early_error if early else r.frame_error)
        for r in runs
        if math.isfinite(r.early_error if early else r.frame_error)
    )
    for (t0, e0), (t1, e1) in zip(points, points[1:]):
        if e0 > target >= e1:
            f = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    reached = [t for t, e in points if e <= target]
    return min(reached) if reached else None
