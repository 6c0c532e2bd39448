"""Static equilibrium of a model, and the plate bending stiffness its triangulation implies.

What the accuracy benchmarks validate the physics with (docs/physics.md, "Calibration"):

- `equilibrium` finds x with f(x) + loads = 0 for the fixed vertices held in place, by Newton's
  method on the total potential energy with the model's own stiffness matrix K = -df/dx
  (Levenberg-damped where K is singular, a backtracking line search on the energy).
- `curvature_tensor` is the discrete bending energy of a flat mesh under a small uniform
  curvature: sum_e w_e theta_e^2 = k^T S k for the height field z = 1/2 (k_xx x^2 + k_yy y^2)
  + k_xy x y, so a plate of stiffness D needs k_b such that k_b k^T S k equals the plate's
  D/2 [k_xx^2 + k_yy^2 + 2 nu k_xx k_yy + 2 (1 - nu) k_xy^2] A. On equilateral meshes S / A =
  3 [[1, -1/3, 0], [-1/3, 1, 0], [0, 0, 8/3]]: k_b = D/6 with an implied nu = -1/3; on other
  triangulations S is anisotropic and the k_b differs (`beam_bending_coefficient`).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from .geometry import hinge_geometry
from ..errors import MeshError, SolverError
from .evaluation import Evaluation
from .integrator import mechanical_energy
from .state import Control
from .model import Material, Model, Settings


class EquilibriumError(SolverError):
    """Newton's method did not reach the requested residual."""


@dataclasses.dataclass(frozen=True)
class Equilibrium:
    """positions: (n, 3) [m]; residual: largest free force left [N]; iterations: Newton steps."""

    positions: np.ndarray
    residual: float
    iterations: int


def _static(material: Material) -> Material:
    return dataclasses.replace(material, membrane_damping=0.0, bending_damping=0.0)


def _evaluate(model, material, settings, x, *, jacobian: bool, control: Control | None = None):
    return Evaluation(
        model,
        material,
        settings,
        Control() if control is None else control,
        x,
        np.zeros_like(x),
        jacobian=jacobian,
        decompose=False,
    )


def stiffness_matrix(
    model: Model, material: Material, settings: Settings, x
) -> scipy.sparse.csr_matrix:
    """K = -df/dx at positions x (3n x 3n, the integrator's blocks: spring Jacobians clamped
    under compression if settings say so, Discrete Shells' Gauss-Newton part)."""
    return _stiffness(_evaluate(model, _static(material), settings, x, jacobian=True))


def _stiffness(evaluation) -> scipy.sparse.csr_matrix:
    values, _ = evaluation.system(1.0)  # A = M + K at h = 1 without damping
    values = values.copy()
    d = evaluation.model.pattern.diagonal * 9
    for k in (0, 4, 8):
        values[d + k] -= evaluation.masses
    return evaluation.model.pattern.matrix(values).tocsr()


def potential_energy(
    model: Model, material: Material, settings: Settings, x, loads, control: Control | None = None
) -> float:
    """Elastic energy plus the potential of gravity and of the constant loads (n, 3) [J];
    control: the held vertices (a triangle held at all three corners is rigid, terms.At)."""
    zero = np.zeros_like(x)
    control = Control() if control is None else control
    return mechanical_energy(model, material, settings, control, x, zero) - float(np.sum(loads * x))


