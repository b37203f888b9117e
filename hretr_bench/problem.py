"""Validated inverse-displacement problems: the one input every solver takes.

:class:`Problem` is one target; :class:`BatchProblem` is N targets (or a path) with the same
settings. Both are made through the same checks (:func:`_settings`), so that ``solve`` and
``solve_batch`` accept and refuse exactly the same values; the defaults live here once.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields

import numpy as np

from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.validation import (
    MAX_ITER_CAP,
    InputError,
    as_count,
    as_flag,
    as_positive,
    as_rows,
    unit_rows,
)

DEFAULT_TOL_M = 1e-6  # position tolerance epsilon [m]
DEFAULT_MAX_ITER = 500  # iteration cap


def available_cores() -> int:
    """The cores this process may run on (its affinity mask where the OS has one): the
    default thread count of a batch."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def default_normal_tol(robot: Robot, tol_m: float) -> float:
    """The normal tolerance a problem gets when none is given [rad]: ``tol / d_n``, the
    normal error that moves a point one last-link length away by ``tol``."""
    return tol_m / float(robot.link_lengths_m[-1])


def _settings(robot, tol, max_iter, constraints, normal_tol) -> tuple[float, int, bool, float]:
    """The settings every problem shares, validated: (tol_m, max_iter, constraints, normal_tol).

    ``normal_tol`` defaults to :func:`default_normal_tol`.
    """
    if not isinstance(robot, Robot):
        raise InputError(f"robot must be a hretr_bench.Robot, got {type(robot).__name__}")
    tol = as_positive("tol", tol)
    max_iter = as_count("max_iter", max_iter, MAX_ITER_CAP)
    constraints = as_flag("constraints", constraints)
    if normal_tol is None:
        normal_tol = default_normal_tol(robot, tol)
    return tol, max_iter, constraints, as_positive("normal_tol", normal_tol)


def _as_target(target) -> Target:
    if isinstance(target, Target):
        return target
    if isinstance(target, (tuple, list)) and len(target) == 2 and np.ndim(target[0]) == 1:
        return Target(*target)
    return Target(target)


@dataclass(frozen=True)
class Problem:
    """Everything a solver needs for one solve.

    Attributes:
        robot: The shared :class:`~hretr_bench.robot.Robot`.
        target: Position and optional normal.
        tol_m: Position tolerance epsilon [m]: stop when ||P_n - P_t|| <= tol_m.
        normal_tol_rad: Normal tolerance [rad] for solvers that do not match it exactly.
        max_iter: Iteration cap.
        q0: Start configuration [rad], (2n,), read-only.
        constraints: Whether the mechanical limits are enforced.
    """

    robot: object
    target: Target
    tol_m: float
    normal_tol_rad: float
    max_iter: int
    q0: np.ndarray
    constraints: bool

    @classmethod
    def make(
        cls,
        robot,
        target,
        tol: float = DEFAULT_TOL_M,
        max_iter: int = DEFAULT_MAX_ITER,
        q0=None,
        constraints: bool = True,
        normal_tol: float | None = None,
    ) -> Problem:
        """Validate the inputs of :func:`hretr_bench.solve` into a problem.

        ``target`` is a :class:`Target`, a position (3,) or a ``(position, normal)`` pair.
        """
        target = _as_target(target)
        tol, max_iter, constraints, normal_tol = _settings(
            robot, tol, max_iter, constraints, normal_tol
        )
        q0 = robot.q_home() if q0 is None else robot.validate_q(q0).copy()
        q0.setflags(write=False)
        return cls(robot, target, tol, normal_tol, max_iter, q0, constraints)

    @property
    def unreachable(self) -> bool:
        """Whether the target lies beyond the reach (Eq. 6-7, :meth:`Robot.beyond_reach`)."""
        return bool(self.robot.beyond_reach(self.target.position))


@dataclass(frozen=True)
class BatchProblem:
    """N targets with shared settings: many independent solves, or one path.

    Attributes:
        robot: The shared robot.
        positions: Target positions [m], (N, 3).
        normals: Unit target normals, (N, 3), or None for position-only targets.
        tol_m, normal_tol_rad, max_iter, constraints: As in :class:`Problem`.
        q0: Start configurations [rad], (N, 2n); with ``chain`` only the first row is used.
        chain: Solve the targets as a path: each after the first starts from the previous
            answer, as the paper's trajectories do.
    """

    robot: object
    positions: np.ndarray
    normals: np.ndarray | None
    tol_m: float
    normal_tol_rad: float
    max_iter: int
    q0: np.ndarray
    constraints: bool
    chain: bool

    @classmethod
    def make(
        cls,
        robot,
        positions,
        normals=None,
        tol: float = DEFAULT_TOL_M,
        max_iter: int = DEFAULT_MAX_ITER,
        q0=None,
        constraints: bool = True,
        normal_tol: float | None = None,
        chain: bool = False,
    ) -> BatchProblem:
        """Validate the inputs of :func:`hretr_bench.solve_batch` (the checks of
        :meth:`Problem.make`, row by row); ``q0`` is (2n,) for every target or (N, 2n)."""
        P = as_rows("positions", positions, 3)
        N = P.shape[0]
        Nn = None if normals is None else unit_rows("normals", as_rows("normals", normals, 3, N))
        tol, max_iter, constraints, normal_tol = _settings(
            robot, tol, max_iter, constraints, normal_tol
        )
        chain = as_flag("chain", chain)
        if q0 is None:
            Q0 = np.zeros((N, robot.nq))
        elif np.ndim(q0) == 1:
            Q0 = np.tile(robot.validate_q(q0), (N, 1))
        else:
            Q0 = as_rows("q0", q0, robot.nq, N)
        # read-only views: the caller's own arrays stay as they were
        P, Q0 = P.view(), Q0.view()
        for arr in (P, Nn, Q0):
            if arr is not None:
                arr.setflags(write=False)
        return cls(robot, P, Nn, tol, normal_tol, max_iter, Q0, constraints, chain)

    def __len__(self) -> int:
        return self.positions.shape[0]

    def target(self, i: int) -> Target:
        """Target ``i`` as a :class:`Target`."""
        return Target._of_unit(self.positions[i], None if self.normals is None else self.normals[i])

    def problem(self, i: int, q0=None) -> Problem:
        """Target ``i`` as a one-target :class:`Problem` (start ``q0``, or its row of ``q0``)."""
        q = self.q0[i] if q0 is None else np.asarray(q0, dtype=float).copy()
        q.setflags(write=False)
        return Problem(
            self.robot,
            self.target(i),
            self.tol_m,
            self.normal_tol_rad,
            self.max_iter,
            q,
            self.constraints,
        )

    @property
    def unreachable(self) -> np.ndarray:
        """Per target, whether it lies beyond the reach, (N,) bool."""
        return self.robot.beyond_reach(self.positions)


def settings_from_options(cls, solver: str, options: dict):
    """Build a solver's frozen settings dataclass ``cls`` from keyword options.

    Unknown names raise ``ValueError`` listing the known ones; the dataclass validates values.
    """
    try:  # settings are frozen: the same options give the same, validated once
        key = (cls, frozenset((k, type(v), v) for k, v in options.items()))  # True is not 1
        return _SETTINGS[key]
    except TypeError:  # an unhashable value (a list): validated each time
        key = None
    except KeyError:
        pass
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise InputError(f"{solver}: unknown option(s) {unknown}; known: {sorted(known)}")
    settings = cls(**options)
    if key is not None and len(_SETTINGS) < 256:
        _SETTINGS[key] = settings
    return settings


_SETTINGS: dict = {}  # (settings class, options) -> validated settings
