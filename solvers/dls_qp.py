"""Damped least squares as a QP: a Levenberg-Marquardt step that slides along the limits.

Plain DLS (:mod:`~hretr_bench.solvers.dls`) takes the unconstrained step and projects it
back onto the limits, so that a step pointing into a limit stops there: the iteration sticks
at the first limit it meets. Here the step itself knows the limits, as the per-step QPs of
pink, mink and placo do. Each iteration solves the small dense QP::

    minimise    1/2 dq^T (J^T J + lambda I) dq - (J^T e)^T dq
    subject to  max(gain (lb - g), lb - g) <= G dq <= min(gain (ub - g), ub - g)
                max(-max_step, lb_q - q) <= dq <= min(max_step, ub_q - q)

for the task error e and Jacobian J of :mod:`~hretr_bench.solvers.dls` (the tip position and
the normal's two degrees of freedom, the normal rows weighted by the last link), the same
damping (Sugihara 2011: lambda = damping ||e||^2 + bias, scaled by 10 on a rejected step and
back on an accepted one), and every limit the robot holds as a linearised row: g(q) the
limits' rows of the shared NLP (:func:`hretr_bench.solvers._nlp.build_nlp`, ``robot.limits``:
the mechanism's U-joint cone, Eq. 15; leg stroke, Eq. 14; leg U joints, Eq. 20-23; spherical
joints, Eq. 24-25; then any limit added to the robot) and G their Jacobian, both exact, from
CasADi. ``gain`` < 1 lets one step close at
most that share of a limit's margin, so that the rows' curvature cannot carry the step past
it. The QP is solved by DAQP (Arnström et al. 2022, pink's default), called through its own
package (15 us a call here, against 550 us through CasADi's ``conic`` interface).

A step is accepted when it lowers ||e||^2 and the trial configuration keeps every limit, by
the judge's own measure (:func:`hretr_bench.margins.evaluator`); a trial past one of the
mechanism's limits is first projected back onto it, module by module; otherwise, or when
the QP fails, it is rejected and the damping grows. A start past a limit is first moved back
module by module (:func:`hretr_bench.solvers.admissible.project_modules`, as plain DLS does), so
that every iterate is admissible and the step dq = 0 always satisfies the QP.

**Among obstacles** (``solve(..., scene=)``), every (body, obstacle) pair that the distance
core (:mod:`hretr_bench.distance`, exact and compiled) finds within the safety distance plus
``activation_m`` is a row ``d + G dq >= safety + 2 CLEARANCE_AIM_M``, d its signed distance
and G its gradient, closing at most ``limit_gain`` of the margin left (the velocity damper
of mink's ``CollisionAvoidanceLimit`` and placo) and, where the pair overlaps, undoing that
share of the overlap (and at least 1 mm of it). The clearance rows share one elastic slack
sigma >= 0, priced ``elastic_penalty`` sigma in the QP's cost, wherever the QP with them
hard has no step: from a colliding start, where the rows conflict with each other or with
the mechanism's, it takes the step that leaves the obstacles fastest within the limits. A trial
is measured by the core too (no coal in the loop): it must keep every body at least the
safety distance plus ``CLEARANCE_AIM_M`` from every obstacle, or, while the iterate is still
in collision, leave the obstacles further than it did. coal judges the answer.
``constraints=False`` drops the mechanism's rows, never the scene's.

Its products are elementwise and summed in order (:func:`hretr_bench.geometry.matmul`), the
rows come from CasADi's virtual machine and the QP from DAQP's C code: no BLAS, so that the
answers are the same bits on every x86-64 CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hretr_bench.collision import CLEARANCE_AIM_M, split_clearance
from hretr_bench.core import aim_of, make_task_work, task
from hretr_bench.margins import evaluator
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput, Status
from hretr_bench.solvers._linalg import damped_normal_equations, dot
from hretr_bench.solvers._shared import PROJECTION_ROUNDS
from hretr_bench.solvers.admissible import project_modules
from hretr_bench.solvers.dls import check_damped_step
from hretr_bench.validation import (
    InputError,
    as_choice,
    as_in_range,
    as_non_negative,
    as_positive,
)

QP_SOLVERS = ("daqp", "casadi-daqp")  # DlsQpSettings.qp_solver
_INF = 1e30  # DAQP's infinity
# A row violated by more than this [m or rad] is one the iterate has not yet left (a start
# in collision), not round-off at a limit: the QP undoes a share of it each step.
_RECOVER = 1e-9
_RECOVER_STEP = 1e-3  # ... and undoes at least this much of it [m], or all that is left


def check_available() -> None:
    """Raise ``RuntimeError`` naming what to install if DAQP is missing (CasADi, which the
    registry also requires, it checks before importing this module)."""
    try:
        import daqp  # noqa: F401, PLC0415
    except ImportError:
        raise RuntimeError(
            "dls-qp needs the daqp package, which is not installed; install it with: "
            "pip install daqp"
        ) from None


@dataclass(frozen=True)
class DlsQpSettings:
    """Settings of the QP-step damped least squares.

    Attributes:
        damping: Weight of ||e||^2 in the damping lambda [1/m^2] (as plain DLS).
        damping_bias: Smallest damping [-].
        normal_weight_m: Length that turns the normal error [rad] into metres; None: the
            last link length.
        max_step_rad: Largest change of one joint in one step [rad] (a bound of the QP).
        limit_gain: Share of a limit's margin one step may close (0, 1]; measured in
            ``results/README.md`` ("The optimisation baselines": 0.5 against 1.0 and 0.25).
        stall_iterations: Stop with ``stalled`` after this many rejected steps in a row.
        projection_rounds: Refinements of the projection of a step the rows' curvature
            carried past a limit (as plain DLS's).
        qp_solver: ``"daqp"``: DAQP through its own package; ``"casadi-daqp"``: the same
            solver through CasADi's ``conic`` interface (slower; for comparison; not with
            a scene, whose rows change in number from step to step).
        activation_m: With a scene, the (body, obstacle) pairs nearer than the safety
            distance plus this [m] get a clearance row in a step's QP (the distance
            core's distance and gradient, :class:`hretr_bench.distance.SceneCore`).
        elastic_penalty: The price of the clearance rows' shared slack [1/m] in the QP's
            cost: large, so that the rows hold wherever they can.
    """

    damping: float = 1.0
    damping_bias: float = 1e-9
    normal_weight_m: float | None = None
    max_step_rad: float = 0.3
    limit_gain: float = 0.5
    stall_iterations: int = 30
    projection_rounds: int = PROJECTION_ROUNDS
    qp_solver: str = "daqp"
    activation_m: float = 0.05
    elastic_penalty: float = 1e3

    def __post_init__(self) -> None:
        check_damped_step(self)
        object.__setattr__(self, "activation_m", as_non_negative("activation_m", self.activation_m))
        object.__setattr__(
            self, "elastic_penalty", as_positive("elastic_penalty", self.elastic_penalty)
        )
        object.__setattr__(self, "limit_gain", as_in_range("limit_gain", self.limit_gain, 0, 1))
        as_choice("qp_solver", self.qp_solver, QP_SOLVERS)

    @classmethod
    def from_options(cls, **options) -> DlsQpSettings:
        return settings_from_options(cls, "dls-qp", options)


class _Rows:
    """The mechanical rows g(q) and their Jacobian G(q) (m, nq), from CasADi."""

    def __init__(self, robot) -> None:
        import casadi as ca  # noqa: PLC0415

        from hretr_bench.solvers._nlp import BufferedFunction, build_nlp  # noqa: PLC0415

        nlp = build_nlp(robot, with_normal=False, constraints=True, backoff=0.0)
        rows = nlp.g[nlp.n_task :]
        self.lower = np.maximum(nlp.lbg[nlp.n_task :], -_INF)  # DAQP's infinities
        self.upper = np.minimum(nlp.ubg[nlp.n_task :], _INF)
        self.lower_q, self.upper_q = nlp.lbx, nlp.ubx
        self.m, self.nq = rows.numel(), robot.nq
        self.function = BufferedFunction(
            "hretr_limit_rows", [nlp.q], [rows, ca.jacobian(rows, nlp.q)]
        )

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g (m,), G (m, nq)) at q, row-major as DAQP reads it."""
        g, G = self.function(q)
        return g, G


