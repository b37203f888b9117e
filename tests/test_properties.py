"""Property-based tests over the public API (hypothesis), seeded and bounded.

``derandomize`` makes every run draw the same examples, so CI is deterministic; the example
counts keep the file to a few seconds.
"""

import io
import math
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hretr_bench import Robot, Status, Target, solve, solve_batch
from hretr_bench.cli import main
from hretr_bench.problem import default_normal_tol
from hretr_bench.targets import random_targets

ROBOT = Robot.paper()
BOUNDED = settings(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)

coordinate = st.one_of(
    st.floats(-1.5, 1.5, allow_nan=False),  # around the workspace, beyond the reach too
    st.sampled_from([0.0, 0.2, 1.2, 1e6, -1e200, 1e300]),  # on the axis, at P1, far away
)
position = st.lists(coordinate, min_size=3, max_size=3)
normal = st.one_of(
    st.none(),
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3).filter(
        lambda n: math.hypot(*n) > 1e-3
    ),
)
tolerance = st.floats(1e-9, 1e-2)
iteration_cap = st.integers(1, 60)


@settings(BOUNDED, max_examples=60)
@given(
    p=position,
    n=normal,
    tol=tolerance,
    max_iter=iteration_cap,
    constraints=st.booleans(),
    solver=st.sampled_from(["fabrik", "dls"]),
)
def test_every_status_agrees_with_the_shared_model(p, n, tol, max_iter, constraints, solver):
    res = solve(
        ROBOT, Target(p, n), solver=solver, tol=tol, max_iter=max_iter, constraints=constraints
    )
    points, end = ROBOT.forward(res.q)
    error = math.hypot(*(points[-1] - np.asarray(p, dtype=float)))
    assert res.position_error_m == pytest.approx(error, rel=1e-9, abs=1e-15)
    reached = error <= tol and (n is None or res.normal_error_rad <= default_normal_tol(ROBOT, tol))
    assert res.reached == reached  # the judge's one rule, against its definition
    feasible = ROBOT.check(res.q).ok
    if res.status is Status.CONVERGED:  # never unless the model confirms it
        assert reached and (feasible or not constraints)
    elif res.status is Status.INFEASIBLE:
        assert reached and constraints and not feasible
    else:
        assert not reached
        assert (res.status is Status.UNREACHABLE) == ROBOT.beyond_reach(np.asarray(p, float))
    assert len(res.history) == res.iterations <= max_iter


@settings(BOUNDED, max_examples=25)
@given(
    targets=st.lists(
        st.tuples(position, normal.filter(lambda n: n is not None)), min_size=1, max_size=6
    ),
    tol=tolerance,
    chain=st.booleans(),
    constraints=st.booleans(),
)
def test_solve_batch_agrees_with_solve_target_by_target(targets, tol, chain, constraints):
    positions = np.array([t[0] for t in targets], dtype=float)
    normals = np.array([t[1] for t in targets], dtype=float)
    batch = solve_batch(
        ROBOT, positions, normals, tol=tol, max_iter=60, chain=chain, constraints=constraints
    )
    q = ROBOT.q_home()
    for i in range(len(targets)):
        one = solve(
            ROBOT,
            Target(positions[i], normals[i]),
            tol=tol,
            max_iter=60,
            q0=q if chain else None,
            constraints=constraints,
        )
        assert batch.status[i] == one.status.value
        assert batch.iterations[i] == one.iterations
        np.testing.assert_allclose(batch.q[i], one.q, atol=1e-12)
        q = one.q


@settings(BOUNDED, max_examples=80)
@given(
    q=st.lists(st.floats(-1.2, 1.2, allow_nan=False), min_size=12, max_size=12),
    tols=st.lists(st.floats(0.0, 0.1, allow_nan=False), min_size=4, max_size=4),
)
def test_check_is_monotone_in_its_tolerances(q, tols):
    a_lo, a_hi = sorted(tols[:2])
    l_lo, l_hi = sorted(tols[2:])
    strict = ROBOT.check(q, angle_tol_rad=a_lo, length_tol_m=l_lo)
    loose = ROBOT.check(q, angle_tol_rad=a_hi, length_tol_m=l_hi)

    def broken(report):
        return {(v.kind, v.module, v.leg) for v in report.violations}

    assert broken(loose) <= broken(strict)  # a looser allowance never adds a violation
    assert strict.ok <= loose.ok
    assert strict.worst_margin == loose.worst_margin  # the margins do not depend on it


