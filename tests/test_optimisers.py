"""The optimisation side: the SQP and the QP-step DLS, and the restart policy every solver
shares."""

import math

import numpy as np
import pytest

from hretr_bench import Robot, Status, Target, solve, solve_batch
from hretr_bench.problem import Problem
from hretr_bench.restarts import RESTART_SCALE, policy_starts, restart_starts
from hretr_bench.targets import circle_path, nearby_starts, random_targets

pytest.importorskip("casadi")
pytest.importorskip("daqp")


@pytest.fixture(scope="module", params=["chain", "paper"])
def model_robot(request):
    return Robot.paper().with_leg_frames(request.param)


def test_sqp_and_ipopt_agree_where_the_least_motion_answer_is_unique(model_robot):
    """From the straight start both solve the same NLP (least motion, every limit): where
    it has one minimiser they find the same joint angles."""
    robot = model_robot
    _, positions, normals = random_targets(robot, 8, seed=11)
    for p, n in zip(positions, normals, strict=True):
        a = solve(robot, Target(p, n), solver="sqp", tol=1e-9)
        b = solve(robot, Target(p, n), solver="ipopt", tol=1e-9)
        assert a.converged and b.converged, (a, b)
        assert [s["stage"] for s in a.info["stages"]] == ["sqp"]  # no fallback needed
        np.testing.assert_allclose(a.q, b.q, atol=1e-6)
        assert np.sum(a.q**2) <= np.sum(b.q**2) + 1e-7  # no more motion, to its step tolerance


def test_sqp_reaches_random_targets_from_both_starts(model_robot):
    robot = model_robot
    q_true, positions, normals = random_targets(robot, 12, seed=5)
    near = nearby_starts(robot, q_true, seed=6)
    for i, (p, n) in enumerate(zip(positions, normals, strict=True)):
        for q0 in (None, near[i]):
            res = solve(robot, Target(p, n), solver="sqp", q0=q0)
            assert res.converged and res.constraints_ok, res
            assert res.iterations == len(res.history)


def test_sqp_never_takes_a_failed_qp_as_a_step(robot):
    """On trajectory 1's warm starts (where CasADi's sqpmethod took steps of 1e21 rad after
    failed QPs) every answer stays admissible and within the joint bounds."""
    positions, normals = circle_path(12)
    out = solve_batch(robot, positions, normals, tol=1e-6, chain=True, solver="sqp")
    lower, upper = robot.joint_limits()
    assert (out.worst_margin >= -1e-12).all()
    assert ((out.q >= lower - 1e-12) & (out.q <= upper + 1e-12)).all()


def test_sqp_without_its_fallback_reports_its_own_answer(robot):
    positions, normals = circle_path(4)
    own = solve(robot, Target(positions[0], normals[0]), solver="sqp", fallback=None)
    helped = solve(robot, Target(positions[0], normals[0]), solver="sqp")
    assert [s["stage"] for s in own.info["stages"]] == ["sqp"]
    assert not own.converged  # trajectory 1's first point, from straight: a bad basin
    assert helped.converged and helped.constraints_ok
    stages = [s["stage"] for s in helped.info["stages"]]
    assert stages[:2] == ["sqp", "dls-qp"]
    assert helped.iterations == sum(s["iterations"] for s in helped.info["stages"])


def test_dls_qp_slides_along_the_limits_where_plain_dls_sticks(robot):
    """Trajectory 1 from straight, point by point from the previous answer: plain DLS's
    projected step stops at the first limit it meets; the QP step slides along it. Every
    answer of both keeps every limit (the framework's evaluator)."""
    positions, normals = circle_path(60)
    plain = solve_batch(robot, positions, normals, tol=1e-6, chain=True, solver="dls")
    qp = solve_batch(robot, positions, normals, tol=1e-6, chain=True, solver="dls-qp")
    assert qp.converged.sum() > plain.converged.sum() + 5
    assert (qp.worst_margin >= -1e-12).all() and (plain.worst_margin >= -1e-12).all()


