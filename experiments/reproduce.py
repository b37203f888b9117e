"""Run every experiment and write ``results/``: the README's main job.

``quick`` runs a small version of each (seconds, not minutes) into ``results/quick/``;
CI compares its non-timing numbers with the committed ones (tests/test_reproduce.py).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from hretr_bench.experiments import (
    compare,
    convergence,
    figures,
    perf,
    scaling,
    table3,
    trajectories,
)
from hretr_bench.experiments.provenance import provenance

from hretr_bench.robot import Robot


@dataclass(frozen=True)
class Sizes:
    """How big each experiment is."""

    table3_repeats: int
    table3_readings: tuple
    traj_points: int
    traj_eps_mm: tuple[float, ...]
    compare_targets: int
    convergence_random: int
    figures: bool
    timings: bool  # the perf report and the scaling study (timing studies: full run only)


FULL = Sizes(5, table3.READINGS, 60, (1e-1, 1e-3, 1e-6, 1e-10), 1000, 3, True, True)
QUICK = Sizes(0, (table3.DEFAULT_READING, table3.READINGS[-1]), 12, (1e-1,), 20, 1, False, False)


class Progress:
    """A one-line text progress bar on a stream (stderr by default)."""

    def __init__(self, total: int, stream=None, width: int = 30) -> None:
        self.total, self.done, self.width = total, 0, width
        self.stream = sys.stderr if stream is None else stream
        self.start = time.perf_counter()
        self.label = ""

    def step(self, label: str | None = None) -> None:
        self.done += 1
        if label is not None:
            self.label = label
        self._draw()

    def set(self, label: str) -> None:
        self.label = label
        self._draw()

    def _draw(self) -> None:
        filled = int(self.width * self.done / max(self.total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} {elapsed:6.1f} s  {self.label:<32}")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def reproduce(out_dir: Path | str = "results", quick: bool = False, stream=None) -> list[Path]:
    """Run every experiment; returns the files written."""
    sizes = QUICK if quick else FULL
    out_dir = Path(out_dir) / "quick" if quick else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = Robot.paper()
    info = provenance()
    n_paths = 2 * len(trajectories.DEFAULT_RUNS) * len(sizes.traj_eps_mm)
    n_scaling = len(scaling.MODULES) * 3 if sizes.timings else 0
    total = 3 + n_paths + sizes.compare_targets + (1 if sizes.figures else 0)
    bar = Progress(total + (1 + n_scaling if sizes.timings else 0), stream)
    paths: list[Path] = []

    bar.set("table III")
    df3 = table3.run(robot, sizes.table3_readings, repeats=sizes.table3_repeats)
    paths += table3.write(df3, out_dir, info)
    bar.step("trajectories")
    dft = trajectories.run(
        robot, n_points=sizes.traj_points, eps_mm=sizes.traj_eps_mm, progress=bar.step
    )
    paths += trajectories.write(dft, out_dir, info)
    bar.step("convergence")
    hist, by_eps = convergence.run(robot, n_random=sizes.convergence_random)
    paths += convergence.write(hist, by_eps, out_dir, plots=sizes.figures)
    bar.step("benchmark")
    dfc = compare.run(robot, n_targets=sizes.compare_targets, progress=bar.step)
    paths += compare.write(dfc, out_dir, info=info, plots=sizes.figures)
    if sizes.figures:
        bar.set("figures")
        paths += figures.write(robot, dft, out_dir)
        bar.step("perf" if sizes.timings else "done")
    if sizes.timings:
        paths += perf.write(perf.run(robot), out_dir, info)
        bar.step("scaling")
        paths += scaling.write(scaling.run(progress=bar.step), out_dir, info)
    return paths
