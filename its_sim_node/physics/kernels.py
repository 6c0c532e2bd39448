"""Compiled inner loops (numba) for the step, where numpy pays for temporaries and interpreter
overhead: the element forces and Jacobian terms, the system applied matrix-free (and, for the
static solver, the reference Jacobian and the tests, its assembled block values), the modified
PCG. Each kernel has a numpy twin in the tests (tests/oracles.py) that it is compared with.
"""

from __future__ import annotations

import numba
import numpy as np

from . import kernel_cache

kernel_cache.use(__file__)  # before the first kernel

_OPTIONS = dict(nopython=True, cache=True, nogil=True, fastmath=False)  # IEEE, deterministic


@numba.jit(**_OPTIONS)
def add_diagonal(values, diagonal_slots, masses):
    """values += m_i I on every vertex's diagonal block."""
    for i in range(diagonal_slots.shape[0]):
        base = diagonal_slots[i] * 9
        values[base] += masses[i]
        values[base + 4] += masses[i]
        values[base + 8] += masses[i]


@numba.jit(**_OPTIONS)
def symmetrize_blocks(values, slots):
    """The blocks at `slots` replaced by their symmetric parts, in place."""
    for i in range(slots.shape[0]):
        base = slots[i] * 9
        for r in range(3):
            for c in range(r + 1, 3):
                mean = 0.5 * (values[base + 3 * r + c] + values[base + 3 * c + r])
                values[base + 3 * r + c] = mean
                values[base + 3 * c + r] = mean


@numba.jit(**_OPTIONS)
def filter_in_place(v, index, projector):
    """v <- S v on the constrained vertices, in place."""
    for m in range(index.shape[0]):
        i = 3 * index[m]
        v0, v1, v2 = v[i], v[i + 1], v[i + 2]
        for r in range(3):
            v[i + r] = projector[m, r, 0] * v0 + projector[m, r, 1] * v1 + projector[m, r, 2] * v2


