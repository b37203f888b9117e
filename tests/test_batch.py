import numpy as np
import pytest

from hretr_bench import Robot, Target, solve, solve_batch
from hretr_bench.problem import Problem
from hretr_bench.result import SolverOutput, Status, judge
from hretr_bench.targets import circle_path, nearby_starts, random_targets


def test_chain_fk_and_margins_equal_the_shared_model(any_robot, rng):
    robot = any_robot
    Q = rng.uniform(-1.0, 1.0, (30, robot.nq))
    tips, ends = robot.forward_many(Q)
    margins = robot.worst_margins(Q)
    for i, q in enumerate(Q):
        points, normal = robot.forward(q)
        np.testing.assert_allclose(tips[i], points[-1], atol=1e-12)
        np.testing.assert_allclose(ends[i], normal, atol=1e-12)
        assert margins[i] == pytest.approx(robot.check(q).worst_margin, abs=1e-12)


def test_batch_equals_solve_one_by_one(any_robot):
    robot = any_robot
    q_true, positions, normals = random_targets(robot, 40, seed=77)
    hard_p, hard_n = circle_path(10)  # trajectory 1: several stall
    positions = np.vstack([positions, hard_p, [[0, 0, 1.4], [0.0, 0.0, 0.2]]])
    normals = np.vstack([normals, hard_n, [[0, 0, 1], [0, 0, 1]]])
    starts = np.vstack([nearby_starts(robot, q_true, seed=78), np.zeros((12, robot.nq))])
    batch = solve_batch(robot, positions, normals, tol=1e-7, max_iter=300, q0=starts)
    statuses = set()
    for i in range(len(positions)):
        one = solve(robot, Target(positions[i], normals[i]), tol=1e-7, max_iter=300, q0=starts[i])
        assert batch.status[i] == one.status.value
        assert batch.iterations[i] == one.iterations
        np.testing.assert_allclose(batch.q[i], one.q, atol=1e-12)
        assert batch.position_error_m[i] == pytest.approx(one.position_error_m, abs=1e-12)
        assert batch.reached[i] == one.reached == (one.status.value in ("converged", "infeasible"))
        statuses.add(one.status.value)
    assert {"converged", "stalled", "unreachable"} <= statuses
    assert batch.reached.dtype == bool and batch.reached.sum() >= batch.converged.sum() > 0


def test_position_only_and_shared_start(robot):
    _, positions, _ = random_targets(robot, 5, seed=5)
    batch = solve_batch(robot, positions, tol=1e-8, q0=robot.q_home())
    assert batch.converged.all() and np.isnan(batch.normal_error_rad).all()
    assert batch.reached.all()  # no normal asked: the tip alone decides


def test_settings_as_lists_are_the_same_settings(robot):
    positions, normals = circle_path(6)  # trajectory 1: the leg limits bind
    rules = ["leg_u"]  # without the stroke and spherical rules, which bind here
    as_list = solve_batch(robot, positions, normals, leg_rules=rules)
    as_tuple = solve_batch(robot, positions, normals, leg_rules=tuple(rules))
    np.testing.assert_array_equal(as_list.q, as_tuple.q)
    one = solve(robot, Target(positions[0], normals[0]), leg_rules=rules)
    np.testing.assert_allclose(as_list.q[0], one.q, atol=1e-12)
    everything = solve_batch(robot, positions, normals)
    assert np.abs(as_list.q - everything.q).max() > 1e-6  # the rules reached the kernel


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"positions": np.zeros((3, 2))}, "positions"),
        ({"positions": np.array([[0, 0, np.nan]])}, "NaN"),
        ({"normals": np.zeros((1, 3))}, "non-zero"),
        ({"normals": np.ones((2, 3))}, "normals"),
        ({"tol": -1.0}, "tol"),
        ({"max_iter": 0}, "max_iter"),
        ({"q0": np.zeros((1, 5))}, "q0"),
        ({"refine": True}, "refine"),
        ({"nope": 1}, "unknown option"),
        ({"leg_rules": "leg_length"}, "sequence of names"),
    ],
)
def test_bad_input(robot, kwargs, match):
    args = {"positions": np.array([[0.3, 0.2, 0.9]]), "normals": None} | kwargs
    with pytest.raises(ValueError, match=match):
        solve_batch(robot, **args)


