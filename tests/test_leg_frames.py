"""The two leg-frame models: the paper's own frames reproduce Table III to the printed digit,
and both models share the chain, differing only in what the platforms' spin decides."""

import math

import numpy as np
import pytest

from hretr_bench import Robot, paper
from hretr_bench import geometry as geo
from hretr_bench.targets import random_configurations_by_module
from tests.helpers import world_frame_legs

EPS_COLUMNS = list(paper.TABLE3_COLUMNS)


@pytest.mark.parametrize("eps_mm", EPS_COLUMNS)
def test_table3_legs_and_angles_from_the_printed_centres(paper_frames_robot, eps_mm):
    robot = paper_frames_robot
    angles, points, legs = paper.TABLE3_COLUMNS[eps_mm]
    q = paper.table3_q(robot, eps_mm)
    assert np.abs(robot.leg_lengths(q) - legs).max() <= 0.15e-3
    assert np.abs(robot.module_angles(q, "paper") - angles).max() <= math.radians(0.1)


@pytest.mark.parametrize("eps_mm", EPS_COLUMNS)
def test_table3_centres_and_legs_from_the_printed_angles(paper_frames_robot, eps_mm):
    robot = paper_frames_robot
    angles, points, legs = paper.TABLE3_COLUMNS[eps_mm]
    q = robot.q_from_module_angles(angles, "paper")
    # the 1e-1 column prints P6 at z = 0.8999: measured 0.063 mm from its angles, against
    # 0.046-0.049 mm in the other three columns
    bound = 0.065e-3 if eps_mm == 1e-1 else 0.06e-3
    assert np.abs(robot.points(q) - points).max() <= bound
    assert np.abs(robot.leg_lengths(q) - legs).max() <= 0.05e-3


def test_the_chain_misses_the_printed_legs(robot):
    """Under the physical chain the same configuration's legs are centimetres off: what the
    paper's model changes is real, not rounding."""
    q = paper.table3_q(robot)
    assert np.abs(robot.leg_lengths(q) - paper.TABLE3_LEGS_M).max() > 0.02


def test_spins_of_the_paper_model(paper_frames_robot, robot):
    q = paper_frames_robot.q_from_module_angles(paper.TABLE3_MODULE_ANGLES_RAD, "paper")
    spins = np.degrees(paper_frames_robot.spins_rad(q))
    np.testing.assert_allclose(spins, [0.0, 1.5, 14.8, 18.6, -20.0, -5.3], atol=0.06)
    np.testing.assert_allclose(robot.spins_rad(q), 0.0, atol=1e-12)  # a U joint: no spin


def test_both_models_share_the_chain_and_the_straight_legs(robot, paper_frames_robot, rng):
    for _ in range(20):
        q = rng.uniform(-0.6, 0.6, robot.nq)
        for a, b in zip(robot.forward(q), paper_frames_robot.forward(q), strict=True):
            np.testing.assert_array_equal(a, b)
        # the leg frames share their z axes (the platform normals) and their origins
        for frames in zip(robot.leg_frames_of(q), paper_frames_robot.leg_frames_of(q), strict=True):
            np.testing.assert_allclose(frames[0][:, :, 2], frames[1][:, :, 2], atol=1e-12)
    home = robot.q_home()
    np.testing.assert_allclose(
        robot.leg_lengths(home), paper_frames_robot.leg_lengths(home), atol=1e-15
    )
    assert np.all(paper_frames_robot.safe_bends_rad == 0.0)


def test_check_and_leg_values_agree_with_the_world_frames(any_robot, rng):
    """check() works in each module's base leg frame; the legs from their endpoints and
    frames in the world (an oracle of the test's own) must be the same."""
    for _ in range(20):
        q = rng.uniform(-0.8, 0.8, any_robot.nq)
        report = any_robot.check(q)
        lengths, leg_u, spherical = world_frame_legs(any_robot, q)
        np.testing.assert_allclose(report.leg_length_m, lengths, atol=1e-12)
        np.testing.assert_allclose(any_robot.leg_lengths(q), lengths, atol=1e-12)
        np.testing.assert_allclose(report.leg_u_rad, leg_u, atol=1e-12)
        np.testing.assert_allclose(any_robot.leg_u_angles(q), leg_u, atol=1e-12)
        # arccos is ill-conditioned near 0 (a socket along its leg): 1e-7 rad there
        np.testing.assert_allclose(report.spherical_rad, spherical, atol=1e-7)
        np.testing.assert_allclose(any_robot.spherical_angles(q), spherical, atol=1e-7)


def test_module_angles_round_trip_in_both_conventions(robot, rng):
    for _ in range(20):
        q = rng.uniform(-0.6, 0.6, robot.nq)
        for convention in ("joint", "paper"):
            angles = robot.module_angles(q, convention)
            np.testing.assert_allclose(
                robot.q_from_module_angles(angles, convention), q, atol=1e-12
            )
        joint, ours = robot.module_angles(q), robot.module_angles(q, "paper")
        np.testing.assert_allclose(joint[0], ours[0], atol=1e-15)  # module 1: one base frame
        assert np.abs(joint[1:] - ours[1:]).max() > 1e-3


def test_random_configurations_hold_under_the_paper_frames(paper_frames_robot):
    Q = random_configurations_by_module(paper_frames_robot, 300, seed=4)
    assert np.all(paper_frames_robot.worst_margins(Q) >= 0.0)
    assert all(paper_frames_robot.check(q).ok for q in Q[:50])


def test_the_models_differ_in_which_configurations_are_admissible(robot, paper_frames_robot):
    Q = random_configurations_by_module(robot, 2000, seed=9)
    under_paper = paper_frames_robot.worst_margins(Q) >= 0.0
    assert 0.0 < under_paper.mean() < 1.0


@pytest.mark.parametrize(
    "make",
    [
        lambda: Robot.paper(leg_frames="physical"),
        lambda: Robot.uniform(3, leg_frames=None),
        lambda: Robot.paper().with_leg_frames("Paper"),
    ],
)
def test_unknown_leg_frames_are_refused_naming_the_known_ones(make):
    with pytest.raises(ValueError, match=r"leg_frames must be one of \('chain', 'paper'\)"):
        make()


def test_unknown_convention_is_refused(robot):
    with pytest.raises(ValueError, match=r"convention must be one of \('joint', 'paper'\)"):
        robot.module_angles(robot.q_home(), "table")
    with pytest.raises(ValueError, match="convention must be one of"):
        robot.q_from_module_angles(np.zeros((6, 2)), "degrees")
    with pytest.raises(ValueError, match="NaN"):
        robot.q_from_module_angles(np.full((6, 2), np.nan), "paper")


def test_one_module_margin_needs_the_base_under_the_paper_frames(paper_frames_robot, robot):
    assert robot.module_worst_margin(0, 0.1, 0.1) > 0.0
    with pytest.raises(ValueError, match="base normal"):
        paper_frames_robot.module_worst_margin(0, 0.1, 0.1)


def test_normal_frame_has_the_normal_as_z_axis(rng):
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    A = geo.normal_frames(n)
    np.testing.assert_allclose(A[:, :, 2], n, atol=1e-12)
    np.testing.assert_allclose(
        A @ np.swapaxes(A, 1, 2), np.broadcast_to(np.eye(3), A.shape), atol=1e-12
    )


def test_with_leg_frames_keeps_the_modules(robot):
    other = robot.with_leg_frames("paper")
    assert other.leg_frames == "paper" and other.modules == robot.modules
    assert robot.with_leg_frames("chain") is robot
    assert "leg_frames='paper'" in repr(other)
