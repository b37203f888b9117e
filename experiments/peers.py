"""The libraries users would pick instead: outside IK solvers beside ours, judged alike.

Every solver -- ours and each installed peer (``solvers.peers()``) -- gets the same seeded
random reachable targets (FK of admissible configurations, with their end normals) from the
straight start, and the paper's Table III target. Each answer is judged by the shared FK
and ``Robot.check``: ``reached`` means tip and normal within tolerance, ``converged`` that
every mechanism limit holds as well. The peers know only what the URDF says of the limits
(the joint box); the report says what each was told. Peers that are not installed are
listed with their install line.

Each peer also runs driven directly, as its documentation drives it (:data:`DIRECT`), on
the same random targets with the same information (a library that takes a full pose gets
the straight start's end frame turned onto the normal, as its adapter), so that what the
adapter adds, in reach and in time, is measured in the same run. placo's direct time is the
solve in its own process (:mod:`solvers.placo_runner`), without the pipe. A peer whose run
fails (a runner that breaks) writes no row; the report says why.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from hretr_bench import geometry as geo
from hretr_bench import paper, solvers
from hretr_bench.api import solve
from hretr_bench.experiments.plotting import plt
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.problem import Problem, default_normal_tol
from hretr_bench.result import SolverOutput, Status, judge
from hretr_bench.robot import Robot
from hretr_bench.solvers import PeerRunnerError, _peer
from hretr_bench.target import Target
from hretr_bench.targets import random_targets

TITLE = "Peers: outside IK libraries on the same robot, judged by the same model"
TOL_M = 1e-6
SEED = 7
# What each peer is told and what it cannot know, for the report.
TOLD = {
    "pink": "5-D: FrameTask, position cost 1, orientation cost [1, 1, 0] in the end frame; "
    "QP per step (daqp), the URDF's joint box; up to max_iter steps",
    "pink-limits": "as `pink`, plus every mechanism limit (cone, leg strokes, leg U and "
    "spherical joints) as a pink limit linearised each step by finite differences",
    "ikpy": "5-D: orientation_mode='Z' (end z axis along the normal); scipy least squares "
    "within the URDF's joint box",
    "trac-ik": "6-D pose: the normal with the start's end frame turned onto it (a reachable "
    "spin); epsilon = the tolerance, 5 ms timeout with TRAC-IK's own restarts",
    "rtb": "5-D: ik_LM with mask [1, 1, 1, 1, 1, 0] after turning the world so that the "
    "normal is world z; tol = tol^2 / 2 on its E; 4 searches (its own restarts)",
    "pybullet": "6-D pose as for TRAC-IK; calculateInverseKinematics (DLS), "
    "residualThreshold = the tolerance, maxNumIterations 5000, then up to 3 calls aimed at "
    "the spin the last answer has",
    "placo": "5-D: soft position task and soft axis-align task (end z onto the normal), the "
    "URDF's joint limits, fixed base; solve(True) steps up to max_iter, in a Python of its "
    "own (HRETR_PLACO_PYTHON) over a pipe",
}
# What each direct call is, for the report.
DIRECT_TOLD = {
    "pink": "pink.Configuration, the same FrameTask, solve_ik (daqp) and integrate_inplace "
    "until task.compute_error is within tolerance",
    "pink-limits": "",
    "ikpy": "chain.inverse_kinematics(target, normal, orientation_mode='Z')",
    "trac-ik": "TracIK(...).ik(position, rotation, seed)",
    "rtb": "ik_LM on the ETS turned so that the normal is world z, its own default "
    "searches (slimit)",
    "pybullet": "one calculateInverseKinematics call, maxNumIterations 5000",
    "placo": "the runner's own solve time, without the pipe",
}
FULL = "the mechanism's bend cone, leg strokes, leg U joints and spherical joints"


def _full_pose(robot, normal) -> np.ndarray:
    """The rotation a full-pose library is given: the straight start's end frame turned
    onto the normal (what its adapter gives it)."""
    return geo.align_z(_peer.end_rotation(robot, robot.q_home()), np.asarray(normal, dtype=float))


def _timed(call):
    start = time.perf_counter()
    q = call()
    return np.asarray(q, dtype=float), time.perf_counter() - start


def _direct_pink(robot, positions, normals, tol_m, normal_tol, max_iter):
    import pink  # noqa: PLC0415 - an optional extra
    import pinocchio as pin  # noqa: PLC0415
    from pink.tasks import FrameTask  # noqa: PLC0415

    model = pin.buildModelFromUrdf(str(_peer.urdf_path(robot)))
    data = model.createData()
    for p, n in zip(positions, normals, strict=True):

        def call(p=p, n=n):
            task = FrameTask(_peer.END_FRAME, position_cost=1.0, orientation_cost=[1.0, 1.0, 0.0])
            task.set_target(pin.SE3(_full_pose(robot, n), np.asarray(p, dtype=float)))
            configuration = pink.Configuration(model, data, robot.q_home())
            for _ in range(max_iter):
                velocity = pink.solve_ik(configuration, [task], 1.0, solver="daqp")
                configuration.integrate_inplace(velocity, 1.0)
                error = task.compute_error(configuration)  # in the end frame: [v, w]
                if np.linalg.norm(error[:3]) <= tol_m and np.linalg.norm(error[3:5]) <= normal_tol:
                    break
            return configuration.q

        yield _timed(call)


def _direct_ikpy(robot, positions, normals, tol_m, normal_tol, max_iter):
    from hretr_bench.solvers.peer_ikpy import ikpy_chain  # noqa: PLC0415 - the same URDF chain

    chain = ikpy_chain(robot)
    for p, n in zip(positions, normals, strict=True):
        q, t = _timed(
            lambda p=p, n=n: chain.inverse_kinematics(
                target_position=p, target_orientation=n, orientation_mode="Z", max_iter=max_iter
            )
        )
        yield q[1:-1], t


def _direct_tracik(robot, positions, normals, tol_m, normal_tol, max_iter):
    from trac_ik import TracIK  # noqa: PLC0415 - an optional extra

    solver = TracIK(_peer.BASE_FRAME, _peer.END_FRAME, str(_peer.urdf_path(robot)), 0.005, tol_m)
    home = robot.q_home()
    for p, n in zip(positions, normals, strict=True):
        q, t = _timed(lambda p=p, n=n: solver.ik(p, _full_pose(robot, n), home))
        yield (home if q.ndim == 0 else q), t  # None: TRAC-IK found nothing


def _direct_rtb(robot, positions, normals, tol_m, normal_tol, max_iter):
    import roboticstoolbox as rtb  # noqa: PLC0415 - an optional extra
    from spatialmath import SE3  # noqa: PLC0415

    ets = rtb_robot(robot).ets(end=_peer.END_FRAME)
    mask = np.array([1, 1, 1, 1, 1, 0], dtype=float)
    for p, n in zip(positions, normals, strict=True):

        def call(p=p, n=n):
            R_w = geo.align_z(np.eye(3), np.asarray(n, dtype=float)).T  # the normal onto z
            turned = rtb.ET.SE3(SE3.Rt(R_w, np.zeros(3)).A) * ets
            goal = SE3.Rt(R_w @ _full_pose(robot, n), R_w @ p, check=False)
            tol = 0.5 * tol_m**2
            solution = turned.ik_LM(
                goal, q0=robot.q_home(), ilimit=max_iter, tol=tol, mask=mask, joint_limits=True
            )
            return solution.q

        yield _timed(call)


def _direct_pybullet(robot, positions, normals, tol_m, normal_tol, max_iter):
    from hretr_bench.solvers.peer_pybullet import Client, pybullet, xyzw  # noqa: PLC0415

    client = Client(robot)
    for p, n in zip(positions, normals, strict=True):

        def call(p=p, n=n):
            for j in client.joints:
                pybullet.resetJointState(client.body, j, 0.0, physicsClientId=client.id)
            return pybullet.calculateInverseKinematics(
                client.body,
                client.end,
                list(map(float, p)),
                xyzw(_full_pose(robot, n)),
                maxNumIterations=5000,
                residualThreshold=tol_m,
                physicsClientId=client.id,
            )

        yield _timed(call)


def rtb_robot(robot):
    from hretr_bench.solvers.peer_rtb import rtb_robot  # noqa: PLC0415 - an optional extra

    return rtb_robot(robot)


# Peer -> its direct call: yields (q, seconds) per target, from the straight start.
DIRECT = {
    "pink": _direct_pink,
    "ikpy": _direct_ikpy,
    "trac-ik": _direct_tracik,
    "rtb": _direct_rtb,
    "pybullet": _direct_pybullet,
}


def _solvers(names) -> list[str]:
    if names is not None:
        return list(names)
    return [*solvers.ours(), *solvers.peers()]


def steps(n_targets: int = 1000, solver_names=None) -> int:
    return len(_solvers(solver_names))


def _worst_limit(res) -> str:
    """The limit broken most (by its margin, in its unit), or '' if none breaks."""
    if not res.constraints.violations:
        return ""
    v = min(res.constraints.violations, key=lambda v: v.margin)
    return f"{v.kind} module {v.module}" + ("" if v.leg is None else f" leg {v.leg}")


def _row(case, i, name, mode, res, time_s) -> dict:
    return {
        "case": case,
        "target_id": i,
        "solver": name,
        "mode": mode,
        "reached": res.reached,
        "converged": res.converged,
        "status": str(res.status),
        "iterations": res.iterations,
        "time_s": time_s,
        "position_error_m": res.position_error_m,
        "normal_error_rad": res.normal_error_rad,
        "worst_margin": res.worst_margin,
        "worst_limit": _worst_limit(res),
    }


def _direct_rows(robot, name, positions, normals, tol_m, max_iter) -> list[dict]:
    """The peer driven directly on the random targets, each answer judged alike."""
    normal_tol = default_normal_tol(robot, tol_m)
    calls = DIRECT[name](robot, positions, normals, tol_m, normal_tol, max_iter)
    rows = []
    for i, (p, n, (q, seconds)) in enumerate(zip(positions, normals, calls, strict=True)):
        problem = Problem.make(robot, Target(p, n), tol_m, max_iter, None, True, None)
        out = SolverOutput(q, 1, np.zeros(1), Status.MAX_ITERATIONS, {})
        res = judge(problem, out, solver=name, time_s=seconds)
        rows.append(_row("random", i, name, "direct", res, seconds))
    return rows


def run(
    n_targets: int = 1000,
    solver_names=None,
    tol_m: float = TOL_M,
    max_iter: int = 500,
    robot: Robot | None = None,
    progress=None,
) -> dict:
    """Solve the random set and the Table III target with every solver, and the random set
    with each peer driven directly (:data:`DIRECT`); one row per solve (``peers``, ``mode``
    ``adapter`` or ``direct``) and one per solver, mode and case (``peers_summary``). A peer
    whose runner fails (:class:`~hretr_bench.solvers.PeerRunnerError`) writes no row; its
    reason is in ``peers_failed``."""
    robot = Robot.paper() if robot is None else robot
    _, positions, normals = random_targets(robot, n_targets, SEED)
    cases = [("table3", 0, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL))]
    pairs = enumerate(zip(positions, normals, strict=True))
    cases += [("random", i, Target(p, n)) for i, (p, n) in pairs]
    rows, failed = [], []
    for name in _solvers(solver_names):
        mine = []
        try:
            for case, i, target in cases:
                res = solve(robot, target, solver=name, tol=tol_m, max_iter=max_iter)
                mine.append(_row(case, i, name, "adapter", res, res.time_s))
                if "library_time_s" in res.info and case == "random":  # placo: its own time
                    own = _row(case, i, name, "direct", res, res.info["library_time_s"])
                    mine.append(own)
            if name in DIRECT:
                mine += _direct_rows(robot, name, positions, normals, tol_m, max_iter)
        except PeerRunnerError as exc:  # no row from a failed run
            failed.append({"solver": name, "reason": str(exc)})
            mine = []
        rows += mine
        if progress is not None:
            progress()
    df = pd.DataFrame(rows)
    tables = {"peers": df, "peers_summary": summary(df)}
    if failed:  # written only where a run failed
        tables["peers_failed"] = pd.DataFrame(failed, columns=["solver", "reason"])
    return tables


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per solver and case: reached, reached with every limit, the limit broken most, times."""
    out = []
    for (solver, mode, case), g in df.groupby(["solver", "mode", "case"], sort=False):
        broken = g[g["reached"] & ~g["converged"]]
        kinds = broken["worst_limit"].str.split(" ").str[0]
        out.append(
            {
                "solver": solver,
                "mode": mode,
                "case": case,
                "n_targets": len(g),
                "reached_rate": g["reached"].mean(),
                "success_rate": g["converged"].mean(),
                "n_violating": int(len(broken)),
                "worst_limit": kinds.value_counts().index[0] if len(kinds) else "",
                "min_worst_margin": g["worst_margin"].min(),
                "median_time_s": g["time_s"].median(),
                "p95_time_s": g["time_s"].quantile(0.95),
            }
        )
    return pd.DataFrame(out)


