"""Test oracles: numpy twins of the compiled kernels, written as the equations read, which the
product does not call. Each kernel is compared with its twin (tests/physics/test_system.py,
test_forces.py); the twins are what a reader checks against the papers.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from its_sim_node.physics.geometry import _dot, _norm, hinge_geometry
from its_sim_node.physics.solver import BlockPattern, CgResult, ConstraintFilter

_I3 = np.eye(3)
_TINY = 1e-9  # as geometry._TINY


@dataclasses.dataclass
class SpringTerms:
    """Spring p-q forces and Jacobian blocks, s springs.

    force: (s, 3) force on p [N]; q receives -force
    stiffness: (s, 3, 3) df_p/dx_p [N/m]; df_p/dx_q = -stiffness, likewise for q
    damping: (s, 3, 3) df_p/dv_p [N s/m]; same sign pattern
    """

    force: np.ndarray
    stiffness: np.ndarray | None = None
    damping: np.ndarray | None = None


def spring_terms(
    x, v, pairs, rest_length, stiffness, damping, *, jacobian: bool = True, clamp: bool = True
) -> SpringTerms:
    """Damped linear springs between vertex pairs.

    f_p = -(k (l - L) + c (v_p - v_q).u) u,  with d = x_p - x_q, l = |d|, u = d / l
    df_p/dx_p = -k (u u^T + b (I - u u^T)),  b = 1 - L / l
    df_p/dv_p = -c u u^T
    clamp: under compression (l < L) b < 0 makes the block indefinite; clamping b at 0 keeps the
    system matrix positive definite (Choi & Ko 2002) at the cost of an inexact Jacobian there.
    x, v: (n, 3) [m], [m/s]; pairs: (s, 2); rest_length: (s,) [m]; stiffness: scalar or (s,)
    [N/m]; damping: scalar or (s,) [N s/m].
    """
    p, q = pairs[:, 0], pairs[:, 1]
    d = x[p] - x[q]
    # A contact projection can put two vertices on one point; then u = 0 (no direction, no
    # force) instead of 0/0, and the neighbours' forces pull them apart.
    length = np.maximum(_norm(d), _TINY * rest_length)
    u = d / length[:, None]
    rate = _dot(v[p] - v[q], u)
    force = -(stiffness * (length - rest_length) + damping * rate)[:, None] * u
    if not jacobian:
        return SpringTerms(force)
    b = 1.0 - rest_length / length
    if clamp:
        b = np.maximum(b, 0.0)
    uu = u[:, :, None] * u[:, None, :]
    k = np.broadcast_to(stiffness, length.shape)[:, None, None]
    c = np.broadcast_to(damping, length.shape)[:, None, None]
    block_k = -k * (b[:, None, None] * _I3 + (1.0 - b)[:, None, None] * uu)
    return SpringTerms(force, block_k, -c * uu)


@dataclasses.dataclass
class HingeTerms:
    """Discrete Shells forces of h hinges and the coefficients of their rank-one Jacobians.

    force: (h, 4, 3) force on i, j, a, b [N]
    gradient: (h, 4, 3) d theta / d x [1/m]
    stiffness: (h,) s_k with df/dx ~= -s_k g g^T [N m]
    damping: (h,) s_c with df/dv = -s_c g g^T [N m s]
    """

    force: np.ndarray
    gradient: np.ndarray
    stiffness: np.ndarray | None = None
    damping: np.ndarray | None = None


def discrete_shell_terms(
    x, v, hinges, rest_angle, weight, stiffness, damping, *, jacobian: bool = True
) -> HingeTerms:
    """Discrete Shells bending E = k_b (theta - theta0)^2 w with w = |e0|/h_e0 (rest values).

    f = -(2 k_b w (theta - theta0) + c_b w dtheta/dt) grad theta
    df/dx ~= -2 k_b w grad theta grad theta^T  (Gauss-Newton: the curvature term
      2 k_b w (theta - theta0) Hess theta is dropped, which keeps the Hessian positive
      semi-definite and is exact at the rest angle)
    df/dv = -c_b w grad theta grad theta^T
    weight: (h,) |e0|/h_e0 [1]; stiffness k_b [N m]; damping c_b [N m s].
    """
    geometry = hinge_geometry(x, hinges)
    g = geometry.gradient
    rate = np.einsum("hkc,hkc->h", g, v[hinges])
    delta = np.angle(np.exp(1j * (geometry.angle - rest_angle)))  # wrapped to (-pi, pi]
    s_k = 2.0 * stiffness * weight
    s_c = damping * weight
    force = -(s_k * delta + s_c * rate)[:, None, None] * g
    if not jacobian:
        return HingeTerms(force, g)
    return HingeTerms(force, g, s_k, s_c)


def discrete_shell_energy(x, hinges, rest_angle, weight, stiffness) -> float:
    """Total Discrete Shells bending energy sum k_b (theta - theta0)^2 w [J]."""
    delta = np.angle(np.exp(1j * (hinge_geometry(x, hinges).angle - rest_angle)))
    return float(np.sum(stiffness * weight * delta * delta))


def spring_energy(x, pairs, rest_length, stiffness) -> float:
    """Total elastic energy sum k/2 (l - L)^2 of springs [J]."""
    length = _norm(x[pairs[:, 0]] - x[pairs[:, 1]])
    return float(np.sum(0.5 * stiffness * (length - rest_length) ** 2))


# -- assembling element blocks with numpy scatters (the kernels' add_*_system) ---------------


@dataclasses.dataclass
class TriangleTerms:
    """St. Venant-Kirchhoff triangles, m of them.

    force: (m, 3, 3) force on each of a triangle's vertices [N]
    stiffness: (m, 3, 3, 3, 3) the blocks d f_k / d x_l (k, l) of the implicit system's
        Jacobian: the material stiffness and the geometric one with the stress's positive part
    damping: (m, 3, 3, 3, 3) d f_k / d v_l, -beta times the material stiffness
    """

    force: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray


def _psd_part(s: np.ndarray) -> np.ndarray:
    w, q = np.linalg.eigh(s)
    return np.einsum("mij,mj,mkj->mik", q, np.maximum(w, 0.0), q)


def stvk_terms(x, v, triangles, gradients, area, mu, lam, beta) -> TriangleTerms:
    """Plane-stress St. Venant-Kirchhoff constant-strain triangles, as the equations read.

    F = sum_k x_k g_k^T, E = (F^T F - I) / 2, S = 2 mu E + lam tr(E) I, f_k = -a F S g_k; with
    Rayleigh damping S += beta (2 mu sym(F^T dF/dt) + lam tr(F^T dF/dt) I).
    """
    g = gradients
    xs, vs = x[triangles], v[triangles]  # (m, 3 vertices, 3)
    f = np.einsum("mkr,mka->mra", xs, g)
    fdot = np.einsum("mkr,mka->mra", vs, g)
    e = 0.5 * (np.einsum("mra,mrb->mab", f, f) - np.eye(2))
    s = 2 * mu * e + lam * np.trace(e, axis1=1, axis2=2)[:, None, None] * np.eye(2)
    rate = np.einsum("mra,mrb->mab", f, fdot)
    rate = 0.5 * (rate + rate.transpose(0, 2, 1))
    s_total = s + beta * (
        2 * mu * rate + lam * np.trace(rate, axis1=1, axis2=2)[:, None, None] * np.eye(2)
    )
    force = -area[:, None, None] * np.einsum("mra,mab,mkb->mkr", f, s_total, g)
    fg = np.einsum("mra,mka->mkr", f, g)  # F g_k
    gg = np.einsum("mka,mla->mkl", g, g)
    ff = np.einsum("mra,mca->mrc", f, f)
    material = (
        lam * np.einsum("mkr,mlc->mklrc", fg, fg)
        + mu * np.einsum("mkl,mrc->mklrc", gg, ff)
        + mu * np.einsum("mlr,mkc->mklrc", fg, fg)
    )
    gsg = np.einsum("mka,mab,mlb->mkl", g, _psd_part(s), g)
    geometric = gsg[:, :, :, None, None] * np.eye(3)
    a = area[:, None, None, None, None]
    return TriangleTerms(force, -a * (material + geometric), -beta * a * material)


def stvk_energy(x, triangles, gradients, area, mu, lam) -> float:
    """sum of a (mu E:E + lam tr(E)^2 / 2) [J]."""
    f = np.einsum("mkr,mka->mra", x[triangles], gradients)
    e = 0.5 * (np.einsum("mra,mrb->mab", f, f) - np.eye(2))
    trace = np.trace(e, axis1=1, axis2=2)
    return float(np.sum(area * (mu * np.einsum("mab,mab->m", e, e) + 0.5 * lam * trace**2)))


def area_terms(x, v, triangles, rest_area, k_a, beta):
    """Discrete Shells' area energy k_A (1 - A/A0)^2 A0 per triangle: (force (m, 3, 3) on each
    vertex, grad A (m, 3, 3), the Gauss-Newton coefficient 2 k_A / A0 (m,)). grad_k A = 1/2
    n x (x_{k+2} - x_{k+1}) with n the unit normal; f_k = 2 k_A (A0 - A)/A0 grad_k A, damped by
    -beta 2 k_A / A0 (grad A . v) grad_k A."""
    p = x[triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    twice = _norm(normal)
    unit = normal / twice[:, None]
    grad = 0.5 * np.cross(unit[:, None, :], np.roll(p, -2, axis=1) - np.roll(p, -1, axis=1))
    coefficient = 2.0 * k_a / rest_area
    rate = np.einsum("mkr,mkr->m", grad, v[triangles])
    magnitude = coefficient * (rest_area - 0.5 * twice) - beta * coefficient * rate
    return magnitude[:, None, None] * grad, grad, coefficient


def numeric_jacobian(f, x, eps: float = 1e-6) -> np.ndarray:
    """d f(x) / d x for f: (n, 3) -> (n, 3) by central differences, as a (3n, 3n) matrix."""
    columns = []
    for index in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[index] += eps
        xm[index] -= eps
        columns.append(((f(xp) - f(xm)) / (2 * eps)).reshape(-1))
    return np.array(columns).T


def scatter_index(pattern: BlockPattern, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Flat positions in the (blocks, 9) value array of each pair's nine entries."""
    return (pattern.slots(rows, cols)[..., None] * 9 + np.arange(9)).reshape(-1)


