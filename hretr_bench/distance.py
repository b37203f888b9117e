"""The distance core: exact signed distances between the trunk's bodies and a scene's
obstacles, and their gradients with respect to the joint angles, compiled (numba).

One set of formulas for every solver that keeps clear of a scene (FABRIK's push, ``dls-qp``,
``sqp``, IPOPT's clearance rows, the restart policy), as coal's narrow phase or VAMP's
primitives are one set for their users. coal stays the judge: no answer is judged by these
distances (:mod:`hretr_bench.collision`), and ``tests/test_distance.py`` and
``results/distance_core.csv`` hold them to coal's.

**Shapes.** The robot's bodies (:func:`hretr_bench.collision.bodies`) are segments swept by
a ball (a central link or a leg: a capsule) and flat cylinders (a platform: radius R, half
thickness h, on its normal). The obstacles (:mod:`hretr_bench.scene`) are spheres (a point
swept by a ball), capsules (a segment swept by a ball), boxes, cylinders and half-spaces. A
ball's radius is subtracted after the distance between the cores, which is exact for a
distance and for a depth alike (a ball adds its radius to a shape's support function in
every direction).

**Pairs, and how each is computed** (``kind`` of :data:`PAIR_KINDS`):

* segment-point (capsule-sphere): the closest point of a segment, closed form;
* segment-segment (capsule-capsule): Ericson's closest points of two segments
  (*Real-Time Collision Detection*, 5.1.9), closed form;
* segment-box (capsule-box): the squared distance along the segment is a convex piecewise
  quadratic between the points where it crosses the box's slabs (at most six), each piece
  minimised in closed form (the approach of Geometric Tools' segment-box query); where the
  segment meets the box, the depth is the separating-axis minimum over the box's three face
  normals and the three products of the segment with its edges, which is exact for a
  segment and a box (their Minkowski sum has no other faces);
* segment-half-space and cylinder-half-space: the lowest point, closed form;
* cylinder-point (platform-sphere): the point's signed distance to the cylinder, closed
  form inside and out;
* segment-cylinder, cylinder-segment, cylinder-box and cylinder-cylinder (a capsule and a
  cylinder obstacle, a platform and a capsule, a box or a cylinder): no closed form is in
  common use; a compiled GJK (Gilbert, Johnson and Keerthi 1988, with Johnson's distance
  sub-algorithm over the simplex's faces) on the shapes' support functions, and where the
  shapes overlap the expanding polytope algorithm (EPA, van den Bergen 2001) for the depth.
  Both stop when their bounds meet to :data:`GJK_TOL_M`, and each returns its conservative
  bound: GJK its lower bound on the distance (v . w / |v|), EPA its upper bound on the depth.

Every signed distance comes with the body's witness point and the unit normal from the
body towards the obstacle, so that its gradient with respect to q is ``-normal^T J_p``, J_p
the Jacobian of the body's point at the witness (:func:`pair_gradient`): the chain's joint
axes through the points they move (the link of module k rides on the joints below it, a
platform and a leg's upper end on its module's too), and under the ``"paper"`` leg frames
the attachment points' turn with their platforms' frames A(n) (SPEC §1), differentiated
through n.

**Broad phase.** A body's bounding sphere against the obstacle's own signed distance
function (exact for every kind, a few nanoseconds) bounds the pair's distance from below,
and where that bound is within reach, the obstacle's tangent plane at its point nearest
the body's centre less the body's extent normal to it (:func:`body_bound`: tight for a
platform beside a plate, where the sphere's bound is its radius too low); :func:`sweep`
measures only the pairs whose bounds are within an activation distance.

Products are written out index by index (no BLAS), so that the answers are the same bits on
every x86-64 CPU (``docs/reproducibility.md``).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile
from hretr_bench.core import direction_frame, frames_and_points, joint_axis
from hretr_bench.geometry import LEG_ANGLES_RAD
from hretr_bench.parameters import COS_TAU, SIN_TAU

SPHERE, CAPSULE, BOX, CYLINDER, HALFSPACE = 0, 1, 2, 3, 4
KIND_CODES = {"sphere": SPHERE, "capsule": CAPSULE, "box": BOX, "cylinder": CYLINDER,
              "halfspace": HALFSPACE}  # fmt: skip
PLATFORM, LINK, LEG = 0, 1, 2  # body kinds, as collision.bodies
# how each pair is computed, by (body kind is a platform, obstacle kind): "closed" or "gjk"
PAIR_KINDS = {
    ("capsule", "sphere"): "closed", ("capsule", "capsule"): "closed",
    ("capsule", "box"): "closed", ("capsule", "cylinder"): "gjk",
    ("capsule", "halfspace"): "closed", ("platform", "sphere"): "closed",
    ("platform", "capsule"): "gjk", ("platform", "box"): "gjk",
    ("platform", "cylinder"): "gjk", ("platform", "halfspace"): "closed",
}  # fmt: skip
GJK_TOL_M = 1e-10  # GJK's and EPA's bounds meet to this [m] (coal's tolerance in the judge)
GJK_ITERATIONS = 128
EPA_FACES = 256
FAR = 1e30  # the distance of a pair the broad phase leaves out

_COS_BETA = np.cos(LEG_ANGLES_RAD)
_SIN_BETA = np.sin(LEG_ANGLES_RAD)

# A scene as the core takes it (:func:`scene_arrays`): m obstacles by kind code, centre,
# rotation (its axes in columns; a half-space's normal its z column, its offset size[0]),
# size (sphere: r; capsule, cylinder: r, length; box: the three edges) and the radius of a
# sphere about the centre that holds it (inf for a half-space).
SceneArrays = namedtuple("SceneArrays", ("kinds", "centres", "rotations", "sizes", "bound_r"))
# The robot's bodies as the core takes them (:func:`body_model`): the link and leg radii,
# the platforms' half thickness [m], the platform radii (n+1,) and the legs' attachment
# radii on each module's base and moving platforms (n,), in the robot's leg-frame model.
BodyModel = namedtuple(
    "BodyModel", ("link_r", "leg_r", "half_t", "platform_r", "r_base", "r_moving", "paper")
)
# Where the bodies of one configuration are (:func:`place`): the centres P (n+1, 3), the
# chain's frames B and F (n, 3, 3), each leg's lower and upper points (n, 3, 3) and the
# frames' offsets of them (the attachment radius times its direction), each body's
# bounding sphere (nb, 3) and (nb,), and each platform's normal (n+1, 3).
Placement = namedtuple(
    "Placement",
    ("P", "B", "F", "low", "high", "low_off", "high_off", "normals", "bound_c", "bound_r"),
)


def body_count(n: int) -> int:
    """The bodies of an n-module trunk: platform 0, then five a module."""
    return 1 + 5 * n


def scene_arrays(scene) -> SceneArrays:
    """A :class:`~hretr_bench.scene.Scene` as the core's :data:`SceneArrays` (read-only)."""
    m = len(scene)
    kinds = np.array([KIND_CODES[o.kind] for o in scene], dtype=np.int64)
    centres, rotations = np.zeros((m, 3)), np.zeros((m, 3, 3))
    sizes, bound = np.zeros((m, 3)), np.zeros(m)
    for i, o in enumerate(scene):
        if o.kind == "halfspace":
            n = np.asarray(o.normal, dtype=float)
            rotations[i] = _frame_of_normal(n)
            sizes[i, 0], bound[i] = o.offset, math.inf
            continue
        centres[i], rotations[i] = o.position, o.rotation
        sizes[i, : len(o.size)] = o.size
        s = o.size
        if o.kind == "sphere":
            bound[i] = s[0]
        elif o.kind == "capsule":
            bound[i] = s[0] + 0.5 * s[1]
        elif o.kind == "cylinder":
            bound[i] = math.hypot(s[0], 0.5 * s[1])
        else:
            bound[i] = 0.5 * math.hypot(math.hypot(s[0], s[1]), s[2])
    out = SceneArrays(kinds, centres, rotations, sizes, bound)
    for a in out:
        a.setflags(write=False)
    return out


SCENE_FIELDS = 17  # one obstacle packed (pack_scene): kind, centre, rotation, sizes, bound


def pack_scene(scene: SceneArrays) -> np.ndarray:
    """A scene's arrays as one vector (m :data:`SCENE_FIELDS`,), each obstacle its kind
    code, centre (3), rotation (9, row-major), sizes (3) and bounding radius: how the NLPs
    take a scene as parameters, so that one solver serves every scene of as many
    obstacles (:func:`unpack_scene`)."""
    m = scene.kinds.shape[0]
    out = np.empty((m, SCENE_FIELDS))
    out[:, 0] = scene.kinds
    out[:, 1:4] = scene.centres
    out[:, 4:13] = scene.rotations.reshape(m, 9)
    out[:, 13:16] = scene.sizes
    out[:, 16] = scene.bound_r
    return out.ravel()


def unpack_scene(flat) -> SceneArrays:
    """The :data:`SceneArrays` of a vector of :func:`pack_scene`."""
    rows = np.asarray(flat, dtype=float).reshape(-1, SCENE_FIELDS)
    m = rows.shape[0]
    return SceneArrays(
        np.ascontiguousarray(rows[:, 0], dtype=np.int64),
        np.ascontiguousarray(rows[:, 1:4]),
        np.ascontiguousarray(rows[:, 4:13]).reshape(m, 3, 3),
        np.ascontiguousarray(rows[:, 13:16]),
        np.ascontiguousarray(rows[:, 16]),
    )


