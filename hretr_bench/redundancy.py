"""Redundancy: many feasible answers to one target, and which of them a user wants.

The trunk has 12 joint DOF for a 5-D task, so a reachable target has a 7-dimensional family
of answers; one solve returns wherever its route lands. :func:`solutions` solves the target
from many seeded admissible starts (the restart policy's draws, module by module:
:func:`hretr_bench.restarts.restart_starts`), keeps the converged answers, ranks them and
returns up to ``k`` that are pairwise at least ``min_distance_rad`` apart in joint space,
best first. Every answer is judged by the framework, as every solve is.

The ranks:

- ``"margin"``: the largest worst *normalised* margin first (:func:`normalised_margins`):
  each limit's margin over the half-width of its admissible range, so that a leg stroke [m]
  and a joint angle [rad] compare: 1 at the middle of the range (a leg at mid-stroke, a
  joint angle of zero), 0 on the limit, negative past it;
- ``"motion"``: the smallest joint-space distance from the start ``q0`` first;
- ``"bend"``: the smallest total bend, the sum of the modules' central U-joint angles
  theta_k (Eq. 15), first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hretr_bench import limits
from hretr_bench.api import solve_batch
from hretr_bench.geometry import bend_angles
from hretr_bench.limits import State
from hretr_bench.problem import DEFAULT_MAX_ITER, DEFAULT_TOL_M, Problem
from hretr_bench.restarts import restart_starts
from hretr_bench.validation import as_choice, as_count, as_natural, as_non_negative

RANKS = ("margin", "motion", "bend")
DEFAULT_MIN_DISTANCE_RAD = 0.05  # about 3 deg: answers closer than this are one answer
DEFAULT_STARTS = 32


def normalised_margins(robot, Q) -> np.ndarray:
    """Every limit's margin over the half-width of its admissible range, for N
    configurations, (N, M): the central U joints' (theta_max - theta) / theta_max, the leg
    strokes' min(L - L_min, L_max - L) / ((L_max - L_min) / 2), the leg U joints' (u_max -
    |phi|) / u_max and the spherical joints' (s_max - s) / s_max, in the robot's leg-frame
    model, then each limit added to the robot over its own scale
    (:func:`hretr_bench.limits.normalised_margins`). 1 at the middle of a range, 0 on its
    limit, negative past it."""
    return limits.normalised_margins(State(robot, Q), robot.limits)


def worst_normalised_margin(robot, Q) -> np.ndarray:
    """The smallest of :func:`normalised_margins` of each configuration, (N,), compiled
    (:func:`hretr_bench.margins.worst_normalised_many`, tested equal to this module's NumPy
    :func:`normalised_margins`)."""
    from hretr_bench import margins  # noqa: PLC0415 - numba, on first use

    Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
    worst = np.empty(Q.shape[0])
    margins.worst_normalised_many(Q, robot.arrays, worst)
    if robot.added_limits:  # the limits the compiled core does not know, by their NumPy own
        added = limits.normalised_margins(State(robot, Q), robot.added_limits)
        worst = np.minimum(worst, added.min(axis=1, initial=np.inf))
    return worst


def total_bend(Q) -> np.ndarray:
    """The sum of the modules' central U-joint angles theta_k [rad] (Eq. 15), (N,)."""
    return bend_angles(np.atleast_2d(np.asarray(Q, dtype=float))).sum(axis=1)


@dataclass(frozen=True)
class Solutions(Sequence):
    """Up to ``k`` distinct converged answers to one target, best first by ``rank``.

    Attributes:
        results: The answers, each a judged :class:`~hretr_bench.result.Result`.
        k: How many were asked for; fewer were found when ``len(self) < k`` (never padded).
        rank: ``"margin"``, ``"motion"`` or ``"bend"``.
        scores: Each answer's ranked quantity (its worst normalised margin, its distance
            from ``q0`` [rad], or its total bend [rad]), in order.
        margins: Each answer's worst normalised margin.
        starts: The starts solved.
        converged: How many of them converged (before the distinct ones were taken).
        min_distance_rad: The least joint-space distance between two answers.
        time_s: The solver's time over every start [s] (each answer's ``time_s`` is its
            share, this over the starts).
    """

    results: tuple
    k: int
    rank: str
    scores: np.ndarray
    margins: np.ndarray
    starts: int
    converged: int
    min_distance_rad: float
    time_s: float = 0.0

    def __len__(self) -> int:
        return len(self.results)

    def __getitem__(self, i):
        return self.results[i]

    @property
    def complete(self) -> bool:
        """Whether ``k`` distinct answers were found."""
        return len(self.results) == self.k

    def summary(self) -> str:
        """One line: how many of ``k`` were found, from how many starts."""
        found = f"{len(self)} of {self.k} distinct answers"
        why = "" if self.complete else " (no more distinct converged answers)"
        return (
            f"{found}{why}, pairwise >= {self.min_distance_rad:g} rad apart, from "
            f"{self.starts} starts ({self.converged} converged), ranked by {self.rank}"
        )

    def __repr__(self) -> str:
        return f"<Solutions: {self.summary()}>"


