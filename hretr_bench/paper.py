"""The reference paper's published numbers (Yuan et al., Robotica 40 (2022) 3539-3556).

Values are as printed (Table III at epsilon = 1e-10 mm, Table IV); units as printed are
converted to SI here so that the rest of the library never sees mm or degrees.
"""

from __future__ import annotations

import numpy as np

from hretr_bench.validation import InputError

DOI = "10.1017/S026357472200039X"

# Section 4: target position [m] and end normal (vertical, the robot's own axis).
TABLE3_TARGET_M = np.array([0.4, 0.4, 0.9])
TABLE3_NORMAL = np.array([0.0, 0.0, 1.0])

# Table III, position errors [mm] and the paper's iterations p and times e [s] (MATLAB,
# Intel i7-7700).
TABLE3_EPS_MM = (1e-1, 1e-3, 1e-6, 1e-10)
TABLE3_ITERATIONS = (7, 15, 38, 70)
TABLE3_TIME_S = (0.1452664, 0.1738098, 0.2820901, 0.4908419)

# Table III (epsilon = 1e-10 mm): centres P0..P6 [m].
TABLE3_POINTS_M = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.2],
        [0.0150, 0.0150, 0.3989],
        [0.0582, 0.0582, 0.5893],
        [0.1698, 0.1698, 0.7121],
        [0.3091, 0.3091, 0.7468],
        [0.4000, 0.4000, 0.9000],
    ]
)

# Table III (epsilon = 1e-10 mm): per module (phi_x, phi_y) [rad] (printed in degrees).
TABLE3_MODULE_ANGLES_RAD = np.deg2rad(
    [
        [-4.3087, 4.3209],
        [3.0293, 11.2612],
        [33.3045, 9.1472],
        [14.1385, -24.2397],
        [29.5685, 28.2673],
        [39.5931, 6.2125],
    ]
)

# Table III (epsilon = 1e-10 mm): leg lengths [m], modules 1..6, legs 1..3.
TABLE3_LEGS_M = np.array(
    [
        [0.1885, 0.1968, 0.2195],
        [0.1732, 0.2235, 0.2087],
        [0.2018, 0.2680, 0.1464],
        [0.2515, 0.1896, 0.1790],
        [0.1631, 0.2457, 0.2114],
        [0.1934, 0.2338, 0.1805],
    ]
)

# Table III, every epsilon column as printed: (phi_x, phi_y) [rad], centres P0..P6 [m] and
# legs [m]. The 1e-3 and 1e-6 columns print the 1e-10 column's centres and legs (and the
# 1e-6 column its angles too); the 1e-1 column differs in the fourth decimal.
_POINTS_0P1_M = TABLE3_POINTS_M.copy()
_POINTS_0P1_M[6, 2] = 0.8999
TABLE3_COLUMNS = {
    1e-1: (
        np.deg2rad(
            [
                [-4.3084, 4.3207],
                [3.0291, 11.2607],
                [33.2667, 9.1340],
                [14.1836, -24.3022],
                [29.5842, 28.2508],
                [39.6393, 6.2064],
            ]
        ),
        _POINTS_0P1_M,
        np.array(
            [
                [0.1885, 0.1968, 0.2195],
                [0.1732, 0.2235, 0.2087],
                [0.2018, 0.2679, 0.1464],
                [0.2516, 0.1895, 0.1790],
                [0.1631, 0.2457, 0.2114],
                [0.1934, 0.2339, 0.1805],
            ]
        ),
    ),
    1e-3: (
        np.deg2rad(
            [
                [-4.3088, 4.3210],
                [3.0293, 11.2614],
                [33.3031, 9.1466],
                [14.1395, -24.2411],
                [29.5687, 28.2671],
                [39.5940, 6.2124],
            ]
        ),
        TABLE3_POINTS_M,
        TABLE3_LEGS_M,
    ),
    1e-6: (TABLE3_MODULE_ANGLES_RAD, TABLE3_POINTS_M, TABLE3_LEGS_M),
    1e-10: (TABLE3_MODULE_ANGLES_RAD, TABLE3_POINTS_M, TABLE3_LEGS_M),
}
for _column in TABLE3_COLUMNS.values():
    for _array in _column:
        _array.setflags(write=False)

# Table IV (trajectory 1): iterations and times [s] for the epsilons of Table III.
TABLE4_ITERATIONS = (391, 675, 1118, 1708)
TABLE4_TIME_S = (86.999, 129.897, 207.499, 320.316)


def table3_q(robot, eps_mm: float = 1e-10) -> np.ndarray:
    """Joint angles of the Table III configuration, from its printed centres and normal.

    The centres are printed to 0.1 mm and hold the configuration whatever the frames (the
    printed angles are the paper's convention, ``Robot.module_angles(q, "paper")``, and
    rounded to 1e-4 deg). With the end normal vertical its modules 5 and 6 bend 40.002 and
    40.004 deg: on theta_max = 40 deg, just past it by the rounding.

    Args:
        robot: The robot (its chain; the leg frames do not matter here).
        eps_mm: Which epsilon column of Table III (:data:`TABLE3_COLUMNS`).
    """
    if eps_mm not in TABLE3_COLUMNS:
        raise InputError(f"eps_mm must be one of {tuple(TABLE3_COLUMNS)}, got {eps_mm!r}")
    return robot.q_from_points(TABLE3_COLUMNS[eps_mm][1], TABLE3_NORMAL)
