"""The limits every answer is judged by: each kind of limit one object, written once.

A :class:`Limit` gives, for any configuration,

* its **margins** (>= 0 where it holds), raw in its own unit (m or rad) and normalised by
  its :meth:`~Limit.scales` (1 at the middle of a range, 0 on the limit), computed on a
  :class:`State` -- the NumPy reference, which :meth:`Robot.check
  <hretr_bench.robot.Robot.check>` reports;
* its **rows** for the nonlinear programs, ``lower <= g(q) <= upper`` as CasADi expressions
  (:meth:`~Limit.rows`): IPOPT and the SQP take them as they are, ``dls-qp`` linearises them
  (their Jacobian, from CasADi) in each step's QP.

A robot holds its list (``Robot.limits``): the mechanism's four of Section 3.2.2
(:data:`MECHANISM`: the central U-joint cone, the leg strokes, the leg U joints and the leg
spherical joints), then whatever a user adds (``Robot.with_limits``). ``Robot.check``, the
judges of one answer and of a batch, ``dls-qp``, ``sqp`` and ``ipopt`` read that list and
name no kind: an answer breaking any limit on it is ``infeasible``. The mechanism's four
are also compiled (:mod:`hretr_bench.core`: ``cone_margin``, ``leg_values`` and
``module_worst``, on the robot's flat arrays) for the judge's speed, and held equal to the
NumPy reference by ``tests/test_margins.py``; a limit a user adds is evaluated by its own
NumPy :meth:`~Limit.margins`, beside them. FABRIK's own rules (the cone rule, the
Delta-theta leg rules) are the paper's method and stay FABRIK's; its answers are judged by
the list like everyone's.

The leg-frame switch of the NumPy model is :attr:`State.leg_rotations` (through
:func:`hretr_bench.geometry.relative_leg_rotations`), of the CasADi one
``hretr_bench.solvers._nlp.NlpChain``, of the compiled one :func:`hretr_bench.core.
leg_rotation`.

A limit a user writes (``docs/usage.md`` has a floor, every platform centre at least a
height above the base plane): a subclass of :class:`Limit` with a ``kind``, a ``unit``,
:meth:`~Limit.shape`, :meth:`~Limit.margins` and :meth:`~Limit.rows`, optionally
:meth:`~Limit.scales` and :meth:`~Limit.values`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hretr_bench import geometry as geo
from hretr_bench.validation import InputError

# Round-off allowance on every limit [rad or m]: Robot.check's default, and the judges'; a
# limit may set its own (:attr:`Limit.tolerance`: a scene's clearance, measured by coal).
FEASIBLE_TOL = 1e-12


@dataclass(frozen=True)
class Row:
    """One row of an NLP, ``lower <= expr <= upper`` (either bound may be infinite).

    ``module`` and ``leg`` (0-based, None where it belongs to neither) place it along the
    chain: the NLP orders every limit's rows by module, then leg, then the limit's place in
    the robot's list, so that a module's rows stand together.
    """

    expr: object
    lower: float
    upper: float
    module: int | None = None
    leg: int | None = None


class State:
    """N configurations and what the limits read of them, each computed once on first use
    (the NumPy model, in the robot's leg-frame model).

    Attributes:
        robot: The robot.
        Q: Joint angles [rad], (N, 2n), read-only.
    """

    def __init__(self, robot, Q) -> None:
        Q = np.array(np.atleast_2d(np.asarray(Q, dtype=float)))
        if Q.ndim != 2 or Q.shape[1] != robot.nq:
            raise InputError(f"configurations must have shape (N, {robot.nq}), got {Q.shape}")
        Q.setflags(write=False)
        self.robot, self.Q = robot, Q

    @classmethod
    def of_rotations(cls, robot, rotations, bends=None) -> State:
        """The state of N samples whose modules' leg rotations (N, n, 3, 3) (and bends
        (N, n), else from the rotations' z axes, Eq. 15) are given: what the limits of each
        module alone read, for a module's candidate angles (``robot`` may be
        :func:`module_view`). It has no configurations: :attr:`centres` is not known."""
        state = cls.__new__(cls)
        R = np.asarray(rotations, dtype=float)
        state.robot, state.Q = robot, np.empty((R.shape[0], 0))
        state.__dict__["leg_rotations"] = R
        if bends is None:
            bends = np.arccos(np.clip(R[..., 2, 2], -1.0, 1.0))
        state.__dict__["bends"] = np.asarray(bends, dtype=float).reshape(R.shape[:2])
        return state

    def __len__(self) -> int:
        return self.Q.shape[0]

    @cached_property
    def bends(self) -> np.ndarray:
        """Each module's central U-joint angle theta [rad] (Eq. 15), (N, n):
        cos theta = cos(phi_x) cos(phi_y)."""
        return geo.bend_angles(self.Q)

    @cached_property
    def leg_rotations(self) -> np.ndarray:
        """Each module's moving leg frame relative to its base leg frame, (N, n, 3, 3), in
        the robot's leg-frame model (:func:`hretr_bench.geometry.relative_leg_rotations`):
        the one place the NumPy model tells the two apart."""
        robot = self.robot
        return geo.relative_leg_rotations(self.Q, robot.twists_rad, robot.leg_frames)

    @cached_property
    def legs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every leg's length [m] (Eq. 5), U-joint angles (phi_x, phi_y) [rad] (Eq. 20-22)
        and spherical-joint angle [rad] (Eq. 24-25): (N, n, 3), (N, n, 3, 2), (N, n, 3)."""
        robot, N, n = self.robot, len(self), self.robot.n_modules
        lengths, leg_u, spherical = geo.leg_values_of_rotation(
            np.tile(robot.link_lengths_m, N),
            np.tile([m.r_base_m for m in robot.modules], N),
            np.tile([m.r_moving_m for m in robot.modules], N),
            np.tile([m.gamma0_rad for m in robot.modules], N),
            self.leg_rotations.reshape(N * n, 3, 3),
        )
        return lengths.reshape(N, n, 3), leg_u.reshape(N, n, 3, 2), spherical.reshape(N, n, 3)

    @cached_property
    def leg_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Every leg's base point b_i and moving point a_i in the world [m] (Eq. 4), each
        (N, n, 3, 3): leg i at angle beta_i on both platforms, in the module's leg frames
        of the robot's leg-frame model (:meth:`hretr_bench.robot.Robot.leg_frames_of`)."""
        robot = self.robot
        B, F = self.chain_frames
        if robot.leg_frames == "paper":  # the normals of geometry.chain_normals
            normals = np.empty((len(self), robot.n_modules + 1, 3))
            normals[:, 0] = (0.0, 0.0, 1.0)
            normals[:, 1:] = F[:, :, :, 2]
            B, F = geo.paper_leg_frames(normals, robot.twists_rad)
        angles = geo.LEG_ANGLES_RAD
        u = np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1)
        r_base = np.array([m.r_base_m for m in robot.modules])[None, :, None, None]
        r_moving = np.array([m.r_moving_m for m in robot.modules])[None, :, None, None]
        P = self.centres
        b = P[:, :-1, None, :] + r_base * np.einsum("nkij,lj->nkli", B, u)
        a = P[:, 1:, None, :] + r_moving * np.einsum("nkij,lj->nkli", F, u)
        return b, a

    @cached_property
    def chain_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """Every module's base and moving frame (:func:`hretr_bench.geometry.chain_frames`),
        each (N, n, 3, 3): computed once for the centres and the legs."""
        return geo.chain_frames(self.Q, self.robot.twists_rad)

    @cached_property
    def centres(self) -> np.ndarray:
        """The platform centres P0..Pn [m], (N, n+1, 3), by the point chain
        P_k = P_(k-1) + d_k B_k e_z (:func:`hretr_bench.geometry.chain_frames`)."""
        robot = self.robot
        B, _ = self.chain_frames
        out = np.zeros((len(self), robot.n_modules + 1, 3))
        out[:, 1:] = np.cumsum(B[:, :, :, 2] * robot.link_lengths_m[None, :, None], axis=1)
        return out


