"""The distance core (hretr_bench.distance) held to coal, the judge: every body-obstacle
kind, apart and slightly overlapping; whole configurations of both leg-frame models; the
gradients against differences; the broad phase never drops a pair it should keep."""

import coal
import numpy as np
import pytest

from hretr_bench import Robot
from hretr_bench import distance as dc
from hretr_bench.collision import CollisionModel, clearance_of, obstacle_shape, with_scene
from hretr_bench.geometry import normal_frames
from hretr_bench.limits import State
from hretr_bench.scene import Obstacle, Scene
from hretr_bench.targets import random_configurations

KINDS = ("sphere", "capsule", "box", "cylinder", "halfspace")
REQUEST = coal.DistanceRequest()
REQUEST.gjk_tolerance = REQUEST.epa_tolerance = 1e-10
REQUEST.gjk_max_iterations = REQUEST.epa_max_iterations = 1000


def _rotation(rng):
    w, x, y, z = (v := rng.normal(size=4)) / np.linalg.norm(v)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _obstacle(kind, rng):
    c, R = rng.uniform(-0.15, 0.15, 3), _rotation(rng)
    if kind == "sphere":
        return Obstacle.sphere(rng.uniform(0.02, 0.1), c)
    if kind == "capsule":
        return Obstacle.capsule(rng.uniform(0.02, 0.08), rng.uniform(0.05, 0.3), c, R)
    if kind == "box":
        return Obstacle.box(rng.uniform(0.02, 0.4, 3), c, R)
    if kind == "cylinder":
        return Obstacle.cylinder(rng.uniform(0.02, 0.1), rng.uniform(0.05, 0.3), c, R)
    return Obstacle.halfspace(rng.normal(size=3), rng.uniform(-0.2, 0.2))


def _pair(body, kind, rng, work):
    """A random pair: (the core's signed distance, coal's)."""
    o = _obstacle(kind, rng)
    scene = dc.scene_arrays(Scene((o,)))
    if body == "capsule":
        a = rng.uniform(-0.25, 0.25, 3)
        b = a + rng.normal(size=3) * 0.1
        r = rng.uniform(0.005, 0.03)
        core = dc.body_obstacle(False, scene, 0, tuple(a), tuple(b), r, 0.0, work)[0]
        length = np.linalg.norm(b - a)
        shape = coal.Capsule(r, length)
        placed = coal.Transform3s(normal_frames((b - a) / length), (a + b) / 2)
    else:
        c = rng.uniform(-0.25, 0.25, 3)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        radius = rng.uniform(0.05, 0.2)
        core = dc.body_obstacle(True, scene, 0, tuple(c), tuple(n), radius, 0.005, work)[0]
        shape = coal.Cylinder(radius, 0.01)
        placed = coal.Transform3s(normal_frames(n), c)
    other, where = obstacle_shape(o)
    where = coal.Transform3s(where.rotation, where.translation)
    return core, coal.distance(shape, placed, other, where, REQUEST, coal.DistanceResult())


@pytest.mark.parametrize("body", ["capsule", "platform"])
@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_is_coals_distance(body, kind):
    """Apart and up to 1 cm deep: within 1e-7 m of coal, never 1e-9 m nearer to freedom
    (coal's own depths of deeper overlaps of curved shapes are not exact: the benchmark
    reports them apart)."""
    rng = np.random.default_rng([7, KINDS.index(kind), body == "platform"])
    work = dc.pair_work()
    pairs = np.array([_pair(body, kind, rng, work) for _ in range(400)])
    kept = pairs[pairs[:, 1] > -0.01]
    assert len(kept) > 100 and (kept[:, 1] < 0).any()
    error = kept[:, 0] - kept[:, 1]
    assert np.abs(error).max() < 1e-7
    assert error.max() < 1e-9


def _scene_around(robot, q, rng):
    P = robot.points_geometric(q)
    out = []
    for i, kind in enumerate(KINDS + ("sphere", "box")):
        c = P[rng.integers(0, robot.n_modules + 1)] + rng.normal(size=3) * 0.08
        R = _rotation(rng)
        out.append(
            {
                "sphere": Obstacle.sphere(0.04, c, name=f"o{i}"),
                "capsule": Obstacle.capsule(0.03, 0.2, c, R, name=f"o{i}"),
                "box": Obstacle.box([0.1, 0.2, 0.05], c, R, name=f"o{i}"),
                "cylinder": Obstacle.cylinder(0.05, 0.1, c, R, name=f"o{i}"),
                "halfspace": Obstacle.halfspace([0, 0, 1], -0.02, name=f"o{i}"),
            }[kind]
        )
    return Scene(tuple(out))


