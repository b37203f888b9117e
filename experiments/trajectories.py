"""The paper's two circular trajectories and Table IV, for every solver.

Each path starts from the straight configuration and warm-starts each point from the
answer at the previous one (Section 4). :func:`run` gives one tidy row per
(trajectory, run, epsilon, point) and its aggregate, Table IV; the report and the
configuration figures (Figs. 13-14 and 16-17) are made from them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import paper
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import draw_centre_line, plt, set_equal_3d
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import circle_path

TITLE = "Trajectories and Table IV"
REPORT_NAME = "table4"

# Trajectory number -> end-normal tilt [rad]; 30 deg for trajectory 2 is our choice (the
# paper prints none).
DEFAULT_TILTS_RAD = {1: 0.0, 2: math.radians(30.0)}

# (run label, solver, options) of each run. "fabrik-cone" is FABRIK with the cone rule only,
# the reading whose iteration counts come closest to the paper's Table IV; its configurations
# break leg limits, and the framework reports those points as infeasible.
DEFAULT_RUNS = (
    ("fabrik", "fabrik", {}),
    ("ipopt", "ipopt", {}),
    ("dls", "dls", {}),
    ("fabrik-cone", "fabrik", {"variant": "cone"}),
    ("fabrik-plus", "fabrik-plus", {}),
)


def steps(n_points: int = 60, eps_mm=paper.TABLE3_EPS_MM, runs=DEFAULT_RUNS) -> int:
    return len(DEFAULT_TILTS_RAD) * len(runs) * len(eps_mm)


def run(
    n_points: int = 60,
    eps_mm: tuple[float, ...] = paper.TABLE3_EPS_MM,
    runs: tuple = DEFAULT_RUNS,
    tilts_rad: dict | None = None,
    max_iter: int = 500,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Run both trajectories: ``trajectories`` (one row per point) and ``table4``.

    Args:
        n_points: Points per circle.
        eps_mm: Tolerances [mm].
        runs: ``(label, solver, options)`` triples; the label fills the ``run`` column.
        tilts_rad: Trajectory number -> normal tilt [rad].
        max_iter: Iteration cap per point.
        robot: The paper's robot by default.
        progress: Called with no argument after each path (for a progress bar).
    """
    robot = Robot.paper() if robot is None else robot
    tilts = DEFAULT_TILTS_RAD if tilts_rad is None else tilts_rad
    rows = []
    for traj, tilt in tilts.items():
        positions, normals = circle_path(n_points, tilt_rad=tilt)
        for label, solver, options in runs:
            for eps in eps_mm:
                q = robot.q_home()
                for i in range(n_points):
                    res = solve(
                        robot,
                        Target(positions[i], normals[i]),
                        solver=solver,
                        tol=eps * 1e-3,
                        max_iter=max_iter,
                        q0=q,
                        **options,
                    )
                    rows.append(
                        {
                            "trajectory": traj,
                            "tilt_deg": math.degrees(tilt),
                            "run": label,
                            "solver": solver,
                            "eps_mm": eps,
                            "point": i,
                            "status": str(res.status),
                            "converged": res.converged,
                            "iterations": res.iterations,
                            "time_s": res.time_s,
                            "position_error_m": res.position_error_m,
                            "normal_error_rad": res.normal_error_rad,
                            "worst_margin": res.constraints.worst_margin,
                            "joint_step_rad": float(np.max(np.abs(res.q - q))),
                            **{f"q{j}": v for j, v in enumerate(res.q)},
                        }
                    )
                    q = res.q
                if progress is not None:
                    progress()
    df = pd.DataFrame(rows)
    return {"trajectories": df, "table4": summary(df)}


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Table IV per (trajectory, run, epsilon), with the paper's trajectory-1 numbers."""
    g = df.groupby(["trajectory", "run", "solver", "eps_mm"], sort=False)
    out = g.agg(
        n_targets=("point", "size"),
        n_converged=("converged", "sum"),
        total_iterations=("iterations", "sum"),
        total_time_s=("time_s", "sum"),
        max_joint_step_rad=("joint_step_rad", "max"),
        max_position_error_m=("position_error_m", "max"),
        min_worst_margin=("worst_margin", "min"),
    ).reset_index()
    paper_its = dict(zip(paper.TABLE3_EPS_MM, paper.TABLE4_ITERATIONS, strict=True))
    paper_time = dict(zip(paper.TABLE3_EPS_MM, paper.TABLE4_TIME_S, strict=True))
    # the paper's numbers are for its 60-point trajectory 1 only
    is_1 = (out["trajectory"] == 1) & (out["n_targets"] == 60)
    out["paper_total_iterations"] = np.where(is_1, out["eps_mm"].map(paper_its), np.nan)
    out["paper_total_time_s"] = np.where(is_1, out["eps_mm"].map(paper_time), np.nan)
    return out


