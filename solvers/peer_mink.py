"""mink (differential IK on MuJoCo, a QP per step) as a peer: an optional extra.

The robot is written as an MJCF model of mink's own (:func:`mjcf_string`): the URDF's chain
(two hinges a module, the module twist turning each U joint's cross), each moving body with
a small inertial (MuJoCo asks for one), the end frame as a site ``end`` at the last centre
(MuJoCo would fuse a fixed link), and the collision model's rigid bodies as geoms: each
platform a cylinder of its printed radius and the model's thickness, each central link a
capsule (the legs slide and turn between two platforms, no body of a chain: mink does not
see them, as the URDF does not carry them). The task is a ``FrameTask`` on the site with
position cost 1 and orientation cost [1, 1, 0] (mink's orientation error is in the frame
itself, so the spin about the end normal costs nothing and the target is 5-D, as ours).
Each step solves mink's QP (``solve_ik``, daqp, the joint ranges as ``ConfigurationLimit``)
and integrates the velocity over ``dt``; it stops when the shared FK confirms the tip and
the normal, after ``problem.max_iter`` steps, or when a step moves no joint by more than
1e-12 rad.

**A scene** (``solve(..., scene=)``) becomes geoms of the world body, and mink's
``CollisionAvoidanceLimit`` between every robot geom and every obstacle geom, with the
scene's safety distance as its ``minimum_distance_from_collisions``: the velocity-damper
form (``gain`` of the distance left may close in a step), active within
``detection_m`` of the safety distance. The judge's legs are not among mink's geoms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from hretr_bench.collision import CollisionModel, clearance_of
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput
from hretr_bench.solvers import _peer
from hretr_bench.urdf import platform_radii
from hretr_bench.validation import InputError, as_non_negative, as_positive

INSTALL = 'pip install "hretr-bench[mink]"'
_MASS = 1e-3  # [kg]: MuJoCo asks every moving body for an inertial; IK reads none of it


def check_available() -> None:
    """Raise ``RuntimeError`` saying what to install if daqp is missing."""
    import qpsolvers  # noqa: PLC0415

    if "daqp" not in qpsolvers.available_solvers:
        raise RuntimeError(f"mink needs the daqp QP solver; install it with: {INSTALL}")


@dataclass(frozen=True)
class MinkSettings:
    """Settings of the mink peer.

    Attributes:
        dt: Integration step [s] (with mink's task gain 1, 1 takes a full step).
        lm_damping: The task's Levenberg-Marquardt damping.
        collision_gain: ``CollisionAvoidanceLimit``'s gain: the fraction of a pair's distance
            beyond the safety distance a step may close, (0, 1].
        detection_m: Pairs nearer than the safety distance plus this [m] get a row.
        box_restarts: Seeded random starts in the joint box after the problem's start. 0 by
            default: the framework's restart policy is the one every solver shares.
        box_seed: Seed of those starts.
    """

    dt: float = 1.0
    lm_damping: float = 1e-6
    collision_gain: float = 0.85
    detection_m: float = 0.05
    box_restarts: int = 0
    box_seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", as_positive("dt", self.dt))
        object.__setattr__(self, "lm_damping", as_non_negative("lm_damping", self.lm_damping))
        gain = as_positive("collision_gain", self.collision_gain)
        if gain > 1.0:
            raise InputError(f"collision_gain must be in (0, 1], got {gain!r}")
        object.__setattr__(self, "collision_gain", gain)
        object.__setattr__(self, "detection_m", as_positive("detection_m", self.detection_m))
        _peer.check_box_restarts(self)


def _f(x) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(x))


def _quat(R) -> str:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return _f(q)


def _obstacle_geom(obstacle) -> str:
    name = f'name="obstacle {obstacle.name}"'
    if obstacle.kind == "halfspace":  # MuJoCo's plane: the half-space below it
        normal = np.asarray(obstacle.normal, dtype=float)
        x = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(normal, x), normal])
        return f'<geom {name} type="plane" size="0 0 1" pos="{_f(normal * obstacle.offset)}" quat="{_quat(R)}"/>'  # noqa: E501
    where = f'pos="{_f(obstacle.position)}" quat="{_quat(obstacle.rotation)}"'
    size = obstacle.size
    if obstacle.kind == "sphere":
        return f'<geom {name} type="sphere" size="{_f(size[0])}" {where}/>'
    if obstacle.kind in ("capsule", "cylinder"):
        return f'<geom {name} type="{obstacle.kind}" size="{_f([size[0], size[1] / 2])}" {where}/>'
    return f'<geom {name} type="box" size="{_f(np.asarray(size) / 2)}" {where}/>'


def mjcf_string(robot, model: CollisionModel | None = None, scene=None) -> str:
    """The robot (and a scene's obstacles) as MJCF text (the module docstring), its bodies
    of ``model`` (its defaults if None)."""
    model = model or CollisionModel()
    radii = platform_radii(robot.modules)
    half = 0.5 * model.platform_thickness_m

    def bodies(k: int) -> list[str]:  # platform k and, above it, link k+1
        out = [f'<geom name="platform {k}" type="cylinder" size="{_f([radii[k], half])}"/>']
        if k < robot.n_modules:
            d = robot.modules[k].link_length_m
            out.append(
                f'<geom name="link {k + 1}" type="capsule" size="{_f(model.link_radius_m)}" '
                f'fromto="0 0 0 0 0 {_f(d)}"/>'
            )
        return out

    inertial = f'<inertial pos="0 0 0" mass="{_MASS!r}" diaginertia="1e-6 1e-6 1e-6"/>'
    lines = ["<worldbody>", *bodies(0)]
    closing = []
    for k, m in enumerate(robot.modules, start=1):
        yaw = 0.5 * m.twist_rad
        quat = _f([math.cos(yaw), 0.0, 0.0, math.sin(yaw)])
        limit = f'range="{_f([-m.theta_max_rad, m.theta_max_rad])}" limited="true"'
        lines += [
            f'<body name="module{k}_cross" pos="0 0 {_f(m.link_length_m)}" quat="{quat}">',
            inertial,
            f'<joint name="module{k}_y" type="hinge" axis="0 1 0" {limit}/>',
            f'<body name="module{k}">',
            inertial,
            f'<joint name="module{k}_x" type="hinge" axis="1 0 0" {limit}/>',
            *bodies(k),
        ]
        closing += ["</body>", "</body>"]
    lines += [f'<site name="{_peer.END_FRAME}"/>', *closing]
    lines += [_obstacle_geom(o) for o in (scene or ())]
    lines.append("</worldbody>")
    return "\n".join(['<mujoco model="hretr">', '<compiler angle="radian"/>', *lines, "</mujoco>"])


def _model(robot):
    """mink's MuJoCo model of ``robot`` and its scene's obstacles (if it holds one), made
    once per robot."""
    clearance = clearance_of(robot)

    def build():
        if clearance is None:
            return mujoco.MjModel.from_xml_string(mjcf_string(robot))
        text = mjcf_string(robot, clearance.model, clearance.scene)
        return mujoco.MjModel.from_xml_string(text)

    return robot.memo(("mink", "model"), build)


def mink_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with mink from the problem's start, then from seeded restarts (see the module
    docstring)."""
    settings = settings_from_options(MinkSettings, "mink", options)
    robot, target = problem.robot, problem.target
    model = _model(robot)
    rotation = _peer.full_pose_rotation(robot, problem.q0, target.normal)
    task = mink.FrameTask(
        _peer.END_FRAME,
        "site",
        position_cost=1.0,
        orientation_cost=[1.0, 1.0, 0.0] if target.normal is not None else 0.0,
        lm_damping=settings.lm_damping,
    )
    aim = np.asarray(_peer.aim(problem), dtype=float)
    task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), aim))
    limits = [mink.ConfigurationLimit(model)]
    clearance = clearance_of(robot)
    if clearance is not None:
        robot_geoms = [model.geom(i).name for i in range(model.ngeom)]
        obstacles = [g for g in robot_geoms if g.startswith("obstacle ")]
        bodies_ = [g for g in robot_geoms if not g.startswith("obstacle ")]
        limits.append(
            mink.CollisionAvoidanceLimit(
                model,
                geom_pairs=[(bodies_, obstacles)],
                gain=settings.collision_gain,
                minimum_distance_from_collisions=clearance.model.safety_m,
                collision_detection_distance=clearance.model.safety_m + settings.detection_m,
            )
        )

    def attempt(q_start):
        def step(configuration):
            return mink.solve_ik(configuration, [task], settings.dt, "daqp", limits=limits)

        configuration = mink.Configuration(model, q_start)
        return _peer.integrate(problem, configuration, step, settings.dt, mink.NoSolutionFound)

    info = {"peer": "mink", "scene": clearance is not None}
    return _peer.run_with_restarts(problem, attempt, settings.box_restarts, settings.box_seed, info)
