"""Malformed and extreme input: a clear ValueError naming the argument before any work, or
an honest status; never another exception, a traceback or a silent success."""

import math

import numpy as np
import pytest

from hretr_bench import Robot, Status, Target, solve, solve_batch, solvers
from hretr_bench.cli import main
from hretr_bench.problem import default_normal_tol
from hretr_bench.validation import MAX_ITER_CAP

TABLE3 = ([0.4, 0.4, 0.9], [0.0, 0.0, 1.0])
ONE_TARGET = [[0.4, 0.4, 0.9]]


def _solve(**kwargs):
    return lambda robot: solve(robot, TABLE3, **kwargs)


def _batch(**kwargs):
    args = {"positions": ONE_TARGET} | kwargs
    return lambda robot: solve_batch(robot, **args)


BAD = [
    # the iteration cap, beyond what a solver takes (IPOPT counts in a C int)
    ("fabrik max_iter 1e12", _solve(max_iter=10**12), "max_iter must be at most 2,147,483,647"),
    ("ipopt max_iter 1e12", _solve(solver="ipopt", max_iter=10**12), "max_iter must be at most"),
    ("batch max_iter 2**63", _batch(max_iter=2**63), "max_iter must be at most"),
    ("max_iter 1e30", _solve(max_iter=10**30), "max_iter must be at most"),
    # option values of the wrong type
    ("delta_theta_rad str", _solve(delta_theta_rad="1"), "delta_theta_rad must be a number"),
    ("stall_iterations str", _solve(stall_iterations="5"), "stall_iterations must be an int"),
    ("stall_iterations 2.5", _solve(stall_iterations=2.5), "stall_iterations must be an int"),
    ("leg_rules None", _solve(leg_rules=None), "leg_rules must be a sequence"),
    ("refine 'no'", _solve(refine="no"), "refine must be True or False"),
    ("dls max_step_rad str", _solve(solver="dls", max_step_rad="0.3"), "max_step_rad must be"),
    ("dls rounds 0", _solve(solver="dls", projection_rounds=0), "projection_rounds"),
    ("ipopt linear_solver", _solve(solver="ipopt", linear_solver="nope"), "linear_solver must"),
    ("ipopt record_history", _solve(solver="ipopt", record_history=1), "record_history"),
    ("dls-qp qp_solver", _solve(solver="dls-qp", qp_solver="osqp"), "qp_solver must be one of"),
    (
        "dls-qp limit_gain 0",
        _solve(solver="dls-qp", limit_gain=0.0),
        r"limit_gain = 0.0 is outside \(0, 1\]",
    ),
    ("sqp hessian", _solve(solver="sqp", hessian="bfgs"), "hessian must be one of"),
    ("sqp fallback", _solve(solver="sqp", fallback="ipopt"), "fallback must be one of"),
    ("sqp radius", _solve(solver="sqp", radius_rad=-1.0), "radius_rad"),
    # the restart policy, checked before any solve
    ("restarts -1", _solve(restarts=-1), "restarts must be an integer >= 0, got -1"),
    ("restarts 2.5", _solve(restarts=2.5), "restarts must be an integer >= 0, got 2.5"),
    ("restarts True", _solve(restarts=True), "restarts must be an integer >= 0, got True"),
    ("restarts str", _solve(solver="sqp", restarts="8"), "restarts must be an integer"),
    ("seed -3", _solve(restarts=2, seed=-3), "seed must be an integer >= 0, got -3"),
    ("batch restarts", _batch(restarts=-2), "restarts must be an integer >= 0"),
    # batch flags, checked before the kernel runs
    ("batch constraints 'no'", _batch(constraints="no"), "constraints must be True or False"),
    ("batch constraints None", _batch(constraints=None), "constraints must be True or False"),
    ("batch chain 'no'", _batch(chain="no"), "chain must be True or False"),
    ("batch solver", _batch(solver="nope"), "unknown solver 'nope'"),
    # targets and positions
    ("complex position", lambda r: solve(r, [0.4 + 1j, 0.4, 0.9]), "must be real numbers"),
    ("complex batch", _batch(positions=np.array([[0.4 + 1j, 0.4, 0.9]])), "real numbers"),
    ("empty batch", _batch(positions=np.zeros((0, 3))), "positions is empty"),
    ("string batch", _batch(positions=[["a", "b", "c"]]), "positions must be an array"),
    ("string position", lambda r: solve(r, ["a", "b", "c"]), "target position must be"),
    ("not a robot", lambda r: solve("robot", TABLE3), "robot must be a hretr_bench.Robot"),
    # the evaluator's tolerances
    ("check nan", lambda r: r.check(np.zeros(12), angle_tol_rad=math.nan), "angle_tol_rad"),
    ("check nan length", lambda r: r.check(np.zeros(12), length_tol_m=math.nan), "length_tol_m"),
    ("check negative", lambda r: r.check(np.zeros(12), angle_tol_rad=-1e-9), ">= 0"),
    # the robots
    ("paper foo", lambda r: Robot.paper(foo=1), r"Robot.paper: unknown option\(s\) \['foo'\]"),
    ("uniform foo", lambda r: Robot.uniform(3, foo=1), "Robot.uniform: unknown option"),
    ("uniform 2.5", lambda r: Robot.uniform(2.5), "n_modules must be an integer"),
]


