"""pybullet's ``calculateInverseKinematics`` (damped least squares) as a peer: an optional
extra.

The robot's URDF is loaded into a headless pybullet client (``DIRECT``, fixed base) kept
per robot. pybullet takes only a full pose, so the target normal comes with a rotation
about it: the start's end frame turned by the smallest rotation onto the normal
(:func:`solvers._peer.full_pose_rotation`). Each call starts from the joint state it is
given (reset to the start) and runs up to ``max_num_iterations`` of pybullet's iterations;
it stops once the tip is within ``residual_threshold`` of the target (pybullet's residual
is the tip's distance; the problem's tolerance by default). A call that misses is followed
by up to ``respins`` calls from its answer, each aimed at the spin about the normal that
the answer has (its end frame turned onto the normal): a 5-D target leaves the spin free,
and the one taken from the start is not always reachable at the target. With
``null_space=True`` the joints are bounded by the URDF's box (pybullet's null-space form,
``lowerLimits`` ... ``restPoses``). Its SDLS mode crashes on this chain; the default DLS
mode is used.

Measured on 300 random reachable targets from the straight start (tol 1e-6 m,
``results/peers.md`` regenerates it): the framework's 500-iteration cap as pybullet's left
30 % short (70 % reached); 5000 iterations reach 98.3 %, and the respins 99 %, at a median
of 2-3 ms. pybullet's own threshold below the tolerance (1e-7) changes no answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput, within_tolerance
from hretr_bench.solvers import _peer
from hretr_bench.validation import as_count, as_flag, as_natural, as_positive

with _peer.quiet():  # pybullet prints its build time on stdout when it loads
    import pybullet


@dataclass(frozen=True)
class PybulletSettings:
    """Settings of the pybullet peer.

    Attributes:
        max_num_iterations: pybullet's ``maxNumIterations`` per call (pybullet's own cap;
            the problem's ``max_iter`` does not apply: at 500, 30 % of random targets stop
            short of 1e-6 m).
        residual_threshold: pybullet's ``residualThreshold`` [m], the tip distance at which
            it stops; None: the problem's tolerance.
        respins: Further calls after one that misses, each from its answer and aimed at the
            spin about the normal that answer has (0: one call).
        null_space: Pass the URDF's joint box as pybullet's null-space limits (off by
            default: with it, pybullet's answers stop 0.5-2 mm short here).
        box_restarts: Seeded random starts in the joint box after the problem's start. 0 by default:
            the framework's restart policy (``solve(..., restarts=N)``) is the one every
            solver shares.
        box_seed: Seed of those starts.
    """

    max_num_iterations: int = 5000
    residual_threshold: float | None = None
    respins: int = 3
    null_space: bool = False
    box_restarts: int = 0
    box_seed: int = 0

    def __post_init__(self) -> None:
        iterations = as_count("max_num_iterations", self.max_num_iterations)
        object.__setattr__(self, "max_num_iterations", iterations)
        if self.residual_threshold is not None:
            threshold = as_positive("residual_threshold", self.residual_threshold)
            object.__setattr__(self, "residual_threshold", threshold)
        object.__setattr__(self, "respins", as_natural("respins", self.respins))
        object.__setattr__(self, "null_space", as_flag("null_space", self.null_space))
        _peer.check_box_restarts(self)


class Client:
    """A headless pybullet client holding the robot; disconnected with it."""

    def __init__(self, robot) -> None:
        with _peer.quiet():  # pybullet's C++ prints its URDF warnings on the process's stdout
            self.id = pybullet.connect(pybullet.DIRECT)
            self.body = pybullet.loadURDF(
                str(_peer.urdf_path(robot)), useFixedBase=True, physicsClientId=self.id
            )
        names = [
            pybullet.getJointInfo(self.body, j, physicsClientId=self.id)[12].decode()
            for j in range(pybullet.getNumJoints(self.body, physicsClientId=self.id))
        ]
        self.end = names.index(_peer.END_FRAME)
        self.joints = list(range(robot.nq))  # the revolute joints come first, in q's order

    def __del__(self) -> None:
        try:
            pybullet.disconnect(physicsClientId=self.id)
        except Exception:  # noqa: BLE001 - the interpreter may be shutting down
            pass


def xyzw(R: np.ndarray) -> list[float]:
    """The quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        return [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
    q = np.empty(4)
    q[i] = s / 4
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    q[3] = (R[k, j] - R[j, k]) / s
    return q.tolist()


def pybullet_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with pybullet's IK; one call is one iteration here (it iterates inside it)."""
    settings = settings_from_options(PybulletSettings, "pybullet", options)
    robot, target = problem.robot, problem.target
    client = robot.memo(("pybullet", "client"), lambda: Client(robot))
    position = list(map(float, _peer.aim(problem)))
    threshold = settings.residual_threshold
    threshold = float(problem.tol_m) if threshold is None else threshold
    lower, upper = robot.joint_limits()
    extra = {}
    if settings.null_space:
        extra = {
            "lowerLimits": lower.tolist(),
            "upperLimits": upper.tolist(),
            "jointRanges": (upper - lower).tolist(),
            "restPoses": [0.0] * robot.nq,
        }

    def call(q_start, rotation):
        for j, value in zip(client.joints, q_start, strict=True):
            pybullet.resetJointState(client.body, j, float(value), physicsClientId=client.id)
        q = pybullet.calculateInverseKinematics(
            client.body,
            client.end,
            position,
            xyzw(rotation) if target.normal is not None else None,
            maxNumIterations=settings.max_num_iterations,
            residualThreshold=threshold,
            physicsClientId=client.id,
            **extra,
        )
        return np.asarray(q, dtype=float)

    def attempt(q_start):
        q, errors = q_start, []
        rotation = _peer.full_pose_rotation(robot, q_start, target.normal)
        for _ in range(1 + settings.respins):
            q = call(q, rotation)
            tip, normal = _peer.errors(problem, q)
            errors.append(tip)
            if within_tolerance(problem, tip, normal) or not np.isfinite(q).all():
                break
            rotation = _peer.full_pose_rotation(robot, q, target.normal)  # its spin
        return q, errors, True

    info = {"peer": "pybullet", "full_pose": True}
    return _peer.run_with_restarts(problem, attempt, settings.box_restarts, settings.box_seed, info)
