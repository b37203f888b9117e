"""The constraint evaluator's report: every limit of a robot with its margin, and the
mechanism's safe bends.

A margin is ``limit - value`` (positive when the limit holds); for leg lengths it is the
distance to the nearer end of the stroke (Eq. 14). Angle margins are in radians and
length margins in metres; ``worst_margin`` is the smallest of all of them in those units.
The limits themselves, each an object, are :mod:`hretr_bench.limits`; :func:`evaluate`
reports any list of them (``Robot.check``: the robot's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from hretr_bench.geometry import ry_rx
from hretr_bench.limits import (
    FEASIBLE_TOL,
    MECHANISM,
    State,
    margins_of,
    module_worst_margins,
    tolerance_of,
)

LEG_LIMITS = MECHANISM[1:]  # the leg stroke, U joint and spherical joint: the leg rules


@dataclass(frozen=True)
class Violation:
    """One broken limit: which, where, and by how much.

    ``value`` and ``limit`` are in ``unit`` (m or rad), ``margin`` the limit's margin (< 0);
    ``detail`` says where for a limit placed by neither module nor leg (a collision's pair).
    """

    kind: str
    module: int | None  # 1-based, as the paper numbers modules
    leg: int | None  # 1-based; None for the central U joint
    value: float
    limit: float
    margin: float
    unit: str = "rad"
    detail: str | None = None

    def __str__(self) -> str:
        unit, scale = ("m", 1.0) if self.unit == "m" else ("deg", 180.0 / np.pi)
        if self.detail is not None:
            where = self.detail
        else:
            where = ("" if self.module is None else f"module {self.module}") + (
                "" if self.leg is None else f" leg {self.leg}"
            )
        return (
            f"{where.strip() or 'the robot'}: {self.kind} {self.value * scale:.6g} {unit} "
            f"breaks limit {self.limit * scale:.6g} {unit} by {-self.margin * scale:.3g} {unit}"
        )

    def as_dict(self) -> dict:
        out = {
            "kind": self.kind,
            "module": self.module,
            "leg": self.leg,
            "value": self.value,
            "limit": self.limit,
            "margin": self.margin,
        }
        if self.detail is not None:
            out["detail"] = self.detail
        return out


@dataclass(frozen=True)
class ConstraintReport:
    """Values, bounds and margins of every limit of one configuration, by kind.

    Attributes:
        values: Per kind, what the limit measures (:meth:`hretr_bench.limits.Limit.values`).
        bounds: Per kind, the bound each value is held to (the nearer end of a stroke).
        margins: Per kind, the margins (>= 0 where held), in the shape of the values.
        units: Per kind, ``"m"`` or ``"rad"``.
        violations: Every broken limit, base to tip (then those placed by no module).
        robot: The robot the report is of.
        limits: The limits it reports, in order.

    The mechanism's own values also read as before: ``theta_rad`` (n,), ``leg_length_m``
    (n, 3), ``leg_u_rad`` (n, 3, 2), ``spherical_rad`` (n, 3), with the modules' limits
    ``theta_max_rad``, ``leg_min_m``, ``leg_max_m``, ``leg_u_max_rad``,
    ``spherical_max_rad`` (n,).
    """

    values: dict
    bounds: dict = field(repr=False)
    margins: dict = field(repr=False)
    units: dict = field(repr=False)
    violations: tuple[Violation, ...]
    robot: object = field(default=None, repr=False, compare=False)
    limits: tuple = field(default=(), repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """True when every limit holds (within the tolerance the report was made with)."""
        return not self.violations

    @property
    def min_margins(self) -> dict:
        """Smallest margin of each kind (rad or m)."""
        return {kind: float(np.min(m)) if m.size else np.inf for kind, m in self.margins.items()}

    @property
    def worst_margin(self) -> float:
        """Smallest margin of all constraints (rad for angles, m for lengths)."""
        return min(self.min_margins.values())

    @property
    def closest(self) -> tuple[str, float] | None:
        """The closest pair of a scene's clearance (the limit ``collision``): where, in
        words (``"link 3 and obstacle 'ball'"``), and its signed distance [m]; None without
        a scene."""
        for limit in self.limits:
            if limit.kind == "collision":
                values = self.values[limit.kind]
                index = np.unravel_index(int(np.argmin(values)), values.shape)
                return limit.detail(tuple(int(i) for i in index)), float(values[index])
        return None

    def summary(self) -> str:
        if self.ok:
            return f"all constraints hold (worst margin {self.worst_margin:.4g})"
        return "\n".join(str(v) for v in self.violations)

    # the mechanism's values and limits, by the names they had before the limits were objects
    theta_rad = property(lambda self: self.values["central_u"])
    leg_length_m = property(lambda self: self.values["leg_length"])
    leg_u_rad = property(lambda self: self.values["leg_u"])
    spherical_rad = property(lambda self: self.values["spherical"])
    theta_max_rad = property(lambda self: self._field("theta_max_rad"))
    leg_min_m = property(lambda self: self._field("leg_min_m"))
    leg_max_m = property(lambda self: self._field("leg_max_m"))
    leg_u_max_rad = property(lambda self: self._field("leg_u_max_rad"))
    spherical_max_rad = property(lambda self: self._field("spherical_max_rad"))

    def _field(self, name: str) -> np.ndarray:
        return np.array([getattr(m, name) for m in self.robot.modules])


def evaluate(
    state: State,
    limits,
    angle_tol_rad: float = FEASIBLE_TOL,
    length_tol_m: float = FEASIBLE_TOL,
) -> ConstraintReport:
    """The report of ``state``'s one configuration under ``limits`` (:meth:`Robot.check`):
    each limit's values, bounds and margins, and a :class:`Violation` for each place
    (module, leg) where one breaks by more than its tolerance (the limit's own, else its
    unit's), the worst of the place's margins, ordered base to tip, then leg, then by the
    limits' order."""
    values, bounds, margins, units, broken = {}, {}, {}, {}, []
    for order, limit in enumerate(limits):
        m = margins_of(limit, state)[0]
        v = np.asarray(limit.values(state), dtype=float)[0]
        values[limit.kind], margins[limit.kind], units[limit.kind] = v, m, limit.unit
        bounds[limit.kind] = np.asarray(limit.bounds(state), dtype=float)[0]
        tol = tolerance_of(limit, angle_tol_rad if limit.unit == "rad" else length_tol_m)
        if not m.size or m.min() >= -tol:
            continue
        shown = np.asarray(limit.report_values(state), dtype=float)[0]
        worst: dict = {}  # place -> the index of its smallest margin
        for index in zip(*np.nonzero(m < -tol), strict=True):
            place = limit.place(tuple(int(i) for i in index))
            if place not in worst or m[index] < m[worst[place]]:
                worst[place] = index
        for (module, leg), index in worst.items():
            value, bound = float(shown[index]), float(bounds[limit.kind][index])
            detail = limit.detail(tuple(int(i) for i in index))
            violation = Violation(
                limit.kind, module, leg, value, bound, float(m[index]), limit.unit, detail
            )
            key = (math.inf if module is None else module, -1 if leg is None else leg, order)
            broken.append((key, violation))
    broken.sort(key=lambda item: item[0])
    return ConstraintReport(
        values=values,
        bounds=bounds,
        margins=margins,
        units=units,
        violations=tuple(v for _, v in broken),
        robot=state.robot,
        limits=tuple(limits),
    )


SAFE_BEND_STEP_RAD = np.radians(0.25)  # grid of bends for safe_bend_rad
SAFE_BEND_DIRECTIONS = 360  # grid of bend directions
SAFE_BEND_BACKOFF_RAD = np.radians(0.5)  # covers what lies between the grid's directions


def worst_margins_local(module, phi_y, phi_x) -> np.ndarray:
    """Smallest margin of the mechanism's four limits of one module at N pairs of its own
    angles, (N,): under the ``"chain"`` leg frames a module's legs are fixed in its base
    frame by the U joint's rotation Ry(phi_y) Rx(phi_x), so its limits depend on those two
    angles alone (:func:`hretr_bench.limits.module_worst_margins`)."""
    a = np.atleast_1d(np.asarray(phi_y, dtype=float))
    b = np.atleast_1d(np.asarray(phi_x, dtype=float))
    return module_worst_margins(module, ry_rx(a, b))


def safe_bend_rad(module) -> float:
    """A bend up to which the module's legs fit in every direction [rad].

    Every bend theta <= this value, towards any direction, satisfies the leg-length, leg
    U-joint and spherical-joint limits (the central U-joint limit is not included), so a
    solver can skip those checks for such bends. Found on a grid of bends
    (:data:`SAFE_BEND_STEP_RAD`) and directions: the first bend at which any direction
    fails, less one step and :data:`SAFE_BEND_BACKOFF_RAD`. ``module.theta_max_rad`` when no
    bend up to ``theta_max + backoff`` fails. Cached per module.
    """
    return _safe_bend(module)


@lru_cache(maxsize=256)
def _safe_bend(module) -> float:
    step, backoff = SAFE_BEND_STEP_RAD, SAFE_BEND_BACKOFF_RAD
    theta_max = module.theta_max_rad
    theta = np.arange(0.0, theta_max + backoff + step, step)
    psi = np.linspace(0.0, 2.0 * np.pi, SAFE_BEND_DIRECTIONS, endpoint=False)
    for start in range(0, theta.size, 16):  # bends in chunks, up to the first that fails
        T, S = np.meshgrid(theta[start : start + 16], psi, indexing="ij")
        lx, ly, lz = np.sin(T) * np.cos(S), np.sin(T) * np.sin(S), np.cos(T)
        phi_y, phi_x = np.arctan2(lx, lz).ravel(), -np.arcsin(np.clip(ly, -1.0, 1.0)).ravel()
        worst = module_worst_margins(module, ry_rx(phi_y, phi_x), limits=LEG_LIMITS)
        fits = (worst >= 0.0).reshape(T.shape)
        failing = np.flatnonzero(~np.all(fits, axis=1))
        if failing.size:
            return float(max(0.0, theta[start + failing[0]] - step - backoff))
    return float(theta_max)
