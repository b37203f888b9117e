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
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.geometry import LEG_ANGLES_RAD, far_target_shift, iteration_target
from hretr_bench.parameters import (
    CONE_AT,
    COS_GAMMA0,
    COS_TAU,
    LEG_MAX,
    LEG_MIN,
    LEG_U_AT,
    PAPER_FRAMES,
    R_BASE,
    R_MOVING,
    S_MAX,
    SIN_GAMMA0,
    SIN_TAU,
    SPHERICAL_AT,
    STROKE_AT,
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


@njit(cache=True, inline="always")
def next_base(B, phi_y, phi_x, twist_R, k, F, out):
    """One step along the chain from a module's base frame B: its moving frame
    F = B Ry(phi_y) Rx(phi_x), then the next module's base frame out = F Rz(twist_k)
    (``twist_R[k]``, k the next module). ``out`` may not be B or F."""
    mul3(B, ry_rx(phi_y, phi_x), F)
    twist_step(F, twist_R, k, out)


@njit(cache=True)
def frames_and_points(q, arrays, Bs, Fs, P):
    """The chain at q (Eq. 1-3, SPEC §1): each module's base frame B_k = F_(k-1)
    Rz(twist_k) into ``Bs[k]`` and moving frame F_k = B_k Ry Rx into ``Fs[k]`` (n, 3, 3),
    the centres P_0..P_n, P_k = P_(k-1) + d_k B_k e_z, into ``P`` (n + 1, 3); ``arrays``
    the robot's (``Robot.arrays``). The tip is P[n], the end normal Fs[n - 1] e_z."""
    twist_R, d = arrays.twist_R, arrays.link_lengths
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
    (:func:`hretr_bench.redundancy.normalised_margins`), written to ``out``
    (``MARGINS_PER_MODULE`` n,) where that function puts module k's (0-based: the layout of
    :mod:`hretr_bench.parameters`); returns their smallest."""
    worst = math.inf
    half = (p[LEG_MAX] - p[LEG_MIN]) / 2.0
    for i in range(3):
        length, phi_x, phi_y, spherical = leg_values(p, M, i)
        stroke = min(length - p[LEG_MIN], p[LEG_MAX] - length) / half
        ux = (p[U_MAX] - abs(phi_x)) / p[U_MAX]
        uy = (p[U_MAX] - abs(phi_y)) / p[U_MAX]
        sph = (p[S_MAX] - spherical) / p[S_MAX]
        out[STROKE_AT * n + 3 * k + i] = stroke
        out[LEG_U_AT * n + 6 * k + 2 * i] = ux
        out[LEG_U_AT * n + 6 * k + 2 * i + 1] = uy
        out[SPHERICAL_AT * n + 3 * k + i] = sph
        worst = min(worst, stroke, ux, uy, sph)
    return worst


@njit(cache=True, inline="always")
def module_terms(m, k, n, ref, beta):
    """The soft minimum's terms exp(-beta (m_i - ref)) of module k's normalised margins in
    ``m`` (the layout of :func:`module_normalised`), a term below exp(-40) counted 0
    (negligible beside the smallest's 1): the margin polish's sum, module by module."""
    s = _term(m[CONE_AT * n + k], ref, beta)
    for i in range(3):
        s += _term(m[STROKE_AT * n + 3 * k + i], ref, beta)
        s += _term(m[LEG_U_AT * n + 6 * k + 2 * i], ref, beta)
        s += _term(m[LEG_U_AT * n + 6 * k + 2 * i + 1], ref, beta)
        s += _term(m[SPHERICAL_AT * n + 3 * k + i], ref, beta)
    return s


@njit(cache=True, inline="always")
def _term(m, ref, beta):
    return math.exp(-beta * (m - ref)) if m < ref + 40.0 / beta else 0.0


# ---- the judge's walk: tip, end normal and margins in one pass

# What a walk along the chain works in: the frame below each module of the last walk that
# stored them (below, (n, 3, 3)), two frames (R, B) and a tip and normal of its own.
ChainWork = namedtuple("ChainWork", ("below", "R", "B", "tip", "normal"))


@njit(cache=True)
def chain_work(n):
    """A :data:`ChainWork` for walks along a chain of n modules (0: none stored), in two
    allocations."""
    frames, vectors = np.empty((n + 2, 3, 3)), np.empty((2, 3))
    return ChainWork(frames[:n], frames[n], frames[n + 1], vectors[0], vectors[1])


@njit(cache=True, inline="always")
def leg_rotation(p, U, B, R):
    """Module k's moving leg frame in its base leg frame (``p`` its row of
    ``Robot.params``): the U joint's rotation U under the ``"chain"`` leg frames;
    :func:`paper_relative` of its base frame B's and moving frame R's z axes (the platforms'
    normals) under ``"paper"``. The one place the compiled model tells the two apart."""
    if p[PAPER_FRAMES] == 0.0:
        return U
    return paper_relative(
        B[0, 2], B[1, 2], B[2, 2], R[0, 2], R[1, 2], R[2, 2], p[COS_TAU], p[SIN_TAU]
    )


@njit(cache=True, inline="always")
def _advance(q, k, arrays, R, B, tip):
    """Module k along the chain (:func:`frames_and_points`' step): B = R Rz(twist_k) its
    base frame, the tip moved by d_k B e_z, R = B U its moving frame; returns U, its bend's
    cone margin theta_max - theta (Eq. 15) and its leg rotation."""
    p = arrays.params[k]
    U = ry_rx(q[2 * k], q[2 * k + 1])
    cone = p[THETA_MAX] - math.acos(min(1.0, max(-1.0, U[8])))
    twist_step(R, arrays.twist_R, k, B)
    for i in range(3):
        tip[i] += p[D] * B[i, 2]
    mul3(B, U, R)
    return cone, leg_rotation(p, U, B, R)


@njit(cache=True, inline="always")
def _start(R, tip):
    for i in range(3):
        for j in range(3):
            R[i, j] = 1.0 if i == j else 0.0
    tip[:] = 0.0


@njit(cache=True)
def chain_worst(q, arrays, tip, normal, work):
    """The chain's tip P_n and end normal (into ``tip``, ``normal``) and the smallest margin
    of the mechanism's limits [m or rad], ``Robot.check(q).worst_margin`` of the
    mechanism's four, in one walk (``work``: :func:`chain_work`, no allocation here)."""
    R, B = work.R, work.B
    _start(R, tip)
    worst = math.inf
    for k in range(arrays.params.shape[0]):
        cone, M = _advance(q, k, arrays, R, B, tip)
        worst = min(worst, cone, module_worst(arrays.params[k], M))
    for i in range(3):
        normal[i] = R[i, 2]
    return worst


@njit(cache=True)
def chain_normalised(q, arrays, tip, normal, out, work, store):
    """:func:`chain_worst`'s walk with every margin normalised, written to ``out``
    (``MARGINS_PER_MODULE`` n,, the layout of :mod:`hretr_bench.parameters`); returns their
    smallest. With ``store`` the frame below each module is kept in ``work.below``, from
    which :func:`chain_normalised_from` restarts."""
    params = arrays.params
    n = params.shape[0]
    R, B = work.R, work.B
    _start(R, tip)
    worst = math.inf
    for k in range(n):
        if store:
            work.below[k] = R
        cone, M = _advance(q, k, arrays, R, B, tip)
        out[CONE_AT * n + k] = cone / params[k, THETA_MAX]
        worst = min(worst, out[CONE_AT * n + k], module_normalised(params[k], M, k, n, out))
    for i in range(3):
        normal[i] = R[i, 2]
    return worst


@njit(cache=True)
def chain_normalised_from(q, arrays, out, first, work):
    """:func:`chain_normalised` of a q that differs from the last one walked with
    ``store`` only in module ``first``'s joints (0-based): the chain restarts from
    ``work.below[first]``, and only the modules that move are evaluated again (module
    ``first`` alone under the ``"chain"`` leg frames; under ``"paper"`` every module from it
    up: their platforms' normals move). ``out`` must hold that walk's margins; returns the
    smallest of all of them. The tip is not computed."""
    params = arrays.params
    n = params.shape[0]
    last = n if arrays.paper_frames else first + 1
    R, B, tip = work.R, work.B, work.tip
    R[:, :] = work.below[first]
    tip[:] = 0.0
    for k in range(first, last):
        cone, M = _advance(q, k, arrays, R, B, tip)
        out[CONE_AT * n + k] = cone / params[k, THETA_MAX]
        module_normalised(params[k], M, k, n, out)
    worst = math.inf
    for i in range(out.shape[0]):  # the modules not evaluated again count too
        worst = min(worst, out[i])
    return worst


# ---- the task of the damped least squares and the polish: tip and normal, with Jacobian

# A task's target, by name: its position (3,), its normal (3,; ignored without one),
# whether it has one, and the weight [m] that puts the normal's rows in metres.
Aim = namedtuple("Aim", ("position", "normal", "has_normal", "weight"))
# The task's error e (3 or 5), its Jacobian J (3 or 5, 2n) and the normal's tangent basis T
# (2, 3), written by task().
TaskWork = namedtuple("TaskWork", ("e", "J", "T"))


def aim_of(problem, weight_m: float | None = None) -> tuple[Aim, float]:
    """The :data:`Aim` of a problem's target (a target too far for squares aimed at a point
    on its ray, :func:`hretr_bench.geometry.iteration_target`) with the normal's rows
    weighted by ``weight_m`` (None: the last link's length), and what to add to an error
    measured from the aim to get one from the target (:func:`~hretr_bench.geometry.
    far_target_shift`)."""
    robot, target = problem.robot, problem.target
    has_normal = target.normal is not None
    aim = Aim(
        np.asarray(iteration_target(target.position, robot.p1_m), dtype=float),
        np.asarray(target.normal, dtype=float) if has_normal else np.zeros(3),
        has_normal,
        float(weight_m or robot.link_lengths_m[-1]),
    )
    return aim, far_target_shift(target.position, robot.p1_m)


def make_task_work(has_normal, nq):
    """A :data:`TaskWork` for a task with (5 rows) or without (3) a normal; from Python
    (``task_work`` is its compiled twin: a tuple of arrays returned from compiled code
    costs more to box than its arrays cost to make)."""
    m = 5 if has_normal else 3
    return TaskWork(np.empty(m), np.empty((m, nq)), np.zeros((2, 3)))


task_work = njit(cache=True)(make_task_work)


@njit(cache=True, inline="always")
def joint_axis(Bs, Fs, j):
    """Joint j's axis in the world: module k = j // 2's y axis of B_k (its Ry), then the x
    axis of F_k (its Rx)."""
    k = j // 2
    if j % 2 == 0:
        return Bs[k, 0, 1], Bs[k, 1, 1], Bs[k, 2, 1]
    return Fs[k, 0, 0], Fs[k, 1, 0], Fs[k, 2, 0]


@njit(cache=True)
def task(q, aim, arrays, work):
    """The task's error and Jacobian at q into ``work`` (:data:`TaskWork`): the tip's error
    P_t - P_n and, with a normal, the weight times the rotation vector that takes the end
    normal onto the target's in the tangent basis T of the end normal; the Jacobian of the
    chain (module k's joints at P_(k+1), about the y axis of B_k, then the x axis of
    B_k Ry, which Rx keeps: F_k's; a joint of axis a at P moves the tip by a x (P_n - P)
    and turns the normal by a, the world-aligned frame Jacobian Pinocchio gives). Returns
    (tip position error [m], normal error [rad]). ``aim`` and ``work`` are read by
    position, so that plain tuples of their fields serve as well: a Python caller's, which
    the dispatcher takes faster (four arrays: 0.35 us a call as a tuple, 1 us named)."""
    e, J, T = work
    p_t, n_t, has_normal, w = aim
    n = arrays.twist_R.shape[0]
    nq = 2 * n
    Bs, Fs, P = np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n + 1, 3))
    frames_and_points(q, arrays, Bs, Fs, P)
    tip, normal = P[n], Fs[n - 1, :, 2]
    for i in range(3):
        e[i] = p_t[i] - tip[i]
    for j in range(nq):
        k = j // 2
        a0, a1, a2 = joint_axis(Bs, Fs, j)
        r0 = tip[0] - P[k + 1, 0]
        r1 = tip[1] - P[k + 1, 1]
        r2 = tip[2] - P[k + 1, 2]
        J[0, j] = a1 * r2 - a2 * r1
        J[1, j] = a2 * r0 - a0 * r2
        J[2, j] = a0 * r1 - a1 * r0
    pos_err = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    if not has_normal:
        return pos_err, 0.0
    # the rotation vector taking the normal onto the target's
    ax0 = normal[1] * n_t[2] - normal[2] * n_t[1]
    ax1 = normal[2] * n_t[0] - normal[0] * n_t[2]
    ax2 = normal[0] * n_t[1] - normal[1] * n_t[0]
    s = math.sqrt(ax0 * ax0 + ax1 * ax1 + ax2 * ax2)
    angle = math.atan2(s, normal[0] * n_t[0] + normal[1] * n_t[1] + normal[2] * n_t[2])
    t0, t1, t2 = perpendicular(normal[0], normal[1], normal[2])
    T[0, 0], T[0, 1], T[0, 2] = t0, t1, t2
    T[1, 0] = normal[1] * T[0, 2] - normal[2] * T[0, 1]
    T[1, 1] = normal[2] * T[0, 0] - normal[0] * T[0, 2]
    T[1, 2] = normal[0] * T[0, 1] - normal[1] * T[0, 0]
    if s > 1e-15:
        f = angle / s
        r0, r1, r2 = ax0 * f, ax1 * f, ax2 * f
    elif angle < 1.0:
        r0, r1, r2 = 0.0, 0.0, 0.0
    else:
        r0, r1, r2 = T[0, 0] * angle, T[0, 1] * angle, T[0, 2] * angle
    for i in range(2):
        e[3 + i] = w * (T[i, 0] * r0 + T[i, 1] * r1 + T[i, 2] * r2)
        for j in range(nq):
            a0, a1, a2 = joint_axis(Bs, Fs, j)
            J[3 + i, j] = w * (T[i, 0] * a0 + T[i, 1] * a1 + T[i, 2] * a2)
    return pos_err, angle


@njit(cache=True, inline="always")
def perpendicular(v0, v1, v2):
    """A unit vector normal to the unit vector v: v x e_x, or v x e_y where v is within
    about 26 deg of e_x (geometry.tangent_basis's first vector; FABRIK's bend axis of two
    opposite links)."""
    if abs(v0) < 0.9:
        h0, h1, h2 = 1.0, 0.0, 0.0
    else:
        h0, h1, h2 = 0.0, 1.0, 0.0
    t0 = v1 * h2 - v2 * h1
    t1 = v2 * h0 - v0 * h2
    t2 = v0 * h1 - v1 * h0
    norm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    return t0 / norm, t1 / norm, t2 / norm
