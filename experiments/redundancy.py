"""Redundancy: how many feasible answers each solver finds, and where its default lands.

For the paper's Table III target and seeded random reachable targets, under both leg-frame
models, each solver:

- solves once from the straight start (its default answer, ``run = "default"``);
- solves from ``STARTS`` seeded admissible starts (:func:`hretr_bench.redundancy.solutions`,
  ``run = "solutions"``): how many distinct feasible answers (pairwise >= 0.05 rad apart)
  it finds, and their spread of worst normalised margin, total bend and motion;
- where its default answer ranks among them: ``margin_percentile``, the share of the
  distinct answers whose worst normalised margin is at most the default's.

IPOPT and the SQP also run their other objectives from the straight start (``run =
"objective=margin"`` and ``"objective=bend"``): what they buy over the least-motion
answer, and at what time.
FABRIK and fabrik-plus run with their margin polish (``polish="margin"``): once from the
straight start (``run = "polish=margin"``, beside the default it polishes) and from the
starts (``run = "solutions, polish=margin"``). Every answer is judged by the shared FK and
``Robot.check``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import paper
from hretr_bench import solvers as registry
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import draw_centre_line, plt, set_equal_3d
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.redundancy import solutions, total_bend, worst_normalised_margin
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import random_targets

TITLE = "Redundancy: distinct feasible answers, and where each solver's default lands"
OBJECTIVES = ("margin", "bend")  # beside the least motion, for the solvers taking ``objective``
POLISH_GOAL_SHARE = 0.95  # of the targets: margin >= the default's, converged
STARTS = 32
TOL_M = 1e-6
SEED = 23
LEG_FRAMES = ("chain", "paper")


def steps(leg_frames=LEG_FRAMES, solver_names=None, **_) -> int:
    return len(leg_frames) * len(registry.ours() if solver_names is None else solver_names)


def _answer(robot, res) -> dict:
    q = res.q[None, :]
    return {
        "converged": res.converged,
        "normalised_margin": float(worst_normalised_margin(robot, q)[0]),
        "bend_rad": float(total_bend(q)[0]),
        "motion_rad": float(np.linalg.norm(res.q - robot.q_home())),
        "time_s": res.time_s,
    }


def _found(robot, run_: str, found) -> dict:
    """A row for the distinct answers of one :func:`solutions` call: how many, and the
    spread of their worst normalised margin, total bend and motion."""
    margins = np.asarray(found.margins)
    bends = total_bend(np.array([r.q for r in found])) if len(found) else np.zeros(0)
    motions = np.array([np.linalg.norm(r.q - robot.q_home()) for r in found])
    return {
        "run": run_,
        "converged": len(found) > 0,
        "n_distinct": len(found),
        "normalised_margin": float(margins.max()) if len(found) else np.nan,
        "min_normalised_margin": float(margins.min()) if len(found) else np.nan,
        "bend_rad": float(bends.min()) if len(found) else np.nan,
        "motion_rad": float(motions.min()) if len(found) else np.nan,
        "time_s": found.time_s,
    }


def run(
    n_targets: int = 200,
    starts: int = STARTS,
    solver_names=None,
    leg_frames=LEG_FRAMES,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Every solver's default answer and distinct answers on every target; IPOPT's
    and the SQP's objectives, the FABRIKs' polish. One row per (model, target, solver,
    run) (``redundancy``) and a summary
    (``redundancy_summary``)."""
    base = Robot.paper() if robot is None else robot
    solver_names = registry.ours() if solver_names is None else solver_names
    rows = []
    for model in leg_frames:
        robot = base.with_leg_frames(model)
        _, positions, normals = random_targets(robot, n_targets, SEED)
        cases = [("table3", 0, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL))]
        cases += [
            ("random", i, Target(p, n))
            for i, (p, n) in enumerate(zip(positions, normals, strict=True))
        ]
        for name in solver_names:
            for case, i, target in cases:
                key = {"leg_frames": model, "case": case, "target_id": i, "solver": name}
                default = _answer(robot, solve(robot, target, solver=name, tol=TOL_M))
                found = solutions(
                    robot, target, starts, solver=name, starts=starts, tol=TOL_M, seed=SEED
                )
                share = np.nan
                if len(found) and default["converged"]:
                    margins = np.asarray(found.margins)
                    share = float(np.mean(margins <= default["normalised_margin"] + 1e-12))
                rows.append(key | {"run": "default", **default, "margin_percentile": share})
                rows.append(key | _found(robot, "solutions", found))
                if "polish" in registry.declaration(name).takes:
                    res = solve(robot, target, solver=name, tol=TOL_M, polish="margin")
                    rows.append(
                        key
                        | {"run": "polish=margin", **_answer(robot, res)}
                        | {"polish_iterations": res.info.get("polish_iterations", 0)}
                    )
                    found = solutions(
                        robot, target, starts, solver=name, starts=starts, tol=TOL_M,
                        seed=SEED, polish="margin",
                    )  # fmt: skip
                    rows.append(key | _found(robot, "solutions, polish=margin", found))
                if "objective" in registry.declaration(name).takes:
                    for objective in OBJECTIVES:
                        res = solve(robot, target, solver=name, tol=TOL_M, objective=objective)
                        rows.append(key | {"run": f"objective={objective}", **_answer(robot, res)})
            if progress is not None:
                progress()
    df = pd.DataFrame(rows)
    return {"redundancy": df, "redundancy_summary": summary(df)}


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per model, case, solver and run: the targets, the converged share, the median
    worst normalised margin, distinct answers (the ``solutions`` runs), the default's
    median percentile, and the median time."""
    out = []
    for (model, case, solver, run_), g in df.groupby(
        ["leg_frames", "case", "solver", "run"], sort=False
    ):
        row = {
            "leg_frames": model,
            "case": case,
            "solver": solver,
            "run": run_,
            "n_targets": len(g),
            "success_rate": g["converged"].mean(),
            "median_normalised_margin": g["normalised_margin"].median(),
            "median_time_s": g["time_s"].median(),
        }
        if run_.startswith("solutions"):
            row["median_n_distinct"] = g["n_distinct"].median()
            row["n_distinct_8"] = int((g["n_distinct"] >= 8).sum())
        if run_ == "default":
            row["median_margin_percentile"] = g["margin_percentile"].median()
        out.append(row)
    return pd.DataFrame(out)


def _m(x: float) -> str:
    """A normalised margin to 3 decimals, a round-off below zero shown as 0."""
    return f"{0.0 if abs(x) < 5e-4 else x:.3f}"


def report(tables: dict, info: dict) -> str:
    df, s = tables["redundancy"], tables["redundancy_summary"]
    n = int(df[df["case"] == "random"]["target_id"].nunique())
    lines = [markdown_header(TITLE, info)]
    lines += [
        f"The paper's Table III target and {n} seeded random reachable targets (seed {SEED}), "
        f"under each leg-frame model, tolerance {TOL_M * 1e3:g} mm. `solutions`: "
        f"`hretr_bench.solutions` from {STARTS} seeded admissible starts (the straight "
        "configuration first), distinct answers pairwise >= 0.05 rad apart. `default`: one "
        "solve from the straight start; its percentile is the share of the distinct answers "
        "whose worst normalised margin (each limit's margin over the half-width of its "
        "range: 1 in the middle, 0 on the limit) is at most its own. Every answer is judged "
        "by the shared FK and `Robot.check`.",
        "",
    ]
    for model in s["leg_frames"].unique():
        part = df[df["leg_frames"] == model]
        lines += [
            f"## {model} leg frames",
            "",
            "| solver | distinct answers, median (>= 8 on) | best margin found, median "
            "| default: converged / margin, median / percentile | solutions time, median "
            "| Table III: distinct / best margin / default's margin |",
            "|---|---|---|---|---|---|",
        ]
        for solver in part["solver"].unique():
            r = part[(part["solver"] == solver) & (part["case"] == "random")]
            sol, dft = r[r["run"] == "solutions"], r[r["run"] == "default"]
            t3 = part[(part["solver"] == solver) & (part["case"] == "table3")]
            t3s = t3[t3["run"] == "solutions"].iloc[0]
            t3d = t3[t3["run"] == "default"].iloc[0]
            lines.append(
                f"| {solver} | {sol['n_distinct'].median():.0f} "
                f"({int((sol['n_distinct'] >= 8).sum())} of {len(sol)}) "
                f"| {_m(sol['normalised_margin'].median())} "
                f"| {100 * dft['converged'].mean():.1f} % / "
                f"{_m(dft['normalised_margin'].median())} / "
                f"{dft['margin_percentile'].median():.2f} "
                f"| {1e3 * sol['time_s'].median():.2f} ms "
                f"| {int(t3s['n_distinct'])} / {_m(t3s['normalised_margin'])} / "
                f"{_m(t3d['normalised_margin'])} |"
            )
        obj = part[
            part["run"].str.startswith("objective=")
            | ((part["run"] == "default") & part["solver"].isin(registry.select(takes="objective")))
        ]
        if len(obj):
            lines += [
                "",
                "The optimisers' objectives from the straight start (random targets; "
                "`vs motion`: the share of the targets on which the objective converged with "
                "a worst margin at least the least-motion answer's (`margin`, goal >= 95 %) "
                "or a total bend at most its (`bend`)):",
                "",
                "| solver | objective | converged | worst normalised margin, median | "
                "vs motion | total bend [rad], median | time, median "
                "| Table III margin |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for (solver, run_), g in obj[obj["case"] == "random"].groupby(
                ["solver", "run"], sort=False
            ):
                label = "motion (default)" if run_ == "default" else run_.split("=")[1]
                base = part[
                    (part["solver"] == solver) & (part["case"] == "random")
                    & (part["run"] == "default")
                ].set_index("target_id")  # fmt: skip
                mine = g.set_index("target_id")
                ref = base.loc[mine.index]
                if run_ == "objective=bend":
                    better = mine["bend_rad"] <= ref["bend_rad"] + 1e-9
                else:
                    better = mine["normalised_margin"] >= ref["normalised_margin"] - 1e-9
                kept = mine["converged"] & better
                t3 = part[
                    (part["solver"] == solver) & (part["case"] == "table3") & (part["run"] == run_)
                ]
                lines.append(
                    f"| {solver} | {label} | {100 * g['converged'].mean():.1f} % "
                    f"| {_m(g['normalised_margin'].median())} "
                    f"| {'' if run_ == 'default' else f'{100 * kept.mean():.1f} %'} "
                    f"| {g['bend_rad'].median():.3f} "
                    f"| {1e3 * g['time_s'].median():.1f} ms "
                    f"| {_m(t3['normalised_margin'].iloc[0]) if len(t3) else ''} |"
                )
        lines += _polish_lines(part)
        lines.append("")
    return "\n".join(lines)


def _polish_lines(part: pd.DataFrame) -> list[str]:
    """What the margin polish buys over each solver's default answer, and at what time."""
    if not (part["run"] == "polish=margin").any():
        return []
    lines = [
        "",
        'The margin polish (`polish="margin"`) from the straight start (random targets; '
        f"goal: a worst margin >= the default's, converged, on >= {POLISH_GOAL_SHARE:.0%} "
        "of the targets; its time goal, at most 3 times FABRIK's median `solve()`, is "
        "judged in `perf.md`, where whole calls are timed; here the solver's own time):",
        "",
        "| solver | converged | margin >= default's, converged | worst normalised margin, "
        "median: default / polished | solver time, median: default / polished (ratio) | "
        "polish tries, median | Table III: default / polished / best of the polished "
        "solutions |",
        "|---|---|---|---|---|---|---|",
    ]
    for solver in part["solver"].unique():
        r = part[(part["solver"] == solver) & (part["case"] == "random")]
        pol = r[r["run"] == "polish=margin"].set_index("target_id")
        if not len(pol):
            continue
        dft = r[r["run"] == "default"].set_index("target_id").loc[pol.index]
        kept = pol["converged"] & (pol["normalised_margin"] >= dft["normalised_margin"] - 1e-12)
        share = float(kept.mean())
        t_d, t_p = dft["time_s"].median(), pol["time_s"].median()
        t3 = part[(part["solver"] == solver) & (part["case"] == "table3")].set_index("run")
        lines.append(
            f"| {solver} | {100 * pol['converged'].mean():.1f} % "
            f"| {100 * share:.1f} % ({'met' if share >= POLISH_GOAL_SHARE else 'not met'}) "
            f"| {_m(dft['normalised_margin'].median())} / {_m(pol['normalised_margin'].median())} "
            f"| {1e6 * t_d:.0f} / {1e6 * t_p:.0f} us ({t_p / t_d:.2f}x) "
            f"| {pol['polish_iterations'].median():.0f} "
            f"| {_m(t3.loc['default', 'normalised_margin'])} / "
            f"{_m(t3.loc['polish=margin', 'normalised_margin'])} / "
            f"{_m(t3.loc['solutions, polish=margin', 'normalised_margin'])} |"
        )
    return lines


