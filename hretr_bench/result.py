"""What a solver hands back, and how the framework judges it.

A solver returns a :class:`SolverOutput` for one problem, or a :class:`BatchOutput` for a
batch: joint angles and its own account of the run. :func:`judge` and :func:`judge_batch`
turn them into the :class:`Result` and :class:`BatchResult` users see, with the errors and
the limits computed by the shared model, never taken from the solver, and the status decided
by one rule (:func:`decide_status`) for one target and for many.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from functools import cache, cached_property

import numpy as np

from hretr_bench.constraints import ConstraintReport
from hretr_bench.geometry import angle_between
from hretr_bench.limits import FEASIBLE_TOL, MECHANISM, State, held_margins, worst_margins
from hretr_bench.threads import run_chunks
from hretr_bench.validation import InputError


class Status(enum.StrEnum):
    """Outcome of a solve, as judged by the shared model."""

    CONVERGED = "converged"  # target within tolerance, (if on) every limit holding, clear
    INFEASIBLE = "infeasible"  # target within tolerance but a limit breaks or it collides
    MAX_ITERATIONS = "max_iterations"  # the iteration cap came first
    STALLED = "stalled"  # the iteration stopped making progress before reaching the target
    UNREACHABLE = "unreachable"  # the target lies beyond the reach (Eq. 6-7)
    FAILED = "failed"  # the solver stopped for another reason (see Result.info)


@dataclass(frozen=True)
class SolverOutput:
    """A solver's raw answer to one problem, before judging.

    Attributes:
        q: Joint angles [rad], (2n,).
        iterations: Iterations the solver ran.
        history: Tip position error after each iteration [m], (iterations,).
        status: The solver's own reason for stopping, used when the target is missed.
        info: Anything solver specific (its own timings, return codes), JSON-able.
    """

    q: np.ndarray
    iterations: int
    history: np.ndarray
    status: Status = Status.MAX_ITERATIONS
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class BatchOutput:
    """A solver's raw answers to a :class:`~hretr_bench.problem.BatchProblem`.

    Attributes:
        q: Joint angles [rad], (N, 2n).
        iterations: (N,) ints.
        status: The solver's own reasons for stopping, as :class:`Status` values, (N,).
    """

    q: np.ndarray
    iterations: np.ndarray
    status: np.ndarray


_VALUES = np.array([status.value for status in Status])  # converged first
_CODE = {value: code for code, value in enumerate(_VALUES.tolist())}
_ONE_BY_ONE = 8  # decide_status: up to this many answers, one by one (no array passes)


def decide_status(reached, feasible, constraints: bool, unreachable, own, clear=True):
    """The judged status of one answer (a :class:`Status`) or of many (arrays of its values).

    ``converged`` needs the target reached, every limit of the world (a scene's clearance,
    ``clear``) holding and, when ``constraints`` is on, every limit (``feasible``); a
    target reached with a broken limit is ``infeasible``. A missed target is
    ``unreachable`` when it lies beyond the reach, otherwise the solver's own reason
    (``max_iterations``, ``stalled``, ``failed``; a solver's claim of ``converged`` that the
    model does not confirm counts as ``max_iterations``).
    """
    if not isinstance(reached, np.ndarray) and not isinstance(own, np.ndarray):  # one answer
        if reached:
            held = feasible if constraints else clear
            return Status.CONVERGED if held else Status.INFEASIBLE
        if unreachable:
            return Status.UNREACHABLE
        own = Status(own)
        return Status.MAX_ITERATIONS if own is Status.CONVERGED else own
    own = np.asarray(own).tolist()  # Python strings: one dict look-up each
    if len(own) <= _ONE_BY_ONE:  # a few answers: each by the one-answer rule above
        held = feasible if constraints else clear
        many = [np.ndim(v) > 0 for v in (held, unreachable)]
        return _VALUES[
            [
                _CODE[decide_status(
                    bool(reached[i]), bool(held[i] if many[0] else held), True,
                    bool(unreachable[i] if many[1] else unreachable), value,
                ).value]
                for i, value in enumerate(own)
            ]
        ]  # fmt: skip
    codes = np.fromiter([_CODE[value] for value in own], np.int64, len(own))
    codes[codes == _CODE["converged"]] = _CODE["max_iterations"]
    codes = np.where(unreachable, _CODE["unreachable"], codes)
    held = feasible if constraints else clear
    codes = np.where(reached, np.where(held, 0, _CODE["infeasible"]), codes)
    return _VALUES[codes]


def verdict(robot, Q, mechanism: np.ndarray, state: State | None = None):
    """The judge's verdict on the limits of configurations Q (N, 2n), given the
    mechanism's worst margins (N,) (compiled or not; ``state``: Q's, where it is made
    already): (the smallest margin of every limit
    the robot holds, every limit holding within its tolerance, every limit of the world
    holding), each (N,). Any limit added to the robot is measured by its NumPy margins, to
    its own tolerance (:attr:`hretr_bench.limits.Limit.tolerance`: a scene's clearance,
    1e-9 m); the mechanism's to :data:`~hretr_bench.limits.FEASIBLE_TOL`."""
    worst = np.asarray(mechanism, dtype=float)
    feasible = worst >= -FEASIBLE_TOL
    clear = np.ones(worst.shape, dtype=bool)
    added = robot.added_limits
    if added:
        world = tuple(limit for limit in added if limit.world_limit)
        others = tuple(limit for limit in added if not limit.world_limit)
        state = State(robot, Q) if state is None else state
        low_world, held_world = held_margins(state, world)
        low_others, held_others = held_margins(state, others)
        worst = np.minimum(worst, np.minimum(low_world, low_others))
        clear = held_world >= 0.0
        feasible = feasible & clear & (held_others >= 0.0)
    return worst, feasible, clear


