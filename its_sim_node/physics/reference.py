"""The model as a first-order ODE, for integrators no one here wrote (the accuracy reference).

y = (x_free, v_free) over the vertices that are not fixed; dy/dt = (v, M^-1 f(x, v)), with the
Jacobian [[0, I], [M^-1 df/dx, M^-1 df/dv]] from the model's own blocks, as scipy.sparse, so
`scipy.integrate.solve_ivp(..., method="Radau", jac=ode.jacobian)` can solve it stiffly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse

from .evaluation import Evaluation
from .state import Control
from .model import Material, Model, Settings


class FirstOrderSystem:
    """dy/dt of one experiment with `fixed` vertices held where `positions` has them."""

    def __init__(
        self,
        model: Model,
        material: Material,
        settings: Settings,
        fixed: np.ndarray,
        positions: np.ndarray,
    ):
        self.model, self.material = model, material
        # the Jacobian is exact where the spring blocks are (no clamp); the forces never clamp
        self.settings = dataclasses.replace(settings, clamp_compression=False)
        n = model.vertex_count
        self.free = np.setdiff1d(np.arange(n), np.asarray(fixed, np.int64))
        self.positions = np.array(positions, float)
        self.masses = model.masses(settings.total_mass)
        self._dofs = (self.free[:, None] * 3 + np.arange(3)).ravel()
        self._inverse_mass = np.repeat(1.0 / self.masses[self.free], 3)
        self.size = 2 * len(self._dofs)

    def state(self, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """y of full (n, 3) positions and velocities."""
        return np.concatenate([positions[self.free].ravel(), velocities[self.free].ravel()])

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full (n, 3) positions and velocities of y."""
        m = len(self._dofs)
        x = self.positions.copy()
        v = np.zeros_like(x)
        x[self.free] = y[:m].reshape(-1, 3)
        v[self.free] = y[m:].reshape(-1, 3)
        return x, v

    def _evaluation(self, y, jacobian: bool):
        x, v = self.unpack(y)
        return Evaluation(
            self.model,
            self.material,
            self.settings,
            Control(),
            x,
            v,
            jacobian=jacobian,
            decompose=False,
        )

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        m = len(self._dofs)
        force = self._evaluation(y, jacobian=False).force.ravel()[self._dofs]
        return np.concatenate([y[m:], self._inverse_mass * force])

    def jacobian(self, t: float, y: np.ndarray) -> scipy.sparse.csc_matrix:
        m = len(self._dofs)
        evaluation = self._evaluation(y, jacobian=True)
        # A(h) = M - h df/dv - h^2 df/dx: A(1) - A(0) = -(df/dv + df/dx) and A(2) - A(0)
        # = -(2 df/dv + 4 df/dx), from which each part.
        pattern = self.model.pattern
        a0 = evaluation.system(0.0)[0].copy()
        a1 = evaluation.system(1.0)[0].copy()
        a2 = evaluation.system(2.0)[0].copy()
        dfdx = pattern.matrix(-(a2 - 2 * a1 + a0) / 2).tocsr()[self._dofs][:, self._dofs]
        dfdv = pattern.matrix(-(4 * a1 - a2 - 3 * a0) / 2).tocsr()[self._dofs][:, self._dofs]
        inverse_mass = scipy.sparse.diags(self._inverse_mass)
        identity = scipy.sparse.identity(m)
        return scipy.sparse.bmat(
            [[None, identity], [inverse_mass @ dfdx, inverse_mass @ dfdv]], format="csc"
        )
