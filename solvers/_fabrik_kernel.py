"""The FABRIK iteration of :mod:`solvers.fabrik`, compiled with numba.

The same algorithm, step for step, as the reference ``_Chain`` (Eq. 6-19 and the leg rules of
Eq. 14, 20-25), on flat float arrays so that numba can compile it: no Python objects in the
loop, no allocation per iteration. ``tests/test_fabrik_kernel.py`` checks that both give the
same joint angles (1e-12), iterations and statuses. Only ``refine=False`` (the default) is
compiled; the reference keeps the Brent refinement.

What the kernel does differently, none of which changes an answer beyond round-off:

* a bend no larger than the module's safe bend (:func:`hretr_bench.constraints.
  safe_bend_rad`), at which every leg fits in every direction, is not checked leg by leg:
  the check could only pass. The cone test compares cosines, so such a link costs one dot
  product, inlined in the loop; only links that need limiting call :func:`_limit`;
* frames are built from a link's direction by square roots (the U joints' angles are
  needed only at the end, when ``q`` is written), limits are compared as sines and cosines
  rather than as angles, and the legs are evaluated in the module's own base frame;
* the leg check stops at the first leg that does not fit, and the Delta-theta steps turn
  (cos, sin) by the angle-difference formulas.

Under the ``"paper"`` leg frames (``Robot(leg_frames="paper")``) a module's legs depend on its
two platforms' normals in the world, which both passes know where they check the legs: the
backward pass has the base normal and the new link, the forward pass the new link (the base
normal) and the link above it. No bend is safe there (``Robot.safe_bends_rad``).

Measured here (results/perf.md has the current numbers): the first and the last two
bullets took the Table III call from 79 to about 20 us; splitting the cone test from
:func:`_limit` took the random-target batch from about 43,000 to about 100,000 targets/s
(inlining the whole of ``_limit`` into the loop had made every link pay for its rare slow
path).

Inputs: the robot as one named record ``arrays`` (``Robot.arrays``) and the run's settings
as one named tuple ``config``
(:data:`FabrikConfig`), both built in one place, :func:`solvers.fabrik.kernel_inputs`.

Status codes: those of :mod:`hretr_bench.solvers._codes`, shared with the DLS loop.
Reachability is not decided here:
the framework judges it (``Robot.beyond_reach``).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import direction_frame, frames_and_points, mul3, perpendicular, twist_step
from hretr_bench.parameters import (
    COS_FAST,
    COS_THETA_MAX,
    PAPER_FRAMES,
    SAFE,
    SIN_THETA_MAX,
    THETA_MAX,
    D,
)
from hretr_bench.solvers._avoid_kernel import bend, clear, no_obstacles, push, push_work
from hretr_bench.solvers._codes import CONVERGED, MAX_ITERATIONS, STALLED
from hretr_bench.solvers._shared import SYMMETRY_BREAK_RAD
from hretr_bench.solvers.admissible import legs_fit, legs_fit_paper

HISTORY_START = 64  # first length of the error-history buffer; it doubles as needed
# The settings the kernels take, by name (a named tuple: numba reads its fields by name).
CONFIG_FIELDS = (
    "has_normal",  # bool: the targets have normals
    "tol",  # position tolerance [m]
    "normal_tol",  # normal tolerance [rad]
    "max_iter",  # iteration cap
    "constrained",  # the cone rule (and the leg rules if legs_on)
    "legs_on",  # the leg rules in the backward pass
    "legs_forward",  # the leg rules in the forward pass too
    "rules",  # (3,) bool: leg_length, leg_u, spherical
    "delta",  # the Delta-theta step [rad]
    "stall_iterations",  # iterations without progress before "stalled"
)
FabrikConfig = namedtuple("FabrikConfig", CONFIG_FIELDS)
# What _limit works in: the modules' base frames (n, 3, 3) and four vectors (the bend axis
# and three of its own).
Scratch = namedtuple("Scratch", ("Bs", "S"))


@njit(cache=True, inline="always")
def _local(B, v, out):
    """out = B^T v."""
    out[0] = B[0, 0] * v[0] + B[1, 0] * v[1] + B[2, 0] * v[2]
    out[1] = B[0, 1] * v[0] + B[1, 1] * v[1] + B[2, 1] * v[2]
    out[2] = B[0, 2] * v[0] + B[1, 2] * v[1] + B[2, 2] * v[2]


@njit(cache=True, inline="always")
def _local_unit(B, v, out):
    """out = B^T v / ||B^T v||."""
    _local(B, v, out)
    r = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    out[0], out[1], out[2] = out[0] / r, out[1] / r, out[2] / r


@njit(cache=True, inline="always")
def _yx_angles(lx, ly, lz):
    """(phi_y, phi_x) with Ry Rx e_z = l (geometry.yx_angles_of_direction)."""
    ly = min(1.0, max(-1.0, ly))
    return math.atan2(lx, lz), -math.asin(ly)


@njit(cache=True, inline="always")
def _angle(a, b):
    c0 = a[1] * b[2] - a[2] * b[1]
    c1 = a[2] * b[0] - a[0] * b[2]
    c2 = a[0] * b[1] - a[1] * b[0]
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), dot)


@njit(cache=True, inline="always")
def _rotate(fixed, h, c, s, out):
    """``fixed`` turned about the unit axis h (normal to it) by the angle (cos c, sin s)."""
    out[0] = c * fixed[0] + s * (h[1] * fixed[2] - h[2] * fixed[1])
    out[1] = c * fixed[1] + s * (h[2] * fixed[0] - h[0] * fixed[2])
    out[2] = c * fixed[2] + s * (h[0] * fixed[1] - h[1] * fixed[0])


@njit(cache=True, inline="always")
def _local_aligned(R, z_new, v, tmp, out):
    """out = align_z(R, z_new)^T v: v in the frame R turned by the smallest rotation that
    takes its z axis onto z_new (geometry.align_z).

    With a = z x z_new (|a| = s, the sine of the turn, c its cosine) the turn's transpose
    takes v to c v - a x v + (1 - c) / s^2 (a.v) a, Rodrigues' formula on a vector.
    """
    z0, z1, z2 = R[0, 2], R[1, 2], R[2, 2]
    a0 = z1 * z_new[2] - z2 * z_new[1]
    a1 = z2 * z_new[0] - z0 * z_new[2]
    a2 = z0 * z_new[1] - z1 * z_new[0]
    c = z0 * z_new[0] + z1 * z_new[1] + z2 * z_new[2]
    s2 = a0 * a0 + a1 * a1 + a2 * a2
    if s2 < 1e-30:  # parallel: R itself, or R @ rot_x(pi) when opposite
        _local(R, v, out)
        if c <= 0:
            out[1], out[2] = -out[1], -out[2]
        return
    av = (a0 * v[0] + a1 * v[1] + a2 * v[2]) * ((1.0 - c) / s2)
    tmp[0] = c * v[0] - (a1 * v[2] - a2 * v[1]) + av * a0
    tmp[1] = c * v[1] - (a2 * v[0] - a0 * v[2]) + av * a1
    tmp[2] = c * v[2] - (a0 * v[1] - a1 * v[0]) + av * a2
    _local(R, tmp, out)


@njit(cache=True, inline="always")
def _fits_at(k, fixed, h, c, s, align, params, rules, scratch):
    """Whether module k's legs fit when the new link is ``fixed`` turned by (c, s) about h
    (``scratch``: :data:`Scratch`, its base frame ``scratch.Bs[k]``)."""
    S, B_legs = scratch.S, scratch.Bs[k]
    tmp, new, loc = S[1], S[2], S[3]
    _rotate(fixed, h, c, s, new)
    if params[k, PAPER_FRAMES] != 0.0:  # the paper's leg frames: from the two normals alone
        if align:  # forward pass: the new link is the base normal, ``fixed`` the moving one
            return legs_fit_paper(
                k, new[0], new[1], new[2], fixed[0], fixed[1], fixed[2], params, rules
            )
        return legs_fit_paper(
            k, fixed[0], fixed[1], fixed[2], new[0], new[1], new[2], params, rules
        )
    if align:  # forward pass: base frame carried over, moving direction = fixed
        _local_aligned(B_legs, new, fixed, tmp, loc)
    else:  # backward pass: base frame known, moving direction = the new link
        _local(B_legs, new, loc)
    return legs_fit(k, loc[0], loc[1], loc[2], params, rules)


@njit(cache=True, inline="always")
def _within(k, fixed, candidate, use_legs, params):
    """Whether the bend from ``fixed`` to ``candidate`` (unit vectors) needs no limiting:
    within module k's cone and, if the legs are checked, within its safe bend."""
    dot = fixed[0] * candidate[0] + fixed[1] * candidate[1] + fixed[2] * candidate[2]
    return dot >= (params[k, COS_FAST] if use_legs else params[k, COS_THETA_MAX])


