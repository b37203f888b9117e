"""The verdict among obstacles: a scene is judged whatever the solve enforced, to a stated
tolerance, and a failed distance of one configuration leaves the others measured."""

import numpy as np
import pandas as pd
import pytest

from hretr_bench import Robot, Target, solve, solve_batch
from hretr_bench import collision as collision_module
from hretr_bench.collision import CLEARANCE_TOL_M, CollisionModel, with_scene
from hretr_bench.experiments import obstacles
from hretr_bench.limits import State
from hretr_bench.scene import Obstacle, Scene

SAFETY = CollisionModel().safety_m
TABLE3 = Target([0.4, 0.4, 0.9], [0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def robot():
    return Robot.paper()


def _ball_on_platform_3(robot):
    """A 5 cm ball centred on platform 3 of the straight configuration."""
    centre = robot.points_geometric(robot.q_home())[3]
    return Scene((Obstacle.sphere(0.05, centre, name="ball"),))


@pytest.mark.parametrize(
    ("solver", "withhold"), [("fabrik", True), ("fabrik", False), ("dls-qp", False)]
)
def test_a_scene_is_judged_with_the_limits_off(robot, solver, withhold):
    """constraints=False drops the mechanism's limits, not the world: an answer inside the
    ball is never converged."""
    scene = _ball_on_platform_3(robot)
    result = solve(
        robot, TABLE3, solver=solver, constraints=False, scene=scene, withhold_scene=withhold
    )
    clearance = robot.check(result.q, scene).closest[1]
    assert result.converged is (result.reached and clearance >= SAFETY - CLEARANCE_TOL_M)
    if result.reached and not result.converged:
        assert result.status.value == "infeasible" and not result.constraints_ok


def test_the_blind_answer_inside_the_ball_is_infeasible(robot):
    """The paper's passes, the scene withheld and the limits off, end inside the ball (the
    case that was reported converged): infeasible, its pair named."""
    scene = _ball_on_platform_3(robot)
    result = solve(robot, TABLE3, constraints=False, scene=scene, withhold_scene=True)
    report = robot.check(result.q, scene)
    assert result.reached and report.closest[1] < 0.0
    assert result.status.value == "infeasible"
    batch = solve_batch(
        robot, TABLE3.position[None], TABLE3.normal[None], constraints=False, scene=scene,
        withhold_scene=True,
    )  # fmt: skip
    assert batch.status[0] == "infeasible" and not batch.constraints_ok[0]
    assert batch.worst_margin[0] <= report.closest[1] - SAFETY + 1e-12


def test_the_limits_off_still_drop_the_mechanism(robot):
    """Without a scene, constraints=False still converges on an answer past a mechanical
    limit (what it always meant)."""
    result = solve(robot, TABLE3, constraints=False)
    assert result.converged and not result.constraints_ok


@pytest.mark.parametrize(("below", "clear"), [(0.5e-9, True), (2e-9, False)])
def test_the_clearance_holds_to_its_tolerance(robot, below, clear):
    """A body at the safety distance less half the tolerance is clear; less twice it is
    not: the verdict is not coal's round-off."""
    link_r = CollisionModel().link_radius_m
    radius = 0.02
    x = link_r + radius + SAFETY - below  # link 1 is the z axis from 0 to 0.2 m
    scene = Scene((Obstacle.sphere(radius, [x, 0.0, 0.1], name="ball"),))
    q = robot.q_home()
    report = robot.check(q, scene)
    assert report.closest[0] == "link 1 and obstacle 'ball'"
    assert report.closest[1] == pytest.approx(SAFETY - below, abs=1e-12)
    assert report.ok is clear
    tip = robot.end_position(q)
    result = solve(robot, Target(tip), q0=q, scene=scene)
    assert result.reached and result.constraints_ok is clear
    assert result.converged is clear


def test_a_failed_distance_leaves_the_other_configurations_measured(robot, monkeypatch):
    """Where coal's EPA fails on one pair of one configuration (it reports -DBL_MAX), that
    pair is measured again and every other configuration of the state is still measured."""
    scene = Scene((Obstacle.sphere(0.05, [0.0, 0.0, 0.5], name="ball"),))
    judged = with_scene(robot, scene)
    world = collision_module.clearance_of(judged).world(judged)
    Q = np.zeros((3, robot.nq))
    Q[1, ::2] = 0.1
    Q[2, 1::2] = -0.1
    expected = world.distances(State(judged, Q))
    world._last = None
    real = collision_module.pin.computeDistances
    calls = []

    def failing_once(geometry, data):
        out = real(geometry, data)
        if not calls:
            data.distanceResults[3].min_distance = -np.finfo(float).max
        calls.append(1)
        return out

    monkeypatch.setattr(collision_module.pin, "computeDistances", failing_once)
    got = world.distances(State(judged, Q))
    assert len(calls) == 3
    np.testing.assert_allclose(got, expected, atol=1e-6)


def test_a_false_success_is_a_converged_answer_nearer_than_the_safety_distance():
    rows = pd.DataFrame(
        {
            "family": "clutter",
            "solver": "fabrik",
            "scene_given": True,
            "restarts": 0,
            "converged": [True, True, True, False],
            "time_s": 1e-3,
            "clearance_m": [SAFETY + 1e-3, SAFETY - 1e-4, SAFETY - 0.5 * CLEARANCE_TOL_M, -0.01],
        }
    )
    row = obstacles.summary(rows).iloc[0]
    assert row["n_false_success"] == 1
    assert row["collision_free_rate"] == pytest.approx(0.5)
