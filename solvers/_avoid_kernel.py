"""The obstacle-aware passes of FABRIK (``solvers.fabrik``, ``avoid_pushes``), compiled with
numba on the distance core (:mod:`hretr_bench.distance`): the push that turns a link out of
a scene's obstacles.

**What it follows.** FABRIK's obstacle extensions place each joint as the paper's passes do
and then move it out of what it lands in before the next joint is placed: the two-step
avoidance of Journal of Robotics 2021 (article 5568702) moves a joint that falls inside an
obstacle onto its boundary; VO-FABRIK (arXiv 2403.05399) turns the link away by the
obstacle's distance gradient. Here a pass places a link's direction u (Eq. 8-13) and the
push turns u until the bodies it places are at least ``aim`` (the safety distance and a
margin, ``FabrikSettings.avoid_margin_m``) from every obstacle: at most ``pushes``
Gauss-Newton steps on every pair nearer than that, the pairs chosen again at each step by
the core's broad phase, each pair's exact distance, witness and normal the core's, its
gradient in u analytic (below), each step kept within the module's cone (a projected step,
sliding along the cone's edge). The cone rule and the leg rules (Eq. 16-25) then act on the
pushed direction as on the paper's, and where they undo the push (a body nearer than the
safety distance again), the push and the rules alternate, at most ``rounds`` times, each
push kept within the bend the rules left (the leg rules shorten a bend along its own
plane, so a push within it slides round the obstacle rather than into the limit): the
mechanism's limits always have the last word, and the clearance the most they allow.

**The bodies a link places** (the collision model of :mod:`hretr_bench.collision`):

* the backward pass (Eq. 11-13), turning module k's link k+1 into the link k+2 of
  direction u at P_(k+1): the link (a capsule from P_(k+1) along u), both platforms of
  the module above, platform k+1 at P_(k+1) (normal u: link k+2 is fixed to it) and
  platform k+2 at the link's end (its normal taken as u: the next link is not yet
  placed), and module k's three legs, from platform k's rim (its base frame B, known in
  this pass) to platform k+1's (the frame B turned onto u by the U joint). After the last
  link, the end normal places the last platform and the last module's legs; for a
  position target it is free and pushed too. Under the ``"paper"`` leg frames the legs
  here are placed in the chain's frames (a spin about each platform's normal apart): the
  push's model, which the judge then checks;
* the forward pass (Eq. 8-10), placing P'_(j-1) = P'_j - d_j u: link j, platform j-1
  (normal u) and, once the next link is placed, the legs of the module between platforms
  j-1 and j, in the frame the last iteration left at platform j-1 turned onto u by the
  smallest rotation (as the leg rules read it in this pass, ``solvers.fabrik``'s
  ``"both"``) and that frame turned onto the next link at platform j.

**The gradient.** Turning u by (a, b) in its tangent basis (x, y) turns the bodies about
the pivot P (the link's fixed end) by omega = a y - b x, so that a pair's distance changes by
-n . (omega x (p - P)) for its witness p and normal n: exact for the link, the platforms
(a disc is symmetric about its normal) and the far platform's centre. A leg's upper end
turns with its platform's frame: in the backward pass through the U joint's two axes (the
y axis of B and the x axis of B Ry), exactly; in the forward pass with the smallest
rotation, up to the spin of the frame aligned onto u (its lower end; its upper end is
taken as fixed). coal judges every answer.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import direction_frame, mul3, perpendicular
from hretr_bench.distance import (
    BodyModel,
    SceneArrays,
    body_bound,
    closed_pair,
    costly,
    gjk_pair,
    needs_gjk,
    pair_work,
    point_sdf,
)
from hretr_bench.geometry import LEG_ANGLES_RAD

MAX_TURN_RAD = 0.25  # the largest turn of one push step
ROUNDS = 3  # pushes and rules in turn, at most (ObstacleArrays.rounds)
_COS_BETA = np.cos(LEG_ANGLES_RAD)
_SIN_BETA = np.sin(LEG_ANGLES_RAD)

# The scene as the kernels take it (``solvers.fabrik.scene_arrays`` builds it): the core's
# scene and bodies, the distance the push aims for and the one the rules must keep
# (``clear_at``: the safety distance and the solvers' aim) [m], the push steps a link gets
# and the rounds of push and rules. ``pushes`` 0 or no obstacles: the paper's passes.
OBSTACLE_FIELDS = ("scene", "bodies", "aim", "clear_at", "pushes", "rounds")
ObstacleArrays = namedtuple("ObstacleArrays", OBSTACLE_FIELDS)


# The scene arrays of no scene: empty and read-only, as a scene's are (a compiled function
# takes them as constants of the same types).
_NO_SCENE = (
    np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)),
    np.zeros(0),
)  # fmt: skip
for _empty in _NO_SCENE:
    _empty.setflags(write=False)
_NO_KINDS, _NO_CENTRES, _NO_ROTATIONS, _NO_SIZES, _NO_BOUNDS = _NO_SCENE


@njit(cache=True)
def no_obstacles(n):
    """The arrays of no scene, for an n-module robot: the kernel then runs the paper's
    passes to the bit. Of the same types as a scene's (read-only scene arrays), made in
    compiled code too: the FABRIK kernel's free-space entry makes them itself."""
    scene = SceneArrays(_NO_KINDS, _NO_CENTRES, _NO_ROTATIONS, _NO_SIZES, _NO_BOUNDS)
    bodies = BodyModel(0.0, 0.0, 0.0, np.zeros(n + 1), np.zeros(n), np.zeros(n), False)
    return ObstacleArrays(scene, bodies, 0.0, 0.0, np.int64(0), np.int64(1))


