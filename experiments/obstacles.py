"""Obstacles: every solver among obstacles built tight around a known collision-free answer.

Every target is the tip of a *witness*, an admissible configuration (seeded, every limit
holding) whose every body keeps at least the safety distance from the scene built around it,
so that every target has a collision-free answer. Targets are positions (the end normal
free: the trunk's redundancy is what reaches around). Scene families:

* ``clutter``: tight clutter, 8 spheres of 4-8 cm radius, each 1-5 cm beyond a body of the
  witness (a link or a platform of modules 2-6);
* ``window``: a 2 cm plate across the witness's fourth central link, halfway up it, with a
  square window just wide enough for the witness at 3 cm clearance;
* ``duct``: a bent channel: a 0.5 m plate with such a window across each of the
  witness's links 2-6, each perpendicular to its link, so that the trunk threads five
  windows along its own bend;
* ``path``: tip following through a window (as Tao et al., the paper's [28]): 60 tips of a
  witness path (the joint angles interpolated between two admissible configurations) that
  carries the tip through a plate's window, solved as a path, each point warm-started from
  the last answer and judged with the scene.

Runs: every solver of ours with the scene given (those that take it, ``solvers.select(
takes="scene")``) and with the scene withheld (solved without it, judged with it: the
obstacle-unaware baseline), alone and with ``restarts=8`` (withheld and restarted, that is
sample and reject). Every answer is judged by coal's distances (:mod:`hretr_bench.
collision`). A solver given a new scene builds its rows for it once (an NLP's, dls-qp's):
that build is timed apart (``build_time_s``), not in ``time_s``.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import geometry as geo
from hretr_bench import solvers as registry
from hretr_bench.api import solve, solve_batch
from hretr_bench.collision import CLEARANCE_TOL_M, CollisionModel, bodies, with_scene
from hretr_bench.experiments.plotting import draw_robot, plt, set_equal_3d
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.restarts import restart_starts
from hretr_bench.robot import Robot
from hretr_bench.scene import Obstacle, Scene
from hretr_bench.target import Target
from hretr_bench.targets import random_configurations

TITLE = "Obstacles: reaching around what is in the way"
FAMILIES = ("clutter", "window", "duct", "path")
TOL_M = 1e-4  # 0.1 mm
RESTARTS = 8
WINDOW_CLEARANCE_M = 0.03
PLATE_M = 0.02  # the plates' thickness
PATH_POINTS = 60
MODEL = CollisionModel()
# The NLP solvers: on the first ``slow`` cases of a family (given and withheld), the others
# on all (IPOPT given a duct takes seconds a target: what limits the run's size).
SLOW = ("sqp", "ipopt")


# ------------------------------------------------------------------ the scenes
def _clearance(robot, q, scene) -> float:
    return robot.check(q, scene).closest[1]


def clutter_scene(robot, q, rng, n_spheres: int = 8) -> Scene:
    """8 spheres of radius 4-8 cm, each 1-5 cm beyond a link or platform of modules 2-6 of
    the witness q, redrawn where one comes nearer than the safety distance to any body."""
    P = robot.points_geometric(q)
    normals = robot.platform_normals(q)
    radii = {b.name: b.radius for b in bodies(robot, MODEL)}
    spheres: list[Obstacle] = []
    while len(spheres) < n_spheres:
        k = int(rng.integers(2, robot.n_modules + 1))
        radius, gap = rng.uniform(0.04, 0.08), rng.uniform(0.01, 0.05)
        u = rng.normal(size=3)
        if rng.random() < 0.5:  # beside link k
            axis = P[k] - P[k - 1]
            u -= geo.dot3(u, axis) / geo.dot3(axis, axis) * axis
            base = P[k - 1] + rng.uniform(0.2, 0.8) * axis
            reach = MODEL.link_radius_m
        else:  # beyond platform k's rim, in its plane
            u -= geo.dot3(u, normals[k]) * normals[k]
            base, reach = P[k], radii[f"platform {k}"]
        u /= geo.norm3(u)
        centre = base + (reach + gap + radius) * u
        ball = Obstacle.sphere(radius, centre, name=f"ball{len(spheres)}")
        if _clearance(robot, q, Scene((ball,))) >= MODEL.safety_m + 0.005:
            spheres.append(ball)
    return Scene(tuple(spheres))


def _plate_with_window(centre, frame, half_width: float, name: str, size: float = 1.5):
    """A square plate of side ``size`` (its normal frame[:, 2]) with a square window of
    half-width ``half_width`` about ``centre``: four boxes."""
    w, s = half_width, size / 2
    side = s - w
    out = []
    for j, (dx, dy, sx, sy) in enumerate(
        ((w + side / 2, 0.0, side, 2 * s), (-(w + side / 2), 0.0, side, 2 * s),
         (0.0, w + side / 2, 2 * w, side), (0.0, -(w + side / 2), 2 * w, side))
    ):  # fmt: skip
        position = centre + dx * frame[:, 0] + dy * frame[:, 1]
        out.append(Obstacle.box([sx, sy, PLATE_M], position, frame, name=f"{name}.{j}"))
    return out


def _fitted_window(robot, witnesses, centre, frame, name: str, clearance: float, size=1.5):
    """The plate of :func:`_plate_with_window` (side ``size``, or 0.2 m beyond its window)
    whose window is the narrowest (to 1 mm) that keeps every witness ``clearance`` from
    it."""
    low, high = 0.0, 0.6

    def plate(w):
        return _plate_with_window(centre, frame, w, name, max(size, 2 * w + 0.2))

    for _ in range(10):
        mid = 0.5 * (low + high)
        if min(_clearance(robot, q, Scene(tuple(plate(mid)))) for q in witnesses) >= clearance:
            high = mid
        else:
            low = mid
    return plate(high)


def _link_frame(P, k):
    """A frame whose z axis is link k's direction, centred halfway up it."""
    axis = (P[k] - P[k - 1]) / geo.norm3(P[k] - P[k - 1])
    x = geo.cross3(axis, [0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0])
    x /= geo.norm3(x)
    return 0.5 * (P[k] + P[k - 1]), np.stack([x, geo.cross3(axis, x), axis], axis=1)


