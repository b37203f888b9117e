"""The robust composition: where plain FABRIK gives up, fabrik-plus reaches the target."""

import math

import numpy as np
import pytest

from hretr_bench import Status, Target, solve, solve_batch
from hretr_bench.targets import circle_path, near_full_reach_targets, normal_only_targets


@pytest.mark.parametrize("tilt_deg", [0.0, 30.0])
def test_every_trajectory_point_where_plain_fabrik_stalls(robot, tilt_deg):
    """With the restart policy, as the experiments run it."""
    positions, normals = circle_path(60, tilt_rad=math.radians(tilt_deg))
    plain = solve_batch(robot, positions, normals, tol=1e-4, chain=True)
    plus = solve_batch(
        robot, positions, normals, tol=1e-4, chain=True, solver="fabrik-plus", restarts=8
    )
    assert plus.converged.all()
    if tilt_deg == 0.0:
        assert plain.converged.sum() < 30  # trajectory 1 is the hard one for plain FABRIK
    # every answer judged by the shared model: within tolerance, every limit holding
    assert (plus.position_error_m <= 1e-4).all() and (plus.worst_margin >= -1e-12).all()


def test_the_set_plain_fabrik_cannot_finish(any_robot):
    robot = any_robot
    _, positions, normals = near_full_reach_targets(robot, 15, seed=3)
    for p, n in zip(positions, normals, strict=True):
        plain = solve(robot, Target(p, n), tol=1e-6)
        plus = solve(robot, Target(p, n), tol=1e-6, solver="fabrik-plus")
        assert not plain.converged and plain.status is not Status.UNREACHABLE
        assert plus.converged and plus.constraints_ok, plus.info
        # the stages are recorded and their iterations add up
        stages = plus.info["stages"]
        assert [s["stage"] for s in stages] == ["fabrik", "dls"]
        assert sum(s["iterations"] for s in stages) == plus.iterations == len(plus.history)


def test_plain_fabrik_turns_the_normal_with_the_tip_in_place(any_robot):
    """From the straight start the tip is already on a normal-only target: FABRIK turns the
    last module in one iteration, without bending the chain off its line."""
    robot = any_robot
    _, positions, normals = normal_only_targets(robot, 15, seed=3)
    for p, n in zip(positions, normals, strict=True):
        plain = solve(robot, Target(p, n), tol=1e-6)
        assert plain.converged and plain.iterations == 1, plain
        np.testing.assert_allclose(plain.q[:-2], 0.0, atol=1e-15)
        plus = solve(robot, Target(p, n), tol=1e-6, solver="fabrik-plus")
        np.testing.assert_array_equal(plus.q, plain.q)


def test_a_target_plain_fabrik_solves_is_solved_the_same_way(robot):
    target = Target([0.4, 0.4, 0.9], [0, 0, 1])
    plain = solve(robot, target, tol=1e-9)
    plus = solve(robot, target, tol=1e-9, solver="fabrik-plus")
    assert plain.converged and plus.converged
    np.testing.assert_array_equal(plus.q, plain.q)
    assert [s["stage"] for s in plus.info["stages"]] == ["fabrik"]


def test_the_finish_leaves_the_basin_plain_fabrik_stalls_in(robot):
    """Trajectory 1's first point from straight: FABRIK stalls in a basin of the cone rule,
    and the DLS finish from its answer reaches the target without a restart."""
    positions, normals = circle_path(4)
    target = Target(positions[0], normals[0])
    plain = solve(robot, target, tol=1e-6)
    plus = solve(robot, target, tol=1e-6, solver="fabrik-plus", restarts=8)
    assert not plain.converged and plus.converged and plus.constraints_ok
    assert [a["start"] for a in plus.info["restarts"]] == ["given"]
    assert [s["stage"] for s in plus.info["stages"]] == ["fabrik", "dls"]


def test_an_unreachable_target_returns_the_best_answer_found(robot):
    target = Target([1.5, 0.0, 0.2])
    res = solve(robot, target, tol=1e-6, solver="fabrik-plus")
    plain = solve(robot, target, tol=1e-6)
    assert res.status is Status.UNREACHABLE and res.constraints_ok
    # no worse than plain FABRIK's stretched chain, and no closer than the reach allows
    assert 1.5 - robot.reach_m <= res.position_error_m <= plain.position_error_m + 1e-12


@pytest.mark.parametrize("options", [{"near_restarts": 3}, {"far_restarts": 8}, {"finish": True}])
def test_it_takes_no_options_of_its_own(robot, options):
    """Its stages run with their defaults and its restarts are the framework's: any option
    is refused, naming the problem."""
    with pytest.raises(ValueError, match="fabrik-plus: unknown option"):
        solve(robot, Target([0.4, 0.4, 0.9]), solver="fabrik-plus", **options)