@numba.jit(**_OPTIONS)
def bdf2_prediction(x0, v0, x_before, v_before, masses, a2, big_h, out):
    """BDF2's step start in one pass over flat (3n,) vectors (integrator.BDF2): out[0] the
    history's shift a2 (x_before - x0), out[1] the prediction x_p = (x0 + shift) + H v0,
    out[2] the inertia a2 M (v_before - v0)."""
    shift, x_p, inertia = out[0], out[1], out[2]
    for j in range(x0.shape[0]):
        shift[j] = a2 * (x_before[j] - x0[j])
        x_p[j] = (x0[j] + shift[j]) + big_h * v0[j]
        inertia[j] = a2 * masses[j // 3] * (v_before[j] - v0[j])


@numba.jit(**_OPTIONS)
def bdf2_positions(x0, shift, v1, big_h, index, projector, out):
    """out = (x0 + shift) + H v1 - (I - S) shift over flat (3n,) vectors: BDF2's new positions,
    the directions the filter removes kept where they were."""
    for j in range(x0.shape[0]):
        out[j] = (x0[j] + shift[j]) + big_h * v1[j]
    for m in range(index.shape[0]):
        i = 3 * index[m]
        s0, s1, s2 = shift[i], shift[i + 1], shift[i + 2]
        for r in range(3):
            kept = projector[m, r, 0] * s0 + projector[m, r, 1] * s1 + projector[m, r, 2] * s2
            out[i + r] -= shift[i + r] - kept


@numba.jit(**_OPTIONS)
def _precondition(inverse_blocks, r, out):
    """out = P^-1 r for the block diagonal P^-1 (n, 3, 3)."""
    for i in range(inverse_blocks.shape[0]):
        j = 3 * i
        r0, r1, r2 = r[j], r[j + 1], r[j + 2]
        m = inverse_blocks[i]
        out[j] = m[0, 0] * r0 + m[0, 1] * r1 + m[0, 2] * r2
        out[j + 1] = m[1, 0] * r0 + m[1, 1] * r1 + m[1, 2] * r2
        out[j + 2] = m[2, 0] * r0 + m[2, 1] * r1 + m[2, 2] * r2


@numba.jit(**_OPTIONS)
def _pcg_start(elements, h, b, index, projector, z, x0, work):
    """CG's start: x = S x0 + (I - S) z, its residual r = S (b - A x), and the reference the
    residual is measured against, |S (b - A z)|."""
    x = x0 - z
    filter_in_place(x, index, projector)
    x += z
    element_product(elements, 1.0, h, h * h, x, work)
    r = b - work
    filter_in_place(r, index, projector)
    has_z = False
    for k in range(z.shape[0]):
        if z[k] != 0.0:
            has_z = True
            break
    if has_z:
        element_product(elements, 1.0, h, h * h, z, work)
        ref_vec = b - work
    else:
        ref_vec = b.copy()
    filter_in_place(ref_vec, index, projector)
    return x, r, np.sqrt(np.dot(ref_vec, ref_vec))


@numba.jit(**_OPTIONS)
def _pcg_update(x, r, d, q, work, inverse_blocks, alpha):
    """One pass of an iteration: x += alpha d, r -= alpha q, work = P^-1 r; returns
    (r . P^-1 r, |r|^2)."""
    delta_new = 0.0
    r_sq = 0.0
    for i in range(inverse_blocks.shape[0]):
        j = 3 * i
        x[j] += alpha * d[j]
        x[j + 1] += alpha * d[j + 1]
        x[j + 2] += alpha * d[j + 2]
        r0 = r[j] - alpha * q[j]
        r1 = r[j + 1] - alpha * q[j + 1]
        r2 = r[j + 2] - alpha * q[j + 2]
        r[j], r[j + 1], r[j + 2] = r0, r1, r2
        r_sq += r0 * r0 + r1 * r1 + r2 * r2
        m = inverse_blocks[i]
        w0 = m[0, 0] * r0 + m[0, 1] * r1 + m[0, 2] * r2
        w1 = m[1, 0] * r0 + m[1, 1] * r1 + m[1, 2] * r2
        w2 = m[2, 0] * r0 + m[2, 1] * r1 + m[2, 2] * r2
        work[j], work[j + 1], work[j + 2] = w0, w1, w2
        delta_new += r0 * w0 + r1 * w1 + r2 * w2
    return delta_new, r_sq


@numba.jit(**_OPTIONS)
def modified_pcg(
    elements,
    h,
    b,
    index,
    projector,
    z,
    x0,
    inverse_blocks,
    tolerance,
    max_iterations,
):
    """The modified PCG of Baraff & Witkin (1998, sec. 5.3) with the correction of Ascher &
    Boxerman (2003), on A = M - h df/dv - h^2 df/dx applied from the element terms, its vector
    operations fused into two passes per iteration besides the product (the numpy oracle in
    tests/oracles.py says it step by step).
    Returns (x, iterations, relative residual, converged, indefinite: stopped at a direction
    of non-positive curvature)."""
    n3 = b.shape[0]
    work = np.empty(n3)
    x, r, reference = _pcg_start(elements, h, b, index, projector, z, x0, work)
    if reference == 0.0:
        return z.copy(), 0, 0.0, True, False
    threshold = tolerance * reference
    r_norm = np.sqrt(np.dot(r, r))
    d = np.empty(n3)
    _precondition(inverse_blocks, r, d)
    filter_in_place(d, index, projector)
    delta = np.dot(r, d)
    q = np.empty(n3)
    iterations = 0
    indefinite = False
    while r_norm > threshold and iterations < max_iterations:
        element_product(elements, 1.0, h, h * h, d, q)
        filter_in_place(q, index, projector)
        curvature = np.dot(d, q)
        if curvature <= 0.0:
            indefinite = True
            break
        delta_new, r_sq = _pcg_update(x, r, d, q, work, inverse_blocks, delta / curvature)
        r_norm = np.sqrt(r_sq)
        beta = delta_new / delta
        delta = delta_new
        for k in range(n3):
            d[k] = work[k] + beta * d[k]
        filter_in_place(d, index, projector)
        iterations += 1
    return x, iterations, r_norm / reference, r_norm <= threshold, indefinite


# -- force evaluation: the springs and hinges of forces.py, fused with their vertex sums ------

_TINY = 1e-9  # as forces._TINY
_FLOAT_TINY = np.finfo(np.float64).tiny


@numba.jit(**_OPTIONS)
def spring_forces(x, v, pairs, rest, weight, k_scale, c_scale, clamp, jacobian, force, u, b):
    """forces.spring_terms with k = k_scale * weight and c = c_scale * weight per spring, its
    forces summed into force (n, 3) in spring order. With jacobian, the direction u (s, 3) and
    the coefficient b (s,) of every spring's block -k (b I + (1 - b) u u^T) (clamped at 0 under
    compression if clamp)."""
    for e in range(pairs.shape[0]):
        p, q = pairs[e, 0], pairs[e, 1]
        d0, d1, d2 = x[p, 0] - x[q, 0], x[p, 1] - x[q, 1], x[p, 2] - x[q, 2]
        rest_length = rest[e]
        length = max(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2), _TINY * rest_length)
        u0, u1, u2 = d0 / length, d1 / length, d2 / length
        rate = (v[p, 0] - v[q, 0]) * u0 + (v[p, 1] - v[q, 1]) * u1 + (v[p, 2] - v[q, 2]) * u2
        magnitude = -(k_scale * weight[e] * (length - rest_length) + c_scale * weight[e] * rate)
        f0, f1, f2 = magnitude * u0, magnitude * u1, magnitude * u2
        force[p, 0] += f0
        force[p, 1] += f1
        force[p, 2] += f2
        force[q, 0] -= f0
        force[q, 1] -= f1
        force[q, 2] -= f2
        if jacobian:
            u[e, 0], u[e, 1], u[e, 2] = u0, u1, u2
            coefficient = 1.0 - rest_length / length
            b[e] = max(coefficient, 0.0) if clamp else coefficient


@numba.jit(**_OPTIONS)
def add_spring_system(values, slots, u, b, weight, k_scale, c_scale, h):
    """For every spring: values += h D + h^2 K on pq and qp and minus that on pp and qq (the
    A = M - h df/dv - h^2 df/dx of the springs), with K = -k (b I + (1 - b) u u^T) and
    D = -c u u^T."""
    for e in range(slots.shape[0]):
        k = k_scale * weight[e]
        c = c_scale * weight[e]
        be = b[e]
        # the four blocks' offsets read once a spring, not after every write to values (which
        # the compiler cannot tell apart from slots): 2.4x faster at 101 x 101
        pp, qq = 9 * np.int64(slots[e, 0]), 9 * np.int64(slots[e, 1])
        pq, qp = 9 * np.int64(slots[e, 2]), 9 * np.int64(slots[e, 3])
        for r in range(3):
            for col in range(3):
                uu = u[e, r] * u[e, col]
                identity = 1.0 if r == col else 0.0
                stiffness = -k * (be * identity + (1.0 - be) * uu)
                combined = h * (-c * uu) + h * h * stiffness
                m = 3 * r + col
                values[pp + m] -= combined
                values[qq + m] -= combined
                values[pq + m] += combined
                values[qp + m] += combined


