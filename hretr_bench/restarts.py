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
And the restarts are informed by the collisions: where the last attempt's answer collides,
the next start is, among its draw and ``AWAY_CANDIDATES`` more (seeds ``(S, i, 1000 + j)``),
the clear one whose bodies that collided keep furthest from the obstacles they collided with
(the distance core's measure, :meth:`hretr_bench.collision.Clearance.core`): the attempt
after a collision starts away from it. The same policy for every solver.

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

from hretr_bench.collision import clearance_of, split_clearance
from hretr_bench.limits import State, added_limits_hold, worst_margins
from hretr_bench.result import Result
from hretr_bench.targets import random_configurations_by_module
from hretr_bench.validation import as_natural

RESTART_SCALE = 0.8  # restarts draw each module's angles within this share of theta_max
CLEAR_TRIES = 32  # redraws of a start that collides with a scene (_clear_draw)
AWAY_CANDIDATES = 8  # draws beside the policy's own after an answer that collides (_away)


def restart_starts(robot, restarts: int, seed: int = 0) -> np.ndarray:
    """The policy's starts for ``robot``, (restarts, 2n), read-only: start i drawn from the
    seed ``(seed, i)``, so that they do not depend on how many are asked for. Kept on the
    robot."""
    restarts, seed = as_natural("restarts", restarts), as_natural("seed", seed)

    def draw() -> np.ndarray:
        out = np.empty((restarts, robot.nq))
        for i in range(restarts):
            out[i] = _drawn(robot, seed, i)
            if robot.added_limits:  # a scene: redrawn (seeds (S, i, j)) until clear
                out[i] = _clear_draw(robot, out[i], seed, i)
        out.setflags(write=False)
        return out

    return robot.memo(("restarts", restarts, seed), draw)


def _drawn(robot, seed: int, *index: int) -> np.ndarray:
    """The seeded admissible draw (seed, *index) of the policy, read-only: kept on the robot
    without a scene's clearance, since it does not depend on the scene (every scene of a
    family's targets draws the same)."""
    free = split_clearance(robot)[0]

    def draw() -> np.ndarray:
        q = random_configurations_by_module(free, 1, [seed, *index], RESTART_SCALE)[0]
        q.setflags(write=False)
        return q

    return free.memo(("restart draw", seed, *index), draw)


def _start_margin(robot, q) -> float:
    """The smallest margin of the limits added to the robot at the start q, < 0 where one
    breaks (a scene's clearance by the distance core, and only where it breaks: >= 0 when
    clear), +inf without."""
    clearance = clearance_of(robot)
    others = tuple(limit for limit in robot.added_limits if limit is not clearance)
    margin = float(worst_margins(State(robot, q), others)[0]) if others else np.inf
    if clearance is not None:
        core = clearance.core(robot)
        margin = min(margin, core.least(q, core.safety_m) - core.safety_m)
    return margin


def _clear_draw(robot, q: np.ndarray, seed: int, i: int) -> np.ndarray:
    """Draw i, or where it breaks a limit added to the robot (a start in collision) the
    first of up to ``CLEAR_TRIES`` redraws from the seeds (seed, i, j) that keeps them all,
    else the one nearest to it (the largest worst margin)."""
    best, best_margin = q, _start_margin(robot, q)
    for j in range(1, CLEAR_TRIES + 1):
        if best_margin >= 0.0:
            break
        candidate = _drawn(robot, seed, i, j)
        margin = _start_margin(robot, candidate)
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


def colliding_pairs(robot, q) -> np.ndarray:
    """The (body, obstacle) pairs of q nearer than the safety distance, (k, 2), by the
    distance core; none without a scene."""
    clearance = clearance_of(robot)
    if clearance is None:
        return np.zeros((0, 2), dtype=np.int64)
    core = clearance.core(robot)
    pairs, _, _, _ = core.near(q, core.safety_m, gradients=False)
    return pairs


def _away(robot, q: np.ndarray, seed: int, i: int, pairs: np.ndarray) -> np.ndarray:
    """Start i of the policy, or, among it and :data:`AWAY_CANDIDATES` draws more from the
    seeds (seed, i, 1000 + j), the clear one (by the distance core) whose ``pairs`` (the
    last answer's colliding bodies and obstacles) are furthest apart: its smallest
    distance the largest. ``q`` itself where no candidate is clear."""
    core = clearance_of(robot).core(robot)
    safety = core.safety_m

    def score(x) -> float:
        if core.least(x, safety) < safety:
            return -np.inf
        D, _ = core.every(x, gradients=False)
        return float(D[pairs[:, 0], pairs[:, 1]].min())

    best, best_score = q, score(q)
    for j in range(1, AWAY_CANDIDATES + 1):
        candidate = _drawn(robot, seed, i, 1000 + j)
        value = score(candidate)
        if value > best_score:
            best, best_score = candidate, value
    return best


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
        last = first
        for i, (drawn, q_drawn) in enumerate(policy_starts(problem, restarts, seed)):
            label, q = drawn, q_drawn
            pairs = colliding_pairs(problem.robot, last.q)
            if len(pairs) and drawn != "straight":  # the last answer collides: start away
                q = _away(problem.robot, q_drawn, seed, i, pairs)
                label = f"{drawn}, away"
            result = solve_from(replace(problem, q0=q))
            last = result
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


__all__ = [
    "AWAY_CANDIDATES",
    "RESTART_SCALE",
    "better",
    "colliding_pairs",
    "policy_starts",
    "restart_starts",
    "with_restarts",
]
