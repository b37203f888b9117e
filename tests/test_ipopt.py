import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from hretr_bench import Robot, Status, Target, paper, solve  # noqa: E402
from hretr_bench.limits import U_JOINT_ROWS  # noqa: E402
from hretr_bench.problem import default_normal_tol  # noqa: E402
from hretr_bench.solvers import _nlp, ipopt  # noqa: E402
from hretr_bench.targets import random_targets  # noqa: E402

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)


@pytest.mark.parametrize("robot_", [Robot.paper(), Robot.uniform(9)], ids=["paper", "uniform9"])
def test_symbolic_jacobian_equals_pinocchio(robot_, rng):
    # the symbolic chain itself is held equal to Pinocchio in tests/test_one_geometry.py
    q = ca.SX.sym("q", robot_.nq)
    R, p = _nlp.casadi_fk(robot_.model, robot_.end_frame_id, q)
    task = ca.vertcat(p, R[:, 2])
    f = ca.Function("f", [q], [ca.jacobian(task, q)])
    for _ in range(20):
        qv = rng.uniform(-1.2, 1.2, robot_.nq)
        np.testing.assert_allclose(np.array(f(qv)), robot_.jacobian(qv), atol=1e-12)


def _module_worst(report, k: int) -> float:
    return min(float(np.min(m[k])) for m in report.margins.values())


@pytest.mark.parametrize("u_rows", U_JOINT_ROWS)
@pytest.mark.parametrize("leg_frames", ["chain", "paper"])
def test_symbolic_constraints_agree_with_the_shared_evaluator(leg_frames, u_rows, rng):
    robot = Robot.paper(leg_frames=leg_frames)
    q = ca.SX.sym("q", robot.nq)
    rows = _nlp.limit_rows(robot, _nlp.NlpChain(robot, q, u_rows=u_rows))
    g, bounds = [], []
    for k in range(robot.n_modules):
        mine = [r for r in rows if r.module == k]
        g.append(ca.Function(f"g{k}", [q], [ca.vertcat(*(r.expr for r in mine))]))
        bounds.append((np.array([r.lower for r in mine]), np.array([r.upper for r in mine])))
    agree = np.zeros(robot.n_modules)
    for _ in range(300):
        qv = rng.uniform(-0.6, 0.6, robot.nq)
        report = robot.check(qv)
        for k in range(robot.n_modules):
            values = np.array(g[k](qv)).ravel()
            lo, hi = bounds[k]
            inside = bool(np.all(values >= lo - 1e-12) and np.all(values <= hi + 1e-12))
            assert inside == (_module_worst(report, k) >= -1e-12), (k, qv)
            agree[k] += inside
    assert np.all((agree > 0) & (agree < 300))  # both sides of the boundary, every module


@pytest.mark.parametrize("eps", [1e-4, 1e-6, 1e-9])
def test_table3_target(robot, eps):
    res = solve(robot, TABLE3, solver="ipopt", tol=eps)
    assert res.status is Status.CONVERGED, res.info
    assert res.position_error_m <= eps and robot.check(res.q).ok
    assert res.normal_error_rad <= default_normal_tol(robot, eps)
    assert res.info["ipopt_status"] == "Solve_Succeeded"
    assert len(res.history) == res.iterations


def test_built_once_and_reused(robot):
    solve(robot, TABLE3, solver="ipopt", tol=1e-7)
    again = solve(robot, TABLE3, solver="ipopt", tol=1e-7)
    assert again.info["build_time_s"] == 0.0 and again.converged


def test_warm_start_at_the_answer_stays_there(robot):
    first = solve(robot, TABLE3, solver="ipopt", tol=1e-8)
    again = solve(robot, TABLE3, solver="ipopt", tol=1e-8, q0=first.q)
    assert again.converged and again.iterations < first.iterations
    # least motion from the answer is the answer, up to the interior point's optimality tolerance
    np.testing.assert_allclose(again.q, first.q, atol=1e-4)


def test_position_only_target(robot):
    res = solve(robot, Target([0.3, -0.2, 0.8]), solver="ipopt", tol=1e-8)
    assert res.converged and res.normal_error_rad is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mu_strategy": "fast"}, "mu_strategy"),
        ({"backoff": -1.0}, "backoff"),
    ],
)
def test_bad_settings_raise(robot, kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve(robot, TABLE3, solver="ipopt", **kwargs)


def test_missing_ipopt_plugin_names_what_to_install(monkeypatch):
    monkeypatch.setattr(ipopt.ca, "has_nlpsol", lambda name: False)
    fresh = Robot.uniform(2)  # nothing cached for it
    with pytest.raises(RuntimeError, match="pip install"):
        solve(fresh, Target([0.0, 0.1, 0.35]), solver="ipopt")


def test_iteration_cap_is_kept_and_one_solver_serves_every_cap(robot):
    """The cap is the iteration callback's (IPOPT's own is fixed when the solver is
    built): a call with another cap, or a warm-up of one iteration, builds nothing."""
    res = solve(robot, TABLE3, solver="ipopt", tol=1e-9, max_iter=3)
    assert res.iterations == 3 and res.status is Status.MAX_ITERATIONS
    assert res.info["ipopt_status"] == "User_Requested_Stop"
    again = solve(robot, TABLE3, solver="ipopt", tol=1e-9)
    assert again.converged and again.info["build_time_s"] == 0.0
    assert again.iterations > 3


# ---------------------------------------------------------------------- the JIT
def _targets_for_jit():
    q, P, N = random_targets(Robot.paper(), 4, 21)
    return [TABLE3, *(Target(p, n) for p, n in zip(P, N, strict=True))]


@pytest.mark.skipif(ipopt.c_compiler() is None, reason="no C compiler for CasADi's JIT")
def test_the_jit_gives_the_virtual_machines_answers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may land in the working directory
    jit, vm = Robot.paper(), Robot.paper()
    for target in _targets_for_jit():
        a = solve(jit, target, solver="ipopt", tol=1e-7, jit=True)
        b = solve(vm, target, solver="ipopt", tol=1e-7)
        assert a.info["jit"] is True and b.info["jit"] is False
        assert a.status == b.status and a.iterations == b.iterations
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("compiler", "why"), [(None, "no C compiler"), ("/bin/false", "failed")])
def test_the_jit_falls_back_to_the_virtual_machine(monkeypatch, compiler, why):
    monkeypatch.setattr(ipopt, "c_compiler", lambda: compiler)
    res = solve(Robot.paper(), TABLE3, solver="ipopt", tol=1e-7, jit=True)
    ref = solve(Robot.paper(), TABLE3, solver="ipopt", tol=1e-7)
    assert res.info["jit"] is False and why in res.info["jit_fallback"]
    assert res.status == ref.status and np.array_equal(res.q, ref.q)


def test_paired_u_joint_rows_find_the_same_answers():
    sides, paired = Robot.paper(), Robot.paper()
    for i, target in enumerate(_targets_for_jit()):
        a = solve(sides, target, solver="ipopt", tol=1e-7)
        b = solve(paired, target, solver="ipopt", tol=1e-7, u_joint_rows="paired")
        assert a.status == b.status == Status.CONVERGED
        assert len(b.history) == b.iterations  # its restoration phase calls back once more
        # the random targets: the same optimum, to IPOPT's tolerance; Table III (i = 0) from
        # the straight start: another local optimum of the least motion for each form
        if i > 0:
            np.testing.assert_allclose(a.q, b.q, atol=1e-5)
