"""The implicit system: block sparsity pattern, constraint filter, modified preconditioned CG.

The matrix A = M - h df/dv - h^2 df/dx has one 3x3 block per vertex and per interacting
vertex pair. Its pattern (a BSR matrix) and the scatter of every element's blocks into it are
built once per mesh; per step only the block values change.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import scipy.sparse

_I3 = np.eye(3)


class BlockPattern:
    """Block sparsity of a symmetric 3n x 3n matrix: the diagonal plus both blocks of each pair.

    n: vertex count; pairs: (p, 2) interacting vertex pairs (duplicates allowed).
    Blocks are stored in row-major order, as scipy's BSR format expects.
    """

    def __init__(self, n: int, pairs: np.ndarray):
        self.vertex_count = n
        pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
        rows = np.concatenate([np.arange(n), pairs[:, 0], pairs[:, 1]])
        cols = np.concatenate([np.arange(n), pairs[:, 1], pairs[:, 0]])
        self._keys = np.unique(rows * n + cols)
        self.indices = (self._keys % n).astype(np.int32)
        self.indptr = np.concatenate(
            [[0], np.cumsum(np.bincount(self._keys // n, minlength=n))]
        ).astype(np.int32)
        self.diagonal = self.slots(np.arange(n), np.arange(n))

    @property
    def block_count(self) -> int:
        return len(self._keys)

    def slots(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Block index of each (row, col) vertex pair; every pair must be in the pattern."""
        keys = np.asarray(rows, np.int64) * self.vertex_count + np.asarray(cols, np.int64)
        slots = np.searchsorted(self._keys, keys)
        if slots.size and (
            slots.max() >= len(self._keys) or not np.array_equal(self._keys[slots], keys)
        ):
            raise ValueError("vertex pair outside the matrix pattern")
        return slots

    def scatter_index(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Flat positions in the (blocks, 9) value array of each pair's nine entries."""
        return (self.slots(rows, cols)[..., None] * 9 + np.arange(9)).reshape(-1)

    def pair_scatter(self, pairs: np.ndarray) -> np.ndarray:
        """For each pair (p, q): positions of blocks pp, qq, pq, qp, shape (s * 36,)."""
        p, q = pairs[:, 0], pairs[:, 1]
        return self.scatter_index(np.stack([p, q, p, q], 1), np.stack([p, q, q, p], 1))

    def matrix(self, values: np.ndarray) -> scipy.sparse.bsr_matrix:
        """The BSR matrix with these (blocks * 9,) values."""
        n = self.vertex_count
        return scipy.sparse.bsr_matrix(
            (values.reshape(-1, 3, 3), self.indices, self.indptr), shape=(3 * n, 3 * n)
        )


class Scatter:
    """Precomputed scatters of element blocks into a pattern (built lazily per element set)."""

    def __init__(self, pattern: BlockPattern, edges: np.ndarray, hinges: np.ndarray):
        self.pattern = pattern
        self._edges, self._hinges = edges, hinges

    @functools.cached_property
    def edges(self) -> np.ndarray:
        return self.pattern.pair_scatter(self._edges)

    @functools.cached_property
    def bending_springs(self) -> np.ndarray:
        return self.pattern.pair_scatter(self._hinges[:, 2:])

    @functools.cached_property
    def hinges(self) -> np.ndarray:
        h = self._hinges
        rows = np.repeat(h[:, :, None], 4, axis=2)
        cols = np.repeat(h[:, None, :], 4, axis=1)
        return self.pattern.scatter_index(rows, cols)

    @functools.cached_property
    def diagonal(self) -> np.ndarray:
        return (self.pattern.diagonal[:, None] * 9 + np.arange(9)).reshape(-1)

    @functools.cached_property
    def values_buffer(self) -> np.ndarray:
        """The system matrix's block values, filled anew by every implicit step."""
        return np.zeros(self.pattern.block_count * 9)

    # block slots for the compiled kernels (kernels.py)
    @functools.cached_property
    def edge_slots(self) -> np.ndarray:
        """(e, 4) slots of the blocks pp, qq, pq, qp of every edge."""
        return _pair_slots(self.pattern, self._edges)

    @functools.cached_property
    def bending_spring_slots(self) -> np.ndarray:
        return _pair_slots(self.pattern, self._hinges[:, 2:])

    @functools.cached_property
    def hinge_slots(self) -> np.ndarray:
        """(h, 16) slot of the block of vertex pair (k, l) of every hinge at 4k + l."""
        h = self._hinges
        rows = np.repeat(h[:, :, None], 4, axis=2)
        cols = np.repeat(h[:, None, :], 4, axis=1)
        return np.ascontiguousarray(self.pattern.slots(rows, cols).reshape(-1, 16))


def _pair_slots(pattern: BlockPattern, pairs: np.ndarray) -> np.ndarray:
    p, q = pairs[:, 0], pairs[:, 1]
    return np.ascontiguousarray(
        pattern.slots(np.stack([p, q, p, q], 1), np.stack([p, q, q, p], 1)).reshape(-1, 4)
    )


def pair_block_values(block: np.ndarray) -> np.ndarray:
    """Values for pair_scatter from (s, 3, 3) blocks B: +B on pp and qq, -B on pq and qp."""
    b = block.reshape(-1, 1, 9)
    return np.concatenate([b, b, -b, -b], axis=1).reshape(-1)


@dataclasses.dataclass(frozen=True)
class ConstraintFilter:
    """The filter S of Baraff & Witkin (1998, sec. 5.3): per constrained vertex the projector
    onto its free directions (0 pinned, I - p p^T or I - p p^T - q q^T for 1 or 2 removed).

    index: (k,) constrained vertices, ascending, unique; projector: (k, 3, 3)
    """

    index: np.ndarray
    projector: np.ndarray

    @classmethod
    def none(cls) -> "ConstraintFilter":
        return cls(np.zeros(0, np.int64), np.zeros((0, 3, 3)))

    @classmethod
    def from_directions(cls, vertices: np.ndarray, directions: np.ndarray) -> "ConstraintFilter":
        """Remove each (vertex, direction) pair's direction; a vertex may appear several times.

        Directions need not be unit or orthogonal: each is taken relative to what earlier ones
        left free (Gram-Schmidt), and a direction already removed changes nothing.
        """
        vertices = np.asarray(vertices, np.int64)
        if vertices.size == 0:
            return cls.none()
        directions = np.asarray(directions, float).reshape(-1, 3)
        index, inverse = np.unique(vertices, return_inverse=True)
        projector = np.repeat(_I3[None], len(index), axis=0)
        order = np.argsort(inverse, kind="stable")
        sorted_inverse = inverse[order]
        starts = np.searchsorted(sorted_inverse, sorted_inverse)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order)) - starts
        for r in range(int(rank.max()) + 1):
            which = rank == r
            k = inverse[which]
            w = np.einsum("kij,kj->ki", projector[k], directions[which])
            length = np.linalg.norm(w, axis=1)
            keep = length > 1e-9
            w = w[keep] / length[keep, None]
            projector[k[keep]] -= w[:, :, None] * w[:, None, :]
        return cls(index, projector)

    @property
    def count(self) -> int:
        return len(self.index)

    def apply(self, v: np.ndarray) -> np.ndarray:
        """S v for a flat (3n,) or (n, 3) vector, as a new array of the same shape."""
        out = np.array(v, copy=True)
        if self.count:
            w = out.reshape(-1, 3)
            w[self.index] = np.einsum("kij,kj->ki", self.projector, w[self.index])
        return out

    def apply_in_place(self, v: np.ndarray) -> np.ndarray:
        if self.count:
            w = v.reshape(-1, 3)
            w[self.index] = np.einsum("kij,kj->ki", self.projector, w[self.index])
        return v

    def removed(self, v: np.ndarray) -> np.ndarray:
        """(I - S) v, shape as v."""
        return v - self.apply(v)


