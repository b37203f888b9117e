import numpy as np
import pytest

import solvers
from hretr_bench import Problem, Target
from hretr_bench.result import SolverOutput, Status, judge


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


def test_judge_uses_the_model_not_the_solver(robot):
    q = robot.q_home()
    q[0] = np.radians(45.0)  # past theta_max
    p_tip = robot.end_position(q)
    out = SolverOutput(q=q, iterations=3, history=np.zeros(3), status=Status.CONVERGED)
    common = dict(solver="x", tol_m=1e-9, normal_tol_rad=1e-9, time_s=0.0)
    reached = judge(robot, Target(p_tip), out, constraints=True, **common)
    assert reached.status is Status.INFEASIBLE and not reached.converged
    assert not reached.constraints_ok
    unconstrained = judge(robot, Target(p_tip), out, constraints=False, **common)
    assert unconstrained.status is Status.CONVERGED
    # a solver claiming convergence on a target it missed is not believed
    missed = judge(robot, Target(p_tip + [0, 0, 1e-3]), out, constraints=False, **common)
    assert missed.status is Status.MAX_ITERATIONS
    assert missed.position_error_m == pytest.approx(1e-3)
    tilted = judge(robot, Target(p_tip, [1, 0, 0]), out, constraints=False, **common)
    assert tilted.status is Status.MAX_ITERATIONS and tilted.normal_error_rad > 0.1


def test_unknown_solver_lists_the_available_ones():
    with pytest.raises(solvers.UnknownSolverError, match="available") as err:
        solvers.get("no-such-solver")
    assert isinstance(err.value, ValueError)
    for name in solvers.available():
        assert name in str(err.value)
