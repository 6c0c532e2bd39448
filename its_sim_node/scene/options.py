"""How a session runs, beside the physics: pacing, length, what a frame carries, history.

`RunOptions` are parameters like `Settings` (each field's Spec gives its unit, range and
help), set at start from the command line and, where not read-only, changed while running.
"""

from __future__ import annotations

import dataclasses

from ..physics.parameters import parameter, specs, validate

FORCE_MODES = ("auto", "always", "never")
HISTORY_LIMIT = 100_000  # [frames]
SIM_NODE_LIMIT = 64  # simulation nodes one scene's experiments may be shared among
THREAD_LIMIT = 256  # threads one simulation node's step may run on


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """The run options of a simulation node (units, ranges and help: each field's Spec)."""

    scene: str = parameter("", "the scene file the node was started with", read_only=True)
    real_time: bool = parameter(
        True,
        "pace frames at simulated time; false: as fast as the state topics' reliable readers "
        "acknowledge",
    )
    real_time_factor: float = parameter(
        1.0,
        "simulated seconds per wall-clock second when real_time (0.25: slow motion)",
        unit="1",
        above=0.0,
        maximum=100.0,
    )
    duration: float = parameter(
        0.0,
        "simulated time after which the run pauses (0: never)",
        unit="s",
        minimum=0.0,
        maximum=1e6,
    )
    exit_at_end: bool = parameter(
        False, "exit the node when the duration is reached", read_only=True
    )
    forces: str = parameter(
        "auto",
        "force vectors in the state: auto (while the state topic has subscribers), always, never",
        choices=FORCE_MODES,
    )
    history_frames: int = parameter(
        120,
        "frames the node keeps for restore_frame by frame number",
        minimum=0,
        maximum=HISTORY_LIMIT,
        read_only=True,
    )
    threads: int = parameter(
        0,
        "threads an experiment stepping alone runs its kernels on (0: one per core the process "
        "may use; several experiments step side by side, a core each; the same results on any "
        "number)",
        minimum=0,
        maximum=THREAD_LIMIT,
    )

    def __post_init__(self):
        validate(self)


def _count(low: int, high: int, noun: str, note: str = ""):
    """An argparse type: a whole number of `noun` in low..high."""

    def read(text: str) -> int:
        import argparse

        try:
            count = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not low <= count <= high:
            raise argparse.ArgumentTypeError(f"{count} {noun}; allowed {low}..{high}{note}")
        return count

    return read


sim_node_count = _count(1, SIM_NODE_LIMIT, "simulation nodes")  # --sim-nodes
thread_count = _count(0, THREAD_LIMIT, "threads", " (0: one per core)")  # --threads


def add_run_arguments(parser) -> None:
    """The options a run starts with, shared by `its sim` and `its launch` (help from the
    RunOptions Specs)."""
    spec = specs(RunOptions)
    parser.add_argument("--paused", action="store_true", help="start paused")
    parser.add_argument(
        "--fast",
        action="store_true",
        help="step as fast as the readers take the frames (real_time false)",
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help=f"real_time_factor: {spec['real_time_factor'].described()} (default 1)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help=f"{spec['duration'].described()} (default: run until stopped; the scene's "
        "duration is what make demo and scripted runs take)",
    )
    parser.add_argument(
        "--threads",
        type=thread_count,
        default=None,
        metavar="N",
        help=f"{spec['threads'].help} (default: its sim takes every core it may use; its "
        "launch gives each simulation node the cores its other processes leave, at least one)",
    )
