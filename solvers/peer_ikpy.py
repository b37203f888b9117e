"""ikpy (an optimiser on the URDF's chain, scipy's least squares) as a peer: an optional
extra.

The chain is read from the robot's URDF (:func:`solvers._peer.urdf_path`): ikpy's links are
its origin, the 12 revolute joints and the fixed end link, of which the joints are active.
The target is 5-D, as ours: ``orientation_mode="Z"`` asks for the end frame's z axis (the
end normal) along the target normal, whatever its spin. ikpy bounds the joints by the
URDF's box and knows no other limit.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from ikpy.chain import Chain

from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput
from hretr_bench.solvers import _peer


@dataclass(frozen=True)
class IkpySettings:
    """Settings of the ikpy peer.

    Attributes:
        box_restarts: Seeded random starts in the joint box after the problem's start. 0 by default:
            the framework's restart policy (``solve(..., restarts=N)``) is the one every
            solver shares.
        box_seed: Seed of those starts.
    """

    box_restarts: int = 0
    box_seed: int = 0

    def __post_init__(self) -> None:
        _peer.check_box_restarts(self)


def ikpy_chain(robot) -> Chain:
    def build() -> Chain:
        mask = [False] + [True] * robot.nq + [False]
        with warnings.catch_warnings():  # ikpy warns about URDF details it does not use
            warnings.simplefilter("ignore")
            return Chain.from_urdf_file(
                str(_peer.urdf_path(robot)),
                base_elements=[_peer.BASE_FRAME],
                active_links_mask=mask,
            )

    return robot.memo(("ikpy", "chain"), build)


def ikpy_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with ikpy from the problem's start, then from seeded restarts. One library
    call is one iteration here (ikpy runs scipy's optimiser inside it, up to ``max_iter``)."""
    settings = settings_from_options(IkpySettings, "ikpy", options)
    chain = ikpy_chain(problem.robot)
    target = problem.target
    lower, upper = problem.robot.joint_limits()

    def attempt(q_start):
        initial = np.zeros(len(chain.links))
        # ikpy refuses a start outside its bounds: a warm start past the box is clipped
        initial[1:-1] = np.clip(q_start, lower, upper)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            angles = chain.inverse_kinematics(
                target_position=_peer.aim(problem),
                target_orientation=None if target.normal is None else target.normal,
                orientation_mode=None if target.normal is None else "Z",
                initial_position=initial,
                max_iter=problem.max_iter,
            )
        q = np.asarray(angles[1:-1], dtype=float)
        return q, [_peer.errors(problem, q)[0]], True

    info = {"peer": "ikpy"}
    return _peer.run_with_restarts(problem, attempt, settings.box_restarts, settings.box_seed, info)