def window_scene(robot, q) -> Scene:
    """A horizontal plate halfway up the witness's fourth link, its window fitted to it."""
    P = robot.points_geometric(q)
    centre = 0.5 * (P[3] + P[4])
    return Scene(tuple(_fitted_window(robot, [q], centre, np.eye(3), "plate", WINDOW_CLEARANCE_M)))


def duct_scene(robot, q) -> Scene:
    """Plates with fitted windows across links 2-6, each perpendicular to its link."""
    P = robot.points_geometric(q)
    out = []
    for k in range(2, robot.n_modules + 1):
        centre, frame = _link_frame(P, k)
        out += _fitted_window(robot, [q], centre, frame, f"ring{k}", WINDOW_CLEARANCE_M, 0.5)
    return Scene(tuple(out))


def witness_path(robot, rng, n_points: int = PATH_POINTS) -> np.ndarray:
    """n admissible configurations along the straight line in joint space between two
    seeded admissible ones, every point admissible (redrawn until so)."""
    while True:
        a, b = random_configurations(robot, 2, int(rng.integers(2**31)))
        t = np.linspace(0.0, 1.0, n_points)[:, None]
        Q = (1 - t) * a + t * b
        tips = np.array([robot.end_position(q) for q in Q])
        rise = tips[-1, 2] - tips[0, 2]
        if abs(rise) > 0.15 and all(robot.check(q).ok for q in Q):
            return Q if rise > 0 else Q[::-1]


def path_scene(robot, Q) -> Scene:
    """A horizontal plate at the height the witness path's tip crosses halfway, its window
    fitted to every point of the path."""
    tips = np.array([robot.end_position(q) for q in Q])
    z = 0.5 * (tips[0, 2] + tips[-1, 2])
    i = int(np.argmin(np.abs(tips[:, 2] - z)))
    centre = np.array([tips[i, 0], tips[i, 1], z])
    return Scene(tuple(_fitted_window(robot, Q, centre, np.eye(3), "plate", WINDOW_CLEARANCE_M)))