def _score(rank: str, Q, q_ref, margins) -> np.ndarray:
    """The quantity ranked, smaller first."""
    if rank == "margin":
        return -margins
    if rank == "motion":
        return np.linalg.norm(Q - q_ref, axis=1)
    return total_bend(Q)


def _distinct(order, Q, k: int, min_distance_rad: float) -> list[int]:
    """Greedily, in ``order``, the answers at least ``min_distance_rad`` from every one kept
    before them, ``k`` at most."""
    far = np.linalg.norm(Q[:, None, :] - Q[None, :, :], axis=2) >= min_distance_rad
    chosen: list[int] = []
    for j in order:
        if len(chosen) == k:
            break
        if far[j, chosen].all():
            chosen.append(int(j))
    return chosen


def solutions(
    robot,
    target,
    k: int = 8,
    *,
    solver: str = "fabrik-plus",
    rank: str = "margin",
    min_distance_rad: float = DEFAULT_MIN_DISTANCE_RAD,
    seed: int = 0,
    tol: float = DEFAULT_TOL_M,
    starts: int = DEFAULT_STARTS,
    max_iter: int = DEFAULT_MAX_ITER,
    q0=None,
    normal_tol: float | None = None,
    **options,
) -> Solutions:
    """Up to ``k`` distinct converged answers to ``target``, best first (module docstring).

    Args:
        robot: The robot.
        target: A :class:`~hretr_bench.target.Target`, a position (3,) or a
            ``(position, normal)`` pair.
        k: How many answers at most (an integer >= 1).
        solver: Any registered solver; FABRIK solves every start in one compiled batch.
        rank: ``"margin"``, ``"motion"`` (from ``q0``) or ``"bend"``.
        min_distance_rad: The least Euclidean distance in q [rad] between two answers
            (>= 0; 0.05 rad, about 3 deg, by default).
        seed: Seed of the starts.
        tol: Position tolerance [m]; the normal's is ``normal_tol`` (``tol / d_n``).
        starts: How many starts to solve (an integer >= 1): ``q0`` (the straight
            configuration if None), then ``starts - 1`` seeded admissible draws, module by
            module, as the restart policy draws them.
        max_iter: Iteration cap of each solve.
        **options: The solver's settings; with ``rank="margin"``, ``polish="margin"``
            (fabrik, fabrik-plus) moves each converged answer off its limits first.

    Returns:
        :class:`Solutions`: fewer than ``k`` where fewer distinct converged answers were
        found (``complete`` is False and ``summary()`` says so), never padded.
    """
    k = as_count("k", k)
    starts = as_count("starts", starts)
    as_choice("rank", rank, RANKS)
    min_distance_rad = as_non_negative("min_distance_rad", min_distance_rad)
    seed = as_natural("seed", seed)
    problem = Problem.make(robot, target, tol, max_iter, q0, True, normal_tol)
    Q0 = np.vstack([problem.q0[None, :], restart_starts(robot, starts - 1, seed)])
    P = np.repeat(np.asarray(problem.target.position)[None, :], starts, axis=0)
    normal = problem.target.normal
    N = None if normal is None else np.repeat(np.asarray(normal)[None, :], starts, axis=0)
    batch = solve_batch(
        robot,
        P,
        N,
        tol=problem.tol_m,
        max_iter=max_iter,
        q0=Q0,
        normal_tol=problem.normal_tol_rad,
        solver=solver,
        **options,
    )
    ok = np.flatnonzero(batch.converged)
    Q = batch.q[ok]
    margins = worst_normalised_margin(robot, Q) if ok.size else np.zeros(0)
    scores = _score(rank, Q, problem.q0, margins)
    chosen = _distinct(np.argsort(scores, kind="stable"), Q, k, min_distance_rad)
    share = batch.time_s / starts
    results = []
    for j in chosen:  # as the batch judged them (a batch keeps no tip history)
        i = int(ok[j])
        info = {"start": i, "start_q": Q0[i].tolist()}
        results.append(batch.result(i, robot, time_s=share, info=info))
    return Solutions(
        results=tuple(results),
        k=k,
        rank=rank,
        scores=margins[chosen] if rank == "margin" else scores[chosen],
        margins=margins[chosen],
        starts=starts,
        converged=int(ok.size),
        min_distance_rad=min_distance_rad,
        time_s=float(batch.time_s),
    )


__all__ = [
    "DEFAULT_MIN_DISTANCE_RAD",
    "DEFAULT_STARTS",
    "RANKS",
    "Solutions",
    "normalised_margins",
    "solutions",
    "total_bend",
    "worst_normalised_margin",
]
