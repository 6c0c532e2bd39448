"""The implicit system and its solve: block sparsity pattern, constraint filter, modified
preconditioned CG.

The matrix A = M - h df/dv - h^2 df/dx has one 3x3 block per vertex and per interacting
vertex pair. Its pattern (a BSR matrix) and the slots of every element's blocks in it are
built once per mesh. A step never assembles A: `solve` applies it from the element terms
(kernels.element_product) and preconditions CG with A's 3 x 3 diagonal blocks.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import scipy.sparse

from . import kernels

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

    def slots(self, rows: np.ndarray, cols: np.ndarray, *, lumped: bool = False) -> np.ndarray:
        """Block index of each (row, col) vertex pair; every pair must be in the pattern, or
        with `lumped` a pair outside it takes its row's diagonal block."""
        rows = np.asarray(rows, np.int64)
        keys = rows * self.vertex_count + np.asarray(cols, np.int64)
        slots = np.minimum(np.searchsorted(self._keys, keys), len(self._keys) - 1)
        inside = self._keys[slots] == keys
        if lumped:
            return np.where(inside, slots, self.diagonal[rows])
        if not inside.all():
            raise ValueError("vertex pair outside the matrix pattern")
        return slots

    def matrix(self, values: np.ndarray) -> scipy.sparse.bsr_matrix:
        """The BSR matrix with these (blocks * 9,) values."""
        n = self.vertex_count
        return scipy.sparse.bsr_matrix(
            (values.reshape(-1, 3, 3), self.indices, self.indptr), shape=(3 * n, 3 * n)
        )


class Scatter:
    """The block slots of every element in a pattern, for the assembling kernels (built lazily
    per element set). lumped: the pattern may leave out vertex pairs the elements couple; each
    such block goes to its row's diagonal block (BlockPattern.slots), which assembles the
    matrix those blocks are lumped in (Evaluation.smoothing_matrix)."""

    def __init__(
        self,
        pattern: BlockPattern,
        edges: np.ndarray,
        hinges: np.ndarray,
        triangles: np.ndarray,
        *,
        lumped: bool = False,
    ):
        self.pattern, self.lumped = pattern, lumped
        self._edges, self._hinges, self._triangles = edges, hinges, triangles

    @functools.cached_property
    def edge_slots(self) -> np.ndarray:
        """(e, 4) slots of the blocks pp, qq, pq, qp of every edge."""
        return _pair_slots(self.pattern, self._edges, self.lumped)

    @functools.cached_property
    def opposite_slots(self) -> np.ndarray:
        """(h, 4) the edge_slots of the pair of vertices opposite every hinge's edge."""
        return _pair_slots(self.pattern, self._hinges[:, 2:], self.lumped)

    @functools.cached_property
    def hinge_slots(self) -> np.ndarray:
        """(h, 16) slot of the block of vertex pair (k, l) of every hinge at 4k + l."""
        return _element_slots(self.pattern, self._hinges, self.lumped)

    @functools.cached_property
    def area_slots(self) -> np.ndarray:
        """(m, 16) the hinge_slots of every triangle taken as the hinge (a, b, c, a)."""
        t = np.asarray(self._triangles, np.int64)
        return _element_slots(self.pattern, np.concatenate([t, t[:, :1]], axis=1), self.lumped)

    @functools.cached_property
    def triangle_slots(self) -> np.ndarray:
        """(m, 9) slot of the block of vertex pair (k, l) of every triangle at 3k + l."""
        return _element_slots(self.pattern, self._triangles, self.lumped)


def _element_slots(pattern: BlockPattern, elements: np.ndarray, lumped: bool) -> np.ndarray:
    """(e, k * k) slot of the block of vertex pair (a, b) of every k-vertex element at k a + b,
    as int32: half the bytes the assembly reads (101 x 101: the hinges' pass 3.2 -> 2.4 ms)."""
    e = np.asarray(elements, np.int64)
    k = e.shape[1]
    rows = np.repeat(e[:, :, None], k, axis=2)
    cols = np.repeat(e[:, None, :], k, axis=1)
    return np.ascontiguousarray(
        pattern.slots(rows, cols, lumped=lumped).reshape(-1, k * k), np.int32
    )


