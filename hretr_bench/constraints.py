"""The constraint evaluator: every mechanical limit of Section 3.2.2 with its margin.

A margin is ``limit - value`` (positive when the limit holds); for leg lengths it is the
distance to the nearer end of the stroke (Eq. 14). Angle margins are in radians and
length margins in metres; ``worst_margin`` is the smallest of all of them in those units.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from hretr_bench.geometry import (
    leg_values_local,
    leg_values_of_rotation,
    relative_leg_rotations,
    ry_rx,
)

LEG_KINDS = ("leg_length", "leg_u", "spherical")
# Round-off allowance on every limit [rad or m]: Robot.check's default, and the batch judge's.
FEASIBLE_TOL = 1e-12


def module_leg_margins(module, lengths, leg_u, spherical) -> dict:
    """Margins of one module's leg constraints: Eq. (14), (23) and the spherical limit.

    Args:
        module: A :class:`~hretr_bench.robot.Module` (its limits are read).
        lengths: Leg lengths [m], (3,).
        leg_u: Leg U-joint angles (phi_x, phi_y) [rad], (3, 2).
        spherical: Spherical-joint angles [rad], (3,).

    Returns:
        ``{"leg_length": (3,), "leg_u": (3, 2), "spherical": (3,)}``, positive where held.
    """
    return leg_margins(
        module.leg_min_m,
        module.leg_max_m,
        module.leg_u_max_rad,
        module.spherical_max_rad,
        lengths,
        leg_u,
        spherical,
    )


def leg_margins(leg_min, leg_max, u_max, s_max, lengths, leg_u, spherical) -> dict:
    """:func:`module_leg_margins` of N modules at once.

    The limits are scalars or (N,) arrays, one per module; the values are as
    ``module_leg_margins`` takes them with a leading axis of N (or without, for one module).
    """
    leg_min, leg_max = np.asarray(leg_min)[..., None], np.asarray(leg_max)[..., None]
    return {
        "leg_length": np.minimum(lengths - leg_min, leg_max - lengths),
        "leg_u": np.asarray(u_max)[..., None, None] - np.abs(leg_u),
        "spherical": np.asarray(s_max)[..., None] - spherical,
    }


def leg_values_many(robot, Q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every leg's length [m], U-joint angles and spherical-joint angle [rad] of N
    configurations Q (N, 2n) in the robot's leg-frame model, as (N, n, 3), (N, n, 3, 2)
    and (N, n, 3): :func:`~hretr_bench.geometry.leg_values_of_rotation`, vectorised."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    N, n = Q.shape[0], robot.n_modules
    mods = robot.modules
    R = relative_leg_rotations(Q, robot.twists_rad, robot.leg_frames)
    lengths, leg_u, spherical = leg_values_of_rotation(
        np.tile([m.link_length_m for m in mods], N),
        np.tile([m.r_base_m for m in mods], N),
        np.tile([m.r_moving_m for m in mods], N),
        np.tile([m.gamma0_rad for m in mods], N),
        R.reshape(N * n, 3, 3),
    )
    return lengths.reshape(N, n, 3), leg_u.reshape(N, n, 3, 2), spherical.reshape(N, n, 3)


@dataclass(frozen=True)
class Violation:
    """One broken limit: which constraint, where, and by how much."""

    kind: str
    module: int  # 1-based, as the paper numbers modules
    leg: int | None  # 1-based; None for the central U joint
    value: float
    limit: float
    margin: float

    def __str__(self) -> str:
        unit, scale = ("m", 1.0) if self.kind == "leg_length" else ("deg", 180.0 / np.pi)
        where = f"module {self.module}" + ("" if self.leg is None else f" leg {self.leg}")
        return (
            f"{where}: {self.kind} {self.value * scale:.6g} {unit} breaks limit "
            f"{self.limit * scale:.6g} {unit} by {-self.margin * scale:.3g} {unit}"
        )

    def as_dict(self) -> dict:
        return {
            "kind": self.kind,
            "module": self.module,
            "leg": self.leg,
            "value": self.value,
            "limit": self.limit,
            "margin": self.margin,
        }


@dataclass(frozen=True)
class ConstraintReport:
    """Values, limits and margins of every constraint of one configuration.

    Attributes:
        theta_rad: Central U-joint angles, (n,); limit ``theta_max_rad`` (n,).
        leg_length_m: Leg lengths, (n, 3); stroke ``leg_min_m``..``leg_max_m`` (n,).
        leg_u_rad: Leg U-joint angles (phi_x, phi_y), (n, 3, 2); limit ``leg_u_max_rad`` (n,).
        spherical_rad: Spherical-joint angles, (n, 3); limit ``spherical_max_rad`` (n,).
        margins: Per kind, the margin array of the same shape as the values.
        violations: Every broken limit, base to tip.
    """

    theta_rad: np.ndarray
    theta_max_rad: np.ndarray
    leg_length_m: np.ndarray
    leg_min_m: np.ndarray
    leg_max_m: np.ndarray
    leg_u_rad: np.ndarray
    leg_u_max_rad: np.ndarray
    spherical_rad: np.ndarray
    spherical_max_rad: np.ndarray
    margins: dict = field(repr=False)
    violations: tuple[Violation, ...]

    @property
    def ok(self) -> bool:
        """True when every limit holds (within the tolerance the report was made with)."""
        return not self.violations

    @property
    def min_margins(self) -> dict:
        """Smallest margin of each kind (rad or m)."""
        return {kind: float(np.min(m)) for kind, m in self.margins.items()}

    @property
    def worst_margin(self) -> float:
        """Smallest margin of all constraints (rad for angles, m for lengths)."""
        return min(self.min_margins.values())

    def summary(self) -> str:
        if self.ok:
            return f"all constraints hold (worst margin {self.worst_margin:.4g})"
        return "\n".join(str(v) for v in self.violations)


def evaluate(
    robot,
    theta,
    legs,
    leg_u,
    spherical,
    angle_tol_rad: float = FEASIBLE_TOL,
    length_tol_m: float = FEASIBLE_TOL,
) -> ConstraintReport:
    """Build the report from per-module values (see :meth:`Robot.check`)."""
    mods = robot.modules
    theta_max = np.array([m.theta_max_rad for m in mods])
    leg_min = np.array([m.leg_min_m for m in mods])
    leg_max = np.array([m.leg_max_m for m in mods])
    u_max = np.array([m.leg_u_max_rad for m in mods])
    s_max = np.array([m.spherical_max_rad for m in mods])
    margins = {"central_u": theta_max - theta}
    margins.update(leg_margins(leg_min, leg_max, u_max, s_max, legs, leg_u, spherical))
    violations: list[Violation] = []
    broken = (
        np.min(margins["central_u"]) < -angle_tol_rad
        or np.min(margins["leg_length"]) < -length_tol_m
        or np.min(margins["leg_u"]) < -angle_tol_rad
        or np.min(margins["spherical"]) < -angle_tol_rad
    )
    for k in range(len(mods) if broken else 0):
        if margins["central_u"][k] < -angle_tol_rad:
            violations.append(
                Violation("central_u", k + 1, None, theta[k], theta_max[k], margins["central_u"][k])
            )
        for i in range(3):
            m_len = margins["leg_length"][k, i]
            if m_len < -length_tol_m:
                limit = leg_min[k] if legs[k, i] < leg_min[k] else leg_max[k]
                violations.append(Violation("leg_length", k + 1, i + 1, legs[k, i], limit, m_len))
            j = int(np.argmin(margins["leg_u"][k, i]))
            if margins["leg_u"][k, i, j] < -angle_tol_rad:
                value = abs(leg_u[k, i, j])
                margin = margins["leg_u"][k, i, j]
                violations.append(Violation("leg_u", k + 1, i + 1, value, u_max[k], margin))
            if margins["spherical"][k, i] < -angle_tol_rad:
                margin = margins["spherical"][k, i]
                violations.append(
                    Violation("spherical", k + 1, i + 1, spherical[k, i], s_max[k], margin)
                )
    return ConstraintReport(
        theta_rad=np.asarray(theta),
        theta_max_rad=theta_max,
        leg_length_m=np.asarray(legs),
        leg_min_m=leg_min,
        leg_max_m=leg_max,
        leg_u_rad=np.asarray(leg_u),
        leg_u_max_rad=u_max,
        spherical_rad=np.asarray(spherical),
        spherical_max_rad=s_max,
        margins=margins,
        violations=tuple(violations),
    )


def worst_margins_local(modules, phi_y, phi_x) -> np.ndarray:
    """Smallest margin of all four constraints of N (module, angles) pairs, (N,).

    Under the ``"chain"`` leg frames a module's legs are fixed in its base frame, so its
    constraints depend on its own two angles only: :func:`worst_margins_of_rotation` with
    the U joint's rotation ``Ry(phi_y) Rx(phi_x)``.

    Args:
        modules: N :class:`~hretr_bench.robot.Module` (one per pair), or one for all.
        phi_y: Angles about y [rad], (N,).
        phi_x: Angles about x [rad], (N,).
    """
    a = np.atleast_1d(np.asarray(phi_y, dtype=float))
    b = np.atleast_1d(np.asarray(phi_x, dtype=float))
    return worst_margins_of_rotation(modules, ry_rx(a, b))


def worst_margins_of_rotation(modules, R, theta=None) -> np.ndarray:
    """Smallest margin of all four constraints of N modules, (N,), each given the rotation
    of its moving leg frame relative to its base leg frame, ``R`` (N, 3, 3)
    (:func:`hretr_bench.geometry.relative_leg_rotations`, either leg-frame model).

    The central U-joint angle is the angle between the two platforms' normals, R's z axis
    and e_z (Eq. 15), whatever the frames' spin about them.

    Args:
        modules: N :class:`~hretr_bench.robot.Module` (one per rotation), or one for all.
        theta: The central U-joint angles [rad], (N,), if known (``Robot.check`` takes them
            from the joint angles); None: from R.
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    single = not isinstance(modules, (list, tuple))

    def field(name):
        if single:
            return np.full(R.shape[0], getattr(modules, name))
        return np.array([getattr(m, name) for m in modules])

    lengths, leg_u, spherical = leg_values_of_rotation(
        field("link_length_m"), field("r_base_m"), field("r_moving_m"), field("gamma0_rad"), R
    )
    if theta is None:
        theta = np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0))
    legs = leg_margins(
        field("leg_min_m"),
        field("leg_max_m"),
        field("leg_u_max_rad"),
        field("spherical_max_rad"),
        lengths,
        leg_u,
        spherical,
    )
    return np.minimum(field("theta_max_rad") - theta, _worst_per_row(legs))