@pytest.mark.parametrize(("case", "call", "match"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_a_value_error_naming_the_argument(robot, case, call, match):
    if "ipopt" in case and "ipopt" not in solvers.available():
        pytest.skip("IPOPT is not installed")
    with pytest.raises(ValueError, match=match):
        call(robot)


def test_a_nan_tolerance_no_longer_hides_broken_limits(robot):
    q = np.full(robot.nq, 0.7)  # breaks several limits
    assert not robot.check(q).ok
    with pytest.raises(ValueError):
        robot.check(q, angle_tol_rad=math.nan, length_tol_m=math.nan)


@pytest.mark.filterwarnings("error::RuntimeWarning")  # no overflow on the way either
@pytest.mark.parametrize("name", solvers.available())
@pytest.mark.parametrize("position", [[1e160, 0.0, 0.0], [-1e300, 1e300, 1e300], [0, 0, 1e155]])
def test_huge_coordinates_are_unreachable_for_every_solver(robot, name, position):
    res = solve(robot, Target(position), solver=name)
    assert res.status is Status.UNREACHABLE and np.all(np.isfinite(res.q))
    # the error is the distance to the real target, not to a stand-in
    assert res.position_error_m == pytest.approx(math.hypot(*position), rel=1e-12)
    assert len(res.history) == res.iterations
    if res.iterations:
        assert res.history[-1] == pytest.approx(res.position_error_m, rel=1e-12)


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_huge_coordinates_in_a_batch(robot):
    positions = [[1e300, 1e300, 1e300], [0.4, 0.4, 0.9], [0.0, -1e200, 0.0], [0, 0, -0.421875]]
    batch = solve_batch(robot, positions)
    assert batch.status.tolist()[:3] == ["unreachable", "converged", "unreachable"]
    assert batch.position_error_m[0] == pytest.approx(math.sqrt(3) * 1e300, rel=1e-12)
    # the near targets are solved exactly as alone (a far one beside them changes nothing)
    for i in (1, 3):
        alone = solve(robot, positions[i])
        np.testing.assert_array_equal(batch.q[i], alone.q)


@pytest.mark.parametrize("backend", ["compiled", "reference"])
def test_the_largest_cap_allocates_only_what_the_iterations_use(robot, backend):
    # a history of 2**31 floats would be 16 GiB: it must grow with the iterations instead
    res = solve(robot, TABLE3, max_iter=MAX_ITER_CAP, backend=backend)
    assert res.converged and len(res.history) == res.iterations < 100
    # near full reach FABRIK converges like 1/iterations: thousands, past the first buffer
    near = Target([0.05, 0.0, 1.1985])
    slow = solve(robot, near, tol=1e-7, max_iter=MAX_ITER_CAP, constraints=False, backend=backend)
    assert slow.converged and len(slow.history) == slow.iterations > 1000
    assert slow.history[-1] <= 1e-7 < slow.history[-2]


@pytest.mark.parametrize("name", [n for n in solvers.available() if n not in solvers.PEERS])
def test_a_one_module_trunk_turns_its_normal_in_place(name):
    # the tip of a one-module trunk is P1, fixed: only the normal can be asked for
    robot = Robot.uniform(1)
    tilt = math.radians(17.0)
    target = Target([0.0, 0.0, 0.2], [math.sin(tilt), 0.0, math.cos(tilt)])
    res = solve(robot, target, solver=name, tol=1e-8)
    assert res.status is Status.CONVERGED and res.iterations >= 1, res.info
    assert res.normal_error_rad <= default_normal_tol(robot, 1e-8)


@pytest.mark.parametrize("backend", ["compiled", "reference"])
def test_a_start_on_the_target_with_the_wrong_normal_iterates(robot, backend):
    first = solve(robot, TABLE3, tol=1e-9)
    turned = Target(TABLE3[0], [0.1, 0.0, 1.0])
    res = solve(robot, turned, tol=1e-9, q0=first.q, backend=backend)
    assert res.iterations >= 1  # the tip is there already; the normal is not
    assert res.status is not Status.MAX_ITERATIONS or res.iterations == 500


@pytest.mark.parametrize(
    ("argv", "code", "needle"),
    [
        (
            ["solve", "--target", "0.4", "0.4", "0.9", "--max-iter", "1000000000000"],
            2,
            "--max-iter",
        ),
        (["solve", "--target", "1e300", "1e300", "1e300", "--json"], 1, '"unreachable"'),
        (["solve", "--target", "0.4", "0.4", "0.9", "--tol-mm", "nan"], 2, "--tol-mm"),
        (["run", "perf", "--out", "/proc/no/such/dir"], 2, "cannot write"),
    ],
)
def test_cli_extreme_input(capsys, argv, code, needle):
    got = main(argv)
    out, err = capsys.readouterr()
    assert got == code and needle in out + err
    assert "Traceback" not in err
    if code == 2:
        assert out == "" and len(err.strip().splitlines()) == 1  # one line