@njit(cache=True)
def _limit(k, fixed, candidate, out, use_legs, align, params, config, scratch):
    """The cone rule and the Delta-theta leg rule for module k (fabrik._Chain._limit), with
    the run's ``config`` (its leg rules and Delta-theta) and ``scratch`` (:data:`Scratch`).

    With ``align``, the module's base frame is ``scratch.Bs[k]`` turned onto the new
    direction and the moving direction is ``fixed`` (forward pass); otherwise the base frame
    is ``scratch.Bs[k]`` and the moving direction is the new one (backward pass). ``fixed``
    and ``candidate`` are unit vectors. Called only where :func:`_within` is false: the
    common case, a bend within the cone and the safe bend, is decided in the loop without a
    call.
    """
    rules, delta = config.rules, config.delta
    dot = fixed[0] * candidate[0] + fixed[1] * candidate[1] + fixed[2] * candidate[2]
    p = params[k]
    c0 = fixed[1] * candidate[2] - fixed[2] * candidate[1]
    c1 = fixed[2] * candidate[0] - fixed[0] * candidate[2]
    c2 = fixed[0] * candidate[1] - fixed[1] * candidate[0]
    cn = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    h = scratch.S[0]
    if cn > 1e-14:  # the bend axis h = fixed x candidate (Eq. 17, 19)
        h[0], h[1], h[2] = c0 / cn, c1 / cn, c2 / cn
    else:  # opposite: a deterministic axis normal to `fixed` (fabrik._bend_axis)
        h[0], h[1], h[2] = perpendicular(fixed[0], fixed[1], fixed[2])
    # the cone rule: beyond theta_max, rotate by theta_max about h; (c, s) is the bend's
    # cosine and sine (the candidate's own: dot and |fixed x candidate| of unit vectors)
    at_max = dot < p[COS_THETA_MAX]
    if at_max:
        c, s = p[COS_THETA_MAX], p[SIN_THETA_MAX]
    else:
        c, s = dot, cn
    changed = at_max
    if (
        use_legs
        and (not at_max or p[THETA_MAX] > p[SAFE])
        and not _fits_at(k, fixed, h, c, s, align, params, rules, scratch)
    ):
        # theta <- theta - delta until the legs fit; (c, s) follow by the angle-difference
        # formulas, and directly where the step is clipped at 0
        low = (p[THETA_MAX] if at_max else math.atan2(cn, dot)) - delta
        cd, sd = math.cos(delta), math.sin(delta)
        while True:
            if low <= 0.0:
                low, c, s = 0.0, 1.0, 0.0
            else:
                c, s = c * cd + s * sd, s * cd - c * sd
            if low <= p[SAFE] or _fits_at(k, fixed, h, c, s, align, params, rules, scratch):
                break
            low -= delta
        changed = True
    if changed:
        _rotate(fixed, h, c, s, out)
    else:
        out[:] = candidate


