"""The chain's geometry, compiled (numba): the one definition every compiled path calls.

Everything the compiled solvers and the judge compute about the trunk is written here once,
on the robot's flat arrays (``Robot.params``, ``Robot.twist_rotations``,
:mod:`hretr_bench.parameters`):

* the U joint's rotation Ry(phi_y) Rx(phi_x) (:func:`ry_rx`, Eq. 1 with the Z term fixed to
  the twist) and the same rotation built from the direction it turns e_z to, by square
  roots (:func:`direction_frame`), which is also the paper's platform frame A(n);
* one module's step along the chain, B_k = F_(k-1) Rz(twist_k), F_k = B_k Ry Rx
  (:func:`twist_step`, :func:`mul3`), and the centres P_k = P_(k-1) + d_k B_k e_z
  (:func:`frames_and_points`); the tip is P_n, the end normal F_n e_z;
* a module's moving leg frame in its base leg frame under either leg-frame model (the U
  joint's rotation, or :func:`paper_relative`), its legs (:func:`leg_vector`,
  :func:`leg_values`: Eq. 5, 20-23 and 24-25) and their margins, raw or normalised;
* the judge's walk along the chain (:func:`walk`): tip, end normal and every margin.

The FABRIK kernel, the DLS kernel, the limit tests and projection
(:mod:`hretr_bench.solvers.admissible`), the margin polish and the judge's compiled worst margin
all call these functions. The NumPy reference of the same model is
:mod:`hretr_bench.geometry` (with :mod:`hretr_bench.constraints` for the legs), the CasADi
one :mod:`hretr_bench.solvers._nlp`, and Pinocchio (``Robot.forward``) the judge;
``tests/test_one_geometry.py`` holds each of the three equal to Pinocchio, and
``tests/test_margins.py`` the compiled legs and margins equal to the NumPy ones.

Products are written out index by index, summed in a fixed order: numba's ``@`` would call
BLAS, whose rounding depends on the CPU (docs/reproducibility.md).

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

# ---- rotations: 3x3 matrices as row-major 9-tuples (a00, a01, a02, a10, ..., a22)


@njit(cache=True, inline="always")
def ry_rx(phi_y, phi_x):
    """Ry(phi_y) Rx(phi_x): the U joint's rotation of a moving platform relative to its
    (twisted) base frame (Eq. 1 with the Z term fixed to the twist; geometry.ry_rx). Its
    last column, Ry Rx e_z = (sin phi_y cos phi_x, -sin phi_x, cos phi_y cos phi_x), is the
    next link's direction in the base frame, its last entry the bend's cosine (Eq. 15)."""
    ca, sa = math.cos(phi_y), math.sin(phi_y)
    cb, sb = math.cos(phi_x), math.sin(phi_x)
    return ca, sa * sb, sa * cb, 0.0, cb, -sb, -sa, ca * sb, ca * cb


@njit(cache=True, inline="always")
def direction_frame(lx, ly, lz):
    """:func:`ry_rx` of the angles that turn e_z to the unit direction l,
    phi_y = atan2(l_x, l_z) and phi_x = -asin(l_y) (geometry.yx_angles_of_direction), from
    ratios of l's components: no trigonometric function. Of a platform's unit normal n it is
    the paper's platform frame A(n) = Ry(atan2(n_x, n_z)) Rx(-asin n_y)
    (geometry.normal_frames); at l_x = l_z = 0, atan2(0, 0) = 0."""
    cx = math.sqrt(lx * lx + lz * lz)
    if cx > 0.0:
        cy, sy = lz / cx, lx / cx
    else:
        cy, sy = 1.0, 0.0
    sx = -ly
    return cy, sy * sx, lx, 0.0, cx, ly, -sy, cy * sx, lz


@njit(cache=True, inline="always")
def paper_relative(b0, b1, b2, m0, m1, m2, c, s):
    """A module's moving leg frame in its base leg frame under the ``"paper"`` leg frames,
    M = Rz(-tau) A(b)^T A(m) Rz(tau) (geometry.paper_relative_rotations): ``b`` and ``m``
    are the unit normals of its base and moving platforms in the world, (c, s) the cosine
    and sine of its summed twist tau."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = direction_frame(b0, b1, b2)
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = direction_frame(m0, m1, m2)
    # G = A(b)^T A(m)
    g00 = a00 * c00 + a10 * c10 + a20 * c20
    g01 = a00 * c01 + a10 * c11 + a20 * c21
    g02 = a00 * c02 + a10 * c12 + a20 * c22
    g10 = a01 * c00 + a11 * c10 + a21 * c20
    g11 = a01 * c01 + a11 * c11 + a21 * c21
    g12 = a01 * c02 + a11 * c12 + a21 * c22
    g20 = a02 * c00 + a12 * c10 + a22 * c20
    g21 = a02 * c01 + a12 * c11 + a22 * c21
    g22 = a02 * c02 + a12 * c12 + a22 * c22
    # H = G Rz(tau), then M = Rz(-tau) H
    h00, h01 = g00 * c + g01 * s, g01 * c - g00 * s
    h10, h11 = g10 * c + g11 * s, g11 * c - g10 * s
    h20, h21 = g20 * c + g21 * s, g21 * c - g20 * s
    return (
        c * h00 + s * h10,
        c * h01 + s * h11,
        c * g02 + s * g12,
        c * h10 - s * h00,
        c * h11 - s * h01,
        c * g12 - s * g02,
        h20,
        h21,
        g22,
    )


