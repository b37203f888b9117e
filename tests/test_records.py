import numpy as np
import pytest

from hretr_bench import BatchProblem, Problem, Robot, Target, solve, solvers
from hretr_bench.result import BatchOutput, SolverOutput, Status, judge, judge_batch


def test_target_normalises_and_freezes():
    t = Target([0.4, 0.4, 0.9], [0, 0, 2.0])
    np.testing.assert_array_equal(t.normal, [0, 0, 1.0])
    with pytest.raises(ValueError):
        t.position[0] = 1.0
    assert Target((0, 0, 1)).normal is None


@pytest.mark.parametrize(
    ("position", "normal", "match"),
    [
        ([np.nan, 0, 1], None, "position"),
        ([0, 0], None, "position"),
        ([0, 0, np.inf], None, "position"),
        ("abc", None, "position"),
        ([0, 0, 1], [0, 0, 0], "normal"),
        ([0, 0, 1], [np.nan, 0, 1], "normal"),
        ([0, 0, 1], [1, 0], "normal"),
    ],
)
def test_bad_targets_raise(position, normal, match):
    with pytest.raises(ValueError, match=match):
        Target(position, normal)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tol": -1e-6}, "tol"),
        ({"tol": 0.0}, "tol"),
        ({"tol": float("nan")}, "tol"),
        ({"max_iter": 0}, "max_iter"),
        ({"max_iter": 2.5}, "max_iter"),
        ({"q0": np.zeros(3)}, "q"),
        ({"constraints": "yes"}, "constraints"),
    ],
)
def test_bad_problem_settings_raise(robot, kwargs, match):
    with pytest.raises(ValueError, match=match):
        Problem.make(robot, Target([0.4, 0.4, 0.9]), **kwargs)


def _problem(robot, target, constraints, tol=1e-9):
    return Problem.make(robot, target, tol=tol, constraints=constraints, normal_tol=1e-9)


def test_judge_uses_the_model_not_the_solver(robot):
    q = robot.q_home()
    q[0] = np.radians(45.0)  # past theta_max
    p_tip = robot.end_position(q)
    out = SolverOutput(q=q, iterations=3, history=np.zeros(3), status=Status.CONVERGED)

    def judged(target, constraints):
        return judge(_problem(robot, target, constraints), out, solver="x", time_s=0.0)

    reached = judged(Target(p_tip), True)
    assert reached.status is Status.INFEASIBLE and not reached.converged
    assert not reached.constraints_ok
    assert judged(Target(p_tip), False).status is Status.CONVERGED
    # a solver claiming convergence on a target it missed is not believed
    missed = judged(Target(p_tip - [0, 0, 1e-3]), False)  # nearer P1: within reach
    assert missed.status is Status.MAX_ITERATIONS
    assert missed.position_error_m == pytest.approx(1e-3)
    tilted = judged(Target(p_tip, [1, 0, 0]), False)
    assert tilted.status is Status.MAX_ITERATIONS and tilted.normal_error_rad > 0.1


def test_unreachable_is_the_frameworks_verdict_with_a_round_off_allowance(robot):
    # the FK of a configuration at full reach lands within round-off of the reach
    q = np.zeros(robot.nq)
    q[0], q[1] = 0.1, -0.05  # module 1 bent, the rest straight: |P_n - P1| = reach
    p_tip = robot.end_position(q)
    excess = np.linalg.norm(p_tip - robot.p1_m) - robot.reach_m
    assert abs(excess) <= robot.reach_allowance_m
    assert not robot.beyond_reach(p_tip)
    direction = (p_tip - robot.p1_m) / np.linalg.norm(p_tip - robot.p1_m)
    beyond = robot.p1_m + (robot.reach_m + 1e-9) * direction
    assert robot.beyond_reach(beyond)
    np.testing.assert_array_equal(robot.beyond_reach(np.stack([p_tip, beyond])), [False, True])
    stopped = SolverOutput(q=q, iterations=5, history=np.ones(5), status=Status.STALLED)
    far = judge(_problem(robot, Target(beyond), True), stopped, solver="x", time_s=0.0)
    assert far.status is Status.UNREACHABLE
    # a target beyond the reach by less than the tolerance is reached, and says so
    near = judge(_problem(robot, Target(beyond), True, tol=1e-8), stopped, solver="x", time_s=0)
    assert near.status is Status.CONVERGED


@pytest.mark.parametrize("constraints", [True, False])
def test_batch_judge_is_the_scalar_judge_vectorised(robot, constraints):
    rng = np.random.default_rng(3)
    Q = rng.uniform(-0.3, 0.3, (40, robot.nq))  # some break a limit
    tips, ends = robot.forward_many(Q)
    positions = tips + rng.normal(scale=1e-6, size=tips.shape) * (rng.random((40, 1)) < 0.5)
    positions[:4] = [[0, 0, 1.5], [2, 0, 0], [0, 0, 1.2 + 1e-9], [0.1, 0.2, 0.3]]
    own = rng.choice([s.value for s in Status], 40)
    batch = BatchProblem.make(robot, positions, ends, 1e-7, constraints=constraints)
    out = BatchOutput(Q, np.arange(40), own)
    many = judge_batch(batch, out, solver="x", time_s=0.0)
    statuses = set()
    for i in range(40):
        one = judge(
            batch.problem(i),
            SolverOutput(Q[i], i, np.zeros(i), Status(own[i])),
            solver="x",
            time_s=0.0,
        )
        assert many.status[i] == one.status.value
        assert many.position_error_m[i] == pytest.approx(one.position_error_m, abs=1e-12)
        assert many.normal_error_rad[i] == pytest.approx(one.normal_error_rad, abs=1e-12)
        assert many.worst_margin[i] == pytest.approx(one.constraints.worst_margin, abs=1e-12)
        statuses.add(one.status)
    assert {Status.CONVERGED, Status.UNREACHABLE} <= statuses
    if constraints:
        assert Status.INFEASIBLE in statuses


def test_unknown_solver_lists_the_available_ones():
    with pytest.raises(solvers.UnknownSolverError, match="available") as err:
        solvers.get("no-such-solver")
    assert isinstance(err.value, ValueError)
    for name in solvers.available():
        assert name in str(err.value)


def test_a_result_prints_as_one_line_and_summarises_in_a_few():
    robot = Robot.paper()
    res = solve(robot, Target([0.4, 0.4, 0.9], [0, 0, 1]), tol=1e-6)
    line = repr(res)
    assert str(res) == line and "\n" not in line and len(line) < 160
    assert line.startswith("<Result fabrik: converged, ") and f"{res.iterations} iterations" in line
    assert "[" not in line  # no array is dumped: q, the normal and the history stay attributes
    assert f"tip {res.position_error_m * 1e3:.3g} mm" in line and "deg" in line
    summary = res.summary().splitlines()
    assert len(summary) == 3 and "within tolerance" in summary[1]
    assert summary[2] == f"limits: {res.constraints.summary()}"
    missed = solve(robot, Target([3.0, 0.4, 0.9]), tol=1e-6)  # position only, out of reach
    assert "unreachable" in repr(missed) and "deg" not in repr(missed)
    assert "outside the tolerance" in missed.summary()
