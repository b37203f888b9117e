"""The margin polish (``polish="margin"`` of fabrik and fabrik-plus): null-space steps that
never lower the answer's worst normalised margin and keep its tip and normal on the
target, judged by the shared model."""

import numpy as np
import pytest

from hretr_bench import Target, paper, solve, solve_batch
from hretr_bench.problem import default_normal_tol
from hretr_bench.redundancy import normalised_margins, worst_normalised_margin
from hretr_bench.solvers._shared import POLISH_MAX_ITER
from hretr_bench.targets import circle_path, random_targets

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)


@pytest.mark.parametrize("solver", ["fabrik", "fabrik-plus"])
@pytest.mark.parametrize("tol", [1e-4, 1e-7])
def test_the_polish_raises_the_margin_and_keeps_the_target(any_robot, solver, tol):
    robot = any_robot
    _, P, N = random_targets(robot, 25, 31)
    gains = []
    for p, n in zip(P, N, strict=True):
        plain = solve(robot, (p, n), solver=solver, tol=tol)
        polished = solve(robot, (p, n), solver=solver, tol=tol, polish="margin")
        assert plain.converged and polished.converged  # the shared judge's verdict
        tip, normal = robot.end_pose(polished.q)
        assert np.linalg.norm(tip - p) <= tol
        normal_tol = default_normal_tol(robot, tol)
        assert np.arccos(np.clip(normal @ n, -1, 1)) <= normal_tol
        assert polished.reached and polished.normal_error_rad <= normal_tol
        assert robot.check(polished.q).ok
        before, after = worst_normalised_margin(robot, np.array([plain.q, polished.q]))
        assert after >= before  # never lower
        info = polished.info
        assert info["polish"] == "margin"
        assert info["polish_margin_before"] == pytest.approx(before, abs=1e-12)
        assert info["polish_margin_after"] == pytest.approx(after, abs=1e-12)
        assert 1 <= info["polish_iterations"] <= POLISH_MAX_ITER
        assert 0 <= info["polish_steps"] <= info["polish_iterations"]
        assert (info["polish_steps"] == 0) == np.array_equal(polished.q, plain.q)
        assert polished.iterations == plain.iterations  # counted apart
        gains.append(after - before)
    assert np.median(gains) > 0.05  # it does raise the margin, not only keep it


def test_the_polish_leaves_an_unconverged_answer_alone(robot):
    far = solve(robot, [1.5, 0.0, 0.2], polish="margin")
    plain = solve(robot, [1.5, 0.0, 0.2])
    assert not far.converged and "polish" not in far.info
    np.testing.assert_array_equal(far.q, plain.q)


def test_position_only_targets_and_more_tries(robot):
    _, P, _ = random_targets(robot, 5, 2)
    for p in P:
        few = solve(robot, p, solver="fabrik", polish="margin", polish_max_iter=2)
        many = solve(robot, p, solver="fabrik", polish="margin", polish_max_iter=30)
        assert few.converged and many.converged
        assert few.info["polish_iterations"] <= 2
        assert many.info["polish_margin_after"] >= few.info["polish_margin_after"]
        assert np.linalg.norm(robot.end_pose(many.q)[0] - p) <= 1e-4  # the default tol


def test_a_batch_polishes_each_answer_as_alone(any_robot):
    robot = any_robot
    _, P, N = random_targets(robot, 12, 8)
    batch = solve_batch(robot, P, N, solver="fabrik", polish="margin", tol=1e-6)
    for i in range(len(P)):
        one = solve(robot, (P[i], N[i]), solver="fabrik", polish="margin", tol=1e-6)
        np.testing.assert_array_equal(batch.q[i], one.q)
        assert batch.status[i] == one.status.value
    plain = solve_batch(robot, P, N, solver="fabrik", tol=1e-6)
    raised = worst_normalised_margin(robot, batch.q) >= worst_normalised_margin(robot, plain.q)
    assert raised.all()


def test_a_polished_path_starts_each_point_from_the_polished_answer(robot):
    tp, tn = circle_path(6)
    path = solve_batch(robot, tp, tn, solver="fabrik", polish="margin", chain=True)
    q = robot.q_home()
    for i in range(len(tp)):
        one = solve(robot, (tp[i], tn[i]), solver="fabrik", polish="margin", q0=q)
        np.testing.assert_array_equal(path.q[i], one.q)
        q = one.q


def test_the_reference_backend_is_polished_too(robot):
    plain = solve(robot, TABLE3, solver="fabrik", backend="reference")
    ref = solve(robot, TABLE3, solver="fabrik", backend="reference", polish="margin")
    assert ref.converged and ref.info["polish_steps"] > 0
    # measured by the NumPy reference of the margins, apart from the polish's own account
    before, after = (float(normalised_margins(robot, r.q).min()) for r in (plain, ref))
    assert after > before + 0.02  # measured: 0.042 from a limit (0)
    assert after == pytest.approx(ref.info["polish_margin_after"], abs=1e-12)


@pytest.mark.parametrize("solver", ["fabrik", "fabrik-plus"])
@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"polish": "bend"}, "polish must be"),
        ({"polish": True}, "polish must be"),
        ({"polish_max_iter": 0}, "polish_max_iter"),
        ({"polish_max_iter": 2.5}, "polish_max_iter"),
        ({"polish_step_rad": -0.1}, "polish_step_rad"),
        ({"polish_step_rad": float("nan")}, "polish_step_rad"),
        ({"polish_step_rad": 4.0}, "polish_step_rad must be at most pi"),
    ],
)
def test_bad_polish_settings_raise_one_line(robot, solver, options, match):
    with pytest.raises(ValueError, match=match) as err:
        solve(robot, TABLE3, solver=solver, **options)
    assert "\n" not in str(err.value)
