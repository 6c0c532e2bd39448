"""Compile every kernel of the step ahead of its first use, into numba's cache.

The kernels are compiled on first call and cached (`cache=True`, in the machine's cache of
kernel_cache.py); a version of them never compiled on the machine is otherwise compiled for tens
of seconds inside the first step of the first simulation it runs, which a user sees as a frozen
first frame and a launched test as a timeout. `compile_all` steps a tiny sheet twice with every
element term, both preconditioners and the integrators (BDF2 with one of them), with colliders,
bounds, a pin and a drag, and takes the energies the adaptive step watches and the static
solver's stiffness, so that each kernel is compiled once for the argument types a step gives it.
Two processes can share the work (`--part 1/2`, `--part 2/2`: the multigrid's kernels apart
from the rest); what one of them compiles, the other loads from the cache.

    python -m its_sim_node.physics.warmup [--part K/N]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time

import numpy as np

from . import terms, threads


def _runs(part: int, parts: int) -> list[dict]:
    """The configurations of part `part` of `parts` (1-based): block Jacobi and explicit runs in
    the first, the multigrid's in the last."""
    runs = [
        {"membrane": m, "bending": b, "preconditioner": p, "integrator": i}
        for (m, b), p, i in itertools.product(
            itertools.product(terms.MEMBRANES, terms.BENDINGS),
            ("block_jacobi", "multigrid"),
            ("implicit", "explicit"),
        )
        if not (p == "multigrid" and i == "explicit")
    ]
    # BDF2's own kernels (its step's start and positions) take the same types on any terms
    runs.append({**runs[0], "integrator": "bdf2"})
    if parts == 1:
        return runs
    multigrid = [r for r in runs if r["preconditioner"] == "multigrid"]
    rest = [r for r in runs if r["preconditioner"] != "multigrid"]
    groups = [rest[k :: parts - 1] for k in range(parts - 1)] + [multigrid]
    return groups[part - 1]


def _step(run: dict) -> None:
    from . import Cube, Material, Settings, Simulation, Sphere, generators
    from .model import Bounds

    material = Material(
        membrane_model=run["membrane"],
        bending_model=run["bending"],
        membrane_stiffness=500.0,
        bending_stiffness=1e-3,
        young_modulus=1e5,
        thickness=1e-3,
    )
    settings = Settings(
        time_step=1e-3,
        integrator=run["integrator"],
        preconditioner=run["preconditioner"],
        adaptive=True,
    )
    # the multigrid's on a sheet with coarse levels and a fine level smoothed in parallel parts
    columns = 56 if run["preconditioner"] == "multigrid" else 6
    sim = Simulation(
        generators.sheet(0.5, 0.5, columns=columns),
        {"a": material, "b": material},
        settings,
        colliders=(
            Sphere("ball", center=(0.25, 0.25, -0.2), radius=0.1),
            Cube("box", center=(0.25, 0.25, -0.4), half_size=0.1),
        ),
        bounds=Bounds(lower=(-2.0, -2.0, -2.0), upper=(2.0, 2.0, 2.0)),
    )
    sim.pin(0)
    sim.grab(columns * columns - 1, (0.6, 0.6, 0.2))
    for _ in range(2):
        sim.step()
    sim.forces(0)


def _statics() -> None:
    """The static solver's terms: the stiffness matrix and the potential energy it descends."""
    from . import Material, Model, Settings, generators
    from .statics import potential_energy, stiffness_matrix

    model = Model.build(generators.sheet(1.0, 0.2, columns=6, rows=2))
    x = np.array(model.rest_positions)
    x[:, 2] += 0.01 * x[:, 0] ** 2
    for membrane in terms.MEMBRANES:
        material = Material(membrane_model=membrane)
        stiffness_matrix(model, material, Settings(), x)
        potential_energy(model, material, Settings(), x, np.zeros_like(x))


def compile_all(part: int = 1, parts: int = 1, *, out=None) -> float:
    """Compile (or load from the cache) the kernels of part `part` of `parts`; the seconds it
    took."""
    start = time.perf_counter()
    for run in _runs(part, parts):
        _step(run)
    if part == 1:
        _statics()
        from its_sim_node.physics import kernels  # noqa: F401 (bounding_box: the contacts)
    took = time.perf_counter() - start
    if out is not None:
        print(f"warmup: kernels of part {part}/{parts} ready in {took:.1f} s", file=out)
    return took


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m its_sim_node.physics.warmup", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--part", default="1/1", help="K/N: this process's share of N")
    args = parser.parse_args(argv)
    try:
        part, parts = (int(k) for k in args.part.split("/"))
        if not 1 <= part <= parts:
            raise ValueError
    except ValueError:
        parser.error(f"--part {args.part}: give K/N with 1 <= K <= N, e.g. 1/2")
    threads.configure()  # the layer the nodes run their parallel kernels on
    compile_all(part, parts, out=sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
