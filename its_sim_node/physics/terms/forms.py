"""The shapes a term's Jacobian takes, which the compiled kernels apply without a matrix
(kernels.element_product), take the diagonal blocks of (kernels.element_blocks) and assemble
into a block pattern (`assemble`), lumped or not (solver.Scatter):

- `Pairs`: elements of two vertices p, q along a direction u, each block -k (b I + (1 - b)
  u u^T) - c u u^T (springs);
- `RankOne`: elements of four vertices with one gradient g (4, 3) each, each block -s g g^T
  (a Gauss-Newton energy of one scalar: a dihedral angle, a triangle's area);
- `Triangles`: constant-strain triangles of a St. Venant-Kirchhoff law, their deformation
  gradients and stresses.

A term returns its linearisation as forms; `pack` lays an evaluation's forms out as the one
tuple the compiled kernels take (two pair sets, one rank-one set, the drag, one triangle set),
so that every combination of terms runs the same compiled code.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from .. import kernels
from ..mesh import frozen
from ..model import Model

PAIR_SETS = 2  # pair sets the compiled kernels take (pack refuses more)


class Elements:
    """Per-model arrays the force kernels read, contiguous, built once and read-only as the
    model's own: a compiled kernel is compiled for each read-only/writable mix of its
    arguments, so static data is always read-only and a step's terms always writable."""

    def __init__(self, model: Model):
        self.edge_weight = frozen(np.ones(model.edge_count))
        self.opposite = frozen(np.ascontiguousarray(model.hinges[:, 2:]))
        self.hinges = frozen(np.ascontiguousarray(model.hinges))
        self.triangles = frozen(np.ascontiguousarray(model.triangles, np.int64))
        # each triangle as a hinge (a, b, c, a) whose last gradient is zero: the area energy
        self.area_hinges = frozen(np.concatenate([self.triangles, self.triangles[:, :1]], axis=1))


@functools.lru_cache(maxsize=8)
def elements(model: Model) -> Elements:
    """The element arrays of a model, built on first use and kept with it."""
    return Elements(model)


@dataclasses.dataclass
class Pairs:
    """k = k_scale * weight, c = c_scale * weight per element; u (s, 3), b (s,) of every
    element's block; slots: the name of its blocks' slots in a Scatter."""

    pairs: np.ndarray
    weight: np.ndarray
    k_scale: float
    c_scale: float
    slots: str
    u: np.ndarray
    b: np.ndarray

    def packed(self) -> tuple:
        return (self.pairs, self.u, self.b, self.weight, float(self.k_scale), float(self.c_scale))

    def assemble(self, values, scatter, h) -> None:
        slots = getattr(scatter, self.slots)
        kernels.add_spring_system(
            values, slots, self.u, self.b, self.weight, self.k_scale, self.c_scale, h
        )


@dataclasses.dataclass
class RankOne:
    """index (m, 4) vertices, gradient (m, 4, 3), s_k and s_c (m,) the df/dx and df/dv
    coefficients of every element's blocks -s g g^T."""

    index: np.ndarray
    gradient: np.ndarray
    s_k: np.ndarray
    s_c: np.ndarray
    slots: str

    def packed(self) -> tuple:
        return (self.index, self.gradient, self.s_k, self.s_c)

    def assemble(self, values, scatter, h) -> None:
        kernels.add_hinge_system(
            values, getattr(scatter, self.slots), self.gradient, self.s_k, self.s_c, h
        )


@dataclasses.dataclass
class Triangles:
    """triangles (m, 3), g (m, 3, 2) the rest barycentric gradients, area (m,), the Lame
    constants mu, lam [N/m], the Rayleigh time beta [s], deformation (m, 3, 2) and stress
    (m, 2, 2) at the evaluated positions."""

    triangles: np.ndarray
    g: np.ndarray
    area: np.ndarray
    mu: float
    lam: float
    beta: float
    deformation: np.ndarray
    stress: np.ndarray
    slots: str = "triangle_slots"

    def packed(self) -> tuple:
        return (
            self.triangles,
            self.g,
            self.area,
            float(self.mu),
            float(self.lam),
            float(self.beta),
            self.deformation,
            self.stress,
        )

    def assemble(self, values, scatter, h) -> None:
        kernels.add_triangle_system(values, getattr(scatter, self.slots), self.packed(), h)


