"""Cross-method benchmark: every solver on seeded random reachable targets, two starts.

One tidy row per (target, solver, start) in ``compare.csv``; the summary
(``compare_summary.csv``), the report and the plots are made from that table only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import solvers as registry
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import plt
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.problem import default_normal_tol
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import (
    near_full_reach_targets,
    nearby_starts,
    normal_only_targets,
    random_targets,
)

TITLE = "Cross-method benchmark on random reachable targets"
# Every solver is reported as a local method (``restarts`` 0) and under the framework's
# restart policy with RESTARTS seeded admissible starts; one solve gives both, the first
# attempt being the local method's answer (hretr_bench.restarts).
RESTARTS = 8
# The target sets beside the random one (each from the straight start): the stretched chain
# on which FABRIK crawls, and a normal to turn with the tip already in place.
HARD_SETS = {"near-full-reach": near_full_reach_targets, "normal-only": normal_only_targets}
TOL_M = 1e-6


LEG_FRAMES = ("chain", "paper")


def steps(
    n_targets: int = 1000,
    n_hard: int = 200,
    solvers: tuple[str, ...] | None = None,
    leg_frames: tuple[str, ...] = LEG_FRAMES,
) -> int:
    solvers = registry.ours() if solvers is None else solvers
    return len(leg_frames) * len(solvers) * (n_targets + len(HARD_SETS) * n_hard)


def run(
    n_targets: int = 1000,
    n_hard: int = 200,
    seed: int = 2022,
    solvers: tuple[str, ...] | None = None,
    tol_m: float = TOL_M,
    max_iter: int = 500,
    leg_frames: tuple[str, ...] = LEG_FRAMES,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Solve seeded target sets with every solver; one row per (model, case, target, solver,
    start).

    Cases: ``random`` (``n_targets`` FK of admissible random configurations) from two
    starts, ``straight`` (the home configuration) and ``near`` (the true configuration plus
    uniform noise of +-0.1 rad, seeded); and each of :data:`HARD_SETS` (``n_hard`` targets)
    from the straight start. Under each leg-frame model in ``leg_frames`` (the robot's legs
    and limits; each model draws its own targets, admissible under it, from the same seeds).
    ``progress`` is called after each target of each solver.
    """
    base = Robot.paper() if robot is None else robot
    solvers = registry.ours() if solvers is None else solvers
    rows = []
    for model in leg_frames:
        robot = base.with_leg_frames(model)
        for case, P, N, starts in _cases(robot, n_targets, n_hard, seed):
            _solve_set(robot, case, P, N, starts, solvers, tol_m, max_iter, rows, progress, model)
    df = pd.DataFrame(rows)
    return {"compare": df, "compare_summary": summary(df)}


def _cases(robot: Robot, n_targets: int, n_hard: int, seed: int) -> list:
    q_true, positions, normals = random_targets(robot, n_targets, seed)
    cases = [
        (
            "random",
            positions,
            normals,
            {"straight": np.zeros_like(q_true), "near": nearby_starts(robot, q_true, seed + 1)},
        )
    ]
    for k, (case, make) in enumerate(HARD_SETS.items()):
        q_hard, p_hard, n_hard_ = make(robot, n_hard, seed + 10 + k)
        cases.append((case, p_hard, n_hard_, {"straight": np.zeros_like(q_hard)}))
    return cases


def _solve_set(
    robot, case, positions, normals, starts, solvers, tol_m, max_iter, rows, progress, model
):
    # One solver at a time over the whole set, as a user would run it: interleaving the
    # solvers target by target would time each with the caches the previous one left.
    targets = [Target(p, n) for p, n in zip(positions, normals, strict=True)]
    for solver in solvers:
        for i, target in enumerate(targets):
            for start, q0 in starts.items():
                res = solve(
                    robot,
                    target,
                    solver=solver,
                    tol=tol_m,
                    max_iter=max_iter,
                    q0=q0[i],
                    restarts=RESTARTS,
                    **registry.declaration(solver).timing_options,
                )
                key = {
                    "leg_frames": model,
                    "case": case,
                    "target_id": i,
                    "solver": solver,
                    "start": start,
                }
                first = res.info["restarts"][0]
                stages = res.info.get("stages")
                rows.append(
                    key
                    | {
                        "restarts": 0,
                        "converged": first["status"] == "converged",
                        "status": first["status"],
                        "iterations": first["iterations"],
                        "time_s": first["time_s"],
                        "build_time_s": float(res.info.get("build_time_s", 0.0)),
                        "position_error_m": first["position_error_m"],
                        "normal_error_rad": first["normal_error_rad"],
                        "worst_margin": first["worst_margin"],
                        "constraints_ok": first["constraints_ok"],
                        "stages": first["stages"],
                    }
                )
                rows.append(
                    key
                    | {
                        "restarts": RESTARTS,
                        "converged": res.converged,
                        "status": str(res.status),
                        "iterations": res.iterations,
                        "time_s": res.time_s,
                        "build_time_s": float(res.info.get("build_time_s", 0.0)),
                        "position_error_m": res.position_error_m,
                        "normal_error_rad": res.normal_error_rad,
                        "worst_margin": res.worst_margin,
                        "constraints_ok": res.constraints_ok,
                        "stages": ">".join(s["stage"] for s in stages) if stages else "",
                    }
                )
            if progress is not None:
                progress()


