"""FABRIK's obstacle-aware passes (``avoid_pushes``): the push's gradient against the
distance core's differences, its steps within the bend it is given, the push turning the
trunk out of an obstacle in its way, the kernel against the reference with a scene, a batch
against one solve, and the paper's passes where there is no scene (the distances
themselves: tests/test_distance.py)."""

import numpy as np
import pytest

from hretr_bench import Obstacle, Robot, Scene, Target, paper, solve, solve_batch
from hretr_bench.collision import CollisionModel, clearance_of, with_scene
from hretr_bench.core import perpendicular
from hretr_bench.solvers import _avoid_kernel as avoid
from hretr_bench.solvers.fabrik import scene_arrays
from hretr_bench.targets import random_configurations
from hretr_bench.validation import InputError

MODEL = CollisionModel()
TARGET = np.array([0.35, 0.25, 0.95])


@pytest.fixture(scope="module")
def robot():
    return Robot.paper()


def _scene_arrays(robot, scene):
    judged = with_scene(robot, scene)
    return scene_arrays(judged, clearance_of(judged), 4, 0.005)


def _nearest(obs, placed, a, b, limit=10.0, grads=None):
    """The nearest pair's distance less ``limit`` for the direction ``placed``'s u turned
    by (a, b) in its tangent basis (and its Gauss-Newton sums into ``grads``)."""
    k, base, top, B, u, forward, work = placed
    vectors, pair = work
    x = np.array(perpendicular(*u))
    v = u + a * x + b * np.cross(u, x)
    v /= np.linalg.norm(v)
    avoid._place(obs, k, base, top, B, v, 0.2, True, forward, vectors)
    grads = np.empty(0) if grads is None else grads
    return avoid.measure(obs, k, top, B, v, 0.2, True, forward, vectors, pair, limit, grads)


def _placed(robot, rng, seed, forward, work, modules):
    """The bodies a direction places, into ``work``, for the seeded admissible
    configuration ``seed``: module k (drawn below ``modules``) turning its link by the
    direction it has there (backward, or ``forward``). Returns the placement (as
    :func:`_nearest` takes it) and the configuration's points."""
    q = random_configurations(robot, 1, seed)[0]
    B, F = robot.frames(q)
    P = robot.points_geometric(q)
    k = int(rng.integers(0, modules))
    u = F[k][:, 2].copy()
    base = F[k + 1][:, 2] if forward else P[k]
    placed = (k, base, P[k + 1], B[k], u, forward, work)
    probe = _scene_arrays(robot, Scene((Obstacle.sphere(0.02, [0.0, 0.0, -5.0]),)))
    _nearest(probe, placed, 0.0, 0.0)
    return placed, P


@pytest.mark.parametrize("forward", [False, True])
def test_the_pushs_gradient_is_the_distances(robot, forward):
    """The push's Gauss-Newton gradient, in the turn (a, b) of the direction it places,
    against central differences of the nearest pair's distance: exact for the links and
    platforms of both passes and the backward pass's legs (through the U joint), to first
    order up to the aligned frame's spin for the forward pass's legs."""
    rng = np.random.default_rng(5)
    work = avoid.push_work()
    errors = []
    for trial in range(80):
        placed, _ = _placed(robot, rng, trial, forward, work, robot.n_modules - 1)
        spot = work[0][int(rng.integers(0, 9))] + rng.normal(size=3) * 0.02
        obs = _scene_arrays(robot, Scene((Obstacle.sphere(0.02, spot),)))
        nearest = _nearest(obs, placed, 0.0, 0.0) + 10.0
        grads = np.empty(5)  # the nearest pair alone within the limit: A = g g^T, b = g r
        _nearest(obs, placed, 0.0, 0.0, nearest + 1e-9, grads)
        g = np.array([np.sign(grads[3]) * np.sqrt(grads[0]), np.sign(grads[4]) * np.sqrt(grads[2])])
        h = 1e-6
        fd = np.array(
            [
                _nearest(obs, placed, h, 0.0) - _nearest(obs, placed, -h, 0.0),
                _nearest(obs, placed, 0.0, h) - _nearest(obs, placed, 0.0, -h),
            ]
        ) / (2 * h)
        errors.append(np.abs(g - fd).max() / max(np.abs(fd).max(), 1e-3))
    errors = np.array(errors)
    if forward:
        assert np.median(errors) < 0.2
    else:
        assert np.median(errors) < 1e-6 and np.mean(errors < 1e-4) > 0.85