def _frame_of_normal(n: np.ndarray) -> np.ndarray:
    """A rotation whose z column is the unit n (a half-space's frame)."""
    x = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.array([n[1] * x[2] - n[2] * x[1], n[2] * x[0] - n[0] * x[2], n[0] * x[1] - n[1] * x[0]])
    y /= math.hypot(math.hypot(y[0], y[1]), y[2])
    x = np.array([y[1] * n[2] - y[2] * n[1], y[2] * n[0] - y[0] * n[2], y[0] * n[1] - y[1] * n[0]])
    return np.stack([x, y, n], axis=1)


def body_model(robot, model) -> BodyModel:
    """The robot's bodies (``model``, a :class:`~hretr_bench.collision.CollisionModel`) as
    the core's :data:`BodyModel`."""
    from hretr_bench.urdf import platform_radii  # noqa: PLC0415

    return BodyModel(
        float(model.link_radius_m),
        float(model.leg_radius_m),
        0.5 * float(model.platform_thickness_m),
        np.array(platform_radii(robot.modules), dtype=float),
        np.array([m.r_base_m for m in robot.modules], dtype=float),
        np.array([m.r_moving_m for m in robot.modules], dtype=float),
        robot.leg_frames == "paper",
    )


# ------------------------------------------------------------------ small vector helpers
@njit(cache=True, inline="always")
def _dot(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _unit_or(v0, v1, v2, f0, f1, f2):
    """v normalised, or the fallback f where v is (nearly) zero."""
    r = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if r > 1e-300:
        return v0 / r, v1 / r, v2 / r
    return f0, f1, f2


@njit(cache=True, inline="always")
def _any_normal(d0, d1, d2):
    """A unit vector normal to d (any, for a degenerate case)."""
    if abs(d0) < 0.9 * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2):
        c = _cross(d0, d1, d2, 1.0, 0.0, 0.0)
    else:
        c = _cross(d0, d1, d2, 0.0, 1.0, 0.0)
    return _unit_or(c[0], c[1], c[2], 0.0, 0.0, 1.0)


# ------------------------------------------------------------------ obstacle point SDFs
# The hot functions index the arrays they read element by element and take points as
# tuples: an array view, or an array passed to a function that is not inlined, costs
# numba's reference counting (tens of nanoseconds) where the arithmetic costs a few.
@njit(cache=True, inline="always")
def _obstacle(scene, o):
    """Obstacle o's kind, centre, rotation (row-major 9-tuple) and sizes, as tuples."""
    C, R, S = scene.centres, scene.rotations, scene.sizes
    return (
        scene.kinds[o],
        (C[o, 0], C[o, 1], C[o, 2]),
        (R[o, 0, 0], R[o, 0, 1], R[o, 0, 2], R[o, 1, 0], R[o, 1, 1], R[o, 1, 2],
         R[o, 2, 0], R[o, 2, 1], R[o, 2, 2]),
        (S[o, 0], S[o, 1], S[o, 2]),
    )  # fmt: skip


@njit(cache=True, inline="always")
def point_sdf(scene, o, x0, x1, x2):
    """Obstacle o's signed distance function at the point x [m]: negative inside (exact
    for every kind)."""
    kind, c, R, s = _obstacle(scene, o)
    if kind == HALFSPACE:
        return R[2] * x0 + R[5] * x1 + R[8] * x2 - s[0]
    v0, v1, v2 = x0 - c[0], x1 - c[1], x2 - c[2]
    if kind == SPHERE:
        return math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) - s[0]
    l0 = R[0] * v0 + R[3] * v1 + R[6] * v2
    l1 = R[1] * v0 + R[4] * v1 + R[7] * v2
    l2 = R[2] * v0 + R[5] * v1 + R[8] * v2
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


# ------------------------------------------------------------------ closed forms
# Each pair function takes its points as 3-tuples and returns (the signed distance, the
# body's witness point (3), for a segment body the witness's parameter t along it (0 at
# a, 1 at b), the unit normal from the body towards the obstacle (3)).


@njit(cache=True, inline="always")
def _closest_on_segment(a, b, p0, p1, p2):
    """The parameter t in [0, 1] of segment a-b's point closest to p."""
    w0, w1, w2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ww = w0 * w0 + w1 * w1 + w2 * w2
    if ww <= 0.0:
        return 0.0
    t = ((p0 - a[0]) * w0 + (p1 - a[1]) * w1 + (p2 - a[2]) * w2) / ww
    return min(1.0, max(0.0, t))


@njit(cache=True)
def segment_point(a, b, p):
    """Segment a-b and the point p: their distance (>= 0), the segment's closest point."""
    t = _closest_on_segment(a, b, p[0], p[1], p[2])
    c0 = a[0] + t * (b[0] - a[0])
    c1 = a[1] + t * (b[1] - a[1])
    c2 = a[2] + t * (b[2] - a[2])
    d0, d1, d2 = p[0] - c0, p[1] - c1, p[2] - c2
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if dist > 1e-300:
        return dist, c0, c1, c2, t, d0 / dist, d1 / dist, d2 / dist
    f0, f1, f2 = _any_normal(b[0] - a[0], b[1] - a[1], b[2] - a[2])
    return dist, c0, c1, c2, t, f0, f1, f2


@njit(cache=True)
def segment_segment(a, b, c, d):
    """Segments a-b and c-d (Ericson 5.1.9): their distance (>= 0), the first one's
    closest point and its parameter."""
    d10, d11, d12 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    d20, d21, d22 = d[0] - c[0], d[1] - c[1], d[2] - c[2]
    r0, r1, r2 = a[0] - c[0], a[1] - c[1], a[2] - c[2]
    A = d10 * d10 + d11 * d11 + d12 * d12
    E = d20 * d20 + d21 * d21 + d22 * d22
    F = d20 * r0 + d21 * r1 + d22 * r2
    eps = 1e-300
    if A <= eps and E <= eps:
        s = t = 0.0
    elif A <= eps:
        s, t = 0.0, min(1.0, max(0.0, F / E))
    else:
        C = d10 * r0 + d11 * r1 + d12 * r2
        if E <= eps:
            t, s = 0.0, min(1.0, max(0.0, -C / A))
        else:
            Bv = d10 * d20 + d11 * d21 + d12 * d22
            denom = A * E - Bv * Bv
            s = min(1.0, max(0.0, (Bv * F - C * E) / denom)) if denom > 1e-18 * A * E else 0.0
            t = (Bv * s + F) / E
            if t < 0.0:
                t, s = 0.0, min(1.0, max(0.0, -C / A))
            elif t > 1.0:
                t, s = 1.0, min(1.0, max(0.0, (Bv - C) / A))
    p0, p1, p2 = a[0] + s * d10, a[1] + s * d11, a[2] + s * d12
    v0 = c[0] + t * d20 - p0
    v1 = c[1] + t * d21 - p1
    v2 = c[2] + t * d22 - p2
    dist = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if dist > 1e-300:
        return dist, p0, p1, p2, s, v0 / dist, v1 / dist, v2 / dist
    f0, f1, f2 = _cross(d10, d11, d12, d20, d21, d22)
    g0, g1, g2 = _any_normal(d10, d11, d12)
    u0, u1, u2 = _unit_or(f0, f1, f2, g0, g1, g2)
    return dist, p0, p1, p2, s, u0, u1, u2


@njit(cache=True, inline="always")
def _slab_cut(la, w, h):
    """The parameter where the line la + t w crosses the plane +h (or -h) of one slab,
    clamped to [0, 1] (0 for a line parallel to it)."""
    if w == 0.0:
        return 0.0
    return min(1.0, max(0.0, (h - la) / w))


@njit(cache=True, inline="always")
def _exchange(a, b):
    return min(a, b), max(a, b)


@njit(cache=True, inline="always")
def _sorted6(c0, c1, c2, c3, c4, c5):
    """Six numbers in increasing order (a sorting network of 12 exchanges)."""
    c0, c1 = _exchange(c0, c1)
    c2, c3 = _exchange(c2, c3)
    c4, c5 = _exchange(c4, c5)
    c0, c2 = _exchange(c0, c2)
    c3, c5 = _exchange(c3, c5)
    c1, c4 = _exchange(c1, c4)
    c0, c1 = _exchange(c0, c1)
    c2, c3 = _exchange(c2, c3)
    c4, c5 = _exchange(c4, c5)
    c1, c2 = _exchange(c1, c2)
    c3, c4 = _exchange(c3, c4)
    c2, c3 = _exchange(c2, c3)
    return c0, c1, c2, c3, c4, c5


