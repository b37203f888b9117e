"""Convergence: tip error against iteration for every solver, and iterations against epsilon.

Cases: the Table III target and a few seeded random reachable targets, from the straight
configuration. One tidy row per (case, solver, iteration) in ``convergence.csv`` and per
(case, solver, epsilon) in ``convergence_eps.csv``; the report and the figure are made from
those tables.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import paper
from hretr_bench import solvers as registry
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import plt
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import random_targets

TITLE = "Convergence of every solver"
FINEST_TOL_M = 1e-13  # the paper's 1e-10 mm


def cases(robot: Robot, n_random: int = 3, seed: int = 7) -> dict[str, Target]:
    """The Table III target and ``n_random`` seeded random reachable targets."""
    out = {"table3": Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)}
    _, positions, normals = random_targets(robot, n_random, seed)
    for i in range(n_random):
        out[f"random{i}"] = Target(positions[i], normals[i])
    return out


def steps(n_random: int = 3, solvers: tuple[str, ...] | None = None) -> int:
    return (1 + n_random) * len(registry.ours() if solvers is None else solvers)


def run(
    n_random: int = 3,
    solvers: tuple[str, ...] | None = None,
    seed: int = 7,
    eps_mm: tuple[float, ...] = paper.TABLE3_EPS_MM,
    max_iter: int = 1000,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Error histories at the finest tolerance, and iterations for each epsilon."""
    robot = Robot.paper() if robot is None else robot
    solvers = registry.ours() if solvers is None else solvers
    history_rows, eps_rows = [], []
    for name, target in cases(robot, n_random, seed).items():
        for solver in solvers:
            res = solve(robot, target, solver=solver, tol=FINEST_TOL_M, max_iter=max_iter)
            for it, err in enumerate(res.history, start=1):
                history_rows.append(
                    {"case": name, "solver": solver, "iteration": it, "position_error_m": err}
                )
            for eps in eps_mm:
                r = solve(robot, target, solver=solver, tol=eps * 1e-3, max_iter=max_iter)
                eps_rows.append(
                    {
                        "case": name,
                        "solver": solver,
                        "eps_mm": eps,
                        "converged": r.converged,
                        "status": str(r.status),
                        "iterations": r.iterations,
                        "position_error_m": r.position_error_m,
                    }
                )
            if progress is not None:
                progress()
    return {"convergence": pd.DataFrame(history_rows), "convergence_eps": pd.DataFrame(eps_rows)}


def report(tables: dict, info: dict) -> str:
    """Iterations per epsilon for every case and solver, and each history's last error."""
    by_eps, history = tables["convergence_eps"], tables["convergence"]
    eps = list(dict.fromkeys(by_eps["eps_mm"]))
    lines = [markdown_header(TITLE, info)]
    lines += [
        "From the straight configuration, every limit enforced. Iterations to reach each "
        "epsilon (a run that stops short shows its status), and the tip error after the last "
        f"iteration of the run at {FINEST_TOL_M:g} m (the figure plots the whole history). "
        "Regenerate with `hretr-bench run convergence`.",
        "",
        "| case | solver | " + " | ".join(f"{e:g} mm" for e in eps) + " | last error [m] |",
        "|---|---|" + "---|" * len(eps) + "---|",
    ]
    for (case, solver), g in by_eps.groupby(["case", "solver"], sort=False):
        cells = [
            str(r.iterations) if r.converged else f"{r.iterations} ({r.status})"
            for r in g.itertuples()
        ]
        h = history[(history["case"] == case) & (history["solver"] == solver)]
        last = f"{h['position_error_m'].iloc[-1]:.2e}" if len(h) else ""
        lines.append(f"| {case} | {solver} | " + " | ".join(cells) + f" | {last} |")
    lines.append("")
    return "\n".join(lines)


def figures(tables: dict, out_dir: Path) -> list[Path]:
    return [plot(tables["convergence"], tables["convergence_eps"], out_dir / "convergence.png")]


def _line_style(solver: str) -> str:
    # fabrik-plus is FABRIK wherever FABRIK converges: dashed, so that both lines show
    return "--" if solver == "fabrik-plus" else "-"


def plot(history: pd.DataFrame, by_eps: pd.DataFrame, path: Path) -> Path:
    names = list(dict.fromkeys(history["case"]))
    solvers = list(dict.fromkeys(history["solver"]))
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(3.6 * (len(names) + 1), 3.6))
    floor = 1e-17
    for ax, name in zip(axes[:-1], names, strict=True):
        for k, solver in enumerate(solvers):
            h = history[(history["case"] == name) & (history["solver"] == solver)]
            ax.semilogy(
                h["iteration"],
                np.maximum(h["position_error_m"], floor),
                color=f"C{k}",
                label=solver,
                lw=1.3,
                ls=_line_style(solver),
            )
        ax.axhline(FINEST_TOL_M, color="0.5", ls=":", lw=0.8)
        ax.set_title(name)
        ax.set_xlabel("iteration")
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel("tip position error [m]")
    axes[0].legend(fontsize=8)
    ax = axes[-1]
    t3 = by_eps[by_eps["case"] == "table3"]
    for k, solver in enumerate(solvers):
        s = t3[t3["solver"] == solver]
        ax.semilogx(
            s["eps_mm"], s["iterations"], "o", ls=_line_style(solver), color=f"C{k}", label=solver
        )
    ax.semilogx(paper.TABLE3_EPS_MM, paper.TABLE3_ITERATIONS, "k^--", label="paper (Table III)")
    ax.invert_xaxis()
    ax.set_xlabel("epsilon [mm]")
    ax.set_ylabel("iterations")
    ax.set_title("table3: iterations vs epsilon")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