def _pair_slots(pattern: BlockPattern, pairs: np.ndarray, lumped: bool) -> np.ndarray:
    p, q = pairs[:, 0], pairs[:, 1]
    rows, cols = np.stack([p, q, p, q], 1), np.stack([p, q, q, p], 1)
    return np.ascontiguousarray(pattern.slots(rows, cols, lumped=lumped).reshape(-1, 4), np.int32)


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


def solve(
    elements: tuple,
    h: float,
    b: np.ndarray,
    constraints: ConstraintFilter,
    prescribed: np.ndarray,
    guess: np.ndarray | None,
    *,
    tolerance: float,
    max_iterations: int,
    inverse_blocks: np.ndarray | None = None,
) -> CgResult:
    """A dv = b by the compiled modified PCG (kernels.modified_pcg), A = M - h df/dv - h^2 df/dx
    applied from `elements` (an Evaluation's elements()), block Jacobi preconditioned
    (`inverse_blocks`, made by `preconditioner` if not given), warm-started from `guess` (n, 3)
    or zero, with dv fixed to `prescribed` (3n,) on the directions the constraints remove."""
    if inverse_blocks is None:
        inverse_blocks = preconditioner(elements, h)
    x0 = np.zeros_like(b) if guess is None else np.ascontiguousarray(guess, float).reshape(-1)
    x, iterations, residual, converged, indefinite = kernels.modified_pcg(
        elements,
        h,
        b,
        constraints.index,
        np.ascontiguousarray(constraints.projector),
        np.ascontiguousarray(prescribed),
        x0,
        inverse_blocks,
        tolerance,
        max_iterations,
    )
    return CgResult(x, int(iterations), float(residual), bool(converged), bool(indefinite))


def closest_combination(vectors, products, target, dot) -> tuple[float, float] | None:
    """The coefficients (c1, c2) of the combination c1 u1 + c2 u2 of two vectors closest in A's
    energy norm to the solution y of A y = target (a Galerkin projection: u_k . A (y - c1 u1 -
    c2 u2) = 0 for both), from products = (A u1, A u2) and the sum `dot`; None where A does
    not measure the two as positive and independent (an indefinite step, or one vector a
    multiple of the other)."""
    (u1, u2), (a1, a2) = vectors, products
    g11, g12, g22 = dot(u1, a1), dot(u1, a2), dot(u2, a2)
    f1, f2 = dot(u1, target), dot(u2, target)
    determinant = g11 * g22 - g12 * g12
    if not (g11 > 0.0 and g22 > 0.0 and determinant > 1e-12 * g11 * g22):
        return None
    return (f1 * g22 - f2 * g12) / determinant, (g11 * f2 - g12 * f1) / determinant


def projected_start(history, product, target, prescribed, constraints, dot):
    """CG's start from two earlier velocity changes: the prescribed part z plus the combination
    of the two (filtered) closest to the solution in A's energy norm (closest_combination),
    and its residual target - S A (x - z); None where there is no such combination.
    product(v): S A v for v = S v; target: S (b - A z); dot: the sum CG uses."""
    u = [constraints.apply(np.asarray(v, float).reshape(-1)) for v in history]
    a_u = [product(v) for v in u]
    c = closest_combination(u, a_u, target, dot)
    if c is None:
        return None
    return c[0] * u[0] + c[1] * u[1] + prescribed, target - c[0] * a_u[0] - c[1] * a_u[1]


def filtered_product(elements: tuple, h: float, constraints: ConstraintFilter):
    """v -> S A v, A applied from the element terms (matrix-free)."""

    def product(v: np.ndarray) -> np.ndarray:
        out = np.empty_like(v)
        kernels.element_product(elements, 1.0, h, h * h, v, out)
        return constraints.apply(out)

    return product


def preconditioner(elements: tuple, h: float) -> np.ndarray:
    """CG's preconditioner: the inverses of A's 3 x 3 diagonal blocks (n, 3, 3), from the
    element terms.

    Blocks rather than the diagonal alone: a stiff spring couples a vertex's axes unless it
    lies along one of them, so once the benchmark sheet hangs and swings the blocks take
    fewer iterations than the diagonal (docs/physics.md)."""
    blocks = np.empty((elements[0].shape[0], 3, 3))
    kernels.element_blocks(elements, h, blocks)
    kernels.invert_blocks(blocks)
    return blocks
