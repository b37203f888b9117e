"""Many answers to one target: ``solutions`` returns distinct converged answers, ranked,
each judged by the shared model, and never pads."""

import json
import math

import numpy as np
import pytest

from hretr_bench import Target, paper, solutions, solve
from hretr_bench.cli import main
from hretr_bench.redundancy import normalised_margins, total_bend, worst_normalised_margin
from hretr_bench.targets import random_targets

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)


def _by_hand(robot, q) -> float:
    """The worst normalised margin from Robot.check's report, limit by limit."""
    report = robot.check(q)
    mods = robot.modules
    out = []
    for k, m in enumerate(mods):
        out.append((m.theta_max_rad - report.theta_rad[k]) / m.theta_max_rad)
        half = (m.leg_max_m - m.leg_min_m) / 2.0
        for i in range(3):
            length = report.leg_length_m[k, i]
            out.append(min(length - m.leg_min_m, m.leg_max_m - length) / half)
            for j in range(2):
                out.append((m.leg_u_max_rad - abs(report.leg_u_rad[k, i, j])) / m.leg_u_max_rad)
            out.append((m.spherical_max_rad - report.spherical_rad[k, i]) / m.spherical_max_rad)
    return min(out)


def test_normalised_margins_are_each_limits_margin_over_its_half_range(any_robot, rng):
    Q = rng.uniform(-0.5, 0.5, (12, any_robot.nq))
    worst = worst_normalised_margin(any_robot, Q)
    for q, w in zip(Q, worst, strict=True):
        assert w == pytest.approx(_by_hand(any_robot, q), abs=1e-12)
        assert (w >= -1e-12) == any_robot.check(q).ok  # the sign is the raw margins'
    assert normalised_margins(any_robot, Q).shape == (
        12,
        any_robot.n_modules * 13,
    )  # 1 + 3 + 6 + 3 a module
    straight = worst_normalised_margin(any_robot, any_robot.q_home()[None, :])[0]
    assert 0.0 < straight <= 1.0
    np.testing.assert_allclose(total_bend(np.zeros((1, any_robot.nq))), [0.0])


@pytest.mark.parametrize("rank", ["margin", "motion", "bend"])
def test_the_answers_are_converged_distinct_and_ranked(robot, rank):
    found = solutions(robot, TABLE3, 8, solver="fabrik", rank=rank, tol=1e-6)
    assert len(found) == 8 and found.complete and found.starts == 32
    Q = np.array([r.q for r in found])
    for r in found:  # the framework's verdict, re-derived
        tip, normal = robot.end_pose(r.q)
        assert np.linalg.norm(tip - TABLE3.position) <= 1e-6
        assert r.converged and robot.check(r.q).ok
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(Q) for b in Q[i + 1 :]]
    assert min(gaps) >= 0.05
    key = {
        "margin": -np.array([_by_hand(robot, q) for q in Q]),
        "motion": np.linalg.norm(Q - robot.q_home(), axis=1),
        "bend": total_bend(Q),
    }[rank]
    assert np.all(np.diff(key) >= -1e-12), key
    np.testing.assert_allclose(found.margins, [_by_hand(robot, q) for q in Q], atol=1e-12)


def test_the_margin_first_answer_is_at_least_any_single_solves(robot):
    best = solutions(robot, TABLE3, 8, solver="fabrik-plus", tol=1e-6)[0]
    for name in ("fabrik", "fabrik-plus", "dls"):
        single = solve(robot, TABLE3, solver=name, tol=1e-6)
        assert single.converged, name
        assert _by_hand(robot, best.q) >= _by_hand(robot, single.q) - 1e-12


def test_fewer_answers_are_said_not_padded(robot):
    far = solutions(robot, Target([2.0, 0.0, 0.2]), 4, solver="fabrik")
    assert len(far) == 0 and not far.complete and far.converged == 0
    assert "0 of 4 distinct answers" in far.summary()
    few = solutions(robot, TABLE3, 8, solver="fabrik", starts=3)
    assert len(few) <= 3 and not few.complete and few.starts == 3
    one = solutions(robot, TABLE3, 8, solver="fabrik", min_distance_rad=100.0)
    assert len(one) == 1  # every other answer within 100 rad of the first


def test_any_solver_and_the_seed(robot):
    _, positions, normals = random_targets(robot, 1, seed=5)
    target = Target(positions[0], normals[0])
    a = solutions(robot, target, 3, solver="dls", starts=6, seed=1)
    b = solutions(robot, target, 3, solver="dls", starts=6, seed=1)
    np.testing.assert_array_equal([r.q for r in a], [r.q for r in b])
    assert all(r.solver == "dls" and r.converged for r in a)
    c = solutions(robot, target, 3, solver="dls", starts=6, seed=2)
    starts_a = [r.info["start_q"] for r in a if r.info["start"] > 0]
    starts_c = [r.info["start_q"] for r in c if r.info["start"] > 0]
    assert starts_a != starts_c