class Limit:
    """One kind of limit, for every configuration of a robot: a base class to subclass.

    Class attributes:
        kind: Its name in reports and violations (``"central_u"``, ``"floor"``); unique
            on a robot.
        unit: ``"m"`` or ``"rad"``: the unit of its margins, as a violation is printed.
        compiled: Whether the compiled core (:mod:`hretr_bench.core`) evaluates it too
            (the mechanism's four); a user's limit is evaluated by :meth:`margins`.
        tolerance: How far past it a margin may be and the limit still hold [unit]
            (the round-off of what measures it); None: the evaluator's default,
            :data:`FEASIBLE_TOL`.
        world_limit: A limit of the world around the robot (a scene's clearance), not of its
            mechanism: every answer is judged by it, ``constraints=False`` too, which
            drops only the mechanism's limits and the others a user adds.
    """

    kind: str = ""
    unit: str = "m"
    compiled: bool = False
    tolerance: float | None = None
    world_limit: bool = False

    def shape(self, robot) -> tuple[int, ...]:
        """The shape of one configuration's margins, e.g. ``(n,)`` one a module."""
        raise NotImplementedError

    def margins(self, state: State) -> np.ndarray:
        """Its margins in each of ``state``'s configurations, (N, *shape) [unit]: >= 0
        where the limit holds, the distance to breaking it."""
        raise NotImplementedError

    def values(self, state: State) -> np.ndarray:
        """What the limit measures, (N, *shape), as :meth:`Robot.check` reports it; by
        default the margins themselves."""
        return self.margins(state)

    def report_values(self, state: State) -> np.ndarray:
        """The values a violation gives, (N, *shape); :meth:`values` by default."""
        return self.values(state)

    def bounds(self, state: State) -> np.ndarray:
        """The bound each value is held to, (N, *shape), for a violation's message; by
        default 0 (the margin is the value)."""
        return np.zeros((len(state), *self.shape(state.robot)))

    def scales(self, robot) -> np.ndarray:
        """What a margin is divided by to be normalised, (*shape) or a scalar [unit]: the
        half-width of a range, or a limit's size, so that margins of metres and of radians
        compare (:func:`hretr_bench.redundancy.normalised_margins`); 1 by default."""
        return np.ones(self.shape(robot))

    def rows(self, chain, slack=None) -> list[Row]:
        """Its rows for the NLPs (:class:`Row`, CasADi expressions in the chain's symbols):
        ``chain`` is the NLP's chain (``hretr_bench.solvers._nlp.NlpChain``: ``q``, the
        centres, each module's angles, leg rotation and legs). With ``slack`` (a CasADi
        symbol t), the rows that keep a normalised margin of at least t (the margin
        objective); a limit whose rows cannot shrink refuses it."""
        raise NotImplementedError

    def place(self, index: tuple[int, ...]) -> tuple[int | None, int | None]:
        """Where the margin at ``index`` (of :meth:`shape`) sits: (module, leg), 1-based as
        the paper numbers them, None for neither. By default the first index is the
        module and the second the leg."""
        module = index[0] + 1 if len(index) > 0 else None
        leg = index[1] + 1 if len(index) > 1 else None
        return module, leg

    def detail(self, index: tuple[int, ...]) -> str | None:
        """Where the margin at ``index`` sits, in words, for a limit that :meth:`place`
        cannot say by module and leg (a collision's pair); None by default."""
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}(kind={self.kind!r})"


