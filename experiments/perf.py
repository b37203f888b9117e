"""Performance report: every solver on the same targets, warm-up excluded.

Measures, on this machine: the Table III solve at 0.1 mm (the paper's 0.145 s), the
random-target set per solver (median and p95 per ``solve`` call, and the solver call alone
without the framework's judging), IPOPT's one-off build, batch throughput of the compiled
FABRIK, trajectory 1 as a whole (the paper's Table IV), the margin polish and
``solutions()`` (k answers from many starts, per target), and the distance core against
coal (``distance_core.csv``). Written to ``perf.csv`` and ``perf.md``; numbers go here,
never into tests.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pandas as pd

from hretr_bench import paper, solvers
from hretr_bench.api import solve, solve_batch
from hretr_bench.experiments import distance_core
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.problem import Problem, available_cores
from hretr_bench.redundancy import solutions
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.targets import circle_path, nearby_starts, random_targets

TITLE = "Performance"
FLOAT_FORMAT = "%.6g"


def timing_runs() -> list[tuple[str, str, dict]]:
    """(run label, solver, options) of every timed run: each solver of ours (the
    registry's, in its order) with its timing options, each of its declared variants as
    ``<name>-<variant>`` (FABRIK's NumPy reference, IPOPT's JIT and paired rows), and the
    margin polish as ``<name>-polish`` for those that take it."""
    runs = []
    for name in solvers.ours():
        declared = solvers.declaration(name)
        base = dict(declared.timing_options)
        runs.append((name, name, base))
        runs += [(f"{name}-{v}", name, base | dict(o)) for v, o in declared.variants.items()]
        if "polish" in declared.takes:
            runs.append((f"{name}-polish", name, base | {"polish": "margin"}))
    return runs


# Runs timed on fewer samples (a plain NumPy loop), and runs left off the path (too slow, or
# the same solver's numbers): the reference, and IPOPT with its functions compiled.
FEW_SAMPLES = ("fabrik-reference",)
OFF_THE_PATH = ("fabrik-reference", "ipopt-jit")
# solutions(): k distinct answers from a number of seeded starts, per target
SOLUTIONS_K, SOLUTIONS_STARTS = 8, 32


def _times(fn, repeats: int) -> np.ndarray:
    fn()  # warm-up (compilation, caches)
    out = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - start
    return out


def _process_times(repeats: int) -> np.ndarray:
    """Wall times of ``hretr-bench solve --target 0.4 0.4 0.9`` as a fresh process (numba's
    cache warm: the first run fills it)."""
    argv = [sys.executable, "-m", "hretr_bench.cli", "solve", "--target", "0.4", "0.4", "0.9"]
    subprocess.run(argv, capture_output=True, check=False)
    out = np.empty(max(repeats, 1))
    for i in range(out.size):
        start = time.perf_counter()
        subprocess.run(argv, capture_output=True, check=False)
        out[i] = time.perf_counter() - start
    return out


_FIRST_SOLVE = (
    "import json, time\n"
    "start = time.perf_counter()\n"
    "from hretr_bench import Robot, Target, paper, solve\n"
    "imported = time.perf_counter()\n"
    "robot = Robot.paper()\n"
    "solve(robot, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL), tol=1e-4, **OPTIONS)\n"
    "print(json.dumps([imported - start, time.perf_counter() - imported]))\n"
)


def _first_solve_times(repeats: int, options: dict) -> tuple[np.ndarray, np.ndarray]:
    """A newcomer's first minute, each in a fresh process (numba's cache warm): the time
    of ``from hretr_bench import Robot, Target, paper, solve``, and of building the robot
    and the first ``solve()`` of Table III after it, with ``options``."""
    code = _FIRST_SOLVE.replace("OPTIONS", repr(options))
    subprocess.run([sys.executable, "-c", code], capture_output=True, check=True)  # caches
    times = np.empty((max(repeats, 1), 2))
    for i in range(times.shape[0]):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True)
        times[i] = json.loads(out.stdout)
    return times[:, 0], times[:, 1]


def _ran(label: str, res) -> str:
    """The label of what ran: ``ipopt-jit`` becomes ``ipopt-vm`` where the JIT fell back."""
    if label == "ipopt-jit" and not res.info.get("jit", False):
        return "ipopt-vm"
    return label


def steps(**_) -> int:
    return 1


def run(
    n_targets: int = 200,
    seed: int = 6,
    repeats: int = 50,
    batch_targets: int = 20000,
    trajectory_repeats: int = 3,
    trajectory_points: int = 60,
    process_repeats: int = 5,
    distance_pairs: int = 100_000,
    distance_configs: int = 500,
    tol_m: float = 1e-4,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Time every solver; one row per (case, run) with median and p95 [s]; and the
    distance core against coal (:mod:`hretr_bench.experiments.distance_core`,
    ``distance_pairs`` a pair kind, ``distance_configs`` configurations a family)."""
    robot = Robot.paper() if robot is None else robot
    runs = timing_runs()
    rows = _Rows({label: name for label, name, _ in runs} | {"ipopt-vm": "ipopt"})
    _table3(rows, robot, runs, repeats, tol_m)
    q_true, positions, normals = random_targets(robot, n_targets, seed)
    targets = [Target(p, n) for p, n in zip(positions, normals, strict=True)]
    _random(rows, robot, runs, targets, nearby_starts(robot, q_true, seed=seed + 2), tol_m)
    _solutions(rows, robot, targets, tol_m)
    _peers(rows, robot, targets, tol_m)
    _first_minute(rows, process_repeats)
    fresh = Robot.paper()  # nothing cached: IPOPT's build is timed alone
    r = solve(fresh, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL), solver="ipopt", tol=tol_m)
    rows.add("ipopt build (once)", "ipopt", np.array([r.info["build_time_s"]]))
    _batches(rows, robot, random_targets(robot, batch_targets, seed + 1)[1:], repeats, tol_m)
    _path(rows, robot, runs, circle_path(trajectory_points), trajectory_repeats, tol_m)
    df = pd.DataFrame(rows.rows)
    base = df[df["run"] == "fabrik"].set_index("case")["median_time_s"]
    df["ratio_to_fabrik"] = [
        r.median_time_s / base[r.case] if r.case in base.index else np.nan for r in df.itertuples()
    ]
    core = distance_core.measure(distance_pairs, distance_configs, robot=robot)
    if progress is not None:
        progress()
    return {"perf": df, "distance_core": core}


