"""CasADi/IPOPT baseline: least motion subject to the target and every mechanical limit.

The NLP (the target's equalities, the normal's sign, every mechanical limit of the robot's
leg-frame model, the joint bounds; least motion from the start) is the one that
:func:`hretr_bench.solvers._nlp.build_nlp` writes, shared with the SQP baseline
(:mod:`~hretr_bench.solvers.sqp`). ``u_joint_rows="paired"`` writes each leg U joint's
two-sided limits as one row each, in squares of the leg direction's components: 13 rows a
module instead of 19. The inequalities are backed off by ``backoff`` so that IPOPT's
admissible violation (``constr_viol_tol``) cannot make the shared evaluator see a broken
limit.

One ``nlpsol`` is built per (robot, settings, tolerance, target kind, scene structure) and
start kind (cold, or warm with IPOPT's warm-start options), and reused; the iteration cap is
the iteration callback's, set at each call. Among obstacles the clearance is one row a
(body, obstacle) pair, its exact signed distance by the distance core
(:class:`~hretr_bench.solvers._nlp.ClearanceRows`, a CasADi callback with the core's
gradients), every pair of a scene whatever its distance, the obstacles' kinds, poses and
sizes the NLP's parameters: one solver for every scene of as many obstacles, IPOPT's
interior point leaving a colliding start by its own restoration phase.
"""

from __future__ import annotations

import atexit
import contextlib
import shutil
import tempfile
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hretr_bench import geometry as geo
from hretr_bench.limits import U_JOINT_ROWS
from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput, Status
from hretr_bench.solvers._nlp import (
    ClearanceRows,
    IterateRecorder,
    build_nlp,
    parameters,
)
from hretr_bench.solvers._shared import OBJECTIVES
from hretr_bench.validation import InputError, as_choice, as_flag, as_non_negative, as_positive

# IPOPT's linear solvers (its `linear_solver` option); only MUMPS ships with CasADi's wheel,
# the others need their libraries installed where IPOPT finds them.
LINEAR_SOLVERS = ("mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso", "pardisomkl", "spral")

# IPOPT return statuses and what they mean here (the framework still judges the answer).
_STATUS = {
    "Solve_Succeeded": Status.CONVERGED,
    "Solved_To_Acceptable_Level": Status.CONVERGED,
    "Maximum_Iterations_Exceeded": Status.MAX_ITERATIONS,
    "Maximum_CpuTime_Exceeded": Status.MAX_ITERATIONS,
    "Maximum_WallTime_Exceeded": Status.MAX_ITERATIONS,
    "Search_Direction_Becomes_Too_Small": Status.STALLED,
    "Restoration_Failed": Status.STALLED,
    "Infeasible_Problem_Detected": Status.FAILED,
    "User_Requested_Stop": Status.MAX_ITERATIONS,  # the iteration callback's cap
}


def c_compiler() -> str | None:
    """The C compiler CasADi's JIT would use (``cc``, ``gcc`` or ``clang`` on PATH), or
    None."""
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path is not None:
            return path
    return None


def check_available() -> None:
    """Raise ``RuntimeError`` naming what to install if CasADi's IPOPT plugin is missing."""
    if not ca.has_nlpsol("ipopt"):
        raise RuntimeError(
            "CasADi was found but not its IPOPT plugin; install the PyPI wheel, which ships "
            "it: pip install --force-reinstall casadi"
        )


