"""Compiled limit tests shared by the compiled solvers (numba).

A module's limits -- the central U-joint cone (Eq. 15), leg strokes (Eq. 14), leg U joints
(Eq. 20-23) and spherical joints (Eq. 24-25) -- depend on its own two angles only under the
``"chain"`` leg frames, and on its base normal too under ``"paper"``. These
functions decide whether they hold, for the FABRIK kernel's Delta-theta rule and the DLS
projection; answers are still judged by :meth:`hretr_bench.robot.Robot.check`. The
module's numbers travel as one row of the robot's parameter array (``Robot.params``, columns
in :mod:`hretr_bench.parameters`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.geometry import LEG_ANGLES_RAD
from hretr_bench.margins import normal_frame
from hretr_bench.parameters import (
    COS_GAMMA0,
    COS_S_MAX,
    COS_TAU,
    COS_THETA_MAX,
    COS_U_MAX,
    LEG_MAX,
    LEG_MIN,
    PAPER_FRAMES,
    R_BASE,
    R_MOVING,
    SIN_GAMMA0,
    SIN_TAU,
    SIN_U_MAX,
    D,
)

_COS_BETA = np.cos(LEG_ANGLES_RAD)
_SIN_BETA = np.sin(LEG_ANGLES_RAD)
_ALL_RULES = np.array([True, True, True])  # leg_length, leg_u, spherical


@njit(cache=True, inline="always")
def _legs_fit_rotation(k, m00, m01, m02, m10, m11, m12, m20, m21, m22, params, rules):
    """Whether module k's enforced leg rules hold, its moving leg frame being the rotation
    M (rows m0., m1., m2.) in its base leg frame (constraints.module_leg_margins >= 0).

    Eq. (5), (20-22) and (24-25) in the base leg frame, as geometry.leg_values_of_rotation
    evaluates them. Limits are compared as sines and cosines, unnormalised:
    |asin(y/|w|)| <= u_max is |y| <= sin(u_max) |w| (u_max <= pi/2), |atan2(x, z)| <= u_max
    is z sin(u_max) >= |x| cos(u_max), and acos(c/|w|) <= s_max is c >= cos(s_max) |w|.
    """
    p = params[k]
    d, r_b, r_m = p[D], p[R_BASE], p[R_MOVING]
    sg, cg = p[SIN_GAMMA0], p[COS_GAMMA0]
    su, cu = p[SIN_U_MAX], p[COS_U_MAX]
    for i in range(3):
        cb, sb = _COS_BETA[i], _SIN_BETA[i]
        # M u with u = (cb, sb, 0); the leg w = d e_z + r_m M u - r_b u
        a0, a1, a2 = m00 * cb + m01 * sb, m10 * cb + m11 * sb, m20 * cb + m21 * sb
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
            dot = cg * (m02 * w0 + m12 * w1 + m22 * w2) - sg * (a0 * w0 + a1 * w1 + a2 * w2)
            if dot < p[COS_S_MAX] * length:
                return False
    return True


@njit(cache=True, inline="always")
def legs_fit(k, lx, ly, lz, params, rules):
    """Whether module k's enforced leg rules hold under the ``"chain"`` leg frames.

    ``l`` is the unit direction of the module's next link in its own base frame: a module's
    legs are fixed in that frame, by the U joint's rotation M = Ry(phi_y) Rx(phi_x) with
    M e_z = l (see _fabrik_kernel._turned_frame), built here from l by square roots.
    """
    cx = math.sqrt(lx * lx + lz * lz)
    if cx > 0.0:
        cy, sy = lz / cx, lx / cx
    else:
        cy, sy = 1.0, 0.0
    sx = -ly
    return _legs_fit_rotation(k, cy, sy * sx, lx, 0.0, cx, ly, -sy, cy * sx, lz, params, rules)


@njit(cache=True, inline="always")
def legs_fit_paper(k, b0, b1, b2, m0, m1, m2, params, rules):
    """Whether module k's enforced leg rules hold under the ``"paper"`` leg frames.

    ``b`` and ``m`` are the unit normals of its base and moving platforms in the world. Its
    leg frames are A(b) Rz(tau_k) and A(m) Rz(tau_k), so the moving one relative to the base
    one is M = Rz(-tau) A(b)^T A(m) Rz(tau) (geometry.paper_relative_rotations).
    """
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = normal_frame(b0, b1, b2)
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = normal_frame(m0, m1, m2)
    # G = A(b)^T A(m)
    g00 = a00 * c00 + a10 * c10 + a20 * c20
    g01 = a00 * c01 + a10 * c11 + a20 * c21
    g02 = a00 * c02 + a10 * c12 + a20 * c22
    g10 = a01 * c00 + a11 * c10 + a21 * c20
    g11 = a01 * c01 + a11 * c11 + a21 * c21
    g12 = a01 * c02 + a11 * c12 + a21 * c22
    g20 = a02 * c00 + a12 * c10 + a22 * c20
    g21 = a02 * c01 + a12 * c11 + a22 * c21
    g22 = a02 * c02 + a12 * c12 + a22 * c22
    c, s = params[k, COS_TAU], params[k, SIN_TAU]
    # H = G Rz(tau), then M = Rz(-tau) H
    h00, h01 = g00 * c + g01 * s, g01 * c - g00 * s
    h10, h11 = g10 * c + g11 * s, g11 * c - g10 * s
    h20, h21 = g20 * c + g21 * s, g21 * c - g20 * s
    return _legs_fit_rotation(
        k,
        c * h00 + s * h10,
        c * h01 + s * h11,
        c * g02 + s * g12,
        c * h10 - s * h00,
        c * h11 - s * h01,
        c * g12 - s * g02,
        h20,
        h21,
        g22,
        params,
        rules,
    )


@njit(cache=True)
def module_admissible(k, phi_y, phi_x, params, base):
    """Whether module k at angles (phi_y, phi_x) holds every limit, the cone included.

    ``base`` is the module's base frame in the chain (3, 3); only the ``"paper"`` leg
    frames read it (its z axis, the base normal).
    """
    ca, sa, cb, sb = math.cos(phi_y), math.sin(phi_y), math.cos(phi_x), math.sin(phi_x)
    lx, ly, lz = sa * cb, -sb, ca * cb  # the next link Ry Rx e_z; cos(theta) = lz
    if lz < params[k, COS_THETA_MAX]:
        return False
    if params[k, PAPER_FRAMES] == 0.0:
        return legs_fit(k, lx, ly, lz, params, _ALL_RULES)
    m0 = base[0, 0] * lx + base[0, 1] * ly + base[0, 2] * lz
    m1 = base[1, 0] * lx + base[1, 1] * ly + base[1, 2] * lz
    m2 = base[2, 0] * lx + base[2, 1] * ly + base[2, 2] * lz
    return legs_fit_paper(k, base[0, 2], base[1, 2], base[2, 2], m0, m1, m2, params, _ALL_RULES)


@njit(cache=True)
def _advance(base, twist_R, k, phi_y, phi_x, out):
    """out = base Ry(phi_y) Rx(phi_x) Rz(twist_{k+1}): the next module's base frame."""
    cy, sy, cx, sx = math.cos(phi_y), math.sin(phi_y), math.cos(phi_x), math.sin(phi_x)
    M = np.empty((3, 3))
    for i in range(3):
        b0, b1, b2 = base[i, 0], base[i, 1], base[i, 2]
        M[i, 0] = b0 * cy - b2 * sy
        M[i, 1] = b0 * sy * sx + b1 * cx + b2 * cy * sx
        M[i, 2] = b0 * sy * cx - b1 * sx + b2 * cy * cx
    for i in range(3):
        for j in range(3):
            out[i, j] = (
                M[i, 0] * twist_R[k, 0, j] + M[i, 1] * twist_R[k, 1, j] + M[i, 2] * twist_R[k, 2, j]
            )


@njit(cache=True)
def project_modules(q_new, q_old, twist_R, params, rounds, out):
    """Move each module that breaks a limit back along its step to an admissible point.

    For module k the segment from its admissible anchor (``q_old``'s angles, or the
    straight module when those break a limit) to ``q_new``'s is sampled at 33 points; the
    last admissible sample before the first inadmissible one brackets the limit, and each of
    ``rounds`` refinements narrows the bracket by 32. Writes the result to ``out``. Modules
    are taken from the base, so that under the ``"paper"`` leg frames each is judged on the
    base normal the modules below it have settled (the straight module is admissible under
    both models: its leg frames coincide).
    """
    n = params.shape[0]
    base = np.empty((3, 3))
    nxt = np.empty((3, 3))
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
            _advance(base, twist_R, k + 1, out[2 * k], out[2 * k + 1], nxt)
            base[:, :] = nxt