def test_dls_qp_on_random_targets_and_its_casadi_twin(model_robot):
    robot = model_robot
    _, positions, normals = random_targets(robot, 10, seed=9)
    for p, n in zip(positions, normals, strict=True):
        a = solve(robot, Target(p, n), solver="dls-qp")
        assert a.converged and a.constraints_ok, a
        assert a.info["qp_failures"] == 0
    # the same QPs through CasADi's conic interface to DAQP give the same answer
    b = solve(robot, Target(positions[0], normals[0]), solver="dls-qp", qp_solver="casadi-daqp")
    a = solve(robot, Target(positions[0], normals[0]), solver="dls-qp")
    assert b.converged and b.iterations == a.iterations
    np.testing.assert_allclose(b.q, a.q, atol=1e-9)


def test_dls_qp_without_constraints_reaches_past_the_limits(robot):
    target = Target([0.3, 0.0, 0.5], [0.0, 0.0, -1.0])  # more bend than the limits allow
    free = solve(robot, target, solver="dls-qp", constraints=False)
    held = solve(robot, target, solver="dls-qp")
    assert free.converged and not free.constraints_ok
    assert held.constraints_ok and not held.converged


# ---------------------------------------------------------------------- restart policy
def test_restart_starts_are_seeded_admissible_and_a_prefix(model_robot):
    robot = model_robot
    eight = restart_starts(robot, 8, seed=4)
    assert eight.shape == (8, robot.nq) and not eight.flags.writeable
    np.testing.assert_array_equal(restart_starts(robot, 3, seed=4), eight[:3])
    assert not np.array_equal(restart_starts(robot, 3, seed=5), eight[:3])
    for q in eight:
        assert robot.check(q).ok
        assert np.all(np.abs(q) <= RESTART_SCALE * np.repeat(robot.theta_max_rad, 2) + 1e-12)


def test_a_failed_warm_start_is_restarted_from_straight_first(robot):
    target = Target([0.4, 0.4, 0.9], [0, 0, 1])
    cold = Problem.make(robot, target, 1e-6, 500, None, True, None)
    warm = Problem.make(robot, target, 1e-6, 500, np.full(robot.nq, 0.1), True, None)
    draws = restart_starts(robot, 4, seed=3)
    assert [label for label, _ in policy_starts(cold, 4, 3)] == [f"draw {i}" for i in (1, 2, 3, 4)]
    for (_, q), d in zip(policy_starts(cold, 4, 3), draws, strict=True):
        np.testing.assert_array_equal(q, d)
    labels = [label for label, _ in policy_starts(warm, 4, 3)]
    assert labels == ["straight", "draw 1", "draw 2", "draw 3"]
    np.testing.assert_array_equal(policy_starts(warm, 4, 3)[0][1], robot.q_home())
    np.testing.assert_array_equal(policy_starts(warm, 4, 3)[1][1], draws[0])
    assert policy_starts(warm, 0, 3) == []


@pytest.mark.parametrize("solver", ["fabrik", "dls", "dls-qp", "sqp", "ipopt", "fabrik-plus"])
def test_every_solver_with_restarts_reaches_trajectory_1s_first_point(robot, solver):
    positions, normals = circle_path(4)
    target = Target(positions[0], normals[0])
    res = solve(robot, target, solver=solver, restarts=8, seed=0)
    assert res.converged and res.constraints_ok, res
    attempts = res.info["restarts"]
    assert attempts[0]["start"] == "given" and attempts[-1]["status"] == "converged"
    assert all(a["status"] != "converged" for a in attempts[:-1])  # stops at the first
    assert res.iterations == sum(a["iterations"] for a in attempts)
    again = solve(robot, target, solver=solver, restarts=8, seed=0)
    np.testing.assert_array_equal(res.q, again.q)


def test_restarts_zero_is_the_plain_solve(robot):
    positions, normals = circle_path(4)
    target = Target(positions[0], normals[0])
    plain = solve(robot, target, solver="dls")
    zero = solve(robot, target, solver="dls", restarts=0, seed=7)
    np.testing.assert_array_equal(plain.q, zero.q)
    assert "restarts" not in zero.info and plain.status is zero.status


def test_a_converged_first_attempt_takes_no_restart(robot):
    target = Target([0.4, 0.4, 0.9], [0, 0, 1])
    res = solve(robot, target, solver="fabrik", restarts=8)
    assert res.converged and [a["start"] for a in res.info["restarts"]] == ["given"]
    np.testing.assert_array_equal(res.q, solve(robot, target, solver="fabrik").q)


