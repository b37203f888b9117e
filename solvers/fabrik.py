"""The paper's geometric iteration (Yuan et al. 2022, Section 3.2), FABRIK-style.

Each module is a line segment: link j joins P_{j-1} to P_j and has the fixed length d_j,
link 1 (P0 -> P1) is fixed, and the target normal n_t is a virtual link n+1 beyond the tip
(the paper's r_7). Module j bends link j into link j+1 by its central U-joint angle
theta_j (Eq. 15).

One iteration is

* the forward iteration (Eq. 8-10, Figs. 4-5): P'_n = P_t, then walk back to P'_1 keeping
  every link length; the cone rule (Eq. 16-17) keeps theta_j <= theta_max by rotating
  link j+1 about h = r_{j+1} x r_j by theta_max;
* the backward iteration (Eq. 11-13, Figs. 6-7): pin P''_1 = P1 and walk forward; the cone
  rule (Eq. 18-19) limits theta_j again.

In both passes the leg rules -- leg length (Eq. 14), leg U-joint angles (Eq. 20-23) and
spherical-joint angles (Eq. 24-25) -- then "reduce theta_j by delta_theta and recompute"
until module j's legs fit. The backward pass knows every module's base frame exactly (it
walks from the base); the forward pass uses the previous iteration's (see VARIANTS).

The iteration stops when ||P_n - P_t|| <= epsilon (Fig. 8). The paper leaves open which
pass applies which rule; :data:`VARIANTS` names the readings this module implements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache, lru_cache

import numpy as np

from hretr_bench import geometry as geo
from hretr_bench.collision import CLEARANCE_AIM_M, clearance_of
from hretr_bench.limits import LEG_KINDS, MECHANISM, module_worst_margins
from hretr_bench.problem import BatchProblem, Problem, available_cores, settings_from_options
from hretr_bench.result import BatchOutput, SolverOutput, Status
from hretr_bench.solvers._codes import CONVERGED, STATUS_OF_CODE, STATUS_VALUES
from hretr_bench.solvers._shared import (
    POLISH_MAX_ITER,
    POLISH_STEP_RAD,
    SYMMETRY_BREAK_RAD,
    check_polish_settings,
)
from hretr_bench.threads import machine_cores, run_chunks
from hretr_bench.validation import (
    InputError,
    as_choice,
    as_count,
    as_flag,
    as_natural,
    as_non_negative,
    as_positive,
)

# Readings of Section 3.2.2: where the leg rules (length, leg U joint, spherical) act.
#   "both": the cone rule and the leg rules in both passes (default). The forward pass does
#           not know a module's base frame (it depends on the modules below, placed later),
#           so it uses the frame of the previous iteration turned onto the new link: exact
#           at a fixed point. Without it the forward pass can pin the tip on the target with
#           a last module whose legs cannot turn the platform onto the target normal.
#   "backward": the cone rule in both passes, the leg rules in the backward pass only.
#   "cone": the cone rule only, in both passes (the legs are left to the final check).
# results/table3.md reports how far each lands from the paper's Table III.
VARIANTS = ("both", "backward", "cone")


@dataclass(frozen=True)
class FabrikSettings:
    """Settings of the geometric iteration.

    Attributes:
        variant: One of :data:`VARIANTS`.
        delta_theta_rad: The paper's step delta_theta for "reduce theta_k by delta_theta"
            [rad]. The paper prints none; 1 deg lands closest to its Table III.
        refine: After the step that makes a module fit, find the limit between it and the
            previous step by bracketing (Brent's method), so that the bend lands on the
            constraint boundary instead of up to delta_theta inside it. Off by default, as
            in the paper; on, the iteration map is continuous in the target.
        leg_rules: Which leg constraints the Delta-theta rule enforces (subset of
            ``("leg_length", "leg_u", "spherical")``).
        stall_iterations: Stop with status ``stalled`` when the error has not fallen for
            this many iterations in a row.
        backend: ``compiled`` (the numba kernel of ``_fabrik_kernel``) or
            ``reference`` (this module's plain implementation, which the kernel is tested
            against; its answers are judged by the NumPy constraint evaluator, so that it
            loads no numba). ``refine=True`` always runs the reference.
        polish: None (the paper's answer as it lands) or ``"margin"``: after convergence,
            null-space steps that raise the answer's smallest normalised margin with the tip
            and normal kept within tolerance (:mod:`hretr_bench.solvers._polish`, compiled
            for either backend). Its tries are counted apart from the iterations, in
            ``info["polish_iterations"]``.
        polish_max_iter: The polish's tries at most.
        polish_step_rad: The polish's first and largest step, the largest joint change
            [rad] (at most pi).
        avoid_pushes: With a scene (``solve(..., scene=)``), the obstacle-aware passes:
            each link's direction, as a pass places it, is turned by at most this many
            Gauss-Newton pushes until the bodies it places are at least the safety
            distance and ``avoid_margin_m`` from every obstacle, before the cone and leg
            rules act, the two in turn (at most three rounds) where the rules undo the
            push (:mod:`~hretr_bench.solvers._avoid_kernel`, on the distance core;
            ``docs/obstacles.md``). 0: the paper's passes, blind to the scene (which still
            judges the answer).
        avoid_margin_m: How far beyond the safety distance a push aims [m].
    """

    variant: str = "both"
    delta_theta_rad: float = math.radians(1.0)
    refine: bool = False
    leg_rules: tuple[str, ...] = LEG_KINDS
    stall_iterations: int = 25
    backend: str = "compiled"
    polish: str | None = None
    polish_max_iter: int = POLISH_MAX_ITER
    polish_step_rad: float = POLISH_STEP_RAD
    avoid_pushes: int = 4
    avoid_margin_m: float = 0.005

    def __post_init__(self) -> None:
        rules = self.leg_rules
        if isinstance(rules, str) or not isinstance(rules, (tuple, list)):
            raise InputError(f"leg_rules must be a sequence of names, got {rules!r}")
        unknown = [r for r in rules if not isinstance(r, str) or r not in LEG_KINDS]
        if unknown:
            raise InputError(f"leg_rules: unknown {unknown}; known: {LEG_KINDS}")
        object.__setattr__(self, "leg_rules", tuple(rules))  # hashable: cached on
        as_choice("backend", self.backend, ("compiled", "reference"))
        as_choice("variant", self.variant, VARIANTS)
        object.__setattr__(
            self, "delta_theta_rad", as_positive("delta_theta_rad", self.delta_theta_rad)
        )
        object.__setattr__(self, "refine", as_flag("refine", self.refine))
        object.__setattr__(
            self, "stall_iterations", as_count("stall_iterations", self.stall_iterations)
        )
        object.__setattr__(self, "avoid_pushes", as_natural("avoid_pushes", self.avoid_pushes))
        object.__setattr__(
            self, "avoid_margin_m", as_non_negative("avoid_margin_m", self.avoid_margin_m)
        )
        check_polish_settings(self)

    @classmethod
    def from_options(cls, **options) -> FabrikSettings:
        if not options:
            return _DEFAULT_SETTINGS
        return settings_from_options(cls, "fabrik", options)


_DEFAULT_SETTINGS = FabrikSettings()


@cache
def _kernel():
    """The compiled kernel's module, imported on first use: it loads numba, which the
    reference implementation does not need."""
    from hretr_bench.solvers import _fabrik_kernel  # noqa: PLC0415

    return _fabrik_kernel


@cache
def _avoider():
    """The compiled obstacle push's module, imported where a scene asks for it (it loads
    numba; the reference implementation calls it too, so that both passes push alike)."""
    from hretr_bench.solvers import _avoid_kernel  # noqa: PLC0415

    return _avoid_kernel


def obstacle_arrays(robot, settings: FabrikSettings):
    """The kernels' :data:`~hretr_bench.solvers._avoid_kernel.ObstacleArrays` of the scene
    ``robot`` holds (:func:`hretr_bench.collision.with_scene`), with the settings' pushes
    and margin; None without a scene or with no pushes. Made once per robot and settings."""
    clearance = clearance_of(robot)
    if clearance is None or settings.avoid_pushes == 0:
        return None
    return robot.memo(
        ("fabrik", "obstacles", settings.avoid_pushes, settings.avoid_margin_m),
        lambda: scene_arrays(robot, clearance, settings.avoid_pushes, settings.avoid_margin_m),
    )


def scene_arrays(robot, clearance, pushes: int, margin_m: float):
    """A scene's clearance (its obstacles and the robot's collision model, on the distance
    core: :meth:`hretr_bench.collision.Clearance.core`) as the kernels'
    :data:`~hretr_bench.solvers._avoid_kernel.ObstacleArrays`."""
    from hretr_bench.solvers._avoid_kernel import ROUNDS, ObstacleArrays  # noqa: PLC0415

    core = clearance.core(robot)
    safety = core.safety_m
    return ObstacleArrays(
        scene=core.scene,
        bodies=core.bodies,
        aim=safety + float(margin_m),
        clear_at=safety + CLEARANCE_AIM_M,
        pushes=int(pushes),
        rounds=ROUNDS,
    )


def _kernel_obstacles(robot, settings: FabrikSettings):
    """:func:`obstacle_arrays`, or the kernel's arrays of no scene."""
    arrays = obstacle_arrays(robot, settings)
    if arrays is None:
        arrays = robot.memo(
            ("fabrik", "no obstacles"), lambda: _avoider().no_obstacles(robot.n_modules)
        )
    return arrays