def test_chained_batch_is_the_warm_started_path(robot):
    positions, normals = circle_path(12, tilt_rad=0.5)
    path = solve_batch(robot, positions, normals, tol=1e-6, chain=True)
    q = robot.q_home()
    for i in range(12):
        one = solve(robot, Target(positions[i], normals[i]), tol=1e-6, q0=q)
        assert path.status[i] == one.status.value and path.iterations[i] == one.iterations
        np.testing.assert_allclose(path.q[i], one.q, atol=1e-12)
        q = one.q


@pytest.mark.parametrize("leg_frames", ["chain", "paper"])
def test_the_answers_do_not_depend_on_the_worker_count(leg_frames):
    robot = Robot.paper(leg_frames=leg_frames)
    q_true, positions, normals = random_targets(robot, 97, seed=12)  # not a multiple of 4
    hard_p, hard_n = circle_path(7)
    positions, normals = np.vstack([positions, hard_p]), np.vstack([normals, hard_n])
    runs = [
        solve_batch(robot, positions, normals, tol=1e-7, max_iter=300, workers=w)
        for w in (1, 2, None)
    ]
    for other in runs[1:]:
        np.testing.assert_array_equal(other.q, runs[0].q)
        np.testing.assert_array_equal(other.iterations, runs[0].iterations)
        np.testing.assert_array_equal(other.status, runs[0].status)
    assert {"converged", "stalled"} <= set(runs[0].status)


def test_bad_worker_counts_are_refused(robot):
    for workers, solver in ((0, "fabrik"), (2.5, "fabrik"), ("2", "dls"), (10**6, "fabrik")):
        with pytest.raises(ValueError, match="workers"):
            solve_batch(robot, [[0.4, 0.4, 0.9]], workers=workers, solver=solver)


@pytest.mark.parametrize("with_normal", [True, False])
def test_a_batch_row_as_a_result_is_the_one_target_judges(robot, with_normal):
    _, P, N = random_targets(robot, 10, 4)
    N = N if with_normal else None
    batch = solve_batch(robot, P, N, tol=1e-6, constraints=True, variant="cone")
    assert len(set(batch.status)) > 1  # some answers break a limit under the cone reading
    for i in range(len(P)):
        row = batch.result(i, robot, time_s=0.5, info={"k": i})
        problem = Problem.make(robot, (P[i], N[i]) if with_normal else P[i], 1e-6)
        out = SolverOutput(batch.q[i], int(batch.iterations[i]), np.zeros(0), Status.CONVERGED)
        alone = judge(problem, out, solver="fabrik", time_s=0.5)
        assert row.status == alone.status and row.reached == alone.reached
        assert row.position_error_m == pytest.approx(alone.position_error_m, abs=1e-12)
        if with_normal:
            assert row.normal_error_rad == pytest.approx(alone.normal_error_rad, abs=1e-12)
        else:
            assert row.normal_error_rad is None and alone.normal_error_rad is None
        assert row.worst_margin == pytest.approx(alone.worst_margin, abs=1e-12)
        np.testing.assert_allclose(row.normal, alone.normal, atol=1e-12)
        np.testing.assert_array_equal(row.q, alone.q)
        assert row.info == {"k": i} and row.time_s == 0.5
        assert row.constraints.ok == alone.constraints.ok  # the report, built from the robot


def test_a_batch_leaves_the_callers_arrays_writable(robot):
    positions = np.array([[0.4, 0.4, 0.9], [0.3, -0.2, 0.8]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    starts = np.zeros((2, robot.nq))
    solve_batch(robot, positions, normals, tol=1e-4, q0=starts)
    for arr in (positions, normals, starts):
        assert arr.flags.writeable
    positions[0, 0] = 0.41  # the caller's to change