def _unaided(g: pd.DataFrame) -> float:
    """The share converged without a hand-over to another solver (``sqp``'s ``dls-qp``
    fallback, recorded in its stages)."""
    handed = g["stages"].fillna("").str.contains(">dls-qp", regex=False)
    return float((g["converged"] & ~handed).mean())


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per (case, solver, start): success rate, time and iteration percentiles, errors."""
    g = df.groupby(["leg_frames", "case", "solver", "start", "restarts"], sort=False)

    def q(col, p):
        return g[col].quantile(p)

    out = pd.DataFrame(
        {
            "n_targets": g.size(),
            "success_rate": g["converged"].mean(),
            # converged without handing the target to another solver (sqp's fallback)
            "unaided_rate": g.apply(_unaided).astype(float),
            "median_time_s": q("time_s", 0.5),
            "p95_time_s": q("time_s", 0.95),
            "median_iterations": q("iterations", 0.5),
            "p95_iterations": q("iterations", 0.95),
            "median_position_error_m": q("position_error_m", 0.5),
            "p95_position_error_m": q("position_error_m", 0.95),
            "max_position_error_m": g["position_error_m"].max(),
            "n_violating": g["constraints_ok"].apply(lambda s: int((~s).sum())),
        }
    )
    return out.reset_index()


def report(tables: dict, info: dict, tol_m: float = TOL_M) -> str:
    df, s = tables["compare"], tables["compare_summary"]
    sizes = df.groupby("case", sort=False)["target_id"].nunique()
    normal_tol = default_normal_tol(Robot.paper(), tol_m)
    lines = [markdown_header(TITLE, info)]
    lines += [
        f"`random`: {sizes.get('random', 0)} seeded targets, each the FK of random joint "
        "angles (uniform in +-0.8 theta_max) that pass every constraint, with their end "
        "normal; every solver from the straight configuration and from a start near the true "
        "angles (+-0.1 rad). "
        f"`near-full-reach`: {sizes.get('near-full-reach', 0)} targets whose middle modules "
        "bend at most 0.3 deg, so that the tip lies at about the full reach from P1. "
        f"`normal-only`: {sizes.get('normal-only', 0)} targets at the straight tip with the "
        "normal turned by the last module: only the normal is off from the straight start. "
        "Those two from the straight start. Success: the "
        f"shared model confirms the tip within {tol_m * 1e3:g} mm, the normal within "
        f"{normal_tol:g} rad and every limit. Times are each result's `time_s`: the "
        "wall time of the solver call inside `solve`, without the framework's validation and "
        "judging (IPOPT's one-off build excluded, reported below). Regenerate with "
        "`hretr-bench run compare`. Every set under each leg-frame model (`leg_frames`: "
        "`chain`, the physical U-joint chain; `paper`, the frames of the paper's Table III), "
        "each drawing its own admissible targets from the same seeds.",
        "",
        f"`restarts`: 0 is the solver alone; {RESTARTS} is the solver under the framework's "
        f"restart policy (`solve(..., restarts={RESTARTS})`: where the answer from the start "
        "is not judged converged, up to that many seeded admissible starts, drawn module by "
        "module and the same for every solver, until one is), its time and iterations those "
        "of every attempt. `unaided` is the share converged without handing the target to "
        "another solver: `sqp` hands a target it does not reach to `dls-qp` and polishes the "
        "answer (its stages), and `unaided` is its own rate.",
        "",
        "| leg frames | case | solver | start | restarts | success | unaided "
        "| median time [ms] | p95 time [ms] "
        "| median iterations | p95 iterations | median tip error [m] | p95 tip error [m] "
        "| max tip error [m] | results breaking a limit |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in s.iterrows():
        lines.append(
            f"| {r.leg_frames} | {r.case} | {r.solver} | {r.start} | {r.restarts} "
            f"| {100 * r.success_rate:.1f} % | {100 * r.unaided_rate:.1f} % "
            f"| {1e3 * r.median_time_s:.2f} | {1e3 * r.p95_time_s:.2f} "
            f"| {r.median_iterations:g} | {r.p95_iterations:g} "
            f"| {r.median_position_error_m:.2e} | {r.p95_position_error_m:.2e} "
            f"| {r.max_position_error_m:.2e} | {r.n_violating} |"
        )
    builds = df.loc[df["build_time_s"] > 0].groupby("solver")["build_time_s"].max()
    if len(builds):
        lines += [
            "",
            "One-off build times: "
            + ", ".join(f"{k} {1e3 * v:.1f} ms" for k, v in builds.items())
            + ".",
        ]
    keys = ["leg_frames", "case", "solver", "start", "restarts"]
    statuses = df.groupby(keys, sort=False)["status"].value_counts()
    lines += [
        "",
        "Statuses: "
        + "; ".join(f"{m}/{a}/{b}/{c}/r{r} {d}: {k}" for (m, a, b, c, r, d), k in statuses.items())
        + ".",
        "",
    ]
    return "\n".join(lines)


def figures(tables: dict, out_dir: Path) -> list[Path]:
    """Box plots of time and tip error on the random set, a success-rate bar chart of every
    set (the solvers alone), and the time-success front (with and without restarts), as
    PNG."""
    every = tables["compare"]
    paths = [pareto(tables["compare_summary"], out_dir)]
    every = every[every["restarts"] == 0] if "restarts" in every else every
    df = every[every["leg_frames"] == "chain"] if "leg_frames" in every else every
    groups = list(df[df["case"] == "random"].groupby(["solver", "start"], sort=False))
    labels = [f"{a}\n{b}" for (a, b), _ in groups]
    fig, axes = plt.subplots(1, 2, figsize=(13.5, 4.4))
    axes[0].boxplot([1e3 * g["time_s"].to_numpy() for _, g in groups], showfliers=True)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("time per solve [ms]")
    axes[0].set_title("Time per solve (random targets, chain leg frames)")
    floor = 1e-17
    axes[1].boxplot([np.maximum(g["position_error_m"].to_numpy(), floor) for _, g in groups])
    axes[1].set_yscale("log")
    axes[1].set_ylabel("tip position error [m]")
    axes[1].set_title(f"Tip error (floored at {floor:g} m)")
    for ax in axes:
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    paths.append(out_dir / "compare_boxplots.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    df = every
    cases = list(df.groupby(["leg_frames", "case", "start"], sort=False).groups)
    if not cases:
        return paths
    solvers = list(dict.fromkeys(df["solver"]))
    width = 0.8 / len(solvers)
    fig, ax = plt.subplots(figsize=(4 + 1.6 * len(cases), 4))
    for k, solver in enumerate(solvers):
        rates = [
            100
            * df[
                (df["leg_frames"] == m)
                & (df["case"] == c)
                & (df["start"] == s)
                & (df["solver"] == solver)
            ]["converged"].mean()
            for m, c, s in cases
        ]
        x = np.arange(len(cases)) + (k - (len(solvers) - 1) / 2) * width
        bars = ax.bar(x, rates, width, color=f"C{k}", label=solver)
        for b, r in zip(bars, rates, strict=True):
            ax.text(b.get_x() + b.get_width() / 2, r + 1, f"{r:.0f}", ha="center", fontsize=7)
    ax.set_xticks(
        range(len(cases)), [f"{c}\n({s} start)\n{m} frames" for m, c, s in cases], fontsize=8
    )
    ax.set_ylim(0, 125)
    ax.set_ylabel("success rate [%]")
    ax.set_title("Targets solved (tip, normal and every limit confirmed)")
    ax.legend(fontsize=8, ncol=len(solvers), loc="upper center")
    fig.tight_layout()
    paths.append(out_dir / "compare_success.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


PAPER_METHOD = "fabrik"  # the paper's iteration, marked on the front


def pareto(summary: pd.DataFrame, out_dir: Path) -> Path:
    """The time-success front: one panel per target set and leg-frame model, each solver a
    point at its median time (log scale, the whisker to its p95) and its share converged
    with every limit holding; filled without restarts, open with them, the paper's method
    starred. The installed peers' own run (``peers_summary.csv`` beside it, from ``hretr-bench
    run peers``: their 1000 targets from the straight start, chain frames), where there is
    one, on the random panels from the straight start."""
    panels = list(summary.groupby(["leg_frames", "case", "start"], sort=False).groups)
    cols = min(4, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.6 * rows), squeeze=False)
    solvers = list(dict.fromkeys(summary["solver"]))
    colour = {name: f"C{k}" for k, name in enumerate(solvers)}
    peers = _peer_points(out_dir)
    for ax, (model, case, start) in zip(axes.ravel(), panels, strict=False):
        part = summary[
            (summary["leg_frames"] == model)
            & (summary["case"] == case)
            & (summary["start"] == start)
        ]
        for r in part.itertuples():
            x, x95, y = 1e3 * r.median_time_s, 1e3 * r.p95_time_s, 100 * r.success_rate
            helped = r.restarts > 0
            marker = "*" if r.solver == PAPER_METHOD else "o"
            size = 140 if marker == "*" else 45
            ax.plot([x, x95], [y, y], color=colour[r.solver], lw=1, alpha=0.6)
            ax.scatter(
                [x], [y], s=size, marker=marker, zorder=3,
                facecolors="none" if helped else colour[r.solver],
                edgecolors=colour[r.solver], linewidths=1.4,
            )  # fmt: skip
        if case == "random" and start == "straight" and model == "chain":
            for name, (x, x95, y) in peers.items():
                ax.plot([x, x95], [y, y], color="0.4", lw=1, alpha=0.6)
                ax.scatter([x], [y], s=45, marker="s", color="0.4", zorder=3)
                ax.annotate(name, (x, y), fontsize=6, xytext=(3, -8), textcoords="offset points")
        ax.set_xscale("log")
        ys = [100 * v for v in part["success_rate"]]
        if case == "random" and start == "straight" and model == "chain":
            ys += [y for _, _, y in peers.values()]
        low = min(ys, default=0.0)
        ax.set_ylim(max(-2.0, low - max(1.0, 0.08 * (100.5 - low))), 100.5)  # the spread seen
        ax.grid(True, which="both", alpha=0.3)
        ax.set_title(f"{case}, {start} start, {model} frames", fontsize=9)
        ax.set_xlabel("median time per solve [ms] (whisker: p95)", fontsize=8)
        ax.set_ylabel("converged, every limit [%]", fontsize=8)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    handles = [
        plt.Line2D([], [], ls="", marker="*" if n == PAPER_METHOD else "o", color=colour[n],
                   markersize=9 if n == PAPER_METHOD else 6, label=n)
        for n in solvers
    ]  # fmt: skip
    handles += [
        plt.Line2D([], [], ls="", marker="o", color="k", label="alone (restarts 0)"),
        plt.Line2D([], [], ls="", marker="o", markerfacecolor="none", color="k",
                   label=f"with {RESTARTS} restarts"),
    ]  # fmt: skip
    if peers:
        handles.append(plt.Line2D([], [], ls="", marker="s", color="0.4", label="peers (own set)"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 10), fontsize=8)
    fig.suptitle("Time against success: every solver alone and under the restart policy")
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    path = out_dir / "compare_pareto.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _peer_points(out_dir: Path) -> dict:
    """The peers' (median ms, p95 ms, success %) on their random set, from the peers run's
    summary in ``out_dir`` (none where it has not run)."""
    path = Path(out_dir) / "peers_summary.csv"
    if not path.exists():
        return {}
    s = pd.read_csv(path)
    s = s[(s["case"] == "random") & s["solver"].isin(registry.PEERS)]
    if "restarts" in s:
        s = s[s["restarts"] == 0]
    if "mode" in s:  # through the adapter, as every solver of the front
        s = s[s["mode"] == "adapter"]
    return {
        r.solver: (1e3 * r.median_time_s, 1e3 * r.p95_time_s, 100 * r.success_rate)
        for r in s.itertuples()
    }
