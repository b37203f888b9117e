"""The distance core against coal, measured in one run: ``results/distance_core.csv`` and a
section of ``results/perf.md`` (the perf experiment runs it, :func:`measure`).

**Pairs.** For each body kind (a link or leg capsule: a segment of radius 5-30 mm, 0-0.2 m
long; a platform: a 1 cm thick cylinder of radius 5-20 cm) against each obstacle kind
(sphere, capsule, box, cylinder, half-space, of random sizes and poses within 0.15 m of the
origin), random pairs are drawn until ``n_pairs`` lie apart or overlap by at most 1 cm, the
range a solver works in (a start in collision overlaps by centimetres; the safety distance
is 5 mm). Each pair's signed distance is the core's (:func:`hretr_bench.distance.pair_batch`)
and coal's (``coal.distance``, GJK and EPA to 1e-10 m, as the judge's); ``max_abs_error_m``
is the largest |core - coal|, ``max_optimistic_m`` the largest core - coal clipped at 0 (the
core nearer to freedom than coal). The times are per pair, the core's in its compiled loop
over all the pairs, coal's in Pinocchio's ``computeDistances`` over the first 2,000 pairs,
100 a ``GeometryModel`` (C++ throughout, no Python a pair). The row of a kind is every pair
measured (the timed set); the same pairs apart and in overlap (to 1 cm) are rows of their
own, and pairs overlapping by more than 1 cm a fourth. In overlap coal's EPA depths against
a cylinder are not exact: a sphere centred in a 1 cm platform gets a depth beyond its
radius and the half thickness together (tests/test_distance.py), and a platform 6.7 mm
into a box, which a translation of 6.74 mm separates (the smallest over 4,000 directions,
each bisected by coal's own distance), gets 9.1 mm; there the error is coal's as much as
the core's, and the core's smaller depth the truer one.

**Full body.** For each scene family of the obstacles experiment, ``n_configs`` admissible
configurations near its witnesses against its scenes: every pair of all 31 bodies, per pair,
the core's whole sweep (:func:`hretr_bench.distance.sweep_many`: the bodies placed, every
pair exact) and with its broad phase (the pairs within 5 cm of the safety distance, as the
solvers ask), against ``computeDistances`` over the judge's ``GeometryModel`` (its
placements set beforehand, not timed); their error is over the pairs apart.
"""

from __future__ import annotations

import time

import coal
import numpy as np
import pandas as pd
import pinocchio as pin

from hretr_bench import distance as dc
from hretr_bench import geometry as geo
from hretr_bench.collision import CollisionModel, clearance_of, obstacle_shape, with_scene
from hretr_bench.limits import State
from hretr_bench.robot import Robot
from hretr_bench.scene import Obstacle

KINDS = ("sphere", "capsule", "box", "cylinder", "halfspace")
BODIES = ("capsule", "platform")
OVERLAP_M = 0.01  # the deepest overlap of the headline rows
COAL_TIMED = 2000  # pairs coal is timed on
COAL_CHUNK = 100  # pairs a GeometryModel of those
GJK_TOLERANCE = 1e-10
HALF_T = 0.005
MODEL_SAFETY = CollisionModel().safety_m