@dataclass(frozen=True)
class ModuleView:
    """One module as a one-module robot, for :meth:`State.of_rotations` (what the
    mechanism's limits read of a robot: its modules and their limits)."""

    module: object

    @property
    def modules(self) -> tuple:
        return (self.module,)

    @property
    def n_modules(self) -> int:
        return 1

    @property
    def link_lengths_m(self) -> np.ndarray:
        return np.array([self.module.link_length_m])

    @property
    def theta_max_rad(self) -> np.ndarray:
        return np.array([self.module.theta_max_rad])


def module_view(module) -> ModuleView:
    return ModuleView(module)


def _module_field(robot, name: str) -> np.ndarray:
    return np.array([getattr(m, name) for m in robot.modules])


def _ca():
    """CasADi, imported where an NLP is built (the model itself does not load it)."""
    import casadi  # noqa: PLC0415

    return casadi


class CentralCone(Limit):
    """The central U joint's bend, theta_k <= theta_max (Eq. 15), one a module.

    NLP row: cos(phi_x) cos(phi_y) >= cos(theta_max); with a slack t, >= cos((1 - t)
    theta_max). Compiled: :func:`hretr_bench.core.cone_margin`.
    """

    kind, unit, compiled = "central_u", "rad", True

    def shape(self, robot):
        return (robot.n_modules,)

    def values(self, state):
        return state.bends

    def bounds(self, state):
        return np.broadcast_to(state.robot.theta_max_rad, state.bends.shape)

    def margins(self, state):
        return state.robot.theta_max_rad - state.bends

    def scales(self, robot):
        return robot.theta_max_rad

    def rows(self, chain, slack=None):
        ca, out = _ca(), []
        for k, m in enumerate(chain.robot.modules):
            phi_y, phi_x = chain.angles(k)
            c = ca.cos(phi_x) * ca.cos(phi_y)
            if slack is None:
                out.append(Row(c, math.cos(m.theta_max_rad), math.inf, k))
            else:
                out.append(Row(c - ca.cos(m.theta_max_rad * (1 - slack)), 0.0, math.inf, k))
        return out


