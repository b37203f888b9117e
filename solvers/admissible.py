"""Compiled limit tests shared by the compiled solvers (numba).

A module's limits -- the central U-joint cone (Eq. 15), leg strokes (Eq. 14), leg U joints
(Eq. 20-23) and spherical joints (Eq. 24-25) -- depend on its own two angles only under the
``"chain"`` leg frames, and on its base normal too under ``"paper"``. These
functions decide whether they hold, for the FABRIK kernel's Delta-theta rule and the DLS
projection, on the legs of :mod:`hretr_bench.core`; answers are still judged by
:meth:`hretr_bench.robot.Robot.check`. The
module's numbers travel as one row of the robot's parameter array (``Robot.params``, columns
in :mod:`hretr_bench.parameters`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import direction_frame, leg_vector, next_base, paper_relative, ry_rx
from hretr_bench.parameters import (
    COS_GAMMA0,
    COS_S_MAX,
    COS_TAU,
    COS_THETA_MAX,
    COS_U_MAX,
    LEG_MAX,
    LEG_MIN,
    PAPER_FRAMES,
    SIN_GAMMA0,
    SIN_TAU,
    SIN_U_MAX,
)

_ALL_RULES = np.array([True, True, True])  # leg_length, leg_u, spherical


@njit(cache=True, inline="always")
def _legs_fit_rotation(k, M, params, rules):
    """Whether module k's enforced leg rules hold, its moving leg frame being the rotation
    M (a 9-tuple, :mod:`hretr_bench.core`) in its base leg frame
    (constraints.module_leg_margins >= 0).

    The legs of :func:`hretr_bench.core.leg_vector`, their limits compared as sines and
    cosines, unnormalised: |asin(y/|w|)| <= u_max is |y| <= sin(u_max) |w| (u_max <= pi/2),
    |atan2(x, z)| <= u_max is z sin(u_max) >= |x| cos(u_max), and acos(c/|w|) <= s_max is
    c >= cos(s_max) |w|.
    """
    p = params[k]
    sg, cg = p[SIN_GAMMA0], p[COS_GAMMA0]
    su, cu = p[SIN_U_MAX], p[COS_U_MAX]
    for i in range(3):
        cb, sb, a0, a1, a2, w0, w1, w2, length = leg_vector(p, M, i)
        if rules[0] and (length < p[LEG_MIN] or length > p[LEG_MAX]):
            return False
        if rules[1]:
            # the leg in its U-joint frame Rz(beta + pi): x towards the centre, z normal
            ux = -(cb * w0 + sb * w1)
            uy = sb * w0 - cb * w1
            if abs(uy) > su * length or w2 * su < abs(ux) * cu:
                return False
        if rules[2]:
            # the socket axis M s_local, s_local = (-sg cb, -sg sb, cg)
            dot = cg * (M[2] * w0 + M[5] * w1 + M[8] * w2) - sg * (a0 * w0 + a1 * w1 + a2 * w2)
            if dot < p[COS_S_MAX] * length:
                return False
    return True


@njit(cache=True, inline="always")
def legs_fit(k, lx, ly, lz, params, rules):
    """Whether module k's enforced leg rules hold under the ``"chain"`` leg frames.

    ``l`` is the unit direction of the module's next link in its own base frame: a module's
    legs are fixed in that frame, by the U joint's rotation M = Ry(phi_y) Rx(phi_x) with
    M e_z = l, built from l by square roots (:func:`hretr_bench.core.direction_frame`).
    """
    return _legs_fit_rotation(k, direction_frame(lx, ly, lz), params, rules)


@njit(cache=True, inline="always")
def legs_fit_paper(k, b0, b1, b2, m0, m1, m2, params, rules):
    """Whether module k's enforced leg rules hold under the ``"paper"`` leg frames.

    ``b`` and ``m`` are the unit normals of its base and moving platforms in the world
    (:func:`hretr_bench.core.paper_relative`).
    """
    M = paper_relative(b0, b1, b2, m0, m1, m2, params[k, COS_TAU], params[k, SIN_TAU])
    return _legs_fit_rotation(k, M, params, rules)


@njit(cache=True)
def module_admissible(k, phi_y, phi_x, params, base):
    """Whether module k at angles (phi_y, phi_x) holds every limit, the cone included.

    ``base`` is the module's base frame in the chain (3, 3); only the ``"paper"`` leg
    frames read it (its z axis, the base normal).
    """
    U = ry_rx(phi_y, phi_x)
    lx, ly, lz = U[2], U[5], U[8]  # the next link Ry Rx e_z; cos(theta) = lz
    if lz < params[k, COS_THETA_MAX]:
        return False
    if params[k, PAPER_FRAMES] == 0.0:
        return legs_fit(k, lx, ly, lz, params, _ALL_RULES)
    m0 = base[0, 0] * lx + base[0, 1] * ly + base[0, 2] * lz
    m1 = base[1, 0] * lx + base[1, 1] * ly + base[1, 2] * lz
    m2 = base[2, 0] * lx + base[2, 1] * ly + base[2, 2] * lz
    return legs_fit_paper(k, base[0, 2], base[1, 2], base[2, 2], m0, m1, m2, params, _ALL_RULES)


@njit(cache=True)
def project_modules(q_new, q_old, arrays, rounds, out):
    """Move each module that breaks a limit back along its step to an admissible point.

    For module k the segment from its admissible anchor (``q_old``'s angles, or the
    straight module when those break a limit) to ``q_new``'s is sampled at 33 points; the
    last admissible sample before the first inadmissible one brackets the limit, and each of
    ``rounds`` refinements narrows the bracket by 32. Writes the result to ``out``. Modules
    are taken from the base, so that under the ``"paper"`` leg frames each is judged on the
    base normal the modules below it have settled (the straight module is admissible under
    both models: its leg frames coincide). ``arrays``: ``Robot.arrays``.
    """
    twist_R, params = arrays.twist_R, arrays.params
    n = params.shape[0]
    base, moving, nxt = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            base[i, j] = twist_R[0, i, j]
    for k in range(n):
        ny, nx = q_new[2 * k], q_new[2 * k + 1]
        out[2 * k], out[2 * k + 1] = ny, nx
        if not module_admissible(k, ny, nx, params, base):
            ay, ax = q_old[2 * k], q_old[2 * k + 1]
            if not module_admissible(k, ay, ax, params, base):
                ay, ax = 0.0, 0.0  # the straight module is admissible by construction
            lo, hi = 0.0, 1.0  # lo admissible, hi not
            for _ in range(rounds):
                width = hi - lo
                first_bad = 32
                for i in range(33):
                    t = lo + width * (i / 32.0)
                    if not module_admissible(
                        k, ay + t * (ny - ay), ax + t * (nx - ax), params, base
                    ):
                        first_bad = i
                        break
                lo, hi = (
                    lo + width * (max(first_bad - 1, 0) / 32.0),
                    lo + width * (first_bad / 32.0),
                )
            out[2 * k], out[2 * k + 1] = ay + lo * (ny - ay), ax + lo * (nx - ax)
        if k + 1 < n:
            next_base(base, out[2 * k], out[2 * k + 1], twist_R, k + 1, moving, nxt)
            base[:, :] = nxt
