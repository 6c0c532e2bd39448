"""Implicit step time of the swinging sheet at several sizes (a quick look; `make bench` runs
the full performance suite). Usage: python benchmarks/step_time.py [N ...]"""

import platform
import sys
import time

import numpy as np

from its_sim_node.physics import threads
from scenes import swinging_sheet


def measure(n: int, steps: int) -> dict:
    sim = swinging_sheet(n)
    for _ in range(5):  # warm-up: scatter maps, caches
        sim.step()
    iterations = []
    start = time.perf_counter()
    for _ in range(steps):
        report = sim.step()[0]
        iterations.append(report.cg_iterations)
    elapsed = (time.perf_counter() - start) / steps
    return {
        "n": n,
        "vertices": n * n,
        "ms_per_step": 1e3 * elapsed,
        "steps_per_s": 1.0 / elapsed,
        "cg_iterations": float(np.mean(iterations)),
    }


def main(sizes):
    threads.configure()  # as the simulation node: BLAS on one thread
    print(f"# {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print("| N x N | vertices | ms/step | steps/s | CG iterations |")
    print("|---|---|---|---|---|")
    for n in sizes:
        r = measure(n, steps=max(10, 2000 // n))
        print(
            f"| {n} x {n} | {r['vertices']} | {r['ms_per_step']:.2f} | {r['steps_per_s']:.0f} "
            f"| {r['cg_iterations']:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [11, 41, 101])
