import math

import numpy as np
import pytest

from hretr_bench import Robot, Status, Target, paper, solve, solve_batch
from hretr_bench.solvers.fabrik import VARIANTS, FabrikSettings
from tests.helpers import random_feasible_q

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)


@pytest.mark.parametrize("eps_mm", paper.TABLE3_EPS_MM)
def test_table3_target_converges_and_is_feasible(robot, eps_mm):
    res = solve(robot, TABLE3, tol=eps_mm * 1e-3, max_iter=500)
    assert res.status is Status.CONVERGED
    assert res.position_error_m <= eps_mm * 1e-3
    assert robot.check(res.q).ok
    # the solution keeps the chain: P1 fixed and every link 0.2 m
    np.testing.assert_allclose(res.points[1], [0, 0, 0.2], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(np.diff(res.points, axis=0), axis=1), 0.2)
    # the history is the error after each iteration and ends below the tolerance
    assert len(res.history) == res.iterations and res.history[-1] <= eps_mm * 1e-3


def test_table3_lands_near_the_papers_tip_modules(robot):
    res = solve(robot, TABLE3, tol=1e-13)
    dist = np.linalg.norm(res.points - paper.TABLE3_POINTS_M, axis=1)
    # P5 and P6 where the paper has them; P2..P4 within 2 cm (unprinted limits, see table3.md)
    assert dist[5] < 1e-4 and dist[6] < 1e-12
    assert dist.max() < 0.02
    # the tip modules sit on theta_max as in the paper
    assert math.degrees(res.constraints.theta_rad[5]) == pytest.approx(40.0, abs=1e-6)


def test_unconstrained_breaks_a_limit_the_constrained_keeps(robot):
    free = solve(robot, TABLE3, tol=1e-9, constraints=False)
    kept = solve(robot, TABLE3, tol=1e-9)
    assert free.status is Status.CONVERGED and kept.status is Status.CONVERGED
    assert not free.constraints_ok and kept.constraints_ok
    assert np.max(free.constraints.theta_rad) > math.radians(40.0)
    assert np.max(kept.constraints.theta_rad) <= math.radians(40.0) + 1e-12
    assert not np.allclose(free.q, kept.q)


def test_random_reachable_targets_converge(robot):
    rng = np.random.default_rng(3539)
    qs = random_feasible_q(robot, rng, 200)
    ok = 0
    for q in qs:
        points, normal = robot.forward(q)
        res = solve(robot, Target(points[-1], normal), tol=1e-6, max_iter=1000)
        if res.status is Status.CONVERGED:
            assert res.position_error_m <= 1e-6 and robot.check(res.q).ok
            ok += 1
        else:
            assert res.status in (Status.STALLED, Status.MAX_ITERATIONS, Status.INFEASIBLE)
    assert ok >= 190, f"{ok}/200 converged"


@pytest.mark.parametrize("position", [[0.0, 0.0, 1.3], [1.5, 0.0, 0.2], [0.8, 0.8, 0.5]])
@pytest.mark.parametrize("constraints", [True, False])
def test_unreachable_targets_report_the_best_configuration(robot, position, constraints):
    res = solve(robot, Target(position), tol=1e-6, constraints=constraints)
    assert res.status is Status.UNREACHABLE and not res.converged
    assert np.all(np.isfinite(res.q))
    d_t = np.linalg.norm(np.asarray(position) - robot.p1_m)
    assert res.position_error_m >= d_t - robot.reach_m - 1e-12
    if constraints:
        assert res.constraints_ok  # the best configuration found still keeps the limits


def test_unreachable_unconstrained_stretches_towards_the_target(robot):
    res = solve(robot, Target([1.5, 0.0, 0.2]), tol=1e-6, constraints=False, max_iter=2000)
    d_t = 1.5
    assert res.position_error_m == pytest.approx(d_t - robot.reach_m, abs=1e-6)


def test_straight_up_at_full_reach_is_the_start(robot):
    res = solve(robot, Target([0, 0, 1.2], [0, 0, 1]), tol=1e-9)
    assert res.status is Status.CONVERGED and res.iterations == 0
    np.testing.assert_array_equal(res.q, robot.q_home())


@pytest.mark.parametrize("constraints", [True, False])
def test_target_at_p1(robot, constraints):
    # reaching back to P1 needs a closed pentagon of links: exterior angles of 72 deg > 40 deg
    res = solve(robot, Target([0.0, 0.0, 0.2]), tol=1e-6, constraints=constraints)
    assert np.all(np.isfinite(res.q))
    if constraints:
        assert not res.converged and res.status in (Status.STALLED, Status.MAX_ITERATIONS)
        assert res.constraints_ok
    else:
        assert res.converged and res.position_error_m <= 1e-6


