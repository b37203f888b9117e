"""Damped least squares on Pinocchio frame Jacobians (Levenberg-Marquardt), a baseline.

The task is 5-D: the tip position (3) and the two degrees of freedom of the end normal
(the rotation that takes the current normal onto the target's, in a basis of the plane
normal to the current normal); 3-D for a position-only target. The normal rows are
weighted by a length (the last link by default) so that both parts are in metres.

Each iteration solves ``(J^T J + lambda I) dq = J^T e`` with the error-dependent damping
of Sugihara (2011), ``lambda = damping * ||e||^2 + damping_bias``, scaled up by 10 when a
step does not reduce the error and back down when it does (the Levenberg-Marquardt trust
rule). Steps are applied with ``pin.integrate``. The loop runs compiled
(:mod:`hretr_bench.solvers._dls_kernel`, with the chain's FK and Jacobian written out, and
the step factorised by a Cholesky of its own in a fixed order, :mod:`~hretr_bench.solvers.
_linalg`, so that its rounding is the same on every CPU; a failed factorisation is a
rejected step);
:func:`dls_reference` is the same loop on Pinocchio, which runs once per iteration there
(one ``computeJointJacobians`` pass gives the trial point's FK and, if it is accepted, its
Jacobian; a rejected step keeps the accepted point's). The tests hold the two equal.

Limits: with constraints on, a step is projected module by module, from the base. Each
module's limits (central U-joint cone, leg stroke, leg U joints, spherical joints) depend
on its own two angles (and, under the ``"paper"`` leg frames, on its base normal, which the
modules below it have settled), so a module whose new angles break one is moved back along
its step to the last admissible point (sampled and refined, from the previous admissible
angles). A start
past a limit is first moved the same way from the straight module, which is admissible.
The box |q_j| <= theta_max follows from the cone (|phi_x|, |phi_y| <= theta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hretr_bench import geometry as geo
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput, Status
from hretr_bench.solvers._shared import PROJECTION_ROUNDS
from hretr_bench.solvers.admissible import project_modules
from hretr_bench.validation import as_count, as_positive


def check_damped_step(settings) -> None:
    """Validate, in place, the damped step's settings that ``dls`` and ``dls-qp`` share
    (``damping``, ``damping_bias``, ``max_step_rad`` > 0, ``normal_weight_m`` > 0 or None,
    ``stall_iterations`` and ``projection_rounds`` >= 1) in a frozen settings'
    ``__post_init__``."""
    for name in ("damping", "damping_bias", "max_step_rad"):
        object.__setattr__(settings, name, as_positive(name, getattr(settings, name)))
    if settings.normal_weight_m is not None:
        weight = as_positive("normal_weight_m", settings.normal_weight_m)
        object.__setattr__(settings, "normal_weight_m", weight)
    for name in ("stall_iterations", "projection_rounds"):
        object.__setattr__(settings, name, as_count(name, getattr(settings, name)))


@dataclass(frozen=True)
class DlsSettings:
    """Settings of the damped-least-squares baseline.

    Attributes:
        damping: Weight of ||e||^2 in the damping lambda [1/m^2].
        damping_bias: Smallest damping [-], keeps the step bounded near singularities.
        normal_weight_m: Length that turns the normal error [rad] into metres; None: the
            last link length.
        max_step_rad: Largest change of one joint in one step [rad].
        stall_iterations: Stop with ``stalled`` after this many steps without progress.
        projection_rounds: Refinements of the limit projection; each narrows the admissible
            fraction of a step by 32.
    """

    damping: float = 1.0
    damping_bias: float = 1e-9
    normal_weight_m: float | None = None
    max_step_rad: float = 0.3
    stall_iterations: int = 30
    projection_rounds: int = PROJECTION_ROUNDS

    def __post_init__(self) -> None:
        check_damped_step(self)

    @classmethod
    def from_options(cls, **options) -> DlsSettings:
        return settings_from_options(cls, "dls", options)


class _Task:
    """Task error and Jacobian at q, from Pinocchio."""

    def __init__(self, problem: Problem, settings: DlsSettings) -> None:
        self.robot = problem.robot
        self.model, self.data = self.robot.model, self.robot.data
        self.frame = self.robot.end_frame_id
        # a target too far for squares aims at a point on its ray (geometry.iteration_target)
        self.p_t = geo.iteration_target(problem.target.position, self.robot.p1_m)
        self.shift = geo.far_target_shift(problem.target.position, self.robot.p1_m)
        self.n_t = problem.target.normal
        self.w = settings.normal_weight_m or float(self.robot.link_lengths_m[-1])

    def errors(self, q: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Task error vector, tip position error [m], normal error [rad]. One Pinocchio pass
        computes the FK and the joint Jacobians at q; :meth:`jacobian` reads them."""
        pin.computeJointJacobians(self.model, self.data, q)
        M = pin.updateFramePlacement(self.model, self.data, self.frame)
        e_p = self.p_t - M.translation
        if self.n_t is None:
            return e_p, math.sqrt(float(e_p @ e_p)), 0.0
        n = M.rotation[:, 2]
        axis = geo.cross3(n, self.n_t)
        s = math.sqrt(float(axis @ axis))
        angle = math.atan2(s, float(n @ self.n_t))
        rot = (
            axis * (angle / s)
            if s > 1e-15
            else (np.zeros(3) if angle < 1.0 else geo.tangent_basis(n)[0] * angle)
        )
        self.T = geo.tangent_basis(n)
        e = np.concatenate([e_p, self.w * (self.T @ rot)])
        return e, math.sqrt(float(e_p @ e_p)), angle

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the task at q, from the joint Jacobians of the last ``errors(q)``."""
        J = pin.getFrameJacobian(self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED)
        if self.n_t is None:
            return J[:3]
        return np.vstack([J[:3], self.w * (self.T @ J[3:])])


def _project(robot, q_new: np.ndarray, q_old: np.ndarray, rounds: int) -> np.ndarray:
    """Move each module that breaks a limit back along its step to an admissible point.

    The segment from the admissible anchor to the new angles is sampled at 33 points; the
    last admissible sample before the first inadmissible one brackets the limit, and
    ``rounds`` such refinements narrow it by 32 each (compiled:
    :func:`hretr_bench.solvers.admissible.project_modules`).
    """
    q = np.empty_like(q_new)
    project_modules(q_new, q_old, robot.arrays, rounds, q)
    return q


def dls_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with Levenberg-Marquardt damped least squares (see the module docstring), in
    the compiled loop (:mod:`hretr_bench.solvers._dls_kernel`); :func:`dls_reference` is
    the same loop on Pinocchio, which the tests hold it equal to."""
    from hretr_bench.core import aim_of  # noqa: PLC0415 - numba
    from hretr_bench.solvers._codes import STATUS_OF_CODE  # noqa: PLC0415
    from hretr_bench.solvers._dls_kernel import DlsConfig, dls_kernel  # noqa: PLC0415

    settings = DlsSettings.from_options(**options)
    aim, shift = aim_of(problem, settings.normal_weight_m)
    q = np.empty(problem.robot.nq)
    history = np.empty(problem.max_iter)
    config = DlsConfig(
        constrained=problem.constraints,
        tol=problem.tol_m,
        normal_tol=problem.normal_tol_rad,
        max_iter=problem.max_iter,
        damping=settings.damping,
        damping_bias=settings.damping_bias,
        max_step=settings.max_step_rad,
        stall_iterations=settings.stall_iterations,
        rounds=settings.projection_rounds,
    )
    count, code = dls_kernel(problem.q0, aim, problem.robot.arrays, config, q, history)
    return SolverOutput(
        q=q, iterations=count, history=history[:count] + shift, status=STATUS_OF_CODE[code]
    )


