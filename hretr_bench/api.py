"""The entry points every solver is reached through: one target, or many.

Both follow one pipeline: validate into a problem (:mod:`hretr_bench.problem`), call the
registered solver through its interface (:mod:`hretr_bench.solvers`), and judge the answer
with the shared model (:mod:`hretr_bench.result`).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from hretr_bench import solvers
from hretr_bench.collision import with_scene
from hretr_bench.problem import (
    DEFAULT_MAX_ITER,
    DEFAULT_TOL_M,
    BatchProblem,
    Problem,
    available_cores,
)
from hretr_bench.restarts import with_restarts
from hretr_bench.result import (
    BatchOutput,
    BatchResult,
    Result,
    SolverOutput,
    Status,
    judge,
    judge_batch,
)
from hretr_bench.validation import as_count, as_flag, as_natural


def solve(
    robot,
    target,
    solver: str = "fabrik",
    tol: float = DEFAULT_TOL_M,
    max_iter: int = DEFAULT_MAX_ITER,
    q0=None,
    constraints: bool = True,
    normal_tol: float | None = None,
    restarts: int = 0,
    seed: int = 0,
    scene=None,
    withhold_scene: bool = False,
    **options,
) -> Result:
    """Solve the inverse displacement of ``robot`` for ``target`` with a registered solver.

    Args:
        robot: A :class:`~hretr_bench.robot.Robot`.
        target: A :class:`~hretr_bench.target.Target`, or a position (3,), or a
            ``(position, normal)`` pair.
        solver: Registry name (``hretr_bench.solvers.available()``).
        tol: Position tolerance epsilon [m].
        max_iter: Iteration cap.
        q0: Start configuration [rad], (2n,); the straight configuration if None.
        constraints: Enforce the mechanical limits (and judge the result by them).
        normal_tol: Normal tolerance [rad]; ``tol / d_n`` if None.
        restarts: Where the answer from ``q0`` is not judged converged, solve again from up
            to this many seeded admissible starts, the same for every solver, keeping the
            first converged answer (:mod:`hretr_bench.restarts`; ``info["restarts"]`` lists
            the attempts).
        seed: Seed of those starts.
        scene: Obstacles (:class:`~hretr_bench.scene.Scene`, a list of obstacles, a scene
            file's path, or a :class:`~hretr_bench.collision.Clearance` with its own
            collision model): the answer is judged by the clearance too (``collision``: an
            answer that reaches the target but collides is ``infeasible``), and the solver
            is given it in its own way (``docs/obstacles.md``). An empty scene is none.
        withhold_scene: Judge by the scene's clearance but solve without it: the
            obstacle-unaware baseline (with ``restarts``, sample and reject).
        **options: Solver-specific settings; unknown ones raise ``ValueError``.

    Returns:
        The :class:`~hretr_bench.result.Result`, judged by the shared FK and ``robot.check``.
    """
    restarts, seed = as_natural("restarts", restarts), as_natural("seed", seed)
    withhold_scene = as_flag("withhold_scene", withhold_scene)
    function = solvers.get(solver)
    judged = with_scene(robot, scene)
    problem = Problem.make(judged, target, tol, max_iter, q0, constraints, normal_tol)

    unaware = robot if withhold_scene and judged is not robot else None
    attempt = _attempt(function, solver, options, unaware)
    return with_restarts(problem, attempt(problem), attempt, restarts, seed)


def solve_batch(
    robot,
    positions,
    normals=None,
    tol: float = DEFAULT_TOL_M,
    max_iter: int = DEFAULT_MAX_ITER,
    q0=None,
    constraints: bool = True,
    normal_tol: float | None = None,
    chain: bool = False,
    solver: str = "fabrik",
    workers: int | None = None,
    restarts: int = 0,
    seed: int = 0,
    scene=None,
    withhold_scene: bool = False,
    **options,
) -> BatchResult:
    """Solve N targets; judged like :func:`solve`, target by target, vectorised.

    FABRIK runs them all in one call of its compiled kernel; a solver without a batch
    function solves them one by one through the same interface.

    Args:
        robot: The robot.
        positions: Target positions [m], (N, 3).
        normals: Target normals, (N, 3) (normalised here), or None for position only.
        tol: Position tolerance [m]. max_iter: Iteration cap per target.
        q0: Start configuration(s): (2n,) for all, or (N, 2n); straight if None.
        constraints: Enforce the mechanical limits.
        normal_tol: Normal tolerance [rad]; ``tol / d_n`` if None.
        chain: Solve the targets as a path: each after the first starts from the previous
            answer (the first from ``q0``), as the paper's trajectories do.
        solver: Registry name.
        workers: Threads for FABRIK's compiled kernel (default: every core this process
            may use); the answers do not depend on it. A path (``chain``) runs on one, and
            solvers without a batch kernel solve one target at a time.
        restarts: The restart policy of :func:`solve`, for each target not judged
            converged: its restarts are solved one target at a time, after the batch (for a
            path, before the next target, which starts from the answer kept).
            ``BatchResult.restart`` says which attempt gave each answer (0: the start).
        seed: Seed of the restarts' starts.
        scene, withhold_scene: As :func:`solve`: every answer is judged by the scene's
            clearance, and the solver given it unless withheld.
        **options: The solver's settings (for FABRIK, :class:`~hretr_bench.solvers.fabrik.
            FabrikSettings` fields; ``refine`` is not compiled and is refused here).
    """
    restarts, seed = as_natural("restarts", restarts), as_natural("seed", seed)
    withhold_scene = as_flag("withhold_scene", withhold_scene)
    function = solvers.get(solver)
    plain, robot = robot, with_scene(robot, scene)
    unaware = plain if withhold_scene and robot is not plain else None
    batch = BatchProblem.make(
        robot, positions, normals, tol, max_iter, q0, constraints, normal_tol, chain
    )
    threads = available_cores() if workers is None else as_count("workers", workers)
    if restarts and chain:
        return _path_with_restarts(
            function, batch, solver, threads, restarts, seed, options, unaware
        )
    start = time.perf_counter()
    given = batch if unaware is None else replace(batch, robot=unaware)
    out = function.solve_batch(given, workers=workers, **options)
    elapsed = time.perf_counter() - start
    result = judge_batch(batch, out, solver=solver, time_s=elapsed, workers=threads)
    if not restarts or result.converged.all():
        return result
    # the targets the batch missed, each through the one-target policy
    Q, iterations = out.q.copy(), np.array(out.iterations)
    status = np.array(result.status, dtype=object)  # a longer status may replace a short one
    restart = np.zeros(len(batch), dtype=np.int64)
    start = time.perf_counter()
    for i in np.flatnonzero(~result.converged):
        problem = batch.problem(i)
        first = judge(problem, _row(out, i), solver=solver, time_s=0.0)
        attempt = _attempt(function, solver, options, unaware)
        kept = with_restarts(problem, first, attempt, restarts, seed)
        Q[i], iterations[i], status[i] = kept.q, kept.iterations, kept.status.value
        restart[i] = kept.info.get("restart", 0)
    elapsed += time.perf_counter() - start
    out = BatchOutput(Q, iterations, status.astype(str))
    result = judge_batch(batch, out, solver=solver, time_s=elapsed, workers=threads)
    return replace(result, restart=restart)


def _row(out: BatchOutput, i: int) -> SolverOutput:
    return SolverOutput(out.q[i], int(out.iterations[i]), np.zeros(0), Status(out.status[i]))


def _attempt(function, solver: str, options: dict, unaware=None):
    """One judged solve of a problem by ``function``, timed: what the policy repeats. With
    ``unaware`` (the robot without the scene's clearance) the solver is given that robot,
    and the answer judged by the problem's."""

    reference = _asks_reference(solver, options)

    def attempt(problem: Problem) -> Result:
        start = time.perf_counter()
        given = problem if unaware is None else replace(problem, robot=unaware)
        out = function.solve(given, **options)
        elapsed = time.perf_counter() - start
        return judge(problem, out, solver=solver, time_s=elapsed, reference=reference)

    return attempt


def _asks_reference(solver: str, options: dict) -> bool:
    """Whether the options ask for the solver's NumPy reference, as its registration
    declares it (``variants["reference"]``, FABRIK's ``backend="reference"``): then the
    judge is the NumPy evaluator too, so that such a solve loads nothing compiled. What is
    asked, not what the solver says: the judge reads nothing of its ``info``."""
    if not options:  # a variant is a set of options: with none, none is asked
        return False
    variant = solvers.declaration(solver).variants.get("reference")
    return variant is not None and all(options.get(k) == v for k, v in variant.items())


def _path_with_restarts(function, batch, solver, threads, restarts, seed, options, unaware):
    """A path (``chain``) under the restart policy: target by target, each from the answer
    kept for the one before."""
    N = len(batch)
    Q = np.empty((N, batch.robot.nq))
    iterations = np.empty(N, dtype=np.int64)
    status = np.empty(N, dtype=object)
    restart = np.zeros(N, dtype=np.int64)
    attempt = _attempt(function, solver, options, unaware)
    start = time.perf_counter()
    for i in range(N):
        problem = batch.problem(i, Q[i - 1] if i > 0 else None)
        kept = with_restarts(problem, attempt(problem), attempt, restarts, seed)
        Q[i], iterations[i], status[i] = kept.q, kept.iterations, kept.status.value
        restart[i] = kept.info.get("restart", 0)
    elapsed = time.perf_counter() - start
    out = BatchOutput(Q, iterations, status.astype(str))
    result = judge_batch(batch, out, solver=solver, time_s=elapsed, workers=threads)
    return replace(result, restart=restart)