def cases(
    robot, family: str, n_targets: int, seed: int, path_points: int = PATH_POINTS
) -> list[tuple[np.ndarray, Scene]]:
    """``n_targets`` (witness, scene) pairs of a family (for ``path``: (path, scene))."""
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    if family == "path":
        out = []
        for _ in range(n_targets):
            Q = witness_path(robot, rng, path_points)
            out.append((Q, path_scene(robot, Q)))
        return out
    witnesses = random_configurations(robot, n_targets, int(rng.integers(2**31)))
    if family == "clutter":
        return [(q, clutter_scene(robot, q, rng)) for q in witnesses]
    build = window_scene if family == "window" else duct_scene
    return [(q, build(robot, q)) for q in witnesses]


# ------------------------------------------------------------------ the runs
def runs() -> list[tuple[str, bool]]:
    """(solver, scene given) in the registry's order: each solver withheld, and given the
    scene where it takes it."""
    aware = set(registry.select(takes="scene"))
    out = []
    for name in registry.ours():
        if name in aware:
            out.append((name, True))
        out.append((name, False))
    return out


def steps(n_targets: int = 200, n_paths: int = 2, families=FAMILIES, slow: int = 60, **_) -> int:
    """The progress steps of :func:`run`: one a target (a path) of each run."""
    total = 0
    for family in families:
        count = n_paths if family == "path" else n_targets
        for solver, _ in runs():
            total += min(count, slow) if solver in SLOW else count
    return total


def _row(family, case, solver, given, restarts, result, robot, scene, build_s) -> dict:
    closest = robot.check(result.q, scene).closest[1]
    return {
        "family": family,
        "target_id": case,
        "solver": solver,
        "scene_given": given,
        "restarts": restarts,
        "converged": result.converged,
        "reached": result.reached,
        "status": str(result.status),
        "iterations": result.iterations,
        "time_s": result.time_s,
        "build_time_s": build_s,
        "clearance_m": closest,
        "n_obstacles": len(scene),
        **{f"q{j}": v for j, v in enumerate(result.q)},
    }


def _solve_target(robot, family, case, q, scene, solver, given, progress):
    target = Target(robot.end_position(q))
    judged = with_scene(robot, scene)
    build_s = 0.0
    if given and solver in registry.select(takes="scene"):
        # what a solver builds for a scene (IPOPT's NLP, once per scene structure, from a
        # cold start and a warm one; the distance core's arrays; coal's world), built by
        # a call of one iteration from each kind of start: timed apart
        start = time.perf_counter()
        solve(judged, target, solver=solver, tol=TOL_M, max_iter=1)
        solve(judged, target, solver=solver, tol=TOL_M, max_iter=1, q0=restart_starts(judged, 1)[0])
        build_s = time.perf_counter() - start
    rows = []
    first = solve(robot, target, solver=solver, tol=TOL_M, scene=scene, withhold_scene=not given)
    rows.append(_row(family, case, solver, given, 0, first, robot, scene, build_s))
    again = solve(
        robot, target, solver=solver, tol=TOL_M, scene=scene, withhold_scene=not given,
        restarts=RESTARTS,
    )  # fmt: skip
    rows.append(_row(family, case, solver, given, RESTARTS, again, robot, scene, build_s))
    if progress is not None:
        progress()
    return rows


