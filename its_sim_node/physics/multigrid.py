"""Aggregation multigrid for the implicit system: a CG preconditioner whose iteration count
grows little with the mesh and the time step, where block Jacobi's grows with both.

Why: A = M - h df/dv - h^2 df/dx couples stiff membrane springs (h^2 k / m in the tens of
thousands on the benchmark sheet at 101 x 101 and dt = 1/60 s) with soft bending. Block Jacobi
leaves the smooth, long-wavelength displacement fields with eigenvalues near zero, and CG needs
about as many iterations as the shorter of sqrt(h^2 k / m) and the mesh's width in edges to
resolve them. A coarse space that holds smooth fields removes them.

The preconditioner is built from all of A's terms (the membrane alone, with bending's
couplings left out, takes several times the iterations on the hanging sheet: its smooth
out-of-plane fields are held by bending and tension). The cycle smooths A', A's blocks on the
mesh's edges with each other block (the couplings of the two vertices opposite an edge,
bending's alone, half of A's blocks) lumped into its row's diagonal block: its symmetric part
added there, so A' is symmetric and gives every translation the energy A gives it, and a sweep
reads half the bytes. A step assembles A' straight into the edge pattern
(Evaluation.smoothing_matrix), and A itself only where A' is not positive definite (the cycle
then smooths A). The hierarchy is built once per mesh: vertices are grouped into aggregates of
neighbours on the graph of the smoothed pattern (each vertex whose neighbours are all free
takes them, the rest join the aggregate most of their neighbours are in), and again on the
coarse graph, down to COARSEST vertices. Each level's prolongation is piecewise constant (a
vertex takes its aggregate's displacement), so a step's coarse matrices are sums of the fine
3 x 3 blocks into precomputed slots: re-valued every step in one pass, never rebuilt.

One application is a symmetric V-cycle: SWEEPS forward block Gauss-Seidel sweeps, the coarse
correction times OVER_CORRECTION (piecewise constant prolongation underestimates smooth
fields' energy; the factor is the classic remedy, and below 2 keeps the cycle symmetric
positive definite), as many backward sweeps (reading each level's matrix from a copy with
its rows last first, so that they read it front to back: `backward_layout`), and a dense
Cholesky solve on the coarsest level. See docs/physics.md, "The multigrid preconditioner",
for what was measured and tried.

Both cores: the smoother, the cycle's residuals and CG's sums run their loops in parallel
(threads.py). Gauss-Seidel is sequential, so each level's rows are cut into PARTS strips smoothed
side by side, each reading the others' values from before the sweep (hybrid Gauss-Seidel); sums
are taken strip by strip and then in strip order. The strips are fixed by the level's size, not
by the threads, so one thread and two give the same numbers. CG applies A itself (A' only
preconditions) from the element terms (kernels.element_product, one thread): on one thread it
took 0.64 ms at 101 x 101 against 0.94 for the assembled matrix's product in the step, which
also needed A assembled (5.8-8.3 ms a step, against 4.4-5.3 for A' alone).

The cycle and CG's iterations are compiled whole (v_cycle, _iterate: one call a solve), the
levels' arrays handed over as tuples padded to LEVEL_SLOTS. Called level by level from Python,
the cycle's calls cost more than a small level's sweeps (101 x 101 at 1/60 s: CG 29.6-40.6 ms a
step before, 24.1-26.6 after; 41 x 41: 5.4-5.7 ms before, 4.1-4.5 after).
"""

from __future__ import annotations

import dataclasses
import functools

import numba
import numpy as np

from . import kernel_cache, kernels
from .solver import BlockPattern, CgResult, ConstraintFilter, filtered_product, projected_start

kernel_cache.use(__file__, calling=(kernels.__file__,))  # before the first kernel

