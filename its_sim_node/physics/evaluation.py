"""The forces of one experiment at one (x, v), and the terms of its implicit system.

An `Evaluation` runs the compiled element kernels once (kernels.py: every spring and hinge
evaluated and summed onto its vertices in one pass) and keeps what the implicit step needs:
the total force, and with the Jacobian each element's direction and coefficients, from which
A = M - h df/dv - h^2 df/dx is applied without ever being assembled (`elements`,
kernels.element_product). `matrix` assembles A as block values for those who need the matrix
itself: the multigrid preconditioner, the static solver, the reference ODE's Jacobian and the
tests.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from . import kernels
from .mesh import frozen
from .model import Material, Model, Settings
from .solver import Scatter
from .state import Control, ForceBreakdown


class _Elements:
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
def helpers(model: Model) -> tuple[Scatter, _Elements]:
    """The block slots and element arrays of a model, built on first use and kept with it."""
    return (
        Scatter(model.pattern, model.edges, model.hinges, model.triangles),
        _Elements(model),
    )


@functools.lru_cache(maxsize=8)
def _smoothing_scatter(model: Model) -> Scatter:
    """The block slots of a model's elements in its edge pattern, lumped (Scatter)."""
    return Scatter(model.edge_pattern, model.edges, model.hinges, model.triangles, lumped=True)


# An absent term, typed as a present one: its static arrays read-only (see _Elements)
_NO_SPRINGS = (
    frozen(np.zeros((0, 2), np.int64)),
    np.zeros((0, 3)),
    np.zeros(0),
    frozen(np.zeros(0)),
    0.0,
    0.0,
)
_NO_HINGES = (frozen(np.zeros((0, 4), np.int64)), np.zeros((0, 4, 3)), np.zeros(0), np.zeros(0))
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


@dataclasses.dataclass
class SpringSet:
    """One kind of spring in an evaluation: k = k_scale * weight, c = c_scale * weight, and
    with the Jacobian the direction u (s, 3) and the coefficient b (s,) of every spring's
    block -k (b I + (1 - b) u u^T). slots: the name of its blocks' slots in a Scatter."""

    pairs: np.ndarray
    weight: np.ndarray
    k_scale: float
    c_scale: float
    slots: str
    u: np.ndarray
    b: np.ndarray


