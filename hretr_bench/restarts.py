"""One restart policy for every solver: seeded admissible starts, the first success kept.

A local method from a bad start (the straight configuration for some targets, or a path's
previous answer against a limit) can end in a basin away from the target although a
feasible answer exists. ``solve(..., restarts=N, seed=S)`` (and ``solve_batch``, and the
experiments) then solves again from each of N starts, in order, until one is judged
converged: the target reached, with every limit holding. The starts are the same for every
solver and target with the same ``N`` and ``S`` (:func:`policy_starts`): where the problem's
start is not the straight configuration (a warm start, a path's previous answer), the
straight one comes first, as the canonical cold start; then admissible configurations, each
drawn module by module (:func:`hretr_bench.targets.random_configurations_by_module`, each
module's angles within ``RESTART_SCALE`` of its theta_max), draw i from the seed ``(S, i)``,
so that the first k draws of N are those of ``restarts=k``. With a scene (a limit added to
the robot, :mod:`hretr_bench.collision`), a draw that collides is drawn again, from the
seeds ``(S, i, j)``, until one is clear (up to ``CLEAR_TRIES``), and the straight
configuration is left out where it collides: the starts are collision-free where they can be.

A restart is a new problem: its start is both the solver's initial point and, for the
least-motion solvers (``ipopt``, ``sqp``), the reference of their objective. Every attempt
is judged by the framework, as one solve is; the answer is the first converged attempt, or
else the best one (admissible before not, then the smaller error). Its ``iterations`` and
``time_s`` add up every attempt's, its ``history`` joins theirs, and ``info["restarts"]``
lists the attempts: which start, the status, iterations, time, errors and worst margin, and
the solver's own stages where it has some (``"sqp>dls-qp>..."``). The first attempt is the
answer of ``restarts=0``, so that one run reports the local method and the policy alike.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from hretr_bench.limits import State, added_limits_hold, worst_margins
from hretr_bench.result import Result
from hretr_bench.targets import random_configurations_by_module
from hretr_bench.validation import as_natural

RESTART_SCALE = 0.8  # restarts draw each module's angles within this share of theta_max
CLEAR_TRIES = 32  # redraws of a start that collides with a scene (_clear_draw)


def restart_starts(robot, restarts: int, seed: int = 0) -> np.ndarray:
    """The policy's starts for ``robot``, (restarts, 2n), read-only: start i drawn from the
    seed ``(seed, i)``, so that they do not depend on how many are asked for. Kept on the
    robot."""
    restarts, seed = as_natural("restarts", restarts), as_natural("seed", seed)

    def draw() -> np.ndarray:
        out = np.empty((restarts, robot.nq))
        for i in range(restarts):
            out[i] = random_configurations_by_module(robot, 1, [seed, i], RESTART_SCALE)[0]
            if robot.added_limits:  # a scene: redrawn (seeds (S, i, j)) until clear
                out[i] = _clear_draw(robot, out[i], seed, i)
        out.setflags(write=False)
        return out

    return robot.memo(("restarts", restarts, seed), draw)


def _clear_draw(robot, q: np.ndarray, seed: int, i: int) -> np.ndarray:
    """Draw i, or where it breaks a limit added to the robot (a start in collision) the
    first of up to ``CLEAR_TRIES`` redraws from the seeds (seed, i, j) that keeps them all,
    else the one nearest to it (the largest worst margin)."""
    best, best_margin = q, float(worst_margins(State(robot, q), robot.added_limits)[0])
    for j in range(1, CLEAR_TRIES + 1):
        if best_margin >= 0.0:
            break
        candidate = random_configurations_by_module(robot, 1, [seed, i, j], RESTART_SCALE)[0]
        margin = float(worst_margins(State(robot, candidate), robot.added_limits)[0])
        if margin > best_margin:
            best, best_margin = candidate, margin
    return best


def policy_starts(problem, restarts: int, seed: int = 0) -> list[tuple[str, np.ndarray]]:
    """The restarts of ``problem``, in order, as (label, q): the straight configuration
    first where the problem's start is another (a warm start that failed: the canonical
    cold start), then the seeded draws of :func:`restart_starts`, ``restarts`` in all."""
    robot = problem.robot
    home = np.array(robot.q_home(), dtype=float)
    home.setflags(write=False)
    out = []
    if restarts and not np.array_equal(problem.q0, home) and added_limits_hold(robot, home):
        out.append(("straight", home))
    draws = restart_starts(robot, restarts - len(out), seed)
    out += [(f"draw {i + 1}", q) for i, q in enumerate(draws)]
    return out


def better(a: Result, b: Result) -> bool:
    """``a`` is a better answer than ``b``: converged first, then admissible, then the
    smaller error (the normal's weighted by the last link)."""

    def key(r: Result):
        normal = 0.0 if r.normal_error_rad is None else r.normal_error_rad
        error = r.position_error_m + float(r.robot.link_lengths_m[-1]) * normal
        return (not r.converged, not r.constraints_ok, error if math.isfinite(error) else math.inf)

    return key(a) < key(b)


def _attempt(label: str, result: Result) -> dict:
    """What ``info["restarts"]`` keeps of one judged attempt: enough to report the local
    method alone (the first attempt) beside the policy."""
    stages = result.info.get("stages")
    return {
        "start": label,
        "status": result.status.value,
        "iterations": result.iterations,
        "time_s": result.time_s,
        "position_error_m": result.position_error_m,
        "normal_error_rad": result.normal_error_rad,
        "worst_margin": result.worst_margin,
        "constraints_ok": result.constraints_ok,
        "stages": ">".join(s["stage"] for s in stages) if stages else "",
    }


def with_restarts(problem, first: Result, solve_from, restarts: int, seed: int) -> Result:
    """The policy's answer: ``first`` (the judged solve from the problem's start) if it
    converged, else the first converged of ``solve_from(problem_i) -> Result`` over the
    starts of :func:`policy_starts`, else the best. See the module docstring."""
    if restarts == 0:
        return first
    attempts = [_attempt("given", first)]
    results = [first]
    best = first
    if not first.converged:
        for i, (label, q) in enumerate(policy_starts(problem, restarts, seed)):
            result = solve_from(replace(problem, q0=q))
            attempts.append(_attempt(f"restart {i + 1}: {label}", result))
            results.append(result)
            if better(result, best):
                best = result
            if result.converged:
                break
    if len(results) == 1:
        info = dict(first.info)
        info["restarts"] = attempts
        return replace(first, info=info)
    info = dict(best.info)
    info["restarts"] = attempts
    info["restart"] = next(i for i, r in enumerate(results) if r is best)  # 0: the start
    return replace(
        best,
        iterations=sum(r.iterations for r in results),
        history=np.concatenate([r.history for r in results]),
        time_s=sum(r.time_s for r in results),
        info=info,
    )


__all__ = ["RESTART_SCALE", "better", "policy_starts", "restart_starts", "with_restarts"]
