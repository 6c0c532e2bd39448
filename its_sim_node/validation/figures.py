"""The figures the README quotes, written by `make bench`, never typed.

Each benchmark section hands its headline figures to `headline` while it runs; `publish` stores
them with the machine and date they came from (docs/benchmarks/headlines.json, by page and
section, so a partial run keeps the other sections' figures) and rewrites the README's block
between `<!-- make bench: PAGE -->` and `<!-- end of make bench: PAGE -->`. A test keeps the
README's blocks equal to what `render` makes of the stored figures.
"""

from __future__ import annotations

import datetime
import json
import os
import pathlib
import platform
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]  # the checkout (an editable install)
STORE = ROOT / "docs" / "benchmarks" / "headlines.json"
README = ROOT / "README.md"

_pending: dict[str, list[str]] = {}  # section: headline lines of this run


def headline(section: str, text: str) -> None:
    """One headline figure of a section, as a Markdown line (a bullet or a table row)."""
    _pending.setdefault(section, []).append(text)


def machine() -> str:
    """The machine's CPU, its core count and the Python version, in one line."""
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.machine()}, python {platform.python_version()}"
    )


def stamp() -> dict:
    """Where and when a figure came from: machine, date (UTC) and the commit measured."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    now = datetime.datetime.now(datetime.timezone.utc)
    return {"machine": machine(), "date": now.strftime("%Y-%m-%d %H:%M UTC"), "commit": commit}


def publish(page: str, sections: list[str]) -> None:
    """Store this run's headlines of `page` (in the order of `sections`, replacing those
    sections only) and rewrite the README block."""
    store = json.loads(STORE.read_text()) if STORE.exists() else {}
    entry = store.setdefault(page, {})
    run = stamp()
    for section in sections:
        if section in _pending:
            entry[section] = {"lines": _pending.pop(section), **run}
    order = {name: i for i, name in enumerate(sections)}
    store[page] = dict(sorted(entry.items(), key=lambda item: order.get(item[0], len(order))))
    STORE.parent.mkdir(parents=True, exist_ok=True)
    STORE.write_text(json.dumps(store, indent=1, ensure_ascii=False) + "\n")
    README.write_text(replace_block(README.read_text(), page, render(store, page)))


def render(store: dict, page: str) -> str:
    """The README block of a page: each section's headlines, under the machine, date and
    commit they were measured on (once for the sections of one run)."""
    out, last = [], None
    for section, entry in store.get(page, {}).items():
        source = (entry["date"], entry["machine"], entry["commit"])
        if source != last:
            out += [
                f"Measured by `make bench` on {source[0]}, {source[1]}, commit {source[2]}:",
                "",
            ]
            last = source
        out.append(f"**{section}**")
        out.append("")
        out += entry["lines"]
        out.append("")
    return "\n".join(out).rstrip("\n")


def markers(page: str) -> tuple[str, str]:
    return f"<!-- make bench: {page} -->", f"<!-- end of make bench: {page} -->"


def block(text: str, page: str) -> str:
    """What the README holds between a page's markers."""
    start, end = markers(page)
    head, _, rest = text.partition(start)
    inner, _, _ = rest.partition(end)
    return inner.strip("\n")


def replace_block(text: str, page: str, inner: str) -> str:
    start, end = markers(page)
    if start not in text or end not in text:
        raise SystemExit(f"README.md has no {start} ... {end} block")
    head, _, rest = text.partition(start)
    _, _, tail = rest.partition(end)
    return f"{head}{start}\n{inner}\n{end}{tail}"


if (
    __name__ == "__main__"
):  # the README's blocks again from the stored figures (after a layout change)
    stored = json.loads(STORE.read_text()) if STORE.exists() else {}
    text = README.read_text()
    for name in stored:
        text = replace_block(text, name, render(stored, name))
    README.write_text(text)
