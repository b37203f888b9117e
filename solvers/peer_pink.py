"""pink (differential IK on Pinocchio, a QP per step) as a peer: an optional extra.

The robot is read from its URDF (:func:`solvers._peer.urdf_path`) into a Pinocchio model of
pink's own. The task is a ``FrameTask`` on the end frame with position cost 1 and
orientation cost [1, 1, 0]: pink's orientation error is in the end frame, so the cost on the
spin about the end normal is zero and the target is 5-D, as ours. Each step solves pink's QP
(``solve_ik``, the URDF's joint box as its configuration limit) and integrates the velocity
over ``dt``; it stops when the shared FK confirms the tip and the normal, after
``problem.max_iter`` steps, or when a step moves no joint by more than 1e-12 rad.

``mechanism_limits=True`` (registered as ``pink-limits``) adds what a URDF cannot say: every
mechanism limit (the bend cone, leg strokes, leg U joints, spherical joints, in the robot's
leg-frame model) as a pink limit, linearised at each step by finite differences
(``margin + gain * J dq >= 0`` with pink's own configuration-limit gain), so that each step
stays within them to first order.

**A scene** (``solve(..., scene=)``) is given to pink's own mechanism for it, a
``SelfCollisionBarrier`` (a control barrier on coal's distances through Pinocchio) over a
collision model of pink's own: the URDF's ``<collision>`` elements (the platforms and the
central links; not the legs, which the URDF does not carry) and the obstacles as fixed
geometry, one pair for every (robot geometry, obstacle), ``d_min`` the scene's safety
distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pink
import pinocchio as pin
import qpsolvers
from pink.barriers import SelfCollisionBarrier
from pink.exceptions import NoSolutionFound
from pink.limits import Limit
from pink.tasks import FrameTask

from hretr_bench.collision import clearance_of, obstacle_shape
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput
from hretr_bench.solvers import _peer
from hretr_bench.validation import InputError, as_flag, as_positive

INSTALL = 'pip install "hretr-bench[pink]"'


def check_available() -> None:
    """Raise ``RuntimeError`` saying what to install if no QP solver is installed."""
    if not qpsolvers.available_solvers:
        raise RuntimeError(f"pink needs a QP solver (daqp); install it with: {INSTALL}")


@dataclass(frozen=True)
class PinkSettings:
    """Settings of the pink peer.

    Attributes:
        qp_solver: The qpsolvers backend; None: daqp if installed, else the first available.
        dt: Integration step [s] (with pink's dead-beat task gain, 1 takes a full step).
        lm_damping: The task's Levenberg-Marquardt damping.
        box_restarts: Seeded random starts in the joint box after the problem's start. 0 by default:
            the framework's restart policy (``solve(..., restarts=N)``) is the one every
            solver shares.
        box_seed: Seed of those starts.
        mechanism_limits: Add every mechanism limit as a linearised pink limit.
        limit_gain: Fraction of each margin a step may use up (pink's convention, 0-1].
    """

    qp_solver: str | None = None
    dt: float = 1.0
    lm_damping: float = 1e-6
    box_restarts: int = 0
    box_seed: int = 0
    mechanism_limits: bool = False
    limit_gain: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", as_positive("dt", self.dt))
        damping = self.lm_damping
        if isinstance(damping, bool) or not isinstance(damping, (int, float)) or damping < 0:
            raise InputError(f"lm_damping must be a number >= 0, got {damping!r}")
        _peer.check_box_restarts(self)
        object.__setattr__(
            self, "mechanism_limits", as_flag("mechanism_limits", self.mechanism_limits)
        )
        gain = as_positive("limit_gain", self.limit_gain)
        if gain > 1.0:
            raise InputError(f"limit_gain must be in (0, 1], got {gain!r}")
        object.__setattr__(self, "limit_gain", gain)
        if self.qp_solver is not None and not isinstance(self.qp_solver, str):
            raise InputError(f"qp_solver must be a qpsolvers name, got {self.qp_solver!r}")


def _qp_solver(name: str | None) -> str:
    solvers = qpsolvers.available_solvers
    if name is None:
        return "daqp" if "daqp" in solvers else solvers[0]
    if name not in solvers:
        raise InputError(f"qp_solver must be one of the installed {solvers}, got {name!r}")
    return name


class _MechanismLimit(Limit):
    """Every mechanism limit as pink's ``G dq <= h``: ``-J dq <= gain * margin``."""

    def __init__(self, robot, gain: float, step: float = 1e-7) -> None:
        self.robot, self.gain, self.step = robot, gain, step

    def compute_qp_inequalities(self, configuration, dt):
        q = configuration.q
        Q = np.vstack([q, q + self.step * np.eye(q.size)])
        margins = _peer.mechanism_margins(self.robot, Q)
        J = (margins[1:] - margins[0]).T / self.step  # (M, nq)
        return -J, self.gain * margins[0]


def _model(robot):
    def build():
        model = pin.buildModelFromUrdf(str(_peer.urdf_path(robot)))
        return model, model.createData()

    return robot.memo(("pink", "model"), build)


def _collision_model(robot, model):
    """pink's collision model of the scene ``robot`` holds (the module docstring), or None
    without one."""
    clearance = clearance_of(robot)
    if clearance is None:
        return None

    def build():
        path = robot.to_urdf(_peer.urdf_path(robot).with_name("scene.urdf"), clearance.model)
        geometry = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION)
        bodies = len(geometry.geometryObjects)
        for obstacle in clearance.scene:
            shape, placement = obstacle_shape(obstacle)
            geometry.addGeometryObject(pin.GeometryObject(obstacle.name, 0, placement, shape))
        for b in range(bodies):
            for o in range(bodies, len(geometry.geometryObjects)):
                geometry.addCollisionPair(pin.CollisionPair(b, o))
        return geometry, clearance.model.safety_m

    return robot.memo(("pink", "collision"), build)


def pink_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with pink from the problem's start, then from seeded restarts (see the module
    docstring)."""
    settings = settings_from_options(PinkSettings, "pink", options)
    robot, target = problem.robot, problem.target
    qp = _qp_solver(settings.qp_solver)
    model, data = _model(robot)
    rotation = _peer.full_pose_rotation(robot, problem.q0, target.normal)
    task = FrameTask(
        _peer.END_FRAME,
        position_cost=1.0,
        orientation_cost=[1.0, 1.0, 0.0] if target.normal is not None else 0.0,
        lm_damping=settings.lm_damping,
    )
    task.set_target(pin.SE3(rotation, np.asarray(_peer.aim(problem), dtype=float)))
    mechanism = None
    if settings.mechanism_limits:
        mechanism = _MechanismLimit(robot, settings.limit_gain)

    collision = _collision_model(robot, model)
    barriers = None
    if collision is not None:
        geometry, safety = collision
        barriers = [SelfCollisionBarrier(len(geometry.collisionPairs), d_min=safety)]

    def attempt(q_start):
        if collision is None:
            configuration = pink.Configuration(model, data, q_start)
        else:
            configuration = pink.Configuration(
                model, data, q_start, collision_model=geometry,
                collision_data=pin.GeometryData(geometry),
            )  # fmt: skip
        limits = None  # pink's default: the URDF's joint box (its velocities are 0: unset)
        if mechanism is not None:
            limits = [configuration.model.configuration_limit, mechanism]

        def step(configuration):
            return pink.solve_ik(
                configuration,
                [task],
                settings.dt,
                solver=qp,
                limits=limits,
                barriers=barriers,
                safety_break=False,  # a warm start may lie outside the joint box
            )

        return _peer.integrate(problem, configuration, step, settings.dt, NoSolutionFound)

    info = {
        "peer": "pink", "qp_solver": qp, "mechanism_limits": settings.mechanism_limits,
        "scene": collision is not None,
    }  # fmt: skip
    return _peer.run_with_restarts(problem, attempt, settings.box_restarts, settings.box_seed, info)


def pink_limits_solve_problem(problem: Problem, **options) -> SolverOutput:
    """:func:`pink_solve_problem` with every mechanism limit given to pink."""
    if "mechanism_limits" in options:
        raise InputError("pink-limits: mechanism_limits is always True; use solver='pink'")
    return pink_solve_problem(problem, mechanism_limits=True, **options)