def equilibrium(
    model: Model,
    material: Material,
    settings: Settings,
    fixed: np.ndarray,
    *,
    held: np.ndarray | None = None,
    loads: np.ndarray | None = None,
    start: np.ndarray | None = None,
    tolerance: float = 1e-9,
    max_iterations: int = 200,
    load_steps: int = 1,
) -> Equilibrium:
    """The static shape under gravity and `loads` (n, 3) [N] with the `fixed` vertices held
    where `start` (default: the rest shape) has them, and the directions `held` (n, 3) bool
    (a diaphragm, a symmetry plane) held too.

    Load stepping: gravity and the loads are applied in `load_steps` equal increments, each
    solved from the last one's shape. Converged when the largest free force is below tolerance
    times the largest applied force (loads and weights), or when a full Newton step moves no
    vertex by more than 1e-13 of the mesh's size (the residual is then rounding: stiff springs
    times the positions' last digits). Raises EquilibriumError naming the load step otherwise.
    """
    if load_steps < 1:
        raise ValueError(f"load_steps = {load_steps}; must be at least 1")
    n = model.vertex_count
    x = np.array(model.rest_positions if start is None else start, float)
    loads = np.zeros((n, 3)) if loads is None else np.asarray(loads, float)
    free = np.ones((n, 3), bool)
    free[np.asarray(fixed, np.int64)] = False
    if held is not None:
        free &= ~np.asarray(held, bool).reshape(n, 3)
    gravity = np.asarray(settings.gravity, float)
    held_vertices = np.flatnonzero(~free.any(axis=1))
    control = Control(constrained=held_vertices, masks=np.full(len(held_vertices), 7, np.uint8))
    iterations = 0
    for step in range(1, load_steps + 1):
        factor = step / load_steps
        scaled = dataclasses.replace(settings, gravity=tuple(factor * gravity))
        try:
            result = _newton(
                model,
                material,
                scaled,
                control,
                free.ravel(),
                factor * loads,
                x,
                tolerance,
                max_iterations,
            )
        except EquilibriumError as error:
            if load_steps == 1:
                raise
            raise EquilibriumError(
                f"load step {step} of {load_steps} (load factor {factor:.3g}): {error}"
            ) from None
        x, iterations = result.positions, iterations + result.iterations
    return Equilibrium(x, result.residual, iterations)


def _newton(
    model, material, settings, control, free, loads, x, tolerance, max_iterations
) -> Equilibrium:
    """Newton's method for one load level, from x (see equilibrium)."""
    material = _static(material)
    n = model.vertex_count
    weights = model.masses(settings.total_mass)[:, None] * np.asarray(settings.gravity)
    scale = max(float(np.abs(loads).max()), float(np.abs(weights).max()), 1e-300)
    size_floor = 1e-13 * float(np.ptp(x, axis=0).max())
    damping = 0.0
    for iteration in range(max_iterations + 1):
        evaluation = _evaluate(model, material, settings, x, jacobian=True, control=control)
        r = (evaluation.force + loads).ravel()[free]
        size = float(np.abs(r).max()) if r.size else 0.0
        if size <= tolerance * scale:
            return Equilibrium(x, size, iteration)
        if iteration == max_iterations:
            break
        k = _stiffness(evaluation)[free][:, free]
        energy = potential_energy(model, material, settings, x, loads, control)
        exact = _exact_product(model, material, settings, control, free, x)
        while True:
            step = _newton_step(k, exact, r) if damping == 0 else None
            if step is None:
                step = _solve(k, r, damping)
            dx = np.zeros(3 * n)
            dx[free] = step
            dx = dx.reshape(n, 3)
            if damping == 0 and float(np.abs(step).max()) <= size_floor:
                return Equilibrium(x, size, iteration)
            accepted = False
            for alpha in (1.0, 0.5, 0.25, 0.125, 1 / 16, 1 / 32):
                trial = x + alpha * dx
                trial_energy = potential_energy(model, material, settings, trial, loads, control)
                if trial_energy <= energy + 1e-4 * alpha * float(-r @ step) or (
                    abs(trial_energy - energy) <= 1e-15 * max(abs(energy), 1.0)
                ):
                    accepted = True
                    break
            if accepted:
                x = trial
                damping = damping / 10 if damping > 1e-12 else 0.0
                break
            damping = max(10 * damping, 1e-8)
            if damping > 1e8:
                raise EquilibriumError(f"no descent step at iteration {iteration}")
    raise EquilibriumError(
        f"residual {size:.3g} N after {max_iterations} Newton steps "
        f"(asked for {tolerance * scale:.3g} N)"
    )


