"""The obstacle-aware passes of FABRIK (``solvers.fabrik``, ``avoid_pushes``), compiled with
numba: the trunk's bodies against a scene's obstacles, and the push that turns a link out
of them.

**What it follows.** FABRIK's obstacle extensions place each joint as the paper's passes do
and then move it out of what it lands in, along the obstacle's surface, before the next
joint is placed: the two-step avoidance of Journal of Robotics 2021 (article 5568702)
moves a joint that falls inside an obstacle onto its boundary and re-imposes the link
length; VO-FABRIK (arXiv 2403.05399) turns the link away by the obstacle's distance
gradient. Here a pass places a link's direction u (Eq. 8-13), the push turns u until the
bodies it places are at least the safety distance from every obstacle (a Gauss-Newton step
on their smallest clearance, its gradient by differences over two directions normal to u,
at most ``pushes`` times), and the cone rule and the leg rules (Eq. 16-25) then act on the
pushed direction exactly as on the paper's: the mechanism's limits keep priority.

**The bodies a link places**, the collision model of :mod:`hretr_bench.collision`:

* the backward pass (Eq. 11-13), turning module k's link k+1 into the link k+2 of
  direction u at P_(k+1): the link (a capsule from P_(k+1) along u), platform k+1 (a
  cylinder at P_(k+1), normal u: link k+2 is fixed to it) and module k's three legs,
  from platform k's rim (its base frame B, known in this pass) to platform k+1's (the
  frame B turned onto u by the U joint). After the last link, the end normal places the
  last platform and the last module's legs; for a position target it is free and pushed
  too. Under the ``"paper"`` leg frames the legs here are placed in the chain's frames (a
  spin about each platform's normal apart): the push's model, which the judge then checks;
* the forward pass (Eq. 8-10), placing P'_(j-1) = P'_j - d_j u: link j, platform j-1
  (normal u) and, once the next link is placed, the legs of the module between platforms
  j-1 and j, in the frame the last iteration left at platform j-1 turned onto u by the
  smallest rotation (as the leg rules read it in this pass, ``solvers.fabrik``'s
  ``"both"``) and that frame turned onto the next link at platform j.

**The distances**, the NLPs' model (:func:`hretr_bench.collision.clearance_rows`): closed
form for a capsule or a platform against a sphere or a half-space (coal's, to round-off,
but for a sphere whose centre is inside a platform; ``tests/test_avoid.py``), otherwise the
obstacle's signed distance function at points at most ``spacing`` apart along a capsule
(never nearer than coal's distance; outside, at most the spacing above it) and at a
platform's centre and 12 rim points less its half thickness (never nearer than coal's by
more than the half thickness). A body is measured only where the obstacle's signed
distance at its middle, less its half-length and radius, leaves it within reach (a signed
distance changes by no more than the distance moved). coal judges every answer.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import _COS_BETA, _SIN_BETA, direction_frame, mul3, perpendicular

SPHERE, CAPSULE, BOX, CYLINDER, HALFSPACE = 0, 1, 2, 3, 4
KIND_CODES = {"sphere": SPHERE, "capsule": CAPSULE, "box": BOX, "cylinder": CYLINDER,
              "halfspace": HALFSPACE}  # fmt: skip
RIM_POINTS = 12  # a platform's rim, as the NLPs' rows
DIFFERENCE_RAD = 1e-3  # the turn of u by which the push differences its clearance
AIM_M = 0.002  # the push aims this far beyond the safety distance
MAX_TURN_RAD = 0.25  # the largest turn of one push
NEAR_M = 0.1  # the obstacles nearer than this [m] to the bodies are the push's
FAR = 1e30  # the clearance of a body out of an obstacle's reach

# The scene as the kernels take it (``solvers.fabrik.scene_arrays`` builds it): m
# obstacles by kind code, centre, rotation (columns: its axes; a half-space's normal is its
# z column, its offset size[0]) and size (sphere: r; capsule, cylinder: r, length; box: the
# three edges), and the robot's bodies (the link and leg radii, the platforms' half
# thickness, the safety distance [m]; the platform radii (n+1,); each module's legs'
# attachment radii on its base and moving platforms (n,)), the sampling spacing [m] and the
# pushes a link gets. ``pushes`` 0 or no obstacles: the paper's passes.
OBSTACLE_FIELDS = (
    "kinds", "centres", "rotations", "sizes", "link_r", "leg_r", "half_t", "safety",
    "platform_r", "r_base", "r_moving", "spacing", "pushes",
)  # fmt: skip
ObstacleArrays = namedtuple("ObstacleArrays", OBSTACLE_FIELDS)


def no_obstacles(n: int) -> ObstacleArrays:
    """The arrays of no scene, for an n-module robot: the kernel then runs the paper's
    passes to the bit."""
    return ObstacleArrays(
        np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)),
        0.0, 0.0, 0.0, 0.0, np.zeros(n + 1), np.zeros(n), np.zeros(n), 1.0, 0,
    )  # fmt: skip


@njit(cache=True)
def point_sdf(obs, o, x0, x1, x2):
    """Obstacle o's signed distance function at the point x [m]: negative inside."""
    kind = obs.kinds[o]
    c, R, s = obs.centres[o], obs.rotations[o], obs.sizes[o]
    if kind == HALFSPACE:
        return R[0, 2] * x0 + R[1, 2] * x1 + R[2, 2] * x2 - s[0]
    v0, v1, v2 = x0 - c[0], x1 - c[1], x2 - c[2]
    if kind == SPHERE:
        return math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) - s[0]
    # the point in the obstacle's frame
    l0 = R[0, 0] * v0 + R[1, 0] * v1 + R[2, 0] * v2
    l1 = R[0, 1] * v0 + R[1, 1] * v1 + R[2, 1] * v2
    l2 = R[0, 2] * v0 + R[1, 2] * v1 + R[2, 2] * v2
    if kind == CAPSULE:
        h = 0.5 * s[1]
        z = l2 - min(h, max(-h, l2))
        return math.sqrt(l0 * l0 + l1 * l1 + z * z) - s[0]
    if kind == BOX:
        d0 = abs(l0) - 0.5 * s[0]
        d1 = abs(l1) - 0.5 * s[1]
        d2 = abs(l2) - 0.5 * s[2]
        e0, e1, e2 = max(d0, 0.0), max(d1, 0.0), max(d2, 0.0)
        return math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) + min(max(d0, d1, d2), 0.0)
    radial = math.sqrt(l0 * l0 + l1 * l1) - s[0]  # a cylinder
    axial = abs(l2) - 0.5 * s[1]
    e0, e1 = max(radial, 0.0), max(axial, 0.0)
    return math.sqrt(e0 * e0 + e1 * e1) + min(max(radial, axial), 0.0)


