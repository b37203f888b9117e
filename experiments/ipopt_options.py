"""IPOPT at its best: its options measured on the random, near and trajectory sets.

Each setting (:data:`SETTINGS`: the barrier strategy and its initial value, the warm-start
options, the NLP scaling, the paired U-joint rows, CasADi's JIT) solves the same sets as
the default, with the tip history off (timing runs):

- ``random``: seeded random reachable targets from the straight start;
- ``random-near``: the same targets from starts near their true configurations (warm
  starts, the warm-start options in play);
- ``near-full-reach``: targets with the chain nearly stretched, from the straight start;
- ``trajectory1``/``trajectory2``: the paper's circles (chain frames), each point warm-
  started from the answer at the last, as the trajectory experiment runs them.

Every answer is judged by the shared FK and ``Robot.check``. ``lost_converged`` counts the
targets the default converges on and the setting does not: a setting that loses none keeps
every status, and the fastest such setting is the one the default should be.
"""

from __future__ import annotations

import math

import pandas as pd

from hretr_bench import paper
from hretr_bench.api import solve
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.robot import Robot
from hretr_bench.sweep import SweepSpec, grid_targets
from hretr_bench.target import Target
from hretr_bench.targets import circle_path, near_full_reach_targets, nearby_starts, random_targets

TITLE = "IPOPT's options, measured"
TOL_M = 1e-6
SEED = 11
AGAIN = "default, again"
# (label, options): the first is the default against which statuses are compared. The
# default's options are repeated as AGAIN (an equal mapping, so its NLP is reused) to
# measure the spread of the times; a setting must beat the default by more than it.
SETTINGS = (
    ("default", {}),
    ("mu_strategy=monotone", {"mu_strategy": "monotone"}),
    ("mu_init=1e-2", {"ipopt_options": {"mu_init": 1e-2}}),
    ("mu_init=1e-3", {"ipopt_options": {"mu_init": 1e-3}}),
    ("warm_start=False", {"warm_start": False}),
    ("mu_oracle=probing", {"ipopt_options": {"mu_oracle": "probing"}}),
    ("mu_oracle=loqo", {"ipopt_options": {"mu_oracle": "loqo"}}),
    ("nlp_scaling_method=none", {"ipopt_options": {"nlp_scaling_method": "none"}}),
    ("u_joint_rows=paired", {"u_joint_rows": "paired"}),
    ("jit=True", {"jit": True}),
    ("paired + jit", {"u_joint_rows": "paired", "jit": True}),
    # the default once more, last: the run-to-run spread of the times on this machine
    (AGAIN, {"record_history": False}),
)
SETS = ("random", "random-near", "near-full-reach", "trajectory1", "trajectory2", "workspace")


def steps(settings=SETTINGS, **_) -> int:
    return len(settings)


