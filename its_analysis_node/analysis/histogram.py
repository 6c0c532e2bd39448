"""Force histograms (thesis 3.3.1, 4.3.1, 4.3.2): fixed segments, compression, equalization.

numpy (the compression's passes compiled by numba), no ROS. Values are force magnitudes [N].
A histogram has `segment_count` segments from `minimum` to `maximum`; values at or below the
minimum fall into the first segment, at or above the maximum into the last (Fig. 1). Segment k
is drawn with the hue of `segment_colors`: blue for the weakest forces through green and yellow
to red for the strongest.
"""

from __future__ import annotations

import colorsys
import dataclasses

import numba
import numpy as np

from its_sim_node.physics import kernel_cache

kernel_cache.use(__file__)  # before the kernel below

MODES = ("fixed", "compressed", "equalized")


@dataclasses.dataclass(frozen=True)
class Histogram:
    """boundaries: (segments + 1,) ascending [N]; counts: (segments,); segment: (values,) the
    segment of each value."""

    boundaries: np.ndarray
    counts: np.ndarray
    segment: np.ndarray

    @property
    def minimum(self) -> float:
        return float(self.boundaries[0])

    @property
    def maximum(self) -> float:
        return float(self.boundaries[-1])


def fixed(values: np.ndarray, minimum: float, maximum: float, segment_count: int) -> Histogram:
    """Equal-width segments between minimum and maximum, the ends catching what lies beyond."""
    values = np.asarray(values, float)
    if not maximum > minimum:
        maximum = minimum + max(abs(minimum), 1.0) * 1e-9
    width = (maximum - minimum) / segment_count
    segment = np.clip(np.floor((values - minimum) / width), 0, segment_count - 1).astype(np.int64)
    counts = np.bincount(segment, minlength=segment_count)
    return Histogram(minimum + width * np.arange(segment_count + 1), counts, segment)