@cache
def _polisher():
    """The compiled margin polish's module, imported on first use (it loads numba)."""
    from hretr_bench.solvers import _polish  # noqa: PLC0415

    return _polish


def _collinear(robot, q0: np.ndarray, target: np.ndarray) -> bool:
    """Whether the start chain is straight and the target lies on its line."""
    B, _ = geo.chain_frames(q0, robot.twists_rad)
    axis = B[0][:, 2]
    if np.max(np.linalg.norm(np.cross(B[:, :, 2], axis), axis=1)) > 1e-12:
        return False
    off = geo.cross3(target - robot.p1_m, axis)
    return math.sqrt(geo.dot3(off, off)) < 1e-12


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = math.sqrt(geo.dot3(v, v))
    return v / n if n > 1e-14 else fallback


def _bend_axis(fixed: np.ndarray, candidate: np.ndarray) -> np.ndarray:
    """Unit rotation axis h = fixed x candidate (Eq. 17, 19); where they are parallel or
    opposite, a deterministic axis normal to ``fixed`` (:func:`geometry.tangent_basis`')."""
    h = geo.cross3(fixed, candidate)
    n = math.sqrt(geo.dot3(h, h))
    if n > 1e-14:
        return h / n
    return geo.tangent_basis(fixed)[0]


