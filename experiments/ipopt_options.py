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

from hretr_bench.api import solve
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import circle_path, near_full_reach_targets, nearby_starts, random_targets

TITLE = "IPOPT's options, measured"
TOL_M = 1e-6
SEED = 11
# (label, options): the first is the default against which statuses are compared.
SETTINGS = (
    ("default", {}),
    ("mu_strategy=monotone", {"mu_strategy": "monotone"}),
    ("mu_init=1e-2", {"ipopt_options": {"mu_init": 1e-2}}),
    ("mu_init=1e-3", {"ipopt_options": {"mu_init": 1e-3}}),
    ("warm_start=False", {"warm_start": False}),
    ("warm-start mu_init=1e-3", {"ipopt_options": {"mu_init": 1e-3}, "warm_start": True}),
    ("nlp_scaling_method=none", {"ipopt_options": {"nlp_scaling_method": "none"}}),
    ("u_joint_rows=paired", {"u_joint_rows": "paired"}),
    ("jit=True", {"jit": True}),
    ("paired + jit", {"u_joint_rows": "paired", "jit": True}),
)
SETS = ("random", "random-near", "near-full-reach", "trajectory1", "trajectory2")


def steps(settings=SETTINGS, **_) -> int:
    return len(settings)


def _cases(robot: Robot, n_targets: int, n_hard: int, n_points: int):
    """(set, targets, starts or None for a warm-started path)."""
    q_true, positions, normals = random_targets(robot, n_targets, SEED)
    targets = [Target(p, n) for p, n in zip(positions, normals, strict=True)]
    home = [robot.q_home()] * len(targets)
    near = list(nearby_starts(robot, q_true, SEED + 1))
    _, p_hard, n_hard_ = near_full_reach_targets(robot, n_hard, SEED + 2)
    hard = [Target(p, n) for p, n in zip(p_hard, n_hard_, strict=True)]
    cases = [("random", targets, home), ("random-near", targets, near)]
    cases.append(("near-full-reach", hard, [robot.q_home()] * len(hard)))
    for k, tilt in ((1, 0.0), (2, math.radians(30.0))):
        P, N = circle_path(n_points, height_m=0.9, tilt_rad=tilt)
        cases.append((f"trajectory{k}", [Target(p, n) for p, n in zip(P, N, strict=True)], None))
    return cases


def run(
    n_targets: int = 300,
    n_hard: int = 100,
    n_points: int = 60,
    settings=SETTINGS,
    tol_m: float = TOL_M,
    max_iter: int = 500,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Every setting on every set; one row per solve (``ipopt_options``) and one per
    setting and set (``ipopt_options_summary``)."""
    robot = Robot.paper() if robot is None else robot
    cases = _cases(robot, n_targets, n_hard, n_points)
    rows = []
    for label, chosen in settings:
        options = {"record_history": False, **chosen}
        solve(robot, cases[0][1][0], solver="ipopt", tol=tol_m, **options)  # the build
        for case, targets, starts in cases:
            q = robot.q_home()
            for i, target in enumerate(targets):
                q0 = q if starts is None else starts[i]
                res = solve(
                    robot, target, solver="ipopt", tol=tol_m, max_iter=max_iter, q0=q0, **options
                )
                q = res.q
                rows.append(
                    {
                        "setting": label,
                        "case": case,
                        "target_id": i,
                        "status": str(res.status),
                        "converged": res.converged,
                        "iterations": res.iterations,
                        "time_s": res.time_s,
                        "position_error_m": res.position_error_m,
                    }
                )
        if progress is not None:
            progress()
    df = pd.DataFrame(rows)
    return {"ipopt_options": df, "ipopt_options_summary": summary(df)}


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per setting and set: converged share, convergence lost against the default, times."""
    default = df[df["setting"] == df["setting"].iloc[0]].set_index(["case", "target_id"])
    out = []
    for (label, case), g in df.groupby(["setting", "case"], sort=False):
        base = default.loc[case, "converged"].to_numpy(dtype=bool)
        out.append(
            {
                "setting": label,
                "case": case,
                "n_targets": len(g),
                "success_rate": g["converged"].mean(),
                "lost_converged": int((base & ~g["converged"].to_numpy(dtype=bool)).sum()),
                "median_iterations": g["iterations"].median(),
                "median_time_s": g["time_s"].median(),
                "p95_time_s": g["time_s"].quantile(0.95),
                "total_time_s": g["time_s"].sum(),
            }
        )
    return pd.DataFrame(out)


def choice(s: pd.DataFrame) -> str:
    """The fastest setting (total time over every set) that loses no converged target."""
    kept = s.groupby("setting", sort=False)["lost_converged"].sum() == 0
    total = s.groupby("setting", sort=False)["total_time_s"].sum()
    return str(total[kept[kept].index].idxmin())


def report(tables: dict, info: dict) -> str:
    s = tables["ipopt_options_summary"]
    sizes = s.groupby("case", sort=False)["n_targets"].first()
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Each setting against the default on the same sets: "
        + ", ".join(f"`{case}` ({n})" for case, n in sizes.items())
        + f"; tolerance {TOL_M * 1e3:g} mm, the tip history off, every answer judged by the "
        "shared FK and `Robot.check`. `lost`: targets the default converges on and the "
        "setting does not. Times are the median per solve [ms]; `total` sums every set [s].",
        "",
        "| setting | "
        + " | ".join(f"{case}: conv. / lost / median ms" for case in sizes.index)
        + " | total [s] |",
        "|---|" + "---|" * (len(sizes) + 1),
    ]
    for label, rows in s.groupby("setting", sort=False):
        g = rows.set_index("case")
        cells = [
            f"{100 * g.loc[c, 'success_rate']:.1f} % / {g.loc[c, 'lost_converged']} / "
            f"{1e3 * g.loc[c, 'median_time_s']:.2f}"
            for c in sizes.index
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {g['total_time_s'].sum():.2f} |")
    best = choice(s)
    lines += [
        "",
        f"The fastest setting that keeps every status: **{best}**.",
        "",
    ]
    return "\n".join(lines)