@pytest.mark.parametrize("forward", [False, True])
def test_the_push_measures_every_pair_within_its_limit(robot, forward):
    """The push's measure, broad phase and all, finds the nearest of the bodies a direction
    places wherever it is within the limit: a ball beside any point of the link (its far
    half too), a platform or a leg, among balls further off, against each body's exact
    distance by the core."""
    from hretr_bench.distance import body_obstacle, pair_work  # noqa: PLC0415

    rng = np.random.default_rng(9)
    work = avoid.push_work()
    vectors = work[0]
    limit, checked = 0.05, 0
    for trial in range(120):
        placed, P = _placed(robot, rng, 100 + trial, forward, work, robot.n_modules - 2)
        k, u = placed[0], placed[4]
        t = rng.uniform(0.5, 0.95) if trial % 2 == 0 else rng.uniform(0.0, 1.0)
        spot = (1 - t) * vectors[0] + t * vectors[1] if trial % 3 else vectors[rng.integers(2, 9)]
        spot = spot + rng.normal(size=3) * 0.01
        direction = rng.normal(size=3)
        spot = spot + 0.035 * direction / np.linalg.norm(direction)
        others = P[k + 1] + rng.uniform(-0.4, 0.4, size=(3, 3))
        balls = [Obstacle.sphere(0.01, spot)] + [Obstacle.sphere(0.01, c) for c in others]
        obs = _scene_arrays(robot, Scene(tuple(balls)))
        least = _nearest(obs, placed, 0.0, 0.0, limit)
        bodies = obs.bodies
        shapes = [(False, vectors[0], vectors[1], bodies.link_r)]
        shapes.append((True, vectors[2], u, bodies.platform_r[k + 1]))
        if not forward:
            shapes.append((True, vectors[16], u, bodies.platform_r[k + 2]))
        shapes += [(False, vectors[3 + j], vectors[6 + j], bodies.leg_r) for j in range(3)]
        pw = pair_work()
        exact = min(
            body_obstacle(disc, obs.scene, o, tuple(a), tuple(e), r, bodies.half_t, pw)[0]
            for disc, a, e, r in shapes
            for o in range(len(balls))
        )
        if exact < limit:
            checked += 1
            assert least + limit == pytest.approx(exact, abs=1e-12), (trial, t)
        else:
            assert least >= 0.0
    assert checked > 60


def test_a_push_keeps_the_bend_it_is_given(robot):
    """Each push step stays within the cap of the fixed link (a step past the cone slides
    along it), so that the rules need not undo it."""
    scene = _ball_on_link(robot)
    obs = _scene_arrays(robot, scene)
    free = solve(robot, TARGET, solver="fabrik")
    B, F = robot.frames(free.q)
    P = free.points
    work = avoid.push_work()
    pushed = 0
    for k in range(robot.n_modules - 1):
        fixed = B[k][:, 2]
        u = F[k][:, 2].copy()
        cap = 0.5 * np.arccos(np.clip(u @ fixed, -1, 1)) + 0.05
        if avoid.push(obs, k, P[k], P[k + 1], B[k], u, 0.2, True, False, work, fixed, cap):
            pushed += 1
            assert np.arccos(np.clip(u @ fixed, -1.0, 1.0)) <= cap + 1e-12
    assert pushed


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
    """The compiled passes and the NumPy reference push alike: after ten iterations their
    joint angles agree to round-off (over many iterations the pushes' decisions, to push or
    not, let round-off grow as the iteration's own sensitivity does)."""
    scene = _ball_on_link(robot)
    target = Target(TARGET, paper.TABLE3_NORMAL if normal else None)
    compiled = solve(robot, target, solver="fabrik", scene=scene, max_iter=10)
    reference = solve(robot, target, solver="fabrik", scene=scene, backend="reference", max_iter=10)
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