def report(tables: dict, info: dict) -> str:
    df, s = tables["trajectories"], tables["table4"]
    tilt2 = df.loc[df["trajectory"] == 2, "tilt_deg"]
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Two circles of radius 0.5 m centred on the robot's axis at z = 0.9 m (the paper "
        "prints no height; 0.9 m is that of its Table III target), "
        f"{int(s['n_targets'].max())} points each, from the "
        "straight configuration, each point warm-started from the previous answer. "
        "Trajectory 1: end normal along the axis. Trajectory 2: normal tilted radially "
        f"outward by {tilt2.iloc[0] if len(tilt2) else float('nan'):g} deg (the paper prints "
        "no tilt). A point counts as converged only if the shared model confirms the tip, "
        "the normal and every limit. Paper: Table IV (trajectory 1; MATLAB, i7-7700, "
        "average of 100 runs). Regenerate with `hretr-bench run trajectories`.",
        "",
        "| trajectory | run | epsilon [mm] | converged points | iterations (paper) "
        "| time [s] (paper) | largest joint step [deg] | largest tip error [m] "
        "| smallest margin |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in s.iterrows():
        paper_its = (
            "" if np.isnan(r.paper_total_iterations) else f" ({int(r.paper_total_iterations)})"
        )
        paper_t = "" if np.isnan(r.paper_total_time_s) else f" ({r.paper_total_time_s:.1f})"
        lines.append(
            f"| {r.trajectory} | {r.run} | {r.eps_mm:g} | {r.n_converged} / {r.n_targets} "
            f"| {r.total_iterations}{paper_its} | {r.total_time_s:.3f}{paper_t} "
            f"| {math.degrees(r.max_joint_step_rad):.2f} "
            f"| {r.max_position_error_m:.2e} | {r.min_worst_margin:.2e} |"
        )
    lines += [
        "",
        "The smallest margin is the worst constraint margin over the path (rad for angles, m "
        "for legs); below -1e-12 (the evaluator's round-off allowance) a limit broke at some "
        "point. The largest joint step is the largest change of one joint between consecutive "
        "points: a measure of how smooth the motion is. `fabrik-cone` is FABRIK with the cone "
        "rule only (no leg rules): the reading of the paper whose iteration counts come "
        "closest to its Table IV; its points that break a leg limit count as not converged.",
        "",
    ]
    return "\n".join(lines)


def _free_path(robot: Robot, positions, normals, tol_m: float) -> list[np.ndarray]:
    q, out = robot.q_home(), []
    for p, n in zip(positions, normals, strict=True):
        q = solve(robot, Target(p, n), tol=tol_m, q0=q, constraints=False).q
        out.append(q)
    return out


def figures(tables: dict, out_dir: Path, run_label: str = "fabrik", every: int = 5):
    """Figs. 13-14 and 16-17: configurations along each path, 3D and top view, with the
    constrained answers of ``run_label`` (from the table) beside the unconstrained ones
    (solved here)."""
    robot = Robot.paper()
    df = tables["trajectories"]
    paths = []
    eps = df["eps_mm"].max()
    qcols = [f"q{j}" for j in range(robot.nq)]
    for traj, fig_no in ((1, "13_14"), (2, "16_17")):
        rows = df[(df["trajectory"] == traj) & (df["run"] == run_label) & (df["eps_mm"] == eps)]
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
            ax3.set_title(f"trajectory {traj}, {run_label} {label}{note}", fontsize=9)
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