class LegStroke(Limit):
    """Each leg's length within its stroke, l_b <= q_ki <= l_b + l_r (Eq. 14), three a
    module; the margin is the distance to the nearer end.

    NLP row: l_b <= ||leg|| <= l_b + l_r; with a slack t, each end moved t half-widths in
    (two rows). Compiled: :func:`hretr_bench.core.leg_values`, in ``module_worst``.
    """

    kind, unit, compiled = "leg_length", "m", True

    def shape(self, robot):
        return (robot.n_modules, 3)

    def values(self, state):
        return state.legs[0]

    def _ends(self, robot):
        return _module_field(robot, "leg_min_m")[:, None], _module_field(robot, "leg_max_m")[
            :, None
        ]

    def bounds(self, state):
        low, high = self._ends(state.robot)
        lengths = state.legs[0]
        return np.where(lengths < (low + high) / 2.0, low, high)

    def margins(self, state):
        low, high = self._ends(state.robot)
        lengths = state.legs[0]
        return np.minimum(lengths - low, high - lengths)

    def scales(self, robot):
        low, high = self._ends(robot)
        return np.broadcast_to((high - low) / 2.0, self.shape(robot))

    def rows(self, chain, slack=None):
        out = []
        for k, m in enumerate(chain.robot.modules):
            half = (m.leg_max_m - m.leg_min_m) / 2.0
            for i in range(3):
                length = chain.leg(k, i)[1]
                if slack is None:
                    out.append(Row(length, m.leg_min_m, m.leg_max_m, k, i))
                else:  # each end of the stroke, t half-widths in
                    out.append(Row(length - half * slack, m.leg_min_m, math.inf, k, i))
                    out.append(Row(length + half * slack, -math.inf, m.leg_max_m, k, i))
        return out


# How the NLP writes the leg U joints' two-sided limits (IPOPT's ``u_joint_rows``): a row
# for each side of each angle, or one row for each angle, in squares.
U_JOINT_ROWS = ("sides", "paired")


class LegUJoint(Limit):
    """Each leg's base U joint, |phi_x|, |phi_y| <= leg_u_max (Eq. 20-23), two a leg; the
    values are the signed angles, the margins leg_u_max - |phi|.

    NLP rows, on the leg's unit direction w in its U-joint frame (z normal, x to the
    centre): ``"sides"``, sin(max) -+ w_y >= 0 and w_z sin(max) -+ w_x cos(max) >= 0;
    ``"paired"`` (the chain's ``u_rows``), sin^2(max) - w_y^2 >= 0 and (w_z sin max)^2 -
    (w_x cos max)^2 >= 0, which are the same set wherever the cone holds (the leg's rise is
    at least d - r sin(theta_max) > 0). With a slack t, max shrunk to (1 - t) max (the
    sides only). Compiled: :func:`hretr_bench.core.leg_values`.
    """

    kind, unit, compiled = "leg_u", "rad", True

    def shape(self, robot):
        return (robot.n_modules, 3, 2)

    def values(self, state):
        return state.legs[1]

    def bounds(self, state):
        return np.broadcast_to(
            _module_field(state.robot, "leg_u_max_rad")[:, None, None], state.legs[1].shape
        )

    def margins(self, state):
        return _module_field(state.robot, "leg_u_max_rad")[:, None, None] - np.abs(state.legs[1])

    def scales(self, robot):
        return np.broadcast_to(
            _module_field(robot, "leg_u_max_rad")[:, None, None], self.shape(robot)
        )

    def rows(self, chain, slack=None):
        ca, out = _ca(), []
        paired = chain.u_rows == "paired"
        if paired and slack is not None:
            raise InputError("the margin objective needs the 'sides' U-joint rows")
        for k, m in enumerate(chain.robot.modules):
            u_max = m.leg_u_max_rad * (1 - slack) if slack is not None else m.leg_u_max_rad
            sin_u, cos_u = (ca.sin(u_max), ca.cos(u_max)) if slack is not None else (
                math.sin(u_max), math.cos(u_max))  # fmt: skip
            for i, beta in enumerate(geo.LEG_ANGLES_RAD):
                # Eq. (20-22): the leg in its U-joint frame (z normal, x to the centre)
                w_u = ca.DM(geo.rot_z(beta + math.pi).T) @ chain.leg(k, i)[2]
                if paired:
                    exprs = [sin_u**2 - w_u[1] ** 2, (w_u[2] * sin_u) ** 2 - (w_u[0] * cos_u) ** 2]
                else:
                    exprs = [
                        sin_u - w_u[1],  # phi_x = -asin(w_y) >= -max
                        sin_u + w_u[1],  # phi_x <= max
                        w_u[2] * sin_u - w_u[0] * cos_u,  # phi_y = atan2(w_x, w_z) <= max
                        w_u[2] * sin_u + w_u[0] * cos_u,  # phi_y >= -max
                    ]
                out += [Row(e, 0.0, math.inf, k, i) for e in exprs]
        return out

    def report_values(self, state):
        return np.abs(state.legs[1])  # a violation gives the angle's size