@njit(cache=True, inline="always")
def mul3(A, t, out):
    """out = A T: A (3, 3), T the rotation of the 9-tuple t, each entry summed in index
    order. ``out`` must not be A."""
    for i in range(3):
        a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
        out[i, 0] = a0 * t[0] + a1 * t[3] + a2 * t[6]
        out[i, 1] = a0 * t[1] + a1 * t[4] + a2 * t[7]
        out[i, 2] = a0 * t[2] + a1 * t[5] + a2 * t[8]


@njit(cache=True, inline="always")
def twist_step(R, twist_R, k, out):
    """out = R Rz(twist_k), ``twist_R[k]`` being Rz(twist_k) (a turn about z: R's third
    column is kept). ``out`` may be R."""
    c, s = twist_R[k, 0, 0], twist_R[k, 1, 0]
    for i in range(3):
        r0, r1 = R[i, 0], R[i, 1]
        out[i, 0], out[i, 1], out[i, 2] = r0 * c + r1 * s, r1 * c - r0 * s, R[i, 2]


# ---- the chain's forward kinematics


@njit(cache=True)
def frames_and_points(q, twist_R, d, Bs, Fs, P):
    """The chain at q (Eq. 1-3, SPEC §1): each module's base frame B_k = F_(k-1)
    Rz(twist_k) into ``Bs[k]`` and moving frame F_k = B_k Ry Rx into ``Fs[k]`` (n, 3, 3),
    the centres P_0..P_n, P_k = P_(k-1) + d_k B_k e_z, into ``P`` (n + 1, 3); ``d`` the
    link lengths (n,). The tip is P[n], the end normal Fs[n - 1] e_z."""
    n = twist_R.shape[0]
    P[0, :] = 0.0
    for k in range(n):
        if k == 0:
            for i in range(3):
                for j in range(3):
                    Bs[0, i, j] = twist_R[0, i, j]  # F_0 = I
        else:
            twist_step(Fs[k - 1], twist_R, k, Bs[k])
        mul3(Bs[k], ry_rx(q[2 * k], q[2 * k + 1]), Fs[k])
        for i in range(3):
            P[k + 1, i] = P[k, i] + d[k] * Bs[k, i, 2]


# ---- the legs (Eq. 4-5, 20-25) of a module whose moving leg frame is M in its base one


@njit(cache=True, inline="always")
def leg_vector(p, M, i):
    """Leg i of a module (``p`` its row of ``Robot.params``, M its moving leg frame in its
    base leg frame, a 9-tuple), Eq. (4-5): with u = (cos beta_i, sin beta_i, 0), the
    moving attachment's direction a = M u and the leg w = d e_z + r_m a - r_b u; returns
    (cos beta_i, sin beta_i, a_0, a_1, a_2, w_0, w_1, w_2, |w|)."""
    d, r_b, r_m = p[D], p[R_BASE], p[R_MOVING]
    cb, sb = _COS_BETA[i], _SIN_BETA[i]
    a0 = M[0] * cb + M[1] * sb
    a1 = M[3] * cb + M[4] * sb
    a2 = M[6] * cb + M[7] * sb
    w0 = r_m * a0 - r_b * cb
    w1 = r_m * a1 - r_b * sb
    w2 = d + r_m * a2
    return cb, sb, a0, a1, a2, w0, w1, w2, math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)


