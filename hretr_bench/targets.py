"""Problem generation: seeded random reachable targets and the paper's circular paths."""

from __future__ import annotations

import math

import numpy as np

from hretr_bench.constraints import worst_margins_local
from hretr_bench.robot import Robot


def random_configurations(robot: Robot, count: int, seed: int, scale: float = 0.8) -> np.ndarray:
    """Seeded random joint angles that pass ``robot.check``, (count, 2n).

    Each angle is drawn uniformly in ``+-scale * theta_max`` of its module and a draw is kept
    only if every constraint holds (rejection sampling).
    """
    rng = np.random.default_rng(seed)
    bound = scale * robot.theta_max_rad.repeat(2)
    out = np.empty((count, robot.nq))
    found = 0
    while found < count:
        q = rng.uniform(-1.0, 1.0, robot.nq) * bound
        if robot.check(q).ok:
            out[found] = q
            found += 1
    return out


def random_targets(robot: Robot, count: int, seed: int) -> tuple[np.ndarray, ...]:
    """Reachable targets made as FK of admissible random configurations.

    Returns:
        ``(q_true, positions, normals)``: (count, 2n), (count, 3), (count, 3).
    """
    q_true = random_configurations(robot, count, seed)
    positions = np.empty((count, 3))
    normals = np.empty((count, 3))
    for i, q in enumerate(q_true):
        points, normal = robot.forward(q)
        positions[i], normals[i] = points[-1], normal
    return q_true, positions, normals


def nearby_starts(robot: Robot, q_true: np.ndarray, seed: int, spread_rad: float = 0.1):
    """Warm starts near each true configuration: uniform noise of +-spread_rad, (count, 2n).

    The starts are not made admissible: a solver must cope with a start past a limit.
    """
    rng = np.random.default_rng(seed)
    return q_true + rng.uniform(-spread_rad, spread_rad, q_true.shape)


def circle_path(
    n_points: int = 60, radius_m: float = 0.5, height_m: float = 0.9, tilt_rad: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's circular trajectories (Figs. 12 and 15), centred on the robot's axis.

    The paper prints neither the circle's height nor trajectory 2's tilt. At 0.9 m the circle
    is the height of the Table III target; trajectory 1 has the normal along the axis
    (``tilt_rad = 0``); trajectory 2 ("divergent all around") tilts it radially outward.

    Returns:
        Positions (n_points, 3) [m] and unit normals (n_points, 3), starting on +x and
        going counter-clockwise seen from above.
    """
    phi = 2.0 * math.pi * np.arange(n_points) / n_points
    positions = np.stack(
        [radius_m * np.cos(phi), radius_m * np.sin(phi), np.full(n_points, height_m)], axis=1
    )
    s, c = math.sin(tilt_rad), math.cos(tilt_rad)
    normals = np.stack([s * np.cos(phi), s * np.sin(phi), np.full(n_points, c)], axis=1)
    return positions, normals


def random_configurations_by_module(
    robot: Robot, count: int, seed: int, scale: float = 0.8
) -> np.ndarray:
    """Seeded admissible random joint angles, drawn module by module, (count, 2n).

    A module's limits depend on its own two angles only, so each module's pair is drawn
    uniformly in ``+-scale * theta_max`` and redrawn until that module's limits hold. Unlike
    :func:`random_configurations` (which redraws the whole configuration) this stays cheap
    for long trunks, where a whole admissible draw becomes vanishingly rare.
    """
    rng = np.random.default_rng(seed)
    out = np.empty((count, robot.nq))
    for k, module in enumerate(robot.modules):
        bound = scale * module.theta_max_rad
        filled = 0
        while filled < count:
            cand = rng.uniform(-bound, bound, (2 * (count - filled) + 8, 2))
            ok = cand[worst_margins_local(module, cand[:, 0], cand[:, 1]) >= 0.0]
            take = ok[: count - filled]
            out[filled : filled + len(take), 2 * k : 2 * k + 2] = take
            filled += len(take)
    return out


def near_full_reach_targets(
    robot: Robot, count: int, seed: int, straight_rad: float = math.radians(0.3)
) -> tuple[np.ndarray, ...]:
    """Reachable targets with the chain nearly stretched: the hard case for FABRIK.

    Modules 2 to n-1 bend at most ``straight_rad`` per axis; modules 1 and n are drawn
    admissible (:func:`random_configurations_by_module`), so that the tip lies about the
    full reach from P1 with a free normal. Every configuration passes ``robot.check``.

    Returns:
        ``(q_true, positions, normals)`` as :func:`random_targets`.
    """
    q = random_configurations_by_module(robot, count, seed)
    rng = np.random.default_rng(seed + 1)
    middle = slice(2, robot.nq - 2)
    q[:, middle] = rng.uniform(-straight_rad, straight_rad, q[:, middle].shape)
    return (q, *robot.forward_many(q))


def normal_only_targets(robot: Robot, count: int, seed: int) -> tuple[np.ndarray, ...]:
    """Targets at the straight tip (0, 0, sum d) with the end normal turned by the last
    module alone: only the normal is off from the straight start.

    Returns:
        ``(q_true, positions, normals)`` as :func:`random_targets`.
    """
    q = np.zeros((count, robot.nq))
    q[:, -2:] = random_configurations_by_module(robot, count, seed)[:, -2:]
    return (q, *robot.forward_many(q))