class _SceneRows:
    """The mechanism's rows (and any other limit's) of :class:`_Rows` (None without the
    limits: ``constraints=False``), then a scene's clearance rows from the distance core
    for the pairs within the activation distance (``distance >= safety + 2 aim``), their
    number changing with q: ``lower``, ``upper`` and ``n_clear`` are those of the last
    call. The clearance rows share one slack: the QP's last variable."""

    def __init__(self, rows: _Rows | None, core, settings, nq: int) -> None:
        self.rows, self.core = rows, core
        self.activation = core.safety_m + settings.activation_m
        self.target = core.safety_m + 2.0 * CLEARANCE_AIM_M
        self.lower_q = rows.lower_q if rows is not None else np.full(nq, -_INF)
        self.upper_q = rows.upper_q if rows is not None else np.full(nq, _INF)
        self._lower = rows.lower if rows is not None else np.zeros(0)
        self._upper = rows.upper if rows is not None else np.zeros(0)
        self._empty = (np.zeros(0), np.zeros((0, nq)))
        self.lower, self.upper, self.n_clear = self._lower, self._upper, 0

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, G = self.rows(q) if self.rows is not None else self._empty
        _, d, G_c, _ = self.core.near(q, self.activation)
        m = d.size
        self.n_clear = m
        self.lower = np.concatenate([self._lower, np.full(m, self.target)])
        self.upper = np.concatenate([self._upper, np.full(m, _INF)])
        return np.concatenate([g, d]), np.ascontiguousarray(np.vstack([G, G_c]))


