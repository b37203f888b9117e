"""The paper's iteration made robust: FABRIK, then a Newton-type finish.

The paper's iteration (:mod:`hretr_bench.solvers.fabrik`, Section 3.2) is fast but has two
known ways of giving up where a feasible answer exists:

* on a nearly stretched chain (the tip close to full reach) its error falls only like
  1/iterations, so it ends at the iteration cap still short of the target;
* with the cone rule binding (Eq. 15-19) it can stall in a basin far from the target, the
  straight start being one (trajectory 1's first point).

This solver composes the stages that fix the first (measured in ``results/``):

1. FABRIK from the problem's start, with the paper's settings.
2. Where FABRIK did not reach the target: damped least squares
   (:mod:`~hretr_bench.solvers.dls`) from FABRIK's answer, which converges quadratically
   where FABRIK crawls and whose projection keeps every limit.

With a scene (``solve(..., scene=)``), FABRIK's answer is kept only where it is clear of
the obstacles too, by the distance core (:mod:`hretr_bench.distance`, the safety distance
and ``CLEARANCE_AIM_M`` beyond it, as both stages aim); otherwise the finish is the QP-step
DLS (:mod:`~hretr_bench.solvers.dls_qp`) from it, whose rows keep the clearance and which
leaves a colliding start: plain DLS's projection knows only the mechanism's limits.

The second is the framework's restart policy, the same for every solver
(``solve(..., restarts=N)``, :mod:`hretr_bench.restarts`): each restart runs both stages
from its start. Every stage works in joint angles on the shared model and keeps every
limit; the framework judges the final answer, as for every solver. The stages call the
solvers' functions directly (not :func:`hretr_bench.solve`), so that the framework judges
once.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hretr_bench.collision import CLEARANCE_AIM_M, split_clearance
from hretr_bench.limits import added_limits_hold
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput, Status, reaches, target_errors
from hretr_bench.solvers._shared import POLISH_MAX_ITER, POLISH_STEP_RAD, check_polish_settings
from hretr_bench.solvers.dls import dls_solve_problem
from hretr_bench.solvers.dls_qp import dls_qp_solve_problem
from hretr_bench.solvers.fabrik import fabrik_solve_problem, polished


@dataclass(frozen=True)
class FabrikPlusSettings:
    """Settings of the composition. Each stage runs with its defaults; the restarts are
    the framework's. Any other option is refused, naming the known ones.

    Attributes:
        polish: None or ``"margin"``: the converged answer, whichever stage gave it,
            polished as FABRIK's ``polish`` (:mod:`hretr_bench.solvers._polish`); its tries
            in ``info["polish_iterations"]``, apart from the stages' iterations.
        polish_max_iter: The polish's tries at most.
        polish_step_rad: The polish's first and largest step [rad].
    """

    polish: str | None = None
    polish_max_iter: int = POLISH_MAX_ITER
    polish_step_rad: float = POLISH_STEP_RAD

    def __post_init__(self) -> None:
        check_polish_settings(self)

    @classmethod
    def from_options(cls, **options) -> FabrikPlusSettings:
        return settings_from_options(cls, "fabrik-plus", options)


def _score(problem: Problem, q: np.ndarray) -> float:
    """How far q is from the target, normal error weighted by the last link [m]."""
    pos, normal = target_errors(problem, q)
    return pos + float(problem.robot.link_lengths_m[-1]) * normal


def fabrik_plus_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with FABRIK and, where it does not reach the target, the DLS finish from its
    answer (the module docstring).

    Returns the first stage's answer that reaches the target (tip and normal within their
    tolerances), else the better of the two. ``iterations`` and ``history`` add up both
    stages'; ``info["stages"]`` lists them in order with their status and iterations.
    """
    settings = FabrikPlusSettings.from_options(**options)
    stages: list[dict] = []
    history: list[np.ndarray] = []

    def run(name, function, start):
        start_problem = problem if start is problem.q0 else replace(problem, q0=_read_only(start))
        out = function(start_problem)
        stages.append({"stage": name, "status": out.status.value, "iterations": out.iterations})
        history.append(np.asarray(out.history, dtype=float))
        return out

    def done(out: SolverOutput, status: Status) -> SolverOutput:
        hist = history[0] if len(history) == 1 else np.concatenate(history)
        return polished(
            problem, SolverOutput(out.q, len(hist), hist, status, {"stages": stages}), settings
        )

    free, clearance = split_clearance(problem.robot)
    scene = clearance is not None
    if scene:  # the scene by the distance core, as the stages keep it; coal judges
        core = clearance.core(problem.robot)
        clear_at = core.safety_m + CLEARANCE_AIM_M

    def clear(q) -> bool:  # every added limit held, the scene's clearance by the core
        return core.least(q, clear_at) >= clear_at and added_limits_hold(free, q)

    def found(q) -> bool:  # at the target, and (with a scene) clear of it
        return reaches(problem, q) and (not scene or clear(q))

    first = run("fabrik", fabrik_solve_problem, problem.q0)
    if (first.status is Status.CONVERGED or reaches(problem, first.q)) and (
        not scene or clear(first.q)
    ):
        return done(first, Status.CONVERGED)
    if scene:  # the finish that keeps the clearance: the QP step's rows hold it
        finish = run("dls-qp", dls_qp_solve_problem, first.q)
    else:
        finish = run("dls", dls_solve_problem, first.q)
    if found(finish.q):
        return done(finish, Status.CONVERGED)
    best = finish if _score(problem, finish.q) < _score(problem, first.q) else first
    return done(best, Status.STALLED if best.status is Status.CONVERGED else best.status)


def _read_only(q: np.ndarray) -> np.ndarray:
    q = np.array(q, dtype=float)
    q.setflags(write=False)
    return q