def _rotate(fixed: np.ndarray, h: np.ndarray, theta: float) -> np.ndarray:
    """``fixed`` turned about the unit axis h (normal to it) by theta: Rodrigues' formula."""
    return math.cos(theta) * fixed + math.sin(theta) * np.cross(h, fixed)


class _Chain:
    """Work arrays and the two passes for one robot and settings."""

    def __init__(self, problem: Problem, settings: FabrikSettings, q_start: np.ndarray) -> None:
        robot = problem.robot
        self.robot = robot
        self.settings = settings
        self.n = robot.n_modules
        self.d = robot.link_lengths_m
        self.theta_max = robot.theta_max_rad
        self.twist_R = [geo.rot_z(t) for t in robot.twists_rad]
        self.tau = geo.cumulative_twists(robot.twists_rad)
        self.constrained = problem.constraints
        self.legs_on = bool(self.constrained and settings.variant != "cone" and settings.leg_rules)
        self.legs_forward = self.legs_on and settings.variant == "both"
        self.rules = tuple(limit for limit in MECHANISM if limit.kind in settings.leg_rules)
        self.target = geo.iteration_target(problem.target.position, robot.p1_m)
        self.normal = problem.target.normal
        B, F = geo.chain_frames(q_start, robot.twists_rad)
        self.B = B.copy()  # base frames of the last backward pass (n, 3, 3)
        self.P = geo.points_from_frames(B, self.d)  # P0..Pn (n+1, 3)
        self.q = np.empty(robot.nq)
        self.end_normal = F[-1][:, 2].copy()  # the start's, until a backward pass places it
        # a scene's obstacle push: the compiled one (the kernel's), on this chain's vectors
        self.obstacles = obstacle_arrays(robot, settings)
        self.push_work = None if self.obstacles is None else _avoider().push_work()
        self.rounds = 1 if self.obstacles is None else self.obstacles.rounds

    def _push(self, k, base, top, B, u, d_link, legs, forward, fixed, cap):
        """(u (a copy) turned out of the scene's obstacles by the compiled push
        (:func:`~hretr_bench.solvers._avoid_kernel.push`) within ``cap`` [rad] of
        ``fixed``, whether it was); (u itself, False) without a scene."""
        if self.obstacles is None:
            return u, False
        u = np.array(u, dtype=float)
        turned = _avoider().push(
            self.obstacles, k, np.ascontiguousarray(base), np.ascontiguousarray(top),
            np.ascontiguousarray(B), u, float(d_link), legs, forward, self.push_work,
            np.ascontiguousarray(fixed, dtype=float), float(cap),
        )  # fmt: skip
        return u, bool(turned)

    def _clear(self, k, base, top, B, u, d_link, legs, forward) -> bool:
        """Whether the bodies u places keep the safety distance (the compiled
        :func:`~hretr_bench.solvers._avoid_kernel.clear`); True without a scene."""
        if self.obstacles is None:
            return True
        return bool(_avoider().clear(
            self.obstacles, k, np.ascontiguousarray(base), np.ascontiguousarray(top),
            np.ascontiguousarray(B), np.ascontiguousarray(u, dtype=float), float(d_link),
            legs, forward, self.push_work,
        ))  # fmt: skip

    # -- the leg rules ---------------------------------------------------------------
    def _legs_margin(self, k: int, B: np.ndarray, moving_dir: np.ndarray) -> float:
        """Smallest margin of module k's enforced leg constraints, base frame B (under the
        ``"paper"`` leg frames only its z axis, the base normal, counts)."""
        if self.robot.leg_frames == "paper":  # the frames of the two normals alone
            R = geo.paper_relative_rotations(B[:, 2], moving_dir, self.tau[k])
        else:  # the U joint that turns the base's z axis onto the new link
            R = geo.ry_rx(*geo.yx_angles_of_direction(geo.matmul(B.T, moving_dir)))
        return float(module_worst_margins(self.robot.modules[k], R, limits=self.rules)[0])

    def _reduce_theta(self, theta: float, margin_at) -> float:
        """The paper's rule: theta <- theta - delta_theta until the module's legs fit.

        ``margin_at(theta)`` is the module's smallest leg margin at bend theta. Returns the
        admissible bend (0 if even the straight module fails, which it cannot for a valid
        robot: construction checks the straight configuration).
        """
        if margin_at(theta) >= 0.0:
            return theta
        step = self.settings.delta_theta_rad
        high = theta
        low = max(theta - step, 0.0)
        while margin_at(low) < 0.0:
            if low == 0.0:
                return 0.0
            high, low = low, max(low - step, 0.0)
        if not self.settings.refine:
            return low
        # margin(low) >= 0 > margin(high): the boundary lies between. SciPy is imported
        # here, not with the module: it would add 0.3 s to every start for this option.
        from scipy.optimize import brentq  # noqa: PLC0415

        return brentq(margin_at, low, high, xtol=1e-15, rtol=1e-15) if high > low else low

    def _limit(self, k: int, fixed: np.ndarray, candidate: np.ndarray, frame_of) -> np.ndarray:
        """Direction within module k's limits between ``fixed`` and ``candidate`` links.

        ``frame_of(direction)`` returns (base frame, moving-platform direction) of module k
        when the new link takes ``direction``.
        """
        if not self.constrained:
            return candidate
        theta = geo.angle_between(fixed, candidate)
        h = _bend_axis(fixed, candidate)
        limited = min(theta, self.theta_max[k])  # the cone rule: rotate by theta_max about h
        if frame_of is not None:

            def margin_at(t: float) -> float:
                B, moving = frame_of(_rotate(fixed, h, t))
                return self._legs_margin(k, B, moving)

            limited = self._reduce_theta(limited, margin_at)
        return candidate if limited == theta else _rotate(fixed, h, limited)

    # -- Eq. (8)-(10) with Eq. (16)-(17) -----------------------------------------------
    def forward(self) -> None:
        P, d, n = self.P, self.d, self.n
        old = P.copy()
        P[n] = self.target
        nxt = self.normal  # direction of link j+1 (virtual link n+1 = target normal)
        for j in range(n, 1, -1):  # place P'_{j-1}; link j joins P'_{j-1} and P'_j
            u = _unit(P[j] - old[j - 1], fallback=nxt if nxt is not None else self.B[j - 1][:, 2])
            # link j, platform j-1 and their module's legs out of a scene's obstacles
            ahead = _ZERO3 if nxt is None else nxt  # the next link: the legs' moving frame
            frame_of = None
            if nxt is not None and self.legs_forward:
                w = nxt
                B_prev = self.B[j - 1]

                def frame_of(direction, w=w, B_prev=B_prev):
                    return geo.align_z(B_prev, direction), w

            place, legs = (j - 2, ahead, P[j], self.B[j - 1]), nxt is not None
            cap = self.theta_max[j - 1] if legs and self.constrained else math.pi
            for _ in range(self.rounds):  # the push, then the rules (the last word)
                u, turned = self._push(*place, u, d[j - 1], legs, True, ahead, cap)
                ruled = False
                if nxt is not None:
                    limited = self._limit(j - 1, nxt, u, frame_of)
                    ruled, u = limited is not u, limited
                if not (turned and ruled) or self._clear(*place, u, d[j - 1], legs, True):
                    break
                cap = geo.angle_between(u, nxt)  # the bend the rules allow
            P[j - 1] = P[j] - d[j - 1] * u
            nxt = u
        P[0] = 0.0

    # -- Eq. (11)-(13) with Eq. (18)-(19) and the leg rules ------------------------------
    def backward(self) -> None:
        P, d, n, q = self.P, self.d, self.n, self.q
        P[0] = 0.0
        P[1] = [0.0, 0.0, d[0]]
        B = self.twist_R[0].copy()  # base frame of module 1
        for j in range(2, n + 1):  # place P''_j; module j-1 bends link j-1 into link j
            k = j - 2  # 0-based index of module j-1
            self.B[k] = B
            fixed = B[:, 2]
            u = _unit(P[j] - P[j - 1], fallback=fixed)
            # link j, both platforms of module j-1's link and its legs out of the obstacles
            frame_of = None
            if self.legs_on:

                def frame_of(direction, B=B):
                    return B, direction

            place = (k, P[j - 2], P[j - 1], B)
            cap = self.theta_max[k] if self.constrained else math.pi
            for _ in range(self.rounds):  # the push, then the rules (the last word)
                u, turned = self._push(*place, u, d[j - 1], True, False, fixed, cap)
                limited = self._limit(k, fixed, u, frame_of)
                ruled, u = limited is not u, limited
                if not (turned and ruled) or self._clear(*place, u, d[j - 1], True, False):
                    break
                cap = geo.angle_between(u, fixed)  # the bend the rules allow
            P[j] = P[j - 1] + d[j - 1] * u
            phi_y, phi_x = geo.yx_angles_of_direction(geo.matmul(B.T, u))
            q[2 * k], q[2 * k + 1] = phi_y, phi_x
            B = geo.matmul(geo.matmul(B, geo.ry_rx(phi_y, phi_x)), self.twist_R[k + 1])
        # The last module turns link n into the virtual link n+1, the end normal: towards
        # the target normal under the same rules as every link (straight if none is asked).
        self.B[n - 1] = B
        end = B[:, 2]
        if self.normal is not None:
            frame_of = None
            if self.legs_on:

                def frame_of(direction, B=B):
                    return B, direction

            end = self._limit(n - 1, B[:, 2], self.normal, frame_of)
        else:  # a position target: the end normal is free, pushed out like a link
            frame_of = None
            if self.legs_on:

                def frame_of(direction, B=B):
                    return B, direction

            place, cand = (n - 1, P[n - 1], P[n], B), end
            fixed = B[:, 2]
            cap = self.theta_max[n - 1] if self.constrained else math.pi
            for _ in range(self.rounds):
                cand, turned = self._push(*place, cand, 0.0, True, False, fixed, cap)
                if not turned:
                    break
                end = self._limit(n - 1, fixed, cand, frame_of)
                if end is cand or self._clear(*place, end, 0.0, True, False):
                    break
                cand = end
                cap = geo.angle_between(end, fixed)
        self.end_normal = end
        phi_y, phi_x = geo.yx_angles_of_direction(geo.matmul(B.T, end))
        q[2 * n - 2], q[2 * n - 1] = phi_y, phi_x

    def error(self) -> float:
        e = self.P[self.n] - self.target
        return math.sqrt(geo.dot3(e, e))

    def normal_error(self) -> float:
        """Angle between the end normal of the last backward pass and the target's [rad]."""
        if self.normal is None:
            return 0.0
        return geo.angle_between(self.end_normal, self.normal)