@njit(cache=True)
def _workspace(n):
    """Work arrays of one run: base and moving frames (n, 3, 3), bends (n, 3), points and
    old points (n + 1, 3), the obstacle push's scratch (:func:`push_work`)."""
    frames, points = (np.empty((n, 3, 3)), np.empty((n, 3, 3))), np.empty((n + 1, 3))
    return frames[0], frames[1], np.empty((n, 3)), points, np.empty((n + 1, 3)), push_work()


@njit(cache=True)
def fabrik_kernel(q0, target, normal, arrays, config, obstacles, q_out, history, workspace=None):
    """Run the iteration from q0 towards one target.

    ``arrays``: the robot's (``Robot.arrays``: the modules' twists, geometry and limits);
    ``config``: the settings, by the names of :data:`CONFIG_FIELDS`; ``obstacles``: a
    scene's :data:`~hretr_bench.solvers._avoid_kernel.ObstacleArrays` (none: the paper's
    passes, to the bit), whose push acts on each link's direction before the cone and leg
    rules, the two in turn where the rules undo the push
    (:mod:`~hretr_bench.solvers._avoid_kernel`).
    ``q_out`` (2n,) receives the joint angles. ``history`` (any length >= 1) receives the
    tip errors; when the iterations outrun it, a buffer twice as long replaces it, so that
    memory grows with the iterations made, not with the cap. ``workspace``
    (:func:`_workspace`) is made here if not given (a batch reuses one).

    Returns:
        ``(iterations, status code, history)``: the history buffer holding the errors in
        its first ``iterations`` entries (``history`` itself unless it had to grow).
    """
    twist_R, params = arrays.twist_R, arrays.params
    has_normal, tol, normal_tol = config.has_normal, config.tol, config.normal_tol
    max_iter, constrained, legs_on = config.max_iter, config.constrained, config.legs_on
    legs_forward = config.legs_forward
    stall_iterations = config.stall_iterations
    n = twist_R.shape[0]
    if workspace is None:
        Bs, Fs, L, P, old, pw = _workspace(n)
    else:
        Bs, Fs, L, P, old, pw = workspace  # L: each module's bend, its next link in its base frame
    avoid = obstacles.pushes > 0 and obstacles.scene.kinds.shape[0] > 0
    R, tmpR = np.empty((3, 3)), np.empty((3, 3))
    scratch = Scratch(Bs, np.empty((4, 3)))
    u, fixed, nxt, end = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    cand, loc = np.empty(3), np.empty(3)

    def start_chain(qs):  # the chain at qs; R its end frame
        frames_and_points(qs, arrays, Bs, Fs, P)
        R[:, :] = Fs[n - 1]

    q_out[:] = q0
    start_chain(q0)
    e0, e1, e2 = P[n, 0] - target[0], P[n, 1] - target[1], P[n, 2] - target[2]
    err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    # Fig. 8 before iterating: the start already meets the target (its normal included;
    # after the loop above, R is the last moving frame, whose z axis is the end normal)
    if err <= tol:
        end[0], end[1], end[2] = R[0, 2], R[1, 2], R[2, 2]
        if not has_normal or _angle(end, normal) <= normal_tol:
            return 0, CONVERGED, history
    # the target relative to P1 = d_1 e_z
    dt0, dt1, dt2 = target[0], target[1], target[2] - params[0, D]
    # a straight chain aimed along its own axis: start slightly bent (fabrik._collinear),
    # unless its tip is already on the target (only the normal to turn: no need to leave
    # the line, and a bent start would have to re-stretch to full reach, 1/k slowly)
    straight = err > tol
    a0, a1, a2 = Bs[0, 0, 2], Bs[0, 1, 2], Bs[0, 2, 2]
    for k in range(n if straight else 0):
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
    for _ in range(max_iter):
        # ---- forward iteration, Eq. (8)-(10) with (16)-(17)
        for j in range(n + 1):
            for i in range(3):
                old[j, i] = P[j, i]
        for i in range(3):
            P[n, i] = target[i]
            P[0, i] = 0.0
            if has_normal:
                nxt[i] = normal[i]
        have_nxt = has_normal
        for j in range(n, 1, -1):
            v0 = P[j, 0] - old[j - 1, 0]
            v1 = P[j, 1] - old[j - 1, 1]
            v2 = P[j, 2] - old[j - 1, 2]
            nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            if nv > 1e-14:
                u[0], u[1], u[2] = v0 / nv, v1 / nv, v2 / nv
            elif have_nxt:
                u[0], u[1], u[2] = nxt[0], nxt[1], nxt[2]
            else:
                u[0], u[1], u[2] = Bs[j - 1, 0, 2], Bs[j - 1, 1, 2], Bs[j - 1, 2, 2]
            dk = params[j - 1, D]
            cap = params[j - 1, THETA_MAX] if have_nxt and constrained else math.pi
            for _ in range(obstacles.rounds):  # the push, then the rules (the last word)
                # link j, platform j-1 and their module's legs out of the obstacles
                turned = avoid and push(obstacles, j - 2, nxt, P[j], Bs[j - 1], u, dk,
                                        have_nxt, True, pw, nxt, cap)  # fmt: skip
                ruled = False
                if have_nxt and constrained and not _within(j - 1, nxt, u, legs_forward, params):
                    cand[0], cand[1], cand[2] = u[0], u[1], u[2]
                    _limit(j - 1, nxt, cand, u, legs_forward, True, params, config, scratch)
                    ruled = u[0] != cand[0] or u[1] != cand[1] or u[2] != cand[2]
                if not (turned and ruled) or clear(
                    obstacles, j - 2, nxt, P[j], Bs[j - 1], u, dk, have_nxt, True, pw
                ):
                    break
                cap = bend(u, nxt)  # the bend the rules allow: the next push within it
            for i in range(3):
                P[j - 1, i] = P[j, i] - dk * u[i]
                nxt[i] = u[i]
            have_nxt = True
        # ---- backward iteration, Eq. (11)-(13) with (18)-(19)
        P[1, 0], P[1, 1], P[1, 2] = 0.0, 0.0, params[0, D]
        for i in range(3):
            for m in range(3):
                R[i, m] = twist_R[0, i, m]
        for j in range(2, n + 1):
            k = j - 2
            for i in range(3):
                for m in range(3):
                    Bs[k, i, m] = R[i, m]
            fixed[0], fixed[1], fixed[2] = R[0, 2], R[1, 2], R[2, 2]
            v0 = P[j, 0] - P[j - 1, 0]
            v1 = P[j, 1] - P[j - 1, 1]
            v2 = P[j, 2] - P[j - 1, 2]
            nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            if nv > 1e-14:
                u[0], u[1], u[2] = v0 / nv, v1 / nv, v2 / nv
            else:
                u[0], u[1], u[2] = fixed[0], fixed[1], fixed[2]
            dk = params[j - 1, D]
            cap = params[k, THETA_MAX] if constrained else math.pi
            for _ in range(obstacles.rounds):  # the push, then the rules (the last word)
                # link j, both platforms of module j-1's link and its legs out of the obstacles
                turned = avoid and push(obstacles, k, P[j - 2], P[j - 1], R, u, dk, True, False,
                                        pw, fixed, cap)  # fmt: skip
                ruled = False
                if constrained and not _within(k, fixed, u, legs_on, params):
                    cand[0], cand[1], cand[2] = u[0], u[1], u[2]
                    _limit(k, fixed, cand, u, legs_on, False, params, config, scratch)
                    ruled = u[0] != cand[0] or u[1] != cand[1] or u[2] != cand[2]
                if not (turned and ruled) or clear(
                    obstacles, k, P[j - 2], P[j - 1], R, u, dk, True, False, pw
                ):
                    break
                cap = bend(u, fixed)  # the bend the rules allow: the next push within it
            for i in range(3):
                P[j, i] = P[j - 1, i] + dk * u[i]
            # the bend in the module's base frame, renormalised: R is orthonormal only to
            # round-off, and an unnormalised bend would scale the next frame, compounding
            # the error along the chain (it overflowed on a 96-module trunk)
            _local_unit(R, u, loc)
            L[k, 0], L[k, 1], L[k, 2] = loc[0], loc[1], loc[2]
            # the next base frame R Ry Rx Rz(twist_(k+1)), Ry Rx from the bend by square roots
            mul3(R, direction_frame(loc[0], loc[1], loc[2]), tmpR)
            twist_step(tmpR, twist_R, k + 1, R)
        for i in range(3):
            for m in range(3):
                Bs[n - 1, i, m] = R[i, m]
        end[0], end[1], end[2] = R[0, 2], R[1, 2], R[2, 2]
        if has_normal:
            fixed[0], fixed[1], fixed[2] = end[0], end[1], end[2]
            if not constrained or _within(n - 1, fixed, normal, legs_on, params):
                end[0], end[1], end[2] = normal[0], normal[1], normal[2]
            else:
                _limit(n - 1, fixed, normal, end, legs_on, False, params, config, scratch)
        elif avoid:  # a position target: the end normal is free, pushed like a link
            fixed[0], fixed[1], fixed[2] = end[0], end[1], end[2]
            cand[0], cand[1], cand[2] = end[0], end[1], end[2]
            cap = params[n - 1, THETA_MAX] if constrained else math.pi
            for _ in range(obstacles.rounds):
                if not push(obstacles, n - 1, P[n - 1], P[n], R, cand, 0.0, True, False, pw,
                            fixed, cap):  # fmt: skip
                    break
                if not constrained or _within(n - 1, fixed, cand, legs_on, params):
                    end[0], end[1], end[2] = cand[0], cand[1], cand[2]
                    break
                _limit(n - 1, fixed, cand, end, legs_on, False, params, config, scratch)
                same = end[0] == cand[0] and end[1] == cand[1] and end[2] == cand[2]
                if same or clear(obstacles, n - 1, P[n - 1], P[n], R, end, 0.0, True, False, pw):
                    break
                cand[0], cand[1], cand[2] = end[0], end[1], end[2]
                cap = bend(end, fixed)
        _local_unit(R, end, loc)
        L[n - 1, 0], L[n - 1, 1], L[n - 1, 2] = loc[0], loc[1], loc[2]
        # ---- stop test (Fig. 8)
        e0, e1, e2 = P[n, 0] - target[0], P[n, 1] - target[1], P[n, 2] - target[2]
        err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if iterations == history.shape[0]:
            grown = np.empty(2 * history.shape[0])
            grown[:iterations] = history
            history = grown
        history[iterations] = err
        iterations += 1
        if err <= tol and (not has_normal or _angle(end, normal) <= normal_tol):
            status = CONVERGED
            break
        if err < best_err * (1.0 - 1e-12):
            best_err, since_best = err, 0
        else:
            since_best += 1
            if since_best >= stall_iterations:
                status = STALLED
                break
    if iterations > 0:  # the joint angles of the last backward pass
        for k in range(n):
            q_out[2 * k], q_out[2 * k + 1] = _yx_angles(L[k, 0], L[k, 1], L[k, 2])
    return iterations, status, history


