"""The margin polish: null-space steps that raise an answer's smallest normalised margin
while its tip and normal stay on the target (``fabrik``'s and ``fabrik-plus``'s
``polish="margin"``), compiled (numba).

The trunk has 12 joint DOF for a 5-D task (3-D without a normal), so a converged answer
can move in the 7-D (9-D) null space of the task Jacobian J without leaving the target.
Each polish step, from an answer within tolerance:

1. the ascent direction g: the gradient of the soft minimum of the normalised margins
   m_i (:func:`hretr_bench.margins.normalised_margins`, the ranks' quantity of
   :func:`hretr_bench.solutions`), f = m_min - log(sum_i exp(-beta (m_i - m_min))) / beta,
   by forward differences of the compiled evaluator, which evaluates again only the
   modules a joint moves (:func:`hretr_bench.margins.normalised_margins_from`), and of the
   sum only their terms;
2. its null-space part d = g - J^T (J J^T + mu I)^-1 J g, scaled to the step length
   (the largest joint change, [rad]);
3. back onto the target: Gauss-Newton corrections q <- q + J^T (J J^T + mu I)^-1 e
   (the least-norm step that cancels the linearised task error e) until the tip and the
   normal are within tolerance;
4. the step is kept only if it is within tolerance and its smallest normalised margin is
   larger than before; a kept step doubles the step length (up to the first), a refused
   one halves it, and the polish ends below ``min_step`` or after ``max_iter`` tries.

So the polished answer never has a smaller worst margin than the answer it started from,
and its tip and normal are within the tolerances the solve was asked for; the framework
judges it as every answer. Every try counts as a polish iteration, reported apart from
the solver's own (``info["polish_iterations"]``).

The task error and Jacobian are DLS's (:func:`hretr_bench.core.task`),
the margins the judge's chain (:mod:`hretr_bench.margins`). No BLAS: the small solves are
:mod:`~hretr_bench.solvers._linalg`'s, in a fixed order.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import Aim, chain_work, module_terms, task, task_work
from hretr_bench.margins import evaluator, normalised_margins_from
from hretr_bench.parameters import MARGINS_PER_MODULE
from hretr_bench.solvers._linalg import cholesky, cholesky_substitute

# The polish's settings, by name (numba reads a named tuple's fields by name).
PolishConfig = namedtuple(
    "PolishConfig",
    (
        "has_normal",  # bool: the target has a normal (a 5-D task, else 3-D)
        "tol",  # position tolerance [m]
        "normal_tol",  # normal tolerance [rad]
        "max_iter",  # tries at most
        "step",  # first (and largest) step: the largest joint change [rad]
        "min_step",  # the polish ends when the step has shrunk below this [rad]
        "sharpness",  # beta of the soft minimum
        "corrections",  # Gauss-Newton corrections back onto the target per try
    ),
)
MIN_STEP_RAD = 1e-3
SHARPNESS = 40.0
CORRECTIONS = 4
_FD_STEP = 1e-7  # forward-difference step of the gradient [rad]
_MU = 1e-12  # regularisation of J J^T [m^2]


@njit(cache=True)
def _min_norm_step(J, r, JJ, y, out):
    """out = J^T (J J^T + mu I)^-1 r: the least-norm dq with J dq = r (J (m, nq));
    False where the factorisation fails."""
    m, nq = J.shape
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for c in range(nq):
                s += J[i, c] * J[j, c]
            JJ[i, j] = s
            JJ[j, i] = s
        JJ[i, i] += _MU
        y[i] = r[i]
    if not cholesky(JJ, JJ):
        return False
    cholesky_substitute(JJ, y)
    for c in range(nq):
        s = 0.0
        for i in range(m):
            s += J[i, c] * y[i]
        out[c] = s
    return True


@njit(cache=True)
def polish_kernel(q0, aim, arrays, config, q_out):
    """Polish the answer q0 (module docstring) to the target ``aim``
    (:data:`hretr_bench.core.Aim`) into ``q_out``, on the robot's ``arrays``. Returns
    (tries, kept steps, worst normalised margin before, after); q0 itself where it is not
    within tolerance."""
    beta = config.sharpness
    tol, normal_tol = config.tol, config.normal_tol
    nq = q0.shape[0]
    n = arrays.params.shape[0]
    m_rows = 5 if aim.has_normal else 3
    size = MARGINS_PER_MODULE * n
    m, m_fd, m_try = np.empty(size), np.empty(size), np.empty(size)
    work, work_try = chain_work(n), chain_work(n)
    sums = np.empty(n)
    tw = task_work(aim.has_normal, nq)
    e, J = tw.e, tw.J
    JJ, y = np.empty((m_rows, m_rows)), np.empty(m_rows)
    g, Jg, dq = np.empty(nq), np.empty(m_rows), np.empty(nq)
    q, q_try = q0.copy(), np.empty(nq)
    q_out[:] = q0
    worst = normalised_margins_from(q, arrays, m, 0, work, True)
    before = worst
    pos, ang = task(q, aim, arrays, tw)
    if not (pos <= tol and ang <= normal_tol) or not math.isfinite(worst):
        return 0, 0, before, worst
    step = config.step
    tries, kept = 0, 0
    fresh = True  # the gradient is q's
    while tries < config.max_iter and step >= config.min_step:
        if fresh:
            # forward differences of the soft minimum f = worst - log(S) / beta, S the sum
            # of the terms: a module's change of S is its new terms less its old
            total = 0.0
            for k in range(n):
                sums[k] = module_terms(m, k, n, worst, beta)
                total += sums[k]
            q_try[:] = q
            for j in range(nq):
                k = j // 2
                q_try[j] += _FD_STEP
                m_fd[:] = m
                normalised_margins_from(q_try, arrays, m_fd, k, work, False)
                change = 0.0
                for kk in range(k, n if arrays.paper_frames else k + 1):  # the modules moved
                    change += module_terms(m_fd, kk, n, worst, beta) - sums[kk]
                g[j] = -math.log1p(change / total) / (beta * _FD_STEP)
                q_try[j] = q[j]
            for i in range(m_rows):  # J g
                s = 0.0
                for c in range(nq):
                    s += J[i, c] * g[c]
                Jg[i] = s
            if not _min_norm_step(J, Jg, JJ, y, dq):
                break
            biggest = 0.0
            for c in range(nq):
                g[c] -= dq[c]  # the null-space part
                biggest = max(biggest, abs(g[c]))
            if not biggest > 0.0:
                break
            for c in range(nq):
                g[c] /= biggest
            fresh = False
        tries += 1
        for c in range(nq):
            q_try[c] = q[c] + step * g[c]
        ok = False
        for _ in range(config.corrections + 1):
            pos, ang = task(q_try, aim, arrays, tw)
            if pos <= tol and ang <= normal_tol:
                ok = True
                break
            if not _min_norm_step(J, e, JJ, y, dq):
                break
            for c in range(nq):
                q_try[c] += dq[c]
        if ok:
            w_try = normalised_margins_from(q_try, arrays, m_try, 0, work_try, True)
            ok = w_try > worst
        if ok:
            q[:] = q_try
            m[:] = m_try
            work.below[:] = work_try.below
            worst = w_try
            kept += 1
            fresh = True
            step = min(2.0 * step, config.step)
        else:
            step /= 2.0
    if kept:
        q_out[:] = q
    return tries, kept, before, worst


@njit(cache=True, nogil=True)
def polish_many(Q, P, N, arrays, config, todo):
    """:func:`polish_kernel` on each row i of Q (in place) with ``todo[i]``, to the target
    (P[i], N[i]; the normal rows weighted by the last link, as DLS weighs them)."""
    q_out = np.empty(Q.shape[1])
    weight = arrays.link_lengths[-1]
    for i in range(Q.shape[0]):
        if todo[i]:
            polish_kernel(Q[i], Aim(P[i], N[i], config.has_normal, weight), arrays, config, q_out)
            Q[i, :] = q_out


def config_of(
    has_normal: bool, tol: float, normal_tol: float, max_iter: int, step: float
) -> PolishConfig:
    """The polish's settings for a task (with a normal or not) and its tolerances."""
    return PolishConfig(
        has_normal=has_normal,
        tol=tol,
        normal_tol=normal_tol,
        max_iter=max_iter,
        step=step,
        min_step=min(MIN_STEP_RAD, step),
        sharpness=SHARPNESS,
        corrections=CORRECTIONS,
    )