class SphericalJoint(Limit):
    """Each leg's spherical joint on the moving platform, eta <= spherical_max (Eq. 24-25),
    one a leg: the angle between the socket's axis (the platform normal tilted by gamma_0
    towards the centre in the leg's radial plane) and the leg.

    NLP row: socket . w >= cos(spherical_max); with a slack t, >= cos((1 - t) max).
    Compiled: :func:`hretr_bench.core.leg_values`.
    """

    kind, unit, compiled = "spherical", "rad", True

    def shape(self, robot):
        return (robot.n_modules, 3)

    def values(self, state):
        return state.legs[2]

    def bounds(self, state):
        return np.broadcast_to(
            _module_field(state.robot, "spherical_max_rad")[:, None], state.legs[2].shape
        )

    def margins(self, state):
        return _module_field(state.robot, "spherical_max_rad")[:, None] - state.legs[2]

    def scales(self, robot):
        return np.broadcast_to(
            _module_field(robot, "spherical_max_rad")[:, None], self.shape(robot)
        )

    def rows(self, chain, slack=None):
        ca, out = _ca(), []
        for k, m in enumerate(chain.robot.modules):
            g0, R = m.gamma0_rad, chain.leg_rotation(k)
            for i, beta in enumerate(geo.LEG_ANGLES_RAD):
                # Eq. (24-25): the socket axis, in the module's base leg frame
                s_local = [-math.sin(g0) * math.cos(beta), -math.sin(g0) * math.sin(beta)]
                socket = R @ ca.DM([*s_local, math.cos(g0)])
                dot = ca.dot(socket, chain.leg(k, i)[2])
                if slack is None:
                    out.append(Row(dot, math.cos(m.spherical_max_rad), math.inf, k, i))
                else:
                    bound = ca.cos(m.spherical_max_rad * (1 - slack))
                    out.append(Row(dot - bound, 0.0, math.inf, k, i))
        return out


# The mechanism's own limits (Section 3.2.2), in the order every report and table lists
# them: every robot holds them first.
MECHANISM = (CentralCone(), LegStroke(), LegUJoint(), SphericalJoint())
LEG_KINDS = tuple(limit.kind for limit in MECHANISM[1:])  # the leg rules' names (FABRIK's)


def module_worst_margins(module, rotations, bends=None, limits=MECHANISM) -> np.ndarray:
    """The smallest margin of the mechanism's ``limits`` (all four by default; the leg
    rules' alone: ``MECHANISM[1:]``) of one module at N leg rotations, (N,): its moving leg
    frame relative to its base leg frame, (N, 3, 3), either leg-frame model (and its bends,
    (N,), else from the rotations)."""
    R = np.asarray(rotations, dtype=float).reshape(-1, 1, 3, 3)
    state = State.of_rotations(module_view(module), R, bends)
    return worst_margins(state, limits)