@njit(cache=True)
def fabrik_free(q0, target, normal, arrays, config, q_out, history):
    """:func:`fabrik_kernel` in free space (the paper's passes), the arrays of no scene made
    here (:func:`~hretr_bench.solvers._avoid_kernel.no_obstacles`): a call from Python
    passes no scene, whose nested arrays cost the dispatcher more than the rest together."""
    obstacles = no_obstacles(arrays.twist_R.shape[0])
    return fabrik_kernel(q0, target, normal, arrays, config, obstacles, q_out, history)


@njit(cache=True, nogil=True)
def fabrik_batch(
    q0s, positions, normals, arrays, config, obstacles, chain, q_out, iterations, codes
):
    """:func:`fabrik_kernel` over N targets in order; with ``chain`` each target after the
    first starts from the previous answer (a path), otherwise from its row of ``q0s``.
    ``normals`` is (N, 3) (ignored without normals); ``q_out`` (N, 2n), ``iterations`` and
    ``codes`` (N,) receive the answers."""
    history = np.empty(min(config.max_iter, HISTORY_START))
    workspace = _workspace(arrays.twist_R.shape[0])
    for i in range(positions.shape[0]):
        start = q_out[i - 1] if chain and i > 0 else q0s[i]
        it, code, history = fabrik_kernel(
            start,
            positions[i],
            normals[i],
            arrays,
            config,
            obstacles,
            q_out[i],
            history,
            workspace,
        )
        iterations[i] = it
        codes[i] = code