@njit(cache=True)
def segment_distance(obs, o, a, b, radius):
    """The distance [m] of a capsule (segment a-b, ``radius``) from obstacle o, FAR where
    it is out of reach (the signed distance at its middle, less its half-length and radius,
    more than the safety distance and a half-length beyond: clear, and no push brings it
    near): exact for a sphere or a half-space, else the signed distance
    function's smallest at points at most ``obs.spacing`` apart, less the radius."""
    w0, w1, w2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    half = 0.5 * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    kind = obs.kinds[o]
    if kind == HALFSPACE:
        return (
            min(point_sdf(obs, o, a[0], a[1], a[2]), point_sdf(obs, o, b[0], b[1], b[2])) - radius
        )
    mid = point_sdf(obs, o, a[0] + 0.5 * w0, a[1] + 0.5 * w1, a[2] + 0.5 * w2)
    if mid - half - radius > obs.safety + AIM_M + half:  # out of reach of any push
        return FAR
    if kind == SPHERE:
        c = obs.centres[o]
        ww = w0 * w0 + w1 * w1 + w2 * w2
        t = 0.0
        if ww > 0.0:
            t = ((c[0] - a[0]) * w0 + (c[1] - a[1]) * w1 + (c[2] - a[2]) * w2) / ww
            t = min(1.0, max(0.0, t))
        return point_sdf(obs, o, a[0] + t * w0, a[1] + t * w1, a[2] + t * w2) - radius
    count = max(2, int(math.ceil(2.0 * half / obs.spacing)) + 1)
    best = FAR
    for j in range(count):
        t = j / (count - 1)
        best = min(best, point_sdf(obs, o, a[0] + t * w0, a[1] + t * w1, a[2] + t * w2))
    return best - radius