@njit(cache=True)
def segment_box(a, b, c, R, h):
    """Segment a-b and the box (centre c, axes the columns of the row-major rotation R,
    half edges h): their signed distance (negative: the segment's depth in the box), the
    segment's witness point and its parameter, the normal.

    Apart: in the box's frame the squared distance of the segment's point at t is
    sum_i max(|p_i(t)| - h_i, 0)^2, convex and quadratic between the parameters where
    p_i(t) = +-h_i; each piece is minimised in closed form. Meeting: the separating-axis
    minimum over the box's axes and the products of the segment with them."""
    v0, v1, v2 = a[0] - c[0], a[1] - c[1], a[2] - c[2]
    u0, u1, u2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    # the segment in the box's frame: la + t w
    la0 = R[0] * v0 + R[3] * v1 + R[6] * v2
    la1 = R[1] * v0 + R[4] * v1 + R[7] * v2
    la2 = R[2] * v0 + R[5] * v1 + R[8] * v2
    w0 = R[0] * u0 + R[3] * u1 + R[6] * u2
    w1 = R[1] * u0 + R[4] * u1 + R[7] * u2
    w2 = R[2] * u0 + R[5] * u1 + R[8] * u2
    la = (la0, la1, la2)
    w = (w0, w1, w2)
    # the parameters where the segment crosses the slabs' planes, sorted: the pieces
    # between them (some empty) cover [0, 1]
    cuts = _sorted6(
        _slab_cut(la0, w0, -h[0]), _slab_cut(la0, w0, h[0]), _slab_cut(la1, w1, -h[1]),
        _slab_cut(la1, w1, h[1]), _slab_cut(la2, w2, -h[2]), _slab_cut(la2, w2, h[2]),
    )  # fmt: skip
    best, best_t = math.inf, 0.0
    for piece in range(7):
        t0 = 0.0 if piece == 0 else cuts[piece - 1]
        t1 = 1.0 if piece == 6 else cuts[piece]
        tm = 0.5 * (t0 + t1)
        qa, qb = 0.0, 0.0  # the piece's squared distance: qa t^2 + qb t + const
        outside = False
        for i in range(3):
            pm = la[i] + tm * w[i]
            if pm > h[i]:
                off = la[i] - h[i]
            elif pm < -h[i]:
                off = la[i] + h[i]
            else:
                continue
            outside = True
            qa += w[i] * w[i]
            qb += 2.0 * w[i] * off
        if not outside:  # the piece runs inside the box: they meet
            best = 0.0
            break
        t = t0
        if qa > 0.0:
            t = min(t1, max(t0, -qb / (2.0 * qa)))
        elif qb < 0.0:
            t = t1
        f = 0.0
        for i in range(3):
            e = abs(la[i] + t * w[i]) - h[i]
            if e > 0.0:
                f += e * e
        if f < best:
            best, best_t = f, t
    if best > 0.0:
        t = best_t
        p0, p1, p2 = la0 + t * w0, la1 + t * w1, la2 + t * w2
        d0 = p0 - min(h[0], max(-h[0], p0))
        d1 = p1 - min(h[1], max(-h[1], p1))
        d2 = p2 - min(h[2], max(-h[2], p2))
        dist = math.sqrt(best)
        # the normal from the segment to the box, in the world
        n0 = -(R[0] * d0 + R[1] * d1 + R[2] * d2) / dist
        n1 = -(R[3] * d0 + R[4] * d1 + R[5] * d2) / dist
        n2 = -(R[6] * d0 + R[7] * d1 + R[8] * d2) / dist
        sd = dist
    else:
        # meeting: the separating axes, the largest (least negative) separation
        m0, m1, m2 = la0 + 0.5 * w0, la1 + 0.5 * w1, la2 + 0.5 * w2
        ww = w0 * w0 + w1 * w1 + w2 * w2
        sd, b0, b1, b2, best_axis = -math.inf, 0.0, 0.0, 1.0, 0
        for axis in range(6):
            if axis < 3:
                x0 = 1.0 if axis == 0 else 0.0
                x1 = 1.0 if axis == 1 else 0.0
                x2 = 1.0 if axis == 2 else 0.0
            else:
                e0 = 1.0 if axis == 3 else 0.0
                e1 = 1.0 if axis == 4 else 0.0
                e2 = 1.0 if axis == 5 else 0.0
                x0, x1, x2 = _cross(w0, w1, w2, e0, e1, e2)
                r = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
                if r < 1e-12 * math.sqrt(ww) or r == 0.0:
                    continue
                x0, x1, x2 = x0 / r, x1 / r, x2 / r
            centre = x0 * m0 + x1 * m1 + x2 * m2
            sep = (
                abs(centre)
                - (h[0] * abs(x0) + h[1] * abs(x1) + h[2] * abs(x2))
                - 0.5 * abs(x0 * w0 + x1 * w1 + x2 * w2)
            )
            if sep > sd:
                sign = -1.0 if centre > 0.0 else 1.0  # from the segment towards the box
                sd, b0, b1, b2, best_axis = sep, sign * x0, sign * x1, sign * x2, axis
        if best_axis < 3:  # a face of the box: the segment's deepest point along it
            along = b0 * w0 + b1 * w1 + b2 * w2
            t = 0.5
            if abs(along) > 1e-12 * math.sqrt(ww):
                t = 1.0 if along > 0.0 else 0.0
        else:  # an edge of the box: the segment's point nearest to that edge's line
            i = best_axis - 3
            bb = (b0, b1, b2)
            q0 = 0.0 if i == 0 else (-h[0] if bb[0] > 0.0 else h[0])
            q1 = 0.0 if i == 1 else (-h[1] if bb[1] > 0.0 else h[1])
            q2 = 0.0 if i == 2 else (-h[2] if bb[2] > 0.0 else h[2])
            r0, r1, r2 = la0 - q0, la1 - q1, la2 - q2
            we = w[i]
            re = (r0, r1, r2)[i]
            rw = r0 * w0 + r1 * w1 + r2 * w2
            denom = ww - we * we
            t = min(1.0, max(0.0, (we * re - rw) / denom)) if denom > 1e-300 else 0.5
        n0 = R[0] * b0 + R[1] * b1 + R[2] * b2
        n1 = R[3] * b0 + R[4] * b1 + R[5] * b2
        n2 = R[6] * b0 + R[7] * b1 + R[8] * b2
    return sd, a[0] + t * u0, a[1] + t * u1, a[2] + t * u2, t, n0, n1, n2


@njit(cache=True)
def segment_halfspace(a, b, n, offset):
    """Segment a-b and the half-space n . x <= offset: the lower end's height above it."""
    da = n[0] * a[0] + n[1] * a[1] + n[2] * a[2] - offset
    db = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] - offset
    t = 0.0 if da < db else (1.0 if db < da else 0.5)
    p0 = a[0] + t * (b[0] - a[0])
    p1 = a[1] + t * (b[1] - a[1])
    p2 = a[2] + t * (b[2] - a[2])
    return min(da, db), p0, p1, p2, t, -n[0], -n[1], -n[2]


@njit(cache=True)
def cylinder_point(c, axis, radius, half, p):
    """The cylinder (centre c, unit axis, radius, half length) and the point p: the
    point's signed distance to it, the cylinder's point nearest to p (on its boundary
    where p is inside), the normal towards p (the distance's gradient at p)."""
    v0, v1, v2 = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    z = v0 * axis[0] + v1 * axis[1] + v2 * axis[2]
    r0, r1, r2 = v0 - z * axis[0], v1 - z * axis[1], v2 - z * axis[2]
    r = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if r > 1e-300:
        u0, u1, u2 = r0 / r, r1 / r, r2 / r
    else:
        u0, u1, u2 = _any_normal(axis[0], axis[1], axis[2])
    dr, dz = r - radius, abs(z) - half
    sz = 1.0 if z >= 0.0 else -1.0
    if dr <= 0.0 and dz <= 0.0:  # inside: the nearer face
        if dr > dz:
            rr, zz, n0, n1, n2 = radius, z, u0, u1, u2
        else:
            rr, zz = r, sz * half
            n0, n1, n2 = sz * axis[0], sz * axis[1], sz * axis[2]
        sd = max(dr, dz)
        w0 = c[0] + zz * axis[0] + rr * u0
        w1 = c[1] + zz * axis[1] + rr * u1
        w2 = c[2] + zz * axis[2] + rr * u2
        return sd, w0, w1, w2, 0.0, n0, n1, n2
    rr, zz = min(r, radius), max(-half, min(half, z))
    e, g = max(dr, 0.0), max(dz, 0.0)
    sd = math.sqrt(e * e + g * g)
    w0 = c[0] + zz * axis[0] + rr * u0
    w1 = c[1] + zz * axis[1] + rr * u1
    w2 = c[2] + zz * axis[2] + rr * u2
    return sd, w0, w1, w2, 0.0, (p[0] - w0) / sd, (p[1] - w1) / sd, (p[2] - w2) / sd


@njit(cache=True)
def cylinder_halfspace(c, axis, radius, half, n, offset):
    """The cylinder and the half-space n . x <= offset: its lowest point's height."""
    cos = n[0] * axis[0] + n[1] * axis[1] + n[2] * axis[2]
    r0, r1, r2 = n[0] - cos * axis[0], n[1] - cos * axis[1], n[2] - cos * axis[2]
    r = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    sz = 1.0 if cos >= 0.0 else -1.0
    p0 = c[0] - sz * half * axis[0]
    p1 = c[1] - sz * half * axis[1]
    p2 = c[2] - sz * half * axis[2]
    if r > 1e-300:
        p0, p1, p2 = p0 - radius * r0 / r, p1 - radius * r1 / r, p2 - radius * r2 / r
    d = n[0] * p0 + n[1] * p1 + n[2] * p2 - offset
    return d, p0, p1, p2, 0.0, -n[0], -n[1], -n[2]


# ------------------------------------------------------------------ GJK and EPA
# A convex core for GJK: kind, and 16 floats. Segment: a (0-2), b (3-5). Box: centre (0-2),
# axes as columns of a rotation (3-11, row-major), half edges (12-14). Cylinder: centre
# (0-2), unit axis (3-5), radius (6), half length (7).
G_SEGMENT, G_BOX, G_CYLINDER = 0, 1, 2