class _Rows:
    """The perf table's rows: one per (case, run), its median and p95 over the samples."""

    def __init__(self, solver_of: dict) -> None:
        self.solver_of, self.rows = dict(solver_of), []

    def add(self, case: str, label: str, times, **extra) -> None:
        self.rows.append(
            {
                "case": case,
                "run": label,
                "solver": self.solver_of.get(label, label),
                "median_time_s": float(np.median(times)),
                "p95_time_s": float(np.percentile(times, 95)),
                "n_samples": len(times),
                **extra,
            }
        )


def _table3(rows: _Rows, robot, runs, repeats: int, tol_m: float) -> None:
    """The Table III solve: the solver call alone and the whole ``solve()``, per run."""
    table3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    problem = Problem.make(robot, table3, tol_m)
    for label, name, options in runs:
        reps = max(5, repeats // 10) if label in FEW_SAMPLES else repeats
        fn = solvers.get(name).solve
        res = solve(robot, table3, solver=name, tol=tol_m, **options)
        ran, extra = _ran(label, res), {"median_iterations": res.iterations}
        extra["status"] = str(res.status)
        call = _times(lambda fn=fn, o=options: fn(problem, **o), reps)
        rows.add("table3 solver call", ran, call, **extra)
        whole = _times(
            lambda n=name, o=options: solve(robot, table3, solver=n, tol=tol_m, **o), reps
        )
        rows.add("table3 solve()", ran, whole, **extra)


def _random(rows: _Rows, robot, runs, targets, near, tol_m: float) -> None:
    """Every run on the random targets, from the straight start and from nearby ones."""
    n_targets = len(targets)
    for case, starts in (
        ("random targets solve()", [None] * n_targets),
        ("random targets solve(), warm start", near),
    ):
        for label, name, options in runs:
            count = n_targets // 10 if label in FEW_SAMPLES else n_targets
            first = solve(robot, targets[0], solver=name, tol=tol_m, **options)  # warm-up
            times, its, ok = [], [], 0
            for t, q0 in zip(targets[:count], starts[:count], strict=True):
                start = time.perf_counter()
                res = solve(robot, t, solver=name, tol=tol_m, q0=q0, **options)
                times.append(time.perf_counter() - start)
                its.append(res.iterations)
                ok += res.converged
            rows.add(
                case,
                _ran(label, first),
                np.array(times),
                median_iterations=float(np.median(its)),
                success_rate=ok / count,
                # a solve's time over its iterations, the median of the set
                time_per_iteration_s=float(np.median(np.array(times) / np.maximum(its, 1))),
            )


def _solutions(rows: _Rows, robot, targets, tol_m: float) -> None:
    """``solutions()``: k answers to each target from many starts, with the solvers that
    take the margin polish (the fast compiled ones, whose answers it ranks)."""
    case = f"solutions(), k = {SOLUTIONS_K} from {SOLUTIONS_STARTS} starts"
    for name in solvers.select(takes="polish"):

        def many(t, name=name):
            return solutions(robot, t, SOLUTIONS_K, solver=name, starts=SOLUTIONS_STARTS, tol=tol_m)

        many(targets[0])  # warm-up
        times, complete = [], 0
        for t in targets:
            start = time.perf_counter()
            found = many(t)
            times.append(time.perf_counter() - start)
            complete += found.complete
        rows.add(case, name, np.array(times), success_rate=complete / len(targets))


def _peers(rows: _Rows, robot, targets, tol_m: float) -> None:
    """The outside libraries installed here, on the same targets through ``solve()``."""
    for name in solvers.peers():
        solve(robot, targets[0], solver=name, tol=tol_m)
        times, ok = [], 0
        for t in targets:
            start = time.perf_counter()
            res = solve(robot, t, solver=name, tol=tol_m)
            times.append(time.perf_counter() - start)
            ok += res.converged
        rows.add("random targets solve()", name, np.array(times), success_rate=ok / len(targets))


def _first_minute(rows: _Rows, process_repeats: int) -> None:
    """A newcomer's first minute: the command line's solve, the import and the first
    ``solve()``, each a fresh process."""
    rows.add(
        "command line: hretr-bench solve, a process", "fabrik", _process_times(process_repeats)
    )
    for label, options in (("fabrik", {}), ("fabrik-reference", {"backend": "reference"})):
        imported, first = _first_solve_times(process_repeats, options)
        if label == "fabrik":
            rows.add("first minute: import hretr_bench, a process", label, imported)
        rows.add("first minute: the first solve() after import", label, first)


def _batches(rows: _Rows, robot, targets, repeats: int, tol_m: float) -> None:
    """The compiled batch: a small batch against as many ``solve()`` calls, and the
    throughput of a large one, judged and kernel only, with and without the limits, on one
    worker and on every core."""
    bp, bn = targets
    table3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    one_p, one_n = np.array([table3.position]), np.array([table3.normal])
    rows.add(
        "one target: solve_batch of 1", "fabrik",
        _times(lambda: solve_batch(robot, one_p, one_n, tol=tol_m), 10 * repeats),
    )  # fmt: skip
    rows.add(
        "one target: solve()",
        "fabrik",
        _times(lambda: solve(robot, table3, tol=tol_m), 10 * repeats),
    )
    ten = _times(lambda: solve_batch(robot, bp[:10], bn[:10], tol=tol_m), 10 * repeats)
    rows.add("ten targets: solve_batch of 10", "fabrik", ten)
    N = bp.shape[0]
    for workers in sorted({1, available_cores()}):
        solve_batch(robot, bp[:10], bn[:10], tol=tol_m, workers=workers)  # warm-up
        for constraints in (True, False):
            runs, walls = [], []
            for _ in range(3):
                start = time.perf_counter()  # the whole call: the kernel and the judge
                runs.append(
                    solve_batch(robot, bp, bn, tol=tol_m, constraints=constraints, workers=workers)
                )
                walls.append(time.perf_counter() - start)
            kernel_s = np.array([run.time_s for run in runs])
            kind = "" if constraints else ", limits off"
            for case, times in (
                (f"batch judged{kind}, {workers} worker(s)", np.array(walls)),
                (f"batch kernel only{kind}, {workers} worker(s)", kernel_s),
            ):
                rows.add(
                    case,
                    "fabrik",
                    times / N,
                    throughput_per_s=N / float(np.median(times)),
                    time_per_iteration_s=float(np.median(times)) / int(runs[0].iterations.sum()),
                    success_rate=float(runs[0].converged.mean()),
                    median_iterations=float(np.median(runs[0].iterations)),
                    workers=workers,
                )


def _path(rows: _Rows, robot, runs, path, trajectory_repeats: int, tol_m: float) -> None:
    """Trajectory 1 as a whole, warm-started point by point, per run; FABRIK's kernel alone
    on the same path."""
    tp, tn = path
    case = f"trajectory 1 ({tp.shape[0]} points)"
    for label, name, options in runs:
        if label in OFF_THE_PATH:
            continue

        def follow(name=name, options=options):
            q, total = robot.q_home(), 0
            for p, n in zip(tp, tn, strict=True):
                res = solve(robot, Target(p, n), solver=name, tol=tol_m, q0=q, **options)
                q, total = res.q, total + res.iterations
            return total

        its = follow()
        rows.add(case, label, _times(follow, trajectory_repeats), total_iterations=its)
    b = solve_batch(robot, tp, tn, tol=tol_m, chain=True)
    kernel_times = [solve_batch(robot, tp, tn, tol=tol_m, chain=True).time_s for _ in range(50)]
    rows.add(
        f"{case}, kernel only",
        "fabrik",
        np.array(kernel_times),
        total_iterations=int(b.iterations.sum()),
        success_rate=float(b.converged.mean()),
    )


# The goals set for this report (issue table): (case, run) -> (median at most [s], as stated).
TARGETS = {
    ("table3 solver call", "fabrik"): (15e-6, "<= 15 us per call"),
    ("table3 solve()", "fabrik"): (40e-6, "<= 40 us per solve()"),
    ("trajectory 1 (60 points), kernel only", "fabrik"): (2e-3, "<= 2 ms per path"),
    ("random targets solve()", "ipopt"): (5e-3, "<= 5 ms per solve"),
    ("random targets solve(), warm start", "ipopt"): (3e-3, "<= 3 ms per solve"),
    ("random targets solve()", "dls"): (0.25e-3, "<= 0.25 ms per solve"),
    ("command line: hretr-bench solve, a process", "fabrik"): (0.5, "<= 0.5 s"),
    ("first minute: the first solve() after import", "fabrik"): (0.2, "<= 0.2 s"),
    ("first minute: the first solve() after import", "fabrik-reference"): (0.2, "<= 0.2 s"),
    (f"solutions(), k = {SOLUTIONS_K} from {SOLUTIONS_STARTS} starts", "fabrik"): (
        2e-3,
        "<= 2 ms a target",
    ),
}
# Goals relative to FABRIK's median in the same case: (case, run) -> (ratio at most, stated).
RATIO_TARGETS = {
    ("random targets solve()", "fabrik-polish"): (3.0, "<= 3x FABRIK's median"),
}
BATCH_GOAL_PER_S = 200_000  # judged targets/s on every core
EFFICIENCY_GOAL = 0.8


def report(tables: dict, info: dict) -> str:
    df = tables["perf"]
    lines = [markdown_header(TITLE, info)]
    lines += [
        "Wall times from Python on the machine above, warm-up excluded; tolerance 0.1 mm. "
        "`solver call` is the solver function alone; `solve()` adds the framework's "
        "validation and judging (Pinocchio FK of the tip and the compiled worst margin of "
        "`Robot.check`). `batch judged` is the whole `solve_batch` call, `kernel only` its "
        "solver part, on one worker and on every core. `fabrik` is the compiled "
        "kernel, `fabrik-reference` the plain implementation it is tested against. Random "
        "targets start straight, or with `warm start` from a seeded start near the answer "
        "(`targets.nearby_starts`); IPOPT's NLP is built once, in SX, and reused. "
        '`fabrik-polish` and `fabrik-plus-polish` run with `polish="margin"` (null-space '
        "steps that raise the smallest normalised margin after convergence). The "
        "`solutions()` rows are the time per target of `solutions(robot, target, 8, "
        "solver=..., starts=32)`, and their success the share of targets with 8 distinct "
        "answers. The `first minute` rows are fresh processes (numba's cache warm): the "
        "package's import, then the robot and the first Table III `solve()`, compiled or "
        'with FABRIK\'s NumPy reference (`backend="reference"`, which loads no numba); '
        "the command line's single FABRIK solve runs that reference for up to 100 "
        "iterations before it hands a longer solve to the kernel. The "
        "paper's Table III time at 0.1 mm is 0.145 s and its trajectory 1 87.0 s (MATLAB, "
        "i7-7700). Regenerate with `hretr-bench run perf`.",
        "",
        "| case | run | median | p95 | ratio to fabrik | iterations | success | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in df.to_dict("records"):
        note = ""
        if (r["case"], r["run"]) in TARGETS:
            goal, text = TARGETS[(r["case"], r["run"])]
            note = f"goal {text}: {'met' if r['median_time_s'] <= goal else 'not met'}"
        if (r["case"], r["run"]) in RATIO_TARGETS:
            goal, text = RATIO_TARGETS[(r["case"], r["run"])]
            note = f"goal {text}: {'met' if r['ratio_to_fabrik'] <= goal else 'not met'}"
        if not pd.isna(r.get("time_per_iteration_s", np.nan)) and pd.isna(
            r.get("throughput_per_s", np.nan)
        ):
            note = (f"{_fmt(r['time_per_iteration_s'])} per iteration; " + note).rstrip("; ")
        if not pd.isna(r.get("throughput_per_s", np.nan)):
            per_it = r.get("time_per_iteration_s", np.nan)
            note = (
                f"{r['throughput_per_s']:,.0f} targets/s, {per_it * 1e6:.2f} us per iteration; "
                + note
            ).rstrip("; ")
        its = r.get("median_iterations", np.nan)
        if pd.isna(its):
            its = r.get("total_iterations", np.nan)
        its = "" if pd.isna(its) else f"{its:g}"
        rate = r.get("success_rate", np.nan)
        rate = "" if pd.isna(rate) else f"{100 * rate:.1f} %"
        lines.append(
            f"| {r['case']} | {r['run']} | {_fmt(r['median_time_s'])} | {_fmt(r['p95_time_s'])} "
            f"| {r['ratio_to_fabrik']:.2f} | {its} | {rate} | {note} |"
        )
    lines += ["", *_ratios(df), ""]
    if "distance_core" in tables:
        lines += [*distance_core.section(tables["distance_core"]), ""]
    return "\n".join(lines)


def _median(df: pd.DataFrame, case: str, run: str) -> float:
    rows = df[(df["case"] == case) & (df["run"] == run)]
    return float(rows["median_time_s"].iloc[0]) if len(rows) else float("nan")


def _ratios(df: pd.DataFrame) -> list[str]:
    """The ratios that matter, from this run's rows."""
    lines = ["## Ratios, this run", ""]
    case = "random targets solve()"
    fabrik = _median(df, case, "fabrik")
    for other in ("ipopt", "dls", "fabrik-plus", "fabrik-polish", "fabrik-plus-polish"):
        if not ((df["case"] == case) & (df["run"] == other)).any():
            continue
        lines.append(
            f"- {case}: {other} takes {_median(df, case, other) / fabrik:.1f} times FABRIK's "
            "median."
        )
    for new in ("sqp", "dls-qp"):
        for c in (case, "random targets solve(), warm start"):
            rows = df[(df["case"] == c) & (df["run"] == new)]
            if not len(rows):
                continue
            per_it = float(rows["time_per_iteration_s"].iloc[0])
            ipopt = df[(df["case"] == c) & (df["run"] == "ipopt")]["time_per_iteration_s"]
            lines.append(
                f"- {c}: {new} takes {_median(df, c, new) / _median(df, c, 'fabrik'):.1f} times "
                f"FABRIK's median and {_median(df, c, new) / _median(df, c, 'ipopt'):.2f} "
                f"times IPOPT's; {_fmt(per_it)} per iteration (IPOPT "
                f"{_fmt(float(ipopt.iloc[0]))})."
            )
    for compiled in ("ipopt-jit", "ipopt-vm"):  # which one ran, as the run says
        for c in (case, "random targets solve(), warm start"):
            if ((df["case"] == c) & (df["run"] == compiled)).any():
                how = (
                    "its functions compiled by CasADi's JIT"
                    if compiled == "ipopt-jit"
                    else "the JIT asked for, but no C compiler ran it (the SX virtual machine)"
                )
                lines.append(
                    f"- {c}: IPOPT with {how} takes "
                    f"{_median(df, c, compiled) / _median(df, c, 'ipopt'):.2f} times IPOPT's "
                    "median on the virtual machine."
                )
    for c in (case, "random targets solve(), warm start"):
        if ((df["case"] == c) & (df["run"] == "ipopt-paired")).any():
            lines.append(
                f'- {c}: IPOPT with its leg U-joint limits paired (`u_joint_rows="paired"`) '
                f"takes {_median(df, c, 'ipopt-paired') / _median(df, c, 'ipopt'):.2f} times "
                "IPOPT's median with a row for each side."
            )
    call, whole = (
        _median(df, "table3 solver call", "fabrik"),
        _median(df, "table3 solve()", "fabrik"),
    )
    lines.append(
        f"- Table III: the whole `solve()` takes {whole / call:.1f} times the solver call "
        f"({_fmt(whole)} against {_fmt(call)}): validation, Pinocchio FK of the tip and the "
        "compiled worst margin."
    )
    one, alone = (
        _median(df, "one target: solve_batch of 1", "fabrik"),
        _median(df, "one target: solve()", "fabrik"),
    )
    if not np.isnan(one):
        lines.append(
            f"- One target: `solve_batch` of one takes {_fmt(one)} against {_fmt(alone)} for "
            f"`solve()` ({one / alone:.2f} times; goal: no more than one `solve()`: "
            f"{'met' if one <= alone else 'not met'}); ten targets "
            f"{_fmt(_median(df, 'ten targets: solve_batch of 10', 'fabrik'))}."
        )
    batch = df[df["case"].str.match(r"^batch judged, \d+ worker")].sort_values("workers")
    if len(batch):
        one = float(batch["throughput_per_s"].iloc[0])
        for r in batch.itertuples():
            efficiency = r.throughput_per_s / (one * r.workers)
            lines.append(
                f"- Batch, judged: {r.throughput_per_s:,.0f} targets/s on {int(r.workers)} "
                f"worker(s), parallel efficiency {100 * efficiency:.0f} %."
            )
        best = batch.iloc[-1]
        efficiency = best.throughput_per_s / (one * best.workers)
        met = best.throughput_per_s >= BATCH_GOAL_PER_S and efficiency >= EFFICIENCY_GOAL
        lines.append(
            f"- Goal: >= {BATCH_GOAL_PER_S:,} judged targets/s on every core at >= "
            f"{100 * EFFICIENCY_GOAL:.0f} % efficiency: {'met' if met else 'not met'}."
        )
    peers = [r for r in df[df["case"] == case]["run"] if r in solvers.PEERS]
    if peers:
        fastest = min(peers, key=lambda r: _median(df, case, r))
        lines.append(
            f"- The fastest outside library here, `{fastest}`, takes "
            f"{_median(df, case, fastest) / fabrik:.1f} times FABRIK's median through `solve()`."
        )
    else:
        lines.append('- No outside library is installed here (`pip install -e ".[peers]"`).')
    return lines


def _fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} us"
    if seconds < 1:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"
