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


@njit(cache=True, inline="always")
def _leg(p, M, i):
    """Leg i of one module whose moving leg frame is M (3, 3) in its base leg frame: its
    length [m], its U joint's (phi_x, phi_y) and its spherical joint's angle [rad], Eq. (5),
    (20-23) and (24-25) as the NumPy evaluator computes them
    (:func:`hretr_bench.geometry.leg_values_of_rotation`)."""
    d, r_b, r_m = p[D], p[R_BASE], p[R_MOVING]
    cb, sb = _COS_BETA[i], _SIN_BETA[i]
    a0 = M[0, 0] * cb + M[0, 1] * sb
    a1 = M[1, 0] * cb + M[1, 1] * sb
    a2 = M[2, 0] * cb + M[2, 1] * sb
    w0 = r_m * a0 - r_b * cb
    w1 = r_m * a1 - r_b * sb
    w2 = d + r_m * a2
    length = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    w0, w1, w2 = w0 / length, w1 / length, w2 / length
    wx = -(cb * w0 + sb * w1)
    wy = sb * w0 - cb * w1
    phi_x = -math.asin(min(1.0, max(-1.0, wy)))
    phi_y = math.atan2(wx, w2)
    sg, cg = p[SIN_GAMMA0], p[COS_GAMMA0]
    s0 = -sg * a0 + cg * M[0, 2]
    s1 = -sg * a1 + cg * M[1, 2]
    s2 = -sg * a2 + cg * M[2, 2]
    c = min(1.0, max(-1.0, s0 * w0 + s1 * w1 + s2 * w2))
    return length, phi_x, phi_y, math.acos(c)


@njit(cache=True)
def _module_worst(p, M):
    """Smallest margin of one module's leg limits [m or rad], its moving leg frame being M
    (3, 3) in its base leg frame (:func:`_leg`)."""
    worst = math.inf
    for i in range(3):
        length, phi_x, phi_y, spherical = _leg(p, M, i)
        worst = min(worst, length - p[LEG_MIN], p[LEG_MAX] - length)
        worst = min(worst, p[U_MAX] - abs(phi_x), p[U_MAX] - abs(phi_y))
        worst = min(worst, p[S_MAX] - spherical)
    return worst


@njit(cache=True)
def _module_normalised(p, M, k, n, out):
    """One module's leg margins over the half-widths of their ranges
    (:func:`hretr_bench.redundancy.normalised_margins`), written to ``out`` (13 n,) where
    that function puts module k's (0-based); returns their smallest."""
    worst = math.inf
    half = (p[LEG_MAX] - p[LEG_MIN]) / 2.0
    for i in range(3):
        length, phi_x, phi_y, spherical = _leg(p, M, i)
        stroke = min(length - p[LEG_MIN], p[LEG_MAX] - length) / half
        ux = (p[U_MAX] - abs(phi_x)) / p[U_MAX]
        uy = (p[U_MAX] - abs(phi_y)) / p[U_MAX]
        sph = (p[S_MAX] - spherical) / p[S_MAX]
        out[n + 3 * k + i] = stroke
        out[4 * n + 6 * k + 2 * i] = ux
        out[4 * n + 6 * k + 2 * i + 1] = uy
        out[10 * n + 3 * k + i] = sph
        worst = min(worst, stroke, ux, uy, sph)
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
    none, work = np.empty(0), chain_work(1)
    for i in range(Q.shape[0]):
        worst[i] = _chain(Q[i], twist_R, params, tips[i], normals[i], none, -1, work, False)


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
    return _chain(q, twist_R, params, tip, normal, np.empty(0), -1, chain_work(1), False)


@njit(cache=True)
def normalised_margins(q, twist_R, params, tip, normal, out):
    """Every limit's normalised margin of q into ``out`` (13 n,), in the order of
    :func:`hretr_bench.redundancy.normalised_margins` (the NumPy reference it is tested
    against); returns their smallest. The tip and end normal as :func:`tip_normal_margin`."""
    return _chain(q, twist_R, params, tip, normal, out, -1, chain_work(1), False)


@njit(cache=True)
def normalised_margins_from(q, twist_R, params, out, first, work, store):
    """:func:`normalised_margins` of a q that differs from the last one evaluated with
    ``store`` only in module ``first``'s joints (0-based). ``work`` is
    :func:`chain_work` (n) whose first n frames hold the frame below each module of that
    evaluation, from which the chain restarts; only the modules that move are evaluated
    again (under the ``"chain"`` leg frames module ``first`` alone, under the ``"paper"``
    ones every module from it up: their platforms' normals move). ``out`` must hold that
    evaluation's margins. With ``store`` the evaluation is of the whole q (``first`` is
    ignored), whose frames are written to ``work``. Returns the smallest margin; the tip is
    computed only with ``store``."""
    tip, normal = work[-1, 0], work[-1, 1]  # rows of the scratch, not needed after
    return _chain(q, twist_R, params, tip, normal, out, first, work, store)