@numba.jit(**_OPTIONS)
def _dihedral(x, i, j, a, bb, g, with_gradient):
    """forces.hinge_geometry of one hinge: the signed dihedral angle over the edge x_j - x_i
    (returned) and, with_gradient, its gradient for x_i, x_j, x_a, x_b written into g (4, 3)."""
    e0, e1, e2 = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
    ai0, ai1, ai2 = x[a, 0] - x[i, 0], x[a, 1] - x[i, 1], x[a, 2] - x[i, 2]
    aj0, aj1, aj2 = x[a, 0] - x[j, 0], x[a, 1] - x[j, 1], x[a, 2] - x[j, 2]
    bi0, bi1, bi2 = x[bb, 0] - x[i, 0], x[bb, 1] - x[i, 1], x[bb, 2] - x[i, 2]
    bj0, bj1, bj2 = x[bb, 0] - x[j, 0], x[bb, 1] - x[j, 1], x[bb, 2] - x[j, 2]
    e_sq = e0 * e0 + e1 * e1 + e2 * e2
    scale_sq = ai0 * ai0 + ai1 * ai1 + ai2 * ai2 + bi0 * bi0 + bi1 * bi1 + bi2 * bi2 + e_sq
    e_length = np.sqrt(max(e_sq, max(_TINY * _TINY * scale_sq, _FLOAT_TINY)))
    # n1 = (x_a - x_i) x (x_a - x_j), n2 = (x_b - x_j) x (x_b - x_i)
    n10 = ai1 * aj2 - ai2 * aj1
    n11 = ai2 * aj0 - ai0 * aj2
    n12 = ai0 * aj1 - ai1 * aj0
    n20 = bj1 * bi2 - bj2 * bi1
    n21 = bj2 * bi0 - bj0 * bi2
    n22 = bj0 * bi1 - bj1 * bi0
    floor = max(_TINY**4 * scale_sq * scale_sq, _FLOAT_TINY)
    n1_sq = max(n10 * n10 + n11 * n11 + n12 * n12, floor)
    n2_sq = max(n20 * n20 + n21 * n21 + n22 * n22, floor)
    c0 = n11 * n22 - n12 * n21
    c1 = n12 * n20 - n10 * n22
    c2 = n10 * n21 - n11 * n20
    # atan2 needs no normalisation: |n1| |n2| |e| scales both of its arguments alike
    cos = (n10 * n20 + n11 * n21 + n12 * n22) * e_length
    sin = c0 * e0 + c1 * e1 + c2 * e2
    if with_gradient:
        inv_e = 1.0 / e_length
        r1, r2 = 1.0 / n1_sq, 1.0 / n2_sq
        m10, m11, m12 = n10 * r1, n11 * r1, n12 * r1
        m20, m21, m22 = n20 * r2, n21 * r2, n22 * r2
        ta = (aj0 * e0 + aj1 * e1 + aj2 * e2) * inv_e
        tb = (bj0 * e0 + bj1 * e1 + bj2 * e2) * inv_e
        g[2, 0], g[2, 1], g[2, 2] = -e_length * m10, -e_length * m11, -e_length * m12
        g[3, 0], g[3, 1], g[3, 2] = -e_length * m20, -e_length * m21, -e_length * m22
        g[0, 0] = -(ta * m10 + tb * m20)
        g[0, 1] = -(ta * m11 + tb * m21)
        g[0, 2] = -(ta * m12 + tb * m22)
        for col in range(3):
            g[1, col] = -(g[0, col] + g[2, col] + g[3, col])
    return np.arctan2(sin, cos)


@numba.jit(**_OPTIONS)
def _turn(angle, rest_angle):
    """angle - rest_angle wrapped to (-pi, pi]."""
    delta = angle - rest_angle
    if delta > np.pi:
        delta -= 2.0 * np.pi
    elif delta <= -np.pi:
        delta += 2.0 * np.pi
    return delta


@numba.jit(**_OPTIONS)
def hinge_forces(x, v, hinges, rest_angle, weight, k_b, c_b, jacobian, force, gradient, s_k, s_c):
    """forces.discrete_shell_terms, its forces summed into force (n, 3) in hinge order; with
    jacobian the gradient (h, 4, 3) and the coefficients s_k, s_c (h,) of the rank-one blocks."""
    g = np.empty((4, 3))
    for h in range(hinges.shape[0]):
        i, j, a, bb = hinges[h, 0], hinges[h, 1], hinges[h, 2], hinges[h, 3]
        delta = _turn(_dihedral(x, i, j, a, bb, g, True), rest_angle[h])
        rate = 0.0
        vertices = (i, j, a, bb)
        for k in range(4):
            vk = vertices[k]
            rate += g[k, 0] * v[vk, 0] + g[k, 1] * v[vk, 1] + g[k, 2] * v[vk, 2]
        stiffness = 2.0 * k_b * weight[h]
        damping = c_b * weight[h]
        magnitude = -(stiffness * delta + damping * rate)
        for k in range(4):
            vk = vertices[k]
            force[vk, 0] += magnitude * g[k, 0]
            force[vk, 1] += magnitude * g[k, 1]
            force[vk, 2] += magnitude * g[k, 2]
        if jacobian:
            for k in range(4):
                for col in range(3):
                    gradient[h, k, col] = g[k, col]
            s_k[h] = stiffness
            s_c[h] = damping


