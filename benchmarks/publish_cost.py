"""Cost of publishing a frame against the cost of stepping it, 101 x 101 sheet (10,201
vertices): building the ExperimentState (positions, velocities, three force fields) and
serializing it as rclpy does on publish; the force decomposition on its own."""

import time

from rclpy.serialization import serialize_message

from scenes import published_state, swinging_sheet


def timed(function, repeat):
    start = time.perf_counter()
    for _ in range(repeat):
        result = function()
    return (time.perf_counter() - start) / repeat, result


def measure(n: int = 101, typical_step: float | None = None) -> str:
    """A table row: step, message build, serialization, their share of the step, the
    decomposition. typical_step [ms]: the step cost to compare with (run.py passes the mean
    over the benchmark's whole second); by default the ten early steps timed here, which are
    cheaper than the mean (fewer CG iterations on the still flat sheet)."""
    # the same ten steps from the same state, with and without the decomposition each frame
    # (its evaluation is kept for the next step, so what it adds is the difference), fastest
    # of three rounds each, alternating: the motion and the machine both change the step time
    start = swinging_sheet(n)
    for _ in range(3):
        start.step()
    snapshot = start.save()
    step = both = float("inf")
    for _ in range(3):
        for decompose in (False, True):
            sim = swinging_sheet(n)
            sim.restore(snapshot)

            def advance(sim=sim, decompose=decompose):
                sim.step()
                return sim.forces(0) if decompose else None

            t, forces = timed(advance, 10)
            if decompose:
                both = min(both, t)
            else:
                step = min(step, t)
    forces_time = both - step

    def build():
        return published_state(sim, forces, "publish-cost")

    message = build()
    data = serialize_message(message)
    # the fastest of three rounds each, like the step
    build_time = min(timed(build, 50)[0] for _ in range(3))
    serialize_time = min(timed(lambda: serialize_message(message), 50)[0] for _ in range(3))
    publish = build_time + serialize_time
    step = step if typical_step is None else typical_step / 1e3
    return (
        f"| {n * n} vertices | step {1e3 * step:.1f} ms | message build {1e3 * build_time:.2f} ms "
        f"| serialize {1e3 * serialize_time:.2f} ms ({len(data) / 1e3:.0f} kB) "
        f"| publish/step {100 * publish / step:.1f} % | force decomposition adds "
        f"{1e3 * forces_time:.1f} ms ({100 * forces_time / step:.1f} % of the step) |"
    )


if __name__ == "__main__":
    print(measure())
