"""The damped-least-squares loop, compiled (numba): :mod:`hretr_bench.solvers.dls`'s
iteration with the chain's FK and Jacobian written out.

The chain is the robot's own (``Robot.forward``), walked by
:func:`hretr_bench.core.frames_and_points`: F_k = F_(k-1) Rz(twist_k) Ry(phi_y) Rx(phi_x),
P_1 = d_1 e_z and P_(k+1) = P_k + d_(k+1) z(F_k); the tip is P_n and the end normal
z(F_n). Module k's two joints sit at P_k, about the y axis of F_(k-1) Rz(twist_k) and then
the x axis of that frame turned by Ry(phi_y), so that a joint of axis a at P moves the tip
by a x (P_n - P) and turns the normal by a (the world-aligned frame Jacobian Pinocchio
gives). The limit projection is :func:`hretr_bench.solvers.admissible.project_modules`, the
same compiled function the Python loop calls. ``tests/test_dls.py`` holds the kernel equal
to that loop (statuses, iterations and q to round-off).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import frames_and_points
from hretr_bench.solvers._codes import CONVERGED, MAX_ITERATIONS, STALLED
from hretr_bench.solvers._linalg import damped_normal_solve, dot
from hretr_bench.solvers.admissible import project_modules

# The settings the loop takes, by name (a named tuple: numba reads its fields by name).
DlsConfig = namedtuple(
    "DlsConfig",
    (
        "has_normal",  # bool: the target has a normal (a 5-D task, else 3-D)
        "w",  # the normal rows' weight [m]
        "constrained",  # project each step onto the limits
        "tol",  # position tolerance [m]
        "normal_tol",  # normal tolerance [rad]
        "max_iter",  # iteration cap
        "damping",  # weight of ||e||^2 in lambda [1/m^2]
        "damping_bias",  # smallest lambda
        "max_step",  # largest change of one joint in one step [rad]
        "stall_iterations",  # rejected steps in a row before "stalled"
        "rounds",  # refinements of the limit projection
    ),
)


@njit(cache=True)
def _task(q, p_t, n_t, has_normal, w, twist_R, d, e, J, T):
    """Task error ``e`` (3 or 5) and Jacobian ``J`` at q, the normal basis ``T`` (2, 3);
    returns (tip position error [m], normal error [rad])."""
    n = twist_R.shape[0]
    nq = 2 * n
    Bs, Fs, P = np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n + 1, 3))
    frames_and_points(q, twist_R, d, Bs, Fs, P)
    tip, normal = P[n], Fs[n - 1, :, 2]
    for i in range(3):
        e[i] = p_t[i] - tip[i]
    # module k's joints at P_(k+1): about the y axis of B_k, then the x axis of B_k Ry,
    # which Rx keeps: F_k's
    for j in range(nq):
        k = j // 2
        if j % 2 == 0:
            a0, a1, a2 = Bs[k, 0, 1], Bs[k, 1, 1], Bs[k, 2, 1]
        else:
            a0, a1, a2 = Fs[k, 0, 0], Fs[k, 1, 0], Fs[k, 2, 0]
        r0 = tip[0] - P[k + 1, 0]
        r1 = tip[1] - P[k + 1, 1]
        r2 = tip[2] - P[k + 1, 2]
        J[0, j] = a1 * r2 - a2 * r1
        J[1, j] = a2 * r0 - a0 * r2
        J[2, j] = a0 * r1 - a1 * r0
    pos_err = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    if not has_normal:
        return pos_err, 0.0
    # the rotation vector taking the normal onto the target's (dls._Task.errors)
    ax0 = normal[1] * n_t[2] - normal[2] * n_t[1]
    ax1 = normal[2] * n_t[0] - normal[0] * n_t[2]
    ax2 = normal[0] * n_t[1] - normal[1] * n_t[0]
    s = math.sqrt(ax0 * ax0 + ax1 * ax1 + ax2 * ax2)
    angle = math.atan2(s, normal[0] * n_t[0] + normal[1] * n_t[1] + normal[2] * n_t[2])
    # geometry.tangent_basis(normal)
    if abs(normal[0]) < 0.9:
        h0, h1, h2 = 1.0, 0.0, 0.0
    else:
        h0, h1, h2 = 0.0, 1.0, 0.0
    t0 = normal[1] * h2 - normal[2] * h1
    t1 = normal[2] * h0 - normal[0] * h2
    t2 = normal[0] * h1 - normal[1] * h0
    norm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    T[0, 0], T[0, 1], T[0, 2] = t0 / norm, t1 / norm, t2 / norm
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
            k = j // 2
            if j % 2 == 0:
                a0, a1, a2 = Bs[k, 0, 1], Bs[k, 1, 1], Bs[k, 2, 1]
            else:
                a0, a1, a2 = Fs[k, 0, 0], Fs[k, 1, 0], Fs[k, 2, 0]
            J[3 + i, j] = w * (T[i, 0] * a0 + T[i, 1] * a1 + T[i, 2] * a2)
    return pos_err, angle


@njit(cache=True)
def dls_kernel(q0, p_t, n_t, twist_R, d, params, config, q_out, history):
    """The loop of ``dls.dls_solve_problem`` with the settings ``config`` (a
    :data:`DlsConfig`); writes the answer to ``q_out`` and the tip error of each iteration
    to ``history`` (max_iter,). Returns (iterations, status code of
    :mod:`hretr_bench.solvers._codes`)."""
    has_normal, w, constrained = config.has_normal, config.w, config.constrained
    tol, normal_tol, max_iter = config.tol, config.normal_tol, config.max_iter
    damping, damping_bias, max_step = config.damping, config.damping_bias, config.max_step
    stall_iterations, rounds = config.stall_iterations, config.rounds
    nq = q0.shape[0]
    m = 5 if has_normal else 3
    q = q0.copy()
    q_try = np.empty(nq)
    if constrained:  # a start past a limit: its modules moved back to admissible
        project_modules(q0, np.zeros(nq), twist_R, params, rounds, q)
    e, e_try = np.empty(m), np.empty(m)
    J, J_try = np.empty((m, nq)), np.empty((m, nq))
    T, T_try = np.zeros((2, 3)), np.zeros((2, 3))
    pos_err, n_err = _task(q, p_t, n_t, has_normal, w, twist_R, d, e, J, T)
    cost = dot(e, e)
    count = 0
    status = MAX_ITERATIONS
    scale, since_best = 1.0, 0
    raw, dq, A = np.empty(nq), np.empty(nq), np.empty((nq, nq))
    pos_try, n_try = pos_err, n_err
    if pos_err <= tol and n_err <= normal_tol:
        status = CONVERGED
    else:
        for _ in range(max_iter):
            lam = scale * (damping * cost + damping_bias)
            # (J^T J + lam I) dq = J^T e, factorised in a fixed order (no BLAS: _linalg)
            cost_try = math.inf  # a failed factorisation is a rejected step
            if damped_normal_solve(J, e, lam, A, dq):
                biggest = 0.0
                for i in range(nq):
                    biggest = max(biggest, abs(dq[i]))
                if biggest > max_step:
                    f = max_step / biggest
                    for i in range(nq):
                        dq[i] *= f
                for i in range(nq):
                    raw[i] = q[i] + dq[i]  # pin.integrate of revolute joints
                if constrained:
                    project_modules(raw, q, twist_R, params, rounds, q_try)
                else:
                    q_try[:] = raw
                pos_try, n_try = _task(
                    q_try, p_t, n_t, has_normal, w, twist_R, d, e_try, J_try, T_try
                )
                cost_try = dot(e_try, e_try)
            if cost_try < cost:
                q[:], e[:], J[:, :], T[:, :] = q_try, e_try, J_try, T_try
                cost, pos_err, n_err = cost_try, pos_try, n_try
                scale = max(scale / 10.0, 1.0)
                since_best = 0
            else:
                scale *= 10.0
                since_best += 1
            history[count] = pos_err
            count += 1
            if pos_err <= tol and n_err <= normal_tol:
                status = CONVERGED
                break
            if since_best >= stall_iterations:
                status = STALLED
                break
    q_out[:] = q
    return count, status