def test_target_on_the_axis_from_the_straight_start(robot):
    # a straight chain aimed along its own axis is degenerate for Eq. (8)-(13)
    free = solve(robot, Target([0, 0, 0.9], [0, 0, 1]), tol=1e-6, constraints=False)
    assert free.converged
    kept = solve(robot, Target([0, 0, 0.9], [0, 0, 1]), tol=1e-6)
    assert np.all(np.isfinite(kept.q))
    # converged or not, the configuration handed back keeps every limit, and the status
    # says why it stopped (reachable, so never `unreachable`)
    assert kept.constraints_ok
    assert kept.status in (Status.CONVERGED, Status.STALLED, Status.MAX_ITERATIONS)
    assert kept.converged == (kept.position_error_m <= 1e-6)


@pytest.mark.parametrize(
    "target", [[np.nan, 0, 1], [0, 0, np.inf], [0, 0], "0 0 1", ([0, 0, 1], [0, 0, 0])]
)
def test_malformed_targets_raise_before_iterating(robot, target):
    with pytest.raises(ValueError, match="target"):
        solve(robot, target)


def test_position_only_target_keeps_the_last_module_straight(robot):
    res = solve(robot, Target([0.3, 0.2, 0.9]), tol=1e-9)
    assert res.converged and res.normal_error_rad is None
    assert res.constraints.theta_rad[-1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("n", [3, 12, 24])
def test_longer_trunks(n):
    r = Robot.uniform(n)
    rng = np.random.default_rng(n)
    q = random_feasible_q(r, rng, 1)[0]
    points, normal = r.forward(q)
    res = solve(r, Target(points[-1], normal), tol=1e-6, max_iter=2000)
    assert res.converged and r.check(res.q).ok


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_runs_and_is_judged_honestly(robot, variant):
    res = solve(robot, TABLE3, tol=1e-6, variant=variant)
    if variant == "cone":  # the legs are left to the final check: module 2's leg 1 is short
        assert res.status is Status.INFEASIBLE
        assert ("leg_length", 2, 1) in {
            (v.kind, v.module, v.leg) for v in res.constraints.violations
        }
    else:
        assert res.converged


def test_warm_start_from_the_answer_needs_no_iteration(robot):
    first = solve(robot, TABLE3, tol=1e-9)
    again = solve(robot, TABLE3, tol=1e-9, q0=first.q)
    assert again.converged and again.iterations == 0


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"no_such": 1}, "unknown option"),
        ({"variant": "sideways"}, "variant"),
        ({"delta_theta_rad": -0.1}, "delta_theta"),
        ({"leg_rules": ["leg_length", "elbow"]}, "leg_rules"),
    ],
)
def test_bad_options_raise(robot, options, match):
    with pytest.raises(ValueError, match=match):
        solve(robot, TABLE3, **options)


def test_defaults_are_the_documented_reading():
    # the reading Table III and Table IV are reported with (README, results/table3.md)
    s = FabrikSettings()
    assert (s.variant, s.refine, s.backend) == ("both", False, "compiled")
    assert s.delta_theta_rad == pytest.approx(math.radians(1.0))
    assert s.leg_rules == ("leg_length", "leg_u", "spherical") and s.stall_iterations == 25
    assert FabrikSettings.from_options() == s


def test_refine_lands_the_leg_rule_on_the_limit(robot):
    """refine=True brackets the limit between the last two Delta-theta steps (Brent's
    method): the constrained module's bend lands on its leg limit, not up to Delta-theta
    inside it, and the answer is judged as every answer."""
    plain = solve(robot, TABLE3, tol=1e-6, backend="reference")
    refined = solve(robot, TABLE3, tol=1e-6, refine=True)
    assert refined.converged and refined.info["backend"] == "reference"
    assert robot.check(refined.q).ok
    # the leg rules bind on Table III: refined, some module's legs sit on a limit to
    # round-off, where the plain rule leaves every bend a step inside
    legs = ("leg_length", "leg_u", "spherical")
    closest = min(float(refined.constraints.margins[kind].min()) for kind in legs)
    assert 0.0 <= closest < 1e-9
    assert min(float(plain.constraints.margins[kind].min()) for kind in legs) > closest
    with pytest.raises(ValueError, match="refine=True is not compiled"):
        solve_batch(robot, np.array([TABLE3.position]), np.array([TABLE3.normal]), refine=True)
