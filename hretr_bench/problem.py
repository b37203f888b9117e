"""A validated inverse-displacement problem, the one input every solver takes."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from hretr_bench.target import Target
from hretr_bench.validation import as_count, as_positive


@dataclass(frozen=True)
class Problem:
    """Everything a solver needs for one solve.

    Attributes:
        robot: The shared :class:`~hretr_bench.robot.Robot`.
        target: Position and optional normal.
        tol_m: Position tolerance epsilon [m]: stop when ||P_n - P_t|| <= tol_m.
        normal_tol_rad: Normal tolerance [rad] for solvers that do not match it exactly.
        max_iter: Iteration cap.
        q0: Start configuration [rad], (2n,).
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
        tol: float = 1e-6,
        max_iter: int = 500,
        q0=None,
        constraints: bool = True,
        normal_tol: float | None = None,
    ) -> Problem:
        """Validate the inputs of :func:`hretr_bench.solve` into a problem.

        ``normal_tol`` defaults to ``tol / d_n``: the normal error that would move a point one
        last-link length away by ``tol``.
        """
        if not isinstance(target, Target):
            if isinstance(target, (tuple, list)) and len(target) == 2 and np.ndim(target[0]) == 1:
                target = Target(*target)
            else:
                target = Target(target)
        tol = as_positive("tol", tol)
        max_iter = as_count("max_iter", max_iter)
        if normal_tol is None:
            normal_tol = tol / float(robot.link_lengths_m[-1])
        normal_tol = as_positive("normal_tol", normal_tol)
        q0 = robot.q_home() if q0 is None else robot.validate_q(q0).copy()
        q0.setflags(write=False)
        if not isinstance(constraints, (bool, np.bool_)):
            raise ValueError(f"constraints must be True or False, got {constraints!r}")
        return cls(robot, target, tol, normal_tol, max_iter, q0, bool(constraints))


def settings_from_options(cls, solver: str, options: dict):
    """Build a solver's frozen settings dataclass ``cls`` from keyword options.

    Unknown names raise ``ValueError`` listing the known ones; the dataclass validates values.
    """
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(f"{solver}: unknown option(s) {unknown}; known: {sorted(known)}")
    return cls(**options)
