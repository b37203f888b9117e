"""The experiments: one module per experiment, one registry, one runner.

Each experiment module defines

* ``TITLE``: what its report is called (``REPORT_NAME``, if set, names its file);
* ``steps(**size) -> int``: how many progress steps :func:`run` will report;
* ``run(*, progress=None, **size) -> dict[str, DataFrame]``: the tidy tables, by file name;
* ``report(tables, info) -> str``: the Markdown report, made from the tables only;
* ``figures(tables, out_dir) -> list[Path]`` (optional): the PNG figures, from the tables.

:data:`EXPERIMENTS` lists them with a full and a quick size; :func:`run` runs one (``hretr-bench
run NAME``) and :func:`reproduce` all of them (``hretr-bench reproduce``), each through
:func:`hretr_bench.experiments.reporting.write_tables`, which records provenance and holds
every table to the one column vocabulary. Modules are imported when their experiment runs.
"""

from __future__ import annotations

import importlib
import inspect
import sys
from dataclasses import dataclass, field
from pathlib import Path

from hretr_bench import paper
from hretr_bench.experiments.reporting import provenance, write_tables
from hretr_bench.validation import InputError

_FULL_EPS = paper.TABLE3_EPS_MM
# The quick IPOPT option run: the default and one other setting.
_QUICK_IPOPT = (("default", {}), ("mu_strategy=monotone", {"mu_strategy": "monotone"}))


@dataclass(frozen=True)
class Experiment:
    """One registered experiment.

    Attributes:
        name: Its name (``hretr-bench run NAME``) and the module's.
        summary: One line for ``--help``.
        full: Keyword sizes of the full run.
        quick: Keyword sizes of the quick run (seconds; no figures).
        timing: Its numbers are timings: ``reproduce --quick`` leaves it out (its quick
            version still runs with ``run NAME --quick``), and the golden test ignores it.
        on_demand: ``reproduce`` leaves it out and ``run NAME`` (or its own command) runs
            it: it depends on optional extras (the peers), so that a machine without them
            cannot overwrite its results, it runs on a Dask cluster (the sweeps), or it
            measures options rather than the methods (IPOPT's, for minutes).
        module: Its module in ``experiments/``, when not named as the experiment: the
            workspace maps are ``workspace.py``, apart from the engine they run on,
            ``hretr_bench/sweep.py``.
    """

    name: str
    summary: str
    full: dict = field(default_factory=dict)
    quick: dict = field(default_factory=dict)
    timing: bool = False
    on_demand: bool = False
    module: str | None = None

    def load(self):
        """The experiment's module."""
        return importlib.import_module(f"{__name__}.{self.module or self.name}")

    def size(self, quick: bool) -> dict:
        return dict(self.quick if quick else self.full)


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            "table3",
            "the paper's Table III, ours beside the paper's, both leg-frame models",
            full={"readings": "all", "repeats": 5},
            quick={"readings": "quick", "repeats": 0},
        ),
        Experiment(
            "trajectories",
            "the paper's two circles and Table IV, every solver, both leg-frame models",
            full={"n_points": 60, "eps_mm": _FULL_EPS},
            quick={"n_points": 12, "eps_mm": (1e-1,), "heights_m": (0.9, 0.92)},
        ),
        Experiment(
            "convergence",
            "tip error per iteration and iterations per epsilon, every solver",
            full={"n_random": 3},
            quick={"n_random": 1},
        ),
        Experiment(
            "compare",
            "every solver on seeded random reachable targets, from two starts",
            full={"n_targets": 1000, "n_hard": 200},
            quick={"n_targets": 20, "n_hard": 5},
        ),
        Experiment(
            "perf",
            "timings of every solver, warm-up excluded",
            full={},
            quick={
                "n_targets": 10,
                "repeats": 5,
                "batch_targets": 200,
                "trajectory_repeats": 1,
                "trajectory_points": 12,
                "process_repeats": 1,
                "distance_pairs": 300,
                "distance_configs": 10,
            },
            timing=True,
        ),
        Experiment(
            "scaling",
            "cost against trunk length, 6 to 96 modules",
            full={},
            quick={"modules": (6, 12), "n_targets": 3},
            timing=True,
        ),
        Experiment(
            "redundancy",
            "distinct feasible answers per target, and where each solver's default lands",
            full={},
            quick={"n_targets": 2, "starts": 4, "solver_names": ("fabrik", "dls")},
        ),
        Experiment(
            "obstacles",
            "every solver among obstacles built around a collision-free witness",
            full={"n_targets": 200, "n_paths": 2, "slow": 60},
            quick={"n_targets": 1, "n_paths": 1, "path_points": 6, "slow": 1, "workers": 1},
        ),
        Experiment(
            "ipopt_options",
            "IPOPT's options measured on the random, near and trajectory sets",
            full={},
            quick={
                "n_targets": 4,
                "n_hard": 2,
                "n_points": 4,
                "n_workspace": 8,
                "settings": _QUICK_IPOPT,
            },
            timing=True,
            on_demand=True,  # 6 minutes of IPOPT solves, a measurement of its options
        ),
        Experiment(
            "peers",
            "outside IK libraries (the installed extras) beside ours, judged alike",
            full={"n_targets": 1000},
            quick={"n_targets": 10},
            timing=True,
            on_demand=True,
        ),
        Experiment(
            "obstacle_peers",
            "the installed peers among obstacles, told of the scene in their own way",
            full={"n_targets": 30},
            quick={"n_targets": 1},
            timing=True,
            on_demand=True,
        ),
        Experiment(
            "sweep",
            "workspace maps on Dask: every solver over the workspace, both leg-frame models",
            full={},
            quick={"targets": 32, "solvers": ("fabrik", "dls"), "task_size": 8},
            on_demand=True,
            module="workspace",
        ),
        Experiment(
            "sweep_scaling",
            "the sweep's throughput against Dask workers and task size",
            full={},
            quick={"targets": 32, "task_sizes": (8,), "workers": (1,)},
            timing=True,
            on_demand=True,
        ),
    )
}


