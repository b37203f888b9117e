"""The solver registry: one module per solver, one interface, one registration each.

A solver module defines ``<name>_solve_problem(problem, **options) -> SolverOutput`` for one
validated :class:`~hretr_bench.problem.Problem`, and may define a batch function
``<name>_solve_batch(batch, **options) -> BatchOutput`` for a
:class:`~hretr_bench.problem.BatchProblem` (taking ``workers``, the threads it may use, if
its signature names it); without one, a batch is solved target by target through the
one-target function (:meth:`Solver.solve_batch`). Unknown options raise ``ValueError``.
The framework, not the solver, judges the answer, and owns every restart.

A registration says what a solver is and what it takes (:class:`Declaration`): ours or an
outside library's (a peer), whether it has a batch path, which of the shared options
(:data:`SHARED_OPTIONS`) it accepts, and the options its timing runs use. The experiments,
the sweep, perf and the command line take their solver lists from here, by those
properties (:func:`select`), in registration order: a new solver is its module plus one
registration (:func:`register`, or an entry of ``_BUILTIN`` for this package's own).

Solver modules are imported on first use, so that importing the package does not load
numba or CasADi. A solver whose dependency is missing is listed by :func:`unavailable` with
the reason and the install line, and asking for it raises :class:`UnknownSolverError`
saying so.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from hretr_bench.problem import BatchProblem, Problem
from hretr_bench.result import BatchOutput, SolverOutput, Status
from hretr_bench.validation import InputError, as_count

# The options every solver is asked about, whichever takes them: which of a target's answers
# to find (``objective``: "motion", "margin", "bend") and the margin polish after convergence
# (``polish="margin"``). A solver that takes none of them refuses it by name. ``scene``: it
# keeps clear of a scene's obstacles (``solve(..., scene=)`` gives the scene's clearance to
# every solver as a limit of the problem's robot; one that does not take it is judged by it
# all the same, as the obstacle-unaware baseline).
SHARED_OPTIONS = ("objective", "polish", "scene")

SolveFunction = Callable[..., SolverOutput]
BatchFunction = Callable[..., BatchOutput]


class UnknownSolverError(InputError):
    """Raised for a solver name that is not registered or not available; the message lists
    the available ones, or says what to install."""


class PeerRunnerError(RuntimeError):
    """An outside library run in a process of its own (``placo``) could not start it, or
    its runner answered what is not its protocol; the message names the interpreter, in one
    line. The command line reports it as it does bad input (one line, exit status 2)."""


@dataclass(frozen=True)
class Declaration:
    """What a registration says of a solver, known before its module is imported.

    Attributes:
        peer: An outside IK library through its adapter (``solvers/peer_*.py``), which
            knows only the URDF's joint box of the mechanism's limits; False: one of ours.
        batch: It has a batch path of its own (a compiled kernel over many targets).
        takes: The shared options (:data:`SHARED_OPTIONS`) it accepts.
        timing_options: The options its timing runs use (IPOPT's without the per-iteration
            history callback), beside its defaults.
        variants: Named sets of its own options that the timing runs (``perf``) measure
            beside its default, each as ``<name>-<variant>`` (FABRIK's NumPy reference,
            IPOPT's compiled functions).
    """

    peer: bool = False
    batch: bool = False
    takes: frozenset = frozenset()
    timing_options: Mapping = field(default_factory=lambda: MappingProxyType({}))
    variants: Mapping = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        takes = frozenset((self.takes,) if isinstance(self.takes, str) else self.takes)
        unknown = sorted(takes - set(SHARED_OPTIONS))
        if unknown:
            raise InputError(f"takes: unknown shared option(s) {unknown}; known: {SHARED_OPTIONS}")
        object.__setattr__(self, "takes", takes)
        object.__setattr__(self, "timing_options", MappingProxyType(dict(self.timing_options)))
        variants = {str(k): MappingProxyType(dict(v)) for k, v in dict(self.variants).items()}
        object.__setattr__(self, "variants", MappingProxyType(variants))


@dataclass(frozen=True)
class Solver:
    """A registered solver: its name, its one-target and optional batch functions, and its
    :class:`Declaration`."""

    name: str
    solve: SolveFunction
    batch: BatchFunction | None = None
    declaration: Declaration = Declaration()
    batch_takes_workers: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        takes = self.batch is not None and _takes_workers(self.batch)
        object.__setattr__(self, "batch_takes_workers", takes)

    @property
    def peer(self) -> bool:
        return self.declaration.peer

    @property
    def takes(self) -> frozenset:
        return self.declaration.takes

    def __call__(self, problem: Problem, **options) -> SolverOutput:
        return self.solve(problem, **options)

    def solve_batch(
        self, batch: BatchProblem, workers: int | None = None, **options
    ) -> BatchOutput:
        """Solve every target of ``batch``: the solver's batch function if it has one
        (given ``workers``, the threads to use, None: every core, where its signature names
        them), otherwise one target at a time in this thread (a path starting each from the
        previous answer)."""
        if workers is not None:
            as_count("workers", workers)
        if self.batch is not None:
            if self.batch_takes_workers:
                return self.batch(batch, workers=workers, **options)
            return self.batch(batch, **options)
        N = len(batch)
        Q = np.empty((N, batch.robot.nq))
        iterations = np.empty(N, dtype=np.int64)
        status = np.empty(N, dtype=object)
        for i in range(N):
            start = Q[i - 1] if batch.chain and i > 0 else None
            out = self.solve(batch.problem(i, start), **options)
            Q[i], iterations[i], status[i] = out.q, out.iterations, Status(out.status).value
        return BatchOutput(Q, iterations, status.astype(str))


def _takes_workers(function) -> bool:
    """Whether a batch function names a ``workers`` parameter (``**options`` are the
    solver's settings, which a thread count is not)."""
    return "workers" in inspect.signature(function).parameters


@dataclass(frozen=True)
class _Lazy:
    """A solver of this package, imported on first use: its registration."""

    module: str  # relative to this package
    solve: str  # name of its one-target function
    batch: str | None  # name of its batch function
    requires: tuple[str, ...]  # top-level imports it needs
    install: str  # how to install them
    declaration: Declaration = Declaration()
    environment: str | None = None  # a variable naming an interpreter of its own, if any


def _ours_spec(
    module, solve, requires, install, batch=None, takes=(), timing=None, variants=None
) -> _Lazy:
    declaration = Declaration(
        batch=batch is not None, takes=takes, timing_options=timing or {}, variants=variants or {}
    )
    return _Lazy(module, solve, batch, requires, install, declaration)


def _peer_spec(module, solve, requires, install, environment=None, takes=()) -> _Lazy:
    declaration = Declaration(peer=True, takes=takes)
    return _Lazy(module, solve, None, requires, install, declaration, environment)


# This package's solvers, in the order of the comparison's tables: the paper's method and
# its robust composition, the damped least squares, the optimisers.
_BUILTIN = {
    "fabrik": _ours_spec(
        ".fabrik", "fabrik_solve_problem", ("numba",), "numba",
        batch="fabrik_solve_batch", takes=("polish", "scene"),
        variants={"reference": {"backend": "reference"}},
    ),
    "fabrik-plus": _ours_spec(
        ".fabrik_plus", "fabrik_plus_solve_problem", ("numba",), "numba",
        takes=("polish", "scene"),
    ),
    "dls": _ours_spec(".dls", "dls_solve_problem", ("numba",), "numba"),
    "dls-qp": _ours_spec(
        ".dls_qp", "dls_qp_solve_problem", ("numba", "casadi", "daqp"), "daqp", takes=("scene",)
    ),
    "sqp": _ours_spec(
        ".sqp", "sqp_solve_problem", ("numba", "casadi", "daqp"), "daqp",
        takes=("objective", "scene"),
    ),
    "ipopt": _ours_spec(
        ".ipopt", "ipopt_solve_problem", ("casadi",), "casadi",
        takes=("objective", "scene"), timing={"record_history": False},
        # its functions compiled by CasADi's JIT; each leg U joint's limits as one row each
        variants={"jit": {"jit": True}, "paired": {"u_joint_rows": "paired"}},
    ),
    # Outside IK libraries, each an optional extra (``solvers/peer_*.py``): judged like every
    # solver, but they know only the URDF's joint box of the mechanism's limits.
    # pink: told of a scene (its SelfCollisionBarrier on the URDF's geometry and the obstacles)
    "pink": _peer_spec(
        ".peer_pink", "pink_solve_problem", ("pink", "qpsolvers"), '"hretr-bench[pink]"',
        takes=("scene",),
    ),
    "pink-limits": _peer_spec(
        ".peer_pink", "pink_limits_solve_problem", ("pink", "qpsolvers"), '"hretr-bench[pink]"',
        takes=("scene",),
    ),
    "ikpy": _peer_spec(".peer_ikpy", "ikpy_solve_problem", ("ikpy",), '"hretr-bench[ikpy]"'),
    "trac-ik": _peer_spec(
        ".peer_tracik", "tracik_solve_problem", ("trac_ik", "pytracik"), '"hretr-bench[trac-ik]"'
    ),
    "rtb": _peer_spec(
        ".peer_rtb", "rtb_solve_problem", ("roboticstoolbox",), '"hretr-bench[rtb]"'
    ),
    "pybullet": _peer_spec(
        ".peer_pybullet", "pybullet_solve_problem", ("pybullet",), '"hretr-bench[pybullet]"'
    ),
    # MuJoCo's mink: told of a scene (its CollisionAvoidanceLimit on the obstacles' geoms)
    "mink": _peer_spec(
        ".peer_mink", "mink_solve_problem", ("mink", "mujoco", "qpsolvers"),
        '"hretr-bench[mink]"', takes=("scene",),
    ),
    # placo pins pin==3.8.0: it runs in a Python of its own, named by HRETR_PLACO_PYTHON.
    "placo": _peer_spec(
        ".peer_placo",
        "placo_solve_problem",
        (),
        "placo in a venv of its own: python -m venv .placo && .placo/bin/pip install placo && "
        'export HRETR_PLACO_PYTHON="$PWD/.placo/bin/python"',
        environment="HRETR_PLACO_PYTHON",
    ),
}  # fmt: skip
PEERS = tuple(name for name, spec in _BUILTIN.items() if spec.declaration.peer)
_REGISTRY: dict[str, Solver] = {}
_ORDER: list[str] = list(_BUILTIN)  # every name, in registration order
_MISSING: dict[str, str] = {}  # solver name -> why it is not available


def register(
    name: str,
    solve: SolveFunction,
    batch: BatchFunction | None = None,
    *,
    peer: bool = False,
    takes=(),
    timing_options: Mapping | None = None,
    variants: Mapping | None = None,
) -> Solver:
    """Add a solver under ``name`` (after the others; in its place where it replaces one):
    ``solve(problem, **options) -> SolverOutput`` and, optionally, ``batch(batch_problem,
    **options) -> BatchOutput`` (with ``workers=`` if its signature names it). ``peer``,
    ``takes``, ``timing_options`` and ``variants`` are its :class:`Declaration`: every
    experiment where its properties fit then runs it. Returns the registered
    :class:`Solver`."""
    if not isinstance(name, str) or not name:
        raise InputError(f"a solver name must be a non-empty string, got {name!r}")
    if not callable(solve) or (batch is not None and not callable(batch)):
        raise InputError(f"register({name!r}): solve and batch must be callables")
    declaration = Declaration(
        peer=bool(peer),
        batch=batch is not None,
        takes=takes,
        timing_options=timing_options or {},
        variants=variants or {},
    )
    _REGISTRY[name] = Solver(name, solve, batch, declaration)
    _MISSING.pop(name, None)
    if name not in _ORDER:
        _ORDER.append(name)
    return _REGISTRY[name]


def unregister(name: str) -> None:
    """Remove a solver that :func:`register` added (a built-in one is only unloaded: it is
    loaded again on its next use)."""
    if name not in _REGISTRY and name not in _BUILTIN:
        raise UnknownSolverError(f"unknown solver {name!r}; available: {', '.join(available())}")
    _REGISTRY.pop(name, None)
    if name not in _BUILTIN:
        _ORDER.remove(name)


def _missing_requirement(spec: _Lazy) -> str | None:
    if spec.environment is not None and not os.environ.get(spec.environment, "").strip():
        return (
            f"it runs in a Python of its own, named by {spec.environment}, which is not set; "
            f"{spec.install}"
        )
    for module in spec.requires:
        if importlib.util.find_spec(module) is None:
            return (
                f"it needs {module}, which is not installed; install it with: "
                f"pip install {spec.install}"
            )
    return None


def _load(name: str) -> Solver | None:
    """Import a built-in solver's module and register it; None (and the reason kept) if its
    dependencies are missing or fail to import."""
    spec = _BUILTIN[name]
    reason = _missing_requirement(spec)
    if reason is None:
        try:
            module = importlib.import_module(spec.module, __name__)
        except ImportError as exc:  # installed but broken
            reason = f"importing it failed ({exc}); reinstall with: pip install {spec.install}"
        else:
            check = getattr(module, "check_available", None)
            try:
                if check is not None:
                    check()
            except RuntimeError as exc:
                reason = str(exc)
            else:
                batch = getattr(module, spec.batch) if spec.batch else None
                _REGISTRY[name] = Solver(name, getattr(module, spec.solve), batch, spec.declaration)
                return _REGISTRY[name]
    _MISSING[name] = reason
    return None


def _can_run(name: str) -> bool:
    if name in _REGISTRY:
        return True
    return name not in _MISSING and _missing_requirement(_BUILTIN[name]) is None


def available() -> list[str]:
    """Names of the solvers that can run here, sorted (built-in ones checked without
    importing their dependencies)."""
    return sorted(name for name in _ORDER if _can_run(name))


def declaration(name: str) -> Declaration:
    """What the registration of ``name`` says (:class:`Declaration`), without importing it;
    ``UnknownSolverError`` for a name never registered."""
    if name in _REGISTRY:
        return _REGISTRY[name].declaration
    if name in _BUILTIN:
        return _BUILTIN[name].declaration
    raise UnknownSolverError(f"unknown solver {name!r}; available: {', '.join(available())}")


def select(*, peer: bool | None = False, takes=(), batch: bool | None = None) -> list[str]:
    """The solvers that can run here and fit the properties, in registration order: ours
    (``peer=False``, the default), the peers (``True``) or both (None); those that take
    every option named in ``takes``; those with a batch path of their own (``batch=True``)
    or without (False) or either (None)."""
    wanted = frozenset((takes,) if isinstance(takes, str) else takes)
    out = []
    for name in _ORDER:
        d = declaration(name)
        if peer is not None and d.peer != peer:
            continue
        if not wanted <= d.takes or (batch is not None and d.batch != batch):
            continue
        if _can_run(name):
            out.append(name)
    return out


def ours() -> list[str]:
    """This package's solvers and every one registered as not a peer, in registration
    order: the comparison's rows."""
    return select(peer=False)


def unavailable() -> dict[str, str]:
    """Built-in solvers that cannot run here, each with the reason and the install line."""
    for name, spec in _BUILTIN.items():
        if name not in _REGISTRY and name not in _MISSING:
            reason = _missing_requirement(spec)
            if reason is not None:
                _MISSING[name] = reason
    return dict(sorted(_MISSING.items()))


def get(name: str) -> Solver:
    """The solver registered as ``name`` (imported on first use); ``UnknownSolverError`` if
    there is none or it cannot run here. The :class:`Solver` is callable as its one-target
    function."""
    if isinstance(name, str):
        if name in _REGISTRY:
            return _REGISTRY[name]
        if name in _BUILTIN and name not in _MISSING and _load(name) is not None:
            return _REGISTRY[name]
        if name in _MISSING:
            raise UnknownSolverError(f"solver {name!r} is not available: {_MISSING[name]}")
    raise UnknownSolverError(
        f"unknown solver {name!r}; available: {', '.join(available()) or '(none)'}"
    )


def peers() -> list[str]:
    """Names of the outside-library peers that can run here, in registration order (a
    subset of :func:`available`); the others are in :func:`unavailable` with their install
    line."""
    return select(peer=True)


__all__ = [
    "PEERS",
    "SHARED_OPTIONS",
    "Declaration",
    "PeerRunnerError",
    "Solver",
    "UnknownSolverError",
    "available",
    "declaration",
    "get",
    "ours",
    "peers",
    "register",
    "select",
    "unavailable",
    "unregister",
]
