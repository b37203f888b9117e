"""What the adapters of outside IK libraries share (``solvers/peer_*.py``).

A peer reads the robot through its URDF (:meth:`Robot.to_urdf`, one file per robot, kept
for the robot's lifetime) and knows only what a URDF says: the chain and the joint box
|q_j| <= theta_max. The mechanism's other limits -- the bend cone (Eq. 15), the leg strokes
(Eq. 14), the leg U joints (Eq. 20-23) and spherical joints (Eq. 24-25) -- it cannot know;
the framework judges every answer by them, as for every solver.

Every adapter tries the problem's start first and then up to ``box_restarts`` (0 by
default: the framework's restart policy, ``solve(..., restarts=N)``, is the one every solver
shares) seeded random starts in the joint box, stopping at the first answer whose tip and
normal meet the problem's tolerances by the shared FK. ``iterations`` counts the library
calls (or the steps, where the adapter drives the iteration itself) and ``history`` holds
the tip error after each.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from hretr_bench import geometry as geo
from hretr_bench.limits import State, margins_of
from hretr_bench.problem import Problem
from hretr_bench.result import SolverOutput, Status, reaches, target_errors, within_tolerance
from hretr_bench.validation import as_natural

END_FRAME = "end"  # the URDF's last link, at P_n with the end normal as its z axis
BASE_FRAME = "base"


def urdf_path(robot) -> Path:
    """The robot's URDF as a file, written once per robot (kept for its lifetime)."""

    def write() -> Path:
        folder = Path(tempfile.mkdtemp(prefix="hretr_peer_"))
        return robot.to_urdf(folder / "hretr.urdf")

    return robot.memo(("peers", "urdf"), write)


def end_rotation(robot, q: np.ndarray) -> np.ndarray:
    """Rotation of the URDF's end frame at q (Pinocchio), (3, 3)."""
    pin.framesForwardKinematics(robot.model, robot.data, q)
    return robot.data.oMf[robot.end_frame_id].rotation.copy()


def full_pose_rotation(robot, q_start: np.ndarray, normal) -> np.ndarray:
    """The orientation given to a peer that takes only a full pose: the start's end frame
    turned by the smallest rotation that takes its z axis (the end normal) onto the target
    normal. Its spin about the normal is then one the chain has just had, so it is
    reachable wherever the normal is; without a normal, the start's own orientation."""
    R = end_rotation(robot, q_start)
    return R if normal is None else geo.align_z(R, np.asarray(normal, dtype=float))


def aim(problem: Problem) -> np.ndarray:
    """The position a peer is given: the target, or for one beyond twice the reach the
    point at twice the reach from P1 on the same ray (the libraries square coordinates;
    the nearest configuration points the same way)."""
    robot = problem.robot
    offset = np.asarray(problem.target.position, dtype=float) - robot.p1_m
    distance = geo.norm3(offset)
    far = 2.0 * robot.reach_m + 1.0
    return problem.target.position if distance <= far else robot.p1_m + offset * (far / distance)


errors = target_errors  # tip error [m] and normal error [rad] of q, by the shared FK


def check_box_restarts(settings) -> None:
    """Validate a peer's frozen settings' ``box_restarts`` and ``box_seed`` (integers >= 0),
    in place, in its ``__post_init__``."""
    object.__setattr__(settings, "box_restarts", as_natural("box_restarts", settings.box_restarts))
    object.__setattr__(settings, "box_seed", as_natural("box_seed", settings.box_seed))


def starts(problem: Problem, restarts: int, seed: int):
    """The problem's start, then ``restarts`` seeded draws uniform in the joint box."""
    yield problem.q0
    lower, upper = problem.robot.joint_limits()
    rng = np.random.default_rng(seed)
    for _ in range(restarts):
        yield rng.uniform(lower, upper)


def mechanism_margins(robot, Q) -> np.ndarray:
    """Every limit the robot holds, of N configurations, as margins (>= 0 where it holds),
    (N, M): the cone as cos(theta) - cos(theta_max) (smooth at the straight module), then
    the leg strokes, leg U joints and spherical joints as :meth:`Robot.check` measures them
    in the robot's leg-frame model, then any limit added to the robot. What a peer that
    accepts general constraints can be given."""
    state = State(robot, Q)
    cone = np.cos(state.Q[:, 0::2]) * np.cos(state.Q[:, 1::2]) - np.cos(robot.theta_max_rad)
    rest = [margins_of(limit, state).reshape(len(state), -1) for limit in robot.limits[1:]]
    return np.hstack([cone, *rest])


def run_with_restarts(problem: Problem, attempt, restarts: int, seed: int, info: dict):
    """Call ``attempt(q_start) -> (q, tip errors after each step, library_ok)`` from each
    start until one reaches the target; the best answer (smallest tip error plus the last
    link times the normal error) otherwise. Returns the :class:`SolverOutput`."""
    robot = problem.robot
    weight = float(robot.link_lengths_m[-1])
    best, best_score = None, math.inf
    history: list[float] = []
    tried = 0
    for q_start in starts(problem, restarts, seed):
        tried += 1
        q, errs, library_ok = attempt(np.array(q_start, dtype=float))
        q = np.asarray(q, dtype=float)
        history += list(errs)
        if reaches(problem, q):
            info = info | {"attempts": tried, "library_ok": bool(library_ok)}
            return SolverOutput(q, len(history), np.array(history), Status.CONVERGED, info)
        position, normal = errors(problem, q)
        score = position + weight * normal
        if score < best_score:
            best, best_score = q, score
    info = info | {"attempts": tried}
    return SolverOutput(best, len(history), np.array(history), Status.MAX_ITERATIONS, info)


def integrate(problem: Problem, configuration, step, dt: float, no_step: type[Exception]):
    """A differential-IK library's loop (pink's, mink's): ``step(configuration)`` gives a
    velocity, integrated in place over ``dt``, until the shared FK confirms the tip and the
    normal, after ``problem.max_iter`` steps, when a step moves no joint by more than
    1e-12 rad, or when ``step`` raises ``no_step`` (the library found no step). Returns
    ``(q, tip errors after each step (at least one), library_ok)``, as
    :func:`run_with_restarts`' attempts do."""
    history, library_ok = [], True
    for _ in range(problem.max_iter):
        try:
            velocity = step(configuration)
        except no_step:  # the QP has no step (the linearised limits conflict)
            library_ok = False
            break
        configuration.integrate_inplace(velocity, dt)
        position, normal = errors(problem, configuration.q)
        history.append(position)
        if within_tolerance(problem, position, normal):
            break
        if np.max(np.abs(velocity * dt)) < 1e-12:
            break
    q = configuration.q.copy()
    return q, history or [errors(problem, q)[0]], library_ok


@contextlib.contextmanager
def quiet():
    """Point the process's stdout and stderr at /dev/null for the block (C-level output)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)
