"""Configuration figures in the manner of the paper's Figs. 9-11, 13-14 and 16-17."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from hretr_bench.experiments.plotting import draw_centre_line, draw_robot, plt, set_equal_3d

from hretr_bench import paper
from hretr_bench.api import solve
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import circle_path


def table3_figures(robot: Robot, out_dir: Path, tol_m: float = 1e-6) -> list[Path]:
    """Figs. 9-10 (central links without / with constraints) and Fig. 11 (whole robot)."""
    target = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    free = solve(robot, target, tol=tol_m, constraints=False)
    kept = solve(robot, target, tol=tol_m)
    fig = plt.figure(figsize=(10, 5))
    pts = np.vstack([free.points, kept.points, paper.TABLE3_POINTS_M])
    for i, (res, title) in enumerate(
        [(free, "without constraints (Fig. 9)"), (kept, "with constraints (Fig. 10)")]
    ):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        draw_robot(ax, robot, res.q, legs=False, platforms=False)
        P = paper.TABLE3_POINTS_M
        ax.plot(P[:, 0], P[:, 1], P[:, 2], "k--", lw=0.8, label="paper's centres")
        ax.scatter(*target.position, color="k", marker="x", s=40)
        theta = np.degrees(res.constraints.theta_rad)
        ax.set_title(
            f"{title}\nmax theta {theta.max():.1f} deg, "
            f"{'all limits hold' if res.constraints_ok else 'limits broken'}",
            fontsize=9,
        )
        set_equal_3d(ax, pts)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    paths = [out_dir / "fig09_10_table3_central_links.png"]
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    draw_robot(ax, robot, kept.q)
    set_equal_3d(ax, np.vstack([kept.points, kept.points + 0.2]))
    ax.set_title(
        "Table III target, with constraints (Fig. 11)\n"
        "central links red, legs blue, platforms grey",
        fontsize=9,
    )
    fig.tight_layout()
    paths.append(out_dir / "fig11_table3_robot.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def _free_path(robot: Robot, positions, normals, tol_m: float) -> list[np.ndarray]:
    q, out = robot.q_home(), []
    for p, n in zip(positions, normals, strict=True):
        q = solve(robot, Target(p, n), tol=tol_m, q0=q, constraints=False).q
        out.append(q)
    return out


def trajectory_figures(
    robot: Robot,
    trajectories: pd.DataFrame,
    out_dir: Path,
    solver: str = "fabrik",
    every: int = 5,
) -> list[Path]:
    """Figs. 13-14 and 16-17: configurations along each path, 3D and top view, with the
    constrained solution of ``solver`` (from the trajectories table) beside the
    unconstrained one (solved here)."""
    paths = []
    eps = trajectories["eps_mm"].max()
    qcols = [f"q{j}" for j in range(robot.nq)]
    for traj, fig_no in ((1, "13_14"), (2, "16_17")):
        rows = trajectories[
            (trajectories["trajectory"] == traj)
            & (trajectories["solver"] == solver)
            & (trajectories["eps_mm"] == eps)
        ]
        if rows.empty:
            continue
        tilt = np.radians(rows["tilt_deg"].iloc[0])
        positions, normals = circle_path(len(rows), tilt_rad=tilt)
        kept = list(rows[qcols].to_numpy())
        ok = rows["converged"].to_numpy()
        free = _free_path(robot, positions, normals, eps * 1e-3)
        fig = plt.figure(figsize=(11, 10))
        for row, (qs, label) in enumerate([(kept, "with constraints"), (free, "without")]):
            ax3 = fig.add_subplot(2, 2, 2 * row + 1, projection="3d")
            ax2 = fig.add_subplot(2, 2, 2 * row + 2)
            ax3.plot(*positions.T, "k:", lw=0.8)
            ax2.plot(positions[:, 0], positions[:, 1], "k:", lw=0.8)
            for i in range(0, len(qs), every):
                color = "tab:red" if (row == 1 or ok[i]) else "tab:orange"
                draw_centre_line(ax3, robot, qs[i], color=color, alpha=0.8)
                draw_centre_line(ax2, robot, qs[i], color=color, alpha=0.8, top=True)
            set_equal_3d(ax3, np.vstack([positions, [[0, 0, 0], [0, 0, 1.0]]]))
            n_bad = int((~ok).sum()) if row == 0 else 0
            note = f" ({n_bad} points not converged, orange)" if n_bad else ""
            ax3.set_title(f"trajectory {traj}, {solver} {label}{note}", fontsize=9)
            ax2.set_title(f"top view, {label}", fontsize=9)
            ax2.set_aspect("equal")
            ax2.set_xlabel("x [m]")
            ax2.set_ylabel("y [m]")
            ax2.grid(True, alpha=0.3)
        fig.suptitle(
            f"Trajectory {traj}: normal tilted {np.degrees(tilt):.0f} deg, "
            f"epsilon {eps:g} mm, every {every}th of {len(rows)} points"
        )
        fig.tight_layout()
        paths.append(out_dir / f"fig{fig_no}_trajectory{traj}.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def write(robot: Robot, trajectories: pd.DataFrame, out_dir: Path | str = "results"):
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return table3_figures(robot, out_dir) + trajectory_figures(robot, trajectories, out_dir)