@njit(cache=True, inline="always")
def leg_values(p, M, i):
    """Leg i's length [m], its U joint's (phi_x, phi_y) and its spherical joint's angle
    [rad], Eq. (5), (20-23) and (24-25) as the NumPy evaluator computes them
    (:func:`hretr_bench.geometry.leg_values_of_rotation`); arguments as :func:`leg_vector`."""
    cb, sb, a0, a1, a2, w0, w1, w2, length = leg_vector(p, M, i)
    w0, w1, w2 = w0 / length, w1 / length, w2 / length
    # the leg in its U-joint frame Rz(beta + pi): x towards the centre, z normal
    wx = -(cb * w0 + sb * w1)
    wy = sb * w0 - cb * w1
    phi_x = -math.asin(min(1.0, max(-1.0, wy)))
    phi_y = math.atan2(wx, w2)
    # the socket axis M s_local, s_local = (-sin gamma0 u, cos gamma0)
    sg, cg = p[SIN_GAMMA0], p[COS_GAMMA0]
    s0 = -sg * a0 + cg * M[2]
    s1 = -sg * a1 + cg * M[5]
    s2 = -sg * a2 + cg * M[8]
    c = min(1.0, max(-1.0, s0 * w0 + s1 * w1 + s2 * w2))
    return length, phi_x, phi_y, math.acos(c)


@njit(cache=True)
def module_worst(p, M):
    """Smallest margin of one module's leg limits [m or rad] (:func:`leg_values`)."""
    worst = math.inf
    for i in range(3):
        length, phi_x, phi_y, spherical = leg_values(p, M, i)
        worst = min(worst, length - p[LEG_MIN], p[LEG_MAX] - length)
        worst = min(worst, p[U_MAX] - abs(phi_x), p[U_MAX] - abs(phi_y))
        worst = min(worst, p[S_MAX] - spherical)
    return worst


@njit(cache=True)
def module_normalised(p, M, k, n, out):
    """One module's leg margins over the half-widths of their ranges
    (:func:`hretr_bench.redundancy.normalised_margins`), written to ``out`` (13 n,) where
    that function puts module k's (0-based); returns their smallest."""
    worst = math.inf
    half = (p[LEG_MAX] - p[LEG_MIN]) / 2.0
    for i in range(3):
        length, phi_x, phi_y, spherical = leg_values(p, M, i)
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


# ---- the judge's walk: tip, end normal and margins in one pass

_SCRATCH = 10  # 3x3 matrices of scratch after the frames (the last two rows: a tip, a normal)


@njit(cache=True)
def chain_work(frames):
    """The scratch :func:`walk` works in: ``frames`` frames, then its own matrices."""
    return np.empty((frames + _SCRATCH, 3, 3))


@njit(cache=True)
def walk(q, twist_R, params, tip, normal, out, first, work, store):
    """The chain's frames, tip, end normal and each module's legs in the robot's leg-frame
    model (the steps of :func:`frames_and_points`): the worst margin [m or rad], or where
    ``out`` has room for them the normalised margins (written to it) and their smallest.
    The whole chain where ``first`` < 0; else, with ``store``, the whole chain writing the
    frame below each module to ``work``, or without, from module ``first`` up, the chain
    restarting from ``work[first]`` (:func:`hretr_bench.margins.normalised_margins_from`).
    ``work``: :func:`chain_work`, no allocation here."""
    n = params.shape[0]
    normalised = out.shape[0] > 0
    base = work.shape[0] - _SCRATCH
    R, B = work[base], work[base + 1]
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
        U = ry_rx(q[2 * k], q[2 * k + 1])
        theta = math.acos(min(1.0, max(-1.0, U[8])))  # the cone, Eq. (15)
        if normalised:
            out[k] = (p[THETA_MAX] - theta) / p[THETA_MAX]
            worst = min(worst, out[k])
        else:
            worst = min(worst, p[THETA_MAX] - theta)
        twist_step(R, twist_R, k, B)
        for i in range(3):
            tip[i] += p[D] * B[i, 2]
        mul3(B, U, R)
        if p[PAPER_FRAMES] == 0.0:
            M = U
        else:
            M = paper_relative(
                B[0, 2], B[1, 2], B[2, 2], R[0, 2], R[1, 2], R[2, 2], p[COS_TAU], p[SIN_TAU]
            )
        if normalised:
            worst = min(worst, module_normalised(p, M, k, n, out))
        else:
            worst = min(worst, module_worst(p, M))
    for i in range(3):
        normal[i] = R[i, 2]
    if normalised and not whole:  # the modules not evaluated again count too
        for i in range(out.shape[0]):
            worst = min(worst, out[i])
    return worst