@numba.jit(**_OPTIONS)
def hinge_energy(x, hinges, rest_angle, weight, k_b):
    """forces.discrete_shell_energy: sum of k_b w (theta - theta0)^2 [J]."""
    g = np.empty((4, 3))
    energy = 0.0
    for h in range(hinges.shape[0]):
        i, j, a, bb = hinges[h, 0], hinges[h, 1], hinges[h, 2], hinges[h, 3]
        delta = _turn(_dihedral(x, i, j, a, bb, g, False), rest_angle[h])
        energy += k_b * weight[h] * delta * delta
    return energy


@numba.jit(**_OPTIONS)
def hinge_turns(x, hinges, rest_angle, with_gradient, gradient, u):
    """Per hinge: u = theta - theta0 (wrapped) and, with_gradient, the angle's gradient
    (h, 4, 3)."""
    g = np.empty((4, 3))
    for h in range(hinges.shape[0]):
        i, j, a, bb = hinges[h, 0], hinges[h, 1], hinges[h, 2], hinges[h, 3]
        u[h] = _turn(_dihedral(x, i, j, a, bb, g, with_gradient), rest_angle[h])
        if with_gradient:
            for k in range(4):
                for col in range(3):
                    gradient[h, k, col] = g[k, col]


@numba.jit(**_OPTIONS)
def hinge_moment_forces(v, hinges, gradient, moment, c, stiffness, jacobian, force, s_k, s_c):
    """Forces of an energy of the hinges' angles whose moments dE/dtheta (h,) are given
    (bending `shape_operator`, terms/shape_operator.py), with damping c (h,) on each angle's
    rate: f = -(moment + c dtheta/dt) grad theta, summed into force (n, 3) in hinge order; with
    jacobian the coefficients s_k = stiffness and s_c = c (h,) of the rank-one blocks."""
    for h in range(hinges.shape[0]):
        rate = 0.0
        for m in range(4):
            vm = hinges[h, m]
            rate += (
                gradient[h, m, 0] * v[vm, 0]
                + gradient[h, m, 1] * v[vm, 1]
                + gradient[h, m, 2] * v[vm, 2]
            )
        magnitude = -(moment[h] + c[h] * rate)
        for m in range(4):
            vm = hinges[h, m]
            force[vm, 0] += magnitude * gradient[h, m, 0]
            force[vm, 1] += magnitude * gradient[h, m, 1]
            force[vm, 2] += magnitude * gradient[h, m, 2]
        if jacobian:
            s_k[h] = stiffness[h]
            s_c[h] = c[h]


@numba.jit(**_OPTIONS)
def spring_energy(x, pairs, rest, weight, k_scale):
    """forces.spring_energy with k = k_scale * weight: sum of k/2 (l - L)^2 [J]."""
    energy = 0.0
    for e in range(pairs.shape[0]):
        p, q = pairs[e, 0], pairs[e, 1]
        d0, d1, d2 = x[p, 0] - x[q, 0], x[p, 1] - x[q, 1], x[p, 2] - x[q, 2]
        stretch = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - rest[e]
        energy += 0.5 * k_scale * weight[e] * stretch * stretch
    return energy


@numba.jit(**_OPTIONS)
def add_hinge_system(values, slots, gradient, s_k, s_c, h):
    """values += (h s_c + h^2 s_k) g g^T block by block (each product once: block (m, k) is
    block (k, m) transposed)."""
    for e in range(slots.shape[0]):
        coefficient = h * s_c[e] + h * h * s_k[e]
        for k in range(4):
            for m in range(k, 4):
                base = slots[e, 4 * k + m] * 9
                mirror = slots[e, 4 * m + k] * 9
                for p in range(3):
                    gk = coefficient * gradient[e, k, p]
                    for q in range(3):
                        value = gk * gradient[e, m, q]
                        values[base + 3 * p + q] += value
                        if m != k:
                            values[mirror + 3 * q + p] += value


# -- Discrete Shells' area energy (Grinspun et al. 2003): k_A (1 - A / A0)^2 A0 per triangle ------
# Its force is 2 k_A (A0 - A) / A0 grad A; the implicit system takes its Gauss-Newton part
# (2 k_A / A0) grad A grad A^T (exact at rest, positive semi-definite always), in the form of a
# hinge set whose fourth vertex has no gradient, so that the hinges' products and blocks serve.


@numba.jit(**_OPTIONS)
def _area_gradient(x, a, b, c, g):
    """The triangle's area and its gradient for a, b, c into g[0:3]; g[3] = 0."""
    u0, u1, u2 = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
    w0, w1, w2 = x[c, 0] - x[a, 0], x[c, 1] - x[a, 1], x[c, 2] - x[a, 2]
    n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
    twice = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    g[:] = 0.0
    if twice <= _FLOAT_TINY:
        return 0.0  # a collapsed triangle: no direction, no force
    n0, n1, n2 = n0 / twice, n1 / twice, n2 / twice
    vertices = (a, b, c)
    for k in range(3):
        p, q = vertices[(k + 1) % 3], vertices[(k + 2) % 3]
        e0, e1, e2 = x[q, 0] - x[p, 0], x[q, 1] - x[p, 1], x[q, 2] - x[p, 2]
        g[k, 0] = 0.5 * (n1 * e2 - n2 * e1)
        g[k, 1] = 0.5 * (n2 * e0 - n0 * e2)
        g[k, 2] = 0.5 * (n0 * e1 - n1 * e0)
    return 0.5 * twice


