"""Compiled limit tests shared by the compiled solvers (numba).

A module's limits -- the central U-joint cone (Eq. 15), leg strokes (Eq. 14), leg U joints
(Eq. 20-23) and spherical joints (Eq. 24-25) -- depend on its own two angles only. These
functions decide whether they hold, for the FABRIK kernel's Delta-theta rule and the DLS
projection; answers are still judged by :meth:`hretr_bench.robot.Robot.check`. The
module's numbers travel as one row of the robot's parameter array (``Robot.params``, columns
in :mod:`hretr_bench.parameters`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hretr_bench.geometry import LEG_ANGLES_RAD
from hretr_bench.parameters import (
    COS_GAMMA0,
    COS_S_MAX,
    COS_THETA_MAX,
    COS_U_MAX,
    LEG_MAX,
    LEG_MIN,
    R_BASE,
    R_MOVING,
    SIN_GAMMA0,
    SIN_U_MAX,
    D,
)

_COS_BETA = np.cos(LEG_ANGLES_RAD)
_SIN_BETA = np.sin(LEG_ANGLES_RAD)
_ALL_RULES = np.array([True, True, True])  # leg_length, leg_u, spherical


@njit(cache=True, inline="always")
def legs_fit(k, lx, ly, lz, params, rules):
    """Whether module k's enforced leg rules hold (constraints.module_leg_margins >= 0).

    ``l`` is the unit direction of the module's next link in its own base frame: a module's
    legs are fixed in that frame, so Eq. (5), (20-22) and (24-25) are evaluated there, as
    geometry.leg_values_local does. Limits are compared as sines and cosines, unnormalised:
    |asin(y/|w|)| <= u_max is |y| <= sin(u_max) |w| (u_max <= pi/2), |atan2(x, z)| <= u_max
    is z sin(u_max) >= |x| cos(u_max), and acos(c/|w|) <= s_max is c >= cos(s_max) |w|.
    """
    p = params[k]
    d, r_b, r_m = p[D], p[R_BASE], p[R_MOVING]
    # the moving frame M = Ry(phi_y) Rx(phi_x) with M e_z = l (see _turned_frame)
    cx = math.sqrt(lx * lx + lz * lz)
    if cx > 0.0:
        cy, sy = lz / cx, lx / cx
    else:
        cy, sy = 1.0, 0.0
    sx = -ly
    m00, m01 = cy, sy * sx
    m11 = cx
    m20, m21 = -sy, cy * sx
    sg, cg = p[SIN_GAMMA0], p[COS_GAMMA0]
    su, cu = p[SIN_U_MAX], p[COS_U_MAX]
    for i in range(3):
        cb, sb = _COS_BETA[i], _SIN_BETA[i]
        # M u with u = (cb, sb, 0); the leg w = d e_z + r_m M u - r_b u
        a0, a1, a2 = m00 * cb + m01 * sb, m11 * sb, m20 * cb + m21 * sb
        w0 = r_m * a0 - r_b * cb
        w1 = r_m * a1 - r_b * sb
        w2 = d + r_m * a2
        length = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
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
            dot = cg * (lx * w0 + ly * w1 + lz * w2) - sg * (a0 * w0 + a1 * w1 + a2 * w2)
            if dot < p[COS_S_MAX] * length:
                return False
    return True


@njit(cache=True)
def module_admissible(k, phi_y, phi_x, params):
    """Whether module k at angles (phi_y, phi_x) holds every limit, the cone included."""
    ca, sa, cb, sb = math.cos(phi_y), math.sin(phi_y), math.cos(phi_x), math.sin(phi_x)
    lz = ca * cb  # the next link Ry Rx e_z = (sa cb, -sb, ca cb); cos(theta) = lz
    if lz < params[k, COS_THETA_MAX]:
        return False
    return legs_fit(k, sa * cb, -sb, lz, params, _ALL_RULES)


@njit(cache=True)
def project_modules(q_new, q_old, params, rounds, out):
    """Move each module that breaks a limit back along its step to an admissible point.

    For module k the segment from its admissible anchor (``q_old``'s angles, or the
    straight module when those break a limit) to ``q_new``'s is sampled at 33 points; the
    last admissible sample before the first inadmissible one brackets the limit, and each of
    ``rounds`` refinements narrows the bracket by 32. Writes the result to ``out``.
    """
    n = params.shape[0]
    for k in range(n):
        ny, nx = q_new[2 * k], q_new[2 * k + 1]
        out[2 * k], out[2 * k + 1] = ny, nx
        if module_admissible(k, ny, nx, params):
            continue
        ay, ax = q_old[2 * k], q_old[2 * k + 1]
        if not module_admissible(k, ay, ax, params):
            ay, ax = 0.0, 0.0  # the straight module is admissible by construction
        lo, hi = 0.0, 1.0  # lo admissible, hi not
        for _ in range(rounds):
            width = hi - lo
            first_bad = 32
            for i in range(33):
                t = lo + width * (i / 32.0)
                if not module_admissible(k, ay + t * (ny - ay), ax + t * (nx - ax), params):
                    first_bad = i
                    break
            lo, hi = lo + width * (max(first_bad - 1, 0) / 32.0), lo + width * (first_bad / 32.0)
        out[2 * k], out[2 * k + 1] = ay + lo * (ny - ay), ax + lo * (nx - ax)