@njit(cache=True)
def push_work():
    """The push's scratch: its vectors (20, 3) and the core's pair scratch."""
    return np.empty((20, 3)), pair_work()


@njit(cache=True)
def _place(obs, k, base, top, B, u, d_link, legs, forward, work):
    """Place the bodies that the direction u places into ``work``: the link's start and end
    (rows 0, 1), its near platform's centre (row 2; normal u), the far platform's centre
    (row 16, the backward pass's link end) and, with ``legs``, the module's legs' lower
    and upper points (rows 3-5 and 6-8; the moving frame in rows 9-11). Backward: module
    k's legs, from the rim of the platform at ``base`` (frame B) to the rim of that at
    ``top`` (B turned onto u by the U joint). Forward: module k+1's, from the link's start
    (frame B, the last iteration's, turned onto u by the smallest rotation: rows 13-15) to
    ``top``, whose frame turns onto ``base``, there the next link's direction."""
    for i in range(3):
        start = top[i] - d_link * u[i] if forward else top[i]
        work[0, i] = start
        work[1, i] = start + d_link * u[i]
        work[2, i] = start
        work[16, i] = start + d_link * u[i]
    if not legs:
        return
    bodies = obs.bodies
    F = work[9:12]
    if forward:  # module k+1, its base frame the last iteration's turned onto u
        Bl, nxt = work[13:16], base
        _aligned(B, u, Bl)
        base_point, rb, rm = work[0], bodies.r_base[k + 1], bodies.r_moving[k + 1]
    else:  # module k, its base frame B
        Bl, nxt = B, u
        base_point, rb, rm = base, bodies.r_base[k], bodies.r_moving[k]
    lx = Bl[0, 0] * nxt[0] + Bl[1, 0] * nxt[1] + Bl[2, 0] * nxt[2]
    ly = Bl[0, 1] * nxt[0] + Bl[1, 1] * nxt[1] + Bl[2, 1] * nxt[2]
    lz = Bl[0, 2] * nxt[0] + Bl[1, 2] * nxt[1] + Bl[2, 2] * nxt[2]
    mul3(Bl, direction_frame(lx, ly, lz), F)
    for leg in range(3):
        cb, sb = _COS_BETA[leg], _SIN_BETA[leg]
        for r in range(3):
            work[3 + leg, r] = base_point[r] + rb * (Bl[r, 0] * cb + Bl[r, 1] * sb)
            work[6 + leg, r] = top[r] + rm * (F[r, 0] * cb + F[r, 1] * sb)


