"""FABRIK's obstacle-aware passes (``avoid_pushes``): the compiled distances against coal's,
the push turning the trunk out of an obstacle in its way, the kernel against the reference
with a scene, a batch against one solve, and the paper's passes where there is no scene."""

import coal
import numpy as np
import pytest

from hretr_bench import Obstacle, Robot, Scene, Target, paper, solve, solve_batch
from hretr_bench.collision import CollisionModel, obstacle_shape
from hretr_bench.solvers import _avoid_kernel as avoid
from hretr_bench.solvers.fabrik import scene_arrays
from hretr_bench.validation import InputError

MODEL = CollisionModel()
TARGET = np.array([0.35, 0.25, 0.95])
KINDS = ("sphere", "capsule", "box", "cylinder", "halfspace")


@pytest.fixture(scope="module")
def robot():
    return Robot.paper()


def _obstacle(kind, rng):
    position = rng.uniform(-0.1, 0.1, 3)
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rotation *= np.sign(np.linalg.det(rotation))
    if kind == "sphere":
        return Obstacle.sphere(rng.uniform(0.03, 0.1), position)
    if kind == "capsule":
        return Obstacle.capsule(rng.uniform(0.03, 0.08), rng.uniform(0.05, 0.2), position, rotation)
    if kind == "box":
        return Obstacle.box(rng.uniform(0.05, 0.2, 3), position, rotation)
    if kind == "cylinder":
        return Obstacle.cylinder(rng.uniform(0.03, 0.1), rng.uniform(0.05, 0.2), position, rotation)
    normal = rng.normal(size=3)
    return Obstacle.halfspace(normal / np.linalg.norm(normal), -0.2)


def _arrays(robot, obstacle):
    return scene_arrays(robot, Scene((obstacle,)), MODEL, 4)


def _coal(shape, placement, obstacle):
    other, where = obstacle_shape(obstacle)
    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = 1e-12
    return coal.distance(
        shape, coal.Transform3s(placement[0], placement[1]),
        other, coal.Transform3s(where.rotation, where.translation),
        request, coal.DistanceResult(),
    )  # fmt: skip


@pytest.mark.parametrize("kind", KINDS)
def test_the_signed_distance_function_is_coals(robot, kind):
    # a small ball anywhere about the obstacle, outside it or in it: coal's signed
    # distance is the function's, less the ball's radius
    rng = np.random.default_rng([7, KINDS.index(kind)])
    for _ in range(20):
        obstacle = _obstacle(kind, rng)
        obs = _arrays(robot, obstacle)
        x = rng.uniform(-0.3, 0.3, 3)
        sdf = avoid.point_sdf(obs, 0, *x)
        assert sdf - 1e-3 == pytest.approx(
            _coal(coal.Sphere(1e-3), (np.eye(3), x), obstacle), abs=1e-9
        ), kind


def _segment(rng):
    a = rng.uniform(-0.4, 0.4, 3)
    return a, a + rng.uniform(-0.3, 0.3, 3)


@pytest.mark.parametrize("kind", KINDS)
def test_a_capsules_distance_is_coals_or_its_sampled_bound(robot, kind):
    rng = np.random.default_rng([8, KINDS.index(kind)])
    for _ in range(30):
        obstacle = _obstacle(kind, rng)
        obs = _arrays(robot, obstacle)
        a, b = _segment(rng)
        d = avoid.segment_distance(obs, 0, a, b, MODEL.leg_radius_m)
        length = np.linalg.norm(b - a)
        axis = (b - a) / length
        frame = np.linalg.qr(np.column_stack([axis, rng.normal(size=(3, 2))]))[0]
        frame = np.column_stack([frame[:, 1], np.cross(axis, frame[:, 1]), axis])
        exact = _coal(coal.Capsule(MODEL.leg_radius_m, length), (frame, 0.5 * (a + b)), obstacle)
        if d == avoid.FAR:  # out of reach: truly far
            assert exact > MODEL.safety_m + avoid.AIM_M, kind
        elif kind in ("sphere", "halfspace"):  # closed form
            assert d == pytest.approx(exact, abs=1e-9), kind
        else:  # sampled: never nearer than the truth; outside, within the samples' spacing
            assert exact - 1e-9 <= d, kind
            assert exact < 0 or d <= exact + obs.spacing, kind


