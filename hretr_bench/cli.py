"""The ``hretr-bench`` command line.

Units at this edge: metres and radians unless a flag says otherwise (``--deg``,
``--tol-mm``). Bad input prints one line to stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from hretr_bench import experiments, solvers
from hretr_bench.api import solve
from hretr_bench.geometry import LEG_FRAMES
from hretr_bench.problem import Problem
from hretr_bench.result import judge
from hretr_bench.robot import Robot
from hretr_bench.scene import Scene
from hretr_bench.solvers import PeerRunnerError
from hretr_bench.validation import MAX_ITER_CAP, InputError, as_choice, as_count, as_positive


class UsageError(Exception):
    """Bad user input: reported on stderr without a traceback."""


def _floats(values: list[str], what: str) -> np.ndarray:
    out = []
    for v in values:
        try:
            x = float(v)
        except ValueError:
            raise UsageError(f"{what}: {v!r} is not a number") from None
        if not math.isfinite(x):
            raise UsageError(f"{what}: {v!r} is not finite")
        out.append(x)
    return np.array(out)


def _cmd_fk(args, robot: Robot) -> int:
    q = _floats(args.q, "joint angle")
    if q.shape != (robot.nq,):
        raise UsageError(f"fk needs {robot.nq} joint angles, got {q.size}")
    if args.deg:
        q = np.deg2rad(q)
    points, normal = robot.forward(q)
    legs = robot.leg_lengths(q)
    report = robot.check(q)
    if args.json:
        print(
            json.dumps(
                {
                    "points": points.tolist(),
                    "normal": normal.tolist(),
                    "legs": legs.tolist(),
                    "leg_frames": robot.leg_frames,
                    "module_angles_rad": robot.module_angles(q).tolist(),
                    "paper_module_angles_rad": robot.module_angles(q, "paper").tolist(),
                    "constraints_ok": report.ok,
                    "worst_margin": report.worst_margin,
                    "violations": [v.as_dict() for v in report.violations],
                }
            )
        )
        return 0
    convention = _convention(robot)
    angles = np.rad2deg(robot.module_angles(q, convention))
    print(f"leg frames: {robot.leg_frames}; angles phi_x, phi_y: the {_ANGLES[convention]}")
    print("module  phi_x[deg]  phi_y[deg]  theta[deg]   legs [m]")
    theta = np.rad2deg(report.theta_rad)
    for k in range(robot.n_modules):
        legs_s = "  ".join(f"{x:.4f}" for x in legs[k])
        phi_x, phi_y = angles[k]
        print(f"{k + 1:6d}  {phi_x:10.4f}  {phi_y:10.4f}  {theta[k]:10.4f}   {legs_s}")
    print("centres [m]:")
    for k, p in enumerate(points):
        print(f"  P{k}: {p[0]: .4f} {p[1]: .4f} {p[2]: .4f}")
    print(f"end normal: {normal[0]: .4f} {normal[1]: .4f} {normal[2]: .4f}")
    print("constraints:", report.summary())
    return 0


def _count_or_zero(flag: str, value: int) -> int:
    if value < 0:
        raise InputError(f"{flag} must be an integer >= 0, got {value}")
    return value


def _cmd_solutions(args, robot: Robot, position, normal) -> int:
    if args.no_constraints:
        raise UsageError("--solutions takes no --no-constraints: every answer keeps every limit")
    if args.restarts:
        raise UsageError("--solutions takes no --restarts: its --starts replace them")
    from hretr_bench.collision import with_scene  # noqa: PLC0415
    from hretr_bench.redundancy import RANKS, solutions, total_bend  # noqa: PLC0415

    options = _secondary(args)
    if options.pop("withhold_scene", False):
        raise UsageError("--solutions takes no --withhold-scene: its answers keep the scene")
    robot = with_scene(robot, options.pop("scene", None))  # every answer clear of it
    found = solutions(
        robot,
        (position, normal),
        as_count("--solutions", args.solutions),
        solver=args.solver,
        rank=as_choice("--rank", args.rank, RANKS),
        tol=as_positive("--tol-mm", args.tol_mm) * 1e-3,
        max_iter=as_count("--max-iter", args.max_iter, MAX_ITER_CAP),
        seed=_count_or_zero("--seed", args.seed),
        starts=as_count("--starts", args.starts),
        **options,
    )
    q0 = robot.q_home()
    rows = []
    for r, margin in zip(found, found.margins, strict=True):
        rows.append(
            {
                "normalised_margin": float(margin),
                "motion_rad": float(np.linalg.norm(r.q - q0)),
                "bend_rad": float(total_bend(r.q)[0]),
                **{k: v for k, v in r.as_dict().items() if k in _SOLUTION_KEYS},
            }
        )
    if args.json:
        print(json.dumps(rows))
    else:
        print(found.summary())
        print(" #  norm. margin  worst margin  motion [rad]  bend [deg]  tip [mm]  normal [deg]")
        for i, (row, r) in enumerate(zip(rows, found, strict=True), 1):
            n_err = 0.0 if r.normal_error_rad is None else math.degrees(r.normal_error_rad)
            print(
                f"{i:2d}  {row['normalised_margin']:12.4f}  {r.worst_margin:12.3g}  "
                f"{row['motion_rad']:12.4f}  {math.degrees(row['bend_rad']):10.3f}  "
                f"{r.position_error_m * 1e3:8.2g}  {n_err:12.2g}"
            )
    return 0 if found.complete else 1


_SOLUTION_KEYS = ("solver", "status", "q", "position_error_m", "normal_error_rad", "iterations")


def _secondary(args) -> dict:
    """``--objective``, ``--polish`` (and with ``--solutions``, ``--backend``) as the
    solver's settings, where given (the solver validates them: one that takes none of them
    refuses them by name)."""
    options = {}
    if args.solutions is not None and args.backend is not None:
        options["backend"] = args.backend
    if args.objective is not None:
        options["objective"] = args.objective
    if args.polish is not None:
        options["polish"] = args.polish
    if getattr(args, "scene", None) is not None:
        options["scene"] = Scene.from_file(args.scene)
        if args.withhold_scene:
            options["withhold_scene"] = True
    elif getattr(args, "withhold_scene", False):
        raise InputError("--withhold-scene needs --scene")
    return options


# A single FABRIK solve runs its NumPy reference for up to this many iterations first.
QUICK_ITERATIONS = 100


def _solve_one(robot, target, solver: str, max_iter: int, backend, **common):
    """``hretr-bench solve``'s solve (the library checks the solver name and every setting).

    With ``--backend`` unset, a solver whose registration declares a NumPy ``reference``
    variant (FABRIK's), alone (no restarts, no polish), first runs it (judged by the NumPy
    evaluator) for up to :data:`QUICK_ITERATIONS` iterations: a process that loads no numba
    answers most targets in a fraction of the compiled kernel's start-up. A solve that needs
    more iterations is solved again by the compiled kernel from the same start, which gives
    the answer the reference would have (the two are tested equal to round-off, iteration
    by iteration).
    """
    options = {} if backend is None else {"backend": backend}
    reference = solvers.declaration(solver).variants.get("reference")
    quick = (
        backend is None
        and reference is not None
        and common.get("restarts", 0) == 0
        and "polish" not in common
        and "objective" not in common
        and "scene" not in common
    )
    if quick:
        first = _solve_reference(
            robot, target, solver, min(max_iter, QUICK_ITERATIONS), reference, common
        )
        if first.converged or first.iterations < QUICK_ITERATIONS or max_iter <= QUICK_ITERATIONS:
            return first
    return solve(robot, target, solver=solver, max_iter=max_iter, **common, **options)


def _solve_reference(robot, target, solver: str, max_iter: int, reference: dict, common: dict):
    """One attempt of ``solver``'s NumPy reference (no restarts), judged by the NumPy
    evaluator (``judge(..., reference=True)``): the pipeline of :func:`solve`, with nothing
    compiled loaded."""
    problem = Problem.make(
        robot, target, common["tol"], max_iter, constraints=common.get("constraints", True)
    )
    function = solvers.get(solver)
    start = time.perf_counter()
    out = function.solve(problem, **reference)
    return judge(problem, out, solver=solver, time_s=time.perf_counter() - start, reference=True)


def _cmd_solve(args, robot: Robot) -> int:
    position = _floats(args.target, "--target")
    normal = None if args.normal is None else _floats(args.normal, "--normal")
    if args.solutions is not None:
        return _cmd_solutions(args, robot, position, normal)
    result = _solve_one(
        robot,
        (position, normal),
        args.solver,
        as_count("--max-iter", args.max_iter, MAX_ITER_CAP),
        args.backend,
        tol=as_positive("--tol-mm", args.tol_mm) * 1e-3,
        constraints=not args.no_constraints,
        restarts=_count_or_zero("--restarts", args.restarts),
        seed=_count_or_zero("--seed", args.seed),
        **_secondary(args),
    )
    if args.json:
        # Result.as_dict but the solver's own info (its backend, below)
        data = {k: v for k, v in result.as_dict().items() if k != "info"}
        backend = {"backend": result.info["backend"]} if "backend" in result.info else {}
        print(json.dumps({"leg_frames": robot.leg_frames, **data, **backend}))
    else:
        how = (
            "its NumPy reference, no compiled code loaded"
            if result.info.get("backend") == "reference"
            else "a first call: with the one-off loading of compiled code or building of the NLP"
        )
        print(
            f"{result.solver}: {result.status} after {result.iterations} iterations "
            f"in {result.time_s * 1e3:.3f} ms ({how}; `hretr-bench perf` times warm calls)"
        )
        print(f"position error: {result.position_error_m * 1e3:.3g} mm", end="")
        if result.normal_error_rad is not None:
            print(f", normal error: {math.degrees(result.normal_error_rad):.3g} deg", end="")
        print()
        convention = _convention(robot)
        angles = np.rad2deg(robot.module_angles(result.q, convention))
        print(f"leg frames: {robot.leg_frames}; angles: the {_ANGLES[convention]}")
        for k, (phi_x, phi_y) in enumerate(angles):
            p = result.points[k + 1]
            print(
                f"module {k + 1}: phi_x {phi_x:9.4f} deg  phi_y {phi_y:9.4f} deg  "
                f"P{k + 1} = ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m"
            )
        print("constraints:", result.constraints.summary())
        if result.constraints.closest is not None:
            where, distance = result.constraints.closest
            print(f"closest pair: {where}, {distance * 1e3:.4g} mm apart")
    return 0 if result.converged else 1


_ANGLES = {"joint": "U joints' own", "paper": "paper's, in its leg frames"}


def _convention(robot: Robot) -> str:
    """The angles printed beside a robot's legs: the paper's under its leg frames."""
    return "paper" if robot.leg_frames == "paper" else "joint"


def _report(paths: list[Path]) -> int:
    for path in paths:
        print(f"wrote {path}")
    return 0


def _bar(args) -> bool | None:
    """The progress bar: off with --no-progress, else where stderr is a terminal."""
    return False if args.no_progress else None


def _cmd_run(args, robot: Robot) -> int:
    experiments.get(args.name)  # an unknown name fails before the output folder is made
    _writable(args.out)
    return _report(experiments.run(args.name, args.out, quick=args.quick, progress=_bar(args)))


def _cmd_table3(args, robot: Robot) -> int:
    if args.repeats is not None and args.repeats < 0:
        raise UsageError(f"--repeats must be 0 or more, got {args.repeats}")
    sizes = {} if args.repeats is None else {"repeats": args.repeats}
    _writable(args.out)
    return _report(
        experiments.run("table3", args.out, quick=args.quick, progress=_bar(args), **sizes)
    )


def _writable(path: str) -> Path:
    out = Path(path)
    try:  # fail before the work, not after it
        out.mkdir(parents=True, exist_ok=True)
        if not os.access(out, os.W_OK):
            raise PermissionError(13, "Permission denied")
    except OSError as exc:
        raise UsageError(f"cannot write to {out}: {exc.strerror or exc}") from None
    return out


def _cmd_reproduce(args, robot: Robot) -> int:
    paths = experiments.reproduce(_writable(args.out), quick=args.quick, progress=_bar(args))
    print(f"wrote {len(paths)} files under {Path(args.out) / ('quick' if args.quick else '')}")
    return 0


def _cmd_perf(args, robot: Robot) -> int:
    _writable(args.out)
    return _report(experiments.run("perf", args.out, quick=args.quick, progress=_bar(args)))


def _cmd_sweep(args, robot: Robot) -> int:
    if args.serial and args.scheduler is not None:
        raise UsageError("--serial runs in this process; it cannot take --scheduler too")
    if args.workers is not None and (args.workers < 1 or args.scheduler is not None):
        raise UsageError(
            "--workers sizes the embedded cluster: a whole number >= 1, without --scheduler"
        )
    given = {
        "targets": args.targets,
        "modules": args.modules,
        "solvers": args.solvers,
        "leg_frames": args.sweep_leg_frames,
        "eps_mm": args.eps_mm,
        "starts": args.starts,
        "task_size": args.task_size,
        "scene": args.sweep_scene,
        "workers": args.workers,
        "scheduler": "serial" if args.serial else args.scheduler,
        "fresh": args.fresh or None,
    }
    sizes = {k: v for k, v in given.items() if v is not None}
    _writable(args.out)
    return _report(
        experiments.run("sweep", args.out, quick=args.quick, progress=_bar(args), **sizes)
    )


def _cmd_urdf(args, robot: Robot) -> int:
    try:
        path = robot.to_urdf(args.path)
    except OSError as exc:
        raise UsageError(f"cannot write {args.path}: {exc.strerror or exc}") from None
    print(f"wrote {path}")
    return 0


# Before Python 3.14, argparse reads "-1e-3" as an option: its negative-number pattern admits
# no exponent, and it offers no public way to widen it. There, and only there, the parsers
# get a pattern that does (3.14's own accepts these forms).
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
_WIDEN_NEGATIVE_NUMBERS = sys.version_info < (3, 14)


def _negative_numbers(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    if _WIDEN_NEGATIVE_NUMBERS:
        parser._negative_number_matcher = _NEGATIVE_NUMBER
    return parser


def _subparser(sub, name: str, **kwargs) -> argparse.ArgumentParser:
    return _negative_numbers(sub.add_parser(name, **kwargs))


def _leg_frames(p) -> None:
    p.add_argument(
        "--leg-frames",
        choices=LEG_FRAMES,
        default="chain",
        help="the frames the legs are attached in: chain (the physical U-joint chain, "
        "default) or paper (built from each platform's normal, as the paper's Table III)",
    )


def _outputs(p) -> None:
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--quick", action="store_true", help="small version, into OUT/quick/")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (it is drawn only where stderr is a terminal anyway)",
    )


def _add_fk(sub) -> None:
    p = _subparser(sub, "fk", help="forward kinematics, legs and constraints of a configuration")
    p.add_argument("q", nargs="+", help="joint angles, (phi_y, phi_x) per module, base first")
    p.add_argument("--deg", action="store_true", help="angles are in degrees")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _leg_frames(p)
    p.set_defaults(run=_cmd_fk)


def _add_solve(sub) -> None:
    p = _subparser(sub, "solve", help="solve the inverse displacement for a target")
    p.add_argument("--solver", default="fabrik", help="solver name (default: fabrik)")
    p.add_argument("--target", nargs=3, required=True, metavar=("X", "Y", "Z"), help="[m]")
    p.add_argument("--normal", nargs=3, metavar=("NX", "NY", "NZ"), help="end normal")
    p.add_argument("--tol-mm", type=float, default=1e-3, help="position tolerance [mm]")
    p.add_argument("--max-iter", type=int, default=500, help="iteration cap")
    p.add_argument("--no-constraints", action="store_true", help="ignore mechanical limits")
    p.add_argument(
        "--restarts", type=int, default=0,
        help="seeded admissible restarts where the start fails, the same for every solver (0)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the restarts or starts (0)")
    p.add_argument(
        "--solutions", type=int, metavar="K",
        help="up to K distinct converged answers from seeded starts, best first, as a table",
    )  # fmt: skip
    p.add_argument(
        "--rank", default="margin",
        help="with --solutions: margin (largest normalised margin), motion or bend (margin)",
    )  # fmt: skip
    p.add_argument("--starts", type=int, default=32, help="with --solutions: starts (32)")
    p.add_argument(
        "--objective", metavar="NAME",
        help=f"{_taking('objective')}: motion (least motion, default), margin (largest "
        "normalised margin) or bend (least total bend)",
    )  # fmt: skip
    p.add_argument(
        "--polish", metavar="NAME",
        help=f"{_taking('polish')}: margin (move the answer off its limits, the tip kept)",
    )  # fmt: skip
    p.add_argument(
        "--backend", choices=("compiled", "reference"),
        help="fabrik: compiled (the numba kernel) or reference (its NumPy implementation); "
        f"unset, a single fabrik solve runs the reference for up to {QUICK_ITERATIONS} "
        "iterations, then the kernel",
    )  # fmt: skip
    p.add_argument(
        "--scene", metavar="FILE",
        help="obstacles (a JSON scene file, docs/obstacles.md): the answer is judged by its "
        "clearance and the solver given it in its own way",
    )  # fmt: skip
    p.add_argument(
        "--withhold-scene", action="store_true",
        help="with --scene: judge by the scene but solve without it (the unaware baseline)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object (a list)")
    _leg_frames(p)
    p.set_defaults(run=_cmd_solve)


def _taking(option: str) -> str:
    """The solvers that take a shared option, as the help says them ("ipopt and sqp")."""
    names = solvers.select(peer=None, takes=option)
    return " and ".join((", ".join(names[:-1]), names[-1])) if len(names) > 1 else "".join(names)


def _add_experiments(sub) -> None:
    listing = "; ".join(f"{e.name}: {e.summary}" for e in experiments.EXPERIMENTS.values())
    p = _subparser(sub, "run", help="run one experiment and write its tables and figures")
    p.add_argument("name", metavar="NAME", help=f"the experiment ({listing})")
    _outputs(p)
    p.set_defaults(run=_cmd_run)

    p = _subparser(sub, "reproduce", help="run every experiment and write results/")
    _outputs(p)
    p.set_defaults(run=_cmd_reproduce)

    p = _subparser(sub, "perf", help="the same as `run perf`: timings of every solver")
    _outputs(p)
    p.set_defaults(run=_cmd_perf)

    p = _subparser(sub, "table3", help="the same as `run table3`: the paper's Table III")
    _outputs(p)
    p.add_argument("--repeats", type=int, help="timed solves per case (default: the size's)")
    p.set_defaults(run=_cmd_table3)


def _add_sweep(sub) -> None:
    p = _subparser(
        sub,
        "sweep",
        help="the workspace maps: every solver over a grid of targets, on Dask",
        description="Solve a grid of workspace targets with every solver, robot, tolerance "
        "and start, as Dask tasks (an embedded LocalCluster by default), one Parquet "
        "partition per task under OUT/sweep/; a rerun resumes. Writes the workspace maps "
        "and tables into OUT. On a cluster: start `dask scheduler`, then `dask worker "
        "ADDRESS` on each machine (this package installed), and pass --scheduler ADDRESS.",
    )
    p.add_argument("--targets", type=int, help="targets per robot (default 768)")
    p.add_argument(
        "--modules", type=int, nargs="+", help="trunk lengths (6: the paper's robot; default 6)"
    )
    p.add_argument(
        "--solvers", nargs="+", help=f"solver names (default: ours, {', '.join(solvers.ours())})"
    )
    p.add_argument(
        "--leg-frames",
        dest="sweep_leg_frames",
        nargs="+",
        choices=LEG_FRAMES,
        help="leg-frame models (default: both)",
    )
    p.add_argument("--eps-mm", type=float, nargs="+", help="position tolerances [mm] (0.1)")
    p.add_argument("--starts", nargs="+", choices=("straight", "random"), help="starts (straight)")
    p.add_argument("--task-size", type=int, help="targets per task and partition (64)")
    p.add_argument(
        "--scene",
        dest="sweep_scene",
        metavar="FILE",
        help="a scene file (JSON): map the workspace among its obstacles",
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler")
    p.add_argument("--workers", type=int, help="processes of the embedded cluster (all cores)")
    p.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    p.add_argument(
        "--fresh",
        action="store_true",
        help="rerun every task, even those already written (a rerun otherwise resumes)",
    )
    _outputs(p)
    p.set_defaults(run=_cmd_sweep)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hretr-bench",
        description="Inverse displacement of the hyper-redundant elephant's trunk robot.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _negative_numbers(parser)
    _add_fk(sub)
    _add_solve(sub)
    _add_experiments(sub)
    _add_sweep(sub)
    p = _subparser(sub, "urdf", help="write the robot as a URDF file")
    p.add_argument("path")
    p.set_defaults(run=_cmd_urdf)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    # Negative numbers are values here, never options.
    args = parser.parse_args(argv)
    robot = Robot.paper(leg_frames=getattr(args, "leg_frames", "chain"))
    try:
        return args.run(args, robot)
    except (UsageError, InputError, PeerRunnerError) as exc:  # bad input or a peer's runner
        print(f"hretr-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2  # any other exception is a bug, and shows as one
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly
        # Python's documented way: point stdout at devnull so the exit's flush cannot fail
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