def fabrik_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with the paper's forward/backward iteration.

    Args:
        problem: The validated problem (tolerance, iteration cap, start, constraints).
        **options: Fields of :class:`FabrikSettings`.

    Returns:
        Joint angles of the last backward pass, the error after each iteration and the
        reason for stopping (``converged``, ``stalled``, ``max_iterations``; whether the
        target is beyond the reach, Eq. 6-7, the framework judges).
    """
    settings = FabrikSettings.from_options(**options)
    if settings.backend == "compiled" and not settings.refine:
        return polished(problem, _solve_compiled(problem, settings), settings)
    robot = problem.robot
    chain = _Chain(problem, settings, problem.q0)
    # Eq. (6)-(7), whether the target is within reach, is judged by the framework.
    history: list[float] = []
    err = chain.error()
    # Fig. 8 before iterating: the start already meets the target, its normal included
    if err <= problem.tol_m and chain.normal_error() <= problem.normal_tol_rad:
        chain.q[:] = problem.q0
        return _output(chain, history, Status.CONVERGED, problem.target.position)
    if err > problem.tol_m and _collinear(robot, problem.q0, chain.target):
        # A straight chain aimed along its own axis cannot leave that line by Eq. (8)-(13)
        # alone (every point stays on it); start from a slightly bent copy instead. Not
        # when its tip is already on the target: only the normal is to turn, on the line.
        chain = _Chain(problem, settings, problem.q0 + SYMMETRY_BREAK_RAD)
    best_err, since_best = err, 0
    status = Status.MAX_ITERATIONS
    for _ in range(problem.max_iter):
        chain.forward()
        chain.backward()
        err = chain.error()
        history.append(err)
        # Fig. 8 stops on d_f <= epsilon; the end normal, a virtual link placed by the same
        # rules, must also be within its tolerance for the configuration to count.
        if err <= problem.tol_m and chain.normal_error() <= problem.normal_tol_rad:
            status = Status.CONVERGED
            break
        if err < best_err * (1.0 - 1e-12):
            best_err, since_best = err, 0
        else:
            since_best += 1
            if since_best >= settings.stall_iterations:
                status = Status.STALLED
                break
    return polished(problem, _output(chain, history, status, problem.target.position), settings)


def polished(problem: Problem, out: SolverOutput, settings) -> SolverOutput:
    """``out`` with its answer polished where ``settings.polish`` asks for it and the solve
    converged (:mod:`~hretr_bench.solvers._polish`); the polish's counts join ``info``."""
    if settings.polish is None or out.status is not Status.CONVERGED:
        return out
    q, info = _polisher().polish_answer(
        problem, out.q, settings.polish_max_iter, settings.polish_step_rad
    )
    return replace(out, q=q, info={**out.info, **info})