def _cases(robot: Robot, n_targets: int, n_hard: int, n_points: int, n_workspace):
    """(set, [(tol_m, targets, starts or None for a warm-started path)])."""
    q_true, positions, normals = random_targets(robot, n_targets, SEED)
    targets = [Target(p, n) for p, n in zip(positions, normals, strict=True)]
    home = [robot.q_home()] * len(targets)
    near = list(nearby_starts(robot, q_true, SEED + 1))
    _, p_hard, n_hard_ = near_full_reach_targets(robot, n_hard, SEED + 2)
    hard = [Target(p, n) for p, n in zip(p_hard, n_hard_, strict=True)]
    cases = [("random", [(TOL_M, targets, home)]), ("random-near", [(TOL_M, targets, near)])]
    cases.append(("near-full-reach", [(TOL_M, hard, [robot.q_home()] * len(hard))]))
    for k, tilt in ((1, 0.0), (2, math.radians(30.0))):  # Table IV's runs, every epsilon
        P, N = circle_path(n_points, height_m=0.9, tilt_rad=tilt)
        path = [Target(p, n) for p, n in zip(P, N, strict=True)]
        cases.append((f"trajectory{k}", [(eps * 1e-3, path, None) for eps in paper.TABLE3_EPS_MM]))
    spec = SweepSpec()
    grid = grid_targets(spec, robot)
    grid = grid[grid["tilt_deg"] == 0.0]  # the vertical normals, where rows differ most
    grid = grid if n_workspace is None else grid.iloc[:: max(1, len(grid) // n_workspace)]
    P, N = grid[["px", "py", "pz"]].to_numpy(), grid[["nx", "ny", "nz"]].to_numpy()
    work = [Target(p, n) for p, n in zip(P, N, strict=True)]
    tol = spec.eps_mm[0] * 1e-3
    cases.append(("workspace", [(tol, work, [robot.q_home()] * len(work))]))
    return cases


def _solve_case(robot, options, parts, max_iter, keep=None) -> tuple[list[dict], float]:
    """One set's solves under one setting: rows (``keep``: only those target ids) and the
    time of any NLP built on the way (left out of each solve's time)."""
    rows, built, first = [], 0.0, 0
    for tol_m, targets, starts in parts:
        q = robot.q_home()
        for i, target in enumerate(targets):
            key = first + i
            if keep is not None and key not in keep:
                continue
            q0 = q if starts is None else starts[i]
            res = solve(
                robot, target, solver="ipopt", tol=tol_m, max_iter=max_iter, q0=q0, **options
            )
            q = res.q
            build = float(res.info.get("build_time_s", 0.0))
            built += build
            rows.append(
                {
                    "target_id": key,
                    "eps_mm": tol_m * 1e3,
                    "status": str(res.status),
                    "converged": res.converged,
                    "iterations": res.iterations,
                    "time_s": res.time_s - build,
                    "position_error_m": res.position_error_m,
                }
            )
        first += len(targets)
    return rows, built


def run(
    n_targets: int = 300,
    n_hard: int = 100,
    n_points: int = 60,
    n_workspace: int | None = None,
    settings=SETTINGS,
    max_iter: int = 500,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Every setting on every set; one row per solve (``ipopt_options``) and one per
    setting and set (``ipopt_options_summary``, with the NLP builds of each setting in
    ``build_time_s``). The workspace set is the grid's targets the default (the first
    setting) converges on: where a setting could lose one."""
    robot = Robot.paper() if robot is None else robot
    cases = _cases(robot, n_targets, n_hard, n_points, n_workspace)
    rows, builds, keep = [], {}, None
    for label, chosen in settings:
        options = {"record_history": False, **chosen}
        builds[label] = 0.0
        for case, parts in cases:
            mine, built = _solve_case(
                robot, options, parts, max_iter, keep if case == "workspace" else None
            )
            if case == "workspace" and keep is None:  # the default's: its converged ones
                keep = {r["target_id"] for r in mine if r["converged"]}
                mine = [r for r in mine if r["target_id"] in keep]
            rows += [{"setting": label, "case": case, **r} for r in mine]
            builds[label] += built
        if progress is not None:
            progress()
    df = pd.DataFrame(rows)
    s = summary(df)
    s["build_time_s"] = s["setting"].map(builds)
    return {"ipopt_options": df, "ipopt_options_summary": s}


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per setting and set: converged share, convergence lost against the default, times."""
    default = df[df["setting"] == df["setting"].iloc[0]].set_index(["case", "target_id"])
    out = []
    for (label, case), g in df.groupby(["setting", "case"], sort=False):
        base_rows = default.loc[case].loc[g["target_id"]]
        base = base_rows["converged"].to_numpy(dtype=bool)
        same = (g["iterations"].to_numpy() == base_rows["iterations"].to_numpy()).all() and (
            g["status"].to_numpy() == base_rows["status"].to_numpy()
        ).all()
        out.append(
            {
                "setting": label,
                "case": case,
                "n_targets": len(g),
                "success_rate": g["converged"].mean(),
                "lost_converged": int((base & ~g["converged"].to_numpy(dtype=bool)).sum()),
                "same_as_default": bool(same),
                "median_iterations": g["iterations"].median(),
                "median_time_s": g["time_s"].median(),
                "p95_time_s": g["time_s"].quantile(0.95),
                "total_time_s": g["time_s"].sum(),
            }
        )
    return pd.DataFrame(out)


def spread(s: pd.DataFrame) -> float:
    """The run-to-run spread of this machine's times: the largest relative difference in
    total solve time between the default and a setting that ran the same algorithm
    (``same_as_default``: every solve took the default's iterations to the default's
    status, as the default's second run, an option IPOPT ignores here, or the JIT does).
    The JIT is left out (it changes the cost of an iteration, not the iterations)."""
    total = s.groupby("setting", sort=False)["total_time_s"].sum()
    same = s.groupby("setting", sort=False)["same_as_default"].all()
    first = total.iloc[0]
    others = [k for k in total.index[1:] if same[k] and "jit" not in k]
    return max((abs(total[k] - first) / min(total[k], first) for k in others), default=0.0)


def choice(s: pd.DataFrame) -> str:
    """The setting the default should be: the fastest that loses no converged target (the
    least time over every set, its NLP builds included: CasADi's JIT compiles for seconds),
    where it beats the default by more than the spread of the default's two runs; else the
    default."""
    by = s.groupby("setting", sort=False)
    kept = by["lost_converged"].sum() == 0
    cost = by["total_time_s"].sum() + by["build_time_s"].first()
    default = cost.index[0]
    cost = cost.drop(AGAIN, errors="ignore")
    best = str(cost[kept[kept].index.intersection(cost.index)].idxmin())
    if cost[best] < cost[default] / (1.0 + spread(s)):
        return best
    return str(default)


def report(tables: dict, info: dict) -> str:
    s = tables["ipopt_options_summary"]
    sizes = s.groupby("case", sort=False)["n_targets"].first()
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Each setting against the default on the same sets: "
        + ", ".join(f"`{case}` ({n})" for case, n in sizes.items())
        + f". Tolerance {TOL_M * 1e3:g} mm on the random sets, Table IV's four epsilons "
        "along each trajectory (each point warm-started from the last), the sweep's 0.1 mm "
        "on its grid's vertical-normal targets that the default converges on. The tip "
        "history is off; every answer is judged by the shared FK and `Robot.check`. `lost`: "
        "targets the default converges on and the setting does not. Times are the median "
        "per solve [ms], without NLP builds; `total` sums every solve [s], `builds` the "
        "setting's NLP builds [s].",
        "",
        "| setting | "
        + " | ".join(f"{case}: conv. / lost / median ms" for case in sizes.index)
        + " | total [s] | builds [s] |",
        "|---|" + "---|" * (len(sizes) + 2),
    ]
    for label, rows in s.groupby("setting", sort=False):
        g = rows.set_index("case")
        cells = [
            f"{100 * g.loc[c, 'success_rate']:.1f} % / {g.loc[c, 'lost_converged']} / "
            f"{1e3 * g.loc[c, 'median_time_s']:.2f}"
            for c in sizes.index
        ]
        mark = " =" if label != s["setting"].iloc[0] and rows["same_as_default"].all() else ""
        lines.append(
            f"| {label}{mark} | "
            + " | ".join(cells)
            + f" | {g['total_time_s'].sum():.2f} | {g['build_time_s'].iloc[0]:.2f} |"
        )
    best = choice(s)
    lines += [
        "",
        "Settings marked `=` ran the default's algorithm: every solve took the default's "
        "iterations to its status (IPOPT ignores `mu_init` under `mu_strategy=adaptive`, "
        "and the gradient-based scaling leaves these rows unscaled), so their times differ "
        f"from the default's by noise alone: by up to {100 * spread(s):.1f} % in total, "
        "the spread of this machine's timings. The setting the default should be, the "
        "fastest that keeps every status (losing no converged target, builds included) "
        f"where it beats the default by more than that spread: **{best}**.",
        "",
    ]
    return "\n".join(lines)