TOKENS = st.sampled_from(
    [
        "fk",
        "solve",
        "run",
        "--target",
        "--normal",
        "--solver",
        "--tol-mm",
        "--max-iter",
        "--json",
        "--deg",
        "--no-constraints",
        "--leg-frames",
        "paper",
        "--quick",
        "0",
        "0.4",
        "-1e-3",
        "1e300",
        "nan",
        "inf",
        "abc",
        "fabrik",
        "dls",
        "nope",
        "-5",
        "2147483648",
        "table3-x",
        "",
    ]
)


@settings(BOUNDED, max_examples=150)
@given(argv=st.lists(TOKENS, min_size=1, max_size=9))
def test_the_cli_never_prints_a_traceback(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own usage errors exit 2
            code = exc.code
    assert code in (0, 1, 2), (argv, code)
    assert "Traceback" not in err.getvalue(), argv
    if code == 2:
        assert err.getvalue().strip(), argv  # something says what was wrong


JUNK = [None, "x", "", b"1", 1j, math.nan, math.inf, -1, 0, 2.5, 10**40, [], [1, 2], [[1]], {}]
any_value = st.one_of(st.sampled_from(JUNK), st.floats(), st.integers(-5, 10**20), st.booleans())


@settings(BOUNDED, max_examples=200)
@given(
    target=st.one_of(position, any_value, st.tuples(position, any_value)),
    solver=st.one_of(st.sampled_from(["fabrik", "dls"]), any_value),
    tol=st.one_of(tolerance, any_value),
    max_iter=st.one_of(iteration_cap, any_value),
    q0=st.one_of(st.none(), any_value, st.lists(st.floats(), min_size=12, max_size=12)),
    constraints=st.one_of(st.booleans(), any_value),
    options=st.dictionaries(
        st.sampled_from(["delta_theta_rad", "stall_iterations", "variant", "refine", "nope"]),
        any_value,
        max_size=2,
    ),
)
def test_bad_input_raises_value_error_and_nothing_else(
    target, solver, tol, max_iter, q0, constraints, options
):
    if solver == "dls":
        options = {}  # FABRIK's option names
    try:
        res = solve(
            ROBOT,
            target,
            solver=solver,
            tol=tol,
            max_iter=max_iter,
            q0=q0,
            constraints=constraints,
            **options,
        )
    except ValueError:
        return
    # accepted: then the input was valid and the answer is judged like any other
    assert isinstance(res.status, Status) and np.all(np.isfinite(res.q))
    if res.converged:
        assert res.position_error_m <= tol


QP_OPTIONS = {
    "sqp": ["hessian", "fallback", "radius_rad", "penalty", "step_tol_rad", "nope"],
    "dls-qp": ["qp_solver", "limit_gain", "max_step_rad", "damping", "nope"],
}


_, _REACHABLE_P, _REACHABLE_N = random_targets(ROBOT, 6, seed=12)
reachable = st.sampled_from(
    [(tuple(p), tuple(n)) for p, n in zip(_REACHABLE_P, _REACHABLE_N, strict=True)]
)


@settings(BOUNDED, max_examples=200)
@given(
    solver=st.sampled_from(sorted(QP_OPTIONS)),
    target=st.one_of(
        reachable, st.tuples(position, normal), any_value, st.tuples(position, any_value)
    ),
    # counts: small ones or junk (a huge valid count would only make the test slow)
    max_iter=st.one_of(st.integers(1, 30), st.sampled_from(JUNK)),
    restarts=st.one_of(st.integers(0, 2), st.sampled_from(JUNK)),
    seed=st.one_of(st.integers(0, 5), any_value),
    data=st.data(),
)
def test_the_qp_solvers_and_the_restart_policy_refuse_junk_and_judge_the_rest(
    solver, target, max_iter, restarts, seed, data
):
    """The two QP solvers and the restart policy every solver shares: bad input is a
    ValueError before any work, anything accepted is judged like every answer (a success
    never beyond what the shared model confirms)."""
    options = data.draw(st.dictionaries(st.sampled_from(QP_OPTIONS[solver]), any_value, max_size=2))
    try:
        res = solve(
            ROBOT, target, solver=solver, max_iter=max_iter, restarts=restarts, seed=seed,
            **options,
        )  # fmt: skip
    except ValueError:
        return
    assert isinstance(res.status, Status) and np.all(np.isfinite(res.q))
    if res.converged:
        assert res.reached and ROBOT.check(res.q).ok
    attempts = res.info.get("restarts", [])
    assert len(attempts) <= 1 + restarts