def _output(chain: _Chain, history: list[float], status: Status, target) -> SolverOutput:
    return SolverOutput(
        q=chain.q.copy(),
        iterations=len(history),
        history=np.array(history) + geo.far_target_shift(target, chain.robot.p1_m),
        status=status,
        info={"variant": chain.settings.variant, "backend": "reference"},
    )


def kernel_inputs(problem: Problem | BatchProblem, settings: FabrikSettings) -> tuple:
    """``(arrays, config)`` of the compiled kernel for a problem or a batch: the one place
    its inputs are built (``config`` a :data:`_fabrik_kernel.FabrikConfig`, made once per
    set of settings)."""
    has_normal = (
        problem.target.normal is not None
        if isinstance(problem, Problem)
        else problem.normals is not None
    )
    config = _config(
        has_normal, problem.tol_m, problem.normal_tol_rad, problem.max_iter,
        problem.constraints, settings,
    )  # fmt: skip
    return problem.robot.arrays, config


@lru_cache(maxsize=256)
def _config(has_normal, tol, normal_tol, max_iter, constraints, settings: FabrikSettings):
    """The kernel's :data:`_fabrik_kernel.FabrikConfig`: the leg rules on where the limits
    are and the variant has them (in both passes for ``"both"``), as ``_Chain`` derives
    them."""
    legs_on = bool(constraints and settings.variant != "cone" and settings.leg_rules)
    rules = np.array([kind in settings.leg_rules for kind in LEG_KINDS])
    rules.setflags(write=False)
    return _kernel().FabrikConfig(
        has_normal=has_normal,
        tol=tol,
        normal_tol=normal_tol,
        max_iter=max_iter,
        constrained=constraints,
        legs_on=legs_on,
        legs_forward=legs_on and settings.variant == "both",
        rules=rules,
        delta=settings.delta_theta_rad,
        stall_iterations=settings.stall_iterations,
    )


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