@dataclass(frozen=True)
class IpoptSettings:
    """Settings of the IPOPT baseline.

    Attributes:
        optimality_tol: IPOPT ``tol`` (scaled KKT error) [-]: how minimal the motion must
            be. The target itself is held by ``constr_viol_tol`` = min(epsilon / 2, 1e-10).
        backoff: Margin by which every mechanical inequality is tightened [m or rad].
        linear_solver: IPOPT's linear solver (MUMPS ships with CasADi's wheel).
        mu_strategy: IPOPT's barrier update; ``adaptive`` needs fewer iterations here than
            ``monotone`` (Table III: 44 against 65; 100 random targets: median 10 vs 12).
        hessian_approximation: ``exact`` (CasADi's exact Hessian) or ``limited-memory``.
        ipopt_options: Further IPOPT options, as a mapping or (name, value) pairs (e.g.
            ``{"mu_init": 1e-3}``); they override the ones above. Kept as sorted pairs.
        record_history: Keep the iterate of each IPOPT iteration to report the tip error
            history (a callback per iteration; off for timing runs).
        warm_start: From a start other than the straight configuration, use IPOPT's
            warm-start options (:data:`WARM_START_OPTIONS`: the start taken as it is, with
            a small initial barrier): 100 random targets from nearby starts, median 6.1 ->
            3.5 ms, 6 -> 4 iterations, all solved either way. ``ipopt_options`` override them.
        jit: Compile the NLP's functions (constraints, their Jacobian, the Hessian) with
            CasADi's JIT through the C compiler on PATH (``cc``, ``gcc`` or ``clang``, at
            -O2), instead of CasADi's SX virtual machine. Without a compiler, or if the
            compilation fails, the virtual machine runs; ``info["jit"]`` says which ran and
            ``info["jit_fallback"]`` why. Off by default: the function evaluations are 8 %
            of an IPOPT call here (the JIT brings them to 2-3 %), and compiling adds 4-5 s to
            each build; the rest is IPOPT's own (``results/README.md``, "Performance").
        u_joint_rows: How each leg U joint's limits |phi_x|, |phi_y| <= max (Eq. 20-23) are
            written: ``"sides"`` (default), a row for each side of each angle, 4 a leg;
            ``"paired"``, one row for each angle, in squares of the leg direction's
            components, 2 a leg (the same feasible set wherever the cone holds; 36 fewer
            rows for the paper's robot). Measured on 150 random targets, back to back:
            ``"paired"`` is 10-30 % faster (straight 9.0 -> 7.2 ms, nearby starts 3.1 -> 2.6
            ms) with the same statuses, but on the workspace sweep it converges on 3 fewer
            of the 384 targets with a vertical normal, and on trajectory 1 one warm start
            on a limit takes 542 iterations. The default keeps the more robust form; the
            option run (``hretr-bench run ipopt_options``) finds the same 3 targets lost.
        objective: Which of the target's answers to find (:func:`~hretr_bench.solvers.
            _nlp.build_nlp`): ``"motion"``, the least motion from the start (default);
            ``"margin"``, the largest worst normalised margin (a slack variable t that
            every limit keeps, maximised; :func:`hretr_bench.redundancy.
            normalised_margins`); ``"bend"``, the least total bend sum theta_k. The last
            two add 1e-4 ||q - q0||^2, so that their optimum is unique.
    """

    optimality_tol: float = 1e-8
    backoff: float = 1e-10
    linear_solver: str = "mumps"
    mu_strategy: str = "adaptive"
    hessian_approximation: str = "exact"
    record_history: bool = True
    ipopt_options: tuple = ()
    warm_start: bool = True
    jit: bool = False
    u_joint_rows: str = "sides"
    objective: str = "motion"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "optimality_tol", as_positive("optimality_tol", self.optimality_tol)
        )
        object.__setattr__(self, "backoff", as_non_negative("backoff", self.backoff))
        as_choice("linear_solver", self.linear_solver, LINEAR_SOLVERS)
        as_choice("mu_strategy", self.mu_strategy, ("adaptive", "monotone"))
        as_choice("hessian_approximation", self.hessian_approximation, ("exact", "limited-memory"))
        object.__setattr__(self, "record_history", as_flag("record_history", self.record_history))
        object.__setattr__(self, "warm_start", as_flag("warm_start", self.warm_start))
        object.__setattr__(self, "jit", as_flag("jit", self.jit))
        as_choice("u_joint_rows", self.u_joint_rows, U_JOINT_ROWS)
        as_choice("objective", self.objective, OBJECTIVES)
        if self.objective == "margin" and self.u_joint_rows != "sides":
            raise InputError("objective='margin' needs u_joint_rows='sides'")
        extra = self.ipopt_options
        try:
            pairs = tuple(sorted(dict(extra).items()))
        except (TypeError, ValueError):
            raise InputError(
                f"ipopt_options must be a mapping of IPOPT option names to values, got {extra!r}"
            ) from None
        for name, value in pairs:
            if not isinstance(name, str) or not isinstance(value, (str, int, float)):
                raise InputError(f"ipopt_options: {name!r} = {value!r} is not a name and value")
        object.__setattr__(self, "ipopt_options", pairs)

    @classmethod
    def from_options(cls, **options) -> IpoptSettings:
        return settings_from_options(cls, "ipopt", options)


@dataclass
class _Built:
    solver: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    n_eq: int
    build_time_s: float
    callback: object
    jit: bool = False  # the NLP's functions were compiled (else CasADi's SX VM runs them)
    jit_fallback: str = ""  # why a requested JIT did not run
    keep: tuple = ()  # CasADi callbacks the solver calls, kept alive with it


# IPOPT's options for a start near the answer: take the start as it is (no push into the
# interior of the bounds) and begin with a small barrier parameter.
WARM_START_OPTIONS = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
    "mu_init": 1e-5,
}
# IPOPT's own iteration cap in a built solver: a call's cap is the iteration callback's
# (IterateRecorder.limit), so that one solver serves every max_iter.
BUILT_MAX_ITER = 100_000


