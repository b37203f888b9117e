"""Convergence: tip error against iteration for every solver, and iterations against epsilon.

Cases: the Table III target and a few seeded random reachable targets, from the straight
configuration. One tidy row per (case, solver, iteration) in ``convergence.csv`` and per
(case, solver, epsilon) in ``convergence_eps.csv``; the figure is made from those tables.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from hretr_bench.experiments.plotting import plt

from hretr_bench import paper
from hretr_bench.api import solve
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import random_targets

FINEST_TOL_M = 1e-13  # the paper's 1e-10 mm


def cases(robot: Robot, n_random: int = 3, seed: int = 7) -> dict[str, Target]:
    """The Table III target and ``n_random`` seeded random reachable targets."""
    out = {"table3": Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)}
    _, positions, normals = random_targets(robot, n_random, seed)
    for i in range(n_random):
        out[f"random{i}"] = Target(positions[i], normals[i])
    return out


def run(
    robot: Robot | None = None,
    solvers: tuple[str, ...] = ("fabrik", "ipopt", "dls"),
    n_random: int = 3,
    seed: int = 7,
    eps_mm: tuple[float, ...] = paper.TABLE3_EPS_MM,
    max_iter: int = 1000,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Error histories at the finest tolerance, and iterations for each epsilon."""
    robot = Robot.paper() if robot is None else robot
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
                        "status": str(r.status),
                        "iterations": r.iterations,
                        "position_error_m": r.position_error_m,
                    }
                )
    return pd.DataFrame(history_rows), pd.DataFrame(eps_rows)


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
        ax.semilogx(s["eps_mm"], s["iterations"], "o-", color=f"C{k}", label=solver)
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


def write(
    history: pd.DataFrame, by_eps: pd.DataFrame, out_dir: Path | str = "results", plots: bool = True
) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "convergence.csv", out_dir / "convergence_eps.csv"]
    history.to_csv(paths[0], index=False, float_format="%.12g")
    by_eps.to_csv(paths[1], index=False, float_format="%.12g")
    if plots:
        paths.append(plot(history, by_eps, out_dir / "convergence.png"))
    return paths