@njit(cache=True, inline="always")
def _support(kind, s, d0, d1, d2):
    """The shape's support point in the direction d."""
    if kind == G_SEGMENT:
        da = s[0] * d0 + s[1] * d1 + s[2] * d2
        db = s[3] * d0 + s[4] * d1 + s[5] * d2
        if db > da:
            return s[3], s[4], s[5]
        return s[0], s[1], s[2]
    if kind == G_BOX:
        p0, p1, p2 = s[0], s[1], s[2]
        for i in range(3):
            e0, e1, e2 = s[3 + i], s[6 + i], s[9 + i]
            h = s[12 + i]
            if e0 * d0 + e1 * d1 + e2 * d2 < 0.0:
                h = -h
            p0, p1, p2 = p0 + h * e0, p1 + h * e1, p2 + h * e2
        return p0, p1, p2
    a0, a1, a2 = s[3], s[4], s[5]
    z = a0 * d0 + a1 * d1 + a2 * d2
    h = s[7] if z >= 0.0 else -s[7]
    r0, r1, r2 = d0 - z * a0, d1 - z * a1, d2 - z * a2
    z = a0 * r0 + a1 * r1 + a2 * r2  # twice: the radial part normal to the axis to round-off
    r0, r1, r2 = r0 - z * a0, r1 - z * a1, r2 - z * a2
    r = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    p0, p1, p2 = s[0] + h * a0, s[1] + h * a1, s[2] + h * a2
    if r > 1e-12 * (abs(d0) + abs(d1) + abs(d2)):
        f = s[6] / r
        p0, p1, p2 = p0 + f * r0, p1 + f * r1, p2 + f * r2
    return p0, p1, p2


@njit(cache=True, inline="always")
def _affine_closest(Y, idx, k, lam):  # noqa: PLR0911 - one return a face size
    """The barycentric coordinates (into ``lam``) of the origin's projection onto the
    affine hull of the k points Y[idx[:k]]; False where that hull is degenerate. However
    thin the hull, coordinates that are all >= 0 give a point of the simplex: the caller
    keeps the nearest such point, so that round-off here can slow GJK, never mislead it."""
    if k == 1:
        lam[0] = 1.0
        return True
    i0 = idx[0]
    y0, y1, y2 = Y[i0, 0], Y[i0, 1], Y[i0, 2]
    a0, a1, a2 = Y[idx[1], 0] - y0, Y[idx[1], 1] - y1, Y[idx[1], 2] - y2
    g11 = a0 * a0 + a1 * a1 + a2 * a2
    r1 = -(a0 * y0 + a1 * y1 + a2 * y2)
    if k == 2:
        if g11 <= 1e-300:
            return False
        t = r1 / g11
        lam[0], lam[1] = 1.0 - t, t
        return True
    b0, b1, b2 = Y[idx[2], 0] - y0, Y[idx[2], 1] - y1, Y[idx[2], 2] - y2
    g12 = a0 * b0 + a1 * b1 + a2 * b2
    g22 = b0 * b0 + b1 * b1 + b2 * b2
    r2 = -(b0 * y0 + b1 * y1 + b2 * y2)
    if k == 3:
        det = g11 * g22 - g12 * g12
        if det <= 1e-30 * g11 * g22 or det <= 1e-300:
            return False
        t1 = (r1 * g22 - g12 * r2) / det
        t2 = (g11 * r2 - r1 * g12) / det
        lam[0], lam[1], lam[2] = 1.0 - t1 - t2, t1, t2
        return True
    c0, c1, c2 = Y[idx[3], 0] - y0, Y[idx[3], 1] - y1, Y[idx[3], 2] - y2
    g13 = a0 * c0 + a1 * c1 + a2 * c2
    g23 = b0 * c0 + b1 * c1 + b2 * c2
    g33 = c0 * c0 + c1 * c1 + c2 * c2
    r3 = -(c0 * y0 + c1 * y1 + c2 * y2)
    # Cramer's rule on the symmetric 3x3 normal equations
    m11 = g22 * g33 - g23 * g23
    m12 = g12 * g33 - g23 * g13
    m13 = g12 * g23 - g22 * g13
    det = g11 * m11 - g12 * m12 + g13 * m13
    if det <= 1e-30 * g11 * g22 * g33 or det <= 1e-300:
        return False
    t1 = (r1 * m11 - g12 * (r2 * g33 - g23 * r3) + g13 * (r2 * g23 - g22 * r3)) / det
    t2 = (g11 * (r2 * g33 - g23 * r3) - r1 * m12 + g13 * (g12 * r3 - r2 * g13)) / det
    t3 = (g11 * (g22 * r3 - r2 * g23) - g12 * (g12 * r3 - r2 * g13) + r1 * m13) / det
    lam[0], lam[1], lam[2], lam[3] = 1.0 - t1 - t2 - t3, t1, t2, t3
    return True


@njit(cache=True, inline="always")
def _simplex_closest(Y, SA, SB, k, v, lam_out, idx, lam, best_lam):
    """Johnson's sub-algorithm: the point v of the hull of the k simplex points Y nearest
    the origin, the simplex reduced (in place, with its support points SA and SB) to the
    smallest face holding it; returns the new size (4: the origin is inside). ``idx``,
    ``lam``, ``best_lam``: scratch (4,)."""
    best, best_mask, best_count = math.inf, 0, 5
    newest = 1 << (k - 1)  # the point just added is in the nearest face (Gilbert et al.)
    for mask in range(1, 1 << k):
        if not mask & newest:
            continue
        count = 0
        for j in range(k):
            if mask & (1 << j):
                idx[count] = j
                count += 1
        if not _affine_closest(Y, idx, count, lam):
            continue
        ok = True
        for j in range(count):
            if lam[j] < 0.0:
                ok = False
                break
        if not ok:
            continue
        x0 = x1 = x2 = 0.0
        for j in range(count):
            x0 += lam[j] * Y[idx[j], 0]
            x1 += lam[j] * Y[idx[j], 1]
            x2 += lam[j] * Y[idx[j], 2]
        r = x0 * x0 + x1 * x1 + x2 * x2
        if r < best or (r == best and count < best_count):
            best, best_mask, best_count = r, mask, count
            v[0], v[1], v[2] = x0, x1, x2
            for j in range(count):
                best_lam[j] = lam[j]
    if best_mask == 0:  # round-off left no face with the newest point: it alone
        best_mask, best_lam[0] = newest, 1.0
        for i in range(3):
            v[i] = Y[k - 1, i]
    count = 0
    for j in range(k):
        if best_mask & (1 << j):
            if count != j:
                for i in range(3):
                    Y[count, i] = Y[j, i]
                    SA[count, i] = SA[j, i]
                    SB[count, i] = SB[j, i]
            lam_out[count] = best_lam[count]
            count += 1
    return count


@njit(cache=True)
def gjk(kind_a, sa, kind_b, sb, out, nrm, simplex, weights, idx):
    """The signed distance between two convex cores (:func:`_support`'s kinds): GJK's
    lower bound on the distance where they are apart, EPA's upper bound on the depth,
    negated, where they overlap; A's witness point into ``out[1:4]`` (``out[4]``: 0) and
    the unit normal from A towards B into ``nrm``; ``simplex`` (12, 3), ``weights`` (4, 4)
    and ``idx`` (4,) its scratch (:data:`PairWork`)."""
    Y, SA, SB = simplex[0:4], simplex[4:8], simplex[8:12]
    lam, scratch, best_lam, v = weights[0], weights[1], weights[2], weights[3]
    # a first point: the supports along the centres' difference
    d0, d1, d2 = sb[0] - sa[0], sb[1] - sa[1], sb[2] - sa[2]
    if d0 * d0 + d1 * d1 + d2 * d2 == 0.0:
        d0 = 1.0
    pa = _support(kind_a, sa, d0, d1, d2)
    pb = _support(kind_b, sb, -d0, -d1, -d2)
    for i in range(3):
        SA[0, i], SB[0, i] = pa[i], pb[i]
        Y[0, i] = pa[i] - pb[i]
        v[i] = Y[0, i]
    lam[0] = 1.0
    k = 1
    lower = 0.0
    inside = False
    for _ in range(GJK_ITERATIONS):
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        vn = math.sqrt(vv)
        if vn <= 1e-14:
            inside = True
            break
        pa = _support(kind_a, sa, -v[0], -v[1], -v[2])
        pb = _support(kind_b, sb, v[0], v[1], v[2])
        w0, w1, w2 = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
        vw = v[0] * w0 + v[1] * w1 + v[2] * w2
        lower = max(lower, vw / vn)
        if vn - lower <= GJK_TOL_M:
            break
        duplicate = False
        for j in range(k):
            if Y[j, 0] == w0 and Y[j, 1] == w1 and Y[j, 2] == w2:
                duplicate = True
        if duplicate:
            break
        Y[k, 0], Y[k, 1], Y[k, 2] = w0, w1, w2
        SA[k, 0], SA[k, 1], SA[k, 2] = pa
        SB[k, 0], SB[k, 1], SB[k, 2] = pb
        k = _simplex_closest(Y, SA, SB, k + 1, v, lam, idx, scratch, best_lam)
        if k == 4:
            inside = True
            break
        if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] >= vv:  # no progress: round-off's floor
            break
    if not inside:
        p0 = p1 = p2 = 0.0
        for j in range(k):
            p0 += lam[j] * SA[j, 0]
            p1 += lam[j] * SA[j, 1]
            p2 += lam[j] * SA[j, 2]
        vn = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        out[0] = max(lower, 0.0) if lower > 0.0 else vn
        out[1], out[2], out[3], out[4] = p0, p1, p2, 0.0
        nrm[0], nrm[1], nrm[2] = -v[0] / vn, -v[1] / vn, -v[2] / vn
        return
    _epa(kind_a, sa, kind_b, sb, Y, SA, SB, k, out, nrm)


@njit(cache=True)
def _support_d(kind_a, sa, kind_b, sb, d0, d1, d2, V, VA, VB, at):
    """The Minkowski difference's support point in d into row ``at`` of V (and of A's
    and B's supports VA, VB)."""
    pa = _support(kind_a, sa, d0, d1, d2)
    pb = _support(kind_b, sb, -d0, -d1, -d2)
    for i in range(3):
        VA[at, i], VB[at, i] = pa[i], pb[i]
        V[at, i] = pa[i] - pb[i]


