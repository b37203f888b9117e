"""Table III of the paper, regenerated: the target (0.4, 0.4, 0.9) m with a vertical normal.

:func:`run` solves the Table III problem for every epsilon and every reading of the
iteration (:data:`READINGS`) into one tidy table, one row per (reading, epsilon, module);
:func:`write` turns that table into ``results/table3.csv`` and ``results/table3.md``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from hretr_bench.experiments.provenance import markdown_header, provenance

from hretr_bench import paper
from hretr_bench.api import solve
from hretr_bench.robot import Robot
from hretr_bench.target import Target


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


def _time_solve(robot, target, tol, options, repeats: int) -> tuple[object, float]:
    """The result and the median wall time of ``repeats`` solves after one warm-up."""
    result = solve(robot, target, tol=tol, max_iter=1000, **options)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        solve(robot, target, tol=tol, max_iter=1000, **options)
        times.append(time.perf_counter() - start)
    return result, float(np.median(times)) if times else result.time_s


def run(robot: Robot | None = None, readings=READINGS, repeats: int = 5) -> pd.DataFrame:
    """Solve Table III for each reading and epsilon; one row per module.

    Args:
        robot: The robot (the paper's by default).
        readings: The readings to run; the first is the one reported in full.
        repeats: Timed repetitions per solve (median reported), after one warm-up.
    """
    robot = Robot.paper() if robot is None else robot
    target = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    paper_angles = np.rad2deg(paper.TABLE3_MODULE_ANGLES_RAD)
    rows = []
    for reading in readings:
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
                        "reading": reading.name,
                        "variant": reading.variant,
                        "delta_theta_deg": reading.delta_theta_deg,
                        "refine": reading.refine,
                        "eps_mm": eps_mm,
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
    return pd.DataFrame(rows)


def _per_solve(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (reading, epsilon) from the per-module table."""
    keys = ["reading", "eps_mm"]
    first = df.groupby(keys, sort=False).first().reset_index()
    first["largest_centre_distance_mm"] = (
        df.groupby(keys, sort=False)["centre_distance_mm"].max().to_numpy()
    )
    return first


def markdown(df: pd.DataFrame, info: dict | None = None) -> str:
    """The Markdown report of a :func:`run` table."""
    solves = _per_solve(df)
    default = df["reading"].iloc[0]
    mine = solves[solves["reading"] == default]
    title = "Table III: inverse displacement of the paper's numerical example"
    lines = [markdown_header(title, info)]
    lines += [
        "Target P_t = (0.4, 0.4, 0.9) m, end normal vertical (+z), straight start, "
        "theta_max = 40 deg, solver `fabrik` with its default settings "
        f"(reading `{default}`). The paper's values are those printed for epsilon = 1e-10 mm "
        "(Yuan et al. 2022, Table III); its times are MATLAB on an Intel i7-7700, ours the "
        "median of repeated solves from Python on the machine above. Regenerate with "
        "`hretr-bench table3` or `python experiments/table3.py`.",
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
    finest = df[(df["reading"] == default) & (df["eps_mm"] == min(paper.TABLE3_EPS_MM))]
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
        "`refine` = after the delta_theta steps, bracket the constraint boundary exactly. "
        "The default is `both`: `backward` lands as close here, but on longer trunks its "
        "forward pass pins the tip with a last module whose legs cannot turn onto the "
        "target normal, and it stalls (tests/test_fabrik.py::test_longer_trunks).",
        "",
        "| reading | variant | delta_theta [deg] | refine | status per epsilon "
        "| iterations per epsilon (paper 7 / 15 / 38 / 70) "
        "| largest centre distance at 1e-10 mm [mm] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, group in solves.groupby("reading", sort=False):
        g0 = group.iloc[0]
        statuses = " / ".join(group["status"])
        its = " / ".join(str(i) for i in group["iterations"])
        finest_dist = group[group["eps_mm"] == min(paper.TABLE3_EPS_MM)]
        lines.append(
            f"| `{name}` | {g0.variant} | {g0.delta_theta_deg:g} | {g0.refine} | {statuses} "
            f"| {its} | {finest_dist['largest_centre_distance_mm'].iloc[0]:.2f} |"
        )
    lines += [
        "",
        "## Where we differ from the paper, and why",
        "",
        "- P5 and P6 land where the paper has them; P2-P4 do not. The robot is redundant "
        "(12 joint DOF for a 5-D task), so the iteration's fixed point depends on the path, "
        "and the path depends on constraints the paper does not print (leg U-joint and "
        "spherical limits, gamma0) and on when its Delta-theta rules act. In the paper's "
        "configuration no leg is at its stroke and only modules 5 and 6 are at theta_max; "
        "in ours the leg rule holds module 2's leg 1 at its sleeve (0.156 m, to within one "
        "delta_theta step), which keeps module 2 straighter and P2-P4 elsewhere.",
        "- The paper's (phi_x, phi_y) of modules 3-6 follow frame conventions that its text "
        "does not give: from its printed angles our chain "
        "(F_k = F_{k-1} Rz(pi/3) Ry(phi_y) Rx(phi_x)) does not reproduce its printed centres. "
        "Compare centres, not angles, for those modules. For the same reason the paper's leg "
        "lengths of modules 3-6 differ from ours at the same centres by up to ~2.5 cm; "
        "modules 1 and 2 agree to 0.1 mm and 0.8 mm.",
        "- The cone-only reading reaches the target but breaks module 2's leg stroke: the "
        "framework reports it `infeasible`, as it must.",
        "- Times: the paper's are MATLAB; ours are `solve()` calls from Python (the compiled "
        "FABRIK kernel plus the framework's judging). Iteration counts are the comparable "
        "figure.",
        "",
    ]
    return "\n".join(lines)


def write(
    df: pd.DataFrame, out_dir: Path | str = "results", info: dict | None = None
) -> list[Path]:
    """Write ``table3.csv`` and ``table3.md`` into ``out_dir``; returns the paths."""
    info = provenance() if info is None else info  # before any file changes the tree
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_dir / "table3.csv", out_dir / "table3.md"
    df.to_csv(csv_path, index=False, float_format="%.12g")
    md_path.write_text(markdown(df, info))
    return [csv_path, md_path]