def _solve_path(robot, case, Q, scene, solver, given, progress):
    tips = np.array([robot.end_position(q) for q in Q])
    rows = []
    for restarts in (0, RESTARTS):
        batch = solve_batch(
            robot, tips, tol=TOL_M, chain=True, solver=solver, scene=scene,
            withhold_scene=not given, restarts=restarts, q0=Q[0],
        )  # fmt: skip
        steps_rad = np.abs(np.diff(np.vstack([Q[0], batch.q]), axis=0)).max(axis=1)
        for i in range(len(tips)):
            rows.append(
                {
                    "family": "path",
                    "target_id": case,
                    "point": i,
                    "solver": solver,
                    "scene_given": given,
                    "restarts": restarts,
                    "converged": bool(batch.converged[i]),
                    "status": str(batch.status[i]),
                    "iterations": int(batch.iterations[i]),
                    "clearance_m": robot.check(batch.q[i], scene).closest[1],
                    "joint_step_rad": float(steps_rad[i]),
                    "n_obstacles": len(scene),
                    "time_s": batch.time_s / len(tips),  # the path's, a point
                }
            )
    if progress is not None:
        progress()
    return rows


def _warm_up(robot) -> None:
    """One free-space solve of every solver, so that no run times a first call's loading
    of compiled code."""
    Q = random_configurations(robot, 2, 0)
    tips = np.array([robot.end_position(q) for q in Q])
    for solver, _ in runs():
        solve(robot, Target(tips[0]), solver=solver, tol=TOL_M)
        solve_batch(robot, tips, tol=TOL_M, chain=True, solver=solver, q0=Q[0])


def _solve_chunk(task) -> tuple[list, list]:
    """One task of :func:`run`: a run (solver, scene given) on a family's cases, rows of
    targets and of path points (on the robot given, or the paper's)."""
    family, solver, given, made, first, robot = task
    robot = Robot.paper() if robot is None else robot
    rows, path_rows = [], []
    for offset, (q, scene) in enumerate(made):
        case = first + offset
        if family == "path":
            path_rows += _solve_path(robot, case, q, scene, solver, given, None)
        else:
            rows += _solve_target(robot, family, case, q, scene, solver, given, None)
    return rows, path_rows


def _worker_start() -> None:
    """A worker process's start: the compiled code loaded and every solver called once, so
    that no timed call pays for it."""
    _warm_up(Robot.paper())


CHUNK = 10  # targets (or paths) a task of the pool


def run(
    n_targets: int = 200,
    n_paths: int = 2,
    path_points: int = PATH_POINTS,
    families=FAMILIES,
    slow: int = 60,
    seed: int = 11,
    robot: Robot | None = None,
    workers: int | None = None,
    progress=None,
) -> dict:
    """Every run on every family's cases (``n_paths`` paths of ``path_points`` points); the
    NLP solvers (:data:`SLOW`) on the first ``slow`` cases of each family only (the tables
    give every run's count). The targets are solved in chunks of :data:`CHUNK` on
    ``workers`` processes (every core by default; each target solved alone, timed on one
    core, its answer the same whatever the workers; a custom ``robot`` is solved here)."""
    from hretr_bench.problem import available_cores  # noqa: PLC0415

    made = {
        family: cases(
            robot or Robot.paper(), family, n_paths if family == "path" else n_targets, seed,
            path_points,
        )
        for family in families
    }  # fmt: skip
    tasks = []
    for family in families:
        for solver, given in runs():
            count = len(made[family]) if solver not in SLOW else min(len(made[family]), slow)
            for first in range(0, count, CHUNK):
                chunk = made[family][first : min(first + CHUNK, count)]
                tasks.append((family, solver, given, chunk, first, robot))
    workers = available_cores() if workers is None else workers
    with contextlib.ExitStack() as stack:
        if workers <= 1 or robot is not None:
            _warm_up(robot or Robot.paper())
            outs = map(_solve_chunk, tasks)
        else:
            context = multiprocessing.get_context("spawn")  # not fork: numba's threads
            pool = stack.enter_context(
                ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_start)
            )
            outs = pool.map(_solve_chunk, tasks)
        rows, path_rows = [], []
        for task, (r, p) in zip(tasks, outs, strict=True):
            rows += r
            path_rows += p
            if progress is not None:
                for _ in task[3]:
                    progress()
    df, path = pd.DataFrame(rows), pd.DataFrame(path_rows)
    for frame in (df, path):
        if len(frame):
            frame.insert(0, "seed", seed)
    parts = [summary(frame) for frame in (df, path) if len(frame)]
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    return {"obstacles": df, "obstacles_path": path, "obstacles_summary": table}