@pytest.mark.parametrize("frames", ["chain", "paper"])
def test_whole_configurations_are_the_judges_distances_with_their_gradients(frames):
    """Every body of the collision model placed by the core as the judge places it (coal
    through Pinocchio), and each pair's gradient that of central differences, in both
    leg-frame models (the "paper" attachment points turn with their frames' normals)."""
    robot = Robot.paper(leg_frames=frames)
    bodies = dc.body_model(robot, CollisionModel())
    rng = np.random.default_rng(3)
    pl, work = dc.placement_work(robot.n_modules), dc.pair_work()
    nb, nq = dc.body_count(robot.n_modules), robot.nq
    checked = 0
    for q in random_configurations(robot, 8, 4):
        scene = _scene_around(robot, q, rng)
        judged = with_scene(robot, scene)
        coal_d = clearance_of(judged).values(State(judged, q))[0]
        sa, m = dc.scene_arrays(scene), len(scene)
        D, G = np.empty(nb * m), np.empty((nb * m, nq))
        dc.all_pairs(q, robot.arrays, bodies, sa, pl, work, D, G)
        D, G = D.reshape(nb, m), G.reshape(nb, m, nq)
        apart = coal_d > 1e-3
        np.testing.assert_allclose(D[apart], coal_d[apart], atol=1e-7)
        h, none = 1e-6, np.empty((0, nq))
        for j in range(nq):
            step = np.zeros(nq)
            step[j] = h
            up, down = np.empty(nb * m), np.empty(nb * m)
            dc.all_pairs(q + step, robot.arrays, bodies, sa, pl, work, up, none)
            dc.all_pairs(q - step, robot.arrays, bodies, sa, pl, work, down, none)
            fd = ((up - down) / (2 * h)).reshape(nb, m)
            np.testing.assert_allclose(G[apart, j], fd[apart], atol=2e-4)
        checked += int(apart.sum())
    assert checked > 500


def test_the_broad_phase_keeps_every_pair_within_the_activation():
    robot = Robot.paper()
    bodies = dc.body_model(robot, CollisionModel())
    rng = np.random.default_rng(11)
    pl, work = dc.placement_work(robot.n_modules), dc.pair_work()
    nb, nq = dc.body_count(robot.n_modules), robot.nq
    for q in random_configurations(robot, 6, 9):
        scene = _scene_around(robot, q, rng)
        sa, m = dc.scene_arrays(scene), len(scene)
        D = np.empty(nb * m)
        dc.all_pairs(q, robot.arrays, bodies, sa, pl, work, D, np.empty((0, nq)))
        pairs, near, G = np.empty((nb * m, 2), dtype=np.int64), np.empty(nb * m), np.empty(
            (nb * m, nq)
        )  # fmt: skip
        count, least = dc.sweep(q, robot.arrays, bodies, sa, 0.05, pl, work, pairs, near, G)
        expected = np.flatnonzero(D <= 0.05)
        found = pairs[:count, 0] * m + pairs[:count, 1]
        np.testing.assert_array_equal(np.sort(found), expected)
        np.testing.assert_array_equal(near[:count], D[found])
        assert least == pytest.approx(D.min()) or D.min() > 0.05
        for b in range(nb):
            for o in range(m):
                assert dc.lower_bound(pl, b, sa, o) <= D[b * m + o] + 1e-12


@pytest.mark.parametrize("body", ["capsule", "platform"])
@pytest.mark.parametrize("kind", KINDS)
def test_the_tangent_plane_bound_is_below_the_distance_and_often_above_the_spheres(body, kind):
    """body_bound, the broad phase's second test, never exceeds the exact distance (a
    bound above it would drop a pair within reach; GJK's pairs are their lower bound, up to
    GJK_TOL_M below the distance), and it is tighter than the bounding sphere's bound for
    some pairs of every kind (so that it earns its cost)."""
    rng = np.random.default_rng([23, KINDS.index(kind), body == "platform"])
    work = dc.pair_work()
    tighter = 0
    for _ in range(300):
        scene = dc.scene_arrays(Scene((_obstacle(kind, rng),)))
        if body == "capsule":
            a = rng.uniform(-0.3, 0.3, 3)
            e, r, half = a + rng.normal(size=3) * 0.15, rng.uniform(0.005, 0.03), 0.0
            ball = 0.5 * np.linalg.norm(e - a) + r
            x = (a + e) / 2
        else:
            a, e = rng.uniform(-0.3, 0.3, 3), rng.normal(size=3)
            e /= np.linalg.norm(e)
            r, half = rng.uniform(0.05, 0.2), 0.005
            ball, x = np.hypot(r, half), a
        disc = body == "platform"
        exact = dc.body_obstacle(disc, scene, 0, tuple(a), tuple(e), r, half, work)[0]
        bound = dc.body_bound(scene, 0, disc, tuple(a), tuple(e), r, half)
        sphere = dc.point_sdf(scene, 0, *x) - ball
        assert bound <= exact + dc.GJK_TOL_M + 1e-12
        tighter += bound > sphere + 1e-6
    assert tighter > 30
