"""What a solver hands back, and how the framework judges it.

A solver returns a :class:`SolverOutput` (joint angles and its own account of the run);
:func:`judge` turns it into the :class:`Result` users see, with the error and the
constraint report computed by the shared Pinocchio model, never taken from the solver.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from hretr_bench.constraints import ConstraintReport
from hretr_bench.geometry import cross3
from hretr_bench.target import Target


class Status(enum.StrEnum):
    """Outcome of a solve, as judged by the shared model."""

    CONVERGED = "converged"  # target within tolerance and (if on) every constraint holds
    INFEASIBLE = "infeasible"  # target within tolerance but a mechanical limit breaks
    MAX_ITERATIONS = "max_iterations"  # the iteration cap came first
    STALLED = "stalled"  # the iteration stopped making progress before reaching the target
    UNREACHABLE = "unreachable"  # the target lies beyond the reach (Eq. 6-7)
    FAILED = "failed"  # the solver stopped for another reason (see Result.info)


@dataclass(frozen=True)
class SolverOutput:
    """A solver's raw answer, before judging.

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
class Result:
    """A judged solve.

    Attributes:
        solver: Registry name of the solver.
        status: See :class:`Status`.
        q: Joint angles [rad], (2n,), in the robot's order.
        points: Centres P0..Pn from Pinocchio FK [m], (n+1, 3).
        normal: End normal from Pinocchio FK, (3,).
        iterations: Iterations the solver ran.
        history: Position error after each iteration [m].
        time_s: Wall time of the solver call [s].
        position_error_m: ||P_n - P_t|| [m] from Pinocchio FK.
        normal_error_rad: Angle between end normal and target normal [rad]; None if the
            target has no normal.
        constraints: The shared evaluator's report for ``q``.
        constraints_checked: Whether the solve was asked to respect the constraints
            (a violation then makes the status ``infeasible``).
        info: Solver-specific details.
    """

    solver: str
    status: Status
    q: np.ndarray
    points: np.ndarray
    normal: np.ndarray
    iterations: int
    history: np.ndarray
    time_s: float
    position_error_m: float
    normal_error_rad: float | None
    constraints: ConstraintReport
    constraints_checked: bool
    info: dict = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def constraints_ok(self) -> bool:
        return self.constraints.ok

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
            "time_s": float(self.time_s),
            "history": [float(e) for e in self.history],
            "info": self.info,
        }


def normal_error_rad(normal: np.ndarray, target: Target) -> float | None:
    """Angle between an end normal and the target's normal [rad], or None."""
    if target.normal is None:
        return None
    c = float(np.clip(np.dot(normal, target.normal), -1.0, 1.0))
    # atan2 of |cross| and dot stays accurate for tiny angles, where acos does not.
    cross = cross3(normal, target.normal)
    return float(np.arctan2(math.sqrt(float(cross @ cross)), c))


def judge(
    robot,
    target: Target,
    out: SolverOutput,
    *,
    solver: str,
    tol_m: float,
    normal_tol_rad: float,
    constraints: bool,
    time_s: float,
) -> Result:
    """Judge a solver's output with the shared FK and constraint evaluator.

    ``converged`` needs the position within ``tol_m``, the normal (if any) within
    ``normal_tol_rad`` and, when ``constraints`` is on, every limit of ``robot.check``.
    A target reached with a broken limit is ``infeasible``; a missed target keeps the
    solver's own reason (``max_iterations``, ``unreachable``, ``failed``).
    """
    q = robot.validate_q(out.q)
    points, normal = robot.forward(q)
    pos_err = float(np.linalg.norm(points[-1] - target.position))
    n_err = normal_error_rad(normal, target)
    report = robot.check(q)
    reached = pos_err <= tol_m and (n_err is None or n_err <= normal_tol_rad)
    if reached:
        status = Status.INFEASIBLE if constraints and not report.ok else Status.CONVERGED
    else:
        status = out.status if out.status is not Status.CONVERGED else Status.MAX_ITERATIONS
    return Result(
        solver=solver,
        status=status,
        q=q,
        points=points,
        normal=normal,
        iterations=int(out.iterations),
        history=np.asarray(out.history, dtype=float),
        time_s=float(time_s),
        position_error_m=pos_err,
        normal_error_rad=n_err,
        constraints=report,
        constraints_checked=bool(constraints),
        info=dict(out.info),
    )