def figures(tables: dict, out_dir: Path) -> list[Path]:
    """The Table III target's distinct answers (chain frames, from the solver, polished or
    not, whose best answer there has the largest margin, then the most answers) as centre
    lines coloured by worst normalised margin, and per solver the default answer's margin
    (and the polished one's) against the best one found."""
    df = tables["redundancy"]
    robot = Robot.paper()
    t3 = df[
        (df["case"] == "table3")
        & (df["leg_frames"] == "chain")
        & df["run"].isin(["solutions", "solutions, polish=margin"])
    ]
    order = t3.sort_values(["normalised_margin", "n_distinct"], ascending=False, kind="stable")
    best, polished = order.iloc[0]["solver"], order.iloc[0]["run"] != "solutions"
    target = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    options = {"polish": "margin"} if polished else {}
    found = solutions(
        robot, target, STARTS, solver=best, starts=STARTS, tol=TOL_M, seed=SEED, **options
    )
    fig = plt.figure(figsize=(12, 5.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    cmap = plt.get_cmap("viridis")
    margins = np.asarray(found.margins)
    lo, hi = (margins.min(), margins.max()) if len(found) else (0.0, 1.0)
    points = [robot.points_geometric(np.zeros(robot.nq))]
    for r, m in zip(found, margins, strict=True):
        colour = cmap(0.0 if hi <= lo else (m - lo) / (hi - lo))
        draw_centre_line(ax, robot, r.q, color=colour, alpha=0.85, lw=1.2)
        points.append(robot.points_geometric(r.q))
    set_equal_3d(ax, np.vstack(points))
    ax.set_title(
        f"Table III target: {len(found)} distinct answers ({best}"
        f"{', polished' if polished else ''}),\n"
        f"coloured by worst normalised margin {_m(lo)} (dark) to {_m(hi)} (light)",
        fontsize=9,
    )
    ax2 = fig.add_subplot(1, 2, 2)
    rnd = df[(df["case"] == "random") & (df["leg_frames"] == "chain")]
    names = list(dict.fromkeys(rnd["solver"]))
    ticks = []
    for k, name in enumerate(names):
        mine = rnd[rnd["solver"] == name]
        d = mine[mine["run"] == "default"]["normalised_margin"]
        b = mine[mine["run"] == "solutions"]["normalised_margin"]
        p = mine[mine["run"] == "polish=margin"]["normalised_margin"]
        boxes, colours = [d.dropna(), b.dropna()], ["0.85", "0.85"]
        if len(p):  # the polished default, between them
            boxes.insert(1, p.dropna())
            colours.insert(1, "#9ecae1")
        at = [4 * k + j for j in range(len(boxes))]
        parts = ax2.boxplot(boxes, positions=at, widths=0.8, showfliers=False,
                            patch_artist=True, medianprops={"color": "k"})  # fmt: skip
        for patch, colour in zip(parts["boxes"], colours, strict=True):
            patch.set_facecolor(colour)
        ticks.append(float(np.mean(at)))
    ax2.set_xticks(ticks, names, rotation=30, fontsize=8)
    ax2.set_ylabel("worst normalised margin (1: mid-range, 0: on a limit)")
    ax2.set_title(
        "Random targets, chain frames: each solver's default answer (left box), polished\n"
        f'(blue, polish="margin"), and the best of its distinct answers from {STARTS} starts '
        "(right)",
        fontsize=9,
    )
    ax2.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    path = out_dir / "redundancy.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]
