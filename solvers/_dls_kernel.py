"""The damped-least-squares loop, compiled (numba): :mod:`hretr_bench.solvers.dls`'s
iteration, on the chain's task of :mod:`hretr_bench.core` (:func:`~hretr_bench.core.task`:
the tip's and the normal's errors and their Jacobian, the world-aligned frame Jacobian
Pinocchio gives, written out on the robot's own chain).

The limit projection is :func:`hretr_bench.solvers.admissible.project_modules`, the same
compiled function the Python loop calls. ``tests/test_dls.py`` holds the kernel equal to that
loop (statuses, iterations and q to round-off).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import task, task_work
from hretr_bench.solvers._codes import CONVERGED, MAX_ITERATIONS, STALLED
from hretr_bench.solvers._linalg import damped_normal_solve, dot
from hretr_bench.solvers.admissible import project_modules

# The settings the loop takes, by name (a named tuple: numba reads its fields by name).
DlsConfig = namedtuple(
    "DlsConfig",
    (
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
def dls_kernel(q0, aim, arrays, config, q_out, history):
    """The loop of ``dls.dls_solve_problem`` towards ``aim`` (:data:`hretr_bench.core.Aim`)
    with the settings ``config`` (a :data:`DlsConfig`), on the robot's ``arrays``
    (``Robot.arrays``); writes the answer to ``q_out`` and the tip error of each iteration
    to ``history`` (max_iter,). Returns (iterations, status code of
    :mod:`hretr_bench.solvers._codes`)."""
    constrained = config.constrained
    tol, normal_tol, max_iter = config.tol, config.normal_tol, config.max_iter
    damping, damping_bias, max_step = config.damping, config.damping_bias, config.max_step
    stall_iterations, rounds = config.stall_iterations, config.rounds
    nq = q0.shape[0]
    q = q0.copy()
    q_try = np.empty(nq)
    if constrained:  # a start past a limit: its modules moved back to admissible
        project_modules(q0, np.zeros(nq), arrays, rounds, q)
    work, trial = task_work(aim.has_normal, nq), task_work(aim.has_normal, nq)
    pos_err, n_err = task(q, aim, arrays, work)
    cost = dot(work.e, work.e)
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
            if damped_normal_solve(work.J, work.e, lam, A, dq):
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
                    project_modules(raw, q, arrays, rounds, q_try)
                else:
                    q_try[:] = raw
                pos_try, n_try = task(q_try, aim, arrays, trial)
                cost_try = dot(trial.e, trial.e)
            if cost_try < cost:
                q[:] = q_try
                work.e[:], work.J[:, :], work.T[:, :] = trial.e, trial.J, trial.T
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