def _exact_product(model, material, settings, control, free, x):
    """v -> K v on the free directions with the exact K = -df/dx at x, from central
    differences of the forces (what the assembled K leaves out included: Gauss-Newton parts,
    clamps, couplings a term omits)."""
    n = model.vertex_count
    size = float(np.ptp(x, axis=0).max())

    def product(v):
        largest = float(np.abs(v).max())
        if largest == 0:
            return np.zeros_like(v)
        epsilon = 1e-7 * size / largest
        dx = np.zeros(3 * n)
        dx[free] = epsilon * v
        dx = dx.reshape(n, 3)
        up = _evaluate(model, material, settings, x + dx, jacobian=False, control=control).force
        down = _evaluate(model, material, settings, x - dx, jacobian=False, control=control).force
        return -(up - down).ravel()[free] / (2.0 * epsilon)

    return product


def _newton_step(k, exact, r, max_iterations: int = 60, tolerance: float = 1e-9):
    """The Newton step K dx = r with the exact K (`exact`, a product), by conjugate gradients
    preconditioned with the assembled K (factorised): one product when the assembled K is
    exact, a few where a term's linearisation leaves couplings out. None where the assembled K
    is singular or the exact one not positive along the way (the caller damps instead)."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.sparse.linalg.MatrixRankWarning)
        try:
            factor = scipy.sparse.linalg.splu(k.tocsc())
        except RuntimeError:  # exactly singular
            return None
    step = np.zeros_like(r)
    residual = r.copy()
    z = factor.solve(residual)
    if not np.isfinite(z).all():
        return None
    direction, rz = z, float(residual @ z)
    size = float(np.linalg.norm(r))
    for _ in range(max_iterations):
        kd = exact(direction)
        curvature = float(direction @ kd)
        if not curvature > 0:
            return None
        alpha = rz / curvature
        step += alpha * direction
        residual -= alpha * kd
        if float(np.linalg.norm(residual)) <= tolerance * size:
            break
        z = factor.solve(residual)
        rz, previous = float(residual @ z), rz
        direction = z + (rz / previous) * direction
    return step


def _solve(k: scipy.sparse.csr_matrix, r: np.ndarray, damping: float) -> np.ndarray:
    """(K + lambda diag K) dx = r; lambda grows where K is singular."""
    if damping > 0:
        k = k + damping * scipy.sparse.diags(np.maximum(k.diagonal(), 1e-12 * abs(k).max()))
    while True:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.sparse.linalg.MatrixRankWarning)
            try:
                step = scipy.sparse.linalg.spsolve(k.tocsc(), r)
            except RuntimeError:  # exactly singular
                step = np.full_like(r, np.nan)
        if np.isfinite(step).all():
            return step
        damping = max(10 * damping, 1e-8)
        k = k + damping * scipy.sparse.diags(np.maximum(k.diagonal(), 1e-12 * abs(k).max()))


def curvature_tensor(model: Model) -> np.ndarray:
    """S (3 x 3): sum over hinges of w_e theta_e^2 = k^T S k for a small uniform curvature
    k = (k_xx, k_yy, k_xy) [1/m] of the flat rest mesh (which must lie in z = 0).

    theta_e is linear in k to first order, theta_e = G_e . k, found from three height fields;
    S = sum_e w_e G_e G_e^T. Multiply by k_b for the energy [J]."""
    x0 = np.array(model.rest_positions, float)
    if np.abs(x0[:, 2]).max() > 1e-12 * np.abs(x0).max():
        raise MeshError("curvature_tensor needs a flat mesh in the z = 0 plane")
    centre = x0.mean(axis=0)
    px, py = x0[:, 0] - centre[0], x0[:, 1] - centre[1]
    size = float(np.abs(np.stack([px, py])).max())
    epsilon = 1e-6 / size**2
    fields = (0.5 * px * px, 0.5 * py * py, px * py)
    g = np.empty((model.hinge_count, 3))
    for column, field in enumerate(fields):
        x = x0.copy()
        x[:, 2] = epsilon * field
        g[:, column] = (hinge_geometry(x, model.hinges).angle - model.hinge_rest_angle) / epsilon
    return np.einsum("h,hi,hj->ij", model.hinge_weight, g, g)


def plate_bending_stiffness(model: Model, rigidity: float) -> float:
    """The Discrete Shells k_b [N m] of a plate of bending stiffness D = `rigidity` [N m] on this
    mesh, flat or curved: the k_b whose energy under cylindrical bending, averaged over its
    direction, is the plate's D/2 kappa^2 per area, hinge by hinge.

    Each hinge is unfolded into a plane and bent by the three uniform curvatures of
    `curvature_tensor` in that plane: its dihedral angle is G . k to first order (from the
    angle's exact gradient). Cylindrical bending of curvature kappa along a direction at angle
    phi has k = kappa (cos^2, sin^2, cos sin) and the plate's energy D/2 kappa^2 whatever phi;
    the mean over phi of (G . k)^2 is kappa^2 (3 G_0^2 + 3 G_1^2 + 2 G_0 G_1 + G_2^2) / 8,
    which no frame changes. With A_e = (A_1 + A_2) / 3 a hinge's share of the area, k_b =
    4 D sum A_e / sum w_e (3 G_0^2 + 3 G_1^2 + 2 G_0 G_1 + G_2^2): D/6 on equilateral meshes
    (tested), as the tensor gives; boundary hinges are not compensated for."""
    if not model.hinge_count:
        raise MeshError("the mesh has no interior edges: nothing bends")
    x = np.array(model.rest_positions, float)
    i, j, a, b = model.hinges.T
    edge = x[j] - x[i]
    length = np.linalg.norm(edge, axis=1)
    along = edge / length[:, None]
    flat = np.zeros((model.hinge_count, 4, 3))
    flat[:, 1, 0] = length
    for slot, vertex, side in ((2, a, 1.0), (3, b, -1.0)):
        d = x[vertex] - x[i]
        s = np.einsum("ij,ij->i", d, along)
        flat[:, slot, 0] = s
        flat[:, slot, 1] = side * np.linalg.norm(d - s[:, None] * along, axis=1)
    index = np.arange(4 * model.hinge_count).reshape(-1, 4)
    normal = hinge_geometry(flat.reshape(-1, 3), index).gradient[:, :, 2]  # d theta / d z_k
    px, py = flat[:, :, 0] - 0.5 * length[:, None], flat[:, :, 1]
    g = np.stack(
        [
            np.sum(normal * 0.5 * px * px, axis=1),
            np.sum(normal * 0.5 * py * py, axis=1),
            np.sum(normal * px * py, axis=1),
        ],
        axis=1,
    )
    mean_square = 3 * g[:, 0] ** 2 + 3 * g[:, 1] ** 2 + 2 * g[:, 0] * g[:, 1] + g[:, 2] ** 2
    share = length**2 / model.hinge_weight  # (A_1 + A_2) / 3, as Model.build's weights say
    return 4.0 * rigidity * float(share.sum()) / float(np.sum(model.hinge_weight * mean_square))


def beam_bending_coefficient(tensor: np.ndarray, length: float) -> float:
    """EI / k_b [m] of a strip along x of this length: the energy per length of curvature k_xx
    with the other two curvatures free to relax (the anticlastic and twist modes a narrow
    strip takes), from the strip's curvature tensor: EI = 2 k_b (S_xx - S_xr S_rr^+ S_rx) / L.
    A strip one cell wide cannot represent k_yy; its column of S is zero and drops out."""
    s = np.asarray(tensor, float)
    rest = s[1:, 1:]
    coupling = s[0, 1:]
    schur = s[0, 0] - coupling @ np.linalg.pinv(rest, rcond=1e-10) @ coupling
    return 2.0 * float(schur) / length
