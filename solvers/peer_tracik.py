"""TRAC-IK (KDL's Newton iteration and an SQP, raced, with random restarts inside its
timeout; ``pytracik``) as a peer: an optional extra.

TRAC-IK takes only a full pose, so the target normal comes with a rotation about it: the
start's end frame turned by the smallest rotation onto the normal
(:func:`solvers._peer.full_pose_rotation`), a spin the chain has just had. It reads the
robot's URDF (base link ``base``, tip link ``end``), bounds the joints by its box, and its
tolerance ``epsilon`` is the problem's position tolerance (applied by TRAC-IK to every
component of the pose error). It restarts on its own until ``timeout_s``; ``box_restarts``
adds calls from seeded starts after that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trac_ik import TracIK

from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput
from hretr_bench.solvers import _peer
from hretr_bench.validation import as_choice, as_positive

SOLVE_TYPES = ("Speed", "Distance", "Manip1", "Manip2")


@dataclass(frozen=True)
class TracIkSettings:
    """Settings of the TRAC-IK peer.

    Attributes:
        timeout_s: TRAC-IK's time budget per call [s] (its default, 5 ms).
        solve_type: TRAC-IK's strategy, one of :data:`SOLVE_TYPES`.
        box_restarts: Calls from seeded random starts after the problem's start. 0 by default:
            the framework's restart policy (``solve(..., restarts=N)``) is the one every
            solver shares.
        box_seed: Seed of those starts.
    """

    timeout_s: float = 0.005
    solve_type: str = "Speed"
    box_restarts: int = 0
    box_seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "timeout_s", as_positive("timeout_s", self.timeout_s))
        as_choice("solve_type", self.solve_type, SOLVE_TYPES)
        _peer.check_box_restarts(self)


def _solver(robot, settings: TracIkSettings, epsilon: float) -> TracIK:
    key = ("trac-ik", settings.timeout_s, settings.solve_type, epsilon)
    return robot.memo(
        key,
        lambda: TracIK(
            _peer.BASE_FRAME,
            _peer.END_FRAME,
            str(_peer.urdf_path(robot)),
            timeout=settings.timeout_s,
            epsilon=epsilon,
            solver_type=settings.solve_type,
        ),
    )


def tracik_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with TRAC-IK: one call is one iteration here (it iterates and restarts inside
    it, up to ``timeout_s``)."""
    settings = settings_from_options(TracIkSettings, "trac-ik", options)
    robot, target = problem.robot, problem.target
    solver = _solver(robot, settings, float(problem.tol_m))
    rotation = _peer.full_pose_rotation(robot, problem.q0, target.normal)
    lower, upper = robot.joint_limits()

    def attempt(q_start):
        seed = np.clip(q_start, lower, upper)
        q = solver.ik(np.asarray(_peer.aim(problem), dtype=float), rotation, seed)
        found = q is not None
        q = np.asarray(q if found else seed, dtype=float)
        return q, [_peer.errors(problem, q)[0]], found

    info = {"peer": "trac-ik", "full_pose": True}
    return _peer.run_with_restarts(problem, attempt, settings.box_restarts, settings.box_seed, info)
