"""Sequential quadratic programming on the project's NLP: least motion, every limit, fast.

The NLP is IPOPT's (:func:`hretr_bench.solvers._nlp.build_nlp`: least motion ||q - q0||^2
subject to the target's equalities c_E(q) = 0, the normal's sign and every mechanical limit
lb <= g_I(q) <= ub, and the joint bounds). Each iteration solves one dense QP by DAQP (the
solver of :mod:`~hretr_bench.solvers.dls_qp`)::

    minimise    1/2 d^T H d + grad f^T d + rho 1^T (s+ + s-) + eps/2 |s|^2
    subject to  c_E + J_E d = s+ - s-,   s+, s- >= 0            (elastic target rows)
                lb - g_I <= J_I d <= ub - g_I                   (every limit, linearised)
                max(-radius, lb_q - q) <= d <= min(radius, ub_q - q)

with H the exact Hessian of the Lagrangian, f + lambda^T g with the multipliers of the last
QP (CasADi), made positive definite by adding the smallest multiple of I (from 1e-8, by 10)
for which a Cholesky factorisation succeeds. The target rows are elastic (Fletcher's
Sl1QP): where their linearisation cannot be met, the straight start among others (there the
tip cannot move along the chain's axis to first order), the QP takes the step that
reduces their l1 error most instead of failing. The limits are kept hard, and every iterate
keeps them (a start past one is first moved back, :func:`hretr_bench.solvers.admissible.
project_modules`), so that d = 0, s = |c_E| always satisfies the QP.

Globalisation: a backtracking line search on the exact penalty f + rho ||c_E||_1 (Armijo,
against the QP's predicted decrease), whose trial points must keep every limit the robot
holds by the judge's measure (:func:`hretr_bench.margins.evaluator`), with a second-order
correction (against the Maratos effect, and for a limit whose curvature carried the full
step past it) and, for a trial past a limit, the module-by-module projection back onto it.
rho grows by 10 while the QP keeps more than half the target rows' linearised error, and
returns to max(``penalty``, twice their largest multiplier) once they are met. A QP that
DAQP does not solve is never a step: the trust radius shrinks by 4 and the iteration is
repeated. It stops when the target is reached and the step is below ``step_tol_rad`` (least
motion to first order; that step is taken), when the target is reached and no step lowers
the merit, or when the line search, the radius or the progress gives out (``stalled``).
Where it does not reach the target, ``fallback="dls-qp"`` (the default) hands it to
:mod:`~hretr_bench.solvers.dls_qp` from the same start and runs the SQP again from that
answer for the least motion; the stages are in ``info["stages"]``.

``results/README.md`` ("The optimisation baselines") has the table of what was measured on
the way to this design: CasADi's ``sqpmethod`` with DAQP (exact or limited-memory Hessian,
with or without its elastic mode) converged on 34 of 40 random targets from the straight
start, and on paths accepted steps from failed QPs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from hretr_bench import geometry as geo
from hretr_bench.collision import CLEARANCE_AIM_M, split_clearance
from hretr_bench.parameters import MARGINS_PER_MODULE
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput, Status, reaches
from hretr_bench.solvers._linalg import cholesky, damped_normal_solve
from hretr_bench.solvers._shared import OBJECTIVES, PROJECTION_ROUNDS
from hretr_bench.validation import InputError, as_choice, as_count, as_non_negative, as_positive

_INF = 1e30  # DAQP's infinity
_EQUALITY = 5  # DAQP's sense of an equality row
_MAX_PENALTY = 1e6
HESSIANS = ("exact", "target")  # SqpSettings.hessian


def check_available() -> None:
    """Raise ``RuntimeError`` naming what to install if DAQP is missing."""
    try:
        import daqp  # noqa: F401, PLC0415
    except ImportError:
        raise RuntimeError(
            "sqp needs the daqp package, which is not installed; install it with: pip install daqp"
        ) from None


@dataclass(frozen=True)
class SqpSettings:
    """Settings of the SQP baseline.

    Attributes:
        step_tol_rad: The target reached, take the step and stop when its largest joint
            change is below this [rad]: the first-order least-motion condition, the error
            left after it of the order of its square.
        radius_rad: Largest change of one joint in one step [rad] (the QP's box).
        penalty: Initial weight rho of the target rows' l1 error in the merit [1/m].
        elastic_weight: eps, the slacks' small quadratic weight (DAQP needs a positive
            definite Hessian).
        max_backtracks: Halvings of the step in one line search before the radius shrinks.
        backoff: Margin by which every mechanical inequality is tightened in the QP [m or
            rad], as IPOPT's rows are.
        hessian: ``"exact"``: the Hessian of the whole Lagrangian; ``"target"``: of the
            objective and the target rows only, the limits' curvature left out (cheaper to
            evaluate, above all under the ``"paper"`` leg frames).
        stall_iterations: Stop with ``stalled`` after this many steps in which the target
            error has not fallen by 10 % (or, the target reached, the merit by 0.1 %):
            crawling along a limit from a start on it, for one.
        projection_rounds: Refinements of the projection of a trial step past a limit
            back onto it (as DLS's).
        fallback: Where the SQP does not reach the target: ``"dls-qp"``, the QP-step DLS
            from the problem's start, then the SQP again from its answer for the least
            motion (stages in ``info["stages"]``); None: the SQP's own answer.
        objective: Which of the target's answers to find, as IPOPT's ``objective`` (the
            NLP's, :func:`~hretr_bench.solvers._nlp.build_nlp`): ``"motion"`` (default),
            ``"margin"`` (the largest worst normalised margin through the slack variable
            t, a variable after q; after every accepted step t is capped at the margin q
            keeps, so that its rows hold at every iterate) or ``"bend"`` (the least total
            bend). The QP's Hessian is then that of the objective plus the rows', and the
            merit's first term the objective.
        activation_m: With a scene, the (body, obstacle) pairs nearer than the safety
            distance plus this [m] get a clearance row in a step's QP (the distance
            core's, :class:`hretr_bench.distance.SceneCore`).
    """

    step_tol_rad: float = 1e-6
    radius_rad: float = 0.3
    penalty: float = 10.0
    elastic_weight: float = 1e-6
    max_backtracks: int = 12
    backoff: float = 1e-10
    hessian: str = "target"
    stall_iterations: int = 30
    projection_rounds: int = PROJECTION_ROUNDS
    fallback: str | None = "dls-qp"
    objective: str = "motion"
    activation_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ("step_tol_rad", "radius_rad", "penalty", "elastic_weight"):
            object.__setattr__(self, name, as_positive(name, getattr(self, name)))
        object.__setattr__(self, "activation_m", as_non_negative("activation_m", self.activation_m))
        object.__setattr__(self, "max_backtracks", as_count("max_backtracks", self.max_backtracks))
        as_choice("hessian", self.hessian, HESSIANS)
        for name in ("stall_iterations", "projection_rounds"):
            object.__setattr__(self, name, as_count(name, getattr(self, name)))
        if self.fallback is not None:
            as_choice("fallback", self.fallback, ("dls-qp",))
        as_choice("objective", self.objective, OBJECTIVES)
        backoff = self.backoff
        if (
            isinstance(backoff, bool)
            or not isinstance(backoff, (int, float))
            or not (0.0 <= backoff < 1e-3)
        ):
            raise InputError(f"backoff must be a number in [0, 1e-3), got {backoff!r}")
        object.__setattr__(self, "backoff", float(backoff))

    @classmethod
    def from_options(cls, **options) -> SqpSettings:
        return settings_from_options(cls, "sqp", options)


class _Model:
    """The NLP's rows at q (``rows``) and, at an accepted point, their Jacobian and the
    Hessian of lambda^T g (``derivatives``), from CasADi."""

    def __init__(
        self,
        robot,
        *,
        with_normal: bool,
        constraints: bool,
        backoff: float,
        hessian: str,
        objective: str = "motion",
    ) -> None:
        import casadi as ca  # noqa: PLC0415

        from hretr_bench.solvers._nlp import BufferedFunction, build_nlp  # noqa: PLC0415

        nlp = build_nlp(robot, with_normal, constraints, backoff, objective=objective)
        self.nq, self.m, self.n_eq = robot.nq, nlp.g.numel(), nlp.n_eq
        self.nx = nlp.x.numel()  # nq, and the margin objective's slack t after q
        self.lower = np.clip(nlp.lbg, -_INF, _INF)
        self.upper = np.clip(nlp.ubg, -_INF, _INF)
        self.lower_q = np.clip(nlp.lbx, -_INF, _INF)
        self.upper_q = np.clip(nlp.ubx, -_INF, _INF)
        lam = ca.SX.sym("lam", self.m)
        jac = ca.jacobian(nlp.g, nlp.x)
        # "target": the curvature of the target rows only (the limits' rows enter the QP
        # linearised, their curvature left out); "exact": of every row. The slack's rows
        # are limits' rows: under "target" their curvature in t is left out too.
        rows = nlp.g if hessian == "exact" else nlp.g[: nlp.n_task]
        hess = ca.hessian(ca.dot(lam[: rows.numel()], rows), nlp.x)[0]
        self._rows = BufferedFunction("hretr_sqp_rows", [nlp.x, nlp.params], [nlp.g])
        self._derivatives = BufferedFunction(
            "hretr_sqp_derivatives", [nlp.x, nlp.params, lam], [jac, hess]
        )
        self.objective = objective
        if objective != "motion":  # its value, gradient and Hessian (motion's are 2 (q - q0), 2I)
            grad_f = ca.gradient(nlp.f, nlp.x)
            hess_f = ca.hessian(nlp.f, nlp.x)[0]
            self._objective = BufferedFunction(
                "hretr_sqp_objective", [nlp.x, nlp.params], [nlp.f, grad_f, hess_f]
            )
            self._value = BufferedFunction("hretr_sqp_value", [nlp.x, nlp.params], [nlp.f])

    def objective_terms(self, x, params) -> tuple[float, np.ndarray, np.ndarray]:
        """(f, grad f, Hessian of f) at x, for an objective other than the least motion."""
        f, grad, hess = self._objective(x, params)
        return float(np.asarray(f).ravel()[0]), np.asarray(grad).ravel(), hess

    def objective_value(self, x, params) -> float:
        """f at x alone (a trial point's merit), for an objective other than the least motion."""
        return float(np.asarray(self._value(x, params)[0]).ravel()[0])

    def rows(self, q: np.ndarray, params: np.ndarray) -> np.ndarray:
        return self._rows(q, params)[0]

    def derivatives(self, q, params, lam) -> tuple[np.ndarray, np.ndarray]:
        """(J (m, nx), Hessian of lam^T g (nx, nx)) at x (q, then the slack if any)."""
        J, H = self._derivatives(q, params, lam)
        return J, H


@njit(cache=True)
def _regularise(HL, JE, H, scratch, diagonal=2.0):
    """H = 2 I + HL (``diagonal`` I + HL: an objective's own Hessian is then in HL) made
    positive definite for DAQP, changing the QP's answer as little as
    possible: first plus sigma J_E^T J_E for sigma = 0, 1, 10, ... 1e6 (on the target rows'
    tangent space, where the step lies once they are met, this is H itself, so that the
    convergence stays quadratic wherever the reduced Hessian is positive definite), then
    plus delta I, delta = 1e-8, 1e-7, ... Each tried by a Cholesky factorisation in a fixed
    order (:func:`hretr_bench.solvers._linalg.cholesky`). Returns (sigma, delta)."""
    n = HL.shape[0]
    n_eq = JE.shape[0]
    sigma, delta = 0.0, 0.0
    while True:
        for i in range(n):
            for j in range(n):
                s = 0.0
                if sigma > 0.0:
                    for r in range(n_eq):
                        s += JE[r, i] * JE[r, j]
                H[i, j] = HL[i, j] + sigma * s
            H[i, i] += diagonal + delta
        if cholesky(H, scratch):
            return sigma, delta
        if sigma < 1e6 and n_eq > 0:
            sigma = 1.0 if sigma == 0.0 else sigma * 10.0
        elif delta < 1e8:
            delta = 1e-8 if delta == 0.0 else delta * 10.0
        else:
            return sigma, delta


@njit(cache=True)
def _bounds(q, lower_q, upper_q, radius, g, lower_g, upper_g, lower, upper, rows_at):
    """The QP's bounds, DAQP's way, into ``lower`` and ``upper``: the step's box in the
    first nq entries and the rows' (their bounds minus g, infinite ones kept) from
    ``rows_at`` on."""
    nq = q.shape[0]
    for j in range(nq):
        lower[j] = max(-radius, lower_q[j] - q[j])
        upper[j] = min(radius, upper_q[j] - q[j])
    for i in range(g.shape[0]):
        lower[rows_at + i] = lower_g[i] - g[i] if lower_g[i] > -_INF else -_INF
        upper[rows_at + i] = upper_g[i] - g[i] if upper_g[i] < _INF else _INF


@njit(cache=True)
def _merit(q, q0, g, n_eq, rho):
    """The exact penalty ||q - q0||^2 + rho ||c_E||_1, summed in order."""
    s = 0.0
    for j in range(q.shape[0]):
        s += (q[j] - q0[j]) * (q[j] - q0[j])
    v = 0.0
    for i in range(n_eq):
        v += abs(g[i])
    return s + rho * v


@njit(cache=True)
def _merit_of(f, g, n_eq, rho):
    """The exact penalty f + rho ||c_E||_1 of an objective's value f."""
    v = 0.0
    for i in range(n_eq):
        v += abs(g[i])
    return f + rho * v


@njit(cache=True)
def _predicted(grad, d, H, g, J, n_eq, rho):
    """The QP model's decrease of the merit for the step d: -(grad f . d + d^T H d / 2) +
    rho (||c_E||_1 - ||c_E + J_E d||_1), summed in order (grad f = 2 (q - q0) for the least
    motion)."""
    n = d.shape[0]
    s = 0.0
    for j in range(n):
        s += grad[j] * d[j]
        t = 0.0
        for k in range(n):
            t += H[j, k] * d[k]
        s += 0.5 * d[j] * t
    v = 0.0
    for i in range(n_eq):
        lin = g[i]
        for k in range(n):
            lin += J[i, k] * d[k]
        v += abs(g[i]) - abs(lin)
    return -s + rho * v


def _second_order_correction(q_try, g_try, J, n_eq, model, scratch):
    """q_try plus the least change dc with J_A dc = r_A for the target rows (r = -c_E) and
    the limit rows that q_try breaks (r = their bound's violation, aimed 1e-9 inside), by
    the linearisation at the current point; None where none is needed or it fails."""
    broken = np.flatnonzero(
        ((g_try < model.lower) | (g_try > model.upper)) & (np.arange(g_try.size) >= n_eq)
    )
    if n_eq == 0 and broken.size == 0:
        return None
    rows = np.concatenate([np.arange(n_eq), broken])
    r = np.empty(rows.size)
    r[:n_eq] = -g_try[:n_eq]
    for k, i in enumerate(broken):
        if g_try[i] < model.lower[i]:
            r[n_eq + k] = model.lower[i] - g_try[i] + 1e-9
        else:
            r[n_eq + k] = model.upper[i] - g_try[i] - 1e-9
    correction = np.empty(q_try.size)
    if not damped_normal_solve(np.ascontiguousarray(J[rows]), r, 1e-12, scratch, correction):
        return None
    return q_try + correction


def sqp_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with the SQP of the module docstring and, where it does not reach the target
    and ``fallback`` is set, the fallback's stages.

    Returns the answer, the iterations (QPs solved, every stage's), the tip error after
    each, and in ``info`` the stages (``stages``: each with its status, iterations and why
    it stopped) and the SQP's counts: the QPs DAQP failed (``qp_failures``), the elastic
    QPs, the second-order corrections and projected steps.
    """
    settings = SqpSettings.from_options(**options)
    first = _sqp(problem, settings, problem.q0)
    stages = [_stage("sqp", first)]
    if reaches(problem, first.q) or settings.fallback is None:
        return _with_stages(first, stages, [first])
    from hretr_bench.solvers.dls_qp import dls_qp_solve_problem  # noqa: PLC0415

    # the fallback: the QP-step DLS from the problem's start to the target, then the SQP
    # from there for the least motion (its reference is still the problem's start)
    found = dls_qp_solve_problem(problem)
    stages.append(_stage("dls-qp", found))
    if found.status is not Status.CONVERGED:
        best = (
            found
            if found.history.size and first.history.size and (found.history[-1] < first.history[-1])
            else first
        )
        return _with_stages(best, stages, [first, found], Status.STALLED)
    polish = _sqp(problem, settings, found.q)
    stages.append(_stage("sqp from dls-qp", polish))
    best = polish if reaches(problem, polish.q) else found
    return _with_stages(best, stages, [first, found, polish], Status.CONVERGED)


def _stage(name: str, out: SolverOutput) -> dict:
    return {"stage": name, "status": out.status.value, "iterations": out.iterations,
            "stop": out.info.get("stop", "")}  # fmt: skip


def _with_stages(out: SolverOutput, stages, outs, status: Status | None = None):
    history = np.concatenate([o.history for o in outs]) if len(outs) > 1 else out.history
    info = dict(out.info)
    info["stages"] = stages
    return SolverOutput(
        q=out.q,
        iterations=int(sum(o.iterations for o in outs)),
        history=history,
        status=out.status if status is None else status,
        info=info,
    )


def _sqp(problem: Problem, settings: SqpSettings, start) -> SolverOutput:
    """The SQP iteration from ``start``, least motion from ``problem.q0`` (or the
    settings' other objective). The iterate is the NLP's x: q, then the margin objective's
    slack t."""
    return _Run(problem, settings).run(start)


# Armijo's sufficient decrease: a trial step must lower the merit by this share of the
# decrease the QP model predicts for it.
ARMIJO = 1e-4
# The share of a clearance's margin above its row's target that one step may close (the
# velocity damper of dls-qp's limit_gain, mink and placo).
_DAMPER = 0.5


class _Qp:
    """The QPs of one run, DAQP's way: the plain one (the step d) and the elastic one (d
    and the target rows' slacks s+, s-), their matrices and bounds made once."""

    def __init__(self, nv: int, m: int, n_eq: int, elastic_weight: float) -> None:
        self.nv, self.n_eq = nv, n_eq
        self.nx = nx = nv + 2 * n_eq
        self.H, self.scratch = np.empty((nv, nv)), np.empty((nv, nv))
        self.Hx = np.zeros((nx, nx))
        self.Hx[nv:, nv:] = elastic_weight * np.eye(2 * n_eq)
        self.fx = np.zeros(nx)
        self.Ax = np.zeros((m, nx))
        self.Ax[:n_eq, nv : nv + n_eq] = -np.eye(n_eq)
        self.Ax[:n_eq, nv + n_eq :] = np.eye(n_eq)
        self.upper, self.lower = np.empty(nv + m), np.empty(nv + m)
        self.upper_x, self.lower_x = np.empty(nx + m), np.empty(nx + m)
        self.upper_x[nv:nx], self.lower_x[nv:nx] = _INF, 0.0
        self.sense = np.zeros(nv + m, dtype=np.int32)
        self.sense[nv : nv + n_eq] = _EQUALITY
        self.sense_x = np.zeros(nx + m, dtype=np.int32)
        self.sense_x[nx : nx + n_eq] = _EQUALITY

    def solve(self, grad, J, g, radius: float, rho: float):
        """The step of the QP with the Hessian in ``H`` and the bounds in ``lower`` and
        ``upper``: the plain QP first; where the target rows' linearisation cannot be met in
        the box (the straight start, among others), the elastic one. Returns (d, the rows'
        multipliers, the slacks' sum, elastic) or None where DAQP solves neither."""
        import daqp  # noqa: PLC0415

        nv, nx, n_eq = self.nv, self.nx, self.n_eq
        flag = 0
        if not n_eq or np.max(np.abs(g[:n_eq])) < 0.5 * radius:
            x, _, flag, info = daqp.solve(self.H, grad, J, self.upper, self.lower, self.sense)
            if flag > 0:
                return x, info["lam"][nv:], 0.0, False
        if not n_eq:
            return None
        self.Hx[:nv, :nv] = self.H
        self.fx[:nv], self.fx[nv:] = grad, rho
        self.Ax[:, :nv] = J
        self.upper_x[:nv], self.lower_x[:nv] = self.upper[:nv], self.lower[:nv]
        self.upper_x[nx:], self.lower_x[nx:] = self.upper[nv:], self.lower[nv:]
        x, _, flag, info = daqp.solve(
            self.Hx, self.fx, self.Ax, self.upper_x, self.lower_x, self.sense_x
        )
        if flag > 0:
            return x[:nv], info["lam"][nx:], float(np.sum(x[nv:])), True
        return None


def _retreat(reached, radius, history, pos, status, settings, name, record_at_target):
    """After a failed QP or line search: at the target, stop there (``<name>_at_target``;
    its error recorded if ``record_at_target``); else a quarter of the box, and stop
    (``<name>``, stalled) once it is below the step tolerance. Returns (the stop, or "" to
    go on; the radius; the status)."""
    if reached:
        if record_at_target:
            history.append(pos)
        return f"{name}_at_target", radius, status
    radius /= 4.0
    history.append(pos)
    if radius < settings.step_tol_rad:
        return name, radius, Status.STALLED
    return "", radius, status


class _Run:
    """One run of the SQP of the module docstring: the problem's model and the pieces of
    its iteration (the QP step, the line search), called by :meth:`run`."""

    def __init__(self, problem: Problem, settings: SqpSettings) -> None:
        from hretr_bench.margins import evaluator  # noqa: PLC0415 - numba
        from hretr_bench.solvers._nlp import parameters  # noqa: PLC0415

        robot, target = problem.robot, problem.target
        self.problem, self.settings, self.robot = problem, settings, robot
        # the NLP of every limit but a scene's clearance, whose rows come from the core
        free, clearance = split_clearance(robot)
        self.with_normal, self.constrained = target.normal is not None, problem.constraints
        if settings.objective == "margin" and not self.constrained:
            raise InputError("objective='margin' needs the limits (constraints=True)")
        key = {
            "with_normal": self.with_normal,
            "constraints": self.constrained,
            "backoff": settings.backoff,
            "hessian": settings.hessian,
            "objective": settings.objective,
        }
        # the default's memo key as it was: one model for it
        memo = tuple(key.values())[:4] if settings.objective == "motion" else tuple(key.values())
        self.model = model = free.memo(("sqp", *memo), lambda: _Model(free, **key))
        self.nq, self.n_eq = model.nq, model.n_eq
        self.nv = model.nx  # the QP's step: q's, then the slack's if any
        self.motion = settings.objective == "motion"
        self.params = parameters(target, np.asarray(problem.q0, dtype=float))
        self.q0 = np.asarray(problem.q0, dtype=float)
        self.worst = evaluator(free)  # every limit but the clearance, as the judge measures
        self._margins = np.empty(MARGINS_PER_MODULE * robot.n_modules)
        self._qps: dict = {}
        self.corrections = self.projected = self.restored = 0
        # a scene: its clearance by the distance core, rows for the pairs within the
        # activation distance, every iterate at least the safety distance and the aim clear
        self.core = None if clearance is None else clearance.core(robot)
        if self.core is not None:
            safety = self.core.safety_m
            self.clear_at = safety + CLEARANCE_AIM_M
            self.row_target = safety + 2.0 * CLEARANCE_AIM_M
            self.activation = safety + settings.activation_m

    def qp_for(self, m: int) -> _Qp:
        """The QPs of m rows (the NLP's, then the clearance's: their number changes)."""
        if m not in self._qps:
            self._qps[m] = _Qp(self.nv, m, self.n_eq, self.settings.elastic_weight)
        return self._qps[m]

    @property
    def qp(self) -> _Qp:
        return self.qp_for(self.model.m)

    def clear(self, x) -> bool:
        """Every body of x at least the safety distance and the aim from the scene (the
        distance core's measure); True without a scene."""
        return self.core is None or self.core.least(x[: self.nq], self.clear_at) >= self.clear_at

    def admissible(self, x) -> bool:
        if self.constrained and self.worst(x[: self.nq]) < 0.0:
            return False
        return self.clear(x)

    def rows_at(self, x, g, J):
        """The QP's rows at x: the NLP's (g, J and their bounds) and, with a scene, one
        for each pair within the activation distance, ``G dq >= min(target, d) - d`` with
        a share of the margin above the target allowed (the velocity damper), so that the
        step 0 keeps every row at a clear iterate. Returns (g, J, lower, upper)."""
        model = self.model
        if self.core is None:
            return g, J, model.lower, model.upper
        _, d, G, _ = self.core.near(x[: self.nq], self.activation)
        if not d.size:
            return g, J, model.lower, model.upper
        if self.nv > self.nq:  # the margin objective's slack: no clearance in it
            G = np.hstack([G, np.zeros((G.shape[0], self.nv - self.nq))])
        # rows on d itself: d + G dq >= d - gain (d - target) where d is above the target
        low = np.where(d > self.row_target, d - _DAMPER * (d - self.row_target), d)
        return (
            np.concatenate([g, d]),
            np.ascontiguousarray(np.vstack([J, G])),
            np.concatenate([model.lower, low]),
            np.concatenate([model.upper, np.full(d.size, _INF)]),
        )

    def capped(self, x):
        """x with the slack t at most the worst normalised margin its q keeps (every slack
        row then holds); x itself without a slack."""
        from hretr_bench.margins import normalised_margins  # noqa: PLC0415 - numba

        if self.nv > self.nq:
            tip, normal = np.empty(3), np.empty(3)
            worst = normalised_margins(x[: self.nq], self.robot.arrays, tip, normal, self._margins)
            x[self.nq] = min(x[self.nq], max(worst - 1e-9, 0.0))
        return x

    def merit(self, x, g, rho) -> float:
        if self.motion:
            return _merit(x, self.q0, g, self.n_eq, rho)
        return _merit_of(self.model.objective_value(x, self.params), g, self.n_eq, rho)

    def errors(self, x) -> tuple[float, float]:
        target = self.problem.target
        tip, normal = self.robot.end_pose(x[: self.nq])
        e = tip - target.position
        pos = math.hypot(e[0], e[1], e[2])
        if not self.with_normal:
            return pos, 0.0
        return pos, float(geo.angle_between(normal, target.normal))

    def project(self, x, anchor):
        """x with each module that breaks a limit moved back along its step from
        ``anchor`` (the straight module for a start) to the limit, then capped."""
        from hretr_bench.solvers.admissible import project_modules  # noqa: PLC0415

        out = x.copy()
        project_modules(
            x[: self.nq], anchor[: self.nq], self.robot.arrays, self.settings.projection_rounds,
            out[: self.nq],
        )  # fmt: skip
        return out

    def start(self, start):
        q = np.array(start, dtype=float)
        if self.constrained and self.worst(q) < 0.0:  # a start past a limit: moved back
            q = self.project(q, np.zeros(self.nq))
        if not self.clear(q):  # a start in collision: dls-qp's steps out of it first
            from hretr_bench.solvers.dls_qp import leave_collision  # noqa: PLC0415

            out = leave_collision(replace(self.problem, q0=q))
            self.restored = out.iterations
            if out.status is Status.CONVERGED:
                q = np.array(out.q, dtype=float)
        if self.nv > self.nq:  # the slack from the margin the start keeps
            q = self.capped(np.append(q, 1.0))
        return q

    def line_search(self, q, d, g, J, phi, predicted, rho):
        """A backtracking line search on the merit, against the model's decrease: (the
        accepted point, its rows, the step's share alpha), or None where no trial is
        accepted."""
        model, params, alpha = self.model, self.params, 1.0
        for k in range(self.settings.max_backtracks + 1):
            q_try = self.capped(q + alpha * d)
            g_try = model.rows(q_try, params)
            ok = self.admissible(q_try)
            if ok and self.merit(q_try, g_try, rho) <= phi - ARMIJO * alpha * predicted:
                return q_try, g_try, alpha
            if k == 0:
                # a second-order correction (against the Maratos effect, and for a limit
                # whose curvature carried the full step past it): the least change that
                # puts the target rows, and every row the step broke, back on their bounds
                q_soc = _second_order_correction(q_try, g_try, J, self.n_eq, model, self.qp.scratch)
                if q_soc is not None and self.admissible(q_soc):
                    q_soc = self.capped(q_soc)
                    g_soc = model.rows(q_soc, params)
                    if self.merit(q_soc, g_soc, rho) <= phi - ARMIJO * predicted:
                        self.corrections += 1
                        return q_soc, g_soc, alpha
            if not ok:
                # each module that breaks a limit moves back along its step to the limit
                q_try = self.capped(self.project(q_try, q))
                self.projected += 1
                g_try = model.rows(q_try, params)
                if self.admissible(q_try) and (
                    self.merit(q_try, g_try, rho) <= phi - ARMIJO * alpha * predicted
                ):
                    return q_try, g_try, alpha
            alpha *= 0.5
        return None

    def run(self, start) -> SolverOutput:
        """The iteration from ``start`` (the module docstring)."""
        problem, settings, model = self.problem, self.settings, self.model
        params, n_eq, nv = self.params, self.n_eq, self.nv
        tol, normal_tol = problem.tol_m, problem.normal_tol_rad
        q = self.start(start)
        g = model.rows(q, params)
        lam = np.zeros(model.m)
        rho, radius = settings.penalty, settings.radius_rad
        history: list[float] = []
        status, stop = Status.MAX_ITERATIONS, "max_iter"
        qp_failures = elastic = searches_failed = 0
        J, HL = model.derivatives(q, params, lam)
        pos, ang = self.errors(q)
        weight = float(self.robot.link_lengths_m[-1])
        progress = _Progress(settings.stall_iterations, weight, rho)
        progress.short(pos, ang)
        for _ in range(problem.max_iter):
            g_all, J_all, lower_g, upper_g = self.rows_at(q, g, J)
            qp = self.qp_for(g_all.size)
            if self.motion:
                _regularise(HL, J[:n_eq], qp.H, qp.scratch)
                grad = 2.0 * (q - self.q0)
            else:  # the objective's own Hessian and gradient
                f_q, grad, hess_f = model.objective_terms(q, params)
                _regularise(HL + hess_f, J[:n_eq], qp.H, qp.scratch, 0.0)
            _bounds(q, model.lower_q, model.upper_q, radius, g_all, lower_g, upper_g,
                    qp.lower, qp.upper, nv)  # fmt: skip
            found = qp.solve(grad, J_all, g_all, radius, rho)
            reached = pos <= tol and ang <= normal_tol
            if found is None:  # never a step: a smaller box, and again (at the target,
                qp_failures += 1  # where the rows' gradients are dependent, stop there)
                ended, radius, status = _retreat(reached, radius, history, pos, status,
                                                 settings, "qp_failed", False)  # fmt: skip
                stop = ended or stop
                if ended:
                    break
                continue
            d, qp_lam, slack, was_elastic = found
            elastic += was_elastic
            rho = _penalty(rho, slack, g, qp_lam, n_eq, settings.penalty)
            if float(np.max(np.abs(d))) <= settings.step_tol_rad and reached:
                # the least motion to first order: the last step taken where it keeps every
                # limit and the target (it is the next iterate's, without another QP)
                q_last = self.capped(q + d)
                pos_last, ang_last = self.errors(q_last)
                if self.admissible(q_last) and pos_last <= tol and ang_last <= normal_tol:
                    q, pos = q_last, pos_last
                status, stop = Status.CONVERGED, "step_tol"
                history.append(pos)
                break
            predicted = max(_predicted(grad, d, qp.H, g, J, n_eq, rho), 0.0)
            phi = _merit(q, self.q0, g, n_eq, rho) if self.motion else _merit_of(f_q, g, n_eq, rho)
            accepted = self.line_search(q, d, g, J, phi, predicted, rho)
            if accepted is None:  # (at the target: no step lowers the merit, least motion
                searches_failed += 1  # as found)
                progress.since_best += 1
                ended, radius, status = _retreat(reached, radius, history, pos, status,
                                                 settings, "line_search", True)  # fmt: skip
                stop = ended or stop
                if ended:
                    break
                continue
            q, g, alpha = accepted
            lam = qp_lam[: model.m]  # the clearance rows' multipliers have no curvature
            J, HL = model.derivatives(q, params, lam)
            pos, ang = self.errors(q)
            history.append(pos)
            if pos > tol or ang > normal_tol:
                progress.short(pos, ang)
            else:
                progress.at_target(self.merit(q, g, rho), rho)
            if progress.stalled():
                status, stop = Status.STALLED, "no_progress"
                break
            if alpha == 1.0:
                radius = min(settings.radius_rad, 2.0 * radius)
        return self.output(q, history, status, stop, rho, qp_failures, elastic, searches_failed)

    def output(self, q, history, status, stop, rho, qp_failures, elastic, searches_failed):
        nq = self.nq
        info = {} if self.motion else {"objective": self.settings.objective}
        if self.nv > nq:
            info["slack"] = float(q[nq])
        return SolverOutput(
            q=q[:nq].copy() if self.nv > nq else q,
            iterations=len(history),
            history=np.array(history),
            status=status,
            info={
                "qp_failures": qp_failures,
                "elastic_qps": elastic,
                "corrections": self.corrections,
                "projected_steps": self.projected,
                "line_searches_failed": searches_failed,
                "penalty": rho,
                "stop": stop,
                **({} if self.core is None else {"restoration_steps": self.restored}),
                **info,
            },
        )


def _penalty(rho: float, slack: float, g, qp_lam, n_eq: int, initial: float) -> float:
    """The merit's weight of the target rows after a QP: where it kept more than half their
    linearised error, trading it for less motion, weigh the target more (x 10); where the
    linearisation was met, back to twice their multipliers (which keeps the penalty exact)
    or the initial weight, so that the least-motion steps along the target's manifold are
    not drowned by their curvature's error."""
    if not n_eq:
        return rho
    if slack > 0.5 * float(np.sum(np.abs(g[:n_eq]))):
        return min(10.0 * rho, _MAX_PENALTY)
    biggest = 2.0 * float(np.max(np.abs(qp_lam[:n_eq])))
    return min(max(initial, biggest), _MAX_PENALTY)


class _Progress:
    """The SQP's progress test: short of the target, its error (the normal's weighted by
    the last link) down by 10 % every ``stall_iterations`` steps; at it, the merit down by
    0.1 % (or the penalty changed)."""

    def __init__(self, stall_iterations: int, weight: float, rho: float) -> None:
        self.stall_iterations, self.weight = stall_iterations, weight
        self.checkpoint = math.inf
        self.best_merit, self.best_rho, self.since_best = math.inf, rho, 0

    def short(self, pos: float, ang: float) -> None:
        error = pos + self.weight * ang
        if error < 0.9 * self.checkpoint:
            self.checkpoint, self.since_best = error, 0
        else:
            self.since_best += 1

    def at_target(self, value: float, rho: float) -> None:
        if value < self.best_merit - 1e-3 * abs(self.best_merit) - 1e-12 or rho != self.best_rho:
            self.best_merit, self.best_rho, self.since_best = value, rho, 0
        else:
            self.since_best += 1

    def stalled(self) -> bool:
        return self.since_best >= self.stall_iterations