# ------------------------------------------------------------------ tables, report, figures
def summary(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (family, solver, scene given, restarts): success, the collision-free
    share, times, the smallest clearance (of every answer, and of the converged ones), and
    the false successes: answers called converged whose clearance is below the safety
    distance (by more than coal's round-off, the clearance's tolerance)."""
    rows = []
    clear_at = MODEL.safety_m - CLEARANCE_TOL_M
    for (family, solver, given, restarts), g in df.groupby(
        ["family", "solver", "scene_given", "restarts"], sort=False
    ):
        ok = g[g["converged"]]
        rows.append(
            {
                "family": family,
                "solver": solver,
                "scene_given": bool(given),
                "restarts": int(restarts),
                "n_targets": len(g),
                "success_rate": float(g["converged"].mean()),
                "collision_free_rate": float((g["clearance_m"] >= clear_at).mean()),
                "median_time_s": float(g["time_s"].median()),
                "p95_time_s": float(g["time_s"].quantile(0.95)),
                "median_build_time_s": float(g["build_time_s"].median())
                if "build_time_s" in g
                else np.nan,
                "min_clearance_m": float(g["clearance_m"].min()),
                "min_converged_clearance_m": float(ok["clearance_m"].min()) if len(ok) else np.nan,
                "n_false_success": int((ok["clearance_m"] < clear_at).sum()),
                "max_joint_step_rad": float(g["joint_step_rad"].max())
                if "joint_step_rad" in g
                else np.nan,
            }
        )
    return pd.DataFrame(rows)


def report(tables: dict, info: dict) -> str:
    table = tables["obstacles_summary"]
    lines = [
        markdown_header(TITLE, info),
        "Every target the tip of a witness configuration (every limit holding, every body at "
        f"least the safety distance {MODEL.safety_m * 1e3:g} mm from the scene built around "
        f"it); position targets, tolerance {TOL_M * 1e3:g} mm, from the straight start. "
        "`given`: the solver is given the scene; `withheld`: solved without it, judged with "
        f"it (with {RESTARTS} restarts, sample and reject). Converged: reached, every limit "
        "holding, every clearance at least the safety distance, by coal. Times are the "
        "solver's, a scene's one-off build of rows apart. Regenerate with "
        "`hretr-bench run obstacles`.",
        "",
        "| family | solver | scene | restarts | targets | converged | collision-free | "
        "median [ms] | p95 [ms] | smallest clearance [mm] | converged, smallest [mm] | "
        "largest joint step [rad] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        step = "" if np.isnan(r.max_joint_step_rad) else f"{r.max_joint_step_rad:.3f}"
        least = r.min_converged_clearance_m
        conv = "" if np.isnan(least) else f"{least * 1e3:.2f}"
        lines.append(
            f"| {r.family} | {r.solver} | {'given' if r.scene_given else 'withheld'} | "
            f"{r.restarts} | {r.n_targets} | {100 * r.success_rate:.1f} % | "
            f"{100 * r.collision_free_rate:.1f} % | {r.median_time_s * 1e3:.2f} | "
            f"{r.p95_time_s * 1e3:.2f} | {r.min_clearance_m * 1e3:.2f} | {conv} | {step} |"
        )
    lines += false_successes(table)
    return "\n".join(lines)


def false_successes(table: pd.DataFrame) -> list[str]:
    """A report's last lines: how many answers of a summary (:func:`summary`) were judged
    converged with a clearance below the safety distance."""
    if not len(table):
        return [""]
    false = int(table["n_false_success"].sum())
    return [
        "",
        f"Answers judged converged whose clearance is below the safety distance: {false}.",
        "",
    ]


def figures(tables: dict, out_dir: Path) -> list[Path]:
    table = tables.get("obstacles_summary")
    if table is None or not len(table):
        return []
    return [front(table, out_dir / "obstacles_front.png"), pictures(tables, out_dir)]


def front(table: pd.DataFrame, path: Path) -> Path:
    """Success against median time, one panel a family, one point a run."""
    families = list(dict.fromkeys(table["family"]))
    fig, axes = plt.subplots(1, len(families), figsize=(4.2 * len(families), 3.8), squeeze=False)
    solvers = list(dict.fromkeys(table["solver"]))
    for ax, family in zip(axes[0], families, strict=True):
        for r in table[table["family"] == family].itertuples():
            colour = f"C{solvers.index(r.solver)}"
            marker = (
                ("o" if r.scene_given else "x")
                if r.restarts == 0
                else ("s" if r.scene_given else "+")
            )
            ax.semilogx(r.median_time_s * 1e3, 100 * r.success_rate, marker, color=colour, ms=6)
        ax.set_title(family)
        ax.set_xlabel("median time [ms]")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("converged [%]")
    handles = [
        plt.Line2D([], [], color=f"C{k}", marker="o", ls="", label=s) for k, s in enumerate(solvers)
    ]
    handles += [
        plt.Line2D([], [], color="k", marker=m, ls="", label=lab)
        for m, lab in (("o", "given, alone"), ("s", f"given, {RESTARTS} restarts"),
                       ("x", "withheld, alone"), ("+", f"withheld, {RESTARTS} restarts"))
    ]  # fmt: skip
    axes[0][-1].legend(handles=handles, fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _draw_obstacle(ax, obstacle: Obstacle) -> None:
    if obstacle.kind == "sphere":
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
        r, c = obstacle.size[0], obstacle.position
        ax.plot_wireframe(c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v),
                          c[2] + r * np.cos(v), color="0.5", lw=0.4)  # fmt: skip
    elif obstacle.kind == "box":
        half = np.array(obstacle.size) / 2
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        world = obstacle.position + geo.matmul(corners * half, obstacle.rotation.T)
        for i in range(8):
            for j in range(i + 1, 8):
                if np.sum(corners[i] != corners[j]) == 1:
                    ax.plot(*world[[i, j]].T, color="0.5", lw=0.5)


def pictures(tables: dict, out_dir: Path) -> Path:
    """The first target of each family: one panel a solver (given the scene where it takes
    it, with restarts), the trunk and the obstacles."""
    df = tables["obstacles"]
    robot = Robot.paper()
    families = [f for f in FAMILIES if f in set(df["family"])]
    names = list(dict.fromkeys(df["solver"]))
    fig = plt.figure(figsize=(3.0 * len(names), 3.6 * len(families)))
    seed = int(df["seed"].iloc[0])
    points = (
        int(tables["obstacles_path"]["point"].max()) + 1
        if len(tables["obstacles_path"])
        else PATH_POINTS
    )
    made = {f: cases(robot, f, 1, seed, points)[0] for f in families}
    for i, family in enumerate(families):
        q_w, scene = made[family]
        for j, solver in enumerate(names):
            g = df[(df["family"] == family) & (df["solver"] == solver) & (df["target_id"] == 0)]
            g = g[g["restarts"] == RESTARTS].sort_values("scene_given", ascending=False)
            ax = fig.add_subplot(len(families), len(names), i * len(names) + j + 1, projection="3d")
            if len(g):
                r = g.iloc[0]
                q = np.array([r[f"q{k}"] for k in range(robot.nq)])
                draw_robot(ax, robot, q, link_color="tab:red" if r["converged"] else "k")
                ax.set_title(f"{family}: {solver}\n{r['status']}", fontsize=8)
            for obstacle in scene:
                _draw_obstacle(ax, obstacle)
            set_equal_3d(
                ax, np.vstack([robot.points_geometric(q_w), [[0.5, 0.5, 1.2], [-0.5, -0.5, 0]]])
            )
            ax.tick_params(labelsize=5)
    fig.tight_layout()
    path = out_dir / "obstacles_scenes.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