def dls_reference(problem: Problem, **options) -> SolverOutput:
    """:func:`dls_solve_problem`'s loop in Python on Pinocchio's frame Jacobians: the
    reference the compiled loop is tested against."""
    settings = DlsSettings.from_options(**options)
    robot = problem.robot
    task = _Task(problem, settings)
    q = problem.q0.copy()
    if problem.constraints:  # a start past a limit: move its modules back to admissible
        q = _project(robot, q, np.zeros_like(q), settings.projection_rounds)
    e, pos_err, n_err = task.errors(q)
    cost = float(e @ e)
    history: list[float] = []
    status = Status.MAX_ITERATIONS
    scale, since_best = 1.0, 0
    nq = robot.nq
    if pos_err <= problem.tol_m and n_err <= problem.normal_tol_rad:
        status = Status.CONVERGED
    else:
        J = task.jacobian(q)  # the Jacobian and normal basis of the accepted point
        basis = getattr(task, "T", None)
        for _ in range(problem.max_iter):
            lam = scale * (settings.damping * cost + settings.damping_bias)
            dq = np.linalg.solve(J.T @ J + lam * np.eye(nq), J.T @ e)
            biggest = float(np.max(np.abs(dq)))
            if biggest > settings.max_step_rad:
                dq *= settings.max_step_rad / biggest
            q_try = pin.integrate(robot.model, q, dq)
            if problem.constraints:
                q_try = _project(robot, q_try, q, settings.projection_rounds)
            e_try, pos_try, n_try = task.errors(q_try)
            cost_try = float(e_try @ e_try)
            if cost_try < cost:
                q, e, cost, pos_err, n_err = q_try, e_try, cost_try, pos_try, n_try
                J = task.jacobian(q)  # from the same Pinocchio pass as the errors
                basis = getattr(task, "T", None)
                scale = max(scale / 10.0, 1.0)
                since_best = 0
            else:
                task.T = basis  # the accepted point's basis: its J and e still hold
                scale *= 10.0
                since_best += 1
            history.append(pos_err)
            if pos_err <= problem.tol_m and n_err <= problem.normal_tol_rad:
                status = Status.CONVERGED
                break
            if since_best >= settings.stall_iterations:
                status = Status.STALLED
                break
    return SolverOutput(
        q=q,
        iterations=len(history),
        history=np.array(history) + task.shift,
        status=status,
    )
