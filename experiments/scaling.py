"""How cost grows with the trunk: every solver on uniform robots of 6 to 96 modules.

The modules are the paper's middle modules (d = 0.2 m, sleeve and rod 0.142 m, equal
platform radii 0.125 m). Targets are FK of admissible random configurations drawn module by
module, with their end normal. One row per (modules, solver) in ``scaling.csv``; the
log-log figure and the fitted exponents (time ~ n^k) are made from it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import solvers as registry
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import plt
from hretr_bench.experiments.reporting import logged_axes, markdown_header, saved
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import random_configurations_by_module

TITLE = "Scaling with the number of modules"
FLOAT_FORMAT = "%.6g"
MODULES = (6, 12, 24, 48, 96)


def steps(modules=MODULES, solvers=None, n_targets: int = 12) -> int:
    return len(modules) * len(registry.ours() if solvers is None else solvers)


def run(
    modules=MODULES,
    solvers=None,
    n_targets: int = 12,
    seed: int = 48,
    tol_m: float = 1e-4,
    max_iter: int = 1000,
    progress=None,
) -> dict:
    """Every solver on uniform trunks of each length in ``modules``; one row per
    (modules, solver)."""
    solvers = registry.ours() if solvers is None else solvers
    rows = []
    for n in modules:
        robot = Robot.uniform(n)
        Q = random_configurations_by_module(robot, n_targets, seed + n)
        targets = []
        for q in Q:
            points, normal = robot.forward(q)
            targets.append(Target(points[-1], normal))
        for solver in solvers:
            options = registry.declaration(solver).timing_options
            start = time.perf_counter()
            first = solve(
                robot, targets[0], solver=solver, tol=tol_m, max_iter=max_iter, **options
            )  # warm-up; IPOPT builds its NLP here
            warm_up = time.perf_counter() - start
            times, its, per_it, ok = [], [], [], 0
            for t in targets:
                res = solve(robot, t, solver=solver, tol=tol_m, max_iter=max_iter, **options)
                times.append(res.time_s)
                its.append(res.iterations)
                if res.iterations > 0:
                    per_it.append(res.time_s / res.iterations)
                ok += res.converged
            rows.append(
                {
                    "n_modules": n,
                    "solver": solver,
                    "n_targets": n_targets,
                    "median_time_s": float(np.median(times)),
                    "p95_time_s": float(np.percentile(times, 95)),
                    "median_iterations": float(np.median(its)),
                    "median_time_per_iteration_s": float(np.median(per_it)) if per_it else np.nan,
                    "success_rate": ok / n_targets,
                    "build_time_s": float(first.info.get("build_time_s", 0.0)),
                    "warm_up_s": warm_up,
                }
            )
            if progress is not None:
                progress()
    return {"scaling": pd.DataFrame(rows)}


def exponents(df: pd.DataFrame, column: str = "median_time_s") -> dict:
    """Least-squares slope of log(column) against log(modules), per solver."""
    out = {}
    for solver, g in df.groupby("solver", sort=False):
        x, y = np.log(g["n_modules"].to_numpy(float)), np.log(g[column].to_numpy())
        out[solver] = float(np.polyfit(x, y, 1)[0]) if len(g) > 1 else float("nan")
    return out


def figures(tables: dict, out_dir: Path) -> list[Path]:
    df = tables["scaling"]
    path = out_dir / "scaling.png"
    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    timed = (  # (axis, column, scale to the axis unit): each with its fitted exponent
        (axes[0], "median_time_s", 1e3),
        (axes[1], "median_time_per_iteration_s", 1e6),
    )
    k = {column: exponents(df, column) for _, column, _ in timed}
    for i, (solver, g) in enumerate(df.groupby("solver", sort=False)):
        for ax, column, scale in timed:
            label = f"{solver} (~n^{k[column][solver]:.2f})"
            ax.loglog(g["n_modules"], scale * g[column], "o-", color=f"C{i}", label=label)
        axes[2].loglog(g["n_modules"], g["median_iterations"], "o-", color=f"C{i}", label=solver)
        axes[3].semilogx(g["n_modules"], 100 * g["success_rate"], "o-", color=f"C{i}", label=solver)
    axes[0].set_ylabel("median time per solve [ms]")
    axes[1].set_ylabel("median time per iteration [us]")
    axes[2].set_ylabel("median iterations")
    axes[3].set_ylabel("success rate [%]")
    axes[3].set_ylim(0, 105)
    logged_axes(axes, "modules")
    return [saved(fig, path)]


def report(tables: dict, info: dict) -> str:
    df = tables["scaling"]
    k = exponents(df)
    k_it = exponents(df, "median_time_per_iteration_s")
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Uniform trunks of the paper's middle modules; "
        f"{int(df['n_targets'].iloc[0])} seeded admissible targets per size, epsilon 0.1 mm, "
        "straight start. Times are each result's `time_s`, the solver call without the "
        "framework's judging; IPOPT's build is excluded and listed. Fitted exponents, median "
        "time per solve ~ n^k: "
        + ", ".join(f"{s} k = {v:.2f}" for s, v in k.items())
        + "; median time per iteration ~ n^k: "
        + ", ".join(f"{s} k = {v:.2f}" for s, v in k_it.items())
        + ". Regenerate with `hretr-bench run scaling`.",
        "",
        "| modules | solver | median time | p95 time | median time per iteration "
        "| median iterations | success | build |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in df.itertuples():
        lines.append(
            f"| {r.n_modules} | {r.solver} | {1e3 * r.median_time_s:.3f} ms "
            f"| {1e3 * r.p95_time_s:.3f} ms | {1e6 * r.median_time_per_iteration_s:.2f} us "
            f"| {r.median_iterations:g} | {100 * r.success_rate:.0f} % "
            f"| {r.build_time_s:.3f} s |"
        )
    lines.append("")
    return "\n".join(lines)
