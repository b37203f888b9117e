"""The constraint evaluator's worst margin, compiled (numba): the judge's hot path.

:func:`worst_margin` is ``Robot.check(q).worst_margin`` in one compiled call: the same
formulas (Eq. 5, 14, 15, 20-25, :func:`hretr_bench.geometry.leg_values_of_rotation` and
:func:`hretr_bench.constraints.leg_margins`) on the robot's flat arrays (``Robot.params``,
``Robot.twist_rotations``), under either leg-frame model. ``tests/test_margins.py`` holds
it equal to ``Robot.check`` to round-off. The full :class:`~hretr_bench.constraints.
ConstraintReport`, with every value and violation, stays ``Robot.check``'s: a judged
``Result`` builds it only when it is asked for.

Imported on first use by the judge, so that importing the model does not load numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.geometry import LEG_ANGLES_RAD
from hretr_bench.parameters import (
    COS_GAMMA0,
    COS_TAU,
    LEG_MAX,
    LEG_MIN,
    PAPER_FRAMES,
    R_BASE,
    R_MOVING,
    S_MAX,
    SIN_GAMMA0,
    SIN_TAU,
    THETA_MAX,
    U_MAX,
    D,
)

_COS_BETA = np.cos(LEG_ANGLES_RAD)
_SIN_BETA = np.sin(LEG_ANGLES_RAD)


@njit(cache=True, inline="always")
def normal_frame(n0, n1, n2):
    """A(n) = Ry(atan2(n_x, n_z)) Rx(-asin n_y) of a unit normal, from ratios of its
    components (geometry.normal_frames): rows (a00, a01, a02, a10, ..., a22)."""
    cx = math.sqrt(n0 * n0 + n2 * n2)
    if cx > 0.0:
        cy, sy = n2 / cx, n0 / cx
    else:  # atan2(0, 0) = 0
        cy, sy = 1.0, 0.0
    sx = -n1
    return cy, sy * sx, n0, 0.0, cx, n1, -sy, cy * sx, n2


@njit(cache=True)
def _module_worst(p, M):
    """Smallest margin of one module's leg limits, its moving leg frame being M (3, 3) in
    its base leg frame: Eq. (5), (14), (20-23), (24-25) as the NumPy evaluator computes them."""
    worst = math.inf
    d, r_b, r_m = p[D], p[R_BASE], p[R_MOVING]
    sg, cg = p[SIN_GAMMA0], p[COS_GAMMA0]
    for i in range(3):
        cb, sb = _COS_BETA[i], _SIN_BETA[i]
        a0 = M[0, 0] * cb + M[0, 1] * sb
        a1 = M[1, 0] * cb + M[1, 1] * sb
        a2 = M[2, 0] * cb + M[2, 1] * sb
        w0 = r_m * a0 - r_b * cb
        w1 = r_m * a1 - r_b * sb
        w2 = d + r_m * a2
        length = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        worst = min(worst, length - p[LEG_MIN], p[LEG_MAX] - length)
        w0, w1, w2 = w0 / length, w1 / length, w2 / length
        wx = -(cb * w0 + sb * w1)
        wy = sb * w0 - cb * w1
        phi_x = -math.asin(min(1.0, max(-1.0, wy)))
        phi_y = math.atan2(wx, w2)
        worst = min(worst, p[U_MAX] - abs(phi_x), p[U_MAX] - abs(phi_y))
        s0 = -sg * a0 + cg * M[0, 2]
        s1 = -sg * a1 + cg * M[1, 2]
        s2 = -sg * a2 + cg * M[2, 2]
        c = min(1.0, max(-1.0, s0 * w0 + s1 * w1 + s2 * w2))
        worst = min(worst, p[S_MAX] - math.acos(c))
    return worst


@njit(cache=True)
def worst_margin(q, twist_R, params):
    """``Robot.check(q).worst_margin``: the smallest margin of every limit [rad or m]."""
    tip, normal = np.empty(3), np.empty(3)
    return tip_normal_margin(q, twist_R, params, tip, normal)


@njit(cache=True, nogil=True)
def judge_many(Q, twist_R, params, tips, normals, worst):
    """For each row of Q (N, 2n): its tip, end normal (the point chain of
    ``Robot.forward_many``) and worst margin, into ``tips``, ``normals`` (N, 3) and ``worst``
    (N,). Releases the GIL: the judge runs chunks of rows on threads
    (:func:`hretr_bench.threads.run_chunks`), each row computed exactly as alone."""
    for i in range(Q.shape[0]):
        worst[i] = tip_normal_margin(Q[i], twist_R, params, tips[i], normals[i])


@njit(cache=True, inline="always")
def mul3(A, B, out):
    """out = A B of 3x3 matrices, each entry summed in index order (numba's ``@`` would call
    BLAS, whose rounding depends on the CPU); the FABRIK kernel's product too."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, inline="always")