def check_limits(limits) -> tuple[Limit, ...]:
    """``limits`` (further ones a robot holds beyond :data:`MECHANISM`) as a tuple, each a
    :class:`Limit` with a kind of its own; ``InputError`` naming what is wrong."""
    if isinstance(limits, Limit):
        limits = (limits,)
    try:
        limits = tuple(limits)
    except TypeError:
        raise InputError(f"limits must be a sequence of Limit objects, got {limits!r}") from None
    kinds = [limit.kind for limit in MECHANISM]
    for i, limit in enumerate(limits):
        if not isinstance(limit, Limit):
            raise InputError(f"limits[{i}] is {type(limit).__name__}, not a hretr_bench.Limit")
        if not isinstance(limit.kind, str) or not limit.kind:
            raise InputError(f"limits[{i}] ({type(limit).__name__}) has no kind (a name)")
        if limit.kind in kinds:
            raise InputError(f"limits[{i}]: a limit of kind {limit.kind!r} is already held")
        if limit.unit not in ("m", "rad"):
            raise InputError(f"limit {limit.kind!r}: unit must be 'm' or 'rad', got {limit.unit!r}")
        kinds.append(limit.kind)
    return limits


def margins_of(limit: Limit, state: State) -> np.ndarray:
    """``limit.margins(state)``, checked: (N, *shape) and no NaN, or ``InputError`` naming
    the limit (a user's limit that answers what it should not)."""
    out = np.asarray(limit.margins(state), dtype=float)
    shape = (len(state), *limit.shape(state.robot))
    if out.shape != shape:
        raise InputError(f"limit {limit.kind!r}: margins have shape {out.shape}, not {shape}")
    if np.isnan(out).any():
        raise InputError(f"limit {limit.kind!r}: its margins contain NaN")
    return out


def worst_margins(state: State, limits) -> np.ndarray:
    """The smallest margin of ``limits`` in each configuration of ``state``, (N,) [m or
    rad]; +inf without limits."""
    worst = np.full(len(state), np.inf)
    for limit in limits:
        m = margins_of(limit, state)
        if m.size:
            worst = np.minimum(worst, m.reshape(len(state), -1).min(axis=1))
    return worst


def tolerance_of(limit: Limit, default: float = FEASIBLE_TOL) -> float:
    """The limit's own :attr:`~Limit.tolerance`, or ``default`` where it sets none."""
    return default if limit.tolerance is None else float(limit.tolerance)


def held_margins(state: State, limits) -> tuple[np.ndarray, np.ndarray]:
    """(the smallest margin of ``limits``, the smallest margin plus its limit's tolerance)
    in each configuration of ``state``, each (N,), +inf without limits: every limit holds
    where the second is >= 0 (the judge's verdict on limits it does not compile)."""
    worst = np.full(len(state), np.inf)
    held = np.full(len(state), np.inf)
    for limit in limits:
        m = margins_of(limit, state)
        if m.size:
            low = m.reshape(len(state), -1).min(axis=1)
            worst = np.minimum(worst, low)
            held = np.minimum(held, low + tolerance_of(limit))
    return worst, held


def added_limits_hold(robot, q) -> bool:
    """Whether configuration q keeps every limit added to the robot (a scene's clearance,
    a user's limit), each within its tolerance; True for a robot with none."""
    return not robot.added_limits or held_margins(State(robot, q), robot.added_limits)[1][0] >= 0


def normalised_margins(state: State, limits) -> np.ndarray:
    """Every margin of ``limits`` over its scale, (N, M), limit by limit in order and each
    limit's margins flattened in its own order (the mechanism's: cone, strokes, U joints,
    spherical joints; :func:`hretr_bench.redundancy.normalised_margins`)."""
    N = len(state)
    parts = [
        (margins_of(limit, state) / limit.scales(state.robot)).reshape(N, -1) for limit in limits
    ]
    return np.hstack(parts) if parts else np.zeros((N, 0))


__all__ = [
    "FEASIBLE_TOL",
    "LEG_KINDS",
    "MECHANISM",
    "U_JOINT_ROWS",
    "CentralCone",
    "LegStroke",
    "LegUJoint",
    "Limit",
    "Row",
    "SphericalJoint",
    "State",
    "check_limits",
    "held_margins",
    "margins_of",
    "module_worst_margins",
    "normalised_margins",
    "tolerance_of",
    "worst_margins",
]
