"""The judge's compiled margins (numba): its hot path, on the geometry of
:mod:`hretr_bench.core`.

:func:`worst_margin` is ``Robot.check(q).worst_margin`` in one compiled call: the same
formulas (Eq. 5, 14, 15, 20-25, :func:`hretr_bench.geometry.leg_values_of_rotation` and
the mechanism's limits of :mod:`hretr_bench.limits`) on the robot's flat arrays
(``Robot.arrays``), under either leg-frame model, by the core's walk along the chain
(:func:`hretr_bench.core.chain_worst`). ``tests/test_margins.py`` holds it equal to
``Robot.check`` to round-off. The full :class:`~hretr_bench.constraints.ConstraintReport`,
with every value and violation, stays ``Robot.check``'s: a judged ``Result`` builds it only
when it is asked for.

Imported on first use by the judge, so that importing the model does not load numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import (
    chain_normalised,
    chain_normalised_from,
    chain_work,
    chain_worst,
    module_worst,
    ry_rx,
)
from hretr_bench.limits import State, worst_margins
from hretr_bench.parameters import MARGINS_PER_MODULE


@njit(cache=True)
def worst_margin(q, arrays):
    """``Robot.check(q).worst_margin`` of the mechanism's limits [rad or m] (``arrays``:
    ``Robot.arrays``)."""
    return chain_worst(q, arrays, np.empty(3), np.empty(3), chain_work(0))


def evaluator(robot):
    """``q -> the smallest margin of every limit robot holds`` [m or rad]: the mechanism's
    by :func:`worst_margin`, any limit added to the robot by its own NumPy margins
    (:func:`hretr_bench.limits.worst_margins`). Made once per robot."""

    def build():
        arrays, added = robot.arrays, robot.added_limits
        if not added:
            return lambda q: float(worst_margin(q, arrays))

        def worst(q):
            mechanism = float(worst_margin(q, arrays))
            return min(mechanism, float(worst_margins(State(robot, q), added)[0]))

        return worst

    return robot.memo(("margins", "evaluator"), build)


@njit(cache=True, nogil=True)
def judge_many(Q, arrays, targets, normals, has_normal, tips, ends, worst, errors, angles):
    """For each row of Q (N, 2n), judged against its target (``targets`` (N, 3), and
    ``normals`` (N, 3) where ``has_normal``): its tip and end normal (the point chain of
    ``Robot.forward_many``) into ``tips`` and ``ends`` (N, 3), the mechanism's worst margin
    into ``worst``, the tip's distance to its target into ``errors`` (hypot(hypot(e_x,
    e_y), e_z): no overflow for far targets) and the angle to its normal into ``angles``
    (atan2 of |n x n_t| and n . n_t, as :func:`hretr_bench.geometry.angle_between`; NaN
    without normals), each (N,). Releases the GIL: the judge runs chunks of rows on threads
    (:func:`hretr_bench.threads.run_chunks`), each row computed exactly as alone."""
    work = chain_work(0)
    for i in range(Q.shape[0]):
        worst[i] = chain_worst(Q[i], arrays, tips[i], ends[i], work)
        e0, e1, e2 = (
            tips[i, 0] - targets[i, 0],
            tips[i, 1] - targets[i, 1],
            tips[i, 2] - targets[i, 2],
        )
        errors[i] = math.hypot(math.hypot(e0, e1), e2)
        if has_normal:
            a, b = ends[i], normals[i]
            c0, c1, c2 = (
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            )
            dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
            angles[i] = math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), dot)
        else:
            angles[i] = math.nan


@njit(cache=True)
def normalised_margins(q, arrays, tip, normal, out):
    """Every limit's normalised margin of q into ``out`` (``MARGINS_PER_MODULE`` n,), in the
    order of :func:`hretr_bench.redundancy.normalised_margins` (the NumPy reference it is
    tested against); returns their smallest. The tip and end normal are written to ``tip``
    and ``normal``."""
    return chain_normalised(q, arrays, tip, normal, out, chain_work(0), False)


@njit(cache=True)
def normalised_margins_from(q, arrays, out, first, work, store):
    """:func:`normalised_margins` of a q that differs from the last one evaluated with
    ``store`` only in module ``first``'s joints (0-based), restarting the chain from the
    frame below it (:func:`hretr_bench.core.chain_normalised_from`); with ``store`` the
    whole q, its frames kept in ``work`` (:func:`hretr_bench.core.chain_work` (n)).
    Returns the smallest margin."""
    if store:
        return chain_normalised(q, arrays, work.tip, work.normal, out, work, True)
    return chain_normalised_from(q, arrays, out, first, work)


@njit(cache=True, nogil=True)
def worst_normalised_many(Q, arrays, worst):
    """The smallest normalised margin of each row of Q (N, 2n) into ``worst`` (N,)."""
    tip, normal = np.empty(3), np.empty(3)
    out = np.empty(MARGINS_PER_MODULE * arrays.params.shape[0])
    work = chain_work(0)
    for i in range(Q.shape[0]):
        worst[i] = chain_normalised(Q[i], arrays, tip, normal, out, work, False)


@njit(cache=True)
def _first_failing_bend(p, thetas, n_directions):
    """Index of the first bend of ``thetas`` at which any of ``n_directions`` bend
    directions breaks a leg limit (:func:`hretr_bench.core.module_worst`); -1 if none."""
    for t in range(thetas.shape[0]):
        st, ct = math.sin(thetas[t]), math.cos(thetas[t])
        for j in range(n_directions):
            psi = 2.0 * math.pi * j / n_directions
            lx, ly, lz = st * math.cos(psi), st * math.sin(psi), ct
            # the U joint's Ry(phi_y) Rx(phi_x) with Ry Rx e_z = l, as the NumPy scan
            M = ry_rx(math.atan2(lx, lz), -math.asin(min(1.0, max(-1.0, ly))))
            if module_worst(p, M) < 0.0:
                return t
    return -1


def safe_bend(module) -> float:
    """:func:`hretr_bench.constraints.safe_bend_rad`, compiled: the same grid of bends and
    directions, scanned up to the first bend at which a direction fails."""
    from hretr_bench import constraints  # noqa: PLC0415 - the grid's constants
    from hretr_bench.parameters import module_row  # noqa: PLC0415

    step, backoff = constraints.SAFE_BEND_STEP_RAD, constraints.SAFE_BEND_BACKOFF_RAD
    theta = np.arange(0.0, module.theta_max_rad + backoff + step, step)
    first = _first_failing_bend(
        np.array(module_row(module, 0.0)), theta, constraints.SAFE_BEND_DIRECTIONS
    )
    if first < 0:
        return float(module.theta_max_rad)
    return float(max(0.0, theta[first] - step - backoff))