def _compiled_settings(options: dict, where: str) -> FabrikSettings:
    settings = FabrikSettings.from_options(**options)
    if settings.refine:
        raise InputError(f"{where}: refine=True is not compiled; use solve() per target")
    return settings


def _solve_compiled(problem: Problem, settings: FabrikSettings) -> SolverOutput:
    arrays, config = kernel_inputs(problem, settings)
    normal = problem.target.normal
    position = problem.target.position
    p1 = problem.robot.p1_m
    aim = geo.iteration_target(position, p1)
    q = np.empty(problem.robot.nq)
    history = np.empty(min(problem.max_iter, _kernel().HISTORY_START))
    normal = _ZERO3 if normal is None else normal
    obstacles = obstacle_arrays(problem.robot, settings)
    if obstacles is None:  # free space: the kernel's entry that makes no scene's arrays
        iterations, code, history = _kernel().fabrik_free(
            problem.q0, aim, normal, arrays, config, q, history
        )
    else:
        iterations, code, history = _kernel().fabrik_kernel(
            problem.q0, aim, normal, arrays, config, obstacles, q, history
        )
    history = history[:iterations].copy()
    if aim is not position:  # errors from the stand-in back to errors from the target
        history += geo.far_target_shift(position, p1)
    return SolverOutput(
        q=q,
        iterations=int(iterations),
        history=history,
        status=STATUS_OF_CODE[code],
        info={"variant": settings.variant},
    )