@numba.jit(**_OPTIONS)
def area_forces(x, v, triangles, rest_area, k_a, beta, jacobian, force, gradient, s_k, s_c):
    """The area energy's forces (above) summed into force (n, 3) in triangle order, with
    Rayleigh damping beta [s] on its Gauss-Newton stiffness; with jacobian the gradient
    (m, 4, 3) and the coefficients s_k = 2 k_A / A0, s_c = beta s_k (m,) as a hinge set."""
    g = np.empty((4, 3))
    for e in range(triangles.shape[0]):
        a, b, c = triangles[e, 0], triangles[e, 1], triangles[e, 2]
        area = _area_gradient(x, a, b, c, g)
        stiffness = 2.0 * k_a / rest_area[e]
        rate = 0.0
        vertices = (a, b, c)
        for k in range(3):
            vk = vertices[k]
            rate += g[k, 0] * v[vk, 0] + g[k, 1] * v[vk, 1] + g[k, 2] * v[vk, 2]
        magnitude = stiffness * (rest_area[e] - area) - beta * stiffness * rate
        for k in range(3):
            vk = vertices[k]
            for r in range(3):
                force[vk, r] += magnitude * g[k, r]
        if jacobian:
            for k in range(4):
                for r in range(3):
                    gradient[e, k, r] = g[k, r]
            s_k[e] = stiffness
            s_c[e] = beta * stiffness


@numba.jit(**_OPTIONS)
def area_energy(x, triangles, rest_area, k_a):
    """sum of k_A (A0 - A)^2 / A0 [J]."""
    g = np.empty((4, 3))
    energy = 0.0
    for e in range(triangles.shape[0]):
        a, b, c = triangles[e, 0], triangles[e, 1], triangles[e, 2]
        d = rest_area[e] - _area_gradient(x, a, b, c, g)
        energy += k_a * d * d / rest_area[e]
    return energy


# -- St. Venant-Kirchhoff triangles: the continuum membrane ------------------------------------
# A triangle's deformation gradient F = sum_k x_k g_k^T (3 x 2) from its rest shape gradients
# g_k (the gradients of its barycentric coordinates in its rest plane), Green strain
# E = (F^T F - I) / 2, second Piola-Kirchhoff stress S = 2 mu E + lam tr(E) I (plane stress,
# mu and lam times the thickness), energy a (mu E:E + lam tr(E)^2 / 2) with a the rest area.
# The force on vertex k is -a F S g_k; its Jacobian's blocks (k, l) are minus
#   a [lam (F g_k)(F g_l)^T + mu (g_k . g_l) F F^T + mu (F g_l)(F g_k)^T] + a (g_k^T S g_l) I,
# the material and the geometric stiffness. The geometric part is indefinite where S has a
# negative eigenvalue (compression); the implicit system takes it with S's positive part S+
# (exact in tension, positive semi-definite always, as the springs' compression clamp).
# Damping is stiffness-proportional (Rayleigh): -beta times the material stiffness times v.


@numba.jit(**_OPTIONS)
def _deformation(x, t, g, e):
    """F (3 x 2) of triangle e at positions x."""
    f = np.zeros((3, 2))
    for k in range(3):
        vk = t[e, k]
        for r in range(3):
            f[r, 0] += x[vk, r] * g[e, k, 0]
            f[r, 1] += x[vk, r] * g[e, k, 1]
    return f


@numba.jit(**_OPTIONS)
def _stress(f, mu, lam):
    """Green strain E and stress S (2 x 2 each) of a deformation gradient."""
    e = np.empty((2, 2))
    for a in range(2):
        for b in range(2):
            e[a, b] = 0.5 * (f[0, a] * f[0, b] + f[1, a] * f[1, b] + f[2, a] * f[2, b])
    e[0, 0] -= 0.5
    e[1, 1] -= 0.5
    trace = e[0, 0] + e[1, 1]
    s = np.empty((2, 2))
    for a in range(2):
        for b in range(2):
            s[a, b] = 2.0 * mu * e[a, b]
    s[0, 0] += lam * trace
    s[1, 1] += lam * trace
    return e, s


@numba.jit(**_OPTIONS)
def _positive_part(s, out):
    """out = the positive semi-definite part of the symmetric 2 x 2 s."""
    p, q, r = s[0, 0], s[0, 1], s[1, 1]
    mean = 0.5 * (p + r)
    radius = np.sqrt(0.25 * (p - r) * (p - r) + q * q)
    high, low = mean + radius, mean - radius
    if low >= 0.0:
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = p, q, q, r
    elif high <= 0.0:
        out[:] = 0.0
    else:  # high times the projector onto its eigenvector: (s - low I) / (high - low)
        c = high / (high - low)
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c * (p - low), c * q, c * q, c * (r - low)