def _rotations(rng, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def _obstacles(kind: str, rng, n: int) -> list[Obstacle]:
    centres = rng.uniform(-0.15, 0.15, (n, 3))
    R = _rotations(rng, n)
    if kind == "sphere":
        radii = rng.uniform(0.02, 0.1, n)
        return [Obstacle.sphere(radii[i], centres[i]) for i in range(n)]
    if kind in ("capsule", "cylinder"):
        radii = rng.uniform(0.02, 0.08 if kind == "capsule" else 0.1, n)
        lengths = rng.uniform(0.05, 0.3, n)
        make = Obstacle.capsule if kind == "capsule" else Obstacle.cylinder
        return [make(radii[i], lengths[i], centres[i], R[i]) for i in range(n)]
    if kind == "box":
        sizes = rng.uniform(0.02, 0.4, (n, 3))
        return [Obstacle.box(sizes[i], centres[i], R[i]) for i in range(n)]
    normals, offsets = rng.normal(size=(n, 3)), rng.uniform(-0.3, -0.05, n)
    return [Obstacle.halfspace(normals[i], offsets[i]) for i in range(n)]


def _bodies(body: str, rng, n: int):
    """n random bodies: the core's rows (N, 7) and radii, and coal's shapes and poses."""
    A, radius, shapes = np.zeros((n, 7)), np.zeros(n), []
    for i in range(n):
        if body == "capsule":
            a = rng.uniform(-0.25, 0.25, 3)
            b = a + rng.normal(size=3) * 0.1
            r = rng.uniform(0.005, 0.03)
            A[i, :3], A[i, 3:6], radius[i] = a, b, r
            length = np.linalg.norm(b - a)
            frame = geo.normal_frames((b - a) / length)  # its z axis along the segment
            shapes.append((coal.Capsule(r, length), pin.SE3(frame, (a + b) / 2)))
        else:
            c = rng.uniform(-0.25, 0.25, 3)
            n_ = rng.normal(size=3)
            n_ /= np.linalg.norm(n_)
            r = rng.uniform(0.05, 0.2)
            A[i, :3], A[i, 3:6], A[i, 6], radius[i] = c, n_, HALF_T, r
            shapes.append((coal.Cylinder(r, 2 * HALF_T), pin.SE3(geo.normal_frames(n_), c)))
    return A, radius, shapes


def _request() -> coal.DistanceRequest:
    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = GJK_TOLERANCE
    request.gjk_max_iterations = request.epa_max_iterations = 1000
    return request


def _coal_times(shapes, obstacles) -> float:
    """Seconds a pair of coal's computeDistances over the pairs, :data:`COAL_CHUNK` pairs
    a GeometryModel (adding an object to one grows faster than linearly in its objects)."""
    total = 0.0
    for lo in range(0, len(shapes), COAL_CHUNK):
        total += _coal_chunk(shapes[lo : lo + COAL_CHUNK], obstacles[lo : lo + COAL_CHUNK])
    return total / len(shapes)


def _coal_chunk(shapes, obstacles) -> float:
    """Seconds of one computeDistances over the pairs in one GeometryModel (once to load)."""
    model = pin.GeometryModel()
    for i, ((shape, pose), o) in enumerate(zip(shapes, obstacles, strict=True)):
        other, where = obstacle_shape(o)
        a = model.addGeometryObject(pin.GeometryObject(f"b{i}", 0, pose, shape))
        b = model.addGeometryObject(pin.GeometryObject(f"o{i}", 0, where, other))
        model.addCollisionPair(pin.CollisionPair(a, b))
    data = pin.GeometryData(model)
    for request in data.distanceRequests:
        request.gjk_tolerance = request.epa_tolerance = GJK_TOLERANCE
        request.gjk_max_iterations = request.epa_max_iterations = 1000
    world = pin.Model()
    pin.updateGeometryPlacements(world, world.createData(), model, data, np.zeros(0))
    pin.computeDistances(model, data)
    start = time.perf_counter()
    pin.computeDistances(model, data)
    return time.perf_counter() - start


def _kind_rows(body: str, kind: str, n_pairs: int, rng) -> list[dict]:
    request = _request()
    kept = {"near": [], "deep": []}
    shapes_kept, obstacles_kept, A_kept, r_kept = [], [], [], []
    while len(kept["near"]) < n_pairs:
        n = 2 * (n_pairs - len(kept["near"])) + 100
        obstacles = _obstacles(kind, rng, n)
        A, radius, shapes = _bodies(body, rng, n)
        core = np.empty(n)
        dc.pair_batch(body == "platform", A, radius, dc.scene_arrays(obstacles), core)
        for i in range(n):
            other, where = obstacle_shape(obstacles[i])
            shape, pose = shapes[i]
            d = coal.distance(
                shape, coal.Transform3s(pose.rotation, pose.translation), other,
                coal.Transform3s(where.rotation, where.translation), request,
                coal.DistanceResult(),
            )  # fmt: skip
            if d < -1e3:  # coal's EPA failed: no reference
                continue
            if d >= -OVERLAP_M:
                if len(kept["near"]) < n_pairs:
                    kept["near"].append((core[i], d))
                    shapes_kept.append(shapes[i])
                    obstacles_kept.append(obstacles[i])
                    A_kept.append(A[i])
                    r_kept.append(radius[i])
            elif len(kept["deep"]) < n_pairs:
                kept["deep"].append((core[i], d))
    # the core's time over the kept pairs, in its compiled loop (once to load, then timed)
    A_kept, r_kept = np.array(A_kept), np.array(r_kept)
    scene = dc.scene_arrays(obstacles_kept)
    out = np.empty(len(r_kept))
    dc.pair_batch(body == "platform", A_kept, r_kept, scene, out)
    start = time.perf_counter()
    dc.pair_batch(body == "platform", A_kept, r_kept, scene, out)
    core_s = (time.perf_counter() - start) / len(r_kept)
    coal_s = _coal_times(shapes_kept[:COAL_TIMED], obstacles_kept[:COAL_TIMED])
    rows = []
    near = np.array(kept["near"])
    apart = near[:, 1] >= 0.0
    groups = (
        ("", near),  # every pair measured: the timed set
        (" (apart)", near[apart]),
        (" (overlap to 1 cm)", near[~apart]),
        (" (overlap > 1 cm)", np.array(kept["deep"]).reshape(-1, 2)),
    )
    for name, v in groups:
        if not len(v):
            continue
        error = v[:, 0] - v[:, 1]
        rows.append(
            {
                "kind": f"{body}-{kind}{name}",
                "n_pairs": len(v),
                "max_abs_error_m": float(np.abs(error).max()),
                "max_optimistic_m": float(max(error.max(), 0.0)),
                "core_ns_per_pair": core_s * 1e9 if not name else np.nan,
                "coal_ns_per_pair": coal_s * 1e9 if not name else np.nan,  # the whole set
                "method": dc.PAIR_KINDS[(body, kind)],
            }
        )
    return rows


def _full_body_rows(family: str, n_configs: int, seed: int, robot) -> list[dict]:
    from hretr_bench.experiments.obstacles import cases  # noqa: PLC0415

    made = cases(robot, family, 4, seed)
    bodies = dc.body_model(robot, CollisionModel())
    rng = np.random.default_rng([seed, 7])
    core_exact = core_broad = coal_s = 0.0
    pairs, errors = 0, []
    for q_w, scene in made:
        judged = with_scene(robot, scene)
        world = clearance_of(judged).world(judged)
        sa = dc.scene_arrays(scene)
        Q = q_w + rng.normal(size=(n_configs, robot.nq)) * 0.05
        out = np.empty(len(Q))
        dc.sweep_many(Q[:2], robot.arrays, bodies, sa, 0.05, True, out[:2])
        start = time.perf_counter()
        dc.sweep_many(Q, robot.arrays, bodies, sa, 0.05, True, out)
        core_exact += time.perf_counter() - start
        start = time.perf_counter()
        dc.sweep_many(Q, robot.arrays, bodies, sa, MODEL_SAFETY + 0.05, False, np.empty(len(Q)))
        core_broad += time.perf_counter() - start
        core = clearance_of(judged).core(judged)
        for q in Q:
            world._last = None
            D = world.distances(State(judged, q))[0]  # coal's, the placements set
            start = time.perf_counter()
            pin.computeDistances(world.geometry, world.data)
            coal_s += time.perf_counter() - start
            mine, _ = core.every(q, gradients=False)
            apart = D >= 0.0  # the pairs in overlap are the pair rows' (coal's EPA there)
            errors.append(np.abs(mine - D)[apart].max() if apart.any() else 0.0)
        pairs += len(Q) * D.size
    rows = []
    for mode, seconds in (("every pair", core_exact), ("broad phase 5 cm", core_broad)):
        rows.append(
            {
                "kind": f"full body ({family}), {mode}",
                "n_pairs": pairs,
                "max_abs_error_m": float(max(errors)) if mode == "every pair" else np.nan,
                "max_optimistic_m": np.nan,
                "core_ns_per_pair": seconds / pairs * 1e9,
                "coal_ns_per_pair": coal_s / pairs * 1e9,
                "method": "sweep",
            }
        )
    return rows


def measure(n_pairs: int = 100_000, n_configs: int = 500, seed: int = 13, robot=None):
    """The benchmark's table (module docstring): one row a pair kind (and its deep
    overlaps), two a scene family's full body."""
    robot = Robot.paper() if robot is None else robot
    rng = np.random.default_rng(seed)
    rows = []
    for body in BODIES:
        for kind in KINDS:
            rows += _kind_rows(body, kind, n_pairs, rng)
    for family in ("clutter", "window", "duct"):
        rows += _full_body_rows(family, n_configs, 11, robot)
    df = pd.DataFrame(rows)
    df["coal_over_core"] = df["coal_ns_per_pair"] / df["core_ns_per_pair"]
    return df


def section(df: pd.DataFrame) -> list[str]:
    """The Markdown section of ``perf.md`` from the table."""
    lines = [
        "## The distance core against coal",
        "",
        "Pairs apart or up to 1 cm deep, every body kind against every obstacle kind (and "
        "the same pairs apart and in overlap; those deeper than 1 cm a row of their own), the "
        "core per pair in its compiled loop, coal per pair in `computeDistances` (C++); the "
        "full-body rows every pair of the 31 bodies against a family's scenes, their error "
        "over the pairs apart (`experiments/distance_core.py`). In overlap coal's EPA "
        "depths against a cylinder are not exact (a platform 6.7 mm into a box, which a "
        "translation of 6.74 mm separates, gets 9.1 mm from coal): there the core's depth "
        "is the truer one. Goals: within 1e-7 m of coal and never 1e-9 m optimistic; the "
        "full body at least 50 times faster than coal.",
        "",
        "| kind | method | pairs | max abs error [m] | max optimistic [m] | core [ns a pair] | "
        "coal [ns a pair] | coal / core |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in df.itertuples():

        def num(v, fmt):
            return "" if pd.isna(v) else format(v, fmt)

        lines.append(
            f"| {r.kind} | {r.method} | {r.n_pairs:,} | {num(r.max_abs_error_m, '.2e')} | "
            f"{num(r.max_optimistic_m, '.2e')} | {num(r.core_ns_per_pair, '.0f')} | "
            f"{num(r.coal_ns_per_pair, '.0f')} | {num(r.coal_over_core, '.1f')} |"
        )
    return lines
