"""The paper's two circular trajectories and Table IV, for every solver.

Each path starts from the straight configuration and warm-starts each point from the
answer at the previous one (Section 4). :func:`run` gives one tidy row per
(trajectory, solver, epsilon, point); :func:`summary` aggregates it into Table IV.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from hretr_bench.experiments.provenance import markdown_header, provenance

from hretr_bench import paper
from hretr_bench.api import solve
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import circle_path

# Trajectory number -> end-normal tilt [rad]; 30 deg for trajectory 2 is our choice (the
# paper prints none).
DEFAULT_TILTS_RAD = {1: 0.0, 2: math.radians(30.0)}

# (label, solver, options) of each run. "fabrik-cone" is FABRIK with the cone rule only, the
# reading whose iteration counts come closest to the paper's Table IV; its configurations
# break leg limits, and the framework reports those points as infeasible.
DEFAULT_RUNS = (
    ("fabrik", "fabrik", {}),
    ("ipopt", "ipopt", {}),
    ("dls", "dls", {}),
    ("fabrik-cone", "fabrik", {"variant": "cone"}),
)


def run(
    robot: Robot | None = None,
    runs: tuple = DEFAULT_RUNS,
    eps_mm: tuple[float, ...] = paper.TABLE3_EPS_MM,
    n_points: int = 60,
    tilts_rad: dict | None = None,
    max_iter: int = 500,
    progress=None,
) -> pd.DataFrame:
    """Run both trajectories; one row per point.

    Args:
        robot: The paper's robot by default.
        runs: ``(label, solver, options)`` triples; the label fills the ``solver`` column.
        eps_mm: Tolerances [mm].
        n_points: Points per circle.
        tilts_rad: Trajectory number -> normal tilt [rad].
        max_iter: Iteration cap per point.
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
                            "solver": label,
                            "eps_mm": eps,
                            "point": i,
                            "status": str(res.status),
                            "converged": res.converged,
                            "iterations": res.iterations,
                            "time_s": res.time_s,
                            "position_error_m": res.position_error_m,
                            "normal_error_rad": res.normal_error_rad,
                            "min_constraint_margin": res.constraints.worst_margin,
                            "joint_step_rad": float(np.max(np.abs(res.q - q))),
                            **{f"q{j}": v for j, v in enumerate(res.q)},
                        }
                    )
                    q = res.q
                if progress is not None:
                    progress()
    return pd.DataFrame(rows)


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Table IV per (trajectory, solver, epsilon), with the paper's trajectory-1 numbers."""
    g = df.groupby(["trajectory", "solver", "eps_mm"], sort=False)
    out = g.agg(
        points=("point", "size"),
        converged=("converged", "sum"),
        iterations=("iterations", "sum"),
        time_s=("time_s", "sum"),
        largest_joint_step_rad=("joint_step_rad", "max"),
        largest_position_error_m=("position_error_m", "max"),
        smallest_margin=("min_constraint_margin", "min"),
    ).reset_index()
    paper_its = dict(zip(paper.TABLE3_EPS_MM, paper.TABLE4_ITERATIONS, strict=True))
    paper_time = dict(zip(paper.TABLE3_EPS_MM, paper.TABLE4_TIME_S, strict=True))
    # the paper's numbers are for its 60-point trajectory 1 only
    is_1 = (out["trajectory"] == 1) & (out["points"] == 60)
    out["paper_iterations"] = np.where(is_1, out["eps_mm"].map(paper_its), np.nan)
    out["paper_time_s"] = np.where(is_1, out["eps_mm"].map(paper_time), np.nan)
    return out


def markdown(df: pd.DataFrame, info: dict | None = None) -> str:
    s = summary(df)
    tilt2 = df.loc[df["trajectory"] == 2, "tilt_deg"]
    lines = [markdown_header("Trajectories and Table IV", info)]
    lines += [
        "Two circles of radius 0.5 m centred on the robot's axis at z = 0.9 m (the paper "
        "prints no height; 0.9 m is that of its Table III target), 60 points each, from the "
        "straight configuration, each point warm-started from the previous answer. "
        "Trajectory 1: end normal along the axis. Trajectory 2: normal tilted radially "
        f"outward by {tilt2.iloc[0] if len(tilt2) else float('nan'):g} deg (the paper prints "
        "no tilt). A point counts as converged only if the shared model confirms the tip, "
        "the normal and every limit. Paper: Table IV (trajectory 1; MATLAB, i7-7700, "
        "average of 100 runs). Regenerate with `python experiments/trajectories.py`.",
        "",
        "| trajectory | solver | epsilon [mm] | converged points | iterations (paper) "
        "| time [s] (paper) | largest joint step [deg] | largest tip error [m] "
        "| smallest margin |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in s.iterrows():
        paper_its = "" if np.isnan(r.paper_iterations) else f" ({int(r.paper_iterations)})"
        paper_t = "" if np.isnan(r.paper_time_s) else f" ({r.paper_time_s:.1f})"
        lines.append(
            f"| {r.trajectory} | {r.solver} | {r.eps_mm:g} | {r.converged} / {r.points} "
            f"| {r.iterations}{paper_its} | {r.time_s:.3f}{paper_t} "
            f"| {math.degrees(r.largest_joint_step_rad):.2f} "
            f"| {r.largest_position_error_m:.2e} | {r.smallest_margin:.2e} |"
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


def write(df: pd.DataFrame, out_dir: Path | str = "results", info: dict | None = None):
    """Write ``trajectories.csv``, ``table4.csv`` and ``table4.md``; returns the paths."""
    info = provenance() if info is None else info  # before any file changes the tree
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "trajectories.csv", out_dir / "table4.csv", out_dir / "table4.md"]
    df.to_csv(paths[0], index=False, float_format="%.12g")
    summary(df).to_csv(paths[1], index=False, float_format="%.12g")
    paths[2].write_text(markdown(df, info))
    return paths