@njit(cache=True)
def _aligned(R, z_new, out):
    """out = R turned by the smallest rotation that takes its z axis onto the unit z_new
    (geometry.align_z): (I + s K + (1 - c) K^2) R, K the unit axis' cross matrix."""
    z0, z1, z2 = R[0, 2], R[1, 2], R[2, 2]
    a0 = z1 * z_new[2] - z2 * z_new[1]
    a1 = z2 * z_new[0] - z0 * z_new[2]
    a2 = z0 * z_new[1] - z1 * z_new[0]
    s = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    c = z0 * z_new[0] + z1 * z_new[1] + z2 * z_new[2]
    if s < 1e-15:  # parallel: R, or R turned by pi about its x axis when opposite
        for i in range(3):
            out[i, 0] = R[i, 0]
            out[i, 1] = R[i, 1] if c > 0 else -R[i, 1]
            out[i, 2] = R[i, 2] if c > 0 else -R[i, 2]
        return
    k0, k1, k2 = a0 / s, a1 / s, a2 / s
    t = 1.0 - c
    M = (
        (1.0 - t * (k1 * k1 + k2 * k2), -s * k2 + t * k0 * k1, s * k1 + t * k0 * k2),
        (s * k2 + t * k0 * k1, 1.0 - t * (k0 * k0 + k2 * k2), -s * k0 + t * k1 * k2),
        (-s * k1 + t * k0 * k2, s * k0 + t * k1 * k2, 1.0 - t * (k0 * k0 + k1 * k1)),
    )
    for i in range(3):
        for j in range(3):
            out[i, j] = M[i][0] * R[0, j] + M[i][1] * R[1, j] + M[i][2] * R[2, j]


