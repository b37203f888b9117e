"""The FABRIK iteration of :mod:`solvers.fabrik`, compiled with numba.

The same algorithm, step for step, as the reference ``_Chain`` (Eq. 6-19 and the leg rules of
Eq. 14, 20-25), on flat float arrays so that numba can compile it: no Python objects in the
loop, no allocation per iteration. ``tests/test_fabrik_kernel.py`` checks that both give the
same joint angles (1e-12), iterations and statuses. Only ``refine=False`` (the default) is
compiled; the reference keeps the Brent refinement.

Status codes: 0 converged, 1 max_iterations, 2 stalled (the caller turns any of them into
``unreachable`` when the target is beyond the reach).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CONVERGED, MAX_ITERATIONS, STALLED = 0, 1, 2
SYMMETRY_BREAK_RAD = 1e-3
_BETA = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])


@njit(cache=True, fastmath=False)
def _ry_rx(phi_y, phi_x, out):
    cy, sy, cx, sx = math.cos(phi_y), math.sin(phi_y), math.cos(phi_x), math.sin(phi_x)
    # Ry(phi_y) @ Rx(phi_x)
    out[0, 0], out[0, 1], out[0, 2] = cy, sy * sx, sy * cx
    out[1, 0], out[1, 1], out[1, 2] = 0.0, cx, -sx
    out[2, 0], out[2, 1], out[2, 2] = -sy, cy * sx, cy * cx


@njit(cache=True)
def _matmul(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True)
def _yx_of_local(B, v):
    """(phi_y, phi_x) with Ry Rx e_z = B^T v."""
    lx = B[0, 0] * v[0] + B[1, 0] * v[1] + B[2, 0] * v[2]
    ly = B[0, 1] * v[0] + B[1, 1] * v[1] + B[2, 1] * v[2]
    lz = B[0, 2] * v[0] + B[1, 2] * v[1] + B[2, 2] * v[2]
    ly = min(1.0, max(-1.0, ly))
    return math.atan2(lx, lz), -math.asin(ly)


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _angle(a, b, tmp):
    _cross(a, b, tmp)
    return math.atan2(
        math.sqrt(tmp[0] * tmp[0] + tmp[1] * tmp[1] + tmp[2] * tmp[2]),
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
    )


@njit(cache=True)
def _bend_axis(fixed, candidate, h):
    _cross(fixed, candidate, h)
    n = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    if n > 1e-14:
        h /= n
        return
    if abs(fixed[0]) < 0.9:
        hx, hy, hz = 1.0, 0.0, 0.0
    else:
        hx, hy, hz = 0.0, 1.0, 0.0
    h[0] = fixed[1] * hz - fixed[2] * hy
    h[1] = fixed[2] * hx - fixed[0] * hz
    h[2] = fixed[0] * hy - fixed[1] * hx
    n = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    h /= n


@njit(cache=True)
def _rotate(fixed, h, theta, out):
    c, s = math.cos(theta), math.sin(theta)
    out[0] = c * fixed[0] + s * (h[1] * fixed[2] - h[2] * fixed[1])
    out[1] = c * fixed[1] + s * (h[2] * fixed[0] - h[0] * fixed[2])
    out[2] = c * fixed[2] + s * (h[0] * fixed[1] - h[1] * fixed[0])


@njit(cache=True)
def _align_z(R, z_new, out):
    """R turned by the smallest rotation taking its z axis onto z_new (geometry.align_z)."""
    z0, z1, z2 = R[0, 2], R[1, 2], R[2, 2]
    a0 = z1 * z_new[2] - z2 * z_new[1]
    a1 = z2 * z_new[0] - z0 * z_new[2]
    a2 = z0 * z_new[1] - z1 * z_new[0]
    s = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    c = z0 * z_new[0] + z1 * z_new[1] + z2 * z_new[2]
    if s < 1e-15:
        if c > 0:
            out[:, :] = R
        else:  # R @ rot_x(pi)
            for i in range(3):
                out[i, 0] = R[i, 0]
                out[i, 1] = -R[i, 1]
                out[i, 2] = -R[i, 2]
        return
    k0, k1, k2 = a0 / s, a1 / s, a2 / s
    t = 1.0 - c
    # M = I + s K + (1 - c) K^2 (Rodrigues), K the cross-product matrix of k
    m00, m01, m02 = 1.0 + t * (-k2 * k2 - k1 * k1), -s * k2 + t * (k0 * k1), s * k1 + t * (k0 * k2)
    m10, m11, m12 = s * k2 + t * (k0 * k1), 1.0 + t * (-k2 * k2 - k0 * k0), -s * k0 + t * (k1 * k2)
    m20, m21, m22 = -s * k1 + t * (k0 * k2), s * k0 + t * (k1 * k2), 1.0 + t * (-k1 * k1 - k0 * k0)
    for j in range(3):
        r0, r1, r2 = R[0, j], R[1, j], R[2, j]
        out[0, j] = m00 * r0 + m01 * r1 + m02 * r2
        out[1, j] = m10 * r0 + m11 * r1 + m12 * r2
        out[2, j] = m20 * r0 + m21 * r1 + m22 * r2


@njit(cache=True)
def _legs_margin(k, B, moving, params, rules, F, work):
    """Smallest margin of module k's enforced leg rules (constraints.module_leg_margins)."""
    d, r_b, r_m = params[k, 0], params[k, 1], params[k, 2]
    lmin, lmax, umax, smax, g0 = (
        params[k, 3],
        params[k, 4],
        params[k, 5],
        params[k, 6],
        params[k, 7],
    )
    phi_y, phi_x = _yx_of_local(B, moving)
    _ry_rx(phi_y, phi_x, work)
    _matmul(B, work, F)
    best = math.inf
    sg, cg = math.sin(g0), math.cos(g0)
    for i in range(3):
        cb, sb = math.cos(_BETA[i]), math.sin(_BETA[i])
        # b = r_b B u, a = d B e_z + r_m F u
        w0 = d * B[0, 2] + r_m * (F[0, 0] * cb + F[0, 1] * sb) - r_b * (B[0, 0] * cb + B[0, 1] * sb)
        w1 = d * B[1, 2] + r_m * (F[1, 0] * cb + F[1, 1] * sb) - r_b * (B[1, 0] * cb + B[1, 1] * sb)
        w2 = d * B[2, 2] + r_m * (F[2, 0] * cb + F[2, 1] * sb) - r_b * (B[2, 0] * cb + B[2, 1] * sb)
        length = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if rules[0]:
            best = min(best, length - lmin, lmax - length)
        w0, w1, w2 = w0 / length, w1 / length, w2 / length
        if rules[1]:
            # U-joint frame R_u = B Rz(beta + pi): columns -(B0 cb + B1 sb), (B0 sb - B1 cb), B2
            lx = -(
                (B[0, 0] * cb + B[0, 1] * sb) * w0
                + (B[1, 0] * cb + B[1, 1] * sb) * w1
                + (B[2, 0] * cb + B[2, 1] * sb) * w2
            )
            ly = (
                (B[0, 0] * sb - B[0, 1] * cb) * w0
                + (B[1, 0] * sb - B[1, 1] * cb) * w1
                + (B[2, 0] * sb - B[2, 1] * cb) * w2
            )
            lz = B[0, 2] * w0 + B[1, 2] * w1 + B[2, 2] * w2
            ly = min(1.0, max(-1.0, ly))
            u_phi_y, u_phi_x = math.atan2(lx, lz), -math.asin(ly)
            best = min(best, umax - abs(u_phi_x), umax - abs(u_phi_y))
        if rules[2]:
            s0 = -sg * cb * F[0, 0] - sg * sb * F[0, 1] + cg * F[0, 2]
            s1 = -sg * cb * F[1, 0] - sg * sb * F[1, 1] + cg * F[1, 2]
            s2 = -sg * cb * F[2, 0] - sg * sb * F[2, 1] + cg * F[2, 2]
            dot = min(1.0, max(-1.0, s0 * w0 + s1 * w1 + s2 * w2))
            best = min(best, smax - math.acos(dot))
    return best