@njit(cache=True)
def disc_distance(obs, o, c, n0, n1, n2, radius):
    """The distance [m] of a platform (a cylinder at c, unit normal n, ``radius``, half
    thickness ``obs.half_t``) from obstacle o, FAR where out of reach: exact for a sphere or
    a half-space, else the signed distance function's smallest at its centre and 12 rim
    points, less the half thickness."""
    half = obs.half_t
    kind = obs.kinds[o]
    if kind == HALFSPACE:
        R = obs.rotations[o]
        cos = R[0, 2] * n0 + R[1, 2] * n1 + R[2, 2] * n2
        spread = radius * math.sqrt(max(1.0 - cos * cos, 0.0)) + half * abs(cos)
        return point_sdf(obs, o, c[0], c[1], c[2]) - spread
    mid = point_sdf(obs, o, c[0], c[1], c[2])
    if mid - radius - half > obs.safety + AIM_M + radius:
        return FAR
    if kind == SPHERE:
        p = obs.centres[o]
        v0, v1, v2 = p[0] - c[0], p[1] - c[1], p[2] - c[2]
        h = v0 * n0 + v1 * n1 + v2 * n2
        w = math.sqrt(max(v0 * v0 + v1 * v1 + v2 * v2 - h * h, 0.0))
        e, g = max(w - radius, 0.0), max(abs(h) - half, 0.0)
        return math.sqrt(e * e + g * g) - obs.sizes[o, 0]
    x0, x1, x2 = perpendicular(n0, n1, n2)
    y0, y1, y2 = n1 * x2 - n2 * x1, n2 * x0 - n0 * x2, n0 * x1 - n1 * x0
    best = mid
    for j in range(RIM_POINTS):
        angle = 2.0 * math.pi * j / RIM_POINTS
        ca, sa = radius * math.cos(angle), radius * math.sin(angle)
        best = min(best, point_sdf(
            obs, o, c[0] + ca * x0 + sa * y0, c[1] + ca * x1 + sa * y1, c[2] + ca * x2 + sa * y2
        ))  # fmt: skip
    return best - half


@njit(cache=True)
def _place(obs, k, base, top, B, u, d_link, legs, forward, work):
    """Place the bodies that the direction u places (:func:`push`) into ``work``: the link's
    start and end (rows 0, 1), its platform's centre (row 2; normal u) and, with ``legs``,
    the module's legs' base and moving points (rows 3-5 and 6-8; the moving frame in rows
    9-11). Backward: module k's legs, from the rim of the platform at ``base`` (frame B) to
    the rim of that at ``top`` (B turned onto u by the U joint). Forward: module k+1's, from
    the link's start (frame B, the last iteration's, turned onto u by the smallest rotation:
    rows 13-15) to ``top``, whose frame turns onto ``base``, there the next link's
    direction."""
    for i in range(3):
        start = top[i] - d_link * u[i] if forward else top[i]
        work[0, i] = start
        work[1, i] = start + d_link * u[i]
        work[2, i] = start
    if not legs:
        return
    F = work[9:12]
    if forward:  # module k+1, its base frame the last iteration's turned onto u
        Bl, nxt = work[13:16], base
        _aligned(B, u, Bl)
        base_point, rb, rm = work[0], obs.r_base[k + 1], obs.r_moving[k + 1]
    else:  # module k, its base frame B
        Bl, nxt = B, u
        base_point, rb, rm = base, obs.r_base[k], obs.r_moving[k]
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


@njit(cache=True)
def _obstacle_clearance(obs, o, k, u, d_link, legs, work):
    """The smallest distance less the safety distance [m] of the bodies :func:`_place` put
    in ``work`` from obstacle o."""
    best = disc_distance(obs, o, work[2], u[0], u[1], u[2], obs.platform_r[k + 1])
    if d_link > 0.0:
        best = min(best, segment_distance(obs, o, work[0], work[1], obs.link_r))
    if legs:
        for leg in range(3):
            best = min(best, segment_distance(obs, o, work[3 + leg], work[6 + leg], obs.leg_r))
    return best - obs.safety


