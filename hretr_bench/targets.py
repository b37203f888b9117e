"""Problem generation: seeded random reachable targets and the paper's circular paths."""

from __future__ import annotations

import math

import numpy as np

from hretr_bench import geometry as geo
from hretr_bench.constraints import worst_margins_local
from hretr_bench.limits import module_worst_margins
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

    Under the ``"chain"`` leg frames a module's limits depend on its own two angles only, so
    each module's pair is drawn uniformly in ``+-scale * theta_max`` and redrawn until that
    module's limits hold. Under ``"paper"`` they depend on the module's base normal too: the
    modules are drawn from the base, each row's pair redrawn until it holds on the base the
    modules below it have settled. Unlike :func:`random_configurations` (which redraws the
    whole configuration) this stays cheap for long trunks, where a whole admissible draw
    becomes vanishingly rare.
    """
    rng = np.random.default_rng(seed)
    if robot.leg_frames == "paper":
        return _paper_configurations_by_module(robot, count, rng, scale)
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


def _paper_configurations_by_module(robot: Robot, count: int, rng, scale: float) -> np.ndarray:
    out = np.empty((count, robot.nq))
    base = np.broadcast_to(geo.rot_z(robot.twists_rad[0]), (count, 3, 3))
    taus = geo.cumulative_twists(robot.twists_rad)
    for k, module in enumerate(robot.modules):
        bound = scale * module.theta_max_rad
        pending = np.arange(count)
        while pending.size:
            cand = rng.uniform(-bound, bound, (pending.size, 2))
            turn = geo.ry_rx(cand[:, 0], cand[:, 1])
            moving = geo.matmul(base[pending], turn[:, :, 2:3])[:, :, 0]
            R = geo.paper_relative_rotations(base[pending][:, :, 2], moving, taus[k])
            theta = np.arccos(np.clip(turn[:, 2, 2], -1.0, 1.0))
            ok = module_worst_margins(module, R, theta) >= 0.0
            out[pending[ok], 2 * k : 2 * k + 2] = cand[ok]
            pending = pending[~ok]
        if k + 1 < robot.n_modules:
            base = geo.next_base(base, out[:, 2 * k], out[:, 2 * k + 1], robot.twists_rad[k + 1])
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

    def draw(s: int) -> np.ndarray:
        q = random_configurations_by_module(robot, count, s)
        rng = np.random.default_rng(s + 1)
        middle = slice(2, robot.nq - 2)
        q[:, middle] = rng.uniform(-straight_rad, straight_rad, q[:, middle].shape)
        return q

    q = _admissible_rows(robot, draw, count, seed)
    return (q, *robot.forward_many(q))


def _admissible_rows(robot: Robot, draw, count: int, seed: int) -> np.ndarray:
    """The first ``count`` rows of ``draw(seed)``, ``draw(seed + 1000)``, ... that pass
    ``robot.check``. Under the ``"chain"`` leg frames every row of the first draw does; under
    ``"paper"`` changing one module's angles can break the module above it (its base normal
    moves), and such rows are replaced."""
    kept, have, round_ = [], 0, 0
    while have < count:
        q = draw(seed + 1000 * round_)
        q = q[robot.worst_margins(q) >= 0.0]
        kept.append(q)
        have += len(q)
        round_ += 1
    return np.vstack(kept)[:count]


def normal_only_targets(robot: Robot, count: int, seed: int) -> tuple[np.ndarray, ...]:
    """Targets at the straight tip (0, 0, sum d) with the end normal turned by the last
    module alone: only the normal is off from the straight start.

    Returns:
        ``(q_true, positions, normals)`` as :func:`random_targets`.
    """

    def draw(s: int) -> np.ndarray:
        q = np.zeros((count, robot.nq))
        q[:, -2:] = random_configurations_by_module(robot, count, s)[:, -2:]
        return q

    q = _admissible_rows(robot, draw, count, seed)
    return (q, *robot.forward_many(q))