COARSEST = 64  # [vertices] a level this small is solved directly
SWEEPS = 2  # block Gauss-Seidel sweeps before and after the coarse correction
OVER_CORRECTION = 1.5  # factor on the coarse correction
PARTS = 4  # row parts smoothed side by side (fixed: results do not depend on the threads)
PART_ROWS = 1000  # [vertices] at least this many a part
# Levels the compiled cycle takes (its tuples of level arrays are padded to this length, so that
# one compilation serves every mesh): 9^8 times fewer vertices than the mesh's at the sheet's
# rate of coarsening, far below COARSEST for any mesh this runs
LEVEL_SLOTS = 8
_OPTIONS = dict(nopython=True, cache=True, nogil=True, fastmath=False)  # IEEE, deterministic
_PARALLEL = dict(_OPTIONS, parallel=True)


class NotPositiveDefinite(ArithmeticError):
    """The V-cycle of this system is not positive definite (its coarsest matrix has no
    Cholesky factor, or it met r . B r <= 0): A itself is indefinite (an unclamped compressed
    spring) or nearly so. The caller solves with block Jacobi, whose CG reports indefinite
    curvature where A has it."""


@dataclasses.dataclass(frozen=True)
class Level:
    """One level below the finest: `aggregate` (n_fine,) maps each fine vertex to its coarse
    vertex; `pattern` is the coarse block pattern; `slot` (fine blocks,) the coarse block each
    fine block is summed into."""

    aggregate: np.ndarray
    pattern: BlockPattern
    slot: np.ndarray


@functools.lru_cache(maxsize=8)
def hierarchy(pattern: BlockPattern, coarsest: int = COARSEST) -> tuple[Level, ...]:
    """The aggregation levels below a mesh's block pattern down to `coarsest` vertices or
    fewer (at most LEVEL_SLOTS of them), built once per pattern."""
    levels = []
    fine = pattern
    while fine.vertex_count > coarsest and len(levels) < LEVEL_SLOTS:
        aggregate, count = _aggregate(fine.indptr, fine.indices)
        if count >= fine.vertex_count:  # nothing coarsens any more
            break
        rows = np.repeat(np.arange(fine.vertex_count), np.diff(fine.indptr))
        pairs = np.stack([aggregate[rows], aggregate[fine.indices]], 1)
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        coarse = BlockPattern(count, pairs)
        slot = coarse.slots(aggregate[rows], aggregate[fine.indices])
        levels.append(Level(aggregate, coarse, np.ascontiguousarray(slot)))
        fine = coarse
    return tuple(levels)


@numba.jit(**_OPTIONS)
def _aggregate(indptr, indices):
    """Greedy aggregation: a vertex whose neighbours are all free takes them into a new
    aggregate; then each remaining vertex joins the aggregate most of its neighbours are in;
    the last ones left form their own. Returns (aggregate of each vertex, count)."""
    n = indptr.shape[0] - 1
    aggregate = np.full(n, -1, np.int64)
    count = 0
    for i in range(n):
        if aggregate[i] >= 0:
            continue
        free = True
        for k in range(indptr[i], indptr[i + 1]):
            if aggregate[indices[k]] >= 0:
                free = False
                break
        if not free:
            continue
        for k in range(indptr[i], indptr[i + 1]):
            aggregate[indices[k]] = count
        aggregate[i] = count
        count += 1
    first = aggregate.copy()
    for i in range(n):
        if first[i] >= 0:
            continue
        best, votes = -1, 0
        for k in range(indptr[i], indptr[i + 1]):
            a = first[indices[k]]
            if a < 0:
                continue
            tally = 0
            for m in range(indptr[i], indptr[i + 1]):
                if first[indices[m]] == a:
                    tally += 1
            if tally > votes:
                best, votes = a, tally
        aggregate[i] = best
    for i in range(n):
        if aggregate[i] < 0:
            aggregate[i] = count
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                if aggregate[j] < 0:
                    aggregate[j] = count
            count += 1
    return aggregate, count


# -- the per-step work --------------------------------------------------------------------------


