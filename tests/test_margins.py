"""The compiled worst margin is Robot.check's, under both leg-frame models; the judged
Result carries it and builds the full report only when asked."""

import numpy as np
import pytest

from hretr_bench import Robot, Target, paper, solve
from hretr_bench.constraints import safe_bend_rad
from hretr_bench.geometry import angle_between
from hretr_bench.margins import (
    chain_work,
    judge_many,
    normalised_margins,
    normalised_margins_from,
    safe_bend,
    worst_margin,
)
from hretr_bench.parameters import MARGINS_PER_MODULE
from hretr_bench.redundancy import normalised_margins as reference
from hretr_bench.targets import random_configurations


@pytest.mark.parametrize("leg_frames", ["chain", "paper"])
@pytest.mark.parametrize("make", [Robot.paper, lambda **kw: Robot.uniform(9, **kw)])
def test_equal_to_check(make, leg_frames, rng):
    robot = make(leg_frames=leg_frames)
    Q = np.vstack(
        [rng.uniform(-0.7, 0.7, (200, robot.nq)), random_configurations(robot, 20, seed=3)]
    )
    signs = set()
    for q in Q:
        compiled = worst_margin(q, robot.arrays)
        assert compiled == pytest.approx(robot.check(q).worst_margin, abs=1e-12)
        signs.add(compiled >= 0)
    assert signs == {True, False}  # both feasible and broken configurations


def test_the_result_carries_the_margin_and_builds_the_report_on_demand(robot):
    res = solve(robot, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL), tol=1e-6)
    assert "constraints" not in res.__dict__  # not built by the judge
    report = res.constraints
    assert res.worst_margin == pytest.approx(report.worst_margin, abs=1e-12)
    assert res.constraints_ok == report.ok
    assert res.constraints is report  # built once
    broken = solve(robot, Target([0.4, 0.4, 0.9], [0, 0, 1]), tol=1e-6, variant="cone")
    assert not broken.constraints_ok and broken.worst_margin < 0
    assert broken.constraints.violations and not broken.constraints.ok


@pytest.mark.parametrize(
    "robot_",
    [
        Robot.paper(),
        Robot.uniform(2),
        Robot.paper(theta_max_rad=0.3),
        Robot.paper(leg_u_max_rad=0.2, spherical_max_rad=0.9),
    ],
    ids=["paper", "uniform", "tight-cone", "tight-legs"],
)
def test_the_compiled_safe_bend_is_the_numpy_scan(robot_):
    bends = [safe_bend(m) for m in robot_.modules]
    assert bends == [safe_bend_rad(m) for m in robot_.modules]
    np.testing.assert_array_equal(robot_.safe_bends_rad, bends)


@pytest.mark.parametrize("leg_frames", ["chain", "paper"])
def test_the_batch_judge_is_check_row_by_row(leg_frames, rng):
    # its tips and normals are Pinocchio's: tests/test_one_geometry.py
    robot = Robot.paper(leg_frames=leg_frames)
    Q = rng.uniform(-0.7, 0.7, (64, robot.nq))
    targets, normals = rng.uniform(-0.5, 1.5, (64, 3)), rng.normal(size=(64, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    tips, ends, worst = np.empty((64, 3)), np.empty((64, 3)), np.empty(64)
    errors, angles = np.empty(64), np.empty(64)
    judge_many(Q, robot.arrays, targets, normals, True, tips, ends, worst, errors, angles)
    for i, q in enumerate(Q):
        assert worst[i] == pytest.approx(robot.check(q).worst_margin, abs=1e-12)
        tip, end = robot.end_pose(q)
        assert errors[i] == pytest.approx(np.linalg.norm(tip - targets[i]), abs=1e-13)
        assert angles[i] == pytest.approx(angle_between(end, normals[i]), abs=1e-12)
    judge_many(Q, robot.arrays, targets, normals, False, tips, ends, worst, errors, angles)
    assert np.isnan(angles).all()


@pytest.mark.parametrize("make", [Robot.paper, lambda **kw: Robot.uniform(9, **kw)])
def test_the_compiled_normalised_margins_are_the_numpy_reference(make, any_robot, rng):
    robot = make(leg_frames=any_robot.leg_frames)
    Q = np.vstack([rng.uniform(-0.7, 0.7, (40, robot.nq)), random_configurations(robot, 8, 5)])
    expected = reference(robot, Q)
    n, tip, normal = robot.n_modules, np.empty(3), np.empty(3)
    for q, want in zip(Q, expected, strict=True):
        out = np.empty(MARGINS_PER_MODULE * n)
        worst = normalised_margins(q, robot.arrays, tip, normal, out)
        np.testing.assert_allclose(out, want, rtol=0, atol=1e-12)
        assert worst == pytest.approx(want.min(), abs=1e-12)
        np.testing.assert_allclose(tip, robot.end_pose(q)[0], atol=1e-12)
        # a change of one module's joints, evaluated from the stored frames: the same
        work = chain_work(n)
        normalised_margins_from(q, robot.arrays, out, 0, work, True)
        k = int(rng.integers(n))
        moved = q.copy()
        moved[2 * k : 2 * k + 2] += rng.uniform(-0.2, 0.2, 2)
        part = out.copy()
        w = normalised_margins_from(moved, robot.arrays, part, k, work, False)
        np.testing.assert_allclose(part, reference(robot, moved)[0], rtol=0, atol=1e-12)
        assert w == pytest.approx(part.min(), abs=0)