def fabrik_solve_batch(batch: BatchProblem, workers: int | None = None, **options) -> BatchOutput:
    """Solve every target of ``batch`` with the compiled kernel (a path if ``batch.chain``).

    Args:
        batch: The validated batch.
        workers: Threads to spread the targets over (at most the machine's cores; the
            kernel releases the GIL, :mod:`hretr_bench.threads`); None: every core this
            process may use. A path (``batch.chain``) is solved in order on one. The answers
            are the same whatever the count: each target is solved exactly as alone.
        **options: Fields of :class:`FabrikSettings` (``refine`` is not compiled and is
            refused; ``backend`` is ignored: a batch always runs the kernel).
    """
    workers = _workers(workers)
    settings = _compiled_settings(options, "solve_batch")
    arrays, config = kernel_inputs(batch, settings)
    N = len(batch)
    normals = np.zeros((N, 3)) if batch.normals is None else batch.normals
    Q = np.empty((N, batch.robot.nq))
    iterations = np.empty(N, dtype=np.int64)
    codes = np.empty(N, dtype=np.int64)
    positions = np.ascontiguousarray(geo.iteration_target(batch.positions, batch.robot.p1_m))
    q0 = batch.q0
    obstacles = _kernel_obstacles(batch.robot, settings)

    polish = None
    if settings.polish is not None:
        polish = _polisher().config_of(
            config.has_normal, config.tol, config.normal_tol,
            settings.polish_max_iter, settings.polish_step_rad,
        )  # fmt: skip
        robot = batch.robot

    def solve(lo: int, hi: int, starts=q0, chain: bool = batch.chain) -> None:  # no GIL
        _kernel().fabrik_batch(
            starts[lo:hi], positions[lo:hi], normals[lo:hi], arrays, config, obstacles, chain,
            Q[lo:hi], iterations[lo:hi], codes[lo:hi],
        )  # fmt: skip
        if polish is not None:  # the converged answers, to the targets themselves
            _polisher().polish_many(
                Q[lo:hi], batch.positions[lo:hi], normals[lo:hi], robot.arrays, polish,
                codes[lo:hi] == CONVERGED,
            )  # fmt: skip

    if batch.chain and polish is not None:  # a path: each target from the polished answer
        starts = np.array(np.broadcast_to(q0, Q.shape))
        for i in range(N):
            if i:
                starts[i] = Q[i - 1]
            solve(i, i + 1, starts, False)
    elif batch.chain:  # a path: in order, each target from the previous answer
        solve(0, N)
    else:
        run_chunks(solve, N, workers, min_per_thread=8)  # tens of us a target
    return BatchOutput(Q, iterations, STATUS_VALUES[codes])


def _workers(workers) -> int:
    """``workers`` as a thread count, at most the machine's cores; None: every core this
    process may use."""
    limit = machine_cores()
    if workers is None:
        return max(1, min(available_cores(), limit))
    workers = as_count("workers", workers)
    if workers > limit:
        raise InputError(f"workers must be at most {limit} (this machine's cores), got {workers}")
    return workers
