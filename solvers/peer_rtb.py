"""roboticstoolbox-python's ``ik_LM`` (Levenberg-Marquardt, C++) as a peer: an optional
extra.

The robot is read from its URDF. ``ik_LM`` masks its error in the world frame, so that the
5-D target is given by turning the world: the chain (its ETS) is preceded by the smallest
rotation ``R_w`` that takes the target normal onto the world z axis, the target becomes
``(R_w P_t, R_w R)`` for any R with z axis along the normal (the start's end frame turned
onto it, :func:`solvers._peer.full_pose_rotation`), and the mask ``[1, 1, 1, 1, 1, 0]``
drops the spin about world z, which is the spin about the normal. Without a normal the
mask is ``[1, 1, 1, 0, 0, 0]``. ``ik_LM`` bounds the joints by the URDF's box and restarts
from random configurations of its own (``searches``); its tolerance is on
``E = e^T e / 2``, given as ``tol**2 / 2``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import roboticstoolbox as rtb
from spatialmath import SE3

from hretr_bench import geometry as geo
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput
from hretr_bench.solvers import _peer
from hretr_bench.validation import InputError, as_count

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class RtbSettings:
    """Settings of the roboticstoolbox peer.

    Attributes:
        searches: ``ik_LM``'s ``slimit``: its own tries from random starts (the first from
            the problem's start).
        method: ``ik_LM``'s damping rule: ``chan`` (its default), ``wampler``, ``sugihara``.
    """

    searches: int = 4
    method: str = "chan"

    def __post_init__(self) -> None:
        object.__setattr__(self, "searches", as_count("searches", self.searches))
        if self.method not in ("chan", "wampler", "sugihara"):
            raise InputError(
                f"method must be one of ('chan', 'wampler', 'sugihara'), got {self.method!r}"
            )


def rtb_robot(robot):
    def build():
        with warnings.catch_warnings():  # Robot.URDF is deprecated upstream, still works
            warnings.simplefilter("ignore")
            return rtb.Robot.URDF(str(_peer.urdf_path(robot)))

    return robot.memo(("rtb", "robot"), build)


def rtb_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with ``ik_LM``: one call is one iteration here (its own iterations, summed
    over its searches, are ``info["rtb_iterations"]``)."""
    settings = settings_from_options(RtbSettings, "rtb", options)
    robot, target = problem.robot, problem.target
    model = rtb_robot(robot)
    p = np.asarray(_peer.aim(problem), dtype=float)
    if target.normal is None:
        R_w, mask = np.eye(3), np.array([1, 1, 1, 0, 0, 0], dtype=float)
    else:
        R_w = geo.align_z(np.eye(3), np.asarray(target.normal, dtype=float)).T
        mask = np.array([1, 1, 1, 1, 1, 0], dtype=float)
    rotation = R_w @ _peer.full_pose_rotation(robot, problem.q0, target.normal)
    # the chain's ETS behind a fixed turn of the world (ik_LM ignores a robot's base)
    ets = robot.memo(("rtb", "ets"), lambda: model.ets(end=_peer.END_FRAME))
    turned = rtb.ET.SE3(SE3.Rt(R_w, np.zeros(3)).A) * ets
    lower, upper = robot.joint_limits()
    solution = turned.ik_LM(
        SE3.Rt(rotation, R_w @ p, check=False),
        q0=np.clip(problem.q0, lower, upper),
        ilimit=problem.max_iter,
        slimit=settings.searches,
        tol=0.5 * problem.tol_m**2,
        mask=mask,
        joint_limits=True,
        method=settings.method,
    )
    q = np.asarray(solution.q, dtype=float).reshape(-1)
    success = bool(np.all(solution.success))
    info = {
        "peer": "rtb",
        "library_ok": success,
        "rtb_iterations": int(np.sum(solution.iterations)),
        "searches": int(np.sum(solution.searches)),
    }
    # one library call, one entry of history (its own iterations are in info)
    error = _peer.errors(problem, q)[0]
    return _peer.run_with_restarts(problem, lambda _: (q, [error], success), 0, 0, info)