@numba.jit(**_OPTIONS)
def _material_differential(f, df, mu, lam, out):
    """out (2 x 2) = the stress change for a change df of F: mu (F^T df + df^T F) + lam tr(F^T
    df) I."""
    trace = 0.0
    for r in range(3):
        trace += f[r, 0] * df[r, 0] + f[r, 1] * df[r, 1]
    for a in range(2):
        for b in range(2):
            out[a, b] = mu * (
                f[0, a] * df[0, b]
                + f[1, a] * df[1, b]
                + f[2, a] * df[2, b]
                + df[0, a] * f[0, b]
                + df[1, a] * f[1, b]
                + df[2, a] * f[2, b]
            )
    out[0, 0] += lam * trace
    out[1, 1] += lam * trace


@numba.jit(**_OPTIONS)
def stvk_forces(x, v, triangles, g, area, mu, lam, beta, jacobian, clamp, force, f_out, s_out):
    """The St. Venant-Kirchhoff forces (above) summed into force (n, 3) in triangle order, with
    Rayleigh damping beta [s]; with jacobian, F (m, 3, 2) and the stress of the geometric
    stiffness (m, 2, 2) of every triangle: S+ if clamp, else S itself (the exact Jacobian,
    indefinite under compression, as the springs' without their clamp)."""
    rate = np.empty((2, 2))
    fdot = np.zeros((3, 2))
    for e in range(triangles.shape[0]):
        f = _deformation(x, triangles, g, e)
        _, s = _stress(f, mu, lam)
        if beta > 0.0:
            fdot[:] = 0.0
            for k in range(3):
                vk = triangles[e, k]
                for r in range(3):
                    fdot[r, 0] += v[vk, r] * g[e, k, 0]
                    fdot[r, 1] += v[vk, r] * g[e, k, 1]
            _material_differential(f, fdot, mu, lam, rate)
            for a in range(2):
                for b in range(2):
                    s[a, b] += beta * rate[a, b]
        a_e = area[e]
        for k in range(3):
            vk = triangles[e, k]
            s0 = s[0, 0] * g[e, k, 0] + s[0, 1] * g[e, k, 1]
            s1 = s[1, 0] * g[e, k, 0] + s[1, 1] * g[e, k, 1]
            for r in range(3):
                force[vk, r] -= a_e * (f[r, 0] * s0 + f[r, 1] * s1)
        if jacobian:
            f_out[e] = f
            _, s_elastic = _stress(f, mu, lam)
            if clamp:
                _positive_part(s_elastic, s_out[e])
            else:
                s_out[e] = s_elastic


@numba.jit(**_OPTIONS)
def stvk_energy(x, triangles, g, area, mu, lam):
    """sum of a (mu E:E + lam tr(E)^2 / 2) [J]."""
    energy = 0.0
    for e in range(triangles.shape[0]):
        strain, _ = _stress(_deformation(x, triangles, g, e), mu, lam)
        trace = strain[0, 0] + strain[1, 1]
        frobenius = (
            strain[0, 0] * strain[0, 0]
            + 2.0 * strain[0, 1] * strain[0, 1]
            + strain[1, 1] * strain[1, 1]
        )
        energy += area[e] * (mu * frobenius + 0.5 * lam * trace * trace)
    return energy


@numba.jit(**_OPTIONS)
def _stvk_block(f, s_plus, g, e, k, m, mu, lam, material, geometric, out):
    """out (3 x 3) = material times the material stiffness block (k, m) plus geometric times
    the geometric one (with S+), without the area."""
    fk0 = f[0, 0] * g[e, k, 0] + f[0, 1] * g[e, k, 1]
    fk1 = f[1, 0] * g[e, k, 0] + f[1, 1] * g[e, k, 1]
    fk2 = f[2, 0] * g[e, k, 0] + f[2, 1] * g[e, k, 1]
    fl0 = f[0, 0] * g[e, m, 0] + f[0, 1] * g[e, m, 1]
    fl1 = f[1, 0] * g[e, m, 0] + f[1, 1] * g[e, m, 1]
    fl2 = f[2, 0] * g[e, m, 0] + f[2, 1] * g[e, m, 1]
    fk = (fk0, fk1, fk2)
    fl = (fl0, fl1, fl2)
    gg = g[e, k, 0] * g[e, m, 0] + g[e, k, 1] * g[e, m, 1]
    gsg = g[e, k, 0] * (s_plus[0, 0] * g[e, m, 0] + s_plus[0, 1] * g[e, m, 1]) + g[e, k, 1] * (
        s_plus[1, 0] * g[e, m, 0] + s_plus[1, 1] * g[e, m, 1]
    )
    for r in range(3):
        for c in range(3):
            ffT = f[r, 0] * f[c, 0] + f[r, 1] * f[c, 1]
            value = lam * fk[r] * fl[c] + mu * gg * ffT + mu * fl[r] * fk[c]
            out[r, c] = material * value + (geometric * gsg if r == c else 0.0)