class _Solvers:
    """The built solvers of one NLP (a robot, settings, tolerance, target kind, limits on
    or off, and a scene's structure: its obstacle count; the obstacles themselves are
    parameters): IPOPT from a cold start and with its warm-start options, each built the
    first time it is asked for. Neither the iteration cap nor the start kind is a key, so
    that a warm-up call builds what the timed calls use."""

    def __init__(self, robot, key: tuple, collision_model) -> None:
        self.robot, self.key, self.collision_model = robot, key, collision_model
        self._built: dict = {}

    def get(self, warm: bool) -> tuple[_Built, float]:
        """(the solver for a warm or cold start, the seconds this call spent building it)."""
        if warm in self._built:
            return self._built[warm], 0.0
        built = _build(self.robot, *self.key, self.collision_model, warm_start=warm)
        self._built[warm] = built
        return built, built.build_time_s


def _build(
    robot,
    settings: IpoptSettings,
    tol_m: float,
    with_normal: bool,
    constraints: bool,
    n_obstacles: int,
    collision_model=None,
    warm_start: bool = False,
) -> _Built:
    """The NLP solver for these settings, built in CasADi SX (kept by the caller); with a
    scene of ``n_obstacles``, its clearance as rows of the distance core
    (:class:`~hretr_bench.solvers._nlp.ClearanceRows`) and the NLP in MX around them."""
    check_available()
    start = time.perf_counter()
    if settings.objective == "margin" and not constraints:
        raise InputError("objective='margin' needs the limits (constraints=True)")
    if settings.objective == "margin" and n_obstacles:
        raise InputError("the margin objective does not take a scene's clearance")
    rows = build_nlp(
        robot, with_normal, constraints, settings.backoff, settings.u_joint_rows, settings.objective
    )
    nlp, lbg, ubg, keep = rows.as_dict(), rows.lbg, rows.ubg, ()
    if n_obstacles:
        nlp, lbg, ubg, keep = _with_clearance(rows, robot, collision_model, n_obstacles)
    viol = min(tol_m / 2.0, 1e-10)
    opts = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": settings.optimality_tol,
        "ipopt.constr_viol_tol": viol,
        "ipopt.acceptable_constr_viol_tol": viol,
        "ipopt.bound_relax_factor": 0.0,
        "ipopt.linear_solver": settings.linear_solver,
        "ipopt.mu_strategy": settings.mu_strategy,
        "ipopt.hessian_approximation": settings.hessian_approximation,
        "ipopt.max_iter": BUILT_MAX_ITER,
        **({f"ipopt.{k}": v for k, v in WARM_START_OPTIONS.items()} if warm_start else {}),
        **{f"ipopt.{name}": value for name, value in settings.ipopt_options},
    }
    callback = IterateRecorder(
        rows.x.numel(), lbg.size, nlp["p"].numel(), record=settings.record_history
    )
    opts["iteration_callback"] = callback
    jit, fallback = False, ""
    if settings.jit:
        compiler = c_compiler()
        if compiler is None:
            fallback = "no C compiler (cc, gcc or clang) on PATH"
        else:
            jit_opts = {
                "jit": True,
                "compiler": "shell",
                "jit_cleanup": False,  # the folder goes at exit, files and all
                "jit_options": {
                    "compiler": compiler,
                    "flags": ["-O2"],
                    "verbose": False,
                    "cleanup": False,
                },
            }
            # CasADi writes the generated C into the working directory: build in a
            # folder of its own (removed at exit), so that no file lands in the user's.
            folder = tempfile.mkdtemp(prefix="hretr-ipopt-jit-")
            atexit.register(shutil.rmtree, folder, True)
            try:
                with contextlib.chdir(folder):
                    solver = ca.nlpsol("hretr_ipopt", "ipopt", nlp, {**opts, **jit_opts})
                jit = True
            except RuntimeError as exc:  # the compiler failed: the VM instead
                fallback = f"{compiler} failed: {str(exc).splitlines()[-1][:200]}"
    if not jit:
        solver = ca.nlpsol("hretr_ipopt", "ipopt", nlp, opts)
    return _Built(
        solver=solver,
        lbg=lbg,
        ubg=ubg,
        lbx=rows.lbx,
        ubx=rows.ubx,
        n_eq=rows.n_eq,
        build_time_s=time.perf_counter() - start,
        callback=callback,
        jit=jit,
        jit_fallback=fallback,
        keep=keep,
    )