@numba.jit(**_OPTIONS)
def filter_blocks(indptr, indices, data, constrained, projector):
    """The filtered system in place: S A S + (I - S), with S the constraint filter (projector
    of constrained vertex i at constrained[i] >= 0, else -1): constrained directions decouple
    and become identity rows, so the system is positive definite on the free directions and
    leaves the removed ones alone."""
    n = indptr.shape[0] - 1
    tmp = np.empty((3, 3))
    for i in range(n):
        ci = constrained[i]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            cj = constrained[j]
            if ci < 0 and cj < 0:
                continue
            base = 9 * k
            for r in range(3):
                for c in range(3):
                    tmp[r, c] = data[base + 3 * r + c]
            if ci >= 0:  # rows: P_i B
                for c in range(3):
                    a0, a1, a2 = tmp[0, c], tmp[1, c], tmp[2, c]
                    for r in range(3):
                        p = projector[ci]
                        tmp[r, c] = p[r, 0] * a0 + p[r, 1] * a1 + p[r, 2] * a2
            if cj >= 0:  # columns: B P_j
                for r in range(3):
                    a0, a1, a2 = tmp[r, 0], tmp[r, 1], tmp[r, 2]
                    for c in range(3):
                        p = projector[cj]
                        tmp[r, c] = a0 * p[0, c] + a1 * p[1, c] + a2 * p[2, c]
            if i == j:  # + (I - P_i) on the diagonal
                p = projector[ci]
                for r in range(3):
                    for c in range(3):
                        tmp[r, c] += (1.0 if r == c else 0.0) - p[r, c]
            for r in range(3):
                for c in range(3):
                    data[base + 3 * r + c] = tmp[r, c]


@numba.jit(**_OPTIONS)
def galerkin(fine, slot, coarse):
    """coarse = P^T A P for a piecewise constant P: each fine block added into its slot."""
    coarse[:] = 0.0
    for k in range(slot.shape[0]):
        base, target = 9 * k, 9 * slot[k]
        for m in range(9):
            coarse[target + m] += fine[base + m]


@numba.jit(**_OPTIONS)
def _to_dense(indptr, indices, data, out):
    """out (3n, 3n, zero on entry) = the block matrix."""
    for i in range(indptr.shape[0] - 1):
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            for r in range(3):
                for c in range(3):
                    out[3 * i + r, 3 * j + c] = data[9 * k + 3 * r + c]


@numba.jit(**_OPTIONS)
def get_diagonal(data, diagonal, out):
    """out (n, 3, 3) = the diagonal blocks."""
    for i in range(diagonal.shape[0]):
        base = 9 * diagonal[i]
        for r in range(3):
            for c in range(3):
                out[i, r, c] = data[base + 3 * r + c]


@numba.jit(**_OPTIONS)
def _row_product(indptr, indices, data, x, out, i):
    """out[row i] = (A x)[row i], summed in the row's order."""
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


@numba.jit(**_PARALLEL)
def bsr_matvec(indptr, indices, data, x, out):
    """out = A x for 3 x 3 blocks, rows in parallel (each row's sum in one order: the result
    does not depend on the thread count)."""
    for i in numba.prange(indptr.shape[0] - 1):
        _row_product(indptr, indices, data, x, out, i)


@numba.jit(**_OPTIONS)
def bsr_matvec_serial(indptr, indices, data, x, out):
    """bsr_matvec on one thread, the same numbers: for the coarse levels, too small to be
    worth starting threads for."""
    for i in range(indptr.shape[0] - 1):
        _row_product(indptr, indices, data, x, out, i)


