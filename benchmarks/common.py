"""What every page of `make bench` shares: where it writes, its progress lines, the machine
line each page starts with, and matplotlib without a display."""

from __future__ import annotations

import pathlib
import sys

from its_sim_node.validation import figures as readme

OUT = pathlib.Path(__file__).resolve().parents[1] / "docs" / "benchmarks"
# the performance page's sections, in the README's order (run.py writes them all; peers.py,
# `realtime.py real-time` and `ui_latency.py` can write theirs alone: write_alone)
PERFORMANCE_SECTIONS = [
    "scaling",
    "features",
    "experiments",
    "end to end",
    "interaction page",
    "real time",
    "largest real-time sheet",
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


def write_alone(heading: str, lines: list[str], script: str) -> None:
    """A performance page's section measured on its own: `lines` (starting with `heading`,
    under which a machine line naming `script` is put) written in place of the page's section
    of that heading, up to the next, and the README's headlines of this run published."""
    page = OUT / "README.md"
    text = page.read_text()
    start = text.find(heading + "\n")
    if start < 0:
        raise SystemExit(f"{page} has no {heading!r} section to replace")
    end = text.find("\n## ", start + len(heading))
    end = len(text) if end < 0 else end + 1
    lines = list(lines)
    lines[2:2] = [f"Machine: {machine()}; this section measured on its own ({script}).", ""]
    section = "\n".join(lines).rstrip("\n") + "\n"
    page.write_text(text[:start] + section + ("\n" if end < len(text) else "") + text[end:])
    readme.publish("performance", PERFORMANCE_SECTIONS)
