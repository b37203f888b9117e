"""The solver registry: a solver is its module plus one registration.

A solver registered from outside the package, with its properties, is run by the
experiments where those properties fit, with no experiment edited.
"""

import numpy as np
import pandas as pd
import pytest

from hretr_bench import Robot, experiments, solve, solve_batch, solvers
from hretr_bench.result import BatchOutput


@pytest.fixture
def outside_dls():
    """DLS under another name, as a user would register it, with a batch path of its own
    that takes no ``workers``; removed again after the test."""
    dls = solvers.get("dls")
    calls = []

    def batch(batch_problem, **options):
        calls.append(len(batch_problem))
        outs = [dls.solve(batch_problem.problem(i), **options) for i in range(len(batch_problem))]
        return BatchOutput(
            np.array([o.q for o in outs]),
            np.array([o.iterations for o in outs]),
            np.array([o.status.value for o in outs]),
        )

    solvers.register("outside-dls", dls.solve, batch)
    yield calls
    solvers.unregister("outside-dls")


def test_a_solver_registered_from_outside_joins_the_comparison(outside_dls, tmp_path):
    assert solvers.ours()[-1] == "outside-dls"  # after the package's own
    assert "outside-dls" in solvers.select(batch=True)
    experiments.run("compare", tmp_path, quick=True, progress=False)
    table = pd.read_csv(tmp_path / "quick" / "compare.csv")
    ours = table[table["solver"] == "outside-dls"].reset_index(drop=True)
    dls = table[table["solver"] == "dls"].reset_index(drop=True)
    assert len(ours) == len(dls) > 0
    for column in ("status", "iterations", "position_error_m", "worst_margin"):
        assert ours[column].tolist() == dls[column].tolist()


def test_a_batch_path_without_workers_is_called_without_them(outside_dls, robot):
    positions = np.array([[0.4, 0.4, 0.9], [0.3, -0.2, 0.8]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    got = solve_batch(robot, positions, normals, solver="outside-dls", tol=1e-4, workers=1)
    assert outside_dls == [2]
    want = solve_batch(robot, positions, normals, solver="dls", tol=1e-4)
    np.testing.assert_array_equal(got.q, want.q)
    assert got.status.tolist() == want.status.tolist()


def test_selection_by_declared_properties():
    assert solvers.select(takes="objective") == ["sqp", "ipopt"]
    assert solvers.select(takes="polish") == ["fabrik", "fabrik-plus"]
    assert solvers.select(batch=True) == ["fabrik"]
    assert not set(solvers.ours()) & set(solvers.PEERS)
    assert set(solvers.peers()) <= set(solvers.PEERS)
    assert solvers.declaration("ipopt").timing_options == {"record_history": False}
    assert solvers.declaration("fabrik").variants["reference"] == {"backend": "reference"}


def test_a_registration_is_checked_and_undone():
    with pytest.raises(ValueError, match="unknown shared option"):
        solvers.register("bad", solvers.get("dls").solve, takes=("scenery",))
    with pytest.raises(ValueError, match="callables"):
        solvers.register("bad", "not a function")
    with pytest.raises(ValueError, match="unknown solver 'never-registered'"):
        solvers.unregister("never-registered")
    solvers.register("another-dls", solvers.get("dls").solve, takes="polish")
    try:
        assert solvers.select(takes="polish")[-1] == "another-dls"
        result = solve(Robot.paper(), ([0.4, 0.4, 0.9], [0, 0, 1]), solver="another-dls", tol=1e-4)
        assert result.solver == "another-dls" and result.converged
    finally:
        solvers.unregister("another-dls")
    assert "another-dls" not in solvers.available()
    with pytest.raises(ValueError, match="unknown solver 'another-dls'"):
        solvers.get("another-dls")
