"""`make bench`'s recording page: what each store of `its record --store` costs and keeps
(docs/benchmarks/stores.md and the README's recordings block).

The benchmark sheet (41 x 41, 1,681 vertices, as the 4-minute soak ran it) swinging from its
pinned corners, 200 frames of 10 steps (2 s), every force published. Each store writes the same
frames through the recorder's conversion into an MCAP file as `its record` writes it (LZ4
chunks): bytes on disk per frame, the recorder's cost per frame (conversion and write), and
what reading a frame back costs through `Record.decode`. Times are the median of ROUNDS rounds
alternating between the stores, against the frame's ten steps timed in the same run.
"""

from __future__ import annotations

import io
import statistics
import sys
import time

import numpy as np
from rclpy.serialization import serialize_message

from common import OUT, machine, progress
from its_msgs.msg import ExperimentState
from its_sim_node.recording import bag, stores
from its_sim_node.recording.recorder import _converter
from its_sim_node.ros import topics
from its_sim_node.validation import figures as readme
from scenes import published_state, swinging_sheet

N = 41
FRAMES = 200
STEPS_PER_FRAME = 10  # dt = 1 ms: a frame every 1/100 s
ROUNDS = 5


def _frames() -> tuple[list[bytes], float]:
    """The published frames' bytes, and the wall time of a frame's steps [s] (median)."""
    sim = swinging_sheet(N)
    sim.step()  # loads the compiled kernels
    frames, times = [], []
    for _ in range(FRAMES):
        start = time.perf_counter()
        for _ in range(STEPS_PER_FRAME):
            sim.step()
        times.append(time.perf_counter() - start)
        message = published_state(sim, sim.forces(0), "stores-bench")
        frames.append(serialize_message(message))
    return frames, statistics.median(times)


def _record(frames: list[bytes], store: str) -> tuple[bytes, float]:
    """The file's bytes, and the recorder's time per frame [s]: conversion and write."""
    convert = _converter(store)
    stored = stores.PACKED_TYPE if store == "packed" else stores.STATE_TYPE
    stream = io.BytesIO()
    writer = bag.BagWriter(stream)
    channel = writer.channel(topics.state("sheet"), stored, [])
    start = time.perf_counter()
    for i, data in enumerate(frames):
        data = data if convert is None else convert(data)
        writer.write(channel, data, log_time=i * 10_000_000, publish_time=i * 10_000_000)
    writer.flush()
    spent = (time.perf_counter() - start) / len(frames)
    writer.close()
    return stream.getvalue(), spent


def _read(file: bytes) -> float:
    """Time per frame [s] to read the file's states back as ExperimentState."""
    start = time.perf_counter()
    count = 0
    for record in bag.read_records(io.BytesIO(file), checked=True):
        record.decode(ExperimentState)
        count += 1
    return (time.perf_counter() - start) / count


def _errors(frames: list[bytes], file: bytes) -> tuple[float, float]:
    """The packed store's largest position error as a share of the frame's box, and its largest
    relative force error among forces above 2^-20 of the frame's largest."""
    from rclpy.serialization import deserialize_message

    worst_x = worst_f = 0.0
    records = bag.read_records(io.BytesIO(file), checked=True)
    for data, record in zip(frames, records):
        original = deserialize_message(data, ExperimentState)
        back = record.decode(ExperimentState)
        x0 = np.frombuffer(original.positions, np.float32).reshape(-1, 3).astype(float)
        x = np.frombuffer(back.positions, np.float32).reshape(-1, 3)
        box = x0.max(axis=0) - x0.min(axis=0)
        worst_x = max(worst_x, float((np.abs(x - x0) / box).max()))
        for field in stores.FORCE_FIELDS:
            f0 = np.frombuffer(getattr(original, field), np.float32).astype(float)
            f = np.frombuffer(getattr(back, field), np.float32)
            big = np.abs(f0) > np.abs(f0).max() * 2.0**-20
            worst_f = max(worst_f, float((np.abs(f - f0)[big] / np.abs(f0)[big]).max()))
    return worst_x, worst_f


def main() -> int:
    progress(f"stores: stepping {FRAMES} frames of the {N} x {N} sheet")
    frames, frame_time = _frames()
    files, write, read = {}, {s: [] for s in stores.STORES}, {s: [] for s in stores.STORES}
    for _ in range(ROUNDS):  # alternating: the machine's drift hits every store alike
        for store in stores.STORES:
            files[store], spent = _record(frames, store)
            write[store].append(spent)
            read[store].append(_read(files[store]))
    worst_x, worst_f = _errors(frames, files["packed"])
    full = len(files["full"]) / FRAMES
    lines = [
        "# Recordings: what each store keeps and costs",
        "",
        machine(),
        "",
        f"The {N} x {N} benchmark sheet ({N * N} vertices), {FRAMES} frames of "
        f"{STEPS_PER_FRAME} steps (dt = 1 ms), every force published; each store written as "
        "`its record` writes it (LZ4 chunks). Medians of "
        f"{ROUNDS} rounds alternating between the stores; a frame's ten steps took "
        f"{1e3 * frame_time:.1f} ms. Written by `make bench` (benchmarks/stores.py).",
        "",
        "| store | kB per frame | of full | MB per simulated minute at 100 frames/s "
        "| recorder's cost [ms/frame] | of the frame's steps | reading [ms/frame] |",
        "|---|---|---|---|---|---|---|",
    ]
    for store in stores.STORES:
        size = len(files[store]) / FRAMES
        cost = statistics.median(write[store])
        lines.append(
            f"| {store} | {size / 1e3:.1f} | {100 * size / full:.0f} % | "
            f"{size * 6000 / 1e6:.0f} | {1e3 * cost:.2f} | {100 * cost / frame_time:.1f} % "
            f"| {1e3 * statistics.median(read[store]):.2f} |"
        )
        readme.headline(
            "stores",
            f"- `--store {store}`: {size / 1e3:.1f} kB per {N} x {N} frame "
            f"({100 * size / full:.0f} % of full), the recorder's conversion and write "
            f"{1e3 * cost:.2f} ms a frame",
        )
    lines += [
        "",
        f"Packed, measured on these frames: positions within {worst_x:.2e} of the frame's "
        f"box (the bound is 1/131070 = {1 / 131070:.2e}, and float32's rounding of the "
        "unpacked value); forces above 2^-20 of the frame's "
        f"largest within {worst_f:.2e} of their value (bound 2^-11 = {2.0**-11:.2e}). The "
        f"analysis cache keeps 18 B per vertex (no velocities; the total force rebuilt), "
        f"{18 * N * N / 1e3:.1f} kB a frame.",
        "",
    ]
    readme.headline(
        "stores",
        f"- packed: positions within {worst_x:.1e} of the frame's box, forces within "
        f"{worst_f:.1e} of their value",
    )
    (OUT / "stores.md").write_text("\n".join(lines))
    readme.publish("recordings", ["stores"])
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