def _mul_tn(A, B, out):
    """out = A^T B of 3x3 matrices, in index order as :func:`mul3`."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]


@njit(cache=True)
def tip_normal_margin(q, twist_R, params, tip, normal):
    """The worst margin of q (:func:`worst_margin`); its tip P_n and end normal, by the
    point chain P_k = P_{k-1} + d_k B_k e_z, are written to ``tip`` and ``normal``."""
    n = params.shape[0]
    tip[:] = 0.0
    R = np.eye(3)
    B = np.empty((3, 3))
    U = np.empty((3, 3))
    M = np.empty((3, 3))
    G, H = np.empty((3, 3)), np.empty((3, 3))
    worst = math.inf
    for k in range(n):
        p = params[k]
        ca, sa = math.cos(q[2 * k]), math.sin(q[2 * k])
        cb, sb = math.cos(q[2 * k + 1]), math.sin(q[2 * k + 1])
        # the U joint's Ry(phi_y) Rx(phi_x); the cone margin as the evaluator takes it
        U[0, 0], U[0, 1], U[0, 2] = ca, sa * sb, sa * cb
        U[1, 0], U[1, 1], U[1, 2] = 0.0, cb, -sb
        U[2, 0], U[2, 1], U[2, 2] = -sa, ca * sb, ca * cb
        worst = min(worst, p[THETA_MAX] - math.acos(min(1.0, max(-1.0, ca * cb))))
        # B = R twist_k (a turn about z), then R = B U: in place, without temporaries
        c, s = twist_R[k, 0, 0], twist_R[k, 1, 0]
        for i in range(3):
            r0, r1 = R[i, 0], R[i, 1]
            B[i, 0], B[i, 1], B[i, 2] = r0 * c + r1 * s, r1 * c - r0 * s, R[i, 2]
            tip[i] += p[D] * B[i, 2]
        mul3(B, U, R)
        if p[PAPER_FRAMES] == 0.0:
            worst = min(worst, _module_worst(p, U))
            continue
        # the paper's leg frames: Rz(-tau) A(n_base)^T A(n_moving) Rz(tau)
        a = normal_frame(B[0, 2], B[1, 2], B[2, 2])
        m = normal_frame(R[0, 2], R[1, 2], R[2, 2])
        A_b = np.array(a).reshape(3, 3)
        A_m = np.array(m).reshape(3, 3)
        c, s = p[COS_TAU], p[SIN_TAU]
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        _mul_tn(A_b, A_m, G)  # G = A_b^T A_m, then M = Rz^T G Rz
        mul3(G, Rz, H)
        _mul_tn(Rz, H, M)
        worst = min(worst, _module_worst(p, M))
    for i in range(3):
        normal[i] = R[i, 2]
    return worst


@njit(cache=True)
def _first_failing_bend(p, thetas, n_directions):
    """Index of the first bend of ``thetas`` at which any of ``n_directions`` bend
    directions breaks a leg limit (the margins of :func:`_module_worst`); -1 if none."""
    M = np.empty((3, 3))
    for t in range(thetas.shape[0]):
        st, ct = math.sin(thetas[t]), math.cos(thetas[t])
        for j in range(n_directions):
            psi = 2.0 * math.pi * j / n_directions
            lx, ly, lz = st * math.cos(psi), st * math.sin(psi), ct
            # the U joint's Ry(phi_y) Rx(phi_x) with Ry Rx e_z = l, as the NumPy scan
            a = math.atan2(lx, lz)
            b = -math.asin(min(1.0, max(-1.0, ly)))
            ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
            M[0, 0], M[0, 1], M[0, 2] = ca, sa * sb, sa * cb
            M[1, 0], M[1, 1], M[1, 2] = 0.0, cb, -sb
            M[2, 0], M[2, 1], M[2, 2] = -sa, ca * sb, ca * cb
            if _module_worst(p, M) < 0.0:
                return t
    return -1


def safe_bend(module) -> float:
    """:func:`hretr_bench.constraints.safe_bend_rad`, compiled: the same grid of bends and
    directions, scanned up to the first bend at which a direction fails."""
    from hretr_bench import constraints  # noqa: PLC0415 - the grid's constants
    from hretr_bench.parameters import module_row  # noqa: PLC0415

    step, backoff = constraints.SAFE_BEND_STEP_RAD, constraints.SAFE_BEND_BACKOFF_RAD
    theta = np.arange(0.0, module.theta_max_rad + backoff + step, step)
    first = _first_failing_bend(
        np.array(module_row(module, 0.0)), theta, constraints.SAFE_BEND_DIRECTIONS
    )
    if first < 0:
        return float(module.theta_max_rad)
    return float(max(0.0, theta[first] - step - backoff))
