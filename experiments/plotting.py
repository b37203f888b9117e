"""Drawings of the trunk and the plot helpers every experiment shares (Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only; chosen before pyplot loads

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hretr_bench import geometry as geo  # noqa: E402

__all__ = ["draw_robot", "draw_centre_line", "plt", "set_equal_3d"]


def _circle(centre: np.ndarray, R: np.ndarray, radius: float, n: int = 48) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, n)
    local = np.stack([radius * np.cos(t), radius * np.sin(t), np.zeros(n)], axis=1)
    return centre + local @ R.T


def draw_robot(
    ax,
    robot,
    q,
    legs: bool = True,
    platforms: bool = True,
    alpha: float = 1.0,
    link_color: str = "tab:red",
) -> None:
    """Draw central links (red), centres (green), platforms (circles) and legs on a 3D axis."""
    B, F = robot.frames(q)
    P = geo.points_from_frames(B, robot.link_lengths_m)
    ax.plot(P[:, 0], P[:, 1], P[:, 2], color=link_color, lw=2.2, alpha=alpha)
    ax.scatter(P[:, 0], P[:, 1], P[:, 2], color="tab:green", s=12, alpha=alpha, depthshade=False)
    if platforms:
        c = _circle(P[0], np.eye(3), robot.modules[0].r_base_m)
        ax.plot(c[:, 0], c[:, 1], c[:, 2], color="0.35", lw=0.8, alpha=alpha)
        for k, m in enumerate(robot.modules):
            c = _circle(P[k + 1], F[k], m.r_moving_m)
            ax.plot(c[:, 0], c[:, 1], c[:, 2], color="0.35", lw=0.8, alpha=alpha)
    if legs:  # in the robot's leg frames
        ends = robot.leg_endpoints(q)
        for k in range(robot.n_modules):
            b, a = ends[0][k], ends[1][k]
            for i in range(3):
                ax.plot(*np.stack([b[i], a[i]]).T, color="tab:blue", lw=0.8, alpha=alpha)


def draw_centre_line(ax, robot, q, color="tab:red", alpha=1.0, lw=1.5, top: bool = False):
    """The central links only, in 3D or (``top``) projected on the x-y plane."""
    P = robot.points_geometric(q)
    if top:
        ax.plot(P[:, 0], P[:, 1], color=color, alpha=alpha, lw=lw)
        ax.plot(P[-1, 0], P[-1, 1], "o", color="tab:green", ms=2.5, alpha=alpha)
    else:
        ax.plot(P[:, 0], P[:, 1], P[:, 2], color=color, alpha=alpha, lw=lw)


def set_equal_3d(ax, points: np.ndarray) -> None:
    """Equal scales on a 3D axis around ``points`` (N, 3)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(hi - lo) / 2 + 0.02
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