def _worst_per_row(margins: dict) -> np.ndarray:
    """Smallest of every margin in each row (module) of a :func:`leg_margins` dict, (N,)."""
    return np.min([m.reshape(m.shape[0], -1).min(axis=1) for m in margins.values()], axis=0)


SAFE_BEND_STEP_RAD = np.radians(0.25)  # grid of bends for safe_bend_rad
SAFE_BEND_DIRECTIONS = 360  # grid of bend directions
SAFE_BEND_BACKOFF_RAD = np.radians(0.5)  # covers what lies between the grid's directions


def safe_bend_rad(module) -> float:
    """A bend up to which the module's legs fit in every direction [rad].

    Every bend theta <= this value, towards any direction, satisfies the leg-length, leg
    U-joint and spherical-joint limits (the central U-joint limit is not included), so a
    solver can skip those checks for such bends. Found on a grid of bends
    (:data:`SAFE_BEND_STEP_RAD`) and directions: the first bend at which any direction
    fails, less one step and :data:`SAFE_BEND_BACKOFF_RAD`. ``module.theta_max_rad`` when no
    bend up to ``theta_max + backoff`` fails. Cached per geometry.
    """
    return _safe_bend(
        module.link_length_m,
        module.r_base_m,
        module.r_moving_m,
        module.leg_min_m,
        module.leg_max_m,
        module.leg_u_max_rad,
        module.spherical_max_rad,
        module.gamma0_rad,
        module.theta_max_rad,
    )