@njit(cache=True)
def _face(V, F, N, D, f, i, j, k):
    """Face f of the polytope: vertices i, j, k (counter-clockwise seen from outside), its
    unit outward normal and its plane's distance from the origin."""
    F[f, 0], F[f, 1], F[f, 2] = i, j, k
    e0 = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
    e1 = V[k, 0] - V[i, 0], V[k, 1] - V[i, 1], V[k, 2] - V[i, 2]
    n = _cross(e0[0], e0[1], e0[2], e1[0], e1[1], e1[2])
    r = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    if r <= 1e-300:
        N[f, 0], N[f, 1], N[f, 2] = 0.0, 0.0, 0.0
        D[f] = math.inf  # a sliver: never the nearest face
        return
    N[f, 0], N[f, 1], N[f, 2] = n[0] / r, n[1] / r, n[2] / r
    D[f] = N[f, 0] * V[i, 0] + N[f, 1] * V[i, 1] + N[f, 2] * V[i, 2]


@njit(cache=True)
def _epa(kind_a, sa, kind_b, sb, Y, SA, SB, k, out, nrm):
    """The depth of two overlapping cores by the expanding polytope algorithm, from GJK's
    simplex (blown up to a tetrahedron about the origin where GJK ended on a face)."""
    nv_max = EPA_FACES // 2 + 4
    V, VA, VB = np.empty((nv_max, 3)), np.empty((nv_max, 3)), np.empty((nv_max, 3))
    for j in range(k):
        V[j], VA[j], VB[j] = Y[j], SA[j], SB[j]
    nv = k
    # blow up to a tetrahedron
    if nv == 1:
        for axis in range(6):
            d = np.zeros(3)
            d[axis % 3] = 1.0 if axis < 3 else -1.0
            _support_d(kind_a, sa, kind_b, sb, d[0], d[1], d[2], V, VA, VB, nv)
            e0, e1, e2 = V[nv, 0] - V[0, 0], V[nv, 1] - V[0, 1], V[nv, 2] - V[0, 2]
            if e0 * e0 + e1 * e1 + e2 * e2 > 1e-24:
                nv += 1
                break
    if nv == 2:
        e = V[1, 0] - V[0, 0], V[1, 1] - V[0, 1], V[1, 2] - V[0, 2]
        n = _any_normal(e[0], e[1], e[2])
        for sign in (1.0, -1.0):
            _support_d(kind_a, sa, kind_b, sb, sign * n[0], sign * n[1], sign * n[2],
                       V, VA, VB, nv)  # fmt: skip
            c = _cross(e[0], e[1], e[2], V[nv, 0] - V[0, 0], V[nv, 1] - V[0, 1],
                       V[nv, 2] - V[0, 2])  # fmt: skip
            if c[0] * c[0] + c[1] * c[1] + c[2] * c[2] > 1e-24:
                nv += 1
                break
    if nv == 3:
        e1 = V[1, 0] - V[0, 0], V[1, 1] - V[0, 1], V[1, 2] - V[0, 2]
        e2 = V[2, 0] - V[0, 0], V[2, 1] - V[0, 1], V[2, 2] - V[0, 2]
        n = _cross(e1[0], e1[1], e1[2], e2[0], e2[1], e2[2])
        n = _unit_or(n[0], n[1], n[2], 0.0, 0.0, 1.0)
        for sign in (1.0, -1.0):
            _support_d(kind_a, sa, kind_b, sb, sign * n[0], sign * n[1], sign * n[2],
                       V, VA, VB, nv)  # fmt: skip
            h = (V[nv, 0] - V[0, 0]) * n[0] + (V[nv, 1] - V[0, 1]) * n[1] + (
                V[nv, 2] - V[0, 2]) * n[2]  # fmt: skip
            if abs(h) > 1e-12:
                nv += 1
                break
    if nv < 4:  # flat: the shapes only touch
        out[0] = 0.0
        out[1], out[2], out[3], out[4] = VA[0, 0], VA[0, 1], VA[0, 2], 0.0
        n = _any_normal(1.0, 0.0, 0.0)
        nrm[0], nrm[1], nrm[2] = n
        return
    F = np.empty((EPA_FACES, 3), dtype=np.int64)
    N, D = np.empty((EPA_FACES, 3)), np.empty(EPA_FACES)
    alive = np.zeros(EPA_FACES, dtype=np.bool_)
    # the tetrahedron's faces, each oriented away from the opposite vertex
    quads = ((0, 1, 2, 3), (0, 3, 1, 2), (0, 2, 3, 1), (1, 3, 2, 0))
    nf = 0
    for i, j, kk, opp in quads:
        _face(V, F, N, D, nf, i, j, kk)
        side = (N[nf, 0] * (V[opp, 0] - V[i, 0]) + N[nf, 1] * (V[opp, 1] - V[i, 1])
                + N[nf, 2] * (V[opp, 2] - V[i, 2]))  # fmt: skip
        if side > 0.0:
            _face(V, F, N, D, nf, i, kk, j)
        alive[nf] = True
        nf += 1
    upper = math.inf  # the least support value met: an upper bound on the depth
    best_n = np.zeros(3)
    edges = np.empty((3 * EPA_FACES, 2), dtype=np.int64)
    best = 0
    while True:
        best, dist = -1, math.inf
        for f in range(nf):
            if alive[f] and D[f] < dist:
                best, dist = f, D[f]
        if best < 0:
            break
        n0, n1, n2 = N[best, 0], N[best, 1], N[best, 2]
        if nv >= nv_max or nf + 2 * nv >= EPA_FACES:
            break
        _support_d(kind_a, sa, kind_b, sb, n0, n1, n2, V, VA, VB, nv)
        h = n0 * V[nv, 0] + n1 * V[nv, 1] + n2 * V[nv, 2]
        if h < upper:
            upper = h
            best_n[0], best_n[1], best_n[2] = n0, n1, n2
        if h - dist <= GJK_TOL_M:
            break
        # the faces the new point sees go; the horizon's edges make new faces with it
        ne = 0
        for f in range(nf):
            if not alive[f]:
                continue
            i0 = F[f, 0]
            s = (N[f, 0] * (V[nv, 0] - V[i0, 0]) + N[f, 1] * (V[nv, 1] - V[i0, 1])
                 + N[f, 2] * (V[nv, 2] - V[i0, 2]))  # fmt: skip
            if s > 1e-15:
                alive[f] = False
                for e in range(3):
                    edges[ne, 0], edges[ne, 1] = F[f, e], F[f, (e + 1) % 3]
                    ne += 1
        for e in range(ne):
            a_, b_ = edges[e, 0], edges[e, 1]
            shared = False
            for g in range(ne):
                if edges[g, 0] == b_ and edges[g, 1] == a_:
                    shared = True
                    break
            if not shared and nf < EPA_FACES:
                _face(V, F, N, D, nf, a_, b_, nv)
                alive[nf] = True
                nf += 1
        nv += 1
    f = best
    # the depth (the conservative bound), the witness on A from the nearest face
    dist = D[f]
    i, j, kk = F[f, 0], F[f, 1], F[f, 2]
    x0, x1, x2 = dist * N[f, 0], dist * N[f, 1], dist * N[f, 2]
    e1 = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
    e2 = V[kk, 0] - V[i, 0], V[kk, 1] - V[i, 1], V[kk, 2] - V[i, 2]
    r0, r1, r2 = x0 - V[i, 0], x1 - V[i, 1], x2 - V[i, 2]
    g11 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]
    g12 = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]
    g22 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]
    b1 = r0 * e1[0] + r1 * e1[1] + r2 * e1[2]
    b2 = r0 * e2[0] + r1 * e2[1] + r2 * e2[2]
    det = g11 * g22 - g12 * g12
    u = (b1 * g22 - g12 * b2) / det if det > 0.0 else 0.0
    w = (g11 * b2 - g12 * b1) / det if det > 0.0 else 0.0
    for axis in range(3):
        out[1 + axis] = (1.0 - u - w) * VA[i, axis] + u * VA[j, axis] + w * VA[kk, axis]
    out[0] = -upper
    out[4] = 0.0
    nrm[0], nrm[1], nrm[2] = best_n[0], best_n[1], best_n[2]
    # The depth's gradient is A's support point's motion along the normal (Danskin): where
    # that point is unique (a segment's end, a cylinder's rim point), it is the witness;
    # on a face (a segment or a cylinder's side along the normal) the face's point above.
    n0, n1, n2 = best_n[0], best_n[1], best_n[2]
    if kind_a == G_SEGMENT:
        w0, w1, w2 = sa[3] - sa[0], sa[4] - sa[1], sa[5] - sa[2]
        along = n0 * w0 + n1 * w1 + n2 * w2
        if abs(along) > 1e-9 * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2):
            p = _support(kind_a, sa, n0, n1, n2)
            out[1], out[2], out[3] = p
    elif kind_a == G_CYLINDER:
        z = n0 * sa[3] + n1 * sa[4] + n2 * sa[5]
        if 1e-9 < abs(z) < 1.0 - 1e-9:
            p = _support(kind_a, sa, n0, n1, n2)
            out[1], out[2], out[3] = p


# ------------------------------------------------------------------ a body and an obstacle
# Scratch of a GJK pair (:func:`gjk_pair`): GJK's answer (5,: distance, witness, t) and
# normal (3,), the two cores (16,) each, its simplex (its points and their supports,
# (12, 3)), weights and nearest point ((4, 4)) and indices (4,).
PairWork = namedtuple("PairWork", ("out", "nrm", "sa", "sb", "simplex", "weights", "index"))


