"""Table III of the paper, regenerated: the target (0.4, 0.4, 0.9) m with a vertical normal.

:func:`run` solves the Table III problem under each leg-frame model (:data:`LEG_FRAMES`),
for every epsilon and every reading of the iteration (:data:`READINGS`), into one tidy table,
one row per (model, reading, epsilon, module); it adds every solver's answer at the finest
epsilon and the paper's own configuration under both models (:func:`paper_configuration`).
:func:`report` and :func:`figures` (Figs. 9-11) are made from them. Angles are reported in
the paper's convention (``Robot.module_angles(q, "paper")``), comparable with the printed
ones under either model.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import paper
from hretr_bench import solvers as registry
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


def steps(readings="all", repeats: int = 5, leg_frames=("chain", "paper"), solvers=()) -> int:
    return len(_readings(readings)) * len(leg_frames)


def _time_solve(robot, target, tol, options, repeats: int) -> tuple[object, float]:
    """The result and the median wall time of ``repeats`` solves after one warm-up."""
    result = solve(robot, target, tol=tol, max_iter=1000, **options)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        solve(robot, target, tol=tol, max_iter=1000, **options)
        times.append(time.perf_counter() - start)
    return result, float(np.median(times)) if times else result.time_s


LEG_FRAMES = ("chain", "paper")


def _configuration_row(robot: Robot, q, k: int) -> dict:
    """Module k's angles (the paper's convention), bend, centre and legs in configuration q."""
    angles = np.rad2deg(robot.module_angles(q, "paper"))
    report = robot.check(q)
    centre = robot.points(q)[k + 1]
    legs = report.leg_length_m
    return {
        "module": k + 1,
        "phi_x_deg": angles[k, 0],
        "phi_y_deg": angles[k, 1],
        "theta_deg": math.degrees(report.theta_rad[k]),
        "spin_deg": math.degrees(robot.spins_rad(q)[k]),
        "x_m": centre[0],
        "y_m": centre[1],
        "z_m": centre[2],
        "leg1_m": legs[k, 0],
        "leg2_m": legs[k, 1],
        "leg3_m": legs[k, 2],
    }


def _paper_columns(k: int, angles_rad, points, legs) -> dict:
    """The paper's printed angles, centre and legs of module k, and the paper's values."""
    angles = np.rad2deg(angles_rad)
    return {
        "paper_phi_x_deg": angles[k, 0],
        "paper_phi_y_deg": angles[k, 1],
        "paper_x_m": points[k + 1, 0],
        "paper_y_m": points[k + 1, 1],
        "paper_z_m": points[k + 1, 2],
        "paper_leg1_m": legs[k, 0],
        "paper_leg2_m": legs[k, 1],
        "paper_leg3_m": legs[k, 2],
    }


def _errors(row: dict) -> dict:
    """Distances of a row's centre, legs and angles from the paper's, in the same row."""
    centre = np.array([row["x_m"], row["y_m"], row["z_m"]])
    paper_centre = np.array([row["paper_x_m"], row["paper_y_m"], row["paper_z_m"]])
    legs = np.array([row[f"leg{i}_m"] - row[f"paper_leg{i}_m"] for i in (1, 2, 3)])
    angles = [row["phi_x_deg"] - row["paper_phi_x_deg"], row["phi_y_deg"] - row["paper_phi_y_deg"]]
    return {
        "centre_distance_mm": 1e3 * float(np.linalg.norm(centre - paper_centre)),
        "leg_error_mm": 1e3 * float(np.max(np.abs(legs))),
        "angle_error_deg": float(np.max(np.abs(angles))),
    }


def paper_configuration(leg_frames=LEG_FRAMES) -> pd.DataFrame:
    """The paper's own Table III configuration under each leg-frame model.

    For every epsilon column and module, two rows: ``source = centres``, the configuration
    through the printed centres (end normal vertical), its legs and angles beside the
    printed ones; ``source = angles``, the configuration of the printed angles (the paper's
    convention), its centres and legs beside the printed ones.
    """
    rows = []
    for model in leg_frames:
        robot = Robot.paper(leg_frames=model)
        for eps_mm, (angles, points, legs) in paper.TABLE3_COLUMNS.items():
            sources = {
                "centres": paper.table3_q(robot, eps_mm),
                "angles": robot.q_from_module_angles(angles, "paper"),
            }
            for source, q in sources.items():
                for k in range(robot.n_modules):
                    row = {"leg_frames": model, "eps_mm": eps_mm, "source": source}
                    row |= _configuration_row(robot, q, k) | _paper_columns(k, angles, points, legs)
                    rows.append(row | _errors(row))
    return pd.DataFrame(rows)


def run(
    readings="all",
    repeats: int = 5,
    leg_frames=LEG_FRAMES,
    solvers=None,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Solve Table III for each leg-frame model, reading and epsilon; one row per module.

    Args:
        readings: A name of :data:`READING_SETS` or a sequence of :class:`Reading`; the
            first is the one reported in full.
        repeats: Timed repetitions per solve (median reported), after one warm-up.
        leg_frames: The leg-frame models to run (``Robot(leg_frames=...)``).
        solvers: Solvers whose answers at the finest epsilon go into ``table3_solvers``
            (None: every one of ours, :func:`hretr_bench.solvers.ours`).
        robot: The robot (the paper's by default), taken under each of ``leg_frames``.
        progress: Called after each (model, reading).

    Returns:
        ``table3`` (FABRIK's readings), ``table3_solvers`` (every solver at 1e-10 mm) and
        ``table3_paper_configuration`` (:func:`paper_configuration`).
    """
    base = Robot.paper() if robot is None else robot
    solvers = registry.ours() if solvers is None else solvers
    target = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    finest = paper.TABLE3_COLUMNS[FINEST_EPS_MM]
    rows, solver_rows = [], []
    for model in leg_frames:
        robot = base.with_leg_frames(model)
        for reading in _readings(readings):
            for e, eps_mm in enumerate(paper.TABLE3_EPS_MM):
                res, t = _time_solve(robot, target, eps_mm * 1e-3, reading.options(), repeats)
                for k in range(robot.n_modules):
                    row = {
                        "leg_frames": model,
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
                        "worst_margin": res.worst_margin,
                    }
                    row |= _configuration_row(robot, res.q, k) | _paper_columns(k, *finest)
                    rows.append(
                        row
                        | _errors(row)
                        | {
                            "paper_iterations": paper.TABLE3_ITERATIONS[e],
                            "paper_time_s": paper.TABLE3_TIME_S[e],
                        }
                    )
            if progress is not None:
                progress()
        for name in solvers:
            res = solve(robot, target, solver=name, tol=FINEST_EPS_MM * 1e-3, max_iter=1000)
            for k in range(robot.n_modules):
                row = {
                    "leg_frames": model,
                    "solver": name,
                    "eps_mm": FINEST_EPS_MM,
                    "status": str(res.status),
                    "converged": res.converged,
                    "iterations": res.iterations,
                    "worst_margin": res.worst_margin,
                }
                row |= _configuration_row(robot, res.q, k) | _paper_columns(k, *finest)
                solver_rows.append(row | _errors(row))
    return {
        "table3": pd.DataFrame(rows),
        "table3_solvers": pd.DataFrame(solver_rows),
        "table3_paper_configuration": paper_configuration(leg_frames),
    }