@njit(cache=True)
def _margin_at(k, fixed, h, theta, align, B_legs, params, rules, S):
    """Module k's leg margin when the new link is ``fixed`` turned by theta about h."""
    Bk, F, work, new = S[2:5], S[5:8], S[8:11], S[11]
    _rotate(fixed, h, theta, new)
    if align:  # forward pass: base frame carried over, moving direction = fixed
        _align_z(B_legs, new, Bk)
        return _legs_margin(k, Bk, fixed, params, rules, F, work)
    return _legs_margin(k, B_legs, new, params, rules, F, work)


@njit(cache=True)
def _limit(
    k,
    fixed,
    candidate,
    out,
    theta_max,
    use_legs,
    B_legs,
    align,
    params,
    rules,
    delta,
    S,
):
    """The cone rule and the Delta-theta leg rule for module k (fabrik._Chain._limit).

    With ``align``, the module's base frame is ``B_legs`` turned onto the new direction and
    the moving direction is ``fixed`` (forward pass); otherwise the base frame is ``B_legs``
    and the moving direction is the new one (backward pass).
    """
    h, tmp = S[0], S[1]
    theta = _angle(fixed, candidate, tmp)
    _bend_axis(fixed, candidate, h)
    limited = min(theta, theta_max[k])
    if use_legs and _margin_at(k, fixed, h, limited, align, B_legs, params, rules, S) < 0.0:
        low = max(limited - delta, 0.0)
        while _margin_at(k, fixed, h, low, align, B_legs, params, rules, S) < 0.0 and low > 0.0:
            low = max(low - delta, 0.0)
        limited = low
    if limited == theta:
        out[:] = candidate
    else:
        _rotate(fixed, h, limited, out)