def pair_scatter(pattern: BlockPattern, pairs: np.ndarray) -> np.ndarray:
    """For each pair (p, q): positions of blocks pp, qq, pq, qp, shape (s * 36,)."""
    p, q = pairs[:, 0], pairs[:, 1]
    return scatter_index(pattern, np.stack([p, q, p, q], 1), np.stack([p, q, q, p], 1))


def hinge_scatter(pattern: BlockPattern, hinges: np.ndarray) -> np.ndarray:
    """For each hinge, the positions of its 16 blocks (k, l) at 4k + l."""
    rows = np.repeat(hinges[:, :, None], 4, axis=2)
    cols = np.repeat(hinges[:, None, :], 4, axis=1)
    return scatter_index(pattern, rows, cols)


def diagonal_scatter(pattern: BlockPattern) -> np.ndarray:
    return (pattern.diagonal[:, None] * 9 + np.arange(9)).reshape(-1)


def pair_block_values(block: np.ndarray) -> np.ndarray:
    """Values for pair_scatter from (s, 3, 3) blocks B: +B on pp and qq, -B on pq and qp."""
    b = block.reshape(-1, 1, 9)
    return np.concatenate([b, b, -b, -b], axis=1).reshape(-1)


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
    r = _filter_in_place(S, b - matrix @ x)
    reference = np.linalg.norm(_filter_in_place(S, b - matrix @ z) if has_z else S.apply(b))
    if reference == 0.0:
        return CgResult(z, 0, 0.0, True)
    threshold = tolerance * reference
    r_norm = np.linalg.norm(r)
    if inverse_blocks is None:
        inverse_blocks = np.broadcast_to(np.eye(3), (b.size // 3, 3, 3))

    def p_inv(r):
        return np.einsum("irs,is->ir", inverse_blocks, r.reshape(-1, 3)).reshape(-1)

    d = _filter_in_place(S, p_inv(r))
    delta = r @ d
    iterations = 0
    indefinite = False
    while r_norm > threshold and iterations < max_iterations:
        q = _filter_in_place(S, matrix @ d)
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
        d = _filter_in_place(S, s + (delta / delta_old) * d)
        iterations += 1
    return CgResult(x, iterations, float(r_norm / reference), bool(r_norm <= threshold), indefinite)


def dense_constrained_solve(A, b, S, z):
    """x with S(A x - b) = 0 and (I - S) x = (I - S) z, from a basis of the free space."""
    n = len(b)
    full = np.eye(n)
    for k, P in zip(S.index, S.projector):
        full[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = P
    w, U = np.linalg.eigh(full)
    Q = U[:, w > 0.5]
    zr = z - full @ z
    y = np.linalg.solve(Q.T @ A @ Q, Q.T @ (b - A @ zr))
    return Q @ y + zr


def _filter_in_place(S: ConstraintFilter, v: np.ndarray) -> np.ndarray:
    if S.count:
        w = v.reshape(-1, 3)
        w[S.index] = np.einsum("kij,kj->ki", S.projector, w[S.index])
    return v


def compress(
    values: np.ndarray,
    minimum: float,
    maximum: float,
    segment_count: int,
    *,
    window: int = 50,
    max_iterations: int = 500,
):
    """The thesis's histogram compression (4.3.1) written afresh from its pseudo-code, with
    the fixes the README names, as plainly as possible: each pass builds the histogram table
    (every value counted into its segment; values outside the range into the end segments),
    finds the first and the last segment holding more than twice the average, moves the
    boundaries (half a segment inward for an inner segment; to the mean of the values the end
    segment holds for an end one), and records the adjustment in a buffer of the last
    `window`. It stops when no boundary moves by more than a thousandth of a segment, when a
    move would collapse the range (the range before it is kept), or when the buffer is full and
    its mean adjustment is under 5 % of a segment on both sides (oscillation). Returns
    (minimum, maximum, passes, stopped by oscillation)."""
    values = np.asarray(values, float).reshape(-1)
    if values.size == 0:
        return (minimum, maximum, 0, False)
    buffer = []  # (lower, upper) adjustments of the last `window` passes
    for iteration in range(1, max_iterations + 1):
        segment_size = (maximum - minimum) / segment_count
        inner_bounds = [minimum + segment_size * k for k in range(1, segment_count)]
        segment_of = np.searchsorted(inner_bounds, values, side="right")  # bound <= v: above it
        counts = np.bincount(segment_of, minlength=segment_count)
        average = values.size / segment_count
        crowded = [k for k in range(segment_count) if counts[k] / average > 2.0]
        lower_counter = crowded[0] if crowded else segment_count
        upper_counter = crowded[-1] if crowded else -1
        if lower_counter == upper_counter:  # avoid compression to range size zero
            if upper_counter == segment_count - 1:
                lower_counter = upper_counter - 1  # fixed: `==` where `=` is meant
            else:
                upper_counter = lower_counter + 1  # fixed: the `else` of the inner `if`
        low, high = minimum, maximum
        if lower_counter == segment_count:
            pass  # no segment found
        elif lower_counter != 0:
            low = minimum + 0.5 * segment_size
        else:
            held = values[segment_of == 0]
            low = float(held.mean()) if held.size else minimum
        if upper_counter == -1:
            pass
        elif upper_counter != segment_count - 1:
            high = maximum - 0.5 * segment_size
        else:  # fixed: the pseudo-code sets the minimum boundary here
            held = values[segment_of == segment_count - 1]
            high = float(held.mean()) if held.size else maximum
        if high <= low:
            return (minimum, maximum, iteration, False)
        moved = max(abs(low - minimum), abs(high - maximum))
        if moved <= 1e-3 * segment_size:
            return (low, high, iteration, False)
        buffer = (buffer + [(low - minimum, high - maximum)])[-window:]
        minimum, maximum = low, high
        if len(buffer) == window:
            mean_low = sum(d for d, _ in buffer) / window
            mean_high = sum(d for _, d in buffer) / window
            tolerance = 0.05 * (maximum - minimum) / segment_count
            if abs(mean_low) < tolerance and abs(mean_high) < tolerance:
                return (minimum, maximum, iteration, True)
    return (minimum, maximum, max_iterations, False)


def plate_terms(x, v, hinges, rest_angle, s, diagonal, stiffness, damping) -> HingeTerms:
    """Shape-operator bending E = k u^T S u over the hinges' turns u = theta - theta0 (S dense
    (h, h), the term's rest-shape coupling relaxed over the mid-edge slopes).

    f = -(2 k (S u) + c dtheta/dt) grad theta
    df/dx ~= -2 k d_h grad theta grad theta^T for each hinge alone, d (h,) the unrelaxed
      coupling's diagonal (what is left out: terms/shape_operator.omitted_stiffness)
    df/dv = -c grad theta grad theta^T; c (h,) [N m s].
    """
    geometry = hinge_geometry(x, hinges)
    g = geometry.gradient
    u = np.angle(np.exp(1j * (geometry.angle - rest_angle)))
    rate = np.einsum("hkc,hkc->h", g, v[hinges])
    force = -(2.0 * stiffness * (s @ u) + damping * rate)[:, None, None] * g
    return HingeTerms(force, g, 2.0 * stiffness * np.asarray(diagonal), np.asarray(damping, float))


def plate_energy(x, hinges, rest_angle, s, stiffness) -> float:
    u = np.angle(np.exp(1j * (hinge_geometry(x, hinges).angle - rest_angle)))
    return float(stiffness * u @ s @ u)
