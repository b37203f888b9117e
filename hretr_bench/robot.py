"""The one model of the trunk: modules, the Pinocchio chain, conversions and constraints.

The chain is described once, as URDF text (:mod:`hretr_bench.urdf`); the Pinocchio model is
built from it. What is derived from a robot -- the Pinocchio model and data, the parameter
arrays of the compiled solvers, the modules' safe bends, and whatever a solver builds for it
(:meth:`Robot.memo`) -- is owned by the robot and made once.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from hretr_bench import geometry as geo
from hretr_bench import parameters
from hretr_bench.constraints import FEASIBLE_TOL, ConstraintReport, evaluate, worst_margins_local
from hretr_bench.limits import MECHANISM, State, check_limits, worst_margins
from hretr_bench.urdf import urdf_string
from hretr_bench.validation import (
    InputError,
    as_choice,
    as_count,
    as_finite,
    as_in_range,
    as_non_negative,
    as_positive,
    as_vector,
)

# Defaults for limits the paper does not print (SPEC §1). Table III needs theta_max = 40 deg;
# the leg U-joint and spherical limits below leave the Table III configuration feasible with
# margin (its largest values are 15.3 deg and 47.8 deg, see tests/test_robot.py).
PAPER_THETA_MAX_RAD = math.radians(40.0)
DEFAULT_LEG_U_MAX_RAD = math.radians(30.0)
DEFAULT_SPHERICAL_MAX_RAD = math.radians(55.0)
PAPER_TWIST_RAD = math.pi / 3.0
# How the module angles of a configuration are reported (Robot.module_angles): the U joints'
# own angles, or the paper's, measured in its leg frames (geometry.paper_module_angles).
ANGLE_CONVENTIONS = ("joint", "paper")


@dataclass(frozen=True)
class Module:
    """One 2-DOF parallel module: central link, two platforms and three UPS legs.

    Attributes:
        link_length_m: Central link length d_k [m] (base-platform centre to U joint).
        r_base_m: Radius of the leg attachment circle on the base platform [m].
        r_moving_m: Radius of the leg attachment circle on the moving platform [m].
        sleeve_m: UPS sleeve (barrel) length l_b [m]: the shortest leg (Eq. 14).
        rod_m: UPS push-rod length l_r [m]: the longest leg is l_b + l_r (Eq. 14).
        theta_max_rad: Limit of the central U-joint angle theta_k [rad] (Eq. 15).
        leg_u_max_rad: Limit of |phi_x| and |phi_y| of each leg's U joint [rad] (Eq. 23).
        spherical_max_rad: Limit of each spherical-joint angle eta [rad] (Eq. 25).
        gamma0_rad: Spherical-joint mounting angle gamma_0 [rad] (Eq. 24).
        twist_rad: Twist of this module's base frame about the previous module's axis [rad].
    """

    link_length_m: float
    r_base_m: float
    r_moving_m: float
    sleeve_m: float
    rod_m: float
    theta_max_rad: float = PAPER_THETA_MAX_RAD
    leg_u_max_rad: float = DEFAULT_LEG_U_MAX_RAD
    spherical_max_rad: float = DEFAULT_SPHERICAL_MAX_RAD
    gamma0_rad: float | None = None
    twist_rad: float = PAPER_TWIST_RAD

    def __post_init__(self) -> None:
        for name in ("link_length_m", "r_base_m", "r_moving_m", "sleeve_m", "rod_m"):
            as_positive(name, getattr(self, name))
        as_in_range("theta_max_rad", self.theta_max_rad, 0.0, math.pi / 2)
        as_in_range("leg_u_max_rad", self.leg_u_max_rad, 0.0, math.pi / 2)
        as_in_range("spherical_max_rad", self.spherical_max_rad, 0.0, math.pi)
        as_finite("twist_rad", self.twist_rad)
        if self.gamma0_rad is None:
            # Default: the socket axis lies along the leg in the straight configuration.
            object.__setattr__(self, "gamma0_rad", self.home_leg_tilt_rad)
        as_in_range("gamma0_rad", self.gamma0_rad, -math.pi / 2, math.pi / 2)
        home = self.home_leg_length_m
        if self.sleeve_m > home:
            raise InputError(
                f"sleeve_m = {self.sleeve_m} m is longer than the leg in the straight "
                f"configuration ({home:.6g} m): the module could not stand straight"
            )
        if self.sleeve_m + self.rod_m < home:
            raise InputError(
                f"rod_m = {self.rod_m} m is too short: sleeve_m + rod_m = "
                f"{self.sleeve_m + self.rod_m:.6g} m is less than the straight leg ({home:.6g} m)"
            )
        tilt = self.home_leg_tilt_rad
        if abs(tilt) > self.leg_u_max_rad:
            raise InputError(
                f"leg_u_max_rad = {self.leg_u_max_rad} rad is below the legs' tilt in the "
                f"straight configuration ({tilt:.6g} rad)"
            )
        if abs(tilt - self.gamma0_rad) > self.spherical_max_rad:
            raise InputError(
                f"spherical_max_rad = {self.spherical_max_rad} rad is below the spherical "
                f"angle in the straight configuration ({abs(tilt - self.gamma0_rad):.6g} rad)"
            )

    @property
    def home_leg_length_m(self) -> float:
        """Leg length in the straight configuration [m]."""
        return math.hypot(self.link_length_m, self.r_base_m - self.r_moving_m)

    @property
    def home_leg_tilt_rad(self) -> float:
        """Inward tilt of a leg from the platform normal in the straight configuration [rad]."""
        return math.atan2(self.r_base_m - self.r_moving_m, self.link_length_m)

    @property
    def leg_min_m(self) -> float:
        """Shortest admissible leg, l_b [m] (Eq. 14)."""
        return self.sleeve_m

    @property
    def leg_max_m(self) -> float:
        """Longest admissible leg, l_b + l_r [m] (Eq. 14)."""
        return self.sleeve_m + self.rod_m


class Robot:
    """An n-module trunk: the Pinocchio model and every conversion the solvers need.

    Joint angles ``q`` have shape (2n,) and follow the Pinocchio joints:
    ``q[2k] = phi_y`` and ``q[2k+1] = phi_x`` of module k+1 (the U joint turns about y
    first, then x: ``R = Rz(twist) Ry(phi_y) Rx(phi_x)``). Points are the platform
    centres P0..Pn, shape (n+1, 3), in metres in the base frame.

    Args:
        modules: The modules from the base to the tip; at least one.
        leg_frames: The frames the legs are attached in (:data:`geometry.LEG_FRAMES`):
            ``"chain"`` (default), the physical U-joint chain, or ``"paper"``, the frames
            built from each platform's normal alone that the paper's Table III uses (see
            :mod:`hretr_bench.geometry`). It changes the legs and their limits only; ``q``,
            the Pinocchio chain, the centres and the end normal are the same.
        limits: Limits beyond the mechanism's own (:class:`hretr_bench.limits.Limit`
            objects, each of a kind of its own): the robot holds them after the
            mechanism's four (:attr:`limits`), and the judge, :meth:`check`, ``dls-qp``,
            ``sqp`` and ``ipopt`` honour them (:meth:`with_limits`).
    """

    def __init__(self, modules: Sequence[Module], leg_frames: str = "chain", limits=()) -> None:
        self.leg_frames = as_choice("leg_frames", leg_frames, geo.LEG_FRAMES)
        self.added_limits = check_limits(limits)
        # every limit an answer is judged by: the mechanism's (Section 3.2.2), then the added
        self.limits = MECHANISM + self.added_limits
        modules = tuple(modules)
        if not modules:
            raise InputError("modules: a robot needs at least one module")
        for k, m in enumerate(modules):
            if not isinstance(m, Module):
                raise InputError(f"modules[{k}] is {type(m).__name__}, not a Module")
        self.modules = modules
        self.n_modules = len(modules)
        self.nq = 2 * self.n_modules
        self.link_lengths_m = np.array([m.link_length_m for m in modules])
        self.twists_rad = np.array([m.twist_rad for m in modules])
        self.theta_max_rad = np.array([m.theta_max_rad for m in modules])
        self.model = pin.buildModelFromXML(urdf_string(modules))
        self.end_frame_id = self.model.getFrameId("end")
        self._memo: dict = {}

    def with_leg_frames(self, leg_frames: str) -> Robot:
        """The same modules and limits under another leg-frame model (``self`` if it is
        this one)."""
        if as_choice("leg_frames", leg_frames, geo.LEG_FRAMES) == self.leg_frames:
            return self
        return Robot(self.modules, leg_frames=leg_frames, limits=self.added_limits)

    def with_limits(self, *limits) -> Robot:
        """The same robot holding these limits too, after its own
        (:class:`hretr_bench.limits.Limit` objects): a new robot, whose answers the judge,
        :meth:`check`, ``dls-qp``, ``sqp`` and ``ipopt`` hold to every one of them."""
        robot = Robot(self.modules, leg_frames=self.leg_frames, limits=self.added_limits + limits)
        # what depends on the modules and leg frames alone is this robot's, made once for
        # both (a scene's robot would otherwise scan the safe bends again, 80 ms)
        robot._geometry_of = getattr(self, "_geometry_of", None) or self
        return robot

    # ------------------------------------------------------------------ factories
    @classmethod
    def paper(
        cls,
        theta_max_rad: float = PAPER_THETA_MAX_RAD,
        leg_u_max_rad: float = DEFAULT_LEG_U_MAX_RAD,
        spherical_max_rad: float = DEFAULT_SPHERICAL_MAX_RAD,
        gamma0_rad: float | None = None,
        leg_frames: str = "chain",
        **unknown,
    ) -> Robot:
        """The paper's six-module robot (Tables I-II, d = 0.2 m, pi/3 twist).

        Args:
            theta_max_rad: Central U-joint limit [rad]; 40 deg reproduces Table III.
            leg_u_max_rad: Leg U-joint limit [rad] (not printed in the paper).
            spherical_max_rad: Spherical-joint limit [rad] (not printed in the paper).
            gamma0_rad: Spherical mounting angle [rad] (not printed); ``None`` aligns each
                socket with its leg in the straight configuration (7.1 deg for every module).
            leg_frames: ``"chain"`` (physical, default) or ``"paper"`` (Table III's frames).

        Raises:
            ValueError: For an out-of-range limit, or an option it does not know.
        """
        _refuse_unknown("Robot.paper", unknown, cls.paper)
        radii = (0.200, 0.175, 0.150, 0.125, 0.100, 0.075, 0.050)
        sleeve = (0.156, 0.156, 0.142, 0.142, 0.142, 0.140)
        rod = (0.162, 0.162, 0.142, 0.142, 0.142, 0.152)
        return cls(
            [
                Module(
                    link_length_m=0.2,
                    r_base_m=radii[k],
                    r_moving_m=radii[k + 1],
                    sleeve_m=sleeve[k],
                    rod_m=rod[k],
                    theta_max_rad=theta_max_rad,
                    leg_u_max_rad=leg_u_max_rad,
                    spherical_max_rad=spherical_max_rad,
                    gamma0_rad=gamma0_rad,
                    twist_rad=0.0 if k == 0 else PAPER_TWIST_RAD,
                )
                for k in range(6)
            ],
            leg_frames=leg_frames,
        )

    @classmethod
    def uniform(
        cls,
        n_modules: int,
        link_length_m: float = 0.2,
        radius_m: float = 0.125,
        sleeve_m: float = 0.142,
        rod_m: float = 0.142,
        theta_max_rad: float = PAPER_THETA_MAX_RAD,
        leg_u_max_rad: float = DEFAULT_LEG_U_MAX_RAD,
        spherical_max_rad: float = DEFAULT_SPHERICAL_MAX_RAD,
        twist_rad: float = PAPER_TWIST_RAD,
        leg_frames: str = "chain",
        **unknown,
    ) -> Robot:
        """A trunk of ``n_modules`` identical modules, for scaling studies.

        The defaults are the paper's middle modules (sleeve and rod 0.142 m) with equal
        platform radii on both sides, so that a module can be repeated any number of times.
        ``leg_frames`` is ``"chain"`` (physical, default) or ``"paper"``, as for
        :meth:`paper`.
        """
        _refuse_unknown("Robot.uniform", unknown, cls.uniform)
        n_modules = as_count("n_modules", n_modules)
        return cls(
            [
                Module(
                    link_length_m=link_length_m,
                    r_base_m=radius_m,
                    r_moving_m=radius_m,
                    sleeve_m=sleeve_m,
                    rod_m=rod_m,
                    theta_max_rad=theta_max_rad,
                    leg_u_max_rad=leg_u_max_rad,
                    spherical_max_rad=spherical_max_rad,
                    twist_rad=0.0 if k == 0 else twist_rad,
                )
                for k in range(int(n_modules))
            ],
            leg_frames=leg_frames,
        )

    def __repr__(self) -> str:
        added = (
            f", limits={[limit.kind for limit in self.added_limits]}" if self.added_limits else ""
        )
        return (
            f"Robot(n_modules={self.n_modules}, reach_m={self.reach_m:.4g}, "
            f"leg_frames={self.leg_frames!r}{added})"
        )

    # ------------------------------------------------------------------ derived, made once
    @cached_property
    def data(self) -> pin.Data:
        """The Pinocchio data of :attr:`model` that FK, Jacobians and the solvers share.

        Made on first use: ``createData`` takes 0.05 ms for 6 modules but about 0.7 s for 96.
        """
        return self.model.createData()

    @cached_property
    def safe_bends_rad(self) -> np.ndarray:
        """Each module's safe bend (:func:`hretr_bench.constraints.safe_bend_rad`), (n,).

        Zero under the ``"paper"`` leg frames: there a module's legs also depend on its
        frames' spin, which even a small bend can make large (near n = +-e_y, where A(n) is
        singular), so no bend is safe without checking the legs.
        """
        if getattr(self, "_geometry_of", None) is not None:
            return self._geometry_of.safe_bends_rad
        if self.leg_frames == "paper":
            return _read_only(np.zeros(self.n_modules))
        # the compiled scan (tests/test_margins.py: equal to safe_bend_rad), loaded here:
        # only the compiled solvers ask for safe bends, and they load numba anyway
        from hretr_bench.margins import safe_bend  # noqa: PLC0415

        return _read_only(np.array([safe_bend(m) for m in self.modules]))

    @cached_property
    def params(self) -> np.ndarray:
        """The modules' geometry and limits as the compiled solvers take them, (n, N_PARAMS).

        Columns as named in :mod:`hretr_bench.parameters`; read-only.
        """
        if getattr(self, "_geometry_of", None) is not None:
            return self._geometry_of.params
        bends = self.safe_bends_rad
        paper_frames = self.leg_frames == "paper"
        taus = geo.cumulative_twists(self.twists_rad)
        rows = [
            parameters.module_row(m, s, tau, paper_frames)
            for m, s, tau in zip(self.modules, bends, taus, strict=True)
        ]
        return _read_only(np.array(rows))

    @cached_property
    def arrays(self) -> parameters.RobotArrays:
        """The robot as every compiled kernel takes it, by name
        (:data:`hretr_bench.parameters.RobotArrays`): twists, parameter rows, link lengths
        and the leg-frame model."""
        if getattr(self, "_geometry_of", None) is not None:
            return self._geometry_of.arrays
        lengths = _read_only(np.array(self.link_lengths_m))
        return parameters.RobotArrays(
            self.twist_rotations, self.params, lengths, self.leg_frames == "paper"
        )

    @cached_property
    def twist_rotations(self) -> np.ndarray:
        """Rz(twist) of every module's base frame, (n, 3, 3), read-only."""
        return _read_only(parameters.twist_rotations(self.twists_rad))

    def memo(self, key, build):
        """What a solver derives from this robot (a built NLP, ...), made once by ``build()``.

        Kept on the robot, for its lifetime, under ``key`` (hashable; by convention a tuple
        starting with the solver's name).
        """
        try:
            return self._memo[key]
        except KeyError:
            value = self._memo[key] = build()
            return value

    # ------------------------------------------------------------------ basics
    @cached_property
    def reach_m(self) -> float:
        """Largest distance from P1 the tip can have: links 2..n end to end (Eq. 6)."""
        return float(self.link_lengths_m[1:].sum())

    @cached_property
    def reach_allowance_m(self) -> float:
        """Round-off allowance on the reach [m]: 16 ulp of the reach per module.

        The FK of a configuration at full reach lands a few ulp beyond ``reach_m``; such a
        target is reachable.
        """
        return 16.0 * self.n_modules * float(np.spacing(self.reach_m))

    def beyond_reach(self, positions, normals=None) -> np.ndarray | bool:
        """Whether targets lie beyond the reach (Eq. 6-7), decided here once for every
        solver, the judge and the sweep, with :attr:`reach_allowance_m`.

        Without ``normals``: the position's reach, ||P_t - P1|| > d_2 + ... + d_n (the
        judge's ``unreachable``). With ``normals`` (unit, like ``positions``): the pose's,
        the last link laid along the normal, so that the links before it must reach its
        base, ||P_t - d_n n_t - P1|| > d_2 + ... + d_(n-1). ``positions`` is (3,) (returns
        a bool) or (N, 3) (returns (N,) bools).
        """
        limit = self._reach_limit_m
        offset = np.asarray(positions, dtype=float) - self.p1_m
        if normals is not None:
            last = float(self.link_lengths_m[-1])
            offset = offset - last * np.asarray(normals, dtype=float)
            limit = limit - last
        if offset.ndim == 1:
            return math.hypot(offset[0], offset[1], offset[2]) > limit
        return geo.norm3(offset) > limit

    @cached_property
    def _reach_limit_m(self) -> float:
        return self.reach_m + self.reach_allowance_m

    @cached_property
    def p1_m(self) -> np.ndarray:
        """The fixed U joint of module 1, P1 = d_1 e_z [m], (3,), read-only."""
        return _read_only(np.array([0.0, 0.0, self.link_lengths_m[0]]))

    def q_home(self) -> np.ndarray:
        """The straight configuration, (2n,) zeros."""
        return np.zeros(self.nq)

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint bounds [rad], each (2n,): +-theta_max per axis.

        A box bound; the cone |theta_k| <= theta_max (``check``) is the tighter condition.
        """
        return self.model.lowerPositionLimit.copy(), self.model.upperPositionLimit.copy()

    def validate_q(self, q) -> np.ndarray:
        """``q`` as a float array of shape (2n,), or ``ValueError`` saying what is wrong."""
        return as_vector("q", q, self.nq)

    # ------------------------------------------------------------------ kinematics
    def forward(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio forward kinematics: centres P0..Pn (n+1, 3) [m] and end normal (3,)."""
        q = self.validate_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.end_frame_id)
        points = np.zeros((self.n_modules + 1, 3))
        for k in range(self.n_modules):
            points[k + 1] = self.data.oMi[2 * k + 1].translation
        normal = self.data.oMf[self.end_frame_id].rotation[:, 2].copy()
        return points, normal

    def end_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio forward kinematics of the tip alone: P_n [m] (3,) and end normal (3,)."""
        return self.end_pose_of_valid(self.validate_q(q))

    def end_pose_of_valid(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`end_pose` of a ``q`` that :meth:`validate_q` has returned (the judge's,
        checked once)."""
        pin.forwardKinematics(self.model, self.data, q)
        M = pin.updateFramePlacement(self.model, self.data, self.end_frame_id)
        return M.translation.copy(), M.rotation[:, 2].copy()

    def forward_many(self, Q) -> tuple[np.ndarray, np.ndarray]:
        """Tip positions (N, 3) [m] and end normals (N, 3) of N configurations Q (N, 2n).

        The point chain vectorised (:func:`geometry.tips_and_normals`), equal to Pinocchio's
        FK to round-off (tests/test_one_geometry.py).
        """
        Q = np.asarray(Q, dtype=float)
        return geo.tips_and_normals(Q, self.twists_rad, self.link_lengths_m)

    def points(self, q) -> np.ndarray:
        """Platform centres P0..Pn [m], (n+1, 3), from Pinocchio."""
        return self.forward(q)[0]

    def end_position(self, q) -> np.ndarray:
        """Tip position P_n [m], (3,), from Pinocchio."""
        return self.forward(q)[0][-1]

    def frames(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Base and moving frame rotations of every module in the U-joint chain, (n, 3, 3)."""
        return geo.chain_frames(self.validate_q(q), self.twists_rad)

    def leg_frames_of(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The frames each module's legs are attached in, base and moving, each (n, 3, 3).

        The chain's frames (:meth:`frames`) under ``leg_frames="chain"``; under ``"paper"``
        the frames built from the platform normals (:func:`geometry.paper_leg_frames`).
        """
        q = self.validate_q(q)
        if self.leg_frames == "chain":
            return geo.chain_frames(q, self.twists_rad)
        return geo.paper_leg_frames(geo.chain_normals(q, self.twists_rad)[0], self.twists_rad)

    def platform_normals(self, q) -> np.ndarray:
        """Normals of platforms 0..n, (n+1, 3): e_z, the links' directions, the end normal."""
        return geo.chain_normals(self.validate_q(q), self.twists_rad)[0]

    def spins_rad(self, q) -> np.ndarray:
        """Each module's spin delta_k [rad], (n,): its moving leg frame relative to its base
        leg frame is ``Ry(phi_y) Rx(phi_x) Rz(delta_k)`` in the robot's leg-frame model.

        Zero for every module of the physical chain (a U joint does not spin); under
        ``"paper"`` it is what makes those frames not a U-joint chain.
        """
        R = State(self, self.validate_q(q)).leg_rotations[0]
        U = geo.normal_frames(R[:, :, 2])  # the U joint that turns e_z to R's z axis
        spin = geo.matmul(np.swapaxes(U, -1, -2), R)
        return np.arctan2(spin[:, 1, 0], spin[:, 0, 0])

    def points_geometric(self, q) -> np.ndarray:
        """Centres from the point chain P_k = P_{k-1} + d_k B_k e_z (no Pinocchio), (n+1, 3)."""
        B, _ = self.frames(q)
        return geo.points_from_frames(B, self.link_lengths_m)

    def jacobian(self, q) -> np.ndarray:
        """Jacobian of (P_n, n_n) with respect to q, (6, 2n), from Pinocchio frame Jacobians.

        Rows 0-2: d(P_n)/dq [m/rad]; rows 3-5: d(n_n)/dq = omega x n_n [1/rad], with the
        angular Jacobian in the world-aligned frame at the tip.
        """
        q = self.validate_q(q)
        J = pin.computeFrameJacobian(
            self.model, self.data, q, self.end_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        normal = self.data.oMf[self.end_frame_id].rotation[:, 2]
        J_normal = -geo.matmul(pin.skew(normal), J[3:])
        return np.vstack([J[:3], J_normal])

    # ------------------------------------------------------------------ conversions
    def module_angles(self, q, convention: str = "joint") -> np.ndarray:
        """Per-module (phi_x, phi_y) [rad], (n, 2), in the order the paper tabulates them.

        Args:
            q: Joint angles [rad], (2n,).
            convention: ``"joint"``, the U joints' own angles (``q`` reordered), or
                ``"paper"``, the angles as the paper prints them: module k's moving normal
                in the paper's base frame, ``n_k = B_k Ry(phi_y) Rx(phi_x) e_z`` with
                ``B_k = A(n_{k-1}) Rz(tau_k)`` (:func:`geometry.paper_module_angles`). The two
                agree for module 1 and differ from module 2 on. Either is independent of
                the robot's ``leg_frames``.
        """
        q = self.validate_q(q)
        if as_choice("convention", convention, ANGLE_CONVENTIONS) == "joint":
            return np.stack([q[1::2], q[0::2]], axis=1)
        return geo.paper_module_angles(self.platform_normals(q), self.twists_rad)

    def q_from_module_angles(self, angles, convention: str = "joint") -> np.ndarray:
        """Joint angles from per-module (phi_x, phi_y) [rad], (n, 2) -> (2n,): the inverse
        of :meth:`module_angles` in the same ``convention``."""
        convention = as_choice("convention", convention, ANGLE_CONVENTIONS)
        angles = np.asarray(angles, dtype=float)
        if angles.shape != (self.n_modules, 2):
            raise InputError(f"angles must have shape ({self.n_modules}, 2), got {angles.shape}")
        if not np.all(np.isfinite(angles)):
            raise InputError("angles contain NaN or inf")
        if convention == "paper":
            normals = geo.normals_from_paper_angles(angles, self.twists_rad)
            return geo.q_from_directions(normals[:-1], normals[-1], self.twists_rad)
        q = np.empty(self.nq)
        q[0::2], q[1::2] = angles[:, 1], angles[:, 0]
        return self.validate_q(q)

    def q_from_points(self, points, end_normal=None) -> np.ndarray:
        """Joint angles of the chain through the centres ``points`` with end normal.

        Args:
            points: Centres P0..Pn [m], (n+1, 3). P0 must be the origin and P1 = d_1 e_z;
                the other links' directions are used (their lengths are not checked).
            end_normal: Normal of the last platform, (3,); ``None`` keeps the last module
                straight (normal along the last link).

        Returns:
            Joint angles [rad], (2n,).
        """
        n = self.n_modules
        P = np.asarray(points, dtype=float)
        if P.shape != (n + 1, 3):
            raise InputError(f"points must have shape ({n + 1}, 3), got {P.shape}")
        if not np.all(np.isfinite(P)):
            raise InputError("points contain NaN or inf")
        dirs = np.diff(P, axis=0)
        lengths = np.linalg.norm(dirs, axis=1)
        if np.any(lengths < 1e-12):
            k = int(np.argmin(lengths))
            raise InputError(f"points P{k} and P{k + 1} coincide: link {k + 1} has no direction")
        dirs = dirs / lengths[:, None]
        if not np.allclose(P[0], 0.0, atol=1e-9) or not np.allclose(dirs[0], [0, 0, 1], atol=1e-9):
            raise InputError("points: P0 must be the origin and P1 lie on +z (link 1 is fixed)")
        if end_normal is None:
            normal = dirs[-1]
        else:
            normal = as_vector("end_normal", end_normal, 3)
            norm = math.sqrt(geo.dot3(normal, normal))
            if norm < 1e-12:
                raise InputError("end_normal must be non-zero")
            normal = normal / norm
        return geo.q_from_directions(dirs, normal, self.twists_rad)

    # ------------------------------------------------------------------ legs
    def leg_endpoints(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Leg base points b and moving points a [m] (Eq. 4), each (n, 3, 3), in the
        robot's leg frames (:meth:`leg_frames_of`)."""
        P = self.points_geometric(q)
        B, F = self.leg_frames_of(q)
        b = np.empty((self.n_modules, 3, 3))
        a = np.empty((self.n_modules, 3, 3))
        for k, m in enumerate(self.modules):
            b[k], a[k] = geo.leg_endpoints(P[k], B[k], P[k + 1], F[k], m.r_base_m, m.r_moving_m)
        return b, a

    def leg_lengths(self, q) -> np.ndarray:
        """UPS leg lengths q_ki [m] (Eq. 5), (n, 3)."""
        return State(self, self.validate_q(q)).legs[0][0]

    def leg_u_angles(self, q) -> np.ndarray:
        """Leg U-joint angles (phi_x, phi_y) [rad] (Eq. 20-22), (n, 3, 2)."""
        return State(self, self.validate_q(q)).legs[1][0]

    def spherical_angles(self, q) -> np.ndarray:
        """Spherical-joint angles eta [rad] (Eq. 24-25), (n, 3)."""
        return State(self, self.validate_q(q)).legs[2][0]

    def bend_angles(self, q) -> np.ndarray:
        """Central U-joint angles theta_k [rad] (Eq. 15), (n,)."""
        return geo.bend_angles(self.validate_q(q))

    def check(
        self,
        q,
        scene=None,
        angle_tol_rad: float = FEASIBLE_TOL,
        length_tol_m: float = FEASIBLE_TOL,
    ) -> ConstraintReport:
        """Every limit the robot holds (:attr:`limits`: the mechanism's of Section 3.2.2,
        then any added) for configuration ``q``, and the clearance from ``scene``.

        Args:
            q: Joint angles [rad], (2n,).
            scene: Obstacles (:func:`hretr_bench.collision.with_scene`): the report adds
                the limit ``collision`` and its closest pair (``report.closest``).
            angle_tol_rad: Allowance on every angle limit [rad] (round-off; 1e-12 default),
                finite and >= 0.
            length_tol_m: Allowance on every length limit [m], finite and >= 0.
        """
        from hretr_bench.collision import with_scene  # noqa: PLC0415 - coal on first use

        q = self.validate_q(q)
        angle_tol_rad = as_non_negative("angle_tol_rad", angle_tol_rad)
        length_tol_m = as_non_negative("length_tol_m", length_tol_m)
        robot = with_scene(self, scene)
        return evaluate(State(robot, q), robot.limits, angle_tol_rad, length_tol_m)

    def module_worst_margin(self, k: int, phi_y: float, phi_x: float) -> float:
        """Smallest margin of every constraint of module ``k`` (0-based) at its own angles.

        Under the ``"chain"`` leg frames a module's legs are fixed in its base frame, so its
        four constraints depend on its two joint angles only: this is ``check`` restricted
        to one module [rad or m]. Under ``"paper"`` they also depend on the module's base
        normal, and this raises ``ValueError``: use :meth:`check` on a whole configuration.
        """
        if self.leg_frames != "chain":
            raise InputError(
                "module_worst_margin: under leg_frames='paper' a module's limits depend on "
                "its base normal too; use check(q)"
            )
        return float(worst_margins_local(self.modules[k], phi_y, phi_x)[0])

    def worst_margins(self, Q) -> np.ndarray:
        """Smallest margin of every limit of each of N configurations Q (N, 2n), (N,).

        ``check(q).worst_margin`` for every row at once (the same evaluator, vectorised).
        """
        return worst_margins(State(self, Q), self.limits)

    # ------------------------------------------------------------------ export
    def to_urdf(self, path, collision=None) -> Path:
        """Write the chain as a URDF file; returns its path.

        Joints ``module<k>_y`` and ``module<k>_x`` (revolute) appear in the order of ``q``;
        the last link ``end`` sits at P_n with the end normal as its z axis. The links carry
        the collision model's platforms and central links as ``<collision>`` elements
        (``collision``: a :class:`~hretr_bench.collision.CollisionModel`, its defaults if
        None; :func:`hretr_bench.urdf.urdf_string`).
        """
        path = Path(path)
        path.write_text(urdf_string(self.modules, collision=collision or _default_collision()))
        return path


def _default_collision():
    from hretr_bench.collision import CollisionModel  # noqa: PLC0415  (loads coal)

    return CollisionModel()


def _refuse_unknown(where: str, unknown: dict, factory) -> None:
    if unknown:
        known = [p for p in inspect.signature(factory).parameters if p != "unknown"]
        raise InputError(f"{where}: unknown option(s) {sorted(unknown)}; known: {known}")


def _read_only(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr
