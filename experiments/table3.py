"""Table III of the paper, regenerated: the target (0.4, 0.4, 0.9) m with a vertical normal.

:func:`run` solves the Table III problem for every epsilon and every reading of the
iteration (:data:`READINGS`) into one tidy table, one row per (reading, epsilon, module);
:func:`report` and :func:`figures` (Figs. 9-11) are made from it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import paper
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import draw_robot, plt, set_equal_3d
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.robot import Robot
from hretr_bench.target import Target

TITLE = "Table III: inverse displacement of the paper's numerical example"


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's open choices: which pass applies which rule."""

    name: str
    variant: str
    delta_theta_deg: float
    refine: bool

    def options(self) -> dict:
        return {
            "variant": self.variant,
            "delta_theta_rad": math.radians(self.delta_theta_deg),
            "refine": self.refine,
        }


DEFAULT_READING = Reading("default", "both", 1.0, False)
READINGS = (
    DEFAULT_READING,
    Reading("both-0.1deg", "both", 0.1, False),
    Reading("both-refine", "both", 1.0, True),
    Reading("backward", "backward", 1.0, False),
    Reading("backward-0.1deg", "backward", 0.1, False),
    Reading("backward-refine", "backward", 1.0, True),
    Reading("cone-only", "cone", 1.0, False),
)
# The readings of each size: all of them, or the default and the cone rule alone.
READING_SETS = {"all": READINGS, "quick": (DEFAULT_READING, READINGS[-1])}
FINEST_EPS_MM = min(paper.TABLE3_EPS_MM)


def _readings(readings) -> tuple[Reading, ...]:
    return READING_SETS[readings] if isinstance(readings, str) else tuple(readings)


def steps(readings="all", repeats: int = 5) -> int:
    return len(_readings(readings))


def _time_solve(robot, target, tol, options, repeats: int) -> tuple[object, float]:
    """The result and the median wall time of ``repeats`` solves after one warm-up."""
    result = solve(robot, target, tol=tol, max_iter=1000, **options)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        solve(robot, target, tol=tol, max_iter=1000, **options)
        times.append(time.perf_counter() - start)
    return result, float(np.median(times)) if times else result.time_s


def run(readings="all", repeats: int = 5, robot: Robot | None = None, progress=None) -> dict:
    """Solve Table III for each reading and epsilon; one row per module.

    Args:
        readings: A name of :data:`READING_SETS` or a sequence of :class:`Reading`; the
            first is the one reported in full.
        repeats: Timed repetitions per solve (median reported), after one warm-up.
        robot: The robot (the paper's by default).
        progress: Called after each reading.
    """
    robot = Robot.paper() if robot is None else robot
    target = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    paper_angles = np.rad2deg(paper.TABLE3_MODULE_ANGLES_RAD)
    rows = []
    for reading in _readings(readings):
        for e, eps_mm in enumerate(paper.TABLE3_EPS_MM):
            res, t = _time_solve(robot, target, eps_mm * 1e-3, reading.options(), repeats)
            angles = np.rad2deg(robot.module_angles(res.q))
            legs = res.constraints.leg_length_m
            theta = np.rad2deg(res.constraints.theta_rad)
            for k in range(robot.n_modules):
                centre = res.points[k + 1]
                paper_centre = paper.TABLE3_POINTS_M[k + 1]
                rows.append(
                    {
                        "run": reading.name,
                        "variant": reading.variant,
                        "delta_theta_deg": reading.delta_theta_deg,
                        "refine": reading.refine,
                        "eps_mm": eps_mm,
                        "converged": res.converged,
                        "status": str(res.status),
                        "iterations": res.iterations,
                        "time_s": t,
                        "position_error_m": res.position_error_m,
                        "normal_error_rad": res.normal_error_rad,
                        "worst_margin": res.constraints.worst_margin,
                        "module": k + 1,
                        "phi_x_deg": angles[k, 0],
                        "phi_y_deg": angles[k, 1],
                        "theta_deg": theta[k],
                        "x_m": centre[0],
                        "y_m": centre[1],
                        "z_m": centre[2],
                        "leg1_m": legs[k, 0],
                        "leg2_m": legs[k, 1],
                        "leg3_m": legs[k, 2],
                        "paper_phi_x_deg": paper_angles[k, 0],
                        "paper_phi_y_deg": paper_angles[k, 1],
                        "paper_x_m": paper_centre[0],
                        "paper_y_m": paper_centre[1],
                        "paper_z_m": paper_centre[2],
                        "paper_leg1_m": paper.TABLE3_LEGS_M[k, 0],
                        "paper_leg2_m": paper.TABLE3_LEGS_M[k, 1],
                        "paper_leg3_m": paper.TABLE3_LEGS_M[k, 2],
                        "centre_distance_mm": 1e3 * float(np.linalg.norm(centre - paper_centre)),
                        "paper_iterations": paper.TABLE3_ITERATIONS[e],
                        "paper_time_s": paper.TABLE3_TIME_S[e],
                    }
                )
        if progress is not None:
            progress()
    return {"table3": pd.DataFrame(rows)}


def _per_solve(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (reading, epsilon) from the per-module table."""
    keys = ["run", "eps_mm"]
    first = df.groupby(keys, sort=False).first().reset_index()
    first["largest_centre_distance_mm"] = (
        df.groupby(keys, sort=False)["centre_distance_mm"].max().to_numpy()
    )
    return first


def _differences(df: pd.DataFrame, robot: Robot) -> list[str]:
    """The findings of the default reading at the finest epsilon, computed from the table."""
    default = df["run"].iloc[0]
    rows = df[(df["run"] == default) & (df["eps_mm"] == FINEST_EPS_MM)]
    close = rows[rows["centre_distance_mm"] <= 1.0]
    far = rows[rows["centre_distance_mm"] > 1.0]
    out = []

    def names(part):
        return ", ".join(f"P{m}" for m in part["module"]) or "none"

    out.append(
        f"- Centres within 1 mm of the paper's: {names(close)}; farther: {names(far)}"
        + (f" (up to {far['centre_distance_mm'].max():.1f} mm)." if len(far) else ".")
        + " The robot is redundant (12 joint DOF for a 5-D task), so the iteration's fixed "
        "point depends on its route from the straight start, and the route on limits the "
        "paper does not print and on when its Delta-theta rules act (results/README.md)."
    )
    step = math.radians(rows["delta_theta_deg"].iloc[0])
    at_stroke = []
    for r in rows.itertuples():
        m = robot.modules[r.module - 1]
        for i, length in enumerate((r.leg1_m, r.leg2_m, r.leg3_m), start=1):
            # within what one Delta-theta step moves a leg end: r * step
            slack = m.r_moving_m * step
            if length - m.leg_min_m <= slack:
                at_stroke.append(f"module {r.module} leg {i} at its sleeve ({length:.4f} m)")
            elif m.leg_max_m - length <= slack:
                at_stroke.append(f"module {r.module} leg {i} at full stroke ({length:.4f} m)")
    theta_max = np.degrees(robot.theta_max_rad[0])
    pinned = rows[rows["theta_deg"] >= theta_max - 1e-6]["module"].tolist()
    out.append(
        "- Legs at the end of their stroke (within one Delta-theta step) in our answer: "
        + (", ".join(at_stroke) if at_stroke else "none")
        + f"; modules at theta_max = {theta_max:g} deg: "
        + (", ".join(str(m) for m in pinned) or "none")
        + "."
    )
    for name, group in df[df["eps_mm"] == FINEST_EPS_MM].groupby("run", sort=False):
        if group["status"].iloc[0] == "infeasible":
            out.append(
                f"- `{name}` reaches the target but breaks a limit (worst margin "
                f"{group['worst_margin'].iloc[0]:.3g}): the framework reports it `infeasible`."
            )
    return out


def report(tables: dict, info: dict, robot: Robot | None = None) -> str:
    """The Markdown report of the :func:`run` table."""
    robot = Robot.paper() if robot is None else robot
    df = tables["table3"]
    solves = _per_solve(df)
    default = df["run"].iloc[0]
    mine = solves[solves["run"] == default]
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Target P_t = (0.4, 0.4, 0.9) m, end normal vertical (+z), straight start, "
        "theta_max = 40 deg, solver `fabrik` with its default settings "
        f"(reading `{default}`). The paper's values are those printed for epsilon = 1e-10 mm "
        "(Yuan et al. 2022, Table III); its times are MATLAB on an Intel i7-7700, ours the "
        "median of repeated `solve()` calls from Python on the machine above. Regenerate with "
        "`hretr-bench run table3`.",
        "",
        "## Iterations and time per epsilon",
        "",
        "| epsilon [mm] | status | iterations (ours / paper) | time [ms] (ours / paper) "
        "| tip error [m] | normal error [deg] | largest centre distance to paper [mm] |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, r in mine.iterrows():
        lines.append(
            f"| {r.eps_mm:g} | {r.status} | {r.iterations} / {r.paper_iterations} "
            f"| {1e3 * r.time_s:.2f} / {1e3 * r.paper_time_s:.1f} | {r.position_error_m:.2e} "
            f"| {math.degrees(r.normal_error_rad):.2e} | {r.largest_centre_distance_mm:.2f} |"
        )
    finest = df[(df["run"] == default) & (df["eps_mm"] == FINEST_EPS_MM)]
    lines += [
        "",
        "## Configuration at epsilon = 1e-10 mm, module by module",
        "",
        "Centres are the moving-platform centres P_k; theta is the central U-joint angle.",
        "",
        "| module | phi_x [deg] ours / paper | phi_y [deg] ours / paper | theta [deg] "
        "| centre [m] ours | centre [m] paper | distance [mm] | legs [m] ours | legs [m] paper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in finest.iterrows():
        lines.append(
            f"| {r.module} | {r.phi_x_deg:.4f} / {r.paper_phi_x_deg:.4f} "
            f"| {r.phi_y_deg:.4f} / {r.paper_phi_y_deg:.4f} | {r.theta_deg:.3f} "
            f"| ({r.x_m:.4f}, {r.y_m:.4f}, {r.z_m:.4f}) "
            f"| ({r.paper_x_m:.4f}, {r.paper_y_m:.4f}, {r.paper_z_m:.4f}) "
            f"| {r.centre_distance_mm:.2f} "
            f"| {r.leg1_m:.4f}, {r.leg2_m:.4f}, {r.leg3_m:.4f} "
            f"| {r.paper_leg1_m:.4f}, {r.paper_leg2_m:.4f}, {r.paper_leg3_m:.4f} |"
        )
    lines += [
        "",
        "## Readings of the iteration",
        "",
        "The paper does not say in which pass each rule acts, nor its step delta_theta. "
        "`variant`: `both` = cone rule and leg rules (length, leg U joint, spherical) in both "
        "passes, `backward` = leg rules in the backward pass only, `cone` = cone rule only. "
        "`refine` = after the delta_theta steps, bracket the constraint boundary exactly.",
        "",
        "| reading | variant | delta_theta [deg] | refine | status per epsilon "
        "| iterations per epsilon (paper 7 / 15 / 38 / 70) "
        "| largest centre distance at 1e-10 mm [mm] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, group in solves.groupby("run", sort=False):
        g0 = group.iloc[0]
        statuses = " / ".join(group["status"])
        its = " / ".join(str(i) for i in group["iterations"])
        finest_dist = group[group["eps_mm"] == FINEST_EPS_MM]
        lines.append(
            f"| `{name}` | {g0.variant} | {g0.delta_theta_deg:g} | {g0.refine} | {statuses} "
            f"| {its} | {finest_dist['largest_centre_distance_mm'].iloc[0]:.2f} |"
        )
    lines += ["", "## Where we differ from the paper", "", *_differences(df, robot)]
    lines += [
        "- Angles and legs of modules 3-6 follow the robot's leg-frame model; see "
        "results/README.md for what that model is and how it differs from the paper's.",
        "- Times: the paper's are MATLAB; ours are `solve()` calls from Python (the compiled "
        "FABRIK kernel plus the framework's judging). Iteration counts are the comparable "
        "figure.",
        "",
    ]
    return "\n".join(lines)


def figures(tables: dict, out_dir: Path, tol_m: float = 1e-6) -> list[Path]:
    """Figs. 9-10 (central links without / with constraints) and Fig. 11 (whole robot)."""
    robot = Robot.paper()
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
