"""What the histograms show and how they follow the frames (thesis 3.3.1, 4.3): plain Python.

The user picks a force kind (membrane, bending, total), a mode (fixed, compressed, equalized),
a scope (this frame, or every cached frame), one experiment's values or all of them, and the
number of segments (`configure`). `histogram` then colours one experiment's vertices: the
counts are those of the scope's values, the segments those of the vertices. A compressed range
continues from the last one a bounded number of passes per frame, so it follows the forces over
a few frames; a fixed range is the values' extent when first seen and stays.
Non-finite values (a diverged experiment) count in the last segment and never move a range.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from its_sim_node.errors import ControlError
from its_sim_node.physics.state import FORCE_KINDS

from . import histogram as hist

MODES = hist.MODES
SCOPES = ("frame", "cache")
SEGMENTS = (2, 1024)  # allowed segment counts
LIVE_PASSES = 50  # compression passes per frame once a range exists
FIRST_PASSES = 500  # for a fresh range


@dataclasses.dataclass
class HistogramChoice:
    """force: one of FORCE_KINDS; mode: MODES; scope: SCOPES; all_experiments: one histogram
    over every experiment's values; segment_count."""

    force: str = "total"
    mode: str = "compressed"
    scope: str = "frame"
    all_experiments: bool = False
    segment_count: int = 16

    def describe(self) -> str:
        return (
            f"{self.force} force, {self.mode}, {self.scope} scope, "
            f"{'all experiments' if self.all_experiments else 'per experiment'}, "
            f"{self.segment_count} segments"
        )


class HistogramPolicy:
    def __init__(self):
        self.choice = HistogramChoice()
        self._ranges: dict[str, tuple[float, float]] = {}  # by key(): experiment or "*"

    def configure(
        self,
        *,
        force: str,
        mode: str,
        scope: str,
        all_experiments: bool,
        segment_count: int = 0,
        reset_range: bool = False,
    ) -> str:
        """Change what is shown (segment_count 0 keeps the count); ControlError naming every
        bad field, and nothing changed. A new segment count or reset_range starts the ranges
        again from the values' extent."""
        problems = []
        for name, value, allowed in (
            ("force", force, FORCE_KINDS),
            ("mode", mode, MODES),
            ("scope", scope, SCOPES),
        ):
            if value not in allowed:
                problems.append(f"{name} {value!r} unknown; allowed: {', '.join(allowed)}")
        low, high = SEGMENTS
        if segment_count and not low <= segment_count <= high:
            problems.append(f"segment_count {segment_count}; allowed {low}..{high} (0 keeps)")
        if problems:
            raise ControlError("; ".join(problems))
        c = self.choice
        c.force, c.mode, c.scope, c.all_experiments = force, mode, scope, bool(all_experiments)
        if segment_count:
            c.segment_count = int(segment_count)
        if reset_range or segment_count:
            self._ranges = {}
        return c.describe()

    def reset(self) -> None:
        """A new scene: ranges start again."""
        self._ranges = {}

    def key(self, experiment: str) -> str:
        """Whose values the counts are of: the experiment's, or "*" for all."""
        return "*" if self.choice.all_experiments else experiment

    def histogram(self, key: str, values: np.ndarray, reference: np.ndarray) -> hist.Histogram:
        """The segments of `values` (one experiment's vertices [N]) under the choice, with the
        boundaries and counts of `reference` (the scope's values [N])."""
        c = self.choice
        values = _finite_or_top(values)
        reference = np.asarray(reference, float)
        finite = reference[np.isfinite(reference)]
        if c.mode == "equalized":
            return hist.equalized(finite, c.segment_count, of=values)
        range_ = self._ranges.get(key)
        if c.mode == "compressed" or range_ is None:
            start = range_
            if start is None:
                start = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            if c.mode == "compressed":
                passes = LIVE_PASSES if range_ is not None else FIRST_PASSES
                result = hist.compress(finite, *start, c.segment_count, max_iterations=passes)
                start = (result.minimum, result.maximum)
            self._ranges[key] = range_ = start
        full = hist.fixed(_finite_or_top(reference), *range_, c.segment_count)
        mine = hist.fixed(values, *range_, c.segment_count)
        return hist.Histogram(full.boundaries, full.counts, mine.segment)


def _finite_or_top(values) -> np.ndarray:
    """NaN as +inf: a non-finite force falls into the last segment (the strongest)."""
    values = np.asarray(values, float)
    return np.where(np.isnan(values), np.inf, values)