@njit(cache=True)
def _qp_bounds(q, lower_q, upper_q, step, g, lower_g, upper_g, gain, lower, upper):
    """The QP's bounds, DAQP's way (the nq simple bounds on dq, then the rows'), into
    ``lower`` and ``upper``: each joint within its bounds and ``step``, each row's change
    closing at most ``gain`` of its margin (the velocity damper of mink and placo), and
    undoing ``gain`` of a violation larger than ``_RECOVER`` (a start in collision: the
    step moves out by that share, and at least ``_RECOVER_STEP`` of it, so that it ends
    outside rather than tending to the limit), all of a smaller one (round-off)."""
    nq = q.shape[0]
    for j in range(nq):
        lower[j] = max(-step, lower_q[j] - q[j])
        upper[j] = min(step, upper_q[j] - q[j])
    for i in range(g.shape[0]):
        low, high = lower_g[i] - g[i], upper_g[i] - g[i]
        low = max(gain * low, min(low, _RECOVER_STEP)) if low > _RECOVER else max(gain * low, low)
        high = (
            min(gain * high, max(high, -_RECOVER_STEP))
            if high < -_RECOVER
            else min(gain * high, high)
        )
        lower[nq + i] = low if lower_g[i] > -_INF else -_INF
        upper[nq + i] = high if upper_g[i] < _INF else _INF


def _qp_daqp(H, f, A, lower, upper):
    """DAQP's answer dq of the QP, or None where it reports no optimum."""
    import daqp  # noqa: PLC0415

    sense = np.zeros(upper.size, dtype=np.int32)
    x, _, flag, _ = daqp.solve(H, f, A, upper, lower, sense)
    return x if flag > 0 else None


def _elastic_qp(H, f, A, lower, upper, n_clear: int, penalty: float):
    """The QP with one slack sigma >= 0 added to its last ``n_clear`` rows (a scene's
    clearance, ``row + sigma >= bound``), priced ``penalty`` sigma (and 1e-6 sigma^2, for
    DAQP's positive definite Hessian): its answer dq (without sigma), or None. Solved
    where the QP with the rows hard has no step."""
    nq = H.shape[0]
    m = A.shape[0]
    He = np.zeros((nq + 1, nq + 1))
    He[:nq, :nq] = H
    He[nq, nq] = 1e-6
    fe = np.append(f, penalty)
    Ae = np.zeros((m, nq + 1))
    Ae[:, :nq] = A
    Ae[m - n_clear :, nq] = 1.0
    lo = np.concatenate([lower[:nq], [0.0], lower[nq:]])  # DAQP: the simple bounds first
    hi = np.concatenate([upper[:nq], [_INF], upper[nq:]])
    x = _qp_daqp(He, fe, Ae, lo, hi)
    return None if x is None else x[:nq]


