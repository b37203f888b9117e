"""The libraries users would pick instead: outside IK solvers beside ours, judged alike.

Every solver -- ours and each installed peer (``solvers.peers()``) -- gets the same seeded
random reachable targets (FK of admissible configurations, with their end normals) from the
straight start, and the paper's Table III target. Each answer is judged by the shared FK
and ``Robot.check``: ``reached`` means tip and normal within tolerance, ``converged`` that
every mechanism limit holds as well. The peers know only what the URDF says of the limits
(the joint box); the report says what each was told. Peers that are not installed are
listed with their install line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import paper, solvers
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import plt
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.problem import default_normal_tol
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import random_targets

TITLE = "Peers: outside IK libraries on the same robot, judged by the same model"
OURS = ("fabrik", "fabrik-plus", "dls", "dls-qp", "sqp", "ipopt")
TOL_M = 1e-6
SEED = 7
# What each peer is told and what it cannot know, for the report.
TOLD = {
    "pink": "5-D: FrameTask, position cost 1, orientation cost [1, 1, 0] in the end frame; "
    "QP per step (daqp), the URDF's joint box; up to max_iter steps",
    "pink-limits": "as `pink`, plus every mechanism limit (cone, leg strokes, leg U and "
    "spherical joints) as a pink limit linearised each step by finite differences",
    "ikpy": "5-D: orientation_mode='Z' (end z axis along the normal); scipy least squares "
    "within the URDF's joint box",
    "trac-ik": "6-D pose: the normal with the start's end frame turned onto it (a reachable "
    "spin); epsilon = the tolerance, 5 ms timeout with TRAC-IK's own restarts",
    "rtb": "5-D: ik_LM with mask [1, 1, 1, 1, 1, 0] after turning the world so that the "
    "normal is world z; tol = tol^2 / 2 on its E; 4 searches (its own restarts)",
    "pybullet": "6-D pose as for TRAC-IK; calculateInverseKinematics (DLS), "
    "residualThreshold = the tolerance, up to max_iter iterations",
}
FULL = "the mechanism's bend cone, leg strokes, leg U joints and spherical joints"


def _solvers(names) -> list[str]:
    if names is not None:
        return list(names)
    return [*OURS, *solvers.peers()]


def steps(n_targets: int = 1000, solver_names=None) -> int:
    return len(_solvers(solver_names))


def _worst_limit(res) -> str:
    """The limit broken most (by its margin, in its unit), or '' if none breaks."""
    if not res.constraints.violations:
        return ""
    v = min(res.constraints.violations, key=lambda v: v.margin)
    return f"{v.kind} module {v.module}" + ("" if v.leg is None else f" leg {v.leg}")


def run(
    n_targets: int = 1000,
    solver_names=None,
    tol_m: float = TOL_M,
    max_iter: int = 500,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Solve the random set and the Table III target with every solver; one row per solve
    (``peers``) and one per solver and case (``peers_summary``)."""
    robot = Robot.paper() if robot is None else robot
    _, positions, normals = random_targets(robot, n_targets, SEED)
    cases = [("table3", 0, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL))]
    pairs = enumerate(zip(positions, normals, strict=True))
    cases += [("random", i, Target(p, n)) for i, (p, n) in pairs]
    rows = []
    for name in _solvers(solver_names):
        for case, i, target in cases:
            res = solve(robot, target, solver=name, tol=tol_m, max_iter=max_iter)
            rows.append(
                {
                    "case": case,
                    "target_id": i,
                    "solver": name,
                    "reached": res.reached,
                    "converged": res.converged,
                    "status": str(res.status),
                    "iterations": res.iterations,
                    "time_s": res.time_s,
                    "position_error_m": res.position_error_m,
                    "normal_error_rad": res.normal_error_rad,
                    "worst_margin": res.worst_margin,
                    "worst_limit": _worst_limit(res),
                }
            )
        if progress is not None:
            progress()
    df = pd.DataFrame(rows)
    return {"peers": df, "peers_summary": summary(df)}


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per solver and case: reached, reached with every limit, the limit broken most, times."""
    out = []
    for (solver, case), g in df.groupby(["solver", "case"], sort=False):
        broken = g[g["reached"] & ~g["converged"]]
        kinds = broken["worst_limit"].str.split(" ").str[0]
        out.append(
            {
                "solver": solver,
                "case": case,
                "n_targets": len(g),
                "reached_rate": g["reached"].mean(),
                "success_rate": g["converged"].mean(),
                "n_violating": int(len(broken)),
                "worst_limit": kinds.value_counts().index[0] if len(kinds) else "",
                "min_worst_margin": g["worst_margin"].min(),
                "median_time_s": g["time_s"].median(),
                "p95_time_s": g["time_s"].quantile(0.95),
            }
        )
    return pd.DataFrame(out)


def report(tables: dict, info: dict, tol_m: float = TOL_M) -> str:
    df, s = tables["peers"], tables["peers_summary"]
    n = int(df[df["case"] == "random"]["target_id"].nunique())
    lines = [markdown_header(TITLE, info)]
    normal_tol = default_normal_tol(Robot.paper(), tol_m)
    lines += [
        f"{n} seeded reachable targets (seed {SEED}: FK of random admissible configurations, "
        "with their end normals) and the paper's Table III target, every solver from the "
        f"straight start, tolerance {tol_m * 1e3:g} mm and {normal_tol:g} rad. `reached`: tip "
        "and normal within tolerance by the shared FK; `converged`: reached with every "
        "mechanism limit holding (`Robot.check`). Times are each result's `time_s`, the "
        "library call inside `solve` with the adapter around it, without the framework's "
        'judging. Regenerate with `pip install -e ".[peers]"` and `hretr-bench run peers`.',
        "",
        "| solver | reached | reached, every limit holding | limit broken most "
        "| median time [ms] | p95 time [ms] | Table III target | its worst broken limit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    random_rows = s[s["case"] == "random"].set_index("solver")
    table3 = df[df["case"] == "table3"].set_index("solver")
    for name, r in random_rows.iterrows():
        t3 = table3.loc[name]
        lines.append(
            f"| {name} | {100 * r.reached_rate:.1f} % | {100 * r.success_rate:.1f} % "
            f"| {r.worst_limit or '-'} | {1e3 * r.median_time_s:.2f} | {1e3 * r.p95_time_s:.2f} "
            f"| {t3.status} | {t3.worst_limit or '-'} |"
        )
    present = [name for name in random_rows.index if name in TOLD]
    lines += ["", "## What each peer was told", ""]
    lines += [f"- `{name}`: {TOLD[name]}." for name in present]
    lines += [
        "",
        f"No peer but `pink-limits` is told of {FULL}: a URDF carries only the joint box "
        "|q_j| <= theta_max. Our solvers enforce them all.",
    ]
    missing = {k: v for k, v in solvers.unavailable().items() if k in solvers.PEERS}
    if missing:
        lines += ["", "Not installed here (not in the table):", ""]
        lines += [f"- `{name}`: {why}" for name, why in missing.items()]
    lines += [
        "",
        "placo is not offered: it pins `pin==3.8.0`, which would downgrade this package's "
        "Pinocchio; it needs an environment of its own.",
        "",
    ]
    return "\n".join(lines)


def figures(tables: dict, out_dir: Path) -> list[Path]:
    """Reached and reached-with-every-limit per solver, and the median time."""
    s = tables["peers_summary"]
    s = s[s["case"] == "random"]
    names = s["solver"].tolist()
    x = np.arange(len(names))
    fig, (ax, ax_t) = plt.subplots(1, 2, figsize=(12, 4.2))
    ax.bar(x - 0.2, 100 * s["reached_rate"], 0.4, label="reached (tip and normal)")
    ax.bar(x + 0.2, 100 * s["success_rate"], 0.4, label="reached, every limit holding")
    ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 115)
    ax.set_ylabel("targets [%]")
    ax.legend(fontsize=8, loc="upper center", ncol=2)
    ax.set_title("Random reachable targets, judged by the shared model", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax_t.bar(x, 1e3 * s["median_time_s"], color="0.5")
    ax_t.set_yscale("log")
    ax_t.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax_t.set_ylabel("median time per target [ms]")
    ax_t.set_title("Median time of the library call (judging excluded)", fontsize=9)
    ax_t.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    path = out_dir / "peers.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]
