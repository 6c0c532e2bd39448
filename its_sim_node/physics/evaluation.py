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

from . import kernels, terms
from .model import Material, Model, Settings
from .solver import Scatter
from .state import Control, ForceBreakdown
from .terms import forms
from .terms.forms import Elements


@functools.lru_cache(maxsize=8)
def helpers(model: Model) -> tuple[Scatter, Elements]:
    """The block slots and element arrays of a model, built on first use and kept with it."""
    return (
        Scatter(model.pattern, model.edges, model.hinges, model.triangles),
        forms.elements(model),
    )


@functools.lru_cache(maxsize=8)
def _smoothing_scatter(model: Model) -> Scatter:
    """The block slots of a model's elements in its edge pattern, lumped (Scatter)."""
    return Scatter(model.edge_pattern, model.edges, model.hinges, model.triangles, lumped=True)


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
        pinned = control.fully_pinned(n) if len(control.constrained) else None
        at = terms.At(model, elements, material, x, v, jacobian, settings.clamp_compression, pinned)
        f_membrane = np.zeros((n, 3))
        f_bending = None
        self.forms = []  # the terms' linearisations, in the order of their terms
        for term in terms.of(material, model):
            if term.PART == "bending":
                f_bending = target = np.zeros((n, 3))
            else:
                target = f_membrane
            self.forms += term.evaluate(at, target)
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

    def clamped(self) -> "Evaluation":
        """The same evaluation with the compression clamp on (a positive definite system)."""
        return self._again(dataclasses.replace(self.settings, clamp_compression=True))

    def with_jacobian(self) -> "Evaluation":
        """The same evaluation with the Jacobians' terms (self, if it has them)."""
        return self if self.jacobian else self._again(self.settings)

    def _again(self, settings: Settings) -> "Evaluation":
        return Evaluation(
            self.model,
            self.material,
            settings,
            self.control,
            self.x,
            self.v,
            jacobian=True,
            decompose=self.breakdown is not None,
        )

    def elements(self) -> tuple:
        """The element terms the matrix-free kernels read, as kernels.element_product takes
        them (forms.pack)."""
        drag = (int(self.drag_vertex), float(self.drag_stiffness))
        return forms.pack(self.masses, self.forms, drag)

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
        for form in forms.in_kernel_order(self.forms):
            form.assemble(values, s, h)
        if self.drag_vertex >= 0:
            d = s.pattern.diagonal[self.drag_vertex] * 9
            values[d + np.array([0, 4, 8])] += h * h * self.drag_stiffness
        return values