def _with_clearance(rows, robot, model, n_obstacles: int):
    """The NLP of ``rows`` (SX) in MX with a scene's clearance rows appended, every pair
    ``distance >= safety + 2 CLEARANCE_AIM_M``, the packed scene after the parameters:
    (its nlpsol dict, lbg, ubg, the callbacks to keep alive)."""
    from hretr_bench.collision import CLEARANCE_AIM_M  # noqa: PLC0415

    clearance = ClearanceRows(robot, model, n_obstacles)
    base = ca.Function("hretr_nlp", [rows.x, rows.params], [rows.f, rows.g])
    x = ca.MX.sym("x", rows.x.numel())
    p = ca.MX.sym("p", rows.params.numel())
    scene = ca.MX.sym("scene", clearance.n_params)
    f, g = base(x, p)
    nlp = {"x": x, "p": ca.vertcat(p, scene), "f": f,
           "g": ca.vertcat(g, clearance(x[: robot.nq], scene))}  # fmt: skip
    target = model.safety_m + 2.0 * CLEARANCE_AIM_M
    lbg = np.concatenate([rows.lbg, np.full(clearance.n_rows, target)])
    ubg = np.concatenate([rows.ubg, np.full(clearance.n_rows, np.inf)])
    return nlp, lbg, ubg, (clearance, base)


def ipopt_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with IPOPT through CasADi (see the module docstring for the NLP).

    Returns IPOPT's iterate, its iteration count, the tip error of each iterate (if
    ``record_history``), and in ``info`` IPOPT's return status, the time of the nlpsol call
    alone (``ipopt_time_s``) and of its function evaluations (``nlp_eval_time_s``), and
    the NLP build time (``build_time_s``, 0 when a built solver was reused: one is built
    per robot, settings, tolerance, target kind and scene structure, for cold and warm
    starts). One call from the problem's start: a failed warm start is the framework's to
    restart (``solve(..., restarts=N)``), as for every solver.
    """
    from hretr_bench.collision import split_clearance  # noqa: PLC0415

    settings = IpoptSettings.from_options(**options)
    robot = problem.robot
    target = problem.target
    with_normal = target.normal is not None
    # the NLP of every limit but a scene's clearance, whose rows are the distance core's
    free, clearance = split_clearance(robot)
    n_obstacles = 0 if clearance is None else len(clearance.scene)
    model = None if clearance is None else clearance.model
    key = (settings, problem.tol_m, with_normal, problem.constraints, n_obstacles)
    solvers = free.memo(("ipopt", *key, model), lambda: _Solvers(free, key, model))
    warm = settings.warm_start and not np.array_equal(problem.q0, robot.q_home())
    built, build_time = solvers.get(warm)
    built.callback.start(problem.max_iter)
    x0 = problem.q0
    if built.lbx.size > x0.size:  # the margin objective's slack t, from 0
        x0 = np.append(x0, 0.0)
    p = parameters(target, problem.q0)
    if clearance is not None:
        from hretr_bench.distance import pack_scene  # noqa: PLC0415 - numba

        p = np.concatenate([p, pack_scene(clearance.core(robot).scene)])
    start = time.perf_counter()
    sol = built.solver(
        x0=np.clip(x0, built.lbx, built.ubx),
        p=p,
        lbg=built.lbg,
        ubg=built.ubg,
        lbx=built.lbx,
        ubx=built.ubx,
    )
    call_time = time.perf_counter() - start
    stats = built.solver.stats()
    nq = robot.nq
    iterates = [x[:nq] for x in built.callback.iterates[1:]]
    iterates = _one_per_iteration(iterates, stats)
    q = np.array(sol["x"]).ravel()[:nq]
    return_status = stats.get("return_status", "unknown")
    info = {"warm_start_options": warm, "jit": built.jit}
    if built.jit_fallback:
        info["jit_fallback"] = built.jit_fallback
    history = np.array([geo.norm3(robot.end_position(x) - target.position) for x in iterates])
    return SolverOutput(
        q=q,
        iterations=int(stats.get("iter_count", 0)),
        history=history,
        status=_STATUS.get(return_status, Status.FAILED),
        info={
            "ipopt_status": return_status,
            "ipopt_time_s": call_time,
            "nlp_eval_time_s": _eval_time(stats),
            "build_time_s": build_time,
            **info,
        },
    )


def _one_per_iteration(iterates: list, stats: dict) -> list:
    """The callback's iterates, one per IPOPT iteration: entering its restoration phase,
    IPOPT calls back once more with the iterate unchanged (a zero step), so such repeats are
    dropped, oldest first, until the count is IPOPT's."""
    count = int(stats.get("iter_count", len(iterates)))
    out = list(iterates)
    i = 1
    while len(out) > count and i < len(out):
        if np.array_equal(out[i], out[i - 1]):
            del out[i]
        else:
            i += 1
    return out


def _eval_time(stats: dict) -> float:
    return float(sum(v for k, v in stats.items() if k.startswith("t_wall_nlp")))
