"""The compiled FABRIK kernel gives the reference implementation's answers."""

import numpy as np
import pytest

from hretr_bench import Problem, Robot, Status, Target, paper
from hretr_bench import geometry as geo
from hretr_bench.core import direction_frame, mul3, twist_step
from hretr_bench.solvers._fabrik_kernel import _local_aligned, _local_unit
from hretr_bench.solvers.fabrik import fabrik_solve_problem
from hretr_bench.targets import (
    circle_path,
    nearby_starts,
    random_configurations_by_module,
    random_targets,
)


def both(problem, **options):
    fast = fabrik_solve_problem(problem, backend="compiled", **options)
    slow = fabrik_solve_problem(problem, backend="reference", **options)
    return fast, slow


# Tip error [m] below which two implementations' errors are round-off apart: a run that
# stalls there (its tip on the target, the normal held off by a limit) can count its
# stall from iterations a few apart, as the error reaches exactly 0 a step earlier in one.
ROUND_OFF_FLOOR_M = 1e-14


def assert_same(fast, slow):
    assert fast.status is slow.status
    at_floor = (
        fast.status is Status.STALLED
        and max(fast.history[-1], slow.history[-1]) < ROUND_OFF_FLOOR_M
    )
    if at_floor:  # the same answer; only the stall count may differ
        m = min(fast.iterations, slow.iterations)
        np.testing.assert_allclose(fast.history[:m], slow.history[:m], atol=1e-12, rtol=0)
    else:
        assert fast.iterations == slow.iterations
        np.testing.assert_allclose(fast.history, slow.history, atol=1e-12, rtol=0)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-12, rtol=0)


@pytest.mark.parametrize("variant", ["both", "backward", "cone"])
@pytest.mark.parametrize("constraints", [True, False])
def test_random_targets_and_starts(any_robot, variant, constraints):
    robot = any_robot
    q_true, positions, normals = random_targets(robot, 25, seed=31)
    starts = nearby_starts(robot, q_true, seed=32)
    for i in range(25):
        for q0 in (None, starts[i]):
            problem = Problem.make(
                robot, Target(positions[i], normals[i]), 1e-7, 300, q0, constraints
            )
            assert_same(*both(problem, variant=variant))


def test_statuses_agree_on_hard_and_degenerate_targets(any_robot):
    robot = any_robot
    seen = set()
    positions, normals = circle_path(24)
    targets = [Target(p, n) for p, n in zip(positions, normals, strict=True)]
    targets += [
        Target([0, 0, 0.2]),
        Target([0, 0, 0.9], [0, 0, 1]),
        Target([0, 0, 1.3]),
        Target([1.5, 0, 0.2]),
        Target([0.3, 0.2, 0.9]),
        Target([0, 0, 1.2], [0, 0, 1]),
    ]
    for target in targets:
        for constraints in (True, False):
            problem = Problem.make(robot, target, 1e-6, 200, None, constraints)
            fast, slow = both(problem)
            assert_same(fast, slow)
            seen.add(fast.status)
    # reachability is the framework's verdict, not the kernel's (tests/test_records.py)
    assert {Status.CONVERGED, Status.STALLED} <= seen <= set(Status) - {Status.UNREACHABLE}


@pytest.mark.parametrize("leg_frames", ["chain", "paper"])
@pytest.mark.parametrize("n", [1, 3, 12])
def test_other_trunks_and_settings(n, leg_frames):
    r = Robot.uniform(n, leg_frames=leg_frames)
    _, positions, normals = random_targets(r, 5, seed=n)
    for p, nn in zip(positions, normals, strict=True):
        problem = Problem.make(r, Target(p, nn), 1e-8, 500)
        assert_same(*both(problem, delta_theta_rad=0.003, leg_rules=("leg_length",)))


def test_table3_every_epsilon(any_robot):
    robot = any_robot
    for eps_mm in paper.TABLE3_EPS_MM:
        problem = Problem.make(
            robot, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL), eps_mm * 1e-3
        )
        assert_same(*both(problem))


def test_aligned_frame_matches_geometry_even_when_nearly_opposite():
    rng = np.random.default_rng(3)
    tmp, out = np.empty(3), np.empty(3)
    for gap in (1.0, 1e-3, 1e-6, 1e-9, 1e-12, 0.0):
        for _ in range(20):
            R = geo.rot_z(rng.uniform(-3, 3)) @ geo.rot_y(rng.uniform(-3, 3))
            # z_new: -z turned by `gap` (opposite when 0), then half the time z itself
            z = R[:, 2]
            z_new = -geo.rot_x(gap) @ z if rng.random() < 0.5 else geo.rot_x(gap) @ z
            z_new /= np.linalg.norm(z_new)
            v = rng.normal(size=3)
            _local_aligned(R, z_new, v, tmp, out)
            np.testing.assert_allclose(out, geo.align_z(R, z_new).T @ v, atol=1e-9)


def test_long_trunk_frames_stay_orthonormal():
    # a 96-module trunk: frames built from bends must not compound their round-off
    r = Robot.uniform(96)
    for q in random_configurations_by_module(r, 2, seed=144):  # scaling.py's first case
        points, normal = r.forward(q)
        p = points[-1]
        problem = Problem.make(r, Target(p, normal), 1e-4, 200)
        fast = fabrik_solve_problem(problem)
        # the backward pass's frame chain (Eq. 11-13), with the kernel's own steps, along
        # the answer's links: each frame orthonormal to round-off, however far down
        chain = r.forward(fast.q)[0]
        R, turned, loc = r.twist_rotations[0].copy(), np.empty((3, 3)), np.empty(3)
        for k in range(r.n_modules - 1):
            u = (chain[k + 2] - chain[k + 1]) / r.link_lengths_m[k + 1]
            _local_unit(R, u, loc)
            mul3(R, direction_frame(loc[0], loc[1], loc[2]), turned)
            twist_step(turned, r.twist_rotations, k + 1, R)
            np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)
            np.testing.assert_allclose(R[:, 2], u, atol=1e-9)  # the frame follows the link
        assert np.all(np.isfinite(fast.q))
        assert fast.status in (Status.CONVERGED, Status.STALLED, Status.MAX_ITERATIONS)
        # the kernel's last tip error is the one Pinocchio sees for its answer
        np.testing.assert_allclose(
            fast.history[-1], np.linalg.norm(r.end_position(fast.q) - p), atol=1e-9
        )
