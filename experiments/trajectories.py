"""The paper's two circular trajectories and Table IV, for every solver.

Each path starts from the straight configuration and warm-starts each point from the
answer at the previous one (Section 4). :func:`run` gives one tidy row per
(leg-frame model, trajectory, run, epsilon, point) and its aggregate, Table IV; the
sensitivity of trajectory 1 to the circle's height, which the paper does not print; and the
18 leg lengths along every path (actuator space). The report and the figures (Figs. 13-14
and 16-17, the height sensitivity, the legs against their strokes) are made from them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import paper
from hretr_bench import solvers as registry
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

# (run label, solver, options) of each run; ``restarts`` in the options is the framework's
# restart policy (``solve(..., restarts=N)``). Every solver of ours (the registry's,
# :func:`hretr_bench.solvers.ours`) runs as a local method (no restarts) and with RESTARTS
# restarts. "fabrik-cone" is FABRIK with the cone rule only, the reading whose iteration
# counts come closest to the paper's Table IV; "fabrik-stroke" has the leg-stroke rule only
# (Eq. 14), the one leg limit the paper prints; the framework judges their configurations by
# every limit and reports the points that break one as infeasible.
RESTARTS = 8
PAPER_READINGS = (
    ("fabrik-cone", "fabrik", {"variant": "cone"}),
    ("fabrik-stroke", "fabrik", {"leg_rules": ("leg_length",)}),
)


def default_runs() -> tuple:
    """Every solver of ours alone and with RESTARTS restarts, then the paper's readings."""
    names = registry.ours()
    return (
        *((name, name, {}) for name in names),
        *((f"{name} +restarts", name, {"restarts": RESTARTS}) for name in names),
        *PAPER_READINGS,
    )


LEG_FRAMES = ("chain", "paper")
# Heights of trajectory 1's circle for the sensitivity of Table IV [m]: the paper prints none.
HEIGHTS_M = (0.88, 0.89, 0.90, 0.91, 0.92, 0.93, 0.94)
DEFAULT_HEIGHT_M = 0.9
# The run whose sensitivity to the height is measured: the paper's FABRIK, leg rules in both
# passes (the default reading).
HEIGHT_RUN = ("fabrik", "fabrik", {})


def steps(
    n_points: int = 60,
    eps_mm=paper.TABLE3_EPS_MM,
    runs=None,
    leg_frames=LEG_FRAMES,
    heights_m=HEIGHTS_M,
    **_,
) -> int:
    runs = default_runs() if runs is None else runs
    return len(leg_frames) * (len(DEFAULT_TILTS_RAD) * len(runs) + len(heights_m)) * len(eps_mm)


def _broken_limit(res) -> str:
    """The kind of the limit the answer breaks most (``leg_u``, ...), '' if none."""
    if res.constraints_ok:
        return ""
    return min(res.constraints.violations, key=lambda v: v.margin).kind


def _path(robot, positions, normals, solver, options, eps, max_iter, n_points):
    """Solve one path from the straight start, each point warm-started from the last."""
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
        yield i, res, q
        q = res.q