def equalized(values: np.ndarray, segment_count: int, *, of: np.ndarray | None = None) -> Histogram:
    """The discrete cumulative mapping of Fig. 6: a value D_A goes to level
    floor(D_M * n_k / N) (capped at D_M - 1), where n_k counts the values <= D_A and N all of
    them; segments hold about N / D_M values each and their widths differ.

    of: map these values instead (the vertices of one frame against the values of the whole
    scope); the boundaries and counts stay those of `values`."""
    values = np.asarray(values, float)
    n = len(values)
    if n == 0:
        return fixed(values if of is None else of, 0.0, 1.0, segment_count)
    ordered = np.sort(values)

    def level(v):
        at_or_below = np.searchsorted(ordered, v, side="right")  # n_k
        return np.minimum((segment_count * at_or_below) // n, segment_count - 1).astype(np.int64)

    segment = level(values)
    counts = np.bincount(segment, minlength=segment_count)
    # level k holds the values of rank k N / D_M .. (k + 1) N / D_M: its bounds are those quantiles
    quantiles = np.quantile(ordered, np.linspace(0.0, 1.0, segment_count + 1))
    return Histogram(quantiles, counts, segment if of is None else level(np.asarray(of, float)))


@dataclasses.dataclass
class CompressionResult:
    minimum: float
    maximum: float
    iterations: int
    stopped_by_oscillation: bool


def compress(
    values: np.ndarray,
    minimum: float,
    maximum: float,
    segment_count: int,
    *,
    window: int = 50,
    max_iterations: int = 500,
) -> CompressionResult:
    """The thesis's boundary-adjusting compression (4.3.1), as it is meant.

    Each pass: find the first and the last segment holding more than twice the average count.
    An inner one moves its side's boundary inward by half a segment (compression); the end
    segment itself moves the boundary to the mean value it holds (expansion when the values
    beyond the range pile up there). Repeat while a boundary changed and the last `window`
    adjustments do not average to nearly zero (under 5 % of a segment) on both sides
    (oscillation). The values are sorted once; a pass costs O(segments log N), compiled (the
    live histogram takes 50 passes a frame: as numpy calls they cost milliseconds at 10,000
    vertices, most of it the calls; tests/oracles.py has the plain twin it is checked against).
    """
    ordered = np.sort(np.asarray(values, float).reshape(-1))
    if ordered.size == 0:
        return CompressionResult(minimum, maximum, 0, False)
    prefix = np.concatenate([[0.0], np.cumsum(ordered)])
    low, high, iterations, oscillation = _compress(
        ordered, prefix, float(minimum), float(maximum), int(segment_count), int(window),
        int(max_iterations),
    )  # fmt: skip
    return CompressionResult(low, high, int(iterations), bool(oscillation))


@numba.jit(nopython=True, cache=True, nogil=True)
def _compress(ordered, prefix, minimum, maximum, size, window, max_iterations):
    """compress's passes over the sorted values and their prefix sums; (minimum, maximum,
    iterations, stopped by oscillation)."""
    n = ordered.size
    average = n / size
    changes = np.zeros((window, 2))  # the last `window` adjustments, a ring from `oldest`
    held, oldest = 0, 0
    drift_low = drift_high = 0.0  # sums of the adjustments in the window
    for iteration in range(1, max_iterations + 1):
        width = (maximum - minimum) / size
        lower, upper = size, -1  # the first and the last crowded segment
        begin = 0
        for k in range(size):
            end = np.searchsorted(ordered, minimum + width * (k + 1)) if k < size - 1 else n
            if (end - begin) / average > 2.0:
                if lower == size:
                    lower = k
                upper = k
            begin = end
        # avoid compression to range size zero
        if lower == upper:
            if upper == size - 1:
                lower = upper - 1  # FIX: the pseudo-code compares (==) where it assigns
            else:
                upper = lower + 1  # FIX: == again, and its `else` belongs to this inner if
        new_min, new_max = minimum, maximum
        if lower == size:
            pass  # no crowded segment
        elif lower != 0:
            new_min = minimum + 0.5 * width  # crowded segment above the lower boundary
        else:  # crowded at the lower boundary: the mean of the values below its top
            b = np.searchsorted(ordered, minimum + width)
            new_min = (prefix[b] - prefix[0]) / b if b > 0 else minimum
        if upper == -1:
            pass
        elif upper != size - 1:
            new_max = maximum - 0.5 * width
        else:
            # FIX: the pseudo-code sets minBoundary here; the upper boundary is meant
            a = np.searchsorted(ordered, maximum - width)
            new_max = (prefix[n] - prefix[a]) / (n - a) if n > a else maximum
        if new_max <= new_min:  # would collapse the range: keep the last valid one
            return minimum, maximum, iteration, False
        # boundariesChanged: a move under a thousandth of a segment changes nothing visible
        # (and a boundary converging geometrically would otherwise never stop)
        if abs(new_min - minimum) <= 1e-3 * width and abs(new_max - maximum) <= 1e-3 * width:
            return new_min, new_max, iteration, False
        change_low, change_high = new_min - minimum, new_max - maximum
        if held == window:
            drift_low, drift_high = drift_low - changes[oldest, 0], drift_high - changes[oldest, 1]
            changes[oldest, 0], changes[oldest, 1] = change_low, change_high
            oldest = (oldest + 1) % window
        else:
            changes[held, 0], changes[held, 1] = change_low, change_high
            held += 1
        drift_low, drift_high = drift_low + change_low, drift_high + change_high
        minimum, maximum = new_min, new_max
        if held == window:
            limit = 0.05 * (maximum - minimum) / size * window
            if abs(drift_low) < limit and abs(drift_high) < limit:
                return minimum, maximum, iteration, True
    return minimum, maximum, max_iterations, False


def segment_colors(segment_count: int) -> np.ndarray:
    """(segments, 3) uint8 RGB: the hue ramp of Fig. 1, blue (weak) to red (strong)."""
    hues = np.linspace(240.0, 0.0, segment_count) / 360.0
    return np.array(
        [[round(255 * c) for c in colorsys.hsv_to_rgb(h, 1.0, 1.0)] for h in hues], np.uint8
    )