@numba.jit(**_OPTIONS)
def _stvk_product(triangle_set, damping, stiffness, d, out):
    """out += (damping beta K_material + stiffness (K_material + K_geometric)) d, the triangles'
    part of -(damping df/dv + stiffness df/dx) d."""
    triangles, g, area, mu, lam, beta, f_all, s_all = triangle_set
    df = np.empty((3, 2))
    ds = np.empty((2, 2))
    material = damping * beta + stiffness
    for e in range(triangles.shape[0]):
        f = f_all[e]
        s_plus = s_all[e]
        df[:] = 0.0
        for k in range(3):
            vk = triangles[e, k]
            for r in range(3):
                df[r, 0] += d[3 * vk + r] * g[e, k, 0]
                df[r, 1] += d[3 * vk + r] * g[e, k, 1]
        _material_differential(f, df, mu, lam, ds)
        a_e = area[e]
        for k in range(3):
            vk = triangles[e, k]
            g0, g1 = g[e, k, 0], g[e, k, 1]
            m0 = ds[0, 0] * g0 + ds[0, 1] * g1
            m1 = ds[1, 0] * g0 + ds[1, 1] * g1
            p0 = s_plus[0, 0] * g0 + s_plus[0, 1] * g1
            p1 = s_plus[1, 0] * g0 + s_plus[1, 1] * g1
            for r in range(3):
                out[3 * vk + r] += a_e * (
                    material * (f[r, 0] * m0 + f[r, 1] * m1)
                    + stiffness * (df[r, 0] * p0 + df[r, 1] * p1)
                )


@numba.jit(**_OPTIONS)
def _stvk_diagonal(triangle_set, h, out):
    """out (n, 3, 3) += the triangles' part of A's diagonal blocks (full, both triangles)."""
    triangles, g, area, mu, lam, beta, f_all, s_all = triangle_set
    block = np.empty((3, 3))
    for e in range(triangles.shape[0]):
        for k in range(3):
            _stvk_block(f_all[e], s_all[e], g, e, k, k, mu, lam, h * beta + h * h, h * h, block)
            vk = triangles[e, k]
            for r in range(3):
                for c in range(3):
                    out[vk, r, c] += area[e] * block[r, c]


@numba.jit(**_OPTIONS)
def add_triangle_system(values, slots, triangle_set, h):
    """values += (h beta K_material + h^2 K) block by block for every triangle, slots (m, 9)
    the block of vertex pair (k, m) at 3 k + m."""
    triangles, g, area, mu, lam, beta, f_all, s_all = triangle_set
    block = np.empty((3, 3))
    for e in range(triangles.shape[0]):
        for k in range(3):
            for m in range(3):
                _stvk_block(f_all[e], s_all[e], g, e, k, m, mu, lam, h * beta + h * h, h * h, block)
                base = slots[e, 3 * k + m] * 9
                for r in range(3):
                    for c in range(3):
                        values[base + 3 * r + c] += area[e] * block[r, c]


# -- the implicit system without assembling it: A d from the elements --------------------------


@numba.jit(**_OPTIONS)
def _spring_product(pairs, u, b, weight, k_scale, c_scale, damping, stiffness, d, out):
    """out -= (damping D + stiffness K) d over one spring set, D = df/dv and K = df/dx: per
    spring, with Delta = d_p - d_q, damping c u (u . Delta) + stiffness k (b Delta + (1 - b)
    u (u . Delta)) to p and its negative to q (the blocks add_spring_system writes, applied)."""
    for e in range(pairs.shape[0]):
        p, q = pairs[e, 0], pairs[e, 1]
        k = k_scale * weight[e]
        c = c_scale * weight[e]
        d0, d1, d2 = d[3 * p] - d[3 * q], d[3 * p + 1] - d[3 * q + 1], d[3 * p + 2] - d[3 * q + 2]
        u0, u1, u2 = u[e, 0], u[e, 1], u[e, 2]
        along = u0 * d0 + u1 * d1 + u2 * d2
        be = b[e]
        s = damping * c * along + stiffness * k * (1.0 - be) * along
        t = stiffness * k * be
        c0, c1, c2 = s * u0 + t * d0, s * u1 + t * d1, s * u2 + t * d2
        out[3 * p] += c0
        out[3 * p + 1] += c1
        out[3 * p + 2] += c2
        out[3 * q] -= c0
        out[3 * q + 1] -= c1
        out[3 * q + 2] -= c2


@numba.jit(**_OPTIONS)
def element_product(elements, mass, damping, stiffness, d, out):
    """out = (mass M - damping df/dv - stiffness df/dx) d straight from the element terms, no
    matrix: (1, h, h^2) gives A d, (0, 0, -1) gives df/dx d. elements = (masses, spring set,
    spring set, hinge set, drag, triangle set) as Evaluation.elements()."""
    masses, springs_a, springs_b, hinge_set, drag, triangle_set = elements
    for i in range(masses.shape[0]):
        m = mass * masses[i]
        out[3 * i] = m * d[3 * i]
        out[3 * i + 1] = m * d[3 * i + 1]
        out[3 * i + 2] = m * d[3 * i + 2]
    pairs, u, b, weight, k_scale, c_scale = springs_a
    _spring_product(pairs, u, b, weight, k_scale, c_scale, damping, stiffness, d, out)
    pairs, u, b, weight, k_scale, c_scale = springs_b
    _spring_product(pairs, u, b, weight, k_scale, c_scale, damping, stiffness, d, out)
    hinges, gradient, s_k, s_c = hinge_set
    for e in range(hinges.shape[0]):
        rate = 0.0
        for k in range(4):
            v = hinges[e, k]
            rate += (
                gradient[e, k, 0] * d[3 * v]
                + gradient[e, k, 1] * d[3 * v + 1]
                + gradient[e, k, 2] * d[3 * v + 2]
            )
        rate *= damping * s_c[e] + stiffness * s_k[e]
        for k in range(4):
            v = hinges[e, k]
            out[3 * v] += rate * gradient[e, k, 0]
            out[3 * v + 1] += rate * gradient[e, k, 1]
            out[3 * v + 2] += rate * gradient[e, k, 2]
    vertex, drag_stiffness = drag
    if vertex >= 0:
        for r in range(3):
            out[3 * vertex + r] += stiffness * drag_stiffness * d[3 * vertex + r]
    _stvk_product(triangle_set, damping, stiffness, d, out)