@lru_cache(maxsize=256)
def _safe_bend(d, r_b, r_m, leg_min, leg_max, u_max, s_max, gamma0, theta_max) -> float:
    step, backoff = SAFE_BEND_STEP_RAD, SAFE_BEND_BACKOFF_RAD
    theta = np.arange(0.0, theta_max + backoff + step, step)
    psi = np.linspace(0.0, 2.0 * np.pi, SAFE_BEND_DIRECTIONS, endpoint=False)
    for start in range(0, theta.size, 16):  # bends in chunks, up to the first that fails
        T, S = np.meshgrid(theta[start : start + 16], psi, indexing="ij")
        lx, ly, lz = np.sin(T) * np.cos(S), np.sin(T) * np.sin(S), np.cos(T)
        phi_y, phi_x = np.arctan2(lx, lz).ravel(), -np.arcsin(np.clip(ly, -1.0, 1.0)).ravel()
        values = leg_values_local(d, r_b, r_m, gamma0, phi_y, phi_x)
        margins = leg_margins(leg_min, leg_max, u_max, s_max, *values)
        fits = (_worst_per_row(margins) >= 0.0).reshape(T.shape)
        failing = np.flatnonzero(~np.all(fits, axis=1))
        if failing.size:
            return float(max(0.0, theta[start + failing[0]] - step - backoff))
    return float(theta_max)