@pytest.mark.parametrize("kind", KINDS)
def test_a_platforms_distance_is_coals_or_its_sampled_bound(robot, kind):
    rng = np.random.default_rng([9, KINDS.index(kind)])
    half = 0.5 * MODEL.platform_thickness_m
    for _ in range(30):
        obstacle = _obstacle(kind, rng)
        obs = _arrays(robot, obstacle)
        centre = rng.uniform(-0.3, 0.3, 3)
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        radius = rng.uniform(0.05, 0.2)
        d = avoid.disc_distance(obs, 0, centre, *normal, radius)
        x = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        frame = np.column_stack([x, np.cross(normal, x), normal])
        exact = _coal(coal.Cylinder(radius, 2 * half), (frame, centre), obstacle)
        # a sphere whose centre is in the 1 cm platform: coal's depth counts the centre's own
        centre_in = kind == "sphere" and d <= -obstacle.size[0]
        if d == avoid.FAR:
            assert exact > MODEL.safety_m + avoid.AIM_M, kind
        elif kind == "halfspace" or (kind == "sphere" and not centre_in):
            assert d == pytest.approx(exact, abs=1e-9), kind
        else:  # 12 rim points and the centre, less the half thickness: every point sampled
            # is on the platform, so never nearer than coal's distance by more than that
            assert d >= exact - half - 1e-9, kind


# ------------------------------------------------------------------ the passes
def _ball_on_link(robot, link=3):
    """A 5 cm ball centred on a link of the unaware answer to TARGET."""
    free = solve(robot, TARGET, solver="fabrik")
    assert free.converged
    P = free.points
    return Scene((Obstacle.sphere(0.05, 0.5 * (P[link - 1] + P[link]), name="ball"),))


def test_the_passes_turn_the_trunk_out_of_a_ball_in_its_way(robot):
    scene = _ball_on_link(robot)
    blind = solve(robot, TARGET, solver="fabrik", scene=scene, avoid_pushes=0)
    assert blind.reached and blind.status.value == "infeasible"  # through the ball
    aware = solve(robot, TARGET, solver="fabrik", scene=scene)
    assert aware.converged  # reached, every limit, every body clear (coal's judge)
    assert robot.check(aware.q, scene).closest[1] >= MODEL.safety_m
    # the paper's passes with no pushes are FABRIK without the scene, to the bit
    withheld = solve(robot, TARGET, solver="fabrik", scene=scene, withhold_scene=True)
    np.testing.assert_array_equal(blind.q, withheld.q)


@pytest.mark.parametrize("normal", [False, True])
def test_the_kernel_pushes_as_the_reference(robot, normal):
    scene = _ball_on_link(robot)
    target = Target(TARGET, paper.TABLE3_NORMAL if normal else None)
    compiled = solve(robot, target, solver="fabrik", scene=scene)
    reference = solve(robot, target, solver="fabrik", scene=scene, backend="reference")
    # the push differences its clearance over 1e-3 rad: round-off grows by about 1e3
    np.testing.assert_allclose(compiled.q, reference.q, atol=1e-9)
    assert compiled.iterations == reference.iterations
    assert compiled.status == reference.status


def test_a_batch_pushes_as_one_solve(robot):
    scene = _ball_on_link(robot)
    targets = np.array([TARGET, TARGET + [0.02, -0.03, 0.0], TARGET + [-0.05, 0.0, -0.05]])
    batch = solve_batch(robot, targets, scene=scene, solver="fabrik")
    for i, t in enumerate(targets):
        one = solve(robot, t, scene=scene, solver="fabrik")
        np.testing.assert_array_equal(batch.q[i], one.q)
        assert batch.status[i] == one.status.value


def test_the_pushes_are_a_count(robot):
    with pytest.raises(InputError, match="avoid_pushes"):
        solve(robot, TARGET, solver="fabrik", avoid_pushes=-1)
    # without a scene the setting changes nothing
    np.testing.assert_array_equal(
        solve(robot, TARGET, solver="fabrik", avoid_pushes=9).q, solve(robot, TARGET).q
    )
