"""What every page of `make bench` shares: where it writes, its progress lines, the machine
line each page starts with, and matplotlib without a display."""

from __future__ import annotations

import pathlib
import sys

from its_sim_node.validation import figures as readme

OUT = pathlib.Path(__file__).resolve().parents[1] / "docs" / "benchmarks"
# the performance page's sections, in the README's order (run.py writes them all; peers.py can
# write its own alone)
PERFORMANCE_SECTIONS = [
    "scaling",
    "features",
    "experiments",
    "end to end",
    "interaction page",
    "real time",
    "peers",
]


def progress(text: str):
    print(text, file=sys.stderr, flush=True)


def machine() -> str:
    """The machine, and when: the line every page of make bench starts with."""
    s = readme.stamp()
    return f"{s['machine']}; measured {s['date']} at commit {s['commit']}"


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (make bench runs without a display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