@njit(cache=True)
def fabrik_kernel(
    q0,
    twists,
    params,
    theta_max,
    target,
    normal,
    has_normal,
    tol,
    normal_tol,
    max_iter,
    constrained,
    legs_on,
    legs_forward,
    rules,
    delta,
    stall_iterations,
    reach,
    p1,
    q_out,
    history,
):
    """Run the iteration from q0; returns (iterations, status code, unreachable).

    ``params[k] = (d, r_base, r_moving, leg_min, leg_max, leg_u_max, spherical_max, gamma0)``.
    ``q_out`` (2n,) receives the joint angles, ``history`` (max_iter,) the tip errors.
    """
    n = twists.shape[0]
    d = params[:, 0]
    twist_R = np.zeros((n, 3, 3))
    for k in range(n):
        c, s = math.cos(twists[k]), math.sin(twists[k])
        twist_R[k, 0, 0], twist_R[k, 0, 1] = c, -s
        twist_R[k, 1, 0], twist_R[k, 1, 1] = s, c
        twist_R[k, 2, 2] = 1.0
    Bs = np.empty((n, 3, 3))
    P = np.zeros((n + 1, 3))
    old = np.empty((n + 1, 3))
    R = np.eye(3)
    tmpR = np.empty((3, 3))
    rot = np.empty((3, 3))
    S = np.empty((12, 3))  # scratch vectors and 3x3 blocks for _limit
    S3 = S.reshape(12, 3)
    u = np.empty(3)
    cand = np.empty(3)
    v = np.empty(3)
    fixed = np.empty(3)
    nxt = np.empty(3)
    end = np.empty(3)

    def start_chain(qs):
        Rl = np.eye(3)
        for k in range(n):
            _matmul(Rl, twist_R[k], tmpR)
            Bs[k] = tmpR
            _ry_rx(qs[2 * k], qs[2 * k + 1], rot)
            _matmul(tmpR, rot, Rl)
        P[0, :] = 0.0
        for k in range(n):
            for i in range(3):
                P[k + 1, i] = P[k, i] + d[k] * Bs[k, i, 2]

    start_chain(q0)
    dt0 = target[0] - p1[0]
    dt1 = target[1] - p1[1]
    dt2 = target[2] - p1[2]
    unreachable = math.sqrt(dt0 * dt0 + dt1 * dt1 + dt2 * dt2) > reach
    e0, e1, e2 = P[n, 0] - target[0], P[n, 1] - target[1], P[n, 2] - target[2]
    err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if err <= tol and not unreachable:
        q_out[:] = q0
        return 0, CONVERGED, unreachable
    # a straight chain aimed along its own axis: start slightly bent (fabrik._collinear)
    straight = True
    a0, a1, a2 = Bs[0, 0, 2], Bs[0, 1, 2], Bs[0, 2, 2]
    for k in range(n):
        c0 = Bs[k, 1, 2] * a2 - Bs[k, 2, 2] * a1
        c1 = Bs[k, 2, 2] * a0 - Bs[k, 0, 2] * a2
        c2 = Bs[k, 0, 2] * a1 - Bs[k, 1, 2] * a0
        if math.sqrt(c0 * c0 + c1 * c1 + c2 * c2) > 1e-12:
            straight = False
    if straight:
        c0 = dt1 * a2 - dt2 * a1
        c1 = dt2 * a0 - dt0 * a2
        c2 = dt0 * a1 - dt1 * a0
        if math.sqrt(c0 * c0 + c1 * c1 + c2 * c2) < 1e-12:
            start_chain(q0 + SYMMETRY_BREAK_RAD)

    best_err, since_best = err, 0
    status = MAX_ITERATIONS
    iterations = 0
    end[0], end[1], end[2] = 0.0, 0.0, 1.0
    for _ in range(max_iter):
        # ---- forward iteration, Eq. (8)-(10) with (16)-(17)
        old[:, :] = P
        P[n, :] = target
        have_nxt = has_normal
        if has_normal:
            nxt[:] = normal
        for j in range(n, 1, -1):
            for i in range(3):
                v[i] = P[j, i] - old[j - 1, i]
            nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            if nv > 1e-14:
                u[0], u[1], u[2] = v[0] / nv, v[1] / nv, v[2] / nv
            elif have_nxt:
                u[:] = nxt
            else:
                u[0], u[1], u[2] = Bs[j - 1, 0, 2], Bs[j - 1, 1, 2], Bs[j - 1, 2, 2]
            if have_nxt and constrained:
                fixed[:] = nxt
                cand[:] = u
                _limit(
                    j - 1,
                    fixed,
                    cand,
                    u,
                    theta_max,
                    legs_forward,
                    Bs[j - 1],
                    True,
                    params,
                    rules,
                    delta,
                    S3,
                )
            for i in range(3):
                P[j - 1, i] = P[j, i] - d[j - 1] * u[i]
            nxt[:] = u
            have_nxt = True
        P[0, :] = 0.0
        # ---- backward iteration, Eq. (11)-(13) with (18)-(19)
        P[1, 0], P[1, 1], P[1, 2] = 0.0, 0.0, d[0]
        R[:, :] = twist_R[0]
        for j in range(2, n + 1):
            k = j - 2
            Bs[k] = R
            fixed[0], fixed[1], fixed[2] = R[0, 2], R[1, 2], R[2, 2]
            for i in range(3):
                v[i] = P[j, i] - P[j - 1, i]
            nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            if nv > 1e-14:
                u[0], u[1], u[2] = v[0] / nv, v[1] / nv, v[2] / nv
            else:
                u[:] = fixed
            if constrained:
                cand[:] = u
                _limit(
                    k,
                    fixed,
                    cand,
                    u,
                    theta_max,
                    legs_on,
                    R,
                    False,
                    params,
                    rules,
                    delta,
                    S3,
                )
            for i in range(3):
                P[j, i] = P[j - 1, i] + d[j - 1] * u[i]
            phi_y, phi_x = _yx_of_local(R, u)
            q_out[2 * k], q_out[2 * k + 1] = phi_y, phi_x
            _ry_rx(phi_y, phi_x, rot)
            _matmul(R, rot, tmpR)
            _matmul(tmpR, twist_R[k + 1], R)
        Bs[n - 1] = R
        end[0], end[1], end[2] = R[0, 2], R[1, 2], R[2, 2]
        if has_normal:
            fixed[:] = end
            if constrained:
                _limit(
                    n - 1,
                    fixed,
                    normal,
                    end,
                    theta_max,
                    legs_on,
                    R,
                    False,
                    params,
                    rules,
                    delta,
                    S3,
                )
            else:
                end[:] = normal
        phi_y, phi_x = _yx_of_local(R, end)
        q_out[2 * n - 2], q_out[2 * n - 1] = phi_y, phi_x
        # ---- stop test (Fig. 8)
        e0, e1, e2 = P[n, 0] - target[0], P[n, 1] - target[1], P[n, 2] - target[2]
        err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        history[iterations] = err
        iterations += 1
        n_err = _angle(end, normal, v) if has_normal else 0.0
        if err <= tol and n_err <= normal_tol:
            status = CONVERGED
            break
        if err < best_err * (1.0 - 1e-12):
            best_err, since_best = err, 0
        else:
            since_best += 1
            if since_best >= stall_iterations:
                status = STALLED
                break
    return iterations, status, unreachable


@njit(cache=True)
def fabrik_batch(
    q0s,
    twists,
    params,
    theta_max,
    positions,
    normals,
    has_normal,
    tol,
    normal_tol,
    max_iter,
    constrained,
    legs_on,
    legs_forward,
    rules,
    delta,
    stall_iterations,
    reach,
    p1,
    chain,
    q_out,
    iterations,
    codes,
    unreachable,
):
    """:func:`fabrik_kernel` over N targets in order; with ``chain`` each target after the
    first starts from the previous answer (a path), otherwise from its row of ``q0s``."""
    history = np.empty(max_iter)
    q = np.empty(q0s.shape[1])
    for i in range(positions.shape[0]):
        start = q_out[i - 1] if chain and i > 0 else q0s[i]
        it, code, unr = fabrik_kernel(
            start,
            twists,
            params,
            theta_max,
            positions[i],
            normals[i],
            has_normal,
            tol,
            normal_tol,
            max_iter,
            constrained,
            legs_on,
            legs_forward,
            rules,
            delta,
            stall_iterations,
            reach,
            p1,
            q,
            history,
        )
        q_out[i] = q
        iterations[i] = it
        codes[i] = code
        unreachable[i] = unr
