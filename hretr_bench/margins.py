"""The judge's compiled margins (numba): its hot path, on the geometry of
:mod:`hretr_bench.core`.

:func:`worst_margin` is ``Robot.check(q).worst_margin`` in one compiled call: the same
formulas (Eq. 5, 14, 15, 20-25, :func:`hretr_bench.geometry.leg_values_of_rotation` and
:func:`hretr_bench.constraints.leg_margins`) on the robot's flat arrays (``Robot.params``,
``Robot.twist_rotations``), under either leg-frame model, by the core's walk along the chain
(:func:`hretr_bench.core.walk`). ``tests/test_margins.py`` holds it equal to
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
from hretr_bench.core import chain_work, module_worst, ry_rx, walk
from hretr_bench.limits import State, worst_margins


@njit(cache=True)
def worst_margin(q, twist_R, params):
    """``Robot.check(q).worst_margin``: the smallest margin of every limit [rad or m]."""
    tip, normal = np.empty(3), np.empty(3)
    return tip_normal_margin(q, twist_R, params, tip, normal)


def evaluator(robot):
    """``q -> the smallest margin of every limit robot holds`` [m or rad]: the mechanism's
    by :func:`worst_margin`, any limit added to the robot by its own NumPy margins
    (:func:`hretr_bench.limits.worst_margins`). Made once per robot."""

    def build():
        twist_R, params = robot.twist_rotations, robot.params
        added = robot.added_limits
        if not added:
            return lambda q: float(worst_margin(q, twist_R, params))

        def worst(q):
            mechanism = float(worst_margin(q, twist_R, params))
            return min(mechanism, float(worst_margins(State(robot, q), added)[0]))

        return worst

    return robot.memo(("margins", "evaluator"), build)


@njit(cache=True, nogil=True)
def judge_many(Q, twist_R, params, tips, normals, worst):
    """For each row of Q (N, 2n): its tip, end normal (the point chain of
    ``Robot.forward_many``) and worst margin, into ``tips``, ``normals`` (N, 3) and ``worst``
    (N,). Releases the GIL: the judge runs chunks of rows on threads
    (:func:`hretr_bench.threads.run_chunks`), each row computed exactly as alone."""
    none, work = np.empty(0), chain_work(1)
    for i in range(Q.shape[0]):
        worst[i] = walk(Q[i], twist_R, params, tips[i], normals[i], none, -1, work, False)


@njit(cache=True)
def tip_normal_margin(q, twist_R, params, tip, normal):
    """The worst margin of q (:func:`worst_margin`); its tip P_n and end normal, by the
    point chain P_k = P_{k-1} + d_k B_k e_z, are written to ``tip`` and ``normal``."""
    return walk(q, twist_R, params, tip, normal, np.empty(0), -1, chain_work(1), False)


@njit(cache=True)
def normalised_margins(q, twist_R, params, tip, normal, out):
    """Every limit's normalised margin of q into ``out`` (13 n,), in the order of
    :func:`hretr_bench.redundancy.normalised_margins` (the NumPy reference it is tested
    against); returns their smallest. The tip and end normal as :func:`tip_normal_margin`."""
    return walk(q, twist_R, params, tip, normal, out, -1, chain_work(1), False)


@njit(cache=True)
def normalised_margins_from(q, twist_R, params, out, first, work, store):
    """:func:`normalised_margins` of a q that differs from the last one evaluated with
    ``store`` only in module ``first``'s joints (0-based). ``work`` is
    :func:`chain_work` (n) whose first n frames hold the frame below each module of that
    evaluation, from which the chain restarts; only the modules that move are evaluated
    again (under the ``"chain"`` leg frames module ``first`` alone, under the ``"paper"``
    ones every module from it up: their platforms' normals move). ``out`` must hold that
    evaluation's margins. With ``store`` the evaluation is of the whole q (``first`` is
    ignored), whose frames are written to ``work``. Returns the smallest margin; the tip is
    computed only with ``store``."""
    tip, normal = work[-1, 0], work[-1, 1]  # rows of the scratch, not needed after
    return walk(q, twist_R, params, tip, normal, out, first, work, store)


@njit(cache=True, nogil=True)
def worst_normalised_many(Q, twist_R, params, worst):
    """The smallest normalised margin of each row of Q (N, 2n) into ``worst`` (N,)."""
    tip, normal = np.empty(3), np.empty(3)
    out = np.empty(13 * params.shape[0])
    work = chain_work(1)
    for i in range(Q.shape[0]):
        worst[i] = walk(Q[i], twist_R, params, tip, normal, out, -1, work, False)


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