def run(
    n_points: int = 60,
    eps_mm: tuple[float, ...] = paper.TABLE3_EPS_MM,
    runs: tuple | None = None,
    tilts_rad: dict | None = None,
    max_iter: int = 500,
    leg_frames: tuple[str, ...] = LEG_FRAMES,
    heights_m: tuple[float, ...] = HEIGHTS_M,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Run both trajectories under each leg-frame model.

    Args:
        n_points: Points per circle.
        eps_mm: Tolerances [mm].
        runs: ``(label, solver, options)`` triples; the label fills the ``run`` column
            (None: :func:`default_runs`).
        tilts_rad: Trajectory number -> normal tilt [rad].
        max_iter: Iteration cap per point.
        leg_frames: The leg-frame models (``Robot(leg_frames=...)``).
        heights_m: Heights of trajectory 1 for the sensitivity table (:data:`HEIGHT_RUN`).
        robot: The paper's robot by default, taken under each of ``leg_frames``.
        progress: Called with no argument after each path (for a progress bar).

    Returns:
        ``trajectories`` (one row per point), ``table4`` (:func:`summary`),
        ``table4_height`` (trajectory 1 per height) and ``actuators`` (:func:`actuators`).
    """
    base = Robot.paper() if robot is None else robot
    tilts = DEFAULT_TILTS_RAD if tilts_rad is None else tilts_rad
    runs = default_runs() if runs is None else runs
    rows, height_rows = [], []
    for model in leg_frames:
        robot = base.with_leg_frames(model)
        for traj, tilt in tilts.items():
            positions, normals = circle_path(n_points, height_m=DEFAULT_HEIGHT_M, tilt_rad=tilt)
            for label, solver, options in runs:
                for eps in eps_mm:
                    path = _path(
                        robot, positions, normals, solver, options, eps, max_iter, n_points
                    )
                    for i, res, q in path:
                        rows.append(
                            {
                                "leg_frames": model,
                                "trajectory": traj,
                                "tilt_deg": math.degrees(tilt),
                                "height_m": DEFAULT_HEIGHT_M,
                                "run": label,
                                "solver": solver,
                                "restarts": int(options.get("restarts", 0)),
                                "eps_mm": eps,
                                "point": i,
                                "status": str(res.status),
                                "converged": res.converged,
                                "iterations": res.iterations,
                                "time_s": res.time_s,
                                "position_error_m": res.position_error_m,
                                "normal_error_rad": res.normal_error_rad,
                                "worst_margin": res.worst_margin,
                                "joint_step_rad": float(np.max(np.abs(res.q - q))),
                                "broken_limit": _broken_limit(res),
                                **{f"q{j}": v for j, v in enumerate(res.q)},
                            }
                        )
                    if progress is not None:
                        progress()
        label, solver, options = HEIGHT_RUN
        for height in heights_m:
            positions, normals = circle_path(n_points, height_m=height, tilt_rad=tilts.get(1, 0.0))
            for eps in eps_mm:
                path = list(
                    _path(robot, positions, normals, solver, options, eps, max_iter, n_points)
                )
                height_rows.append(
                    {
                        "leg_frames": model,
                        "trajectory": 1,
                        "height_m": height,
                        "run": label,
                        "solver": solver,
                        "eps_mm": eps,
                        "n_targets": n_points,
                        "n_converged": sum(res.converged for _, res, _ in path),
                        "total_iterations": sum(res.iterations for _, res, _ in path),
                    }
                )
                if progress is not None:
                    progress()
    df = pd.DataFrame(rows)
    heights = pd.DataFrame(height_rows)
    if n_points == 60 and not heights.empty:
        paper_its = dict(zip(paper.TABLE3_EPS_MM, paper.TABLE4_ITERATIONS, strict=True))
        heights["paper_total_iterations"] = heights["eps_mm"].map(paper_its)
    return {
        "trajectories": df,
        "table4": summary(df),
        "table4_height": heights,
        "actuators": actuators(df, base),
    }


def actuators(df: pd.DataFrame, robot: Robot) -> pd.DataFrame:
    """The 18 leg lengths along each path at the finest epsilon, one row per leg and point:
    what a controller would be sent, with each leg's stroke (Eq. 14) and its margin."""
    if df.empty:
        return pd.DataFrame()
    eps = df["eps_mm"].min()
    qcols = [f"q{j}" for j in range(robot.nq)]
    rows = []
    for model, part in df[df["eps_mm"] == eps].groupby("leg_frames", sort=False):
        r = robot.with_leg_frames(model)
        leg_min = np.array([m.leg_min_m for m in r.modules])
        leg_max = np.array([m.leg_max_m for m in r.modules])
        for row, q in zip(part.itertuples(), part[qcols].to_numpy(), strict=True):
            legs = r.check(q).leg_length_m
            margin = np.minimum(legs - leg_min[:, None], leg_max[:, None] - legs)
            for k in range(r.n_modules):
                for i in range(3):
                    rows.append(
                        {
                            "leg_frames": model,
                            "trajectory": row.trajectory,
                            "run": row.run,
                            "eps_mm": eps,
                            "point": row.point,
                            "converged": row.converged,
                            "module": k + 1,
                            "leg": i + 1,
                            "length_m": legs[k, i],
                            "leg_min_m": leg_min[k],
                            "leg_max_m": leg_max[k],
                            "stroke_margin_m": margin[k, i],
                        }
                    )
    return pd.DataFrame(rows)


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Table IV per (trajectory, run, epsilon), with the paper's trajectory-1 numbers."""
    keys = ["leg_frames", "trajectory", "run", "solver", "restarts", "eps_mm"]
    g = df.groupby([k for k in keys if k in df], sort=False)
    out = g.agg(
        n_targets=("point", "size"),
        n_converged=("converged", "sum"),
        total_iterations=("iterations", "sum"),
        total_time_s=("time_s", "sum"),
        max_joint_step_rad=("joint_step_rad", "max"),
        max_position_error_m=("position_error_m", "max"),
        min_worst_margin=("worst_margin", "min"),
        broken_limits=("broken_limit", lambda k: " ".join(sorted(set(k) - {""}))),
    ).reset_index()
    paper_its = dict(zip(paper.TABLE3_EPS_MM, paper.TABLE4_ITERATIONS, strict=True))
    paper_time = dict(zip(paper.TABLE3_EPS_MM, paper.TABLE4_TIME_S, strict=True))
    # the paper's numbers are for its 60-point trajectory 1 only
    is_1 = (out["trajectory"] == 1) & (out["n_targets"] == 60)
    out["paper_total_iterations"] = np.where(is_1, out["eps_mm"].map(paper_its), np.nan)
    out["paper_total_time_s"] = np.where(is_1, out["eps_mm"].map(paper_time), np.nan)
    return out


def height_fit(heights: pd.DataFrame) -> pd.DataFrame:
    """Per (model, height): points converged at every epsilon, and the mean relative gap of
    the total iterations to the paper's Table IV; sorted, best first."""
    if heights.empty or "paper_total_iterations" not in heights:
        return pd.DataFrame()
    gap = (heights["total_iterations"] - heights["paper_total_iterations"]).abs()
    h = heights.assign(gap=gap / heights["paper_total_iterations"])
    out = (
        h.groupby(["leg_frames", "height_m"], sort=False)
        .agg(
            n_converged=("n_converged", "min"),
            n_targets=("n_targets", "first"),
            gap=("gap", "mean"),
        )
        .reset_index()
    )
    out["all_converged"] = out["n_converged"] == out["n_targets"]
    return out.sort_values(["all_converged", "gap"], ascending=[False, True], kind="stable")


def _paper_totals(heights: pd.DataFrame, eps: list) -> str:
    if "paper_total_iterations" not in heights:
        return "."
    totals = heights["paper_total_iterations"].iloc[: len(eps)]
    return f" (paper: {' / '.join(str(int(v)) for v in totals)})."


def _height_section(heights: pd.DataFrame) -> list[str]:
    if heights.empty:
        return []
    eps = list(dict.fromkeys(heights["eps_mm"]))
    label = heights["run"].iloc[0]
    lines = [
        "## Sensitivity to the circle's height (trajectory 1)",
        "",
        f"The paper prints no height for its circles. Run `{label}` (the paper's FABRIK, leg "
        "rules in both passes) on trajectory 1 at each height, under each leg-frame model: "
        "points converged and total iterations per epsilon" + _paper_totals(heights, eps),
        "",
        "| leg frames | height [m] | converged points per epsilon "
        f"({' / '.join(f'{e:g}' for e in eps)} mm) | total iterations per epsilon |",
        "|---|---|---|---|",
    ]
    for (model, height), g in heights.groupby(["leg_frames", "height_m"], sort=False):
        conv = " / ".join(f"{int(c)}" for c in g["n_converged"])
        its = " / ".join(str(int(i)) for i in g["total_iterations"])
        lines.append(f"| {model} | {height:.2f} | {conv} | {its} |")
    fit = height_fit(heights)
    if not fit.empty:
        best = fit.iloc[0]
        lines += [
            "",
            "Closest to the paper (every point converged at every epsilon, smallest mean "
            f"relative gap of the totals): `{best.leg_frames}` frames at {best.height_m:.2f} m, "
            f"{100 * best.gap:.1f} % from the paper's totals on average. Next: "
            + "; ".join(
                f"`{r.leg_frames}` at {r.height_m:.2f} m, {100 * r.gap:.1f} %"
                + (
                    ""
                    if r.all_converged
                    else f" ({int(r.n_converged)} of {int(r.n_targets)} converged)"
                )
                for r in fit.iloc[1:4].itertuples()
            )
            + ". The headline rows above use z = 0.9 m, the Table III target's height.",
        ]
    return [*lines, ""]


def _actuator_section(acts: pd.DataFrame) -> list[str]:
    if acts.empty:
        return []
    eps = acts["eps_mm"].iloc[0]
    lines = [
        "## Actuator space",
        "",
        f"The 18 leg lengths of every answer at epsilon = {eps:g} mm (`actuators.csv`, one row "
        "per point and leg: what a controller would be sent). A leg outside its stroke "
        "[l_b, l_b + l_r] (Eq. 14) has a negative stroke margin; such answers are judged "
        "`infeasible`.",
        "",
        "| leg frames | trajectory | run | points with a leg outside its stroke "
        "| smallest stroke margin [mm] | leg nearest its limit |",
        "|---|---|---|---|---|---|",
    ]
    for (model, traj, label), g in acts.groupby(["leg_frames", "trajectory", "run"], sort=False):
        outside = g[g["stroke_margin_m"] < -1e-12]["point"].nunique()
        worst = g.loc[g["stroke_margin_m"].idxmin()]
        lines.append(
            f"| {model} | {traj} | {label} | {outside} / {g['point'].nunique()} "
            f"| {1e3 * (worst.stroke_margin_m if abs(worst.stroke_margin_m) > 1e-12 else 0.0):.2f} "
            f"| module {int(worst.module)} leg {int(worst.leg)} at point {int(worst.point)} |"
        )
    return [*lines, ""]


def report(tables: dict, info: dict) -> str:
    df, s = tables["trajectories"], tables["table4"]
    tilt2 = df.loc[df["trajectory"] == 2, "tilt_deg"]
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Two circles of radius 0.5 m centred on the robot's axis at z = 0.9 m (the paper "
        "prints no height; 0.9 m is that of its Table III target; the sensitivity to it is "
        "below), "
        f"{int(s['n_targets'].max())} points each, from the "
        "straight configuration, each point warm-started from the previous answer. "
        "Trajectory 1: end normal along the axis. Trajectory 2: normal tilted radially "
        f"outward by {tilt2.iloc[0] if len(tilt2) else float('nan'):g} deg (the paper prints "
        "no tilt). Every run under both leg-frame models (`leg_frames`: `chain`, the physical "
        "U-joint chain; `paper`, the frames of the paper's Table III). A point counts as "
        "converged only if the shared model confirms the tip, the normal and every limit. "
        "Paper: Table IV (trajectory 1; MATLAB, i7-7700, average of 100 runs). Regenerate "
        "with `hretr-bench run trajectories`.",
        "",
        "| leg frames | trajectory | run | epsilon [mm] | converged points | iterations (paper) "
        "| time [s] (paper) | largest joint step [deg] | largest tip error [m] "
        "| smallest margin | limits broken |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in s.iterrows():
        paper_its = (
            "" if np.isnan(r.paper_total_iterations) else f" ({int(r.paper_total_iterations)})"
        )
        paper_t = "" if np.isnan(r.paper_total_time_s) else f" ({r.paper_total_time_s:.1f})"
        lines.append(
            f"| {r.leg_frames} | {r.trajectory} | {r.run} | {r.eps_mm:g} "
            f"| {r.n_converged} / {r.n_targets} "
            f"| {r.total_iterations}{paper_its} | {r.total_time_s:.3f}{paper_t} "
            f"| {math.degrees(r.max_joint_step_rad):.2f} "
            f"| {r.max_position_error_m:.2e} | {r.min_worst_margin:.2e} "
            f"| {getattr(r, 'broken_limits', '') or '-'} |"
        )
    lines += [
        "",
        "The smallest margin is the worst constraint margin over the path (rad for angles, m "
        "for legs); below -1e-12 (the evaluator's round-off allowance) a limit broke at some "
        "point. The largest joint step is the largest change of one joint between consecutive "
        "points: a measure of how smooth the motion is. `fabrik-cone` is FABRIK with the cone "
        "rule only (no leg rules) and `fabrik-stroke` FABRIK with the leg-stroke rule only (the "
        "one leg limit the paper prints, Eq. 14): their points that break a limit count as "
        "not converged, and the last column names the kinds of limit broken. A run marked "
        f"`+restarts` is the solver under the framework's restart policy ({RESTARTS} seeded "
        "admissible starts, the same for every solver, tried where the warm start fails); the "
        "others are the local methods alone.",
        "",
        *_height_section(tables.get("table4_height", pd.DataFrame())),
        *_actuator_section(tables.get("actuators", pd.DataFrame())),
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
        rows = df[
            (df["trajectory"] == traj)
            & (df["run"] == run_label)
            & (df["eps_mm"] == eps)
            & (df["leg_frames"] == "chain")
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
    paths += _height_figure(tables.get("table4_height", pd.DataFrame()), out_dir)
    paths += _actuator_figures(tables.get("actuators", pd.DataFrame()), out_dir)
    return paths


def _height_figure(heights: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Trajectory 1's totals and converged points against the circle's height."""
    if heights.empty:
        return []
    eps_all = list(dict.fromkeys(heights["eps_mm"]))
    fig, (ax_its, ax_ok) = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"chain": "-", "paper": "--"}
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (model, eps), g in heights.groupby(["leg_frames", "eps_mm"], sort=False):
        color = colors[eps_all.index(eps) % len(colors)]
        ls = styles.get(model, ":")
        ax_its.plot(
            g["height_m"],
            g["total_iterations"],
            ls,
            marker="o",
            ms=3,
            color=color,
            label=f"{model}, {eps:g} mm",
        )
        if eps == eps_all[0]:
            ax_ok.plot(g["height_m"], g["n_converged"], ls, marker="o", color="k", label=model)
    if "paper_total_iterations" in heights:
        for eps, value in (
            heights.groupby("eps_mm", sort=False)["paper_total_iterations"].first().items()
        ):
            color = colors[eps_all.index(eps) % len(colors)]
            ax_its.axhline(value, color=color, lw=0.8, alpha=0.6)
    ax_its.set_xlabel("circle height z [m]")
    ax_its.set_ylabel("total iterations over the path")
    ax_its.set_title("Table IV totals against height (thin lines: the paper's)", fontsize=9)
    ax_its.set_yscale("log")
    ax_its.legend(fontsize=7, ncol=2)
    ax_its.grid(True, alpha=0.3)
    ax_ok.set_xlabel("circle height z [m]")
    ax_ok.set_ylabel(f"converged points (epsilon {eps_all[0]:g} mm)")
    ax_ok.set_title("points converged with every limit held", fontsize=9)
    ax_ok.axhline(int(heights["n_targets"].iloc[0]), color="0.5", lw=0.8)
    ax_ok.legend(fontsize=8)
    ax_ok.grid(True, alpha=0.3)
    fig.suptitle(
        f"Trajectory 1 at heights {heights['height_m'].min():.2f}-"
        f"{heights['height_m'].max():.2f} m, run {heights['run'].iloc[0]}"
    )
    fig.tight_layout()
    path = out_dir / "table4_height.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def _actuator_figures(acts: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Each trajectory's 18 leg lengths per run and model, as fractions of their strokes."""
    if acts.empty:
        return []
    paths = []
    models = list(dict.fromkeys(acts["leg_frames"]))
    runs = list(dict.fromkeys(acts["run"]))
    for traj, part in acts.groupby("trajectory", sort=False):
        fig, axes = plt.subplots(
            len(runs),
            len(models),
            figsize=(5.5 * len(models), 1.9 * len(runs) + 0.8),
            sharex=True,
            sharey=True,
            squeeze=False,
        )
        cmap = plt.get_cmap("tab20")
        for r, label in enumerate(runs):
            for c, model in enumerate(models):
                ax = axes[r, c]
                g = part[(part["run"] == label) & (part["leg_frames"] == model)]
                ax.axhspan(0.0, 1.0, color="tab:green", alpha=0.08)
                ax.axhline(0.0, color="tab:green", lw=0.8)
                ax.axhline(1.0, color="tab:green", lw=0.8)
                for j, (_, lg) in enumerate(g.groupby(["module", "leg"])):
                    frac = (lg["length_m"] - lg["leg_min_m"]) / (lg["leg_max_m"] - lg["leg_min_m"])
                    ax.plot(lg["point"], frac, lw=0.9, color=cmap(j % 20))
                outside = g[g["stroke_margin_m"] < -1e-12]["point"].nunique()
                ax.set_title(
                    f"{label}, {model} leg frames ({outside} points outside a stroke)", fontsize=8
                )
                ax.grid(True, alpha=0.3)
                if c == 0:
                    ax.set_ylabel("stroke fraction")
        for ax in axes[-1]:
            ax.set_xlabel("point along the path")
        fig.suptitle(
            f"Trajectory {traj}: the 18 leg lengths as fractions of their strokes "
            "(band: 0 = sleeve l_b, 1 = l_b + l_r), epsilon "
            f"{acts['eps_mm'].iloc[0]:g} mm",
            fontsize=10,
        )
        fig.tight_layout()
        paths.append(out_dir / f"actuators_trajectory{traj}.png")
        fig.savefig(paths[-1], dpi=100)
        plt.close(fig)
    return paths