def _time_text(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.3g} us"
    return f"{seconds * 1e3:.3g} ms" if seconds < 1.0 else f"{seconds:.3g} s"


@dataclass(frozen=True, repr=False)
class Result:
    """A judged solve.

    Attributes:
        solver: Registry name of the solver.
        status: See :class:`Status`.
        q: Joint angles [rad], (2n,), in the robot's order.
        normal: End normal from Pinocchio FK, (3,).
        iterations: Iterations the solver ran.
        history: Position error after each iteration [m].
        time_s: Wall time of the solver call [s].
        position_error_m: ||P_n - P_t|| [m] from Pinocchio FK.
        normal_error_rad: Angle between end normal and target normal [rad]; None if the
            target has no normal.
        worst_margin: Smallest margin of every limit (``Robot.check(q).worst_margin``,
            compiled: :mod:`hretr_bench.margins`) [rad or m]; < 0 where one breaks.
        reached: The tip within the tolerance and the normal (if the target has one)
            within the normal tolerance, limits aside (:func:`within_tolerance`): a
            ``converged`` answer is reached, and so is an ``infeasible`` one.
        constraints_ok: Every limit holds, each within its tolerance (round-off: 1e-12;
            a scene's clearance, measured by coal, 1e-9 m), whether or not the solve
            enforced them (:func:`verdict`).
        info: Solver-specific details.
        robot: The robot judged on (for :attr:`constraints`).

    ``constraints``, the shared evaluator's full report (every value, margin and violation),
    and ``points``, the centres P0..Pn from Pinocchio FK [m] (n+1, 3), are built on first
    access: the judge needs only the tip, the end normal and the worst margin.
    """

    solver: str
    status: Status
    q: np.ndarray
    normal: np.ndarray
    iterations: int
    history: np.ndarray
    time_s: float
    position_error_m: float
    normal_error_rad: float | None
    worst_margin: float
    reached: bool
    constraints_ok: bool
    info: dict = field(default_factory=dict)
    robot: object = field(default=None, repr=False, compare=False)

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @cached_property
    def points(self) -> np.ndarray:
        """Centres P0..Pn from Pinocchio FK [m], (n+1, 3), computed on first use."""
        if self.robot is None:
            raise InputError("this Result was made without its robot: no centres")
        return self.robot.forward(self.q)[0]

    @cached_property
    def constraints(self) -> ConstraintReport:
        """The shared evaluator's report for ``q`` (``Robot.check``), built on first use."""
        if self.robot is None:
            raise InputError("this Result was made without its robot: no constraint report")
        return self.robot.check(self.q)

    def __repr__(self) -> str:
        """One line: the solver, status, iterations, errors, worst margin and time (the
        arrays stay attributes)."""
        normal = (
            "" if self.normal_error_rad is None
            else f", normal {math.degrees(self.normal_error_rad):.3g} deg"
        )  # fmt: skip
        return (
            f"<Result {self.solver}: {self.status.value}, {self.iterations} iterations, "
            f"tip {self.position_error_m * 1e3:.3g} mm{normal}, worst margin "
            f"{self.worst_margin:.3g}, {_time_text(self.time_s)}>"
        )

    def summary(self) -> str:
        """A few readable lines: what :func:`repr` says, spelt out, and which limit is
        closest or broken (the full report is :attr:`constraints`)."""
        lines = [
            f"{self.solver}: {self.status.value} after {self.iterations} iterations "
            f"in {_time_text(self.time_s)}",
            f"tip error {self.position_error_m * 1e3:.3g} mm"
            + (
                ""
                if self.normal_error_rad is None
                else f", normal error {math.degrees(self.normal_error_rad):.3g} deg"
            )
            + (", within tolerance" if self.reached else ", outside the tolerance"),
        ]
        if self.robot is not None:
            report = self.constraints
            lines.append(f"limits: {report.summary()}")
            if report.closest is not None:
                where, distance = report.closest
                lines.append(f"closest pair: {where}, {distance * 1e3:.3g} mm apart")
        else:
            lines.append(f"limits: worst margin {self.worst_margin:.3g}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """JSON-able summary (SI units; ``q`` in radians in the robot's order)."""
        return {
            "solver": self.solver,
            "status": self.status.value,
            "converged": self.converged,
            "iterations": int(self.iterations),
            "q": self.q.tolist(),
            "points": self.points.tolist(),
            "position_error_m": float(self.position_error_m),
            "normal_error_rad": (
                None if self.normal_error_rad is None else float(self.normal_error_rad)
            ),
            "constraints_ok": self.constraints_ok,
            "violations": [v.as_dict() for v in self.constraints.violations],
            **_closest(self.constraints),
            "time_s": float(self.time_s),
            "history": [float(e) for e in self.history],
            "info": self.info,
        }


def _closest(report) -> dict:
    """The closest pair of a scene, for :meth:`Result.as_dict` (nothing without one)."""
    if report.closest is None:
        return {}
    where, distance = report.closest
    return {"closest_pair": where, "closest_distance_m": distance}


@dataclass(frozen=True)
class BatchResult:
    """Judged answers for N targets, as arrays.

    Attributes:
        q: Joint angles [rad], (N, 2n).
        status: Status values (``converged``, ``infeasible``, ...), (N,).
        iterations: (N,).
        position_error_m: (N,). normal_error_rad: (N,), NaN without normals.
        worst_margin: Smallest constraint margin of each answer, (N,).
        reached: Each tip (and normal) within tolerance, limits aside, (N,) bools: the
            rule of :attr:`Result.reached`.
        constraints_ok: Every limit of each answer holding, (N,) bools
            (:attr:`Result.constraints_ok`).
        time_s: Wall time of the solver over all targets [s].
        solver: Registry name of the solver.
        restart: Under the restart policy (``solve_batch(..., restarts=N)``), which attempt
            gave each answer, (N,) ints: 0 the target's own start, i the i-th restart; None
            without restarts.
        end_normal: Each answer's end normal, (N, 3), as the judge computed it.
    """

    q: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    position_error_m: np.ndarray
    normal_error_rad: np.ndarray
    worst_margin: np.ndarray
    reached: np.ndarray
    constraints_ok: np.ndarray
    time_s: float
    solver: str = "fabrik"
    restart: np.ndarray | None = None
    end_normal: np.ndarray | None = None

    @property
    def converged(self) -> np.ndarray:
        return self.status == Status.CONVERGED.value

    def result(self, i: int, robot, *, time_s: float = 0.0, info: dict | None = None) -> Result:
        """Answer i as a :class:`Result`, with the batch judge's verdict and values (the
        judge of :func:`judge`, row by row: ``tests/test_batch.py``); no tip history."""
        n_err = float(self.normal_error_rad[i])
        return Result(
            solver=self.solver,
            status=Status(self.status[i]),
            q=self.q[i].copy(),
            normal=self.end_normal[i].copy(),
            iterations=int(self.iterations[i]),
            history=np.zeros(0),
            time_s=float(time_s),
            position_error_m=float(self.position_error_m[i]),
            normal_error_rad=None if math.isnan(n_err) else n_err,
            worst_margin=float(self.worst_margin[i]),
            reached=bool(self.reached[i]),
            constraints_ok=bool(self.constraints_ok[i]),
            info={} if info is None else dict(info),
            robot=robot,
        )

    def __len__(self) -> int:
        return self.status.shape[0]


def within_tolerance(problem, position_error_m, normal_error_rad):
    """The one rule of "reached": the tip within ``problem.tol_m`` and the normal within
    ``problem.normal_tol_rad`` (pass 0 for a target without a normal), for one answer or
    for arrays of them (a :class:`~hretr_bench.problem.BatchProblem`'s)."""
    return (position_error_m <= problem.tol_m) & (normal_error_rad <= problem.normal_tol_rad)


def target_errors(problem, q: np.ndarray) -> tuple[float, float]:
    """Tip error [m] and normal error [rad] of ``q`` for ``problem`` (0 without a normal),
    by the judge's own Pinocchio FK (:meth:`Robot.end_pose`, 5 us): what a solver composing
    others, or an adapter, checks before the judge sees its answer."""
    q = np.asarray(q, dtype=float)
    if not np.isfinite(q).all():  # a library's failed answer: nowhere near the target
        return math.inf, math.inf
    tip, normal = problem.robot.end_pose(q)
    e = tip - problem.target.position
    position = math.hypot(e[0], e[1], e[2])
    if problem.target.normal is None:
        return position, 0.0
    return position, float(angle_between(normal, problem.target.normal))


def reaches(problem, q: np.ndarray) -> bool:
    """Whether ``q`` reaches ``problem``'s target by :func:`within_tolerance` (limits
    aside), from :func:`target_errors`: the check of a solver composing others."""
    return bool(within_tolerance(problem, *target_errors(problem, q)))


def judge(
    problem, out: SolverOutput, *, solver: str, time_s: float, reference: bool = False
) -> Result:
    """Judge a solver's answer to ``problem`` with Pinocchio FK and the worst margin of
    every limit the robot holds (``Robot.check``'s: the mechanism's compiled,
    :func:`worst_margin`; the full report on demand). With ``reference`` the evaluator is
    ``Robot.check``'s NumPy one, equal to the compiled to round-off
    (``tests/test_margins.py``), which loads no numba (the command line's first solve).
    Nothing is taken from the solver's ``info``.

    The target counts as reached with the position within ``problem.tol_m`` and the normal
    (if any) within ``problem.normal_tol_rad``; the status follows :func:`decide_status`.
    """
    robot, target = problem.robot, problem.target
    q = robot.validate_q(out.q)
    tip, normal = robot.end_pose_of_valid(q)
    (x, y, z), (tx, ty, tz) = tip.tolist(), target.position.tolist()
    pos_err = math.hypot(x - tx, y - ty, z - tz)  # no overflow for far targets
    n_err = None if target.normal is None else float(angle_between(normal, target.normal))
    state = None
    if reference:  # the mechanism's limits by the NumPy evaluator
        state = State(robot, q)
        mechanism = float(worst_margins(state, MECHANISM)[0])
    else:
        mechanism = float(_margins().worst_margin(q, robot.arrays))
    if robot.added_limits:
        verdicts = verdict(robot, q[None], np.array([mechanism]), state)
        worst, feasible, clear = (v[0] for v in verdicts)
    else:  # the mechanism's limits alone: verdict's rule, without its arrays
        worst, feasible, clear = mechanism, mechanism >= -FEASIBLE_TOL, True
    reached = within_tolerance(problem, pos_err, 0.0 if n_err is None else n_err)
    status = decide_status(
        reached, bool(feasible), problem.constraints, problem.unreachable, out.status, bool(clear)
    )
    return Result(
        solver=solver,
        status=status,
        q=q,
        normal=normal,
        iterations=int(out.iterations),
        history=np.asarray(out.history, dtype=float),
        time_s=float(time_s),
        position_error_m=pos_err,
        normal_error_rad=n_err,
        worst_margin=float(worst),
        reached=bool(reached),
        constraints_ok=bool(feasible),
        info=dict(out.info),
        robot=robot,
    )


def worst_margin(robot, q: np.ndarray) -> float:
    """The smallest margin of every limit ``robot`` holds at ``q`` [m or rad]: the
    mechanism's by the compiled core (:func:`hretr_bench.margins.worst_margin`), any added
    limit by its own NumPy margins. What the judge, and every solver that keeps the limits
    by the judge's measure (``sqp``, ``dls-qp``), evaluate."""
    return _margins().evaluator(robot)(q)


def _compiled_judge_many(batch, Q: np.ndarray, workers: int):
    """Tips (N, 3), end normals (N, 3), the mechanism's worst margins (N,) and tip and
    normal errors (N,) of the rows of Q for the batch's targets, compiled."""
    margins = _margins()
    robot, N = batch.robot, Q.shape[0]
    tips, ends, worst = np.empty((N, 3)), np.empty((N, 3)), np.empty(N)
    errors, angles = np.empty(N), np.empty(N)
    normals = batch.normals if batch.normals is not None else batch.positions  # unread
    arrays, targets, has_normal = robot.arrays, batch.positions, batch.normals is not None

    def judge(lo: int, hi: int) -> None:
        margins.judge_many(
            Q[lo:hi], arrays, targets[lo:hi], normals[lo:hi], has_normal, tips[lo:hi],
            ends[lo:hi], worst[lo:hi], errors[lo:hi], angles[lo:hi],
        )  # fmt: skip

    run_chunks(judge, N, workers, min_per_thread=256)  # 2-5 us a row
    return tips, ends, worst, errors, angles


@cache
def _margins():
    """The compiled judge's module, imported on first use: the model imports no numba."""
    from hretr_bench import margins  # noqa: PLC0415

    return margins


def judge_batch(
    batch, out: BatchOutput, *, solver: str, time_s: float, workers: int = 1
) -> BatchResult:
    """:func:`judge` for a :class:`~hretr_bench.problem.BatchProblem`, vectorised.

    The tip, normal, their errors and the worst margin of every answer come from one
    compiled call (:func:`hretr_bench.margins.judge_many`, on ``workers`` threads: the
    point chain of :meth:`Robot.forward_many`, tested equal to Pinocchio's FK, and
    ``Robot.check``'s worst margin, tested equal to it), with any limit added to the robot
    by its NumPy margins (:func:`verdict`).
    """
    Q = np.ascontiguousarray(out.q, dtype=float)
    _, ends, mechanism, pos_err, n_err = _compiled_judge_many(batch, Q, workers)
    margins, feasible, clear = verdict(batch.robot, Q, mechanism)
    reached = within_tolerance(batch, pos_err, 0.0 if batch.normals is None else n_err)
    status = decide_status(
        reached, feasible, batch.constraints, batch.unreachable, np.asarray(out.status), clear
    )
    return BatchResult(
        q=Q,
        status=status,
        iterations=np.asarray(out.iterations),
        position_error_m=pos_err,
        normal_error_rad=n_err,
        worst_margin=margins,
        reached=reached,
        constraints_ok=feasible,
        time_s=float(time_s),
        solver=solver,
        end_normal=ends,
    )
