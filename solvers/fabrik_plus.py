"""The paper's iteration made robust: FABRIK, then a Newton-type finish or restarts.

The paper's iteration (:mod:`hretr_bench.solvers.fabrik`, Section 3.2) is fast but has two
known ways of giving up where a feasible answer exists:

* on a nearly stretched chain (the tip close to full reach) its error falls only like
  1/iterations, so it ends at the iteration cap still short of the target;
* with the cone rule binding (Eq. 15-19) it can stall in a basin far from the target, the
  straight start being one (trajectory 1's first point).

This solver composes the stages that fix each (measured in ``results/``):

1. FABRIK from the problem's start, with the paper's settings.
2. Where FABRIK ended at the iteration cap, or with its tip within ``finish_radius_m`` (a
   stretched chain; a normal still to turn with the tip in place): damped least squares
   (:mod:`~hretr_bench.solvers.dls`) from FABRIK's answer, which converges quadratically
   where FABRIK crawls and whose projection keeps every limit.
3. FABRIK again from seeded restarts near the start, whose answers stay close to it (a
   smooth path); then, if step 2 has not run yet, the DLS finish.
4. FABRIK, then DLS, from each of a few admissible random configurations (each module's
   angles drawn within its limits).
5. DLS from the best answer found.

Every stage works in joint angles on the shared model and keeps every limit; the framework
judges the final answer, as for every solver. The stages call the solvers' functions
directly (not :func:`hretr_bench.solve`), so that the framework judges once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput, Status, target_errors, within_tolerance
from hretr_bench.solvers.dls import dls_solve_problem
from hretr_bench.solvers.fabrik import fabrik_solve_problem
from hretr_bench.targets import random_configurations_by_module
from hretr_bench.validation import InputError, as_in_range, as_positive


@dataclass(frozen=True)
class FabrikPlusSettings:
    """Settings of the robust composition.

    Attributes:
        near_restarts: Restarts drawn uniformly within ``near_spread_rad`` of the start.
        near_spread_rad: Half-width of those draws per joint [rad].
        far_restarts: Restarts from admissible random configurations: each module's two
            angles uniform within ``far_scale`` of its theta_max, redrawn until its limits
            hold (:func:`hretr_bench.targets.random_configurations_by_module`).
        far_scale: Fraction of theta_max those draws span.
        finish_radius_m: A FABRIK answer whose tip lies this close to the target [m] (or
            one cut off by the iteration cap) goes to the DLS finish before any restart.
        seed: Seed of the restart draws (the same problem always gets the same restarts).
    """

    near_restarts: int = 3
    near_spread_rad: float = math.radians(10.0)
    far_restarts: int = 8
    far_scale: float = 0.8
    finish_radius_m: float = 1e-2
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("near_restarts", "far_restarts", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise InputError(f"{name} must be an integer >= 0, got {value!r}")
        spread = as_positive("near_spread_rad", self.near_spread_rad)
        object.__setattr__(self, "near_spread_rad", spread)
        object.__setattr__(self, "far_scale", as_in_range("far_scale", self.far_scale, 0.0, 1.0))
        radius = as_positive("finish_radius_m", self.finish_radius_m)
        object.__setattr__(self, "finish_radius_m", radius)

    @classmethod
    def from_options(cls, **options) -> FabrikPlusSettings:
        if not options:
            return _DEFAULT_SETTINGS  # validated once: the common call costs nothing here
        return settings_from_options(cls, "fabrik-plus", options)


_DEFAULT_SETTINGS = FabrikPlusSettings()


def _reached(problem: Problem, out: SolverOutput) -> bool:
    return bool(within_tolerance(problem, *target_errors(problem, out.q)))


def _score(problem: Problem, q: np.ndarray) -> float:
    """How far q is from the target, normal error weighted by the last link [m]."""
    pos, normal = target_errors(problem, q)
    return pos + float(problem.robot.link_lengths_m[-1]) * normal


def _near_restarts(problem: Problem, settings: FabrikPlusSettings) -> list[np.ndarray]:
    rng = np.random.default_rng(settings.seed)
    limit = np.repeat(problem.robot.theta_max_rad, 2)
    steps = rng.uniform(-1.0, 1.0, (settings.near_restarts, problem.robot.nq))
    return [np.clip(problem.q0 + s * settings.near_spread_rad, -limit, limit) for s in steps]


def _far_restarts(problem: Problem, settings: FabrikPlusSettings) -> np.ndarray:
    if settings.far_restarts == 0:
        return np.zeros((0, problem.robot.nq))
    return random_configurations_by_module(
        problem.robot, settings.far_restarts, settings.seed, settings.far_scale
    )


def fabrik_plus_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with FABRIK and, where it gives up, the stages of the module docstring.

    Returns the first stage's answer that reaches the target (tip and normal within their
    tolerances), else the best answer found. ``iterations`` and ``history`` add up every
    stage's; ``info["stages"]`` lists them in order with their status and iterations.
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
        return SolverOutput(out.q, len(hist), hist, status, {"stages": stages})

    first = run("fabrik", fabrik_solve_problem, problem.q0)
    if first.status is Status.CONVERGED or _reached(problem, first):
        return done(first, Status.CONVERGED)
    best, best_score = first, _score(problem, first.q)

    def attempt(name, function, start) -> SolverOutput | None:
        nonlocal best, best_score
        out = run(name, function, start)
        if _reached(problem, out):
            return out
        score = _score(problem, out.q)
        if score < best_score:
            best, best_score = out, score
        return None

    # Crawling (at the cap) or stuck with the tip in place (a normal to turn): a Newton-type
    # finish from FABRIK's answer. Stuck far away: restarts near the start first, whose
    # answers stay close to it (a smooth path), and the finish after them.
    near_tip = target_errors(problem, first.q)[0] <= settings.finish_radius_m
    finish_first = first.status is Status.MAX_ITERATIONS or near_tip
    plan = [("dls", dls_solve_problem, first.q)] if finish_first else []
    plan += [
        (f"fabrik from near restart {i + 1}", fabrik_solve_problem, q)
        for i, q in enumerate(_near_restarts(problem, settings))
    ]
    if not finish_first:
        plan.append(("dls", dls_solve_problem, first.q))
    for i, q in enumerate(_far_restarts(problem, settings)):
        plan.append((f"fabrik from admissible restart {i + 1}", fabrik_solve_problem, q))
        plan.append((f"dls from admissible restart {i + 1}", dls_solve_problem, q))
    for name, function, start in plan:
        out = attempt(name, function, start)
        if out is not None:
            return done(out, Status.CONVERGED)
    last = run("dls from the best", dls_solve_problem, best.q)
    if _reached(problem, last):
        return done(last, Status.CONVERGED)
    if _score(problem, last.q) < best_score:
        best = last
    return done(best, Status.STALLED if best.status is Status.CONVERGED else best.status)


def _read_only(q: np.ndarray) -> np.ndarray:
    q = np.array(q, dtype=float)
    q.setflags(write=False)
    return q