class _CasadiQp:
    """The same QP through CasADi's ``conic`` interface to DAQP."""

    def __init__(self, nq: int, m: int) -> None:
        import casadi as ca  # noqa: PLC0415

        spec = {"h": ca.Sparsity.dense(nq, nq), "a": ca.Sparsity.dense(m, nq)}
        self.solver = ca.conic("hretr_dls_qp", "daqp", spec, {"error_on_fail": False})
        self.nq = nq

    def __call__(self, H, f, A, lower, upper):
        nq = self.nq
        out = self.solver(
            h=H, g=f, a=A, lbx=lower[:nq], ubx=upper[:nq], lba=lower[nq:], uba=upper[nq:]
        )
        return np.array(out["x"]).ravel() if self.solver.stats()["success"] else None


def dls_qp_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with the QP-step damped least squares of the module docstring.

    Returns the last accepted configuration, the iterations (accepted and rejected steps),
    the tip error after each, and in ``info`` the QPs that failed (``qp_failures``, each a
    rejected step), the steps projected back onto a limit and the steps that left a
    start's collision or broken added limit (``recovery_steps``).
    """
    return _solve(problem, DlsQpSettings.from_options(**options), until_clear=False)


def leave_collision(problem: Problem, **options) -> SolverOutput:
    """dls-qp's steps from the problem's start until the iterate keeps every limit the
    robot holds (a scene's clearance, a limit a user added) and the mechanism's (the start
    projected onto them module by module), towards the target all the while: the start
    projection of a solver that keeps them from there (``sqp``). Its status is
    ``converged`` once the iterate keeps them (the target need not be reached), else the
    reason it stopped."""
    return _solve(problem, DlsQpSettings.from_options(**options), until_clear=True)


def _solve(problem: Problem, settings: DlsQpSettings, until_clear: bool) -> SolverOutput:
    """The iteration of :func:`dls_qp_solve_problem`; with ``until_clear`` it stops as
    soon as the iterate keeps every limit (:func:`leave_collision`)."""
    robot, constrained = problem.robot, problem.constraints
    # every limit but a scene's clearance, as the judge measures them; the clearance's
    # rows and measure come from the distance core
    free, clearance = split_clearance(robot)
    worst = evaluator(free)
    rows = free.memo(("dls-qp", "rows"), lambda: _Rows(free)) if constrained else None
    core = None
    if clearance is not None:
        if settings.qp_solver != "daqp":
            raise InputError("dls-qp: a scene needs qp_solver='daqp'")
        core = clearance.core(robot)
        rows = _SceneRows(rows, core, settings, robot.nq)
    has_rows = rows is not None
    if settings.qp_solver == "daqp":
        qp = _qp_daqp
    else:
        m = rows.m if constrained else 0
        qp = robot.memo(("dls-qp", "casadi-qp", m), lambda: _CasadiQp(robot.nq, m))
    aim, shift = aim_of(problem, settings.normal_weight_m)
    arrays, nq, rounds = robot.arrays, robot.nq, settings.projection_rounds
    tol, normal_tol = problem.tol_m, problem.normal_tol_rad
    gain, step = settings.limit_gain, settings.max_step_rad
    added = constrained and bool(free.added_limits)
    clear_at = 0.0 if core is None else core.safety_m + CLEARANCE_AIM_M

    def clear_margin(x) -> float:
        """< 0 where a body of x is nearer an obstacle than the safety distance and the
        aim, by the distance core; else 0."""
        return min(core.least(x, clear_at) - clear_at, 0.0)

    q = np.array(problem.q0, dtype=float)
    if constrained:  # a start past a limit: its modules moved back to admissible
        q = np.empty(nq)
        project_modules(problem.q0, np.zeros(nq), arrays, rounds, q)
    if has_rows:
        lower_q, upper_q = rows.lower_q, rows.upper_q
    else:
        lower_q, upper_q = np.full(nq, -_INF), np.full(nq, _INF)
    # < 0: a start past a limit added to the robot or in collision, whose margin the steps
    # raise first, each accepted as it raises it (its rows undo a share of the violation)
    outside = min(worst(q), 0.0) if added else 0.0
    if core is not None:
        outside = min(outside, clear_margin(q))
    recovery_steps = 0
    # the task's aim and work arrays (e, J, T) as plain tuples, which task() reads by
    # position and the dispatcher types faster
    work, trial = (tuple(make_task_work(aim.has_normal, nq)) for _ in range(2))
    aim = tuple(aim)
    pos_err, n_err = task(q, aim, arrays, work)
    cost = dot(work[0], work[0])
    history: list[float] = []
    status = Status.MAX_ITERATIONS
    scale, rejected, qp_failures, projected = 1.0, 0, 0, 0
    g, G = rows(q) if has_rows else (np.zeros(0), np.zeros((0, nq)))
    lower_g, upper_g = (rows.lower, rows.upper) if has_rows else (np.zeros(0), np.zeros(0))
    n_clear = 0 if core is None else rows.n_clear
    H, f = np.empty((nq, nq)), np.empty(nq)
    lower, upper = np.empty(nq + g.size), np.empty(nq + g.size)
    if outside == 0.0 and (until_clear or (pos_err <= tol and n_err <= normal_tol)):
        status = Status.CONVERGED
    else:
        for _ in range(problem.max_iter):
            lam = scale * (settings.damping * cost + settings.damping_bias)
            damped_normal_equations(work[1], work[0], lam, H, f)  # H = J^T J + lam I, f = J^T e
            _qp_bounds(q, lower_q, upper_q, step, g, lower_g, upper_g, gain, lower, upper)
            dq = qp(H, -f, G, lower, upper)
            if dq is None and n_clear:  # the clearance rows elastic: a step all the same
                dq = _elastic_qp(H, -f, G, lower, upper, n_clear, settings.elastic_penalty)
            cost_try = math.inf
            if dq is None:
                qp_failures += 1
            else:
                q_try = q + dq  # pin.integrate of revolute joints
                w_try = worst(q_try) if constrained else 0.0
                if w_try < 0.0:
                    # the rows' curvature carried the step past a limit: each module that
                    # breaks one moves back along its step to the limit
                    raw, q_try = q_try, np.empty(nq)
                    project_modules(raw, q, arrays, rounds, q_try)
                    projected += 1
                    w_try = worst(q_try) if added else 0.0  # what the projection keeps
                if core is not None:
                    w_try = min(w_try, clear_margin(q_try))
                if w_try < 0.0 and w_try <= outside:
                    q_try = None  # past a limit the projection does not know (or in
                    # collision), and no nearer to leaving it: rejected
                if q_try is not None:
                    pos_try, n_try = task(q_try, aim, arrays, trial)
                    cost_try = dot(trial[0], trial[0])
                    if outside < 0.0:  # leaving an added limit: progress is accepted
                        cost_try = -math.inf if w_try > outside else math.inf
            if cost_try < cost:
                q, cost, pos_err, n_err = q_try, dot(trial[0], trial[0]), pos_try, n_try
                if outside < 0.0:
                    outside = min(w_try, 0.0)
                    recovery_steps += 1
                work, trial = trial, work
                if has_rows:
                    g, G = rows(q)
                    lower_g, upper_g = rows.lower, rows.upper  # a scene's rows come and go
                    n_clear = 0 if core is None else rows.n_clear
                    if g.size + nq != lower.size:
                        lower, upper = np.empty(nq + g.size), np.empty(nq + g.size)
                scale = max(scale / 10.0, 1.0)
                rejected = 0
            else:
                scale *= 10.0
                rejected += 1
            history.append(pos_err)
            if outside == 0.0 and (until_clear or (pos_err <= tol and n_err <= normal_tol)):
                status = Status.CONVERGED
                break
            if rejected >= settings.stall_iterations:
                status = Status.STALLED
                break
    return SolverOutput(
        q=q,
        iterations=len(history),
        history=np.array(history) + shift,
        status=status,
        info={
            "qp_failures": qp_failures,
            "projected_steps": projected,
            "recovery_steps": recovery_steps,
        },
    )