@pytest.mark.parametrize(
    ("kwargs", "says"),
    [
        ({"k": 0}, "k must be at least 1"),
        ({"k": 1.5}, "k must be an integer"),
        ({"starts": "3"}, "starts must be an integer"),
        ({"rank": "best"}, "rank must be one of"),
        ({"min_distance_rad": -0.1}, "min_distance_rad must be a finite number >= 0"),
        ({"seed": -1}, "seed must be an integer >= 0"),
        ({"solver": "nope"}, "unknown solver 'nope'"),
    ],
)
def test_bad_arguments_are_one_line_value_errors(robot, kwargs, says):
    args = {"k": 2} | kwargs
    k = args.pop("k")
    with pytest.raises(ValueError, match=says) as caught:
        solutions(robot, TABLE3, k, **args)
    assert "\n" not in str(caught.value)


def test_the_command_line_prints_a_table_or_a_json_list(capsys):
    argv = ["solve", "--target", *map(str, TABLE3.position), "--normal"]
    argv += [*map(str, TABLE3.normal), "--solutions", "3"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("3 of 3 distinct answers") and len(out.splitlines()) == 5
    assert main([*argv, "--rank", "bend", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 3 and all(r["status"] == "converged" for r in rows)
    assert [r["bend_rad"] for r in rows] == sorted(r["bend_rad"] for r in rows)
    assert all(math.isfinite(r["normalised_margin"]) and len(r["q"]) == 12 for r in rows)
    for extra, says in [
        (["--solutions", "0"], "--solutions must be at least 1"),
        (["--rank", "x"], "--rank must be one of"),
        (["--starts", "0"], "--starts must be at least 1"),
        (["--restarts", "2"], "--solutions takes no --restarts"),
        (["--polish", "bend"], "polish must be one of"),
    ]:
        assert main([*argv, *extra]) == 2
        assert says in capsys.readouterr().err


def test_the_command_line_passes_the_objective_and_the_polish(robot, capsys):
    argv = ["solve", "--target", *map(str, TABLE3.position), "--normal"]
    argv += [*map(str, TABLE3.normal), "--tol-mm", "1e-3", "--json"]
    for extra, options in [
        (["--solver", "sqp", "--objective", "margin"], {"solver": "sqp", "objective": "margin"}),
        (["--polish", "margin"], {"polish": "margin"}),
    ]:
        assert main([*argv, *extra]) == 0
        q = json.loads(capsys.readouterr().out)["q"]
        expected = solve(robot, TABLE3, tol=1e-6, **options)
        np.testing.assert_allclose(q, expected.q, rtol=0, atol=1e-12)
        assert worst_normalised_margin(robot, [q])[0] > 0.03  # off the limits it had
    # a solver that takes neither says so, by name, in one line
    assert main([*argv, "--objective", "margin"]) == 2
    err = capsys.readouterr().err
    assert "fabrik: unknown option(s) ['objective']" in err and err.count("\n") == 1


# ---------------------------------------------------------------- the optimisers' objectives


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_the_objectives_find_more_margin_and_less_bend(any_robot, solver):
    robot = any_robot
    _, positions, normals = random_targets(robot, 6, seed=13)
    for p, n in zip(positions, normals, strict=True):
        target = Target(p, n)
        motion = solve(robot, target, solver=solver, tol=1e-6)
        margin = solve(robot, target, solver=solver, tol=1e-6, objective="margin")
        bend = solve(robot, target, solver=solver, tol=1e-6, objective="bend")
        assert motion.converged and margin.converged and bend.converged
        assert robot.check(margin.q).ok and robot.check(bend.q).ok
        assert _by_hand(robot, margin.q) >= _by_hand(robot, motion.q) - 1e-9
        assert total_bend(bend.q)[0] <= total_bend(motion.q)[0] + 1e-9
        if solver == "sqp":  # the slack is a margin the answer keeps
            assert margin.info["objective"] == "margin" and bend.info["objective"] == "bend"
            assert 0.0 <= margin.info["slack"] <= _by_hand(robot, margin.q) + 1e-12
    # the paper's own target has an answer with slack at every limit
    slack = solve(robot, TABLE3, solver=solver, tol=1e-6, objective="margin")
    assert slack.converged and _by_hand(robot, slack.q) > 0.05
    assert solve(robot, TABLE3, solver=solver, tol=1e-6).worst_margin < 1e-6  # on a limit


@pytest.mark.parametrize(
    ("solver", "options", "says"),
    [
        ("ipopt", {"objective": "speed"}, "objective must be one of"),
        ("ipopt", {"objective": "margin", "u_joint_rows": "paired"}, "needs u_joint_rows='sides'"),
        ("ipopt", {"objective": "margin", "constraints": False}, "needs the limits"),
        ("sqp", {"objective": "speed"}, "objective must be one of"),
        ("sqp", {"objective": 3}, "objective must be one of"),
        ("sqp", {"objective": "margin", "constraints": False}, "needs the limits"),
    ],
)
def test_objective_options_are_validated(robot, solver, options, says):
    with pytest.raises(ValueError, match=says):
        solve(robot, TABLE3, solver=solver, **options)