@njit(cache=True)
def pair_work():
    """A :data:`PairWork`."""
    return PairWork(
        np.empty(5), np.empty(3), np.zeros(16), np.zeros(16), np.empty((12, 3)),
        np.empty((4, 4)), np.empty(4, dtype=np.int64),
    )  # fmt: skip


@njit(cache=True, inline="always")
def _obstacle_core(kind, c, R, s, sb):
    """An obstacle's core for GJK into ``sb``: a capsule's segment, a box, a cylinder."""
    if kind == CAPSULE:
        h = 0.5 * s[1]
        for i in range(3):
            sb[i] = c[i] - h * R[3 * i + 2]
            sb[3 + i] = c[i] + h * R[3 * i + 2]
        return G_SEGMENT
    if kind == BOX:
        for i in range(3):
            sb[i] = c[i]
            sb[12 + i] = 0.5 * s[i]
        for j in range(9):
            sb[3 + j] = R[j]
        return G_BOX
    for i in range(3):
        sb[i], sb[3 + i] = c[i], R[3 * i + 2]
    sb[6], sb[7] = s[0], 0.5 * s[1]
    return G_CYLINDER


# The hot loops (:func:`measure`, :func:`nlp_rows`, :func:`pair_batch`, the FABRIK push)
# choose between a pair's closed form and its GJK themselves, each with ``needs_gjk``, and
# hand the scratch to :func:`gjk_pair` alone: a function that takes the scratch (a named
# tuple of arrays) and writes through it, inlined or not, costs numba some 80 ns a call in
# reference counting, where a closed form costs 5-20 ns (measured in a compiled loop).
@njit(cache=True, inline="always")
def needs_gjk(disc, kind):
    """Whether a body (a platform with ``disc``, else a capsule) and an obstacle of kind
    ``kind`` have no closed form here: GJK's pairs (:data:`PAIR_KINDS`)."""
    if disc:
        return kind == CAPSULE or kind == BOX or kind == CYLINDER  # noqa: PLR1714 - numba
    return kind == CYLINDER


@njit(cache=True, inline="always")
def closed_pair(disc, scene, o, a, e, radius, half):
    """A pair with a closed form (not :func:`needs_gjk`): a capsule (segment a-e, 3-tuples,
    ``radius``) or with ``disc`` a platform (a cylinder: centre a, unit normal e, ``radius``,
    half thickness ``half``), and obstacle o. Returns (the signed distance, the body's
    witness point (3), for a segment the witness's parameter t along it (0 at a, 1 at e;
    0 for a platform), the unit normal from the body towards the obstacle (3))."""
    kind, c, R, s = _obstacle(scene, o)
    core = 0.0  # the obstacle's ball radius (a sphere's, a capsule's)
    if disc:
        if kind == SPHERE:
            r, core = cylinder_point(a, e, radius, half, c), s[0]
        else:
            r = cylinder_halfspace(a, e, radius, half, (R[2], R[5], R[8]), s[0])
        return (r[0] - core, r[1], r[2], r[3], r[4], r[5], r[6], r[7])
    if kind == SPHERE:
        r, core = segment_point(a, e, c), s[0]
    elif kind == CAPSULE:
        h = 0.5 * s[1]
        e0 = (c[0] - h * R[2], c[1] - h * R[5], c[2] - h * R[8])
        e1 = (c[0] + h * R[2], c[1] + h * R[5], c[2] + h * R[8])
        r, core = segment_segment(a, e, e0, e1), s[0]
    elif kind == BOX:
        r = segment_box(a, e, c, R, (0.5 * s[0], 0.5 * s[1], 0.5 * s[2]))
    else:
        r = segment_halfspace(a, e, (R[2], R[5], R[8]), s[0])
    return (r[0] - core - radius, r[1], r[2], r[3], r[4], r[5], r[6], r[7])


@njit(cache=True)
def gjk_pair(disc, scene, o, a, e, radius, half, work):
    """A pair without a closed form (:func:`needs_gjk`), as :func:`closed_pair` answers
    (``work`` a :data:`PairWork`): GJK, and EPA in overlap, on the two cores; a ball's
    radius (the capsule body's, a capsule obstacle's) subtracted after."""
    kind, c, R, s = _obstacle(scene, o)
    sa = work.sa
    for i in range(3):
        sa[i], sa[3 + i] = a[i], e[i]
    if disc:
        sa[6], sa[7] = radius, half
    kind_b = _obstacle_core(kind, c, R, s, work.sb)
    out, nrm = work.out, work.nrm
    kind_a = G_CYLINDER if disc else G_SEGMENT
    gjk(kind_a, sa, kind_b, work.sb, out, nrm, work.simplex, work.weights, work.index)
    d = out[0] - (s[0] if kind == CAPSULE else 0.0)
    if disc:
        return d, out[1], out[2], out[3], 0.0, nrm[0], nrm[1], nrm[2]
    t = _closest_on_segment(a, e, out[1], out[2], out[3])
    return d - radius, out[1], out[2], out[3], t, nrm[0], nrm[1], nrm[2]


@njit(cache=True)
def body_obstacle(disc, scene, o, a, e, radius, half, work):
    """One body and obstacle o, by :func:`closed_pair` or :func:`gjk_pair`, for a caller
    off the hot loops (a test, a single pair): their answer."""
    if needs_gjk(disc, scene.kinds[o]):
        return gjk_pair(disc, scene, o, a, e, radius, half, work)
    return closed_pair(disc, scene, o, a, e, radius, half)


# ------------------------------------------------------------------ the trunk's bodies
@njit(cache=True)
def placement_work(n):
    """A :data:`Placement` for an n-module trunk."""
    nb = 1 + 5 * n
    return Placement(
        np.empty((n + 1, 3)), np.empty((n, 3, 3)), np.empty((n, 3, 3)),
        np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n, 3, 3)),
        np.empty((n + 1, 3)), np.empty((nb, 3)), np.empty(nb),
    )  # fmt: skip


@njit(cache=True, inline="always")
def _frame_point(n0, n1, n2, c, s, cb, sb):
    """The paper's platform frame A(n) (:func:`hretr_bench.core.direction_frame`) turned
    by the twist tau (c, s its cosine and sine) applied to (cos beta, sin beta, 0): the
    attachment direction A(n) Rz(tau) u_beta."""
    A = direction_frame(n0, n1, n2)
    u0, u1 = c * cb - s * sb, s * cb + c * sb
    return A[0] * u0 + A[1] * u1, A[3] * u0 + A[4] * u1, A[6] * u0 + A[7] * u1


@njit(cache=True)
def place(q, arrays, bodies, pl):
    """The trunk's bodies at q into ``pl`` (:data:`Placement`): the chain (Eq. 1-3), the
    platforms' normals, each leg's points (Eq. 4) in the robot's leg-frame model and each
    body's bounding sphere, in the order of :func:`hretr_bench.collision.bodies`."""
    P, B, F = pl.P, pl.B, pl.F
    frames_and_points(q, arrays, B, F, P)
    n = B.shape[0]
    normals = pl.normals
    normals[0, 0], normals[0, 1], normals[0, 2] = 0.0, 0.0, 1.0
    for k in range(n):
        for i in range(3):
            normals[k + 1, i] = F[k, i, 2]
    for k in range(n):
        rb, rm = bodies.r_base[k], bodies.r_moving[k]
        c_tau, s_tau = arrays.params[k, COS_TAU], arrays.params[k, SIN_TAU]
        for leg in range(3):
            cb, sb = _COS_BETA[leg], _SIN_BETA[leg]
            if bodies.paper:
                lo = _frame_point(normals[k, 0], normals[k, 1], normals[k, 2], c_tau, s_tau, cb, sb)
                hi = _frame_point(normals[k + 1, 0], normals[k + 1, 1], normals[k + 1, 2],
                                  c_tau, s_tau, cb, sb)  # fmt: skip
            else:
                lo = (B[k, 0, 0] * cb + B[k, 0, 1] * sb, B[k, 1, 0] * cb + B[k, 1, 1] * sb,
                      B[k, 2, 0] * cb + B[k, 2, 1] * sb)  # fmt: skip
                hi = (F[k, 0, 0] * cb + F[k, 0, 1] * sb, F[k, 1, 0] * cb + F[k, 1, 1] * sb,
                      F[k, 2, 0] * cb + F[k, 2, 1] * sb)  # fmt: skip
            for i in range(3):
                pl.low_off[k, leg, i] = rb * lo[i]
                pl.high_off[k, leg, i] = rm * hi[i]
                pl.low[k, leg, i] = P[k, i] + rb * lo[i]
                pl.high[k, leg, i] = P[k + 1, i] + rm * hi[i]
    # bounding spheres: platform 0, then each module's link, legs and platform
    c, r = pl.bound_c, pl.bound_r
    half = bodies.half_t
    for i in range(3):
        c[0, i] = 0.0
    r[0] = math.sqrt(bodies.platform_r[0] ** 2 + half * half)
    for k in range(n):
        at = 1 + 5 * k
        for i in range(3):
            c[at, i] = 0.5 * (P[k, i] + P[k + 1, i])
        r[at] = 0.5 * arrays.link_lengths[k] + bodies.link_r
        for leg in range(3):
            e0 = pl.high[k, leg, 0] - pl.low[k, leg, 0]
            e1 = pl.high[k, leg, 1] - pl.low[k, leg, 1]
            e2 = pl.high[k, leg, 2] - pl.low[k, leg, 2]
            for i in range(3):
                c[at + 1 + leg, i] = 0.5 * (pl.low[k, leg, i] + pl.high[k, leg, i])
            r[at + 1 + leg] = 0.5 * math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) + bodies.leg_r
        for i in range(3):
            c[at + 4, i] = P[k + 1, i]
        r[at + 4] = math.sqrt(bodies.platform_r[k + 1] ** 2 + half * half)