@numba.jit(**_OPTIONS)
def _sweep_part(indptr, offset, indices, data, inverse, b, x, before, lower, upper, forward, zero):
    """One block Gauss-Seidel sweep over rows [lower, upper); a row reads the values of rows
    outside them from `before`. Row i's blocks are the indptr[i + 1] - indptr[i] from offset[i]
    on in `indices` and `data` (the pattern's own layout, or for a backward sweep the one that
    stores the rows last first: `backward_layout`). zero: x and before are zero on entry (a
    forward sweep's first from a zero guess): only the blocks left of the diagonal within the
    part can contribute, and the row's blocks are sorted by column, so the rest are not even
    read."""
    for step in range(upper - lower):
        i = lower + step if forward else upper - 1 - step
        r0, r1, r2 = b[3 * i], b[3 * i + 1], b[3 * i + 2]
        first = offset[i]
        for k in range(first, first + indptr[i + 1] - indptr[i]):
            j = indices[k]
            if zero:
                if j >= i:
                    break
                if j < lower:
                    continue
            elif j == i:
                continue
            base = 9 * k
            if lower <= j < upper:
                x0, x1, x2 = x[3 * j], x[3 * j + 1], x[3 * j + 2]
            else:
                x0, x1, x2 = before[3 * j], before[3 * j + 1], before[3 * j + 2]
            r0 -= data[base] * x0 + data[base + 1] * x1 + data[base + 2] * x2
            r1 -= data[base + 3] * x0 + data[base + 4] * x1 + data[base + 5] * x2
            r2 -= data[base + 6] * x0 + data[base + 7] * x1 + data[base + 8] * x2
        m = inverse[i]
        x[3 * i] = m[0, 0] * r0 + m[0, 1] * r1 + m[0, 2] * r2
        x[3 * i + 1] = m[1, 0] * r0 + m[1, 1] * r1 + m[1, 2] * r2
        x[3 * i + 2] = m[2, 0] * r0 + m[2, 1] * r1 + m[2, 2] * r2


@numba.jit(**_PARALLEL)
def gauss_seidel(indptr, offset, indices, data, inverse, b, x, forward, starts, zero=False):
    """One block Gauss-Seidel sweep on A x = b, in place, forward or backward, within each of
    the parts [starts[p], starts[p + 1]) of the rows at once; a row reads the other parts'
    values from before the sweep (hybrid Gauss-Seidel, as in hypre). The parts are fixed by
    the matrix (`partition`), not by the threads, so the result is the same on any number.
    offset, indices, data: the matrix in the layout the sweep's direction reads front to back
    (see _sweep_part); zero: x is zero on entry (see _sweep_part; forward only)."""
    before = x if zero else x.copy()
    for part in numba.prange(starts.shape[0] - 1):
        _sweep_part(
            indptr, offset, indices, data, inverse, b, x, before, starts[part],
            starts[part + 1], forward, zero,
        )  # fmt: skip


@numba.jit(**_OPTIONS)
def gauss_seidel_serial(indptr, offset, indices, data, inverse, b, x, forward, starts, zero=False):
    """gauss_seidel on one thread, the same numbers (the coarse levels)."""
    before = x if zero else x.copy()
    for part in range(starts.shape[0] - 1):
        _sweep_part(
            indptr, offset, indices, data, inverse, b, x, before, starts[part],
            starts[part + 1], forward, zero,
        )  # fmt: skip


@functools.lru_cache(maxsize=32)
def backward_layout(pattern: BlockPattern) -> tuple[np.ndarray, np.ndarray]:
    """(offset, indices) of a pattern's blocks stored with its rows last first, each row's
    blocks in their own order: row i's from offset[i] = blocks - indptr[i + 1] on. A backward
    sweep reads its matrix in this layout front to back; in the pattern's own it reads it back
    to front, which the prefetcher of this machine's cores does not follow (101 x 101: a
    backward sweep 1.4-8x a forward one, from run to run)."""
    offset = (pattern.block_count - pattern.indptr[1:]).astype(np.int32)
    indices = np.empty_like(pattern.indices)
    _reverse_rows(pattern.indptr, offset, pattern.indices, 1, indices)
    return offset, indices


