import math

import numpy as np
import pytest

from hretr_bench import Robot
from hretr_bench.constraints import (
    LEG_LIMITS,
    SAFE_BEND_BACKOFF_RAD,
    SAFE_BEND_STEP_RAD,
    safe_bend_rad,
    worst_margins_local,
)
from hretr_bench.geometry import ry_rx
from hretr_bench.limits import module_worst_margins


def test_past_theta_max_names_the_module(robot):
    q = robot.q_home()
    q[6] = math.radians(41.0)  # module 4, phi_y
    report = robot.check(q)
    assert not report.ok
    central = [v for v in report.violations if v.kind == "central_u"]
    assert [(v.module, v.leg) for v in central] == [(4, None)]
    assert central[0].margin == pytest.approx(-math.radians(1.0))
    assert report.min_margins["central_u"] == pytest.approx(-math.radians(1.0))
    assert "module 4" in report.summary()


def test_leg_past_its_stroke_names_module_and_leg():
    # a short-stroke robot: a 30 deg bend about y stretches leg 2 and 3 and shortens leg 1
    r = Robot.uniform(3, sleeve_m=0.19, rod_m=0.02)
    q = r.q_home()
    q[2] = math.radians(30.0)  # module 2 about its y axis
    legs = r.leg_lengths(q)
    report = r.check(q)
    length_violations = {(v.module, v.leg) for v in report.violations if v.kind == "leg_length"}
    expected = {(2, i + 1) for i in range(3) if not 0.19 - 1e-12 <= legs[1, i] <= 0.21 + 1e-12}
    assert expected and length_violations == expected
    assert all(v.module == 2 for v in report.violations)
    short = next(v for v in report.violations if v.kind == "leg_length" and v.leg == 1)
    assert short.limit == 0.19 and short.value == pytest.approx(legs[1, 0])


def test_margins_have_the_shape_of_the_values(robot, rng):
    q = rng.uniform(-0.3, 0.3, robot.nq)
    r = robot.check(q)
    assert r.margins["central_u"].shape == (6,)
    assert r.margins["leg_length"].shape == (6, 3)
    assert r.margins["leg_u"].shape == (6, 3, 2)
    assert r.margins["spherical"].shape == (6, 3)
    np.testing.assert_allclose(
        r.margins["leg_length"],
        np.minimum(r.leg_length_m - r.leg_min_m[:, None], r.leg_max_m[:, None] - r.leg_length_m),
    )
    assert r.worst_margin == min(float(m.min()) for m in r.margins.values())


def test_leg_u_and_spherical_limits_are_enforced():
    # a 12 deg bend of module 1 tilts leg 1's U joint to 10.0 deg and its socket to 14.9 deg
    tight = Robot.paper(leg_u_max_rad=math.radians(9.0), spherical_max_rad=math.radians(14.0))
    q = tight.q_home()
    q[0] = math.radians(12.0)
    report = tight.check(q)
    kinds = {v.kind for v in report.violations}
    assert {"leg_u", "spherical"} <= kinds
    assert "central_u" not in kinds and "leg_length" not in kinds
    assert {(v.module, v.leg) for v in report.violations} == {(1, 1)}
    assert Robot.paper().check(q).ok


def test_spherical_angle_is_zero_when_socket_follows_leg(robot):
    # gamma0 defaults to the legs' tilt in the straight configuration
    np.testing.assert_allclose(robot.spherical_angles(robot.q_home()), 0.0, atol=1e-7)
    # the leg U joint tilts inward by atan(0.025/0.2) about its y axis, x stays 0
    u = robot.leg_u_angles(robot.q_home())
    np.testing.assert_allclose(u[..., 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(u[..., 1], math.atan2(0.025, 0.2), atol=1e-12)


def test_vectorised_module_margins_equal_check(robot, rng):
    for _ in range(30):
        q = rng.uniform(-0.9, 0.9, robot.nq)
        report = robot.check(q)
        for k, m in enumerate(robot.modules):
            expected = min(
                float(report.margins["central_u"][k]),
                *(
                    float(report.margins[kind][k].min())
                    for kind in ("leg_length", "leg_u", "spherical")
                ),
            )
            got = worst_margins_local(m, [q[2 * k]], [q[2 * k + 1]])[0]
            assert got == pytest.approx(expected, abs=1e-12)


def _leg_margins(module, theta, psi):
    """Smallest leg margin (length, leg U, spherical) of bends theta towards psi, (N,)."""
    lx, ly, lz = np.sin(theta) * np.cos(psi), np.sin(theta) * np.sin(psi), np.cos(theta)
    R = ry_rx(np.arctan2(lx, lz), -np.arcsin(ly))
    return module_worst_margins(module, R, limits=LEG_LIMITS)


@pytest.mark.parametrize("module", [*Robot.paper().modules, Robot.uniform(3).modules[0]])
def test_safe_bend_holds_every_limit_and_is_not_far_below_the_first_failure(module, rng):
    safe = safe_bend_rad(module)
    assert 0.0 < safe <= module.theta_max_rad
    # every bend up to it, in any direction, holds every limit (random, off the grid)
    theta = safe * np.sqrt(rng.random(200_000))
    theta[:1000] = safe
    psi = rng.uniform(0.0, 2.0 * np.pi, theta.size)
    assert np.min(_leg_margins(module, theta, psi)) >= 0.0
    if safe < module.theta_max_rad:
        # and a bend one step and the back-off beyond it fails in some direction
        beyond = safe + SAFE_BEND_STEP_RAD + SAFE_BEND_BACKOFF_RAD + 1e-9
        psi = np.linspace(0.0, 2.0 * np.pi, 3600, endpoint=False)
        assert np.min(_leg_margins(module, np.full(psi.size, beyond), psi)) < 0.0


def test_safe_bend_of_the_paper_modules(robot):
    # modules 4-6 fit every bend up to theta_max; the wide base platforms of 1-3 do not
    safe = np.degrees([safe_bend_rad(m) for m in robot.modules])
    assert np.all(safe[3:] == np.degrees(robot.theta_max_rad[3:]))
    assert np.all(safe[:3] < np.degrees(robot.theta_max_rad[:3]))
    assert safe[0] < safe[1] < safe[2]