@njit(cache=True, inline="always")
def _row(A, i):
    return A[i, 0], A[i, 1], A[i, 2]


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def measure(obs, k, top, B, u, d_link, legs, forward, work, pw, limit, grads):
    """The pairs of the bodies :func:`_place` put in ``work`` nearer than ``limit`` [m]:
    returns (the smallest distance less ``limit``, FAR-ish where none is; and, with
    ``grads``, into ``grads`` (3,: the normal equations' A_aa, A_ab, A_bb; 2: b_a, b_b) the
    Gauss-Newton sums of the pairs' residuals limit - d and their gradients in u's turn
    (module docstring))."""
    scene, bodies = obs.scene, obs.bodies
    m = scene.kinds.shape[0]
    n = bodies.r_base.shape[0]
    half = bodies.half_t
    x0, x1, x2 = perpendicular(u[0], u[1], u[2])
    y0, y1, y2 = _cross(u[0], u[1], u[2], x0, x1, x2)
    # the U joint's axes at the pivot (backward): y of B, x of B Ry; turning them by
    # (dphi_y, dphi_x) turns u by M dphi in (x, y)
    ay = (B[0, 1], B[1, 1], B[2, 1])
    lx = B[0, 0] * u[0] + B[1, 0] * u[1] + B[2, 0] * u[2]
    lz = B[0, 2] * u[0] + B[1, 2] * u[1] + B[2, 2] * u[2]
    rxz = math.sqrt(lx * lx + lz * lz)
    cy, sy = (lz / rxz, lx / rxz) if rxz > 0.0 else (1.0, 0.0)
    ax = (B[0, 0] * cy - B[0, 2] * sy, B[1, 0] * cy - B[1, 2] * sy, B[2, 0] * cy - B[2, 2] * sy)
    uy = _cross(ay[0], ay[1], ay[2], u[0], u[1], u[2])
    ux = _cross(ax[0], ax[1], ax[2], u[0], u[1], u[2])
    m00 = x0 * uy[0] + x1 * uy[1] + x2 * uy[2]
    m01 = x0 * ux[0] + x1 * ux[1] + x2 * ux[2]
    m10 = y0 * uy[0] + y1 * uy[1] + y2 * uy[2]
    m11 = y0 * ux[0] + y1 * ux[1] + y2 * ux[2]
    det = m00 * m11 - m01 * m10
    least = 1e30
    for i in range(grads.shape[0]):
        grads[i] = 0.0
    for body in range(6):
        if body == 0:  # the link
            if d_link <= 0.0:
                continue
            a, e, r, disc = _row(work, 0), _row(work, 1), bodies.link_r, False
            c = (0.5 * (a[0] + e[0]), 0.5 * (a[1] + e[1]), 0.5 * (a[2] + e[2]))
            rb = 0.5 * d_link + bodies.link_r  # the sphere about its midpoint holds it
        elif body == 1:  # the near platform, normal u
            if k + 1 > n:
                continue
            a, e, r, disc = _row(work, 2), (u[0], u[1], u[2]), bodies.platform_r[k + 1], True
            c, rb = a, r + bodies.half_t
        elif body == 2:  # the far platform (the backward pass's link end), normal u
            if forward or d_link <= 0.0 or k + 2 > n:
                continue
            a, e, r, disc = _row(work, 16), (u[0], u[1], u[2]), bodies.platform_r[k + 2], True
            c, rb = a, r + bodies.half_t
        else:  # the legs
            if not legs:
                continue
            leg = body - 3
            a, e, r, disc = _row(work, 3 + leg), _row(work, 6 + leg), bodies.leg_r, False
            c = (0.5 * (a[0] + e[0]), 0.5 * (a[1] + e[1]), 0.5 * (a[2] + e[2]))
            w0, w1, w2 = e[0] - a[0], e[1] - a[1], e[2] - a[2]
            rb = 0.5 * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2) + r
        for o in range(m):
            if point_sdf(scene, o, c[0], c[1], c[2]) - rb > limit or (
                costly(disc, scene.kinds[o]) and body_bound(scene, o, disc, a, e, r, half) > limit
            ):  # fmt: skip
                continue  # the broad phase: out of reach of this direction
            gjk = needs_gjk(disc, scene.kinds[o])
            ans = gjk_pair(disc, scene, o, a, e, r, half, pw) if gjk else closed_pair(
                disc, scene, o, a, e, r, half
            )  # fmt: skip
            d = ans[0]
            least = min(least, d - limit)
            if d >= limit or grads.shape[0] == 0:
                continue
            n0, n1, n2 = ans[5], ans[6], ans[7]
            # the witness relative to the pivot, and its moment about it
            p0, p1, p2 = ans[1] - top[0], ans[2] - top[1], ans[3] - top[2]
            scale = 1.0
            if body >= 3:  # a leg: its upper end turns with the platform, its lower does not
                t = ans[4]
                if forward:  # the lower end turns (smallest rotation), the upper stays
                    scale = 1.0 - t
                    p0 = a[0] - top[0]
                    p1 = a[1] - top[1]
                    p2 = a[2] - top[2]
                else:
                    scale = t
                    p0, p1, p2 = e[0] - top[0], e[1] - top[1], e[2] - top[2]
            c0, c1, c2 = _cross(p0, p1, p2, n0, n1, n2)
            if body >= 3 and not forward and det != 0.0:
                # through the U joint: dd/dphi = -axis . c, then (a, b) = M dphi
                gy = -(ay[0] * c0 + ay[1] * c1 + ay[2] * c2) * scale
                gx = -(ax[0] * c0 + ax[1] * c1 + ax[2] * c2) * scale
                ga = (m11 * gy - m10 * gx) / det
                gb = (-m01 * gy + m00 * gx) / det
            else:  # omega = a y - b x: dd/da = -y . c, dd/db = x . c
                ga = -(y0 * c0 + y1 * c1 + y2 * c2) * scale
                gb = (x0 * c0 + x1 * c1 + x2 * c2) * scale
            res = limit - d
            grads[0] += ga * ga
            grads[1] += ga * gb
            grads[2] += gb * gb
            grads[3] += ga * res
            grads[4] += gb * res
    return least