@numba.jit(**_OPTIONS)
def _reverse_rows(indptr, offset, values, width, out):
    """out = a flat array of `width` values a block (9 for 3 x 3 blocks, 1 for the indices) in
    the layout of `backward_layout`: each row's run of blocks moved as one piece."""
    width = np.int64(width)  # int64 offsets and a loop over row views: as fast as a copy
    for i in range(indptr.shape[0] - 1):  # (int32 arithmetic and slice assignment took 3x)
        begin, end = width * np.int64(indptr[i]), width * np.int64(indptr[i + 1])
        first = width * np.int64(offset[i])
        target, source = out[first : first + end - begin], values[begin:end]
        for k in range(end - begin):
            target[k] = source[k]


@numba.jit(**_OPTIONS)
def _range_dot(a, b, lower, upper):
    """a . b over vertices [lower, upper), summed in order."""
    total = 0.0
    for k in range(3 * lower, 3 * upper):
        total += a[k] * b[k]
    return total


@numba.jit(**_OPTIONS)
def _in_order(partial):
    """The parts' sums added in part order (what makes every parallel sum here the same on any
    number of threads)."""
    total = 0.0
    for part in range(partial.shape[0]):
        total += partial[part]
    return total


@numba.jit(**_PARALLEL)
def dot(a, b, starts):
    """a . b summed part by part over the vertex ranges of `starts` and then over the parts in
    order: the same sum on any number of threads."""
    parts = starts.shape[0] - 1
    partial = np.zeros(parts)
    for part in numba.prange(parts):
        partial[part] = _range_dot(a, b, starts[part], starts[part + 1])
    return _in_order(partial)


@numba.jit(**_PARALLEL)
def step_along(x, r, d, q, alpha, starts):
    """x += alpha d and r -= alpha q in place; returns r . r summed as `dot` sums it: CG's
    update and its residual's norm in one pass."""
    parts = starts.shape[0] - 1
    partial = np.zeros(parts)
    for part in numba.prange(parts):
        total = 0.0
        for k in range(3 * starts[part], 3 * starts[part + 1]):
            x[k] += alpha * d[k]
            r[k] -= alpha * q[k]
            total += r[k] * r[k]
        partial[part] = total
    return _in_order(partial)


@numba.jit(**_OPTIONS)
def dot_serial(a, b, starts):
    """`dot` on this thread, the same sum: for a step that runs no parallel kernel otherwise
    (block Jacobi's), where waking OpenMP's threads, which then spin beside the serial work, cost
    more than the sum."""
    total = 0.0
    for part in range(starts.shape[0] - 1):
        total += _range_dot(a, b, starts[part], starts[part + 1])
    return total


