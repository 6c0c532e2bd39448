"""Vertex arrays packed to about half their bytes: how the analysis node's cache keeps past frames
and how `its record --store packed` writes states (its_msgs/PackedExperimentState). Plain numpy.

- positions: each coordinate as a uint16 step across the frame's bounding box (6 B a vertex;
  error <= box size / 131070, 7.6 um on a 1 m mesh);
- other vectors (velocities, forces): float16 of the vector times a power of two that puts the
  frame's largest near 2^14 (6 B a vertex; relative error <= 2^-11 down to 2^-28 of the frame's
  largest, zero below). float16's own range would leave values under 6e-5 subnormal, a few bits,
  where a 10,000-vertex sheet's bending forces lie, and numpy converts subnormals ten times slower.
"""

from __future__ import annotations

import numpy as np

FLOAT16_TINY = float(np.finfo(np.float16).tiny)  # 2^-14, float16's smallest normal
POSITION_STEPS = 65535  # a coordinate's steps across the bounding box


def pack_positions(positions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, 3) uint16 steps, the box's lower corner (3,) [m] and its step (3,) [m] per unit."""
    # by coordinate, (3, n): numpy's reductions and broadcasts along an (n, 3) array's
    # columns run three values at a time, several times slower at 10,000 vertices
    columns = np.asarray(positions, float).reshape(-1, 3).T.copy()
    lower = columns.min(axis=1, initial=np.inf) if columns.size else np.zeros(3)
    upper = columns.max(axis=1, initial=-np.inf) if columns.size else np.zeros(3)
    step = np.maximum(upper - lower, 1e-12) / POSITION_STEPS
    columns -= lower[:, None]
    columns /= step[:, None]
    return np.rint(columns, out=columns).T.astype(np.uint16), lower, step


def unpack_positions(steps, lower, step) -> np.ndarray:
    """(n, 3) positions [m] (float64) from pack_positions' three parts."""
    steps = np.asarray(steps).reshape(-1, 3)
    return steps.astype(float) * np.asarray(step, float) + np.asarray(lower, float)


def pack_half(vectors) -> tuple[np.ndarray, float]:
    """(n, 3) float16 of vectors * scale, and the scale (a power of two, half_scale)."""
    scale = half_scale(vectors)
    scaled = np.asarray(vectors, np.float32).reshape(-1, 3) * np.float32(scale)
    scaled[np.abs(scaled) < FLOAT16_TINY] = 0.0  # under 2^-28 of the largest
    return scaled.astype(np.float16), scale


def unpack_half(packed, scale: float) -> np.ndarray:
    """(n, 3) vectors (float64) from pack_half's two parts."""
    return np.asarray(packed).reshape(-1, 3).astype(float) / scale


def half_scale(vectors) -> float:
    """The power of two that takes the largest finite magnitude among `vectors` into
    [2^13, 2^14): exact to multiply and divide by, far below float16's largest (65504) and with
    float16's normal range reaching 2^-28 of it. 1 when there is none (all zero or not finite;
    infinities and NaN are stored as they are)."""
    magnitudes = np.abs(np.asarray(vectors, np.float32))
    top = float(magnitudes.max(initial=0.0))
    if not np.isfinite(top):
        finite = magnitudes[np.isfinite(magnitudes)]
        top = float(finite.max(initial=0.0))
    if top == 0.0:
        return 1.0
    return float(np.ldexp(1.0, 14 - np.frexp(top)[1]))