@njit(cache=True, inline="always")
def _within_bend(u, fixed, cap):
    """u (in place) turned towards the unit ``fixed`` along their great circle until its
    angle to it is at most ``cap`` [rad] (the cone rule's turn, Eq. 16-19)."""
    c = u[0] * fixed[0] + u[1] * fixed[1] + u[2] * fixed[2]
    if c >= math.cos(cap):
        return
    h0, h1, h2 = _cross(fixed[0], fixed[1], fixed[2], u[0], u[1], u[2])
    r = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    if r < 1e-14:
        return
    h0, h1, h2 = h0 / r, h1 / r, h2 / r
    t0, t1, t2 = _cross(h0, h1, h2, fixed[0], fixed[1], fixed[2])
    cc, sc = math.cos(cap), math.sin(cap)
    u[0], u[1], u[2] = cc * fixed[0] + sc * t0, cc * fixed[1] + sc * t1, cc * fixed[2] + sc * t2


@njit(cache=True)
def push(obs, k, base, top, B, u, d_link, legs, forward, work, fixed, cap):
    """Turn the unit direction u (in place) until the bodies it places are ``obs.aim``
    from the scene, at most ``obs.pushes`` Gauss-Newton steps (module docstring), each
    step kept within ``cap`` [rad] of the unit ``fixed`` (the link the module bends from:
    a projected step that slides along the bend the rules allow, so that they need not
    undo it; pi: free).

    The bodies: the link of length ``d_link`` from ``top`` along u (none for 0) and the
    platforms at its ends, the near one at ``top`` with normal u, and with ``legs``
    module k's legs from the rim of the platform at ``base`` (frame B) to the rim of that
    at ``top`` (B turned onto u); ``forward``: the forward pass's link, which ends at
    ``top`` and starts d_link before it, its platform at the start, and with ``legs`` the
    next module's legs (``base`` then the next link's direction, B the last iteration's
    frame at the start; :func:`_place`). Returns whether u was turned; ``work``:
    :func:`push_work`.
    """
    if obs.pushes == 0 or obs.scene.kinds.shape[0] == 0:
        return False
    vectors, pw = work
    grads = np.empty(5)
    turned = False
    for _ in range(obs.pushes):
        _place(obs, k, base, top, B, u, d_link, legs, forward, vectors)
        least = measure(obs, k, top, B, u, d_link, legs, forward, vectors, pw, obs.aim, grads)
        if least >= 0.0:
            break
        a00, a01, a11, b0, b1 = grads[0], grads[1], grads[2], grads[3], grads[4]
        mu = 1e-6 * (a00 + a11) + 1e-300  # a rank-one contact: its least-norm step
        det = (a00 + mu) * (a11 + mu) - a01 * a01
        if det <= 0.0 or a00 + a11 < 1e-18:
            break
        ta = ((a11 + mu) * b0 - a01 * b1) / det
        tb = ((a00 + mu) * b1 - a01 * b0) / det
        turn = math.sqrt(ta * ta + tb * tb)
        if turn > MAX_TURN_RAD:
            ta, tb = ta * MAX_TURN_RAD / turn, tb * MAX_TURN_RAD / turn
        x0, x1, x2 = perpendicular(u[0], u[1], u[2])
        y0, y1, y2 = _cross(u[0], u[1], u[2], x0, x1, x2)
        v0 = u[0] + ta * x0 + tb * y0
        v1 = u[1] + ta * x1 + tb * y1
        v2 = u[2] + ta * x2 + tb * y2
        r = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        u[0], u[1], u[2] = v0 / r, v1 / r, v2 / r
        if cap < math.pi:
            _within_bend(u, fixed, cap)
        turned = True
    return turned


@njit(cache=True, inline="always")
def bend(u, fixed):
    """The angle between two unit vectors [rad]."""
    c = u[0] * fixed[0] + u[1] * fixed[1] + u[2] * fixed[2]
    return math.acos(min(1.0, max(-1.0, c)))


@njit(cache=True)
def clear(obs, k, base, top, B, u, d_link, legs, forward, work):
    """Whether the bodies u places (as :func:`push`) keep ``obs.clear_at`` from every
    obstacle: after the rules have acted on a pushed direction, whether they kept it."""
    vectors, pw = work
    _place(obs, k, base, top, B, u, d_link, legs, forward, vectors)
    none = np.empty(0)
    return measure(obs, k, top, B, u, d_link, legs, forward, vectors, pw, obs.clear_at, none) >= 0