def get(name: str) -> Experiment:
    """The experiment called ``name``; ``ValueError`` listing the known ones otherwise."""
    try:
        return EXPERIMENTS[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}") from None


class Progress:
    """A run's progress bar (tqdm's) on a stream, stderr by default.

    ``enabled=None`` draws it only where the stream is a terminal, so that a CI log or a
    file gets no carriage-return updates; ``--no-progress`` turns it off at the command line.
    """

    def __init__(self, total: int, stream=None, enabled: bool | None = None) -> None:
        stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = bool(getattr(stream, "isatty", lambda: False)())
        from tqdm import tqdm  # noqa: PLC0415 - only runs draw bars: a solve need not load it

        self._bar = tqdm(
            total=total, file=stream, disable=not enabled, unit="step", leave=True,
            dynamic_ncols=True, bar_format="{desc:<24} {bar} {n_fmt}/{total_fmt} {elapsed}",
        )  # fmt: skip

    def step(self, label: str | None = None) -> None:
        if label is not None:
            self._bar.set_description_str(label, refresh=False)
        self._bar.update(1)

    def set(self, label: str) -> None:
        self._bar.set_description_str(label)

    def close(self) -> None:
        """End the bar's line (done, or the run failed), so that what is written next
        starts a line of its own."""
        self._bar.close()


def _out_dir(out_dir, quick: bool) -> Path:
    return Path(out_dir) / "quick" if quick else Path(out_dir)


def _run_one(
    experiment: Experiment, out: Path, quick: bool, info: dict, bar: Progress, size: dict
) -> list[Path]:
    module = experiment.load()
    bar.set(experiment.name)
    if "out_dir" in inspect.signature(module.run).parameters:  # it keeps data of its own
        size = {"out_dir": out} | size
    tables = module.run(progress=bar.step, **size)
    paths = write_tables(
        tables,
        module.report(tables, info),
        getattr(module, "REPORT_NAME", experiment.name),
        out,
        float_format=getattr(module, "FLOAT_FORMAT", "%.12g"),
    )
    if not quick and hasattr(module, "figures"):  # figures in full runs only
        paths += module.figures(tables, out)
    return paths


def run(
    name: str,
    out_dir="results",
    quick: bool = False,
    stream=None,
    progress: bool | None = None,
    **overrides,
) -> list[Path]:
    """Run one experiment at its full or quick size; returns the files written.

    The quick size writes into ``OUT/quick/``, as :func:`reproduce` does. ``overrides``
    replace entries of the size (e.g. ``repeats=0`` for table3). ``progress``: draw the
    progress bar on ``stream`` (None: where it is a terminal).
    """
    experiment = get(name)
    known = set(inspect.signature(experiment.load().run).parameters)
    known -= {"progress", "robot", "out_dir", "stream"}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise InputError(f"{name}: unknown size(s) {unknown}; known: {sorted(known)}")
    info = provenance()  # before any file changes the tree
    size = experiment.size(quick) | overrides
    bar = Progress(experiment.load().steps(**size), stream, progress)
    try:
        return _run_one(experiment, _out_dir(out_dir, quick), quick, info, bar, size)
    finally:
        bar.close()


def reproduce(
    out_dir="results", quick: bool = False, stream=None, progress: bool | None = None
) -> list[Path]:
    """Run every experiment but the on-demand ones (``quick``: the quick sizes of the
    non-timing ones) into ``out_dir`` (``out_dir/quick`` when quick); returns the files
    written. ``progress`` as in :func:`run`."""
    chosen = [e for e in EXPERIMENTS.values() if not e.on_demand and not (quick and e.timing)]
    info = provenance()
    total = sum(e.load().steps(**e.size(quick)) for e in chosen)
    bar = Progress(total, stream, progress)
    out = _out_dir(out_dir, quick)
    paths: list[Path] = []
    try:
        for experiment in chosen:
            paths += _run_one(experiment, out, quick, info, bar, experiment.size(quick))
    finally:
        bar.close()
    return paths