@dataclasses.dataclass(frozen=True)
class CgResult:
    """x: the solution; residual_norm: |S(b - A x)| / |S(b - A z)|; converged: below tolerance;
    indefinite: stopped at a direction of non-positive curvature (A not positive definite)."""

    x: np.ndarray
    iteration_count: int
    residual_norm: float
    converged: bool
    indefinite: bool = False


def modified_pcg(
    matrix,
    b: np.ndarray,
    *,
    constraints: ConstraintFilter,
    prescribed: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    inverse_blocks: np.ndarray | None = None,
    tolerance: float = 1e-6,
    max_iterations: int = 500,
) -> CgResult:
    """Solve A x = b on the free directions with x fixed to `prescribed` on the removed ones.

    The modified preconditioned CG of Baraff & Witkin (1998, sec. 5.3), preconditioned by
    inverse_blocks (n, 3, 3), the inverses of A's diagonal blocks (None: unpreconditioned),
    with the correction of Ascher & Boxerman (2003): the iteration starts from
    x = S x0 + (I - S) z and the residual is measured against S(b - A z), so that a prescribed
    velocity change z (a contact stopping a vertex) enters the right-hand side instead of
    spoiling the stopping test. Equivalent to PCG on the reduced system Q^T A Q y = Q^T (b - A z).
    matrix: anything with `@` (3n, 3n) symmetric positive definite on the free space;
    b, prescribed, x0: (3n,). Converged when |r| <= tolerance * |S(b - A z)|.
    """
    S = constraints
    z = np.zeros_like(b) if prescribed is None else S.removed(prescribed)
    has_z = prescribed is not None and np.any(z)
    x = z.copy() if x0 is None else S.apply(x0 - z) + z
    r = S.apply_in_place(b - matrix @ x)
    reference = np.linalg.norm(S.apply_in_place(b - matrix @ z) if has_z else S.apply(b))
    if reference == 0.0:
        return CgResult(z, 0, 0.0, True)
    threshold = tolerance * reference
    r_norm = np.linalg.norm(r)
    if inverse_blocks is None:
        inverse_blocks = np.broadcast_to(np.eye(3), (b.size // 3, 3, 3))

    def p_inv(r):
        return np.einsum("irs,is->ir", inverse_blocks, r.reshape(-1, 3)).reshape(-1)

    d = S.apply_in_place(p_inv(r))
    delta = r @ d
    iterations = 0
    indefinite = False
    while r_norm > threshold and iterations < max_iterations:
        q = S.apply_in_place(matrix @ d)
        curvature = d @ q
        if curvature <= 0.0:  # A is not positive definite on the free space: stop, report
            indefinite = True
            break
        alpha = delta / curvature
        x += alpha * d
        r -= alpha * q
        r_norm = np.linalg.norm(r)
        s = p_inv(r)
        delta_old, delta = delta, r @ s
        d = S.apply_in_place(s + (delta / delta_old) * d)
        iterations += 1
    return CgResult(x, iterations, float(r_norm / reference), bool(r_norm <= threshold), indefinite)
