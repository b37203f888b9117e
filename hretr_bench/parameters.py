"""The robot as flat float arrays, the form compiled solvers take.

A module's geometry and limits are one row of :data:`N_PARAMS` floats (columns named below);
the twists are one rotation matrix per module. :class:`~hretr_bench.robot.Robot` builds both
once (``Robot.params``, ``Robot.twist_rotations``) and every compiled solver reads them from
there. Plain NumPy: the model does not depend on the compiler.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

# Columns of the per-module parameter array.
D, R_BASE, R_MOVING, LEG_MIN, LEG_MAX, U_MAX, S_MAX, GAMMA0 = range(8)
THETA_MAX, COS_THETA_MAX, SIN_THETA_MAX, SAFE, COS_FAST = range(8, 13)
COS_GAMMA0, SIN_GAMMA0, SIN_U_MAX, COS_U_MAX, COS_S_MAX = range(13, 18)
# The leg-frame model (1.0: "paper", 0.0: "chain") and the module's summed twist tau_k, by
# which the "paper" model turns both of its leg frames (geometry.paper_leg_frames).
PAPER_FRAMES, COS_TAU, SIN_TAU = range(18, 21)
N_PARAMS = 21

# Where each kind's normalised margins of an n-module chain begin in the compiled layout,
# in units of n (kind by kind, as hretr_bench.limits.MECHANISM lists them: each module's
# cone, then its 3 strokes, its 3 x 2 leg U-joint angles and its 3 spherical joints), and
# how many margins each module has.
CONE_AT, STROKE_AT, LEG_U_AT, SPHERICAL_AT = 0, 1, 4, 10
MARGINS_PER_MODULE = 13

# The robot as every compiled kernel takes it, one record by name (Robot.arrays):
# twist_R, Rz(twist_k) of each module's base frame (n, 3, 3); params, each module's row
# (n, N_PARAMS); link_lengths, d_k (n,); paper_frames, the "paper" leg-frame model.
RobotArrays = namedtuple("RobotArrays", ("twist_R", "params", "link_lengths", "paper_frames"))


def module_row(
    module, safe_bend_rad: float, tau_rad: float = 0.0, paper_frames: bool = False
) -> list[float]:
    """One module's row of the parameter array (columns as named above).

    Args:
        module: A :class:`~hretr_bench.robot.Module`.
        safe_bend_rad: Its safe bend (:func:`hretr_bench.constraints.safe_bend_rad`).
        tau_rad: The twists summed from module 1 to this one [rad].
        paper_frames: Whether the robot's legs follow the ``"paper"`` leg frames.
    """
    theta_max = module.theta_max_rad
    return [
        module.link_length_m,
        module.r_base_m,
        module.r_moving_m,
        module.leg_min_m,
        module.leg_max_m,
        module.leg_u_max_rad,
        module.spherical_max_rad,
        module.gamma0_rad,
        theta_max,
        math.cos(theta_max),
        math.sin(theta_max),
        safe_bend_rad,
        math.cos(min(safe_bend_rad, theta_max)),
        math.cos(module.gamma0_rad),
        math.sin(module.gamma0_rad),
        math.sin(module.leg_u_max_rad),
        math.cos(module.leg_u_max_rad),
        math.cos(module.spherical_max_rad),
        1.0 if paper_frames else 0.0,
        math.cos(tau_rad),
        math.sin(tau_rad),
    ]


def twist_rotations(twists_rad: np.ndarray) -> np.ndarray:
    """Rz(twist) of each module's base frame, (n, 3, 3)."""
    # libm's cos and sin, element by element, as the compiled code computes them
    c = np.array([math.cos(t) for t in twists_rad])
    s = np.array([math.sin(t) for t in twists_rad])
    R = np.zeros((len(twists_rad), 3, 3))
    R[:, 0, 0], R[:, 0, 1] = c, -s
    R[:, 1, 0], R[:, 1, 1] = s, c
    R[:, 2, 2] = 1.0
    return R