class Evaluation:
    """Forces and Jacobian terms of one experiment at one (x, v).

    model, material, settings, control: what the experiment is stepped with; x, v: (n, 3)
    [m], [m/s]; jacobian: keep the terms of the implicit system (else forces only);
    decompose: keep the membrane / bending / total breakdown shown to users.

    force: (n, 3) total force [N]; masses: (n,) [kg]; breakdown: ForceBreakdown or None.
    A rejected step's retries reuse one evaluation (the state they start from is the same).
    """

    def __init__(
        self,
        model: Model,
        material: Material,
        settings: Settings,
        control: Control,
        x: np.ndarray,
        v: np.ndarray,
        *,
        jacobian: bool,
        decompose: bool = False,
    ):
        scatter, elements = helpers(model)
        self.model, self.scatter, self.jacobian = model, scatter, jacobian
        self.masses = model.masses(settings.total_mass)
        x = np.ascontiguousarray(x, float)
        v = np.ascontiguousarray(v, float)
        self.material, self.settings, self.control, self.x, self.v = (
            material,
            settings,
            control,
            x,
            v,
        )
        n = model.vertex_count
        clamp = settings.clamp_compression
        f_membrane = np.zeros((n, 3))
        self.springs = []
        self.triangle_terms = None
        self.area_terms = None  # Discrete Shells' area energy, as a hinge set
        if material.membrane_model == "stvk":
            count = model.triangle_count if jacobian else 0
            deformation, stress = np.empty((count, 3, 2)), np.empty((count, 2, 2))
            mu, lam = material.lame
            beta = material.membrane_damping
            triangles = elements.triangles
            kernels.stvk_forces(
                x,
                v,
                triangles,
                model.triangle_gradients,
                model.triangle_area,
                mu,
                lam,
                beta,
                jacobian,
                clamp,
                f_membrane,
                deformation,
                stress,
            )
            if jacobian:
                self.triangle_terms = (
                    triangles,
                    model.triangle_gradients,
                    model.triangle_area,
                    float(mu),
                    float(lam),
                    float(beta),
                    deformation,
                    stress,
                )
        else:
            k_scale, c_scale = material.membrane_stiffness, material.membrane_damping
            if material.membrane_model == "discrete_shells":
                k_scale, k_a = material.discrete_shells_membrane
                c_scale = material.membrane_damping * k_scale  # Rayleigh: beta k
                self.area_terms = self._area(x, v, elements, k_a, jacobian, f_membrane)
            self.springs.append(
                self._springs(
                    x,
                    v,
                    model.edges,
                    model.edge_rest_length,
                    elements.edge_weight,
                    k_scale,
                    c_scale,
                    "edge_slots",
                    jacobian,
                    clamp,
                    f_membrane,
                )
            )
        self.hinge_terms = None
        f_bending = None
        if material.has_bending and model.hinge_count:
            f_bending = np.zeros((n, 3))
            if material.bending_model == "spring":
                self.springs.append(
                    self._springs(
                        x,
                        v,
                        elements.opposite,
                        model.hinge_rest_length,
                        model.hinge_weight,
                        material.bending_stiffness,
                        material.bending_damping,
                        "bending_spring_slots",
                        jacobian,
                        clamp,
                        f_bending,
                    )
                )
            else:
                count = model.hinge_count
                shape = (count, 4, 3) if jacobian else (0, 4, 3)
                gradient, s_k, s_c = np.empty(shape), np.empty(shape[0]), np.empty(shape[0])
                kernels.hinge_forces(
                    x,
                    v,
                    elements.hinges,
                    model.hinge_rest_angle,
                    model.hinge_weight,
                    material.bending_stiffness,
                    material.bending_damping,
                    jacobian,
                    f_bending,
                    gradient,
                    s_k,
                    s_c,
                )
                if jacobian:
                    self.hinge_terms = (elements.hinges, gradient, s_k, s_c)
        total = f_membrane + self.masses[:, None] * np.asarray(settings.gravity)
        if f_bending is not None:
            total += f_bending
        self.drag_vertex, self.drag_stiffness = control.drag_vertex, control.drag_stiffness
        if self.drag_vertex >= 0:
            total[self.drag_vertex] -= self.drag_stiffness * (
                x[self.drag_vertex] - np.asarray(control.drag_target)
            )
        self.force = total
        self.breakdown = None
        if decompose:
            zero = np.zeros_like(total)
            self.breakdown = ForceBreakdown(
                f_membrane, zero if f_bending is None else f_bending, total
            )

    def _springs(self, x, v, pairs, rest, weight, k_scale, c_scale, slots, jacobian, clamp, force):
        count = len(pairs) if jacobian else 0
        u, b = np.empty((count, 3)), np.empty(count)
        kernels.spring_forces(
            x, v, pairs, rest, weight, k_scale, c_scale, clamp, jacobian, force, u, b
        )
        return SpringSet(pairs, weight, k_scale, c_scale, slots, u, b)

    def _area(self, x, v, elements, k_a, jacobian, force):
        count = self.model.triangle_count if jacobian else 0
        gradient, s_k, s_c = np.empty((count, 4, 3)), np.empty(count), np.empty(count)
        kernels.area_forces(
            x,
            v,
            elements.triangles,
            self.model.triangle_area,
            k_a,
            self.material.membrane_damping,
            jacobian,
            force,
            gradient,
            s_k,
            s_c,
        )
        return (elements.area_hinges, gradient, s_k, s_c) if jacobian else None

    def clamped(self) -> "Evaluation":
        """The same evaluation with the compression clamp on (a positive definite system)."""
        return Evaluation(
            self.model,
            self.material,
            dataclasses.replace(self.settings, clamp_compression=True),
            self.control,
            self.x,
            self.v,
            jacobian=True,
            decompose=self.breakdown is not None,
        )

    def elements(self) -> tuple:
        """The element terms the matrix-free kernels read: (masses, spring set, spring set,
        hinge set, drag, triangle set), as kernels.element_product takes them."""
        sets = [
            (t.pairs, t.u, t.b, t.weight, float(t.k_scale), float(t.c_scale)) for t in self.springs
        ]
        while len(sets) < 2:
            sets.append(_NO_SPRINGS)
        parts = [t for t in (self.hinge_terms, self.area_terms) if t is not None]
        if not parts:
            hinges = _NO_HINGES
        elif len(parts) == 1:
            hinges = parts[0]
        else:
            index, *terms = (np.concatenate(arrays) for arrays in zip(*parts))
            index.flags.writeable = False  # static data, typed as such (_Elements)
            hinges = (index, *terms)
        drag = (int(self.drag_vertex), float(self.drag_stiffness))
        triangles = _NO_TRIANGLES if self.triangle_terms is None else self.triangle_terms
        return (self.masses, sets[0], sets[1], hinges, drag, triangles)

    def rhs(self, h: float, elements: tuple) -> np.ndarray:
        """b = h (f0 + h df/dx v0) (3n,) without the matrix (Baraff & Witkin 1998, eq. 15)."""
        kv = np.empty(self.v.size)
        kernels.element_product(elements, 0.0, 0.0, -1.0, self.v.reshape(-1), kv)
        return (h * (self.force.reshape(-1) + h * kv)).reshape(-1)

    def system(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """The block values of A (see `matrix`) and b = h (f0 + h df/dx v0)."""
        return self.matrix(h), self.rhs(h, self.elements())

    def matrix(self, h: float) -> np.ndarray:
        """The block values of A = M - h df/dv - h^2 df/dx in the model's pattern (a fresh
        (blocks * 9,) array), assembled by the compiled kernels: for the multigrid
        preconditioner where the step smooths A itself, the static solver, the reference ODE's
        Jacobian and the tests (CG's steps apply A from the element terms)."""
        return self._assemble(self.scatter, h)

    def smoothing_matrix(self, h: float) -> np.ndarray:
        """The block values of A' in the model's edge pattern, the matrix the multigrid smooths:
        A's blocks of the mesh's edges, each other block (the couplings of the two vertices
        opposite an edge, which only bending makes) lumped into its row's diagonal block as its
        symmetric part. Assembled straight into the edge pattern, the lumped blocks added to the
        diagonal ones, which are then made symmetric (every other term of theirs is): A' is
        symmetric and gives every translation the energy A gives it."""
        values = self._assemble(_smoothing_scatter(self.model), h)
        kernels.symmetrize_blocks(values, self.model.edge_pattern.diagonal)
        return values

    def _assemble(self, s: Scatter, h: float) -> np.ndarray:
        values = np.zeros(s.pattern.block_count * 9)
        kernels.add_diagonal(values, s.pattern.diagonal, self.masses)
        for t in self.springs:
            slots = getattr(s, t.slots)
            kernels.add_spring_system(values, slots, t.u, t.b, t.weight, t.k_scale, t.c_scale, h)
        if self.hinge_terms is not None:
            _, gradient, s_k, s_c = self.hinge_terms
            kernels.add_hinge_system(values, s.hinge_slots, gradient, s_k, s_c, h)
        if self.area_terms is not None:
            _, gradient, s_k, s_c = self.area_terms
            kernels.add_hinge_system(values, s.area_slots, gradient, s_k, s_c, h)
        if self.triangle_terms is not None:
            kernels.add_triangle_system(values, s.triangle_slots, self.triangle_terms, h)
        if self.drag_vertex >= 0:
            d = s.pattern.diagonal[self.drag_vertex] * 9
            values[d + np.array([0, 4, 8])] += h * h * self.drag_stiffness
        return values