def test_an_unreachable_target_keeps_the_best_attempt(robot):
    res = solve(robot, Target([1.5, 0.0, 0.2]), solver="dls-qp", restarts=3)
    assert res.status is Status.UNREACHABLE and res.constraints_ok
    errors = [a["position_error_m"] for a in res.info["restarts"]]
    assert len(errors) == 4 and res.position_error_m == pytest.approx(min(errors), abs=1e-12)


def test_batch_restarts_equal_the_one_target_policy(robot):
    positions, normals = circle_path(6)
    batch = solve_batch(robot, positions, normals, solver="fabrik", restarts=4, seed=2)
    for i in range(6):
        one = solve(robot, Target(positions[i], normals[i]), solver="fabrik", restarts=4, seed=2)
        np.testing.assert_array_equal(batch.q[i], one.q)
        assert batch.status[i] == one.status.value
        assert batch.restart[i] == one.info.get("restart", 0)


def test_a_path_with_restarts_goes_on_from_the_answer_kept(robot):
    positions, normals = circle_path(60, tilt_rad=math.radians(0.0))
    plain = solve_batch(robot, positions, normals, tol=1e-6, chain=True)
    helped = solve_batch(robot, positions, normals, tol=1e-6, chain=True, restarts=8)
    assert plain.converged.sum() < 30 and helped.converged.all()
    assert (helped.restart > 0).any() and helped.restart[0] > 0
    assert (helped.worst_margin >= -1e-12).all()


def test_the_sqp_with_the_exact_hessian_finds_the_same_least_motion_answers(robot):
    """hessian="exact" adds the limits' curvature to the QP's Hessian: the same NLP, so the
    same answers (to the step tolerance) where the least motion is unique, and each stop is
    one of the two at the target that converge."""
    _, positions, normals = random_targets(robot, 10, seed=2718)
    stops = set()
    for p, n in zip(positions, normals, strict=True):
        approx = solve(robot, Target(p, n), solver="sqp", tol=1e-9)
        exact = solve(robot, Target(p, n), solver="sqp", tol=1e-9, hessian="exact")
        assert approx.converged and exact.converged, (approx, exact)
        np.testing.assert_allclose(exact.q, approx.q, atol=1e-5)
        stops.add(exact.info["stages"][-1]["stop"])
    assert stops <= {"step_tol", "line_search_at_target"} and "step_tol" in stops


def test_the_sqp_stops_at_a_start_that_is_already_the_least_motion_answer(robot):
    """From its own answer the least-motion step is 0: one QP, the step taken, the same
    configuration."""
    target = Target([0.4, 0.4, 0.9], [0, 0, 1])
    first = solve(robot, target, solver="sqp", tol=1e-9)
    again = solve(robot, target, solver="sqp", tol=1e-9, q0=first.q)
    assert again.converged and again.iterations == 1
    assert again.info["stages"][-1]["stop"] == "step_tol"
    np.testing.assert_allclose(again.q, first.q, atol=1e-9)


def test_ipopt_alone_is_one_attempt_and_the_policy_restarts_it(robot):
    """Trajectory 1's ninth point warm-started from the eighth's answer: IPOPT alone fails
    (no retry of its own); restarts=1 solves it again from the straight configuration, as
    for every solver, and reports both attempts."""
    positions, normals = circle_path(12)
    q = robot.q_home()
    for i in range(8):
        q = solve(robot, Target(positions[i], normals[i]), solver="ipopt", tol=1e-4, q0=q).q
    target = Target(positions[8], normals[8])
    alone = solve(robot, target, solver="ipopt", tol=1e-4, q0=q)
    assert not alone.converged and "first_ipopt_status" not in alone.info
    helped = solve(robot, target, solver="ipopt", tol=1e-4, q0=q, restarts=1)
    assert helped.converged
    assert [a["start"] for a in helped.info["restarts"]] == ["given", "restart 1: straight"]
    assert helped.info["restarts"][0]["status"] == alone.status.value
    assert helped.iterations == alone.iterations + helped.info["restarts"][1]["iterations"]
