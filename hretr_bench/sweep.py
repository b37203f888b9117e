"""Large sweeps on Dask: targets x solvers x robots x tolerances x starts, one Parquet
partition per task, resumable.

A :class:`SweepSpec` is the whole grid. It splits into :class:`Task` s of ``task_size``
targets each, one (robot, solver, tolerance, start) per task; :func:`run_task` solves one
task through the framework's entry points (FABRIK's targets through
:func:`~hretr_bench.api.solve_batch`, the other solvers one :func:`~hretr_bench.api.solve`
call at a time) and returns its tidy rows. Each row's ``time_s`` is that target's own
solver call (for FABRIK, a one-target call beside the batch, checked to give the same
answer).
:func:`run_sweep` runs the tasks that have no partition yet:

* in this process (``scheduler="serial"``);
* on an embedded :class:`distributed.LocalCluster` sized to this machine (the default);
* or on an existing cluster (``scheduler="tcp://host:8786"``). Its workers need only this
  package installed: a task is described by its spec and its target range, the worker
  rebuilds the robot and the targets, and its rows come back to this process, which
  writes them. No shared file system is needed.

Each finished task's rows are written at once as ``part-<task>.parquet`` (atomically:
written beside, then renamed), under ``DATA/<spec key>/``, so an interrupted sweep loses only
the tasks in flight and a rerun of the same spec skips the partitions already there. The key
is a digest of the spec and of the code (the package version and the checkout's commit):
another spec, or other code, never reads or overwrites these partitions (uncommitted
changes do not change the key: pass ``fresh=True`` to recompute). ``pandas.read_parquet``
reads the folder back.

The workspace grid: target positions on a polar grid in vertical half-planes through the
trunk's axis, P = P1 + (r cos a, r sin a, z), with r in [0, reach] and z in
``z_range`` x reach, at a few azimuths a (the modules' twist breaks the axial symmetry),
each with a fixed end normal tilted ``t`` outward from the vertical,
n = (sin t cos a, sin t sin a, cos t).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import solvers
from hretr_bench.geometry import LEG_FRAMES
from hretr_bench.robot import Robot
from hretr_bench.validation import InputError

STARTS = ("straight", "random")
CONNECT_TIMEOUT_S = 10.0  # how long to try a scheduler's address before giving up [s]
# Solver options of a sweep: IPOPT without its per-iteration history (not kept here).
SOLVER_OPTIONS = {"ipopt": {"record_history": False}}
# The dataset's columns, in order (the results vocabulary's names).
COLUMNS = (
    "n_modules",
    "leg_frames",
    "solver",
    "eps_mm",
    "start",
    "target_id",
    "azimuth_deg",
    "tilt_deg",
    "target_r_m",
    "target_z_m",
    "status",
    "converged",
    "reached",
    "iterations",
    "position_error_m",
    "normal_error_rad",
    "worst_margin",
    "time_s",
)
# The columns that identify a row (the rest is its outcome).
KEY = ("n_modules", "leg_frames", "solver", "eps_mm", "start", "target_id")


class SweepError(InputError):
    """A sweep that cannot start: bad spec, unreachable scheduler, unwritable folder."""


def _version() -> str:
    try:
        return metadata.version("hretr-bench")
    except metadata.PackageNotFoundError:  # pragma: no cover - run from a bare checkout
        return "unknown"


@functools.cache
def source_id() -> str:
    """What code a sweep's rows come from: the package version, and the commit of the
    checkout it runs from when there is one (an installed copy has none)."""
    import subprocess  # noqa: PLC0415

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{_version()}+{commit[:12]}" if commit else _version()


@dataclass(frozen=True)
class SweepSpec:
    """The grid of a sweep.

    Attributes:
        modules: Trunk lengths. 6 is the paper's robot (:meth:`Robot.paper`); any other
            length is a uniform trunk of its middle modules (:meth:`Robot.uniform`).
        leg_frames: The leg-frame models, each a robot of its own.
        solvers: Registry names (None: every one of ours, :func:`hretr_bench.solvers.ours`).
        eps_mm: Position tolerances [mm] (the normal's: the framework's default, tol / d_n).
        starts: ``straight`` (the home configuration) and/or ``random`` (a seeded
            admissible random configuration per target, drawn module by module).
        targets: Workspace targets per robot: the grid's positions times its azimuths and
            tilts (rounded to a whole grid; :meth:`grid_shape` says which).
        azimuths_deg: Azimuths of the half-planes [deg].
        tilts_deg: End-normal tilts, outward from the vertical [deg].
        z_range: The grid's heights above P1, as fractions of the reach.
        task_size: Targets per task (and per Parquet partition).
        max_iter: Iteration cap of every solve.
        seed: Seed of the random starts.
        scene: Obstacles to map the workspace among (a :class:`~hretr_bench.scene.Scene`,
            a scene file's path, or the JSON text of one); kept as its JSON text, so that
            the spec travels to the workers and its key follows the obstacles. Every target
            is solved with it (``solve(..., scene=)``: each solver in its own way) and
            judged by its clearance. None: free space.
    """

    modules: tuple[int, ...] = (6,)
    leg_frames: tuple[str, ...] = LEG_FRAMES
    solvers: tuple[str, ...] | None = None
    eps_mm: tuple[float, ...] = (0.1,)
    starts: tuple[str, ...] = ("straight",)
    targets: int = 768
    azimuths_deg: tuple[float, ...] = (0.0, 30.0)
    tilts_deg: tuple[float, ...] = (0.0, 30.0)
    z_range: tuple[float, float] = (0.25, 1.0)
    task_size: int = 64
    max_iter: int = 500
    seed: int = 16
    scene: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "scene", _scene_text(self.scene))
        if self.solvers is None:
            object.__setattr__(self, "solvers", tuple(solvers.ours()))
        for name in ("modules", "leg_frames", "solvers", "eps_mm", "starts"):
            value = getattr(self, name)
            value = (value,) if isinstance(value, str | int | float) else tuple(value)
            if not value:
                raise SweepError(f"a sweep needs at least one of {name}")
            if len(set(value)) != len(value):
                raise SweepError(f"{name}: repeated values in {list(value)}")
            object.__setattr__(self, name, value)
        for n in self.modules:
            if not isinstance(n, int | np.integer) or isinstance(n, bool) or n < 1:
                raise SweepError(f"modules: {n!r} is not a positive whole number of modules")
        for model in self.leg_frames:
            if model not in LEG_FRAMES:
                raise SweepError(f"leg_frames: unknown model {model!r}; known: {LEG_FRAMES}")
        for start in self.starts:
            if start not in STARTS:
                raise SweepError(f"starts: unknown start {start!r}; known: {STARTS}")
        for eps in self.eps_mm:
            if not (isinstance(eps, int | float) and math.isfinite(eps) and eps > 0):
                raise SweepError(f"eps_mm: {eps!r} is not a positive finite tolerance")
        for name in ("targets", "task_size", "max_iter"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
                raise SweepError(f"{name}: {value!r} is not a positive whole number")
        for name in ("azimuths_deg", "tilts_deg"):
            value = tuple(float(v) for v in getattr(self, name))
            if not value or not all(math.isfinite(v) for v in value):
                raise SweepError(f"{name}: needs finite angles, got {list(value)}")
            object.__setattr__(self, name, value)
        if not all(0.0 <= t < 90.0 for t in self.tilts_deg):
            raise SweepError(f"tilts_deg: tilts must lie in [0, 90), got {list(self.tilts_deg)}")
        lo, hi = (float(v) for v in self.z_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise SweepError(f"z_range: needs two finite fractions, low < high, got {self.z_range}")
        object.__setattr__(self, "z_range", (lo, hi))
        for name in self.solvers:
            solvers.get(name)  # UnknownSolverError (a ValueError) names the known ones

    def grid_shape(self) -> tuple[int, int]:
        """(radii, heights) of each half-plane's grid: ``targets`` spread over the azimuths
        and tilts, in cells about as tall as they are wide."""
        per_plane = max(4, self.targets // (len(self.azimuths_deg) * len(self.tilts_deg)))
        aspect = self.z_range[1] - self.z_range[0]  # the grid spans [0, 1] in r
        n_z = max(2, round(math.sqrt(per_plane * aspect)))
        n_r = max(2, per_plane // n_z)
        return n_r, n_z

    @property
    def n_targets(self) -> int:
        """Targets per robot, as the grid has them."""
        n_r, n_z = self.grid_shape()
        return n_r * n_z * len(self.azimuths_deg) * len(self.tilts_deg)

    def key(self) -> str:
        """A digest of the spec and of the code (:func:`source_id`): the dataset's folder
        name. Another commit or version never resumes this one's partitions."""
        text = json.dumps({"spec": asdict(self), "source": source_id()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def tasks(self) -> list[Task]:
        """Every task, in a fixed order: robot, model, solver, tolerance, start, targets."""
        out = []
        n = self.n_targets
        for n_modules in self.modules:
            for model in self.leg_frames:
                for solver in self.solvers:
                    for eps in self.eps_mm:
                        for start in self.starts:
                            for first in range(0, n, self.task_size):
                                stop = min(n, first + self.task_size)
                                out.append(
                                    Task(self, int(n_modules), model, solver, eps, start,
                                         first, stop)
                                )  # fmt: skip
        return out

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Task:
    """One task: targets ``first:stop`` of one robot, model, solver, tolerance and start."""

    spec: SweepSpec = field(repr=False)
    n_modules: int
    leg_frames: str
    solver: str
    eps_mm: float
    start: str
    first: int
    stop: int

    @property
    def name(self) -> str:
        """A file-safe name, unique within the spec."""
        return (
            f"{self.n_modules}-{self.leg_frames}-{self.solver}-{self.eps_mm:g}mm-"
            f"{self.start}-{self.first:07d}"
        )


def _scene_text(scene) -> str | None:
    """A scene (a Scene, a file's path or JSON text) as its canonical JSON text; None for
    none or an empty one."""
    from hretr_bench.scene import Scene, as_scene  # noqa: PLC0415

    if scene is None:
        return None
    if isinstance(scene, str) and scene.lstrip().startswith("{"):
        try:
            data = json.loads(scene)
        except json.JSONDecodeError as exc:
            raise SweepError(f"scene: not a scene's JSON text ({exc})") from None
        scene = Scene.from_dict(data)
    scene = as_scene(scene)
    return None if scene is None else json.dumps(scene.as_dict(), sort_keys=True)


@functools.cache
def sweep_scene(text: str | None):
    """The :class:`~hretr_bench.scene.Scene` of a spec's ``scene`` text, made once per
    process (the solvers keep what they build for a scene on its object)."""
    if text is None:
        return None
    from hretr_bench.scene import Scene  # noqa: PLC0415

    return Scene.from_dict(json.loads(text))


@functools.cache
def sweep_robot(n_modules: int, leg_frames: str) -> Robot:
    """The robot of a sweep: the paper's for 6 modules, a uniform trunk otherwise."""
    if n_modules == 6:
        return Robot.paper(leg_frames=leg_frames)
    return Robot.uniform(n_modules, leg_frames=leg_frames)


def grid_targets(spec: SweepSpec, robot: Robot) -> pd.DataFrame:
    """The workspace targets of ``robot``, one row per target id: ``azimuth_deg``,
    ``tilt_deg``, ``target_r_m``, ``target_z_m`` and the position and normal (``px``, ``py``,
    ``pz``, ``nx``, ``ny``, ``nz``), world frame."""
    n_r, n_z = spec.grid_shape()
    reach = robot.reach_m
    r = (np.arange(n_r) + 0.5) / n_r * reach
    lo, hi = spec.z_range
    z = (lo + (np.arange(n_z) + 0.5) / n_z * (hi - lo)) * reach
    rows = []
    for tilt in spec.tilts_deg:
        for azimuth in spec.azimuths_deg:
            a, t = math.radians(azimuth), math.radians(tilt)
            for zi in z:
                for ri in r:
                    rows.append((azimuth, tilt, ri, zi, a, t))
    g = pd.DataFrame(
        rows, columns=["azimuth_deg", "tilt_deg", "target_r_m", "target_z_m", "a", "t"]
    )
    p1 = robot.p1_m
    g["px"] = p1[0] + g.target_r_m * np.cos(g.a)
    g["py"] = p1[1] + g.target_r_m * np.sin(g.a)
    g["pz"] = p1[2] + g.target_z_m
    g["nx"] = np.sin(g.t) * np.cos(g.a)
    g["ny"] = np.sin(g.t) * np.sin(g.a)
    g["nz"] = np.cos(g.t)
    g.insert(0, "target_id", np.arange(len(g)))
    return g.drop(columns=["a", "t"])


@functools.cache
def _targets(spec: SweepSpec, n_modules: int, leg_frames: str):
    robot = sweep_robot(n_modules, leg_frames)
    g = grid_targets(spec, robot)
    P = g[["px", "py", "pz"]].to_numpy()
    N = g[["nx", "ny", "nz"]].to_numpy()
    return g, P, N


@functools.cache
def _random_starts(spec: SweepSpec, n_modules: int, leg_frames: str) -> np.ndarray:
    from hretr_bench.targets import random_configurations_by_module  # noqa: PLC0415

    robot = sweep_robot(n_modules, leg_frames)
    return random_configurations_by_module(robot, spec.n_targets, spec.seed + n_modules)


def run_task(task: Task) -> pd.DataFrame:
    """Solve one task's targets and return its tidy rows (:data:`COLUMNS`).

    Runs on a Dask worker or in this process alike: everything is rebuilt from the task.
    """
    from hretr_bench.api import solve, solve_batch  # noqa: PLC0415

    spec = task.spec
    robot = sweep_robot(task.n_modules, task.leg_frames)
    g, P, N = _targets(spec, task.n_modules, task.leg_frames)
    rows = slice(task.first, task.stop)
    P, N, g = P[rows], N[rows], g.iloc[rows]
    n = len(g)
    if task.start == "random":
        Q0 = _random_starts(spec, task.n_modules, task.leg_frames)[rows]
    else:
        Q0 = np.zeros((n, robot.nq))
    tol = task.eps_mm * 1e-3
    options = SOLVER_OPTIONS.get(task.solver, {}) | {"scene": sweep_scene(spec.scene)}
    # Each target through the one-target entry point: its own time, and the rows of a
    # solver without a batch function.
    status = np.empty(n, dtype=object)
    iterations = np.empty(n, dtype=np.int64)
    reached = np.empty(n, dtype=bool)
    pos, nerr, worst, times = (np.empty(n) for _ in range(4))
    for i in range(n):
        res = solve(
            robot, (P[i], N[i]), solver=task.solver, tol=tol, max_iter=spec.max_iter,
            q0=Q0[i], **options,
        )  # fmt: skip
        status[i], iterations[i], reached[i] = res.status.value, res.iterations, res.reached
        pos[i], nerr[i], worst[i], times[i] = (
            res.position_error_m, res.normal_error_rad, res.worst_margin, res.time_s
        )  # fmt: skip
    if solvers.get(task.solver).batch is not None:  # the rows from the compiled batch
        b = solve_batch(
            robot, P, N, tol=tol, max_iter=spec.max_iter, q0=Q0, solver=task.solver,
            workers=1, **options,
        )  # fmt: skip
        for i in np.flatnonzero((b.status != status) | (b.iterations != iterations)):
            raise RuntimeError(
                f"{task.name}: target {task.first + i}: the batch and the one-target "
                f"solve disagree ({b.status[i]} against {status[i]})"
            )
        status, iterations, reached = b.status, b.iterations, b.reached
        pos, nerr, worst = b.position_error_m, b.normal_error_rad, b.worst_margin
    out = pd.DataFrame(
        {
            "n_modules": task.n_modules,
            "leg_frames": task.leg_frames,
            "solver": task.solver,
            "eps_mm": float(task.eps_mm),
            "start": task.start,
            "target_id": g.target_id.to_numpy(),
            "azimuth_deg": g.azimuth_deg.to_numpy(),
            "tilt_deg": g.tilt_deg.to_numpy(),
            "target_r_m": g.target_r_m.to_numpy(),
            "target_z_m": g.target_z_m.to_numpy(),
            "status": np.asarray(status, dtype=str),
            "converged": np.asarray(status, dtype=str) == "converged",
            "reached": reached,
            "iterations": np.asarray(iterations, dtype=np.int64),
            "position_error_m": pos,
            "normal_error_rad": nerr,
            "worst_margin": worst,
            "time_s": times,
        }
    )
    return out[list(COLUMNS)]


# ---------------------------------------------------------------------- the dataset
def dataset_dir(spec: SweepSpec, data_dir) -> Path:
    """The folder of ``spec``'s partitions under ``data_dir``."""
    return Path(data_dir) / spec.key()


def partition_path(folder: Path, task: Task) -> Path:
    return folder / f"part-{task.name}.parquet"


def write_partition(df: pd.DataFrame, path: Path) -> None:
    """Write one partition atomically: a killed sweep leaves no half-written partition."""
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def read_dataset(spec: SweepSpec, data_dir) -> pd.DataFrame:
    """Every partition of ``spec`` under ``data_dir``, as one frame sorted by its key
    (``SweepError`` if a task's partition is missing)."""
    folder = dataset_dir(spec, data_dir)
    paths = [partition_path(folder, t) for t in spec.tasks()]
    missing = [p.name for p in paths if not p.exists()]
    if missing:
        raise SweepError(f"{folder}: {len(missing)} partitions missing, e.g. {missing[0]}")
    df = pd.concat([pd.read_parquet(p) for p in paths], ignore_index=True)
    return df.sort_values(list(KEY), kind="stable", ignore_index=True)


# ---------------------------------------------------------------------- running
@dataclass
class SweepRun:
    """What one call of :func:`run_sweep` did.

    Attributes:
        folder: The dataset's folder.
        n_tasks: Tasks in the spec. n_run: Tasks run by this call (the others were
            already written). workers: Workers the tasks ran on (1 in this process).
        wall_s: Wall time from the first task submitted to the last partition written [s].
        start_s: Time to start or reach the cluster and warm its workers up
            (:func:`warm_up`) [s].
        compute_s: The tasks' own run times, summed [s].
        dashboard: Dask's dashboard address, when there is one.
        task_seconds: The tasks' run times summed per solver [s] (tasks run now only).
        task_targets: The targets of those tasks, per solver.
    """

    folder: Path
    n_tasks: int
    n_run: int
    workers: int
    wall_s: float
    start_s: float
    compute_s: float
    dashboard: str | None = None
    task_seconds: dict = field(default_factory=dict)
    task_targets: dict = field(default_factory=dict)


def warm_up(spec: SweepSpec) -> None:
    """Load what the spec's tasks use, in this process: each solver's compiled code (or
    IPOPT's NLP) for each robot, by a task of its first target. A sweep runs it on
    every worker before its clock starts, so that its wall time is the tasks' own."""
    for n_modules in spec.modules:
        for model in spec.leg_frames:
            for solver in spec.solvers:
                run_task(Task(spec, int(n_modules), model, solver, spec.eps_mm[0],
                              spec.starts[0], 0, 1))  # fmt: skip


def _timed_task(task: Task) -> tuple[pd.DataFrame, float]:
    start = time.perf_counter()
    df = run_task(task)
    return df, time.perf_counter() - start


def _local_cluster(workers: int):
    from distributed import LocalCluster  # noqa: PLC0415

    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",  # a free port: never collides with another cluster's
        silence_logs=logging.ERROR,
    )


def _scheduler_has_bokeh() -> bool:  # runs on the scheduler
    import importlib.util  # noqa: PLC0415

    return importlib.util.find_spec("bokeh") is not None


def connect(scheduler: str | None, workers: int | None):
    """A Dask client: on a new :class:`~distributed.LocalCluster` of ``workers`` processes
    (``scheduler`` None; every core if ``workers`` is None) or on the scheduler at
    ``scheduler``. Returns (client, cluster or None); ``SweepError`` if it cannot."""
    from distributed import Client  # noqa: PLC0415

    if scheduler is None:
        from hretr_bench.problem import available_cores  # noqa: PLC0415

        cluster = _local_cluster(workers or available_cores())
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s"), None
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


def check_writable(folder: Path) -> None:
    """``SweepError`` unless ``folder`` can be made and written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise SweepError(f"cannot write to {folder}: {exc.strerror or exc}") from None


def run_sweep(
    spec: SweepSpec,
    data_dir,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
    on_start: Callable[[int, str | None], None] | None = None,
    fresh: bool = False,
) -> SweepRun:
    """Run every task of ``spec`` that has no partition under ``data_dir`` yet.

    Args:
        spec: The sweep.
        data_dir: Where datasets live; this spec's is ``data_dir/<spec.key()>``.
        scheduler: None for an embedded ``LocalCluster`` of ``workers`` processes (one
            thread each; default every core), ``"serial"`` for this process alone, or a
            Dask scheduler's address.
        progress: Called with each task's name as its partition is written.
        on_start: Called once with the number of tasks to run and the dashboard address
            (None without one), before the first is submitted.
        fresh: Run every task, even those already written (each partition is replaced
            when its task finishes, so an interrupted fresh run keeps the rest).

    Everything that can fail before the work (the folder, the scheduler) fails first, as
    :class:`SweepError`; nothing already written is removed.
    """
    folder = dataset_dir(spec, data_dir)
    check_writable(Path(data_dir))
    start = time.perf_counter()
    client = cluster = None
    try:
        if scheduler == "serial":
            n_workers, dashboard = 1, None
            warm_up(spec)
        else:
            client, cluster = connect(scheduler, workers)
            n_workers, dashboard = _ready(client, spec, scheduler)
        start_s = time.perf_counter() - start
        folder.mkdir(exist_ok=True)
        (folder / "spec.json").write_text(
            json.dumps({"spec": spec.as_dict(), "source": source_id()}, indent=1) + "\n"
        )
        tasks = spec.tasks()
        todo = [t for t in tasks if fresh or not partition_path(folder, t).exists()]
        if on_start is not None:
            on_start(len(todo), dashboard)
        seconds_by = dict.fromkeys(spec.solvers, 0.0)
        targets_by = dict.fromkeys(spec.solvers, 0)

        def done(task: Task, df: pd.DataFrame, seconds: float) -> None:
            write_partition(df, partition_path(folder, task))
            seconds_by[task.solver] += seconds
            targets_by[task.solver] += len(df)
            if progress is not None:
                progress(f"{task.solver} {task.leg_frames} {task.first}")

        wall = time.perf_counter()
        if client is None:
            for task in todo:
                done(task, *_timed_task(task))
        else:
            from distributed import as_completed  # noqa: PLC0415

            futures = {
                client.submit(_timed_task, t, key=f"hretr-sweep-{spec.key()}-{t.name}"): t
                for t in todo
            }
            for future in as_completed(futures):
                done(futures[future], *future.result())
                future.release()
        wall_s = time.perf_counter() - wall
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()
    compute = sum(seconds_by.values())
    return SweepRun(
        folder, len(tasks), len(todo), n_workers, wall_s, start_s, compute, dashboard,
        seconds_by, targets_by,
    )  # fmt: skip


def _ready(client, spec: SweepSpec, scheduler: str | None) -> tuple[int, str | None]:
    """Check that the cluster can run the sweep and warm its workers up; returns (workers,
    dashboard address or None). ``SweepError`` for a cluster without workers, or whose
    workers cannot run a task (this package missing there, say)."""
    where = "the embedded cluster" if scheduler is None else f"the scheduler at {scheduler}"
    n_workers = len(client.scheduler_info().get("workers", {}))
    if n_workers == 0:
        raise SweepError(f"{where} has no workers: start some with `dask worker ADDRESS`")
    try:
        client.run(warm_up, spec)  # on every worker at once
    except Exception as exc:  # noqa: BLE001 - whatever a worker raised, named
        raise SweepError(
            f"the workers of {where} cannot run the sweep ({type(exc).__name__}: {exc}); "
            "each needs hretr-bench installed, the same version as here"
        ) from None
    dashboard = client.dashboard_link if _has_dashboard(client) else None
    return n_workers, dashboard


def _has_dashboard(client) -> bool:
    """Whether the scheduler serves Dask's dashboard pages (its HTTP server needs bokeh)."""
    try:
        served = "dashboard" in client.scheduler_info().get("services", {})
        return served and bool(client.run_on_scheduler(_scheduler_has_bokeh))
    except Exception:  # noqa: BLE001 - an old or restricted scheduler: no address shown
        return False