def _per_solve(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (model, reading, epsilon) from the per-module table."""
    keys = ["leg_frames", "run", "eps_mm"]
    first = df.groupby(keys, sort=False).first().reset_index()
    for column in ("centre_distance_mm", "leg_error_mm", "angle_error_deg"):
        first[f"largest_{column}"] = df.groupby(keys, sort=False)[column].max().to_numpy()
    return first


def _differences(rows: pd.DataFrame, robot: Robot) -> list[str]:
    """The findings of one model's default reading at the finest epsilon, from the table."""
    close = rows[rows["centre_distance_mm"] <= 1.0]
    far = rows[rows["centre_distance_mm"] > 1.0]
    model = rows["leg_frames"].iloc[0]
    out = []

    def names(part):
        return ", ".join(f"P{m}" for m in part["module"]) or "none"

    out.append(
        f"- `{model}`: centres within 1 mm of the paper's: {names(close)}; farther: "
        f"{names(far)}"
        + (f" (up to {far['centre_distance_mm'].max():.1f} mm)." if len(far) else ".")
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
        f"- `{model}`: legs at the end of their stroke (within one Delta-theta step) in our "
        "answer: "
        + (", ".join(at_stroke) if at_stroke else "none")
        + f"; modules at theta_max = {theta_max:g} deg: "
        + (", ".join(str(m) for m in pinned) or "none")
        + "."
    )
    return out


def _legs(r, prefix: str = "") -> str:
    return ", ".join(f"{getattr(r, f'{prefix}leg{i}_m'):.4f}" for i in (1, 2, 3))


def _paper_configuration_section(config: pd.DataFrame) -> list[str]:
    if config.empty:
        return []
    lines = [
        "## The paper's own configuration under both leg-frame models",
        "",
        "The printed centres fix the configuration whatever the frames; the legs (and the "
        "angles' meaning) depend on the frames the legs are attached in. `chain`: the "
        "physical U-joint chain. `paper`: every platform frame built from its normal alone, "
        "A(n) = Ry(atan2(n_x, n_z)) Rx(-asin n_y), module k's legs in A(n_{k-1}) Rz(tau_k) and "
        'A(n_k) Rz(tau_k) (`Robot(leg_frames="paper")`; results/README.md). Angles are the '
        'paper\'s convention in both (`Robot.module_angles(q, "paper")`, the moving normal in '
        "the paper's base frame), which depends on the centres only.",
        "",
        "Errors are the largest over the six modules; centre errors are per coordinate, as "
        "the table prints them (to 0.1 mm), legs to 0.1 mm and angles to 1e-4 deg.",
        "",
        "| leg frames | epsilon [mm] | from the printed centres: largest leg error [mm] "
        "| largest angle error [deg] | from the printed angles: largest centre error [mm] "
        "| largest leg error [mm] |",
        "|---|---|---|---|---|---|",
    ]
    axes = [("x_m", "paper_x_m"), ("y_m", "paper_y_m"), ("z_m", "paper_z_m")]
    for (model, eps), g in config.groupby(["leg_frames", "eps_mm"], sort=False):
        c, a = g[g["source"] == "centres"], g[g["source"] == "angles"]
        coordinate = max(float((a[ours] - a[printed]).abs().max()) for ours, printed in axes)
        lines.append(
            f"| {model} | {eps:g} | {c['leg_error_mm'].max():.3f} "
            f"| {c['angle_error_deg'].max():.3f} | {1e3 * coordinate:.3f} "
            f"| {a['leg_error_mm'].max():.3f} |"
        )
    finest = config[(config["eps_mm"] == FINEST_EPS_MM) & (config["source"] == "centres")]
    chain = finest[finest["leg_frames"] == "chain"].set_index("module")
    ours = finest[finest["leg_frames"] == "paper"].set_index("module")
    if not chain.empty and not ours.empty:
        lines += [
            "",
            "At epsilon = 1e-10 mm, from the printed centres, module by module. The spin "
            "delta_k is the paper's moving leg frame relative to its base leg frame, "
            "Ry(phi_y) Rx(phi_x) Rz(delta_k): a U joint has delta_k = 0, so the paper's frames "
            "are not a physical U-joint chain from module 2 on.",
            "",
            "| module | phi_x [deg] ours / paper | phi_y [deg] ours / paper | spin delta_k [deg] "
            "| legs [m], `chain` | legs [m], `paper` | legs [m], printed |",
            "|---|---|---|---|---|---|---|",
        ]
        for module, r in ours.iterrows():
            lines.append(
                f"| {module} | {r.phi_x_deg:.4f} / {r.paper_phi_x_deg:.4f} "
                f"| {r.phi_y_deg:.4f} / {r.paper_phi_y_deg:.4f} | {r.spin_deg:.2f} "
                f"| {_legs(chain.loc[module])} | {_legs(r)} | {_legs(r, 'paper_')} |"
            )
    return [*lines, ""]


def _solvers_section(solvers: pd.DataFrame) -> list[str]:
    if solvers.empty:
        return []
    lines = [
        "## Every solver's answer at epsilon = 1e-10 mm",
        "",
        "The same target from the straight start under each leg-frame model, judged by that "
        "model. Errors are the largest over the six modules, against the paper's printed "
        "centres, legs and angles.",
        "",
        "| leg frames | solver | status | iterations | largest centre distance [mm] "
        "| largest leg error [mm] | largest angle error [deg] | worst margin |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (model, name), g in solvers.groupby(["leg_frames", "solver"], sort=False):
        r = g.iloc[0]
        lines.append(
            f"| {model} | {name} | {r.status} | {r.iterations} "
            f"| {g['centre_distance_mm'].max():.2f} | {g['leg_error_mm'].max():.2f} "
            f"| {g['angle_error_deg'].max():.2f} | {r.worst_margin:.3g} |"
        )
    return [*lines, ""]


def report(tables: dict, info: dict, robot: Robot | None = None) -> str:
    """The Markdown report of the :func:`run` tables."""
    robot = Robot.paper() if robot is None else robot
    df = tables["table3"]
    solves = _per_solve(df)
    default = df["run"].iloc[0]
    mine = solves[solves["run"] == default]
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Target P_t = (0.4, 0.4, 0.9) m, end normal vertical (+z), straight start, "
        "theta_max = 40 deg, solver `fabrik` with its default settings "
        f"(reading `{default}`), under each leg-frame model (`leg_frames`). The paper's "
        "values are those printed for epsilon = 1e-10 mm (Yuan et al. 2022, Table III); its "
        "times are MATLAB on an Intel i7-7700, ours the median of repeated `solve()` calls "
        "from Python on the machine above. Regenerate with `hretr-bench run table3`.",
        "",
        *_paper_configuration_section(tables.get("table3_paper_configuration", pd.DataFrame())),
        "## Iterations and time per epsilon",
        "",
        "| leg frames | epsilon [mm] | status | iterations (ours / paper) "
        "| time [ms] (ours / paper) | tip error [m] | normal error [deg] "
        "| largest centre distance to paper [mm] | largest leg error [mm] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in mine.iterrows():
        lines.append(
            f"| {r.leg_frames} | {r.eps_mm:g} | {r.status} "
            f"| {r.iterations} / {r.paper_iterations} "
            f"| {1e3 * r.time_s:.2f} / {1e3 * r.paper_time_s:.1f} | {r.position_error_m:.2e} "
            f"| {math.degrees(r.normal_error_rad):.2e} | {r.largest_centre_distance_mm:.2f} "
            f"| {r.largest_leg_error_mm:.2f} |"
        )
    finest = df[(df["run"] == default) & (df["eps_mm"] == FINEST_EPS_MM)]
    for model, rows in finest.groupby("leg_frames", sort=False):
        lines += [
            "",
            f"## FABRIK's configuration at epsilon = 1e-10 mm, `{model}` leg frames",
            "",
            "Centres are the moving-platform centres P_k; theta is the central U-joint angle; "
            "angles in the paper's convention.",
            "",
            "| module | phi_x [deg] ours / paper | phi_y [deg] ours / paper | theta [deg] "
            "| centre [m] ours | centre [m] paper | distance [mm] | legs [m] ours "
            "| legs [m] paper |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for _, r in rows.iterrows():
            lines.append(
                f"| {r.module} | {r.phi_x_deg:.4f} / {r.paper_phi_x_deg:.4f} "
                f"| {r.phi_y_deg:.4f} / {r.paper_phi_y_deg:.4f} | {r.theta_deg:.3f} "
                f"| ({r.x_m:.4f}, {r.y_m:.4f}, {r.z_m:.4f}) "
                f"| ({r.paper_x_m:.4f}, {r.paper_y_m:.4f}, {r.paper_z_m:.4f}) "
                f"| {r.centre_distance_mm:.2f} | {_legs(r)} | {_legs(r, 'paper_')} |"
            )
    lines += ["", *_solvers_section(tables.get("table3_solvers", pd.DataFrame()))]
    lines += [
        "## Readings of the iteration",
        "",
        "The paper does not say in which pass each rule acts, nor its step delta_theta. "
        "`variant`: `both` = cone rule and leg rules (length, leg U joint, spherical) in both "
        "passes, `backward` = leg rules in the backward pass only, `cone` = cone rule only. "
        "`refine` = after the delta_theta steps, bracket the constraint boundary exactly.",
        "",
        "| leg frames | reading | variant | delta_theta [deg] | refine | status per epsilon "
        "| iterations per epsilon (paper 7 / 15 / 38 / 70) "
        "| largest centre distance at 1e-10 mm [mm] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (model, name), group in solves.groupby(["leg_frames", "run"], sort=False):
        g0 = group.iloc[0]
        statuses = " / ".join(group["status"])
        its = " / ".join(str(i) for i in group["iterations"])
        finest_dist = group[group["eps_mm"] == FINEST_EPS_MM]
        lines.append(
            f"| {model} | `{name}` | {g0.variant} | {g0.delta_theta_deg:g} | {g0.refine} "
            f"| {statuses} | {its} | {finest_dist['largest_centre_distance_mm'].iloc[0]:.2f} |"
        )
    lines += ["", "## Where we differ from the paper", ""]
    for _, rows in finest.groupby("leg_frames", sort=False):
        lines += _differences(rows, robot)
    lines.append(
        "- The robot is redundant (12 joint DOF for a 5-D task), so the iteration's fixed "
        "point depends on its route from the straight start, and the route on limits the "
        "paper does not print and on when its Delta-theta rules act (results/README.md)."
    )
    for (model, name), group in df[df["eps_mm"] == FINEST_EPS_MM].groupby(
        ["leg_frames", "run"], sort=False
    ):
        if group["status"].iloc[0] == "infeasible":
            lines.append(
                f"- `{name}` (`{model}`) reaches the target but breaks a limit (worst margin "
                f"{group['worst_margin'].iloc[0]:.3g}): the framework reports it `infeasible`."
            )
    lines += [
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
