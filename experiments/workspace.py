"""Workspace maps: every solver over a grid of the workspace, on Dask (:mod:`hretr_bench.sweep`).

Targets on vertical half-planes through the trunk's axis at a few azimuths, each with a
fixed end normal (vertical, and tilted 30 deg outward), under both leg-frame models. The
tidy rows are a Parquet dataset (``OUT/sweep/<spec key>/``, one partition per task); the
tables here are read back from it:

* ``workspace.csv``: per grid cell (radius, height) and tilt, the fraction of targets each
  solver brings to ``converged`` (tip, normal and every limit, judged by the shared model)
  over the azimuths, the median time, and the fraction within the geometric reach;
  ``solver = any`` is the constrained workspace, where some solver found a feasible answer;
* ``sweep_summary.csv``: the same per solver, tilt and model over the whole grid;
* ``sweep_run.csv``: what this run cost: each solver's task time per target, the workers,
  the wall time and the parallel efficiency (for the estimate of a larger sweep).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench.experiments.plotting import plt
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.geometry import LEG_FRAMES
from hretr_bench.sweep import (
    SweepSpec,
    grid_targets,
    read_dataset,
    run_sweep,
    sweep_robot,
    sweep_scene,
)

TITLE = "Workspace maps: every solver over the workspace, on Dask"
FLOAT_FORMAT = "%.6g"
ANY = "any"  # the constrained workspace's pseudo-solver: some solver converged
CELL = ("n_modules", "leg_frames", "eps_mm", "start", "tilt_deg", "target_r_m", "target_z_m")
LARGE_SWEEP = 10_000_000  # targets of the paper estimate
CLUSTER_CORES = (2, 64, 1024)


def _spec(
    targets=SweepSpec.targets,
    modules=SweepSpec.modules,
    solvers=None,
    leg_frames=LEG_FRAMES,
    eps_mm=SweepSpec.eps_mm,
    starts=SweepSpec.starts,
    task_size=SweepSpec.task_size,
    azimuths_deg=SweepSpec.azimuths_deg,
    tilts_deg=SweepSpec.tilts_deg,
    scene=None,
    **_,  # how and where it runs: not the spec's
) -> SweepSpec:
    return SweepSpec(
        modules=tuple(modules),
        leg_frames=tuple(leg_frames),
        solvers=None if solvers is None else tuple(solvers),
        eps_mm=tuple(eps_mm),
        starts=tuple(starts),
        targets=targets,
        azimuths_deg=tuple(azimuths_deg),
        tilts_deg=tuple(tilts_deg),
        task_size=task_size,
        scene=scene,
    )


def steps(**size) -> int:
    return len(_spec(**size).tasks())


def run(
    targets: int = SweepSpec.targets,
    modules=SweepSpec.modules,
    solvers=None,
    leg_frames=LEG_FRAMES,
    eps_mm=SweepSpec.eps_mm,
    starts=SweepSpec.starts,
    task_size: int = SweepSpec.task_size,
    azimuths_deg=SweepSpec.azimuths_deg,
    tilts_deg=SweepSpec.tilts_deg,
    scene=None,
    scheduler: str | None = None,
    workers: int | None = None,
    out_dir="results",
    fresh: bool = False,
    progress=None,
    stream=None,
) -> dict:
    """Run the sweep (resuming any earlier run of the same spec) and summarise its dataset.

    ``scheduler``: None for an embedded ``LocalCluster`` of ``workers`` processes,
    ``"serial"`` for this process, or a scheduler's address. The dataset goes to
    ``out_dir/sweep/<spec key>/``; the dashboard's address, when there is one, to ``stream``
    (stderr by default). ``fresh`` reruns every task, even those already written.
    ``scene``: obstacles to map the workspace among (:class:`SweepSpec`'s).
    """
    spec = _spec(
        targets=targets, modules=modules, solvers=solvers, leg_frames=leg_frames,
        eps_mm=eps_mm, starts=starts, task_size=task_size, azimuths_deg=azimuths_deg,
        tilts_deg=tilts_deg, scene=scene,
    )  # fmt: skip
    data_dir = Path(out_dir) / "sweep"
    stream = sys.stderr if stream is None else stream

    def on_start(n_todo: int, dashboard: str | None) -> None:
        skipped = len(spec.tasks()) - n_todo
        if dashboard:
            stream.write(f"\rDask dashboard: {dashboard}\n")
        if skipped:
            stream.write(f"\rresuming: {skipped} partitions already written\n")
            for _ in range(skipped):
                if progress is not None:
                    progress("resumed")

    done = run_sweep(
        spec, data_dir, scheduler=scheduler, workers=workers, progress=progress,
        on_start=on_start, fresh=fresh,
    )  # fmt: skip
    df = read_dataset(spec, data_dir)
    costs = run_costs(df, done)
    on_disk = sum(p.stat().st_size for p in done.folder.glob("part-*.parquet"))
    costs["bytes_per_row"] = on_disk / len(df)
    scene = sweep_scene(spec.scene)
    costs["n_obstacles"] = 0 if scene is None else len(scene)
    return {"workspace": workspace(df, spec), "sweep_summary": summary(df), "sweep_run": costs}


def _with_any(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with one more solver, ``any``: converged where some solver converged."""
    keys = [c for c in df.columns if c in (*CELL, "target_id", "azimuth_deg")]
    anyone = df.groupby(keys, sort=False, as_index=False).agg(
        converged=("converged", "any"), reached=("reached", "any")
    )
    anyone["solver"] = ANY
    return pd.concat([df, anyone], ignore_index=True)


def workspace(df: pd.DataFrame, spec: SweepSpec) -> pd.DataFrame:
    """Per grid cell, tilt, model and solver (and ``any``): the fractions of the cell's
    targets (one per azimuth) converged, reached and within the geometric reach, and the
    median time."""
    reach = []
    for n, model in df[["n_modules", "leg_frames"]].drop_duplicates().itertuples(index=False):
        robot = sweep_robot(int(n), model)
        t = grid_targets(spec, robot)
        P, N = t[["px", "py", "pz"]].to_numpy(), t[["nx", "ny", "nz"]].to_numpy()
        inside = ~robot.beyond_reach(P, N)
        reach.append(
            pd.DataFrame(
                {"n_modules": n, "leg_frames": model, "target_id": t.target_id, "in_reach": inside}
            )
        )
    d = _with_any(df).merge(pd.concat(reach), on=["n_modules", "leg_frames", "target_id"])
    out = d.groupby([*CELL[:5], "solver", *CELL[5:]], sort=False, as_index=False).agg(
        n_targets=("converged", "size"),
        success_rate=("converged", "mean"),
        reached_rate=("reached", "mean"),
        in_reach_rate=("in_reach", "mean"),
        median_time_s=("time_s", "median"),
    )
    return out


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per model, tolerance, start, tilt and solver (and ``any``) over the whole grid."""
    d = _with_any(df)
    keys = ["n_modules", "leg_frames", "eps_mm", "start", "tilt_deg", "solver"]
    out = d.groupby(keys, sort=False, as_index=False).agg(
        n_targets=("converged", "size"),
        n_converged=("converged", "sum"),
        success_rate=("converged", "mean"),
        reached_rate=("reached", "mean"),
        n_violating=("status", lambda s: int((s == "infeasible").sum())),
        median_time_s=("time_s", "median"),
        p95_time_s=("time_s", lambda s: float(np.percentile(s, 95)) if s.notna().any() else np.nan),
        total_time_s=("time_s", "sum"),
        median_iterations=("iterations", "median"),
    )
    return out


def run_costs(df: pd.DataFrame, done) -> pd.DataFrame:
    """What this run cost, per solver: targets run now, their tasks' time per target (the
    solver calls, the judging and the task's set-up), beside the run's workers, wall
    time and parallel efficiency. Empty rows of time when the run only resumed."""
    rows = []
    for solver, seconds in done.task_seconds.items():
        n = done.task_targets[solver]
        rows.append(
            {
                "solver": solver,
                "n_targets": n,
                "total_time_s": seconds,
                "time_per_target_s": seconds / n if n else np.nan,
                "workers": done.workers,
                "wall_time_s": done.wall_s,
                "start_time_s": done.start_s,
                "efficiency": done.compute_s / (done.wall_s * done.workers)
                if done.wall_s > 0
                else np.nan,
                "throughput_per_s": sum(done.task_targets.values()) / done.wall_s
                if done.wall_s > 0
                else np.nan,
            }
        )
    columns = [
        "solver", "n_targets", "total_time_s", "time_per_target_s", "workers", "wall_time_s",
        "start_time_s", "efficiency", "throughput_per_s",
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)


# ---------------------------------------------------------------------- figures
def _grid(cells: pd.DataFrame, column: str):
    r = np.sort(cells.target_r_m.unique())
    z = np.sort(cells.target_z_m.unique())
    image = np.full((len(z), len(r)), np.nan)
    ri = np.searchsorted(r, cells.target_r_m.to_numpy())
    zi = np.searchsorted(z, cells.target_z_m.to_numpy())
    image[zi, ri] = cells[column].to_numpy()
    dr = r[1] - r[0] if len(r) > 1 else 1.0
    dz = z[1] - z[0] if len(z) > 1 else 1.0
    extent = (r[0] - dr / 2, r[-1] + dr / 2, z[0] - dz / 2, z[-1] + dz / 2)
    return image, extent, r, z


def _maps(ws: pd.DataFrame, column: str, solvers, title: str, path: Path, log: bool) -> Path:
    tilts = sorted(ws.tilt_deg.unique())
    cols = [None, *solvers] if column == "success_rate" else list(solvers)
    fig, axes = plt.subplots(
        len(tilts),
        len(cols),
        figsize=(2.3 * len(cols) + 1.2, 2.2 * len(tilts) + 0.6),
        squeeze=False,
        sharex=True,
        sharey=True,
        layout="constrained",
    )
    finite = ws[column][np.isfinite(ws[column]) & (ws[column] > 0)]
    vmin, vmax = (finite.min(), finite.max()) if log and len(finite) else (0.0, 1.0)
    handle = None
    for i, tilt in enumerate(tilts):
        at_tilt = ws[ws.tilt_deg == tilt]
        reach, extent, _, _ = _grid(
            at_tilt[at_tilt.solver == at_tilt.solver.iloc[0]], "in_reach_rate"
        )
        for j, solver in enumerate(cols):
            ax = axes[i, j]
            if solver is None:
                ax.imshow(reach, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.5)
                label = "geometric reach"
            else:
                image, extent, _, _ = _grid(at_tilt[at_tilt.solver == solver], column)
                if log:
                    from matplotlib.colors import LogNorm  # noqa: PLC0415

                    image = np.where(image > 0, image, np.nan)
                    handle = ax.imshow(
                        image, origin="lower", extent=extent, cmap="magma",
                        norm=LogNorm(vmin=vmin, vmax=vmax),
                    )  # fmt: skip
                else:
                    handle = ax.imshow(
                        image, origin="lower", extent=extent, cmap="viridis", vmin=0, vmax=1
                    )
                label = "any solver: the constrained workspace" if solver == ANY else solver
            ax.contour(
                np.nan_to_num(reach), levels=[0.5], extent=extent, colors="w", linewidths=0.8
            )
            if i == 0:
                ax.set_title(label, fontsize=8)
            if i == len(tilts) - 1:
                ax.set_xlabel("r from the axis [m]", fontsize=7)
            if j == 0:
                ax.set_ylabel(f"normal tilted {tilt:g} deg\nz above P1 [m]", fontsize=7)
            ax.tick_params(labelsize=6)
    if handle is not None:
        bar = fig.colorbar(handle, ax=axes, shrink=0.9)
        bar.set_label(
            "median time per solve [s]" if log else "fraction converged over the azimuths",
            fontsize=8,
        )
    fig.suptitle(title + " (white: the geometric reach)", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _figure_name(stem: str, n: int, model: str) -> str:
    return f"{stem}_{model}.png" if n == 6 else f"{stem}_{n}_modules_{model}.png"


def figures(tables: dict, out_dir: Path) -> list[Path]:
    """Per robot and model (the first tolerance and start): the success maps beside the
    geometric reach, with the constrained workspace, and the median-time maps."""
    ws = tables["workspace"]
    eps, start = ws.eps_mm.iloc[0], ws.start.iloc[0]
    ws = ws[(ws.eps_mm == eps) & (ws.start == start)]
    paths = []
    for (n, model), g in ws.groupby(["n_modules", "leg_frames"], sort=False):
        solvers = [s for s in g.solver.unique() if s != ANY]
        where = f"{n} modules, {model} leg frames, eps {eps:g} mm, {start} start"
        paths.append(
            _maps(
                g, "success_rate", [*solvers, ANY], f"Fraction converged: {where}",
                out_dir / _figure_name("workspace", n, model), log=False,
            )
        )  # fmt: skip
        paths.append(
            _maps(
                g, "median_time_s", solvers, f"Median time per solve: {where}",
                out_dir / _figure_name("workspace_time", n, model), log=True,
            )
        )  # fmt: skip
    return paths


# ---------------------------------------------------------------------- report
def report(tables: dict, info: dict) -> str:
    s, costs, ws = tables["sweep_summary"], tables["sweep_run"], tables["workspace"]
    lines = [markdown_header(TITLE, info)]
    n_cells = ws.groupby(["target_r_m", "target_z_m"]).ngroups
    lines += [
        "Targets on vertical half-planes through the trunk's axis (radius 0 to the reach, "
        "height above P1 as in the maps), at each azimuth, with the end normal tilted "
        "outward by each tilt. A target is `converged` when the shared model confirms the "
        "tip within epsilon, the normal within epsilon / d_n and every limit; `any` is the "
        "constrained workspace: some solver found a feasible answer. The geometric reach is "
        "where the links before the last reach the last link's base with no limit "
        f"(Eq. 6-7 with the normal given). {n_cells} grid cells per map. Times are each "
        "target's solver call (`time_s`; for FABRIK, whose rows come from its compiled "
        "batch, a one-target call beside it, checked to agree). Regenerate with "
        "`hretr-bench sweep` (the dataset: `OUT/sweep/<spec key>/`, one Parquet partition "
        "per task; a rerun resumes).",
        "",
    ]
    n_obstacles = int(costs["n_obstacles"].max()) if "n_obstacles" in costs and len(costs) else 0
    if n_obstacles:
        lines += [
            f"**Among a scene of {n_obstacles} obstacle{'s' if n_obstacles > 1 else ''}** "
            "(`hretr-bench sweep --scene`): "
            "every target solved with it, each solver in its own way, and `converged` only "
            "where every body also keeps the safety distance from every obstacle (coal's "
            "distances).",
            "",
        ]
    lines += [
        "## Over the whole grid",
        "",
        "| modules | leg frames | eps | start | tilt | solver | converged | reached "
        "| broke a limit | median time | p95 time | median iterations |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in s.itertuples():
        timed = np.isfinite(r.median_time_s)
        lines.append(
            f"| {r.n_modules} | {r.leg_frames} | {r.eps_mm:g} mm | {r.start} | "
            f"{r.tilt_deg:g} deg | {r.solver} | {r.n_converged}/{r.n_targets} "
            f"({100 * r.success_rate:.1f} %) | {100 * r.reached_rate:.1f} % | "
            f"{r.n_violating if r.solver != ANY else '-'} | "
            + (
                f"{1e3 * r.median_time_s:.3f} ms | {1e3 * r.p95_time_s:.3f} ms | "
                f"{r.median_iterations:g} |"
                if timed
                else "- | - | - |"
            )
        )
    lines += ["", "## What it cost, and a sweep of 10^7 targets", ""]
    if costs.empty or not np.isfinite(costs.wall_time_s.iloc[0]) or costs.n_targets.sum() == 0:
        lines.append("This run only resumed a finished sweep; rerun it afresh for its costs.")
    else:
        c0 = costs.iloc[0]
        per_target = float(costs.time_per_target_s.sum())  # one target, every solver
        lines += [
            f"This run: {int(costs.n_targets.sum())} solves on {int(c0.workers)} workers in "
            f"{c0.wall_time_s:.1f} s ({c0.throughput_per_s:.0f} solves/s), after "
            f"{c0.start_time_s:.1f} s to start the cluster and warm its workers up; parallel "
            "efficiency "
            f"{100 * c0.efficiency:.0f} % (the tasks' time over the wall time times the "
            "workers).",
            "",
            "| solver | solves | task time per target |",
            "|---|---|---|",
        ]
        for r in costs.itertuples():
            lines.append(f"| {r.solver} | {r.n_targets} | {1e3 * r.time_per_target_s:.3f} ms |")
        hours = LARGE_SWEEP * per_target / 3600
        lines += [
            "",
            f"A sweep of {LARGE_SWEEP:.0e} targets with every solver above costs, at these "
            f"per-target times on this mix of targets, {hours:.0f} core-hours "
            f"({1e3 * per_target:.1f} ms per target, all solvers). At this run's parallel "
            "efficiency that is, in wall time:",
            "",
            "| cores | wall time |",
            "|---|---|",
        ]
        for cores in CLUSTER_CORES:
            wall_h = hours / (cores * max(c0.efficiency, 1e-9))
            lines.append(f"| {cores} | {wall_h:.1f} h |")
        size = LARGE_SWEEP * len(costs) * c0.bytes_per_row / 1e9
        lines += [
            "",
            f"Its dataset would take about {size:.1f} GB ({c0.bytes_per_row:.0f} bytes per "
            "row as this run's partitions hold them, one row per target and solver).",
            "",
            "The cost per target depends on the mix: targets outside the constrained "
            "workspace are the dearest for the solvers that compose stages (fabrik-plus, "
            "sqp), so a grid over the whole workspace costs more per target than one "
            "inside it.",
        ]
    lines += [
        "",
        "## Running on a cluster",
        "",
        "Start a scheduler and workers (each worker's machine needs only this package "
        "installed; the rows come back to the machine that runs the sweep, which writes "
        "them, so no shared file system is needed):",
        "",
        "```",
        "dask scheduler                      # prints its address, tcp://HOST:8786",
        "dask worker tcp://HOST:8786 --nthreads 1 --nworkers auto   # on each machine",
        "hretr-bench sweep --scheduler tcp://HOST:8786 --targets 100000 --modules 6 12 24",
        "```",
        "",
    ]
    return "\n".join(lines)