def report(tables: dict, info: dict, tol_m: float = TOL_M) -> str:
    df, s = tables["peers"], tables["peers_summary"]
    n = int(df[df["case"] == "random"]["target_id"].nunique())
    lines = [markdown_header(TITLE, info)]
    normal_tol = default_normal_tol(Robot.paper(), tol_m)
    lines += [
        f"{n} seeded reachable targets (seed {SEED}: FK of random admissible configurations, "
        "with their end normals) and the paper's Table III target, every solver from the "
        f"straight start, tolerance {tol_m * 1e3:g} mm and {normal_tol:g} rad. `reached`: tip "
        "and normal within tolerance by the shared FK; `converged`: reached with every "
        "mechanism limit holding (`Robot.check`). Times are each result's `time_s`, the "
        "library call inside `solve` with the adapter around it, without the framework's "
        'judging. Regenerate with `pip install -e ".[peers]"` and `hretr-bench run peers` '
        "(placo: with `HRETR_PLACO_PYTHON` set, docs/peers.md).",
        "",
        "| solver | reached | reached, every limit holding | limit broken most "
        "| median time [ms] | p95 time [ms] | Table III target | its worst broken limit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    adapter = s[s["mode"] == "adapter"]
    random_rows = adapter[adapter["case"] == "random"].set_index("solver")
    table3 = df[(df["case"] == "table3") & (df["mode"] == "adapter")].set_index("solver")
    for name, r in random_rows.iterrows():
        t3 = table3.loc[name]
        lines.append(
            f"| {name} | {100 * r.reached_rate:.1f} % | {100 * r.success_rate:.1f} % "
            f"| {r.worst_limit or '-'} | {1e3 * r.median_time_s:.2f} | {1e3 * r.p95_time_s:.2f} "
            f"| {t3.status} | {t3.worst_limit or '-'} |"
        )
    direct = s[(s["mode"] == "direct") & (s["case"] == "random")].set_index("solver")
    if len(direct):
        lines += [
            "",
            "## Each adapter against its library driven directly",
            "",
            "The same random targets, the same information (a full-pose library gets the "
            "straight start's end frame turned onto the normal, as through its adapter), the "
            "same judge. The ratio is the adapter's median time over the direct call's.",
            "",
            "| peer | adapter: reached / every limit / median [ms] "
            "| direct: reached / every limit / median [ms] | time ratio | the direct call |",
            "|---|---|---|---|---|",
        ]
        for name, d in direct.iterrows():
            a = random_rows.loc[name]
            lines.append(
                f"| {name} | {100 * a.reached_rate:.1f} % / {100 * a.success_rate:.1f} % / "
                f"{1e3 * a.median_time_s:.3g} | {100 * d.reached_rate:.1f} % / "
                f"{100 * d.success_rate:.1f} % / {1e3 * d.median_time_s:.3g} "
                f"| {a.median_time_s / d.median_time_s:.2f} | {DIRECT_TOLD.get(name, '')} |"
            )
    present = [name for name in random_rows.index if name in TOLD]
    lines += ["", "## What each peer was told", ""]
    lines += [f"- `{name}`: {TOLD[name]}." for name in present]
    lines += [
        "",
        f"No peer but `pink-limits` is told of {FULL}: a URDF carries only the joint box "
        "|q_j| <= theta_max. Our solvers enforce them all.",
    ]
    failed = tables.get("peers_failed")
    if failed is not None and len(failed):
        lines += ["", "Failed runs (no row written):", ""]
        lines += [f"- `{r.solver}`: {r.reason}" for r in failed.itertuples()]
    missing = {k: v for k, v in solvers.unavailable().items() if k in solvers.PEERS}
    if missing:
        lines += ["", "Not installed here (not in the table):", ""]
        lines += [f"- `{name}`: {why}" for name, why in missing.items()]
    lines.append("")
    return "\n".join(lines)


def figures(tables: dict, out_dir: Path) -> list[Path]:
    """Reached and reached-with-every-limit per solver, the median time (each peer's direct
    call beside its adapter), and the front (``compare_pareto.png``) redrawn with these
    peers where the compare run's summary is in ``out_dir``."""
    s = tables["peers_summary"]
    s = s[s["case"] == "random"]
    direct = s[s["mode"] == "direct"].set_index("solver")["median_time_s"]
    s = s[s["mode"] == "adapter"]
    names = s["solver"].tolist()
    x = np.arange(len(names))
    fig, (ax, ax_t) = plt.subplots(1, 2, figsize=(12, 4.2))
    ax.bar(x - 0.2, 100 * s["reached_rate"], 0.4, label="reached (tip and normal)")
    ax.bar(x + 0.2, 100 * s["success_rate"], 0.4, label="reached, every limit holding")
    ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 115)
    ax.set_ylabel("targets [%]")
    ax.legend(fontsize=8, loc="upper center", ncol=2)
    ax.set_title("Random reachable targets, judged by the shared model", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax_t.bar(x - 0.2, 1e3 * s["median_time_s"], 0.4, color="0.5", label="through solve()")
    own = [1e3 * direct.get(name, np.nan) for name in names]
    ax_t.bar(x + 0.2, own, 0.4, color="0.8", hatch="//", label="the library driven directly")
    ax_t.set_yscale("log")
    ax_t.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax_t.set_ylabel("median time per target [ms]")
    ax_t.set_title("Median time of the library call (judging excluded)", fontsize=9)
    ax_t.legend(fontsize=8)
    ax_t.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    path = out_dir / "peers.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    paths = [path]
    front = out_dir / "compare_summary.csv"
    if front.exists():  # the front reads the peers' summary just written beside it
        from hretr_bench.experiments import compare  # noqa: PLC0415

        paths.append(compare.pareto(pd.read_csv(front), out_dir))
    return paths