_ZERO3 = np.zeros(3)


def polish_answer(problem, q: np.ndarray, max_iter: int, step: float) -> tuple[np.ndarray, dict]:
    """Polish one converged answer of ``problem``: (the polished q, its ``info`` entries:
    ``polish``, ``polish_iterations``, ``polish_steps``, ``polish_margin_before`` and
    ``polish_margin_after``, the worst normalised margins)."""
    robot = problem.robot
    normal = problem.target.normal
    out = np.empty(robot.nq)
    aim = Aim(
        np.asarray(problem.target.position, dtype=float),
        _ZERO3 if normal is None else np.asarray(normal, dtype=float),
        normal is not None,
        float(robot.link_lengths_m[-1]),
    )
    config = config_of(normal is not None, problem.tol_m, problem.normal_tol_rad, max_iter, step)
    tries, kept, before, after = polish_kernel(
        np.ascontiguousarray(q, dtype=float), aim, robot.arrays, config, out
    )
    if robot.added_limits and kept:
        # its steps raise the mechanism's margins; a limit added to the robot it does not
        # see: an answer that now breaks one is not kept
        worst = evaluator(robot)
        if worst(out) < 0.0 <= worst(np.asarray(q, dtype=float)):
            out, kept, after = np.array(q, dtype=float), 0, before
    info = {
        "polish": "margin",
        "polish_iterations": int(tries),
        "polish_steps": int(kept),
        "polish_margin_before": float(before),
        "polish_margin_after": float(after),
    }
    return out, info
