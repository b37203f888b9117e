"""The contract every registered solver keeps, judged by the shared model.

Parametrised over ``solvers.available()`` less the outside-library peers (which know only
the URDF's joint box and are held to their own contract in test_peers.py): a solver added
to the registry is held to the same targets, statuses and errors. Solver-specific behaviour
lives in test_<solver>.py.
"""

import numpy as np
import pytest

from hretr_bench import Status, Target, paper, solve, solve_batch, solvers
from hretr_bench.problem import default_normal_tol
from hretr_bench.targets import random_targets

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
SOLVERS = solvers.ours()


def test_ours_are_every_builtin_solver_but_the_peers_in_the_comparisons_order():
    builtin = [name for name in solvers._BUILTIN if name not in solvers.PEERS]
    assert SOLVERS == builtin == ["fabrik", "fabrik-plus", "dls", "dls-qp", "sqp", "ipopt"]


@pytest.mark.parametrize("name", SOLVERS)
def test_table3_target(any_robot, name):
    robot = any_robot
    res = solve(robot, TABLE3, solver=name, tol=1e-6, max_iter=1000)
    assert res.status is Status.CONVERGED and res.solver == name
    assert res.position_error_m <= 1e-6 and res.normal_error_rad <= default_normal_tol(robot, 1e-6)
    assert res.reached
    assert robot.check(res.q).ok and res.constraints_ok
    assert res.q.shape == (robot.nq,) and len(res.history) == res.iterations >= 1
    # the points are Pinocchio's FK of the answer, not the solver's own
    np.testing.assert_array_equal(res.points, robot.forward(res.q)[0])


@pytest.mark.parametrize("name", SOLVERS)
def test_seeded_random_targets_and_no_false_success(any_robot, name):
    robot = any_robot
    _, positions, normals = random_targets(robot, 30, seed=2718)
    solved = 0
    for p, n in zip(positions, normals, strict=True):
        res = solve(robot, Target(p, n), solver=name, tol=1e-6, max_iter=1000)
        if res.converged:
            solved += 1
            points, normal = robot.forward(res.q)
            assert np.linalg.norm(points[-1] - p) <= 1e-6
            assert robot.check(res.q).ok
        else:
            assert res.status in (Status.STALLED, Status.MAX_ITERATIONS, Status.FAILED)
    assert solved == 30, f"{name}: {solved}/30"  # as measured, every solver, both models


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize("position", [[0.0, 0.0, 1.3], [1.5, 0.0, 0.2]])
def test_unreachable_target_gets_an_honest_status(robot, name, position):
    res = solve(robot, Target(position), solver=name, tol=1e-6)
    assert res.status is Status.UNREACHABLE and not res.converged
    assert np.all(np.isfinite(res.q))
    d_t = np.linalg.norm(np.asarray(position) - robot.p1_m)
    assert res.position_error_m >= d_t - robot.reach_m - 1e-12


@pytest.mark.parametrize("name", SOLVERS)
def test_unknown_option_is_refused_by_name(robot, name):
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['no_such_option'\]"):
        solve(robot, TABLE3, solver=name, no_such_option=1)


@pytest.mark.parametrize("name", SOLVERS)
def test_solve_batch_is_solve_target_by_target(any_robot, name):
    robot = any_robot
    q_true, positions, normals = random_targets(robot, 4, seed=99)
    positions = np.vstack([positions, [[1.5, 0.0, 0.2]]])
    normals = np.vstack([normals, [[0.0, 0.0, 1.0]]])
    batch = solve_batch(robot, positions, normals, tol=1e-6, solver=name)
    assert batch.solver == name and len(batch) == 5
    for i in range(5):
        one = solve(robot, Target(positions[i], normals[i]), solver=name, tol=1e-6)
        assert batch.status[i] == one.status.value
        assert batch.iterations[i] == one.iterations
        np.testing.assert_array_equal(batch.q[i], one.q)  # the same bits
    assert batch.status[-1] == "unreachable"


def test_a_solver_whose_dependency_is_missing_says_what_to_install(robot, monkeypatch):
    real = solvers.importlib.util.find_spec
    monkeypatch.setattr(
        solvers, "_REGISTRY", {k: v for k, v in solvers._REGISTRY.items() if k != "ipopt"}
    )
    monkeypatch.setattr(solvers, "_MISSING", {})
    monkeypatch.setattr(
        solvers.importlib.util,
        "find_spec",
        lambda name, *args: None if name == "casadi" else real(name, *args),
    )
    assert "ipopt" not in solvers.available() and "fabrik" in solvers.available()
    assert solvers.unavailable()["ipopt"].endswith("pip install casadi")
    with pytest.raises(solvers.UnknownSolverError, match="not available: it needs casadi"):
        solve(robot, TABLE3, solver="ipopt")


def test_settings_validated_once_still_refuse_an_equal_value_of_another_type(robot):
    # 1 is valid, True and 1.0 (equal to 1 as dictionary keys) are not
    assert solve(robot, [0.4, 0.4, 0.9], stall_iterations=1).info["variant"] == "both"
    for bad in (True, 1.0):
        with pytest.raises(ValueError, match="stall_iterations must be an integer"):
            solve(robot, [0.4, 0.4, 0.9], stall_iterations=bad)
    # an unhashable value is validated each time
    assert solve(robot, [0.4, 0.4, 0.9], leg_rules=["leg_length"]).iterations > 0
