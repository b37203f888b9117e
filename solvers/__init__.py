"""The solver registry: one module per solver, one interface, explicit registration.

A solver module defines ``<name>_solve_problem(problem, **options) -> SolverOutput`` for one
validated :class:`~hretr_bench.problem.Problem`, and may define
``<name>_solve_batch(batch, workers=None, **options) -> BatchOutput`` for a
:class:`~hretr_bench.problem.BatchProblem` (``workers``: the threads it may use); without
one, a batch is solved target by target through the one-target function
(:meth:`Solver.solve_batch`). Unknown options raise ``ValueError``. The framework, not
the solver, judges the answer.

Solver modules are imported on first use, so that importing the package does not load
numba or CasADi. A solver whose dependency is missing is listed by :func:`unavailable` with
the reason and the install line, and asking for it raises :class:`UnknownSolverError`
saying so.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hretr_bench.problem import BatchProblem, Problem
from hretr_bench.result import BatchOutput, SolverOutput, Status
from hretr_bench.validation import InputError, as_count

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
class Solver:
    """A registered solver: its name and its one-target (and optional batch) function."""

    name: str
    solve: SolveFunction
    batch: BatchFunction | None = None

    def __call__(self, problem: Problem, **options) -> SolverOutput:
        return self.solve(problem, **options)

    def solve_batch(
        self, batch: BatchProblem, workers: int | None = None, **options
    ) -> BatchOutput:
        """Solve every target of ``batch``: the solver's batch function if it has one (it
        takes ``workers``, the threads to use; None: every core), otherwise one target at a
        time in this thread (a path starting each from the previous answer)."""
        if self.batch is not None:
            return self.batch(batch, workers=workers, **options)
        if workers is not None:
            as_count("workers", workers)
        N = len(batch)
        Q = np.empty((N, batch.robot.nq))
        iterations = np.empty(N, dtype=np.int64)
        status = np.empty(N, dtype=object)
        for i in range(N):
            start = Q[i - 1] if batch.chain and i > 0 else None
            out = self.solve(batch.problem(i, start), **options)
            Q[i], iterations[i], status[i] = out.q, out.iterations, Status(out.status).value
        return BatchOutput(Q, iterations, status.astype(str))


@dataclass(frozen=True)
class _Lazy:
    """A solver of this package, imported on first use."""

    module: str  # relative to this package
    solve: str  # name of its one-target function
    batch: str | None  # name of its batch function
    requires: tuple[str, ...]  # top-level imports it needs
    install: str  # how to install them
    environment: str | None = None  # a variable naming an interpreter of its own, if any


_BUILTIN = {
    "fabrik": _Lazy(".fabrik", "fabrik_solve_problem", "fabrik_solve_batch", ("numba",), "numba"),
    "dls": _Lazy(".dls", "dls_solve_problem", None, ("numba",), "numba"),
    "fabrik-plus": _Lazy(".fabrik_plus", "fabrik_plus_solve_problem", None, ("numba",), "numba"),
    "ipopt": _Lazy(".ipopt", "ipopt_solve_problem", None, ("casadi",), "casadi"),
    "sqp": _Lazy(".sqp", "sqp_solve_problem", None, ("numba", "casadi", "daqp"), "daqp"),
    "dls-qp": _Lazy(".dls_qp", "dls_qp_solve_problem", None, ("numba", "casadi", "daqp"), "daqp"),
}
# Outside IK libraries, each an optional extra (``solvers/peer_*.py``): judged like every
# solver, but they know only the URDF's joint box of the mechanism's limits.
_PEERS = {
    "pink": _Lazy(
        ".peer_pink", "pink_solve_problem", None, ("pink", "qpsolvers"), '"hretr-bench[pink]"'
    ),
    "pink-limits": _Lazy(
        ".peer_pink",
        "pink_limits_solve_problem",
        None,
        ("pink", "qpsolvers"),
        '"hretr-bench[pink]"',
    ),
}
_PEERS["ikpy"] = _Lazy(".peer_ikpy", "ikpy_solve_problem", None, ("ikpy",), '"hretr-bench[ikpy]"')
_PEERS["trac-ik"] = _Lazy(
    ".peer_tracik", "tracik_solve_problem", None, ("trac_ik", "pytracik"), '"hretr-bench[trac-ik]"'
)
_PEERS["rtb"] = _Lazy(
    ".peer_rtb", "rtb_solve_problem", None, ("roboticstoolbox",), '"hretr-bench[rtb]"'
)
_PEERS["pybullet"] = _Lazy(
    ".peer_pybullet", "pybullet_solve_problem", None, ("pybullet",), '"hretr-bench[pybullet]"'
)
# placo pins pin==3.8.0: it runs in a Python of its own, named by HRETR_PLACO_PYTHON.
_PEERS["placo"] = _Lazy(
    ".peer_placo",
    "placo_solve_problem",
    None,
    (),
    "placo in a venv of its own: python -m venv .placo && .placo/bin/pip install placo && "
    'export HRETR_PLACO_PYTHON="$PWD/.placo/bin/python"',
    environment="HRETR_PLACO_PYTHON",
)
_BUILTIN.update(_PEERS)
PEERS = tuple(_PEERS)
_REGISTRY: dict[str, Solver] = {}
_MISSING: dict[str, str] = {}  # solver name -> why it is not available


def register(name: str, solve: SolveFunction, batch: BatchFunction | None = None) -> None:
    """Add a solver under ``name``: ``solve(problem, **options) -> SolverOutput`` and,
    optionally, ``batch(batch_problem, **options) -> BatchOutput``."""
    if not isinstance(name, str) or not name:
        raise InputError(f"a solver name must be a non-empty string, got {name!r}")
    _REGISTRY[name] = Solver(name, solve, batch)
    _MISSING.pop(name, None)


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
                register(name, getattr(module, spec.solve), batch)
                return _REGISTRY[name]
    _MISSING[name] = reason
    return None


def available() -> list[str]:
    """Names of the solvers that can run here, sorted (built-in ones checked without
    importing their dependencies)."""
    names = set(_REGISTRY)
    for name, spec in _BUILTIN.items():
        if name not in _MISSING and _missing_requirement(spec) is None:
            names.add(name)
    return sorted(names)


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
    """Names of the outside-library peers that can run here (a subset of
    :func:`available`); the others are in :func:`unavailable` with their install line."""
    return [name for name in available() if name in PEERS]


__all__ = [
    "PEERS",
    "PeerRunnerError",
    "Solver",
    "UnknownSolverError",
    "available",
    "get",
    "peers",
    "register",
    "unavailable",
]
