"""The sweep's throughput against the number of Dask workers and the task size.

The same sweep (the workspace grid, chain leg frames, every solver of ours) run afresh into a
temporary folder, in this process (``case = serial``) and on an embedded ``LocalCluster``
of each worker count (``case = local-cluster``), for each task size. One row per run in
``sweep_scaling.csv``: its solves per second of wall time (the cluster's start and the
workers' warm-up excluded and listed), and its parallel efficiency (the tasks' own time over
the wall time times the workers).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench.experiments.plotting import plt
from hretr_bench.experiments.reporting import logged_axes, markdown_header, saved
from hretr_bench.sweep import SweepSpec, run_sweep

TITLE = "Sweep throughput against Dask workers and task size"
FLOAT_FORMAT = "%.6g"
TASK_SIZES = (8, 32, 128)
WORKERS = (1, 2)


def steps(targets=256, solvers=None, task_sizes=TASK_SIZES, workers=WORKERS) -> int:
    return len(task_sizes) * (len(workers) + 1)


def run(
    targets: int = 256,
    solvers=None,
    task_sizes=TASK_SIZES,
    workers=WORKERS,
    progress=None,
) -> dict:
    rows = []
    for size in task_sizes:
        spec = SweepSpec(
            solvers=None if solvers is None else tuple(solvers),
            leg_frames=("chain",),
            targets=targets,
            task_size=size,
        )
        for case, n in [("serial", 1)] + [("local-cluster", w) for w in workers]:
            with tempfile.TemporaryDirectory() as tmp:
                done = run_sweep(spec, tmp, scheduler="serial" if case == "serial" else None,
                                 workers=n)  # fmt: skip
            solves = sum(done.task_targets.values())
            rows.append(
                {
                    "case": case,
                    "workers": done.workers,
                    "task_size": size,
                    "n_targets": solves,
                    "wall_time_s": done.wall_s,
                    "start_time_s": done.start_s,
                    "total_time_s": done.compute_s,
                    "throughput_per_s": solves / done.wall_s,
                    "efficiency": done.compute_s / (done.wall_s * done.workers),
                }
            )
            if progress is not None:
                progress(f"{case} x{n}, tasks of {size}")
    return {"sweep_scaling": pd.DataFrame(rows)}


def figures(tables: dict, out_dir: Path) -> list[Path]:
    df = tables["sweep_scaling"]
    path = out_dir / "sweep_scaling.png"
    fig, ax = plt.subplots(figsize=(6, 4))
    for (case, w), g in df.groupby(["case", "workers"], sort=False):
        ax.semilogx(g.task_size, g.throughput_per_s, "o-", label=f"{case}, {w} worker(s)")
    ax.set_ylabel("solves per second (wall)")
    logged_axes([ax], "targets per task")
    return [saved(fig, path)]


def report(tables: dict, info: dict) -> str:
    df = tables["sweep_scaling"]
    lines = [markdown_header(TITLE, info)]
    lines += [
        "The workspace sweep (chain leg frames, "
        f"{int(df.n_targets.iloc[0])} solves per run), run afresh each time. Throughput is "
        "solves per second of wall time from the first task submitted to the last "
        "partition written; the cluster's start and the workers' warm-up (compiled code "
        "loaded, IPOPT's NLP built) are listed apart. Efficiency is the tasks' "
        "own time over the wall time times the workers. Regenerate with `hretr-bench run "
        "sweep_scaling`.",
        "",
        "| case | workers | task size | solves/s | speed-up over serial | efficiency "
        "| wall | cluster start |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in df.itertuples():
        serial = df[(df.case == "serial") & (df.task_size == r.task_size)].throughput_per_s
        speedup = r.throughput_per_s / serial.iloc[0] if len(serial) else np.nan
        lines.append(
            f"| {r.case} | {r.workers} | {r.task_size} | {r.throughput_per_s:.0f} "
            f"| {speedup:.2f} | {100 * r.efficiency:.0f} % | {r.wall_time_s:.2f} s "
            f"| {r.start_time_s:.2f} s |"
        )
    lines.append("")
    return "\n".join(lines)