@njit(cache=True, inline="always")
def _row(A, k):
    return A[k, 0], A[k, 1], A[k, 2]


@njit(cache=True, inline="always")
def _row3(A, k, i):
    return A[k, i, 0], A[k, i, 1], A[k, i, 2]


@njit(cache=True, inline="always")
def body_shape(pl, bodies, b):
    """Body b of the placement (the order of :func:`hretr_bench.collision.bodies`) as the
    pair functions take it: (whether it is a platform, its segment's ends or its centre
    and normal (3-tuples), its radius)."""
    k, j = (b - 1) // 5, (b - 1) % 5
    if b == 0 or j == 4:  # a platform: its centre and normal
        at = 0 if b == 0 else k + 1
        return True, _row(pl.P, at), _row(pl.normals, at), bodies.platform_r[at]
    if j == 0:  # a link
        return False, _row(pl.P, k), _row(pl.P, k + 1), bodies.link_r
    return False, _row3(pl.low, k, j - 1), _row3(pl.high, k, j - 1), bodies.leg_r


@njit(cache=True, inline="always")
def _moment(a, o, p0, p1, p2, n0, n1, n2):
    """-n . (a x (p - o)): the change of a distance whose normal is n when the joint of
    axis a (3-tuple) through o (3-tuple: its module's centre above it) turns the point p.
    Tuples, not the placement: an inlined function handed a named tuple of arrays costs
    numba a reference count of each of its arrays a call (some 150 ns for a placement)."""
    c0, c1, c2 = _cross(a[0], a[1], a[2], p0 - o[0], p1 - o[1], p2 - o[2])
    return -(n0 * c0 + n1 * c1 + n2 * c2)


@njit(cache=True, inline="always")
def _paper_turn(a, normal, off, n0, n1, n2):
    """-n . (d off / d q_j) beyond the rigid turn, for an attachment offset ``off`` of the
    ``"paper"`` frame A(normal) of a platform that joint j turns (3-tuples): the frame
    follows its normal, dn = axis_j x normal, through A's two angles (alpha = atan2(n_x,
    n_z), gamma = -asin n_y), d off = (e_y x off) d alpha + (Ry(alpha) e_x x off) d gamma;
    the rigid turn axis_j x off is taken off (it is counted with the point); a: the
    joint's axis (3-tuple)."""
    a0, a1, a2 = a
    m0, m1, m2 = normal[0], normal[1], normal[2]
    dn0, dn1, dn2 = _cross(a0, a1, a2, m0, m1, m2)
    rho2 = m0 * m0 + m2 * m2
    rho = math.sqrt(rho2)
    d_alpha = (m2 * dn0 - m0 * dn2) / rho2
    d_gamma = -dn1 / rho
    s0, s1, s2 = off[0], off[1], off[2]
    y0, y1, y2 = _cross(0.0, 1.0, 0.0, s0, s1, s2)
    g0, g1, g2 = _cross(m2 / rho, 0.0, -m0 / rho, s0, s1, s2)
    r0, r1, r2 = _cross(a0, a1, a2, s0, s1, s2)
    d0 = y0 * d_alpha + g0 * d_gamma - r0
    d1 = y1 * d_alpha + g1 * d_gamma - r1
    d2 = y2 * d_alpha + g2 * d_gamma - r2
    return -(n0 * d0 + n1 * d1 + n2 * d2)


