"""Compiled inner loops (numba) for the implicit step, where numpy pays for temporaries and
interpreter overhead: filling the system matrix's block values and the modified PCG.

Measured on the benchmark sheet (benchmarks/step_time.py): the numpy scatter of the hinge
blocks alone built 4.3 million weights per step at 101 x 101, and at 41 x 41 the CG loop's
per-call overhead exceeded its arithmetic. Each kernel has a numpy twin that the tests compare
it with (system.py, integrator.py).
"""

from __future__ import annotations

import numba
import numpy as np

_OPTIONS = dict(nopython=True, cache=True, nogil=True, fastmath=False)  # IEEE, deterministic


@numba.jit(**_OPTIONS)
def add_pair_blocks(values, slots, blocks, sign):
    """values[(slot*9):(slot*9+9)] += sign * (+B on pp and qq, -B on pq and qp).

    values: (blocks*9,) BSR values; slots: (s, 4) block slots pp, qq, pq, qp; blocks: (s, 3, 3).
    """
    for e in range(slots.shape[0]):
        for r in range(3):
            for c in range(3):
                v = sign * blocks[e, r, c]
                k = 3 * r + c
                values[slots[e, 0] * 9 + k] += v
                values[slots[e, 1] * 9 + k] += v
                values[slots[e, 2] * 9 + k] -= v
                values[slots[e, 3] * 9 + k] -= v


@numba.jit(**_OPTIONS)
def add_rank_one_blocks(values, slots, gradient, coefficient):
    """values += coefficient_h * g_h g_h^T for every hinge h, block by block.

    slots: (h, 16) block slot of vertex pair (k, l) at 4k + l; gradient: (h, 4, 3);
    coefficient: (h,).
    """
    for h in range(slots.shape[0]):
        ch = coefficient[h]
        for k in range(4):
            for m in range(4):
                base = slots[h, 4 * k + m] * 9
                for p in range(3):
                    gk = ch * gradient[h, k, p]
                    for q in range(3):
                        values[base + 3 * p + q] += gk * gradient[h, m, q]


@numba.jit(**_OPTIONS)
def add_diagonal(values, diagonal_slots, masses):
    """values += m_i I on every vertex's diagonal block."""
    for i in range(diagonal_slots.shape[0]):
        base = diagonal_slots[i] * 9
        values[base] += masses[i]
        values[base + 4] += masses[i]
        values[base + 8] += masses[i]


@numba.jit(**_OPTIONS)
def _bsr_matvec(indptr, indices, data, x, out):
    n = indptr.shape[0] - 1
    for i in range(n):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = 3 * indices[k]
            b = 9 * k
            x0, x1, x2 = x[j], x[j + 1], x[j + 2]
            a0 += data[b] * x0 + data[b + 1] * x1 + data[b + 2] * x2
            a1 += data[b + 3] * x0 + data[b + 4] * x1 + data[b + 5] * x2
            a2 += data[b + 6] * x0 + data[b + 7] * x1 + data[b + 8] * x2
        out[3 * i] = a0
        out[3 * i + 1] = a1
        out[3 * i + 2] = a2


@numba.jit(**_OPTIONS)
def _filter(v, index, projector):
    """v <- S v on the constrained vertices, in place."""
    for m in range(index.shape[0]):
        i = 3 * index[m]
        v0, v1, v2 = v[i], v[i + 1], v[i + 2]
        for r in range(3):
            v[i + r] = projector[m, r, 0] * v0 + projector[m, r, 1] * v1 + projector[m, r, 2] * v2


@numba.jit(**_OPTIONS)
def modified_pcg_bsr(
    indptr, indices, data, b, index, projector, z, x0, inverse_diagonal, tolerance, max_iterations
):
    """The modified PCG of system.modified_pcg on a BSR matrix, fused loops, same arithmetic
    order per vector operation. Returns (x, iterations, relative residual, converged,
    indefinite: stopped at a direction of non-positive curvature)."""
    n3 = b.shape[0]
    work = np.empty(n3)
    # x = S x0 + (I - S) z
    x = x0 - z
    _filter(x, index, projector)
    x += z
    _bsr_matvec(indptr, indices, data, x, work)
    r = b - work
    _filter(r, index, projector)
    has_z = False
    for k in range(n3):
        if z[k] != 0.0:
            has_z = True
            break
    if has_z:
        _bsr_matvec(indptr, indices, data, z, work)
        ref_vec = b - work
    else:
        ref_vec = b.copy()
    _filter(ref_vec, index, projector)
    reference = np.sqrt(np.dot(ref_vec, ref_vec))
    if reference == 0.0:
        return z.copy(), 0, 0.0, True, False
    threshold = tolerance * reference
    r_norm = np.sqrt(np.dot(r, r))
    d = inverse_diagonal * r
    _filter(d, index, projector)
    delta = np.dot(r, d)
    q = np.empty(n3)
    iterations = 0
    indefinite = False
    while r_norm > threshold and iterations < max_iterations:
        _bsr_matvec(indptr, indices, data, d, q)
        _filter(q, index, projector)
        curvature = np.dot(d, q)
        if curvature <= 0.0:
            indefinite = True
            break
        alpha = delta / curvature
        delta_new = 0.0
        r_sq = 0.0
        for k in range(n3):
            x[k] += alpha * d[k]
            r[k] -= alpha * q[k]
            r_sq += r[k] * r[k]
        r_norm = np.sqrt(r_sq)
        for k in range(n3):
            work[k] = inverse_diagonal[k] * r[k]
            delta_new += r[k] * work[k]
        beta = delta_new / delta
        delta = delta_new
        for k in range(n3):
            d[k] = work[k] + beta * d[k]
        _filter(d, index, projector)
        iterations += 1
    return x, iterations, r_norm / reference, r_norm <= threshold, indefinite
