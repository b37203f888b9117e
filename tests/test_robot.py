import math

import numpy as np
import pytest

from hretr_bench import Module, Robot, paper
from hretr_bench import geometry as geo


def test_links_keep_their_lengths_and_p1_is_fixed(robot, rng):
    # the chain's centres equal in every implementation: tests/test_one_geometry.py
    for _ in range(50):
        points, _ = robot.forward(rng.uniform(-1.2, 1.2, robot.nq))
        np.testing.assert_allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), 0.2)
        np.testing.assert_allclose(points[1], [0, 0, 0.2])


def test_straight_configuration(robot):
    q = robot.q_home()
    points, normal = robot.forward(q)
    np.testing.assert_allclose(points[-1], [0.0, 0.0, 1.2], atol=1e-15)
    np.testing.assert_allclose(normal, [0.0, 0.0, 1.0], atol=1e-15)
    legs = robot.leg_lengths(q)
    # all three legs of a module are equal; every module steps the radius down 0.025 m
    np.testing.assert_allclose(legs, math.hypot(0.2, 0.025), atol=1e-15)
    assert robot.check(q).ok


def test_q_points_round_trip(robot, rng):
    for _ in range(50):
        q = rng.uniform(-1.0, 1.0, robot.nq)  # |phi_x| < pi/2 keeps the decomposition unique
        points, normal = robot.forward(q)
        np.testing.assert_allclose(robot.q_from_points(points, normal), q, atol=1e-10)


def test_module_angles_round_trip(robot, rng):
    q = rng.normal(size=robot.nq)
    angles = robot.module_angles(q)
    assert angles.shape == (6, 2)
    assert angles[2, 0] == q[5] and angles[2, 1] == q[4]  # (phi_x, phi_y) of module 3
    np.testing.assert_array_equal(robot.q_from_module_angles(angles), q)


def test_bend_angle_is_angle_between_links(robot, rng):
    q = rng.uniform(-0.6, 0.6, robot.nq)
    points, normal = robot.forward(q)
    dirs = np.diff(points, axis=0) / 0.2
    nexts = np.vstack([dirs[1:], normal])
    expected = np.arccos(np.clip(np.sum(dirs * nexts, axis=1), -1, 1))
    np.testing.assert_allclose(robot.bend_angles(q), expected, atol=1e-7)


def test_table3_legs_of_modules_1_and_2(robot):
    legs = robot.leg_lengths(paper.table3_q(robot))
    np.testing.assert_allclose(legs[:2], paper.TABLE3_LEGS_M[:2], atol=1e-3)


def test_table3_configuration_is_feasible(robot):
    q = paper.table3_q(robot)
    theta = np.rad2deg(robot.bend_angles(q))
    assert theta[4] == pytest.approx(40.0, abs=0.01) and theta[5] == pytest.approx(40.0, abs=0.01)
    report = robot.check(q, angle_tol_rad=math.radians(0.01))
    assert report.ok, report.summary()
    # the rounded centres put modules 5 and 6 just past the 40 deg limit: no tolerance, no pass
    strict = robot.check(q)
    assert {(v.kind, v.module) for v in strict.violations} == {("central_u", 5), ("central_u", 6)}


def test_jacobian_matches_finite_differences(robot, rng):
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, robot.nq)
        J = robot.jacobian(q)
        assert J.shape == (6, 12)
        h = 1e-6
        J_fd = np.empty_like(J)
        for j in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[j] = h
            (pp, np_), (pm, nm) = robot.forward(q + dq), robot.forward(q - dq)
            J_fd[:3, j] = (pp[-1] - pm[-1]) / (2 * h)
            J_fd[3:, j] = (np_ - nm) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-8)


def test_pinocchio_model_structure(robot):
    assert robot.model.nq == 12 and robot.model.njoints == 13
    lo, hi = robot.joint_limits()
    np.testing.assert_allclose(hi, math.radians(40.0))
    np.testing.assert_allclose(lo, -math.radians(40.0))
    assert robot.reach_m == pytest.approx(1.0)


@pytest.mark.parametrize("n", [1, 2, 13, 48])
def test_uniform_robot_of_any_length(n, rng):
    r = Robot.uniform(n)
    assert r.nq == 2 * n
    q = rng.uniform(-0.3, 0.3, r.nq)
    points, normal = r.forward(q)
    assert points.shape == (n + 1, 3)
    np.testing.assert_allclose(points, r.points_geometric(q), atol=1e-12)
    np.testing.assert_allclose(r.q_from_points(points, normal), q, atol=1e-10)
    assert r.leg_lengths(q).shape == (n, 3)
    assert r.check(r.q_home()).ok
    assert r.reach_m == pytest.approx(0.2 * (n - 1))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("link_length_m", -0.2),
        ("link_length_m", 0.0),
        ("r_base_m", -0.1),
        ("r_moving_m", 0.0),
        ("sleeve_m", 0.25),  # longer than the straight leg (0.2016 m)
        ("rod_m", 0.01),  # sleeve + rod shorter than the straight leg
        ("theta_max_rad", 0.0),
        ("theta_max_rad", float("nan")),
        ("spherical_max_rad", float("inf")),
        ("link_length_m", "0.2"),
    ],
)
def test_bad_module_parameters_name_the_field(field, value):
    params = dict(link_length_m=0.2, r_base_m=0.2, r_moving_m=0.175, sleeve_m=0.156, rod_m=0.162)
    params[field] = value
    with pytest.raises(ValueError, match=field):
        Module(**params)


def test_no_modules_and_bad_counts():
    with pytest.raises(ValueError, match="modules"):
        Robot([])
    with pytest.raises(ValueError, match="n_modules"):
        Robot.uniform(0)
    with pytest.raises(ValueError, match="n_modules"):
        Robot.uniform(2.5)


@pytest.mark.parametrize(
    "q",
    [
        np.zeros(11),
        np.zeros((2, 6)),
        np.r_[np.zeros(11), np.nan],
        np.r_[np.zeros(11), np.inf],
        ["a"] * 12,
        "000000000000",
        None,
    ],
)
def test_bad_q_raises(robot, q):
    with pytest.raises(ValueError, match="q"):
        robot.forward(q)
    with pytest.raises(ValueError, match="q"):
        robot.check(q)


def test_q_from_points_rejects_bad_chains(robot):
    P = robot.points(robot.q_home())
    with pytest.raises(ValueError, match="shape"):
        robot.q_from_points(P[:-1])
    bad = P.copy()
    bad[3] = bad[2]
    with pytest.raises(ValueError, match="coincide"):
        robot.q_from_points(bad)
    moved = P + [0.1, 0, 0]
    with pytest.raises(ValueError, match="P0"):
        robot.q_from_points(moved)
    with pytest.raises(ValueError, match="non-zero"):
        robot.q_from_points(P, [0, 0, 0])


def test_yx_decomposition_inverts_u_joint(rng):
    for _ in range(20):
        a, b = rng.uniform(-1.5, 1.5, 2)
        v = geo.ry_rx(a, b)[:, 2]
        assert geo.yx_angles_of_direction(v) == pytest.approx((a, b), abs=1e-12)