@njit(cache=True)
def _clearance(obs, k, base, top, B, u, d_link, legs, forward, work, active):
    """The smallest clearance (:func:`_obstacle_clearance`) of the bodies u places, over
    the obstacles marked in ``active``."""
    _place(obs, k, base, top, B, u, d_link, legs, forward, work)
    best = FAR
    for o in range(obs.kinds.shape[0]):
        if active[o]:
            best = min(best, _obstacle_clearance(obs, o, k, u, d_link, legs, work))
    return best


@njit(cache=True)
def push(obs, k, base, top, B, u, d_link, legs, forward, work):
    """Turn the unit direction u (in place) until the bodies it places are clear of the
    scene, at most ``obs.pushes`` Gauss-Newton steps on their smallest clearance.

    The bodies: the link of length ``d_link`` from ``top`` along u (none for 0), the
    platform at ``top`` with normal u (link k+2 and platform k+1) and, with ``legs``,
    module k's legs from the rim of the platform at ``base`` (frame B) to the rim of that
    at ``top`` (B turned onto u); ``forward``: the forward pass's link, which ends at
    ``top`` and starts d_link before it, its platform at the start, and with ``legs`` the
    next module's legs (``base`` then the next link's direction, B the last iteration's
    frame at the start; :func:`_place`). The steps
    difference the clearance over the obstacles within ``NEAR_M`` of the bodies as u
    came. Returns whether u was turned; ``work``: :func:`push_work`.
    """
    m = obs.kinds.shape[0]
    if obs.pushes == 0 or m == 0:
        return False
    _place(obs, k, base, top, B, u, d_link, legs, forward, work)
    active = np.empty(m, dtype=np.bool_)
    now = FAR
    for o in range(m):
        c = _obstacle_clearance(obs, o, k, u, d_link, legs, work)
        active[o] = c < NEAR_M
        now = min(now, c)
    if now >= 0.0:
        return False
    h = DIFFERENCE_RAD
    trial = work[12]
    for _ in range(obs.pushes):
        x0, x1, x2 = perpendicular(u[0], u[1], u[2])
        y0, y1, y2 = u[1] * x2 - u[2] * x1, u[2] * x0 - u[0] * x2, u[0] * x1 - u[1] * x0
        _turn(u, x0, x1, x2, h, trial)
        ga = _clearance(obs, k, base, top, B, trial, d_link, legs, forward, work, active)
        _turn(u, y0, y1, y2, h, trial)
        gb = _clearance(obs, k, base, top, B, trial, d_link, legs, forward, work, active)
        da, db = (ga - now) / h, (gb - now) / h
        nn = da * da + db * db
        if nn < 1e-12:
            break
        s = (AIM_M - now) / nn
        ta, tb = s * da, s * db
        turn = math.sqrt(ta * ta + tb * tb)
        if turn > MAX_TURN_RAD:
            ta, tb = ta * MAX_TURN_RAD / turn, tb * MAX_TURN_RAD / turn
        v0 = u[0] + ta * x0 + tb * y0
        v1 = u[1] + ta * x1 + tb * y1
        v2 = u[2] + ta * x2 + tb * y2
        r = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        u[0], u[1], u[2] = v0 / r, v1 / r, v2 / r
        now = _clearance(obs, k, base, top, B, u, d_link, legs, forward, work, active)
        if now >= 0.0:
            break
    return True


@njit(cache=True, inline="always")
def _turn(u, t0, t1, t2, h, out):
    """out = u turned by about h towards the unit tangent t (normalised)."""
    v0, v1, v2 = u[0] + h * t0, u[1] + h * t1, u[2] + h * t2
    r = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    out[0], out[1], out[2] = v0 / r, v1 / r, v2 / r


@njit(cache=True)
def push_work():
    """The push's scratch vectors (16, 3)."""
    return np.empty((16, 3))