@njit(cache=True, inline="always")
def pair_gradient(pl, bodies, b, r, row):
    """The gradient with respect to q (into ``row``, (2n,)) of the distance of body b's
    pair whose answer (:func:`closed_pair`'s tuple) is r: -normal . J_p at its witness
    point p, J_p the point's Jacobian through the joints below it."""
    n0, n1, n2 = r[5], r[6], r[7]
    for jnt in range(row.shape[0]):
        row[jnt] = 0.0
    if b == 0:
        return
    B, F, P = pl.B, pl.F, pl.P
    k, j = (b - 1) // 5, (b - 1) % 5
    p0, p1, p2 = r[1], r[2], r[3]
    if j == 0 or j == 4:  # noqa: PLR1714 - numba: a link (below module k's joints) or platform k+1
        for jnt in range(2 * k if j == 0 else 2 * k + 2):
            a, o = joint_axis(B, F, jnt), _row(P, jnt // 2 + 1)
            row[jnt] = _moment(a, o, p0, p1, p2, n0, n1, n2)
        return
    leg = j - 1
    t = r[4]
    lo, hi = _row3(pl.low, k, leg), _row3(pl.high, k, leg)
    paper = bodies.paper
    if paper:
        top, below = _row(pl.normals, k + 1), _row(pl.normals, k)
        top_off, low_off = _row3(pl.high_off, k, leg), _row3(pl.low_off, k, leg)
    else:
        top = below = top_off = low_off = (0.0, 0.0, 0.0)
    for jnt in range(2 * k + 2):
        a, o = joint_axis(B, F, jnt), _row(P, jnt // 2 + 1)
        g = t * _moment(a, o, hi[0], hi[1], hi[2], n0, n1, n2)
        if paper:
            g += t * _paper_turn(a, top, top_off, n0, n1, n2)
        if jnt < 2 * k:
            g += (1.0 - t) * _moment(a, o, lo[0], lo[1], lo[2], n0, n1, n2)
            if paper:
                g += (1.0 - t) * _paper_turn(a, below, low_off, n0, n1, n2)
        row[jnt] = g


@njit(cache=True, inline="always")
def lower_bound(pl, b, scene, o):
    """A lower bound on body b's distance from obstacle o: the obstacle's signed distance
    at the body's bounding-sphere centre, less its radius (the broad phase)."""
    C = pl.bound_c
    return point_sdf(scene, o, C[b, 0], C[b, 1], C[b, 2]) - pl.bound_r[b]


@njit(cache=True, inline="always")
def _nearest_direction(scene, o, x0, x1, x2):
    """Obstacle o's signed distance at the point x and, where x is outside, the unit
    direction from the obstacle's point nearest x towards x (the obstacle's outward normal
    there, so that the obstacle lies behind the plane through that point normal to it);
    (0, 0, 0) where x is inside or on it."""
    kind, c, R, s = _obstacle(scene, o)
    if kind == HALFSPACE:
        return R[2] * x0 + R[5] * x1 + R[8] * x2 - s[0], R[2], R[5], R[8]
    v0, v1, v2 = x0 - c[0], x1 - c[1], x2 - c[2]
    if kind == SPHERE:
        r = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if r <= s[0] or r <= 0.0:
            return r - s[0], 0.0, 0.0, 0.0
        return r - s[0], v0 / r, v1 / r, v2 / r
    l0 = R[0] * v0 + R[3] * v1 + R[6] * v2
    l1 = R[1] * v0 + R[4] * v1 + R[7] * v2
    l2 = R[2] * v0 + R[5] * v1 + R[8] * v2
    inner = 0.0  # the obstacle's ball radius about its core (a capsule's)
    if kind == CAPSULE:  # from the axis segment
        h = 0.5 * s[1]
        d0, d1, d2 = l0, l1, l2 - min(h, max(-h, l2))
        inner = s[0]
    elif kind == BOX:
        h0, h1, h2 = 0.5 * s[0], 0.5 * s[1], 0.5 * s[2]
        d0 = l0 - min(h0, max(-h0, l0))
        d1 = l1 - min(h1, max(-h1, l1))
        d2 = l2 - min(h2, max(-h2, l2))
    else:  # a cylinder: the radial and the axial excess
        rho = math.sqrt(l0 * l0 + l1 * l1)
        f = max(rho - s[0], 0.0) / rho if rho > 0.0 else 0.0
        d0, d1 = l0 * f, l1 * f
        h = 0.5 * s[1]
        d2 = l2 - min(h, max(-h, l2))
    r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if r <= inner or r <= 0.0:
        return point_sdf(scene, o, x0, x1, x2), 0.0, 0.0, 0.0
    d0, d1, d2 = d0 / r, d1 / r, d2 / r
    return (
        r - inner,
        R[0] * d0 + R[1] * d1 + R[2] * d2,
        R[3] * d0 + R[4] * d1 + R[5] * d2,
        R[6] * d0 + R[7] * d1 + R[8] * d2,
    )


@njit(cache=True, inline="always")
def body_bound(scene, o, disc, a, e, radius, half):
    """A lower bound on the distance between obstacle o and a body (:func:`closed_pair`'s
    shapes), tighter than the bounding sphere's for a flat platform or a long leg: the
    obstacle lies behind its tangent plane at its point nearest the body's centre x (its
    normal u there, outward), so that no point of the body is nearer to it than the plane's
    distance from x less the body's extent along u (a platform's R |u x n| + h |u . n|, a
    capsule's half its segment along u and its radius). Where x is inside the obstacle,
    the bounding sphere's bound (its signed distance at x less the body's radius)."""
    if disc:
        x0, x1, x2 = a
    else:
        x0, x1, x2 = 0.5 * (a[0] + e[0]), 0.5 * (a[1] + e[1]), 0.5 * (a[2] + e[2])
    sdf, u0, u1, u2 = _nearest_direction(scene, o, x0, x1, x2)
    inside = u0 == 0.0 and u1 == 0.0 and u2 == 0.0
    if disc:
        if inside:
            return sdf - math.sqrt(radius * radius + half * half)
        z = abs(u0 * e[0] + u1 * e[1] + u2 * e[2])
        return sdf - radius * math.sqrt(max(1.0 - z * z, 0.0)) - half * z
    w0, w1, w2 = e[0] - a[0], e[1] - a[1], e[2] - a[2]
    if inside:
        return sdf - 0.5 * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2) - radius
    return sdf - 0.5 * abs(u0 * w0 + u1 * w1 + u2 * w2) - radius


@njit(cache=True, inline="always")
def costly(disc, kind):
    """Whether a pair costs well above :func:`body_bound` (some 10 ns): GJK's pairs and a
    capsule's box (150-200 ns and more), not the other closed forms (5-20 ns). Callers
    test it before they call ``body_bound`` (``costly(...) and body_bound(...) > reach``):
    a helper that takes the scene and calls both costs the scene's reference counts for
    every pair, cheap or not."""
    return kind == BOX or needs_gjk(disc, kind)


# ------------------------------------------------------------------ a whole configuration
@njit(cache=True)
def measure(pl, bodies, scene, activation, work, pairs, D, G):
    """The pairs of the placed configuration ``pl`` that the broad phase
    (:func:`lower_bound`) and then their signed distance put within ``activation`` [m]:
    each pair's body and obstacle in order (body by body, obstacle by obstacle) into
    ``pairs`` (cap, 2), its distance into D (cap,) and, where G has rows (cap, 2n; else
    (0, 2n)), its gradient into G, at most cap of them (size them bodies times obstacles).
    With ``activation`` inf, every pair, pair (b, o) at b m + o. Returns (how many were
    written, the smallest distance measured: FAR where none was)."""
    nb, m = pl.bound_r.shape[0], scene.kinds.shape[0]
    grads = G.shape[0] > 0
    cap = D.shape[0]
    count, best = 0, FAR
    half = bodies.half_t
    for b in range(nb):
        for o in range(m):
            if lower_bound(pl, b, scene, o) > activation:
                continue
            disc, a, e, radius = body_shape(pl, bodies, b)
            if costly(disc, scene.kinds[o]) and body_bound(
                scene, o, disc, a, e, radius, half
            ) > activation:  # fmt: skip
                continue
            if needs_gjk(disc, scene.kinds[o]):
                r = gjk_pair(disc, scene, o, a, e, radius, half, work)
            else:
                r = closed_pair(disc, scene, o, a, e, radius, half)
            d = r[0]
            best = min(best, d)
            if d > activation or count >= cap:
                continue
            pairs[count, 0], pairs[count, 1] = b, o
            D[count] = d
            if grads:
                pair_gradient(pl, bodies, b, r, G[count])
            count += 1
    return count, best


@njit(cache=True)
def sweep(q, arrays, bodies, scene, activation, pl, work, pairs, D, G):
    """Every (body, obstacle) pair of q nearer than ``activation`` [m], the others left
    out unmeasured by the broad phase (:func:`measure`): returns (their count, the
    smallest distance measured)."""
    place(q, arrays, bodies, pl)
    return measure(pl, bodies, scene, activation, work, pairs, D, G)


@njit(cache=True)
def all_pairs(q, arrays, bodies, scene, pl, work, D, G):
    """Every (body, obstacle) pair's signed distance of q into ``D`` (nb m,: body b,
    obstacle o at b m + o) and, where G has rows ((nb m, 2n); else (0, 2n)), its gradient:
    :func:`sweep` with no activation."""
    pairs = np.empty((D.shape[0], 2), dtype=np.int64)
    sweep(q, arrays, bodies, scene, math.inf, pl, work, pairs, D, G)


@njit(cache=True)
def nlp_rows(q, arrays, bodies, scene, far, pl, work, D, G):
    """Every (body, obstacle) pair of q as an NLP's clearance row, into ``D`` (nb m,: body b,
    obstacle o at b m + o) and, where G has rows ((nb m, 2n)), its gradient: the exact
    signed distance for the pairs the broad phase puts within ``far`` [m], the broad
    phase's bound (a lower bound: conservative; for a costly pair the larger of the
    bounding sphere's and :func:`body_bound`) with no gradient for the others, so that a
    pair out of reach costs a few nanoseconds and never binds."""
    place(q, arrays, bodies, pl)
    nb, m = pl.bound_r.shape[0], scene.kinds.shape[0]
    grads = G.shape[0] > 0
    half = bodies.half_t
    for b in range(nb):
        for o in range(m):
            at = b * m + o
            bound = lower_bound(pl, b, scene, o)
            if bound <= far:
                disc, a, e, radius = body_shape(pl, bodies, b)
                if costly(disc, scene.kinds[o]):
                    bound = max(bound, body_bound(scene, o, disc, a, e, radius, half))
            if bound > far:
                D[at] = bound
                if grads:
                    G[at, :] = 0.0
                continue
            if needs_gjk(disc, scene.kinds[o]):
                r = gjk_pair(disc, scene, o, a, e, radius, half, work)
            else:
                r = closed_pair(disc, scene, o, a, e, radius, half)
            D[at] = r[0]
            if grads:
                pair_gradient(pl, bodies, b, r, G[at])


@njit(cache=True)
def pair_batch(platform, A, radius, scene, out):
    """N body-obstacle pairs, pair i body i against obstacle i of ``scene`` (N
    obstacles): a capsule's segment (A[i, :3] to A[i, 3:6]) of ``radius[i]``, or with
    ``platform`` a platform (centre A[i, :3], unit normal A[i, 3:6], radius ``radius[i]``,
    half thickness A[i, 6]); their signed distances into ``out`` (N,) (the benchmark's
    loop, ``results/distance_core.csv``)."""
    work = pair_work()
    for i in range(out.shape[0]):
        p, e = (A[i, 0], A[i, 1], A[i, 2]), (A[i, 3], A[i, 4], A[i, 5])
        half = A[i, 6] if platform else 0.0
        if needs_gjk(platform, scene.kinds[i]):
            out[i] = gjk_pair(platform, scene, i, p, e, radius[i], half, work)[0]
        else:
            out[i] = closed_pair(platform, scene, i, p, e, radius[i], half)[0]


@njit(cache=True)
def sweep_many(Q, arrays, bodies, scene, activation, exact, out):
    """For each configuration of Q (N, 2n), the smallest signed distance of any pair into
    ``out`` (N,): with ``exact`` every pair measured (as coal's ``computeDistances``),
    else the pairs the broad phase keeps within ``activation`` (FAR where none is). The
    benchmark's loop (``results/distance_core.csv``), whole sweeps without a call each."""
    n = arrays.link_lengths.shape[0]
    pl, work = placement_work(n), pair_work()
    nb, m = 1 + 5 * n, scene.kinds.shape[0]
    D = np.empty(nb * m)
    G = np.empty((0, 2 * n))
    pairs = np.empty((nb * m, 2), dtype=np.int64)
    reach = math.inf if exact else activation
    for i in range(Q.shape[0]):
        out[i] = sweep(Q[i], arrays, bodies, scene, reach, pl, work, pairs, D, G)[1]


class SceneCore:
    """The core for one robot and one scene, as the solvers call it from Python: the
    compiled arrays and the work arrays made once (``Clearance.core(robot)`` keeps one per
    robot), so that a call allocates nothing but what it returns.

    Attributes:
        robot: The robot.
        safety_m: The clearance every body keeps [m] (the scene's collision model).
        bodies, scene: The core's :data:`BodyModel` and :data:`SceneArrays`.
        n_pairs: Bodies times obstacles.
    """

    def __init__(self, robot, scene, model) -> None:
        self.robot, self.safety_m = robot, float(model.safety_m)
        self.bodies, self.scene = body_model(robot, model), scene_arrays(scene)
        n, nq = robot.n_modules, robot.nq
        self.n_pairs = body_count(n) * len(scene)
        self._pl, self._work = placement_work(n), pair_work()
        self._pairs = np.empty((self.n_pairs, 2), dtype=np.int64)
        self._D, self._G = np.empty(self.n_pairs), np.empty((self.n_pairs, nq))
        self._none = np.empty((0, nq))

    def near(self, q, activation: float, gradients: bool = True):
        """The pairs of q within ``activation`` [m] (the broad phase leaves out the
        others): (pairs (m, 2) body and obstacle indices, their signed distances (m,),
        their gradients in q (m, 2n) or None, the smallest distance measured: FAR where
        none was). The arrays are copies."""
        G = self._G if gradients else self._none
        count, least = sweep(
            np.asarray(q, dtype=float), self.robot.arrays, self.bodies, self.scene,
            float(activation), self._pl, self._work, self._pairs, self._D, G,
        )  # fmt: skip
        grads = self._G[:count].copy() if gradients else None
        return self._pairs[:count].copy(), self._D[:count].copy(), grads, float(least)

    def least(self, q, within: float) -> float:
        """The smallest signed distance of q's pairs [m] where one is within ``within``;
        otherwise a value above ``within`` (FAR where the broad phase keeps none)."""
        return sweep(
            np.asarray(q, dtype=float), self.robot.arrays, self.bodies, self.scene,
            float(within), self._pl, self._work, self._pairs, self._D, self._none,
        )[1]  # fmt: skip

    def every(self, q, gradients: bool = True):
        """Every pair's signed distance of q, (bodies, obstacles), and with ``gradients``
        their gradients (bodies, obstacles, 2n): no broad phase (copies)."""
        G = self._G if gradients else self._none
        all_pairs(np.asarray(q, dtype=float), self.robot.arrays, self.bodies, self.scene,
                  self._pl, self._work, self._D, G)  # fmt: skip
        nb, m = body_count(self.robot.n_modules), self.scene.kinds.shape[0]
        D = self._D.reshape(nb, m).copy()
        return (D, self._G.reshape(nb, m, -1).copy()) if gradients else (D, None)