@dataclasses.dataclass(frozen=True)
class SpringSet:
    """A set of springs between vertex pairs: rest lengths [m], per-spring weights, the
    constant k = k_scale * weight [N/m] and damping c = c_scale * weight [N s/m] of each, the
    name of its blocks' slots in a Scatter."""

    pairs: np.ndarray
    rest: np.ndarray
    weight: np.ndarray
    k_scale: float
    c_scale: float
    slots: str

    def evaluate(self, at, force) -> tuple:
        """Its forces added to force; its Pairs form with the Jacobian, else ()."""
        count = len(self.pairs) if at.jacobian else 0
        u, b = np.empty((count, 3)), np.empty(count)
        kernels.spring_forces(
            at.x,
            at.v,
            self.pairs,
            self.rest,
            self.weight,
            self.k_scale,
            self.c_scale,
            at.clamp,
            at.jacobian,
            force,
            u,
            b,
        )
        if not at.jacobian:
            return ()
        return (Pairs(self.pairs, self.weight, self.k_scale, self.c_scale, self.slots, u, b),)

    def energy(self, at) -> float:
        return kernels.spring_energy(at.x, self.pairs, self.rest, self.weight, self.k_scale)


# An absent form, typed as a present one: its static arrays read-only (see Elements)
_NO_PAIRS = (
    frozen(np.zeros((0, 2), np.int64)),
    np.zeros((0, 3)),
    np.zeros(0),
    frozen(np.zeros(0)),
    0.0,
    0.0,
)
_NO_RANK_ONE = (frozen(np.zeros((0, 4), np.int64)), np.zeros((0, 4, 3)), np.zeros(0), np.zeros(0))
_NO_TRIANGLES = (
    frozen(np.zeros((0, 3), np.int64)),
    frozen(np.zeros((0, 3, 2))),
    frozen(np.zeros(0)),
    0.0,
    0.0,
    0.0,
    np.zeros((0, 3, 2)),
    np.zeros((0, 2, 2)),
)


def in_kernel_order(forms) -> list:
    """The forms kind by kind as the compiled kernels apply them: pair sets, rank-one sets,
    triangle sets, each kind in the order given (an assembly in this order adds the blocks
    as the product applies them)."""
    kinds = (Pairs, RankOne, Triangles)
    return sorted(forms, key=lambda f: kinds.index(type(f)))


def hinge_rank_one(at, gradient, s_k, s_c) -> tuple:
    """The linearisation of a term of one scalar per hinge: its rank-one blocks (RankOne) in the
    hinges' slots, or () when at.jacobian is false."""
    if not at.jacobian:
        return ()
    return (RankOne(at.elements.hinges, gradient, s_k, s_c, "hinge_slots"),)


def pack(masses: np.ndarray, forms, drag: tuple[int, float]) -> tuple:
    """The compiled kernels' element tuple (masses, pair set, pair set, rank-one set, drag,
    triangle set) of these forms, in their order: absent sets empty, the rank-one forms
    concatenated into one set."""
    pairs = [f.packed() for f in forms if isinstance(f, Pairs)]
    rank_one = [f.packed() for f in forms if isinstance(f, RankOne)]
    triangles = [f.packed() for f in forms if isinstance(f, Triangles)]
    if len(pairs) > PAIR_SETS or len(triangles) > 1:
        raise ValueError(
            f"{len(pairs)} pair sets and {len(triangles)} triangle sets; the compiled kernels "
            f"take at most {PAIR_SETS} and 1"
        )
    pairs += [_NO_PAIRS] * (PAIR_SETS - len(pairs))
    if not rank_one:
        joined = _NO_RANK_ONE
    elif len(rank_one) == 1:
        joined = rank_one[0]
    else:
        index, *terms = (np.concatenate(arrays) for arrays in zip(*rank_one))
        index.flags.writeable = False  # static data, typed as such (Elements)
        joined = (index, *terms)
    return (masses, pairs[0], pairs[1], joined, drag, triangles[0] if triangles else _NO_TRIANGLES)
