"""Outside IK libraries as peers: registered when installed, named with their install line
when not, and judged by the shared model like every solver.

Each peer's tests skip cleanly when its library is missing (``pytest.importorskip``); the
pink adapter is the one CI installs (docs/peers.md: ``pip install -e ".[test,pink]"``).
"""

import importlib.util

import numpy as np
import pytest

from hretr_bench import Status, Target, paper, solve, solvers
from hretr_bench.problem import default_normal_tol
from hretr_bench.solvers import _peer
from hretr_bench.targets import random_targets

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
# peer name -> the module its adapter needs
LIBRARIES = {
    "pink": "pink",
    "pink-limits": "pink",
    "ikpy": "ikpy",
    "trac-ik": "trac_ik",
    "rtb": "roboticstoolbox",
    "pybullet": "pybullet",
}


def test_every_peer_is_available_or_says_what_to_install():
    assert set(solvers.PEERS) == set(LIBRARIES)
    missing = solvers.unavailable()
    for name, module in LIBRARIES.items():
        if importlib.util.find_spec(module) is None:
            assert name not in solvers.available()
            assert "pip install" in missing[name] and "hretr-bench[" in missing[name]
            with pytest.raises(solvers.UnknownSolverError, match="not available"):
                solvers.get(name)
        else:
            assert name in solvers.peers()


def test_the_base_solvers_do_not_depend_on_any_peer():
    assert {"fabrik", "dls", "fabrik-plus"} <= set(solvers.available())
    assert not set(solvers.PEERS) & {"fabrik", "dls", "fabrik-plus", "ipopt"}


def test_mechanism_margins_agree_with_check(any_robot, rng):
    Q = rng.uniform(-0.6, 0.6, (20, any_robot.nq))
    margins = _peer.mechanism_margins(any_robot, Q)
    for q, row in zip(Q, margins, strict=True):
        report = any_robot.check(q)
        cone = np.cos(q[0::2]) * np.cos(q[1::2]) - np.cos(any_robot.theta_max_rad)
        np.testing.assert_allclose(row[: any_robot.n_modules], cone, atol=1e-15)
        legs = np.concatenate(
            [report.margins[k].ravel() for k in ("leg_length", "leg_u", "spherical")]
        )
        np.testing.assert_allclose(row[any_robot.n_modules :], legs, atol=1e-12)
        assert (row.min() >= 0) == report.ok or abs(row.min()) < 1e-9


def test_full_pose_rotation_has_the_target_normal_and_the_start_spin(robot, rng):
    q0 = rng.uniform(-0.3, 0.3, robot.nq)
    n = np.array([0.3, -0.2, 0.9])
    n /= np.linalg.norm(n)
    R = _peer.full_pose_rotation(robot, q0, n)
    np.testing.assert_allclose(R[:, 2], n, atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    start = _peer.end_rotation(robot, q0)
    np.testing.assert_allclose(_peer.full_pose_rotation(robot, q0, start[:, 2]), start, atol=1e-12)


@pytest.mark.parametrize("name", list(LIBRARIES))
def test_a_peer_is_judged_by_the_shared_model(robot, name):
    pytest.importorskip(LIBRARIES[name])
    _, positions, normals = random_targets(robot, 6, seed=7)
    reached = 0
    for p, n in zip(positions, normals, strict=True):
        res = solve(robot, Target(p, n), solver=name, tol=1e-6)
        assert res.solver == name and res.q.shape == (robot.nq,)
        normal_tol = default_normal_tol(robot, 1e-6)
        on_target = res.position_error_m <= 1e-6 and res.normal_error_rad <= normal_tol
        assert res.reached == on_target
        reached += on_target
        # the framework's verdict, never the library's: converged only with every limit
        if res.converged:
            assert on_target and robot.check(res.q).ok
        elif on_target:
            assert res.status is Status.INFEASIBLE and not robot.check(res.q).ok
        assert len(res.history) == res.iterations >= 1
    assert reached >= 3, f"{name}: {reached} of 6 reached"


def test_pink_with_the_mechanism_limits_keeps_them(robot):
    pytest.importorskip("pink")
    _, positions, normals = random_targets(robot, 8, seed=7)
    for p, n in zip(positions, normals, strict=True):
        res = solve(robot, Target(p, n), solver="pink-limits", tol=1e-6)
        assert res.constraints_ok, res.constraints.summary()
        assert res.info["mechanism_limits"] is True
    # without them, pink breaks a leg stroke on the paper's own target
    free = solve(robot, TABLE3, solver="pink", tol=1e-6)
    assert free.status is Status.INFEASIBLE
    assert any(v.kind == "leg_length" for v in free.constraints.violations)


def test_peer_options_are_validated(robot):
    pytest.importorskip("pink")
    with pytest.raises(ValueError, match="box_restarts must be an integer >= 0"):
        solve(robot, TABLE3, solver="pink", box_restarts=-1)
    with pytest.raises(ValueError, match="restarts must be an integer >= 0"):  # the policy's
        solve(robot, TABLE3, solver="pink", restarts=-1)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['nope'\]"):
        solve(robot, TABLE3, solver="pink", nope=1)
    with pytest.raises(ValueError, match="qp_solver must be one of the installed"):
        solve(robot, TABLE3, solver="pink", qp_solver="no-such-qp")
    with pytest.raises(ValueError, match="mechanism_limits is always True"):
        solve(robot, TABLE3, solver="pink-limits", mechanism_limits=False)