@njit(cache=True, nogil=True)
def worst_normalised_many(Q, twist_R, params, worst):
    """The smallest normalised margin of each row of Q (N, 2n) into ``worst`` (N,)."""
    tip, normal = np.empty(3), np.empty(3)
    out = np.empty(13 * params.shape[0])
    work = chain_work(1)
    for i in range(Q.shape[0]):
        worst[i] = _chain(Q[i], twist_R, params, tip, normal, out, -1, work, False)


_SCRATCH = 10  # 3x3 matrices of scratch after the frames (the last two rows: a tip, a normal)


@njit(cache=True)
def chain_work(frames):
    """The scratch :func:`_chain` works in: ``frames`` frames, then its own matrices."""
    return np.empty((frames + _SCRATCH, 3, 3))


@njit(cache=True, inline="always")
def _fill(A, t):
    """A (3, 3) from the row-major 9-tuple t."""
    A[0, 0], A[0, 1], A[0, 2] = t[0], t[1], t[2]
    A[1, 0], A[1, 1], A[1, 2] = t[3], t[4], t[5]
    A[2, 0], A[2, 1], A[2, 2] = t[6], t[7], t[8]


@njit(cache=True)
def _chain(q, twist_R, params, tip, normal, out, first, work, store):
    """The chain's frames, tip, end normal and each module's legs in the robot's leg-frame
    model: the worst margin [m or rad], or where ``out`` has room for them the normalised
    margins (written to it) and their smallest. The whole chain where ``first`` < 0; else,
    with ``store``, the whole chain writing the frame below each module to ``work``, or
    without, from module ``first`` up, the chain restarting from ``work[first]``
    (:func:`normalised_margins_from`). ``work``: :func:`chain_work`, no allocation here."""
    n = params.shape[0]
    normalised = out.shape[0] > 0
    base = work.shape[0] - _SCRATCH
    R, B, U, M = work[base], work[base + 1], work[base + 2], work[base + 3]
    G, H, A_b = work[base + 4], work[base + 5], work[base + 6]
    A_m, Rz = work[base + 7], work[base + 8]
    if first < 0 or store:
        first, last = 0, n
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
    else:
        last = n if params[0, PAPER_FRAMES] != 0.0 else first + 1
        R[:, :] = work[first]
    whole = first == 0 and last == n
    tip[:] = 0.0
    worst = math.inf
    for k in range(first, last):
        p = params[k]
        if store:
            work[k] = R
        ca, sa = math.cos(q[2 * k]), math.sin(q[2 * k])
        cb, sb = math.cos(q[2 * k + 1]), math.sin(q[2 * k + 1])
        # the U joint's Ry(phi_y) Rx(phi_x); the cone margin as the evaluator takes it
        U[0, 0], U[0, 1], U[0, 2] = ca, sa * sb, sa * cb
        U[1, 0], U[1, 1], U[1, 2] = 0.0, cb, -sb
        U[2, 0], U[2, 1], U[2, 2] = -sa, ca * sb, ca * cb
        theta = math.acos(min(1.0, max(-1.0, ca * cb)))
        if normalised:
            out[k] = (p[THETA_MAX] - theta) / p[THETA_MAX]
            worst = min(worst, out[k])
        else:
            worst = min(worst, p[THETA_MAX] - theta)
        # B = R twist_k (a turn about z), then R = B U: in place, without temporaries
        c, s = twist_R[k, 0, 0], twist_R[k, 1, 0]
        for i in range(3):
            r0, r1 = R[i, 0], R[i, 1]
            B[i, 0], B[i, 1], B[i, 2] = r0 * c + r1 * s, r1 * c - r0 * s, R[i, 2]
            tip[i] += p[D] * B[i, 2]
        mul3(B, U, R)
        if p[PAPER_FRAMES] == 0.0:
            if normalised:
                worst = min(worst, _module_normalised(p, U, k, n, out))
            else:
                worst = min(worst, _module_worst(p, U))
            continue
        # the paper's leg frames: Rz(-tau) A(n_base)^T A(n_moving) Rz(tau)
        _fill(A_b, normal_frame(B[0, 2], B[1, 2], B[2, 2]))
        _fill(A_m, normal_frame(R[0, 2], R[1, 2], R[2, 2]))
        c, s = p[COS_TAU], p[SIN_TAU]
        _fill(Rz, (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
        _mul_tn(A_b, A_m, G)  # G = A_b^T A_m, then M = Rz^T G Rz
        mul3(G, Rz, H)
        _mul_tn(Rz, H, M)
        if normalised:
            worst = min(worst, _module_normalised(p, M, k, n, out))
        else:
            worst = min(worst, _module_worst(p, M))
    for i in range(3):
        normal[i] = R[i, 2]
    if normalised and not whole:  # the modules not evaluated again count too
        for i in range(out.shape[0]):
            worst = min(worst, out[i])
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