@numba.jit(**_OPTIONS)
def _add_outer(out, v, a, w0, w1, w2):
    """The lower triangle of out[v] += a w w^T."""
    b0, b1, b2 = a * w0, a * w1, a * w2
    out[v, 0, 0] += b0 * w0
    out[v, 1, 0] += b1 * w0
    out[v, 1, 1] += b1 * w1
    out[v, 2, 0] += b2 * w0
    out[v, 2, 1] += b2 * w1
    out[v, 2, 2] += b2 * w2


@numba.jit(**_OPTIONS)
def _spring_blocks(pairs, u, b, weight, k_scale, c_scale, h, out):
    hh = h * h
    for e in range(pairs.shape[0]):
        k = k_scale * weight[e]
        along = h * c_scale * weight[e] + hh * k * (1.0 - b[e])
        across = hh * k * b[e]
        for v in (pairs[e, 0], pairs[e, 1]):
            _add_outer(out, v, along, u[e, 0], u[e, 1], u[e, 2])
            out[v, 0, 0] += across
            out[v, 1, 1] += across
            out[v, 2, 2] += across


@numba.jit(**_OPTIONS)
def element_blocks(elements, h, out):
    """out = the 3 x 3 diagonal blocks of A (n, 3, 3), for the block Jacobi preconditioner
    (summed on the lower triangle, then mirrored; the triangles' full blocks added after)."""
    masses, springs_a, springs_b, hinge_set, drag, triangle_set = elements
    out[:] = 0.0
    for i in range(masses.shape[0]):
        for r in range(3):
            out[i, r, r] = masses[i]
    hh = h * h
    pairs, u, b, weight, k_scale, c_scale = springs_a
    _spring_blocks(pairs, u, b, weight, k_scale, c_scale, h, out)
    pairs, u, b, weight, k_scale, c_scale = springs_b
    _spring_blocks(pairs, u, b, weight, k_scale, c_scale, h, out)
    hinges, gradient, s_k, s_c = hinge_set
    for e in range(hinges.shape[0]):
        coefficient = h * s_c[e] + hh * s_k[e]
        for k in range(4):
            g = gradient[e, k]
            _add_outer(out, hinges[e, k], coefficient, g[0], g[1], g[2])
    vertex, drag_stiffness = drag
    if vertex >= 0:
        for r in range(3):
            out[vertex, r, r] += hh * drag_stiffness
    for i in range(out.shape[0]):
        out[i, 0, 1] = out[i, 1, 0]
        out[i, 0, 2] = out[i, 2, 0]
        out[i, 1, 2] = out[i, 2, 1]
    _stvk_diagonal(triangle_set, h, out)


@numba.jit(**_OPTIONS)
def invert_blocks(blocks):
    """The inverses of symmetric 3 x 3 blocks (n, 3, 3) in place, by their Cholesky factors. A
    block that is not positive definite (an unclamped compressed spring can make one indefinite)
    is replaced by the inverse of its diagonal's positive part (the identity where that is
    empty), so that the preconditioner stays positive definite and CG's curvature test, not
    the preconditioner, reports an indefinite system."""
    for i in range(blocks.shape[0]):
        a = blocks[i]
        l00 = a[0, 0]
        ok = l00 > 0.0
        if ok:
            l00 = np.sqrt(l00)
            l10 = a[1, 0] / l00
            l20 = a[2, 0] / l00
            s11 = a[1, 1] - l10 * l10
            ok = s11 > 0.0
        if ok:
            l11 = np.sqrt(s11)
            l21 = (a[2, 1] - l20 * l10) / l11
            s22 = a[2, 2] - l20 * l20 - l21 * l21
            ok = s22 > 0.0
        if not ok:
            for r in range(3):
                value = a[r, r]
                for s in range(3):
                    a[r, s] = 0.0
                a[r, r] = 1.0 / value if value > 0.0 else 1.0
            continue
        l22 = np.sqrt(s22)
        # L^-1 (lower triangular), then A^-1 = L^-T L^-1
        m00 = 1.0 / l00
        m11 = 1.0 / l11
        m22 = 1.0 / l22
        m10 = -l10 * m00 * m11
        m21 = -l21 * m11 * m22
        m20 = -(l20 * m00 + l21 * m10) * m22
        a[0, 0] = m00 * m00 + m10 * m10 + m20 * m20
        a[1, 1] = m11 * m11 + m21 * m21
        a[2, 2] = m22 * m22
        a[0, 1] = a[1, 0] = m10 * m11 + m20 * m21
        a[0, 2] = a[2, 0] = m20 * m22
        a[1, 2] = a[2, 1] = m21 * m22


@numba.jit(**_OPTIONS)
def bounding_box(x):
    """(lower, upper) corners of the points x (n, 3), n >= 1 (numpy's axis-0 min and max take
    twenty times longer on an (n, 3) array)."""
    lower = x[0].copy()
    upper = x[0].copy()
    for i in range(1, x.shape[0]):
        for r in range(3):
            value = x[i, r]
            if value < lower[r]:
                lower[r] = value
            elif value > upper[r]:
                upper[r] = value
    return lower, upper
