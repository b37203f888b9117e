"""Batched solving: many targets through the compiled FABRIK kernel at once.

The answers are judged as :func:`hretr_bench.solve` judges one: tip and normal from the
chain FK (vectorised; equal to Pinocchio's to 1e-12, tests/test_batch.py) and every limit
from the vectorised evaluator (equal to ``Robot.check``), with the same statuses.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hretr_bench import geometry as geo
from hretr_bench.constraints import worst_margins_local
from hretr_bench.problem import settings_from_options
from hretr_bench.result import Status
from hretr_bench.validation import as_count, as_positive
from solvers import _fabrik_kernel as kernel
from solvers.fabrik import KERNEL_STATUS, FabrikSettings, kernel_arrays, kernel_flags

_CODES = np.array([KERNEL_STATUS[code].value for code in sorted(KERNEL_STATUS)])


@dataclass(frozen=True)
class BatchResult:
    """Judged answers for N targets, as arrays.

    Attributes:
        q: Joint angles [rad], (N, 2n).
        status: Status values (``converged``, ``infeasible``, ...), (N,).
        iterations: (N,).
        position_error_m: (N,). normal_error_rad: (N,), NaN without normals.
        worst_margin: Smallest constraint margin of each answer, (N,).
        time_s: Wall time of the kernel over all targets [s].
    """

    q: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    position_error_m: np.ndarray
    normal_error_rad: np.ndarray
    worst_margin: np.ndarray
    time_s: float

    @property
    def converged(self) -> np.ndarray:
        return self.status == Status.CONVERGED.value


def chain_fk(robot, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip positions (N, 3) and end normals (N, 3) of N configurations (the point chain)."""
    N = Q.shape[0]
    R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    p = np.zeros((N, 3))
    for k in range(robot.n_modules):
        R = R @ geo.rot_z(robot.twists_rad[k])
        p += robot.link_lengths_m[k] * R[:, :, 2]
        a, b = Q[:, 2 * k], Q[:, 2 * k + 1]
        ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
        U = np.empty((N, 3, 3))
        U[:, 0, 0], U[:, 0, 1], U[:, 0, 2] = ca, sa * sb, sa * cb
        U[:, 1, 0], U[:, 1, 1], U[:, 1, 2] = 0.0, cb, -sb
        U[:, 2, 0], U[:, 2, 1], U[:, 2, 2] = -sa, ca * sb, ca * cb
        R = R @ U
    return p, R[:, :, 2].copy()


def worst_margins(robot, Q: np.ndarray) -> np.ndarray:
    """Smallest margin of every constraint of each of N configurations, (N,)."""
    N, n = Q.shape[0], robot.n_modules
    per_module = worst_margins_local(
        list(robot.modules) * N, Q[:, 0::2].ravel(), Q[:, 1::2].ravel()
    )
    return per_module.reshape(N, n).min(axis=1)


def _as_rows(name: str, value, width: int, count: int | None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != width or (count is not None and arr.shape[0] != count):
        want = f"({'N' if count is None else count}, {width})"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[:5].tolist()
        raise ValueError(f"{name} contains NaN or inf (rows {rows})")
    return np.ascontiguousarray(arr)


def solve_batch(
    robot,
    positions,
    normals=None,
    tol: float = 1e-6,
    max_iter: int = 500,
    q0=None,
    constraints: bool = True,
    normal_tol: float | None = None,
    chain: bool = False,
    **options,
) -> BatchResult:
    """Solve N targets with the compiled FABRIK kernel; judged like :func:`solve`.

    Args:
        robot: The robot.
        positions: Target positions [m], (N, 3).
        normals: Target normals, (N, 3) (normalised here), or None for position only.
        tol: Position tolerance [m]. max_iter: Iteration cap per target.
        q0: Start configuration(s): (2n,) for all, or (N, 2n); straight if None.
        constraints: Enforce the mechanical limits.
        normal_tol: Normal tolerance [rad]; ``tol / d_n`` if None.
        chain: Solve the targets as a path: each after the first starts from the previous
            answer (the first from ``q0``), as the paper's trajectories do.
        **options: :class:`~solvers.fabrik.FabrikSettings` fields (``refine`` is not
            compiled and is refused here).
    """
    settings = settings_from_options(FabrikSettings, "solve_batch", options)
    if settings.refine:
        raise ValueError("solve_batch: refine=True is not compiled; use solve() per target")
    P = _as_rows("positions", positions, 3, None)
    N = P.shape[0]
    has_normal = normals is not None
    if has_normal:
        Nn = _as_rows("normals", normals, 3, N)
        norms = np.linalg.norm(Nn, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError(
                f"normals must be non-zero (rows {np.flatnonzero(norms < 1e-12)[:5].tolist()})"
            )
        Nn = Nn / norms[:, None]
    else:
        Nn = np.zeros((N, 3))
    tol = as_positive("tol", tol)
    max_iter = as_count("max_iter", max_iter)
    normal_tol = as_positive(
        "normal_tol", tol / float(robot.link_lengths_m[-1]) if normal_tol is None else normal_tol
    )
    if q0 is None:
        Q0 = np.zeros((N, robot.nq))
    elif np.ndim(q0) == 1:
        Q0 = np.tile(robot.validate_q(q0), (N, 1))
    else:
        Q0 = _as_rows("q0", q0, robot.nq, N)
    a = kernel_arrays(robot)
    legs_on, legs_forward, rules = kernel_flags(bool(constraints), settings)
    Q = np.empty((N, robot.nq))
    iterations = np.empty(N, dtype=np.int64)
    codes = np.empty(N, dtype=np.int64)
    unreachable = np.empty(N, dtype=np.bool_)
    start = time.perf_counter()
    kernel.fabrik_batch(
        Q0,
        a["twist_R"],
        a["params"],
        P,
        Nn,
        has_normal,
        tol,
        normal_tol,
        max_iter,
        bool(constraints),
        legs_on,
        legs_forward,
        rules,
        settings.delta_theta_rad,
        settings.stall_iterations,
        a["reach"],
        a["p1"],
        bool(chain),
        Q,
        iterations,
        codes,
        unreachable,
    )
    elapsed = time.perf_counter() - start
    # judge, as result.judge does for one answer
    tips, ends = chain_fk(robot, Q)
    pos_err = np.linalg.norm(tips - P, axis=1)
    if has_normal:
        cross = np.linalg.norm(np.cross(ends, Nn), axis=1)
        n_err = np.arctan2(cross, np.sum(ends * Nn, axis=1))
    else:
        n_err = np.full(N, np.nan)
    margins = worst_margins(robot, Q)
    reached = (pos_err <= tol) & (~has_normal | (n_err <= normal_tol))
    own = np.where(unreachable, Status.UNREACHABLE.value, _CODES[codes])
    own = np.where(own == Status.CONVERGED.value, Status.MAX_ITERATIONS.value, own)
    feasible = margins >= -1e-12
    status = np.where(
        reached,
        np.where(constraints & ~feasible, Status.INFEASIBLE.value, Status.CONVERGED.value),
        own,
    )
    return BatchResult(Q, status, iterations, pos_err, n_err, margins, elapsed)