@functools.lru_cache(maxsize=64)
def partition(n: int, part_rows: int = PART_ROWS) -> np.ndarray:
    """The row parts of an n-vertex level: PARTS equal ranges of consecutive vertices (strips
    of the mesh, which numbers its vertices row by row), fewer where a part would have less
    than part_rows vertices. (parts + 1,) boundaries, one array per size (cached: not to be
    written to)."""
    parts = max(1, min(PARTS, n // part_rows))
    return np.linspace(0, n, parts + 1).round().astype(np.int64)


@numba.jit(**_OPTIONS)
def restrict(aggregate, fine, coarse):
    """coarse = P^T fine: each fine vertex's three values added to its aggregate's."""
    coarse[:] = 0.0
    for i in range(aggregate.shape[0]):
        a = aggregate[i]
        coarse[3 * a] += fine[3 * i]
        coarse[3 * a + 1] += fine[3 * i + 1]
        coarse[3 * a + 2] += fine[3 * i + 2]


class Multigrid:
    """The V-cycle preconditioner of one step's system.

    pattern, values: the matrix the cycle smooths, A' in the edge pattern
    (Evaluation.smoothing_matrix) or A in the mesh's pattern (Evaluation.matrix), consumed;
    constraints: the step's filter S; coarsest: see hierarchy; part_rows: see partition. The
    smoother works on each level's parts side by side (hybrid Gauss-Seidel, see gauss_seidel):
    forward and backward sweeps stay each other's transposes, so the cycle stays symmetric. The
    fine matrix is filtered to S A' S + (I - S) (`patterns[0]`, `values[0]`): the constrained
    directions decouple, so the cycle maps the free directions to themselves."""

    def __init__(
        self,
        pattern: BlockPattern,
        values: np.ndarray,
        constraints: ConstraintFilter,
        *,
        coarsest: int = COARSEST,
        part_rows: int = PART_ROWS,
    ):
        n = pattern.vertex_count
        constrained = np.full(n, -1, np.int64)
        constrained[constraints.index] = np.arange(constraints.count)
        projector = np.ascontiguousarray(constraints.projector)
        filter_blocks(pattern.indptr, pattern.indices, values, constrained, projector)
        self.levels = hierarchy(pattern, coarsest)
        self.patterns = [pattern] + [level.pattern for level in self.levels]
        self.parts = [partition(p.vertex_count, part_rows) for p in self.patterns]
        self.values = [values]
        for level in self.levels:
            coarse = np.empty(level.pattern.block_count * 9)
            galerkin(self.values[-1], level.slot, coarse)
            self.values.append(coarse)
        self.inverses, self.backward = [], []
        for level_pattern, data in zip(self.patterns[:-1], self.values[:-1]):
            blocks = np.empty((level_pattern.vertex_count, 3, 3))
            get_diagonal(data, level_pattern.diagonal, blocks)
            kernels.invert_blocks(blocks)
            self.inverses.append(blocks)
            offset, indices = backward_layout(level_pattern)
            stored = np.empty_like(data)
            _reverse_rows(level_pattern.indptr, offset, data, 9, stored)
            self.backward.append((offset, indices, stored))
        coarsest_pattern = self.patterns[-1]
        dense = np.zeros((3 * coarsest_pattern.vertex_count,) * 2)
        _to_dense(coarsest_pattern.indptr, coarsest_pattern.indices, self.values[-1], dense)
        # a floor far below any block's scale keeps the factor defined if a coarse block of
        # free vertices with no springs (a loose vertex) is singular to rounding
        floor = 1e-12 * np.trace(dense) / len(dense)
        try:
            self.factor = np.linalg.cholesky(dense + floor * np.eye(len(dense)))
        except np.linalg.LinAlgError:
            raise NotPositiveDefinite("the coarsest matrix has no Cholesky factor") from None

        self.packed = _packed(self)

    def apply(self, r: np.ndarray) -> np.ndarray:
        """An approximation of the fine matrix's inverse times r (3n,), by one symmetric
        V-cycle: a symmetric positive definite operator, as CG needs."""
        work = self.workspace()
        return v_cycle(self.packed, self.factor, np.ascontiguousarray(r, float), *work).copy()

    def workspace(self) -> tuple:
        """The cycle's vectors (solution, right-hand side, residual) of every level, each a
        tuple padded as `packed`'s, to be handed to v_cycle."""
        sizes = [3 * p.vertex_count for p in self.patterns]
        sizes += [0] * (LEVEL_SLOTS + 1 - len(sizes))
        return tuple(tuple(np.zeros(size) for size in sizes) for _ in range(3))

    def dot(self, a: np.ndarray, b: np.ndarray) -> float:
        """a . b over the fine level's parts (the same sum on any number of threads)."""
        return float(dot(a, b, self.parts[0]))


# dtype and dimensions of each kind of array in `_packed`, for the padding
_PACKED_KINDS = (
    (np.int32, 1),
    (np.int32, 1),
    (np.float64, 1),
    (np.int32, 1),
    (np.int32, 1),
    (np.float64, 1),
    (np.float64, 3),
    (np.int64, 1),
    (np.int64, 1),
)


def _packed(grid: Multigrid) -> tuple:
    """The smoothed levels' arrays as v_cycle takes them: (their count, then per kind of array
    the tuple of every smoothed level's, padded to LEVEL_SLOTS with empty ones: indptr,
    indices, values, backward offsets, backward indices, backward values, inverse diagonal
    blocks, parts, aggregates)."""
    smoothed = grid.patterns[:-1]
    columns = (
        [p.indptr for p in smoothed],
        [p.indices for p in smoothed],
        grid.values[:-1],
        [b[0] for b in grid.backward],
        [b[1] for b in grid.backward],
        [b[2] for b in grid.backward],
        grid.inverses,
        grid.parts[:-1],
        [level.aggregate for level in grid.levels],
    )
    padded = []
    for arrays, (dtype, dimensions) in zip(columns, _PACKED_KINDS):
        empty = np.zeros((0,) * dimensions if dimensions == 1 else (0, 3, 3), dtype)
        padded.append(tuple(arrays) + (empty,) * (LEVEL_SLOTS - len(arrays)))
    return (len(smoothed), *padded)


@numba.jit(**_OPTIONS)
def v_cycle(packed, factor, b, xs, bs, residuals):
    """One symmetric V-cycle on the fine level's b (see Multigrid): per smoothed level SWEEPS
    forward sweeps from zero, the residual restricted to the next level, and on the way back
    the next level's solution times OVER_CORRECTION prolonged onto the level's and SWEEPS
    backward sweeps; the coarsest solved by its Cholesky factor. packed: `_packed`; xs, bs,
    residuals: every level's solution, right-hand side and residual (Multigrid.workspace).
    Returns the fine level's solution, xs[0] (overwritten by the next cycle)."""
    depth = packed[0]
    indptrs, indiceses, datas = packed[1], packed[2], packed[3]
    offsets, backward_indiceses, backward_datas = packed[4], packed[5], packed[6]
    inverses, partses, aggregates = packed[7], packed[8], packed[9]
    for level in range(depth):
        rhs = b if level == 0 else bs[level]
        x, parts = xs[level], partses[level]
        indptr, indices, data = indptrs[level], indiceses[level], datas[level]
        parallel = parts.shape[0] > 2  # one part: too small a level to start threads for
        x[:] = 0.0
        forward = (indptr, indptr, indices, data, inverses[level], rhs, x, True, parts)
        for k in range(SWEEPS):
            if parallel:
                gauss_seidel(*forward, k == 0)
            else:
                gauss_seidel_serial(*forward, k == 0)
        residual = residuals[level]
        if parallel:
            bsr_matvec(indptr, indices, data, x, residual)
        else:
            bsr_matvec_serial(indptr, indices, data, x, residual)
        for k in range(residual.shape[0]):
            residual[k] = rhs[k] - residual[k]
        restrict(aggregates[level], residual, bs[level + 1])
    _cholesky_solve(factor, b if depth == 0 else bs[depth], xs[depth])
    for level in range(depth - 1, -1, -1):
        rhs = b if level == 0 else bs[level]
        x, parts, aggregate, coarse = xs[level], partses[level], aggregates[level], xs[level + 1]
        for i in range(aggregate.shape[0]):
            a = aggregate[i]
            for k in range(3):
                x[3 * i + k] += coarse[3 * a + k] * OVER_CORRECTION
        backward = (
            indptrs[level],
            offsets[level],
            backward_indiceses[level],
            backward_datas[level],
        )
        for _ in range(SWEEPS):
            if parts.shape[0] > 2:
                gauss_seidel(*backward, inverses[level], rhs, x, False, parts, False)
            else:
                gauss_seidel_serial(*backward, inverses[level], rhs, x, False, parts, False)
    return xs[0]


@numba.jit(**_OPTIONS)
def _cholesky_solve(factor, b, x):
    """x = (L L^T)^-1 b for the lower triangular factor L: forward, then back substitution."""
    n = b.shape[0]
    for i in range(n):
        total = b[i]
        for j in range(i):
            total -= factor[i, j] * x[j]
        x[i] = total / factor[i, i]
    for i in range(n - 1, -1, -1):
        total = x[i]
        for j in range(i + 1, n):
            total -= factor[j, i] * x[j]
        x[i] = total / factor[i, i]


_CONVERGED_OR_LIMIT, _INDEFINITE, _NOT_POSITIVE = 0, 1, 2  # how _iterate stopped


@numba.jit(**_OPTIONS)
def _iterate(
    elements, h, index, projector, packed, factor, parts, x, r, threshold, max_iterations, xs,
    bs, rs,
):  # fmt: skip
    """CG's iterations from x and its residual r (both updated in place), preconditioned by
    v_cycle and filtered by S (index, projector), A applied from the element terms, its sums
    over the fine level's parts, until |r| <= threshold or max_iterations: (iterations, |r|,
    how it stopped: _INDEFINITE at a direction of non-positive curvature, _NOT_POSITIVE where
    the cycle met r . B r <= 0)."""
    r_norm = np.sqrt(dot(r, r, parts))
    d = v_cycle(packed, factor, r, xs, bs, rs).copy()
    kernels.filter_in_place(d, index, projector)
    delta = dot(r, d, parts)
    q = np.empty_like(d)
    iterations = 0
    while r_norm > threshold and iterations < max_iterations:
        kernels.element_product(elements, 1.0, h, h * h, d, q)
        kernels.filter_in_place(q, index, projector)
        curvature = dot(d, q, parts)
        if not delta > 0.0:
            return iterations, r_norm, _NOT_POSITIVE
        if curvature <= 0.0:
            return iterations, r_norm, _INDEFINITE
        alpha = delta / curvature
        r_norm = np.sqrt(step_along(x, r, d, q, alpha, parts))
        s = v_cycle(packed, factor, r, xs, bs, rs)
        kernels.filter_in_place(s, index, projector)
        delta_new = dot(r, s, parts)
        ratio = delta_new / delta
        for k in range(d.shape[0]):
            d[k] = d[k] * ratio + s[k]
        delta = delta_new
        iterations += 1
    return iterations, r_norm, _CONVERGED_OR_LIMIT


def solve(
    elements: tuple,
    h: float,
    b: np.ndarray,
    constraints: ConstraintFilter,
    prescribed: np.ndarray,
    guess: np.ndarray | None,
    multigrid: Multigrid,
    *,
    tolerance: float,
    max_iterations: int,
    history: tuple | None = None,
) -> CgResult:
    """A dv = b as solver.solve solves it (the modified PCG of Baraff & Witkin with the same
    start, stopping rule and result), preconditioned by the V-cycle instead of block Jacobi, A
    applied from `elements` (solver.filtered_product). history: two earlier velocity changes
    (3n,) or None; given, CG starts from the prescribed part plus their combination closest to
    the solution (solver.projected_start, its residual from the two products it takes) instead
    of from `guess`, unless there is none. Raises NotPositiveDefinite if the cycle is not."""

    product = filtered_product(elements, h, constraints)
    z = np.ascontiguousarray(prescribed, float)
    filtered_b = constraints.apply(b)
    reference_vector = filtered_b - product(z) if z.any() else filtered_b
    reference = float(np.sqrt(multigrid.dot(reference_vector, reference_vector)))
    if reference == 0.0:
        return CgResult(z.copy(), 0, 0.0, True)
    start = None
    if history is not None:
        start = projected_start(history, product, reference_vector, z, constraints, multigrid.dot)
    if start is None:
        x0 = np.zeros_like(b) if guess is None else np.asarray(guess, float).reshape(-1)
        x = constraints.apply(x0 - z) + z
        start = (x, filtered_b - product(x))
    x, r = start
    threshold = tolerance * reference
    iterations, r_norm, status = _iterate(
        elements,
        h,
        constraints.index,
        np.ascontiguousarray(constraints.projector),
        multigrid.packed,
        multigrid.factor,
        multigrid.parts[0],
        x,
        r,
        threshold,
        max_iterations,
        *multigrid.workspace(),
    )
    if status == _NOT_POSITIVE:
        raise NotPositiveDefinite("the V-cycle met r . B r <= 0")
    indefinite = status == _INDEFINITE
    return CgResult(x, iterations, r_norm / reference, r_norm <= threshold, indefinite)
