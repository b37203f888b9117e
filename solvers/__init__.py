"""The solver registry: one module per solver, one signature, explicit registration.

Every solver is a function ``<name>_solve_problem(problem, **options) -> SolverOutput``
taking a validated :class:`hretr_bench.problem.Problem`; unknown options raise
``ValueError``. The framework, not the solver, judges the answer.
"""

from __future__ import annotations

from collections.abc import Callable

from hretr_bench.problem import Problem
from hretr_bench.result import SolverOutput

SolveFunction = Callable[..., SolverOutput]

_REGISTRY: dict[str, SolveFunction] = {}


class UnknownSolverError(ValueError):
    """Raised for a solver name that is not registered; the message lists the known ones."""


def register(name: str, function: SolveFunction) -> None:
    """Add a solver under ``name`` (used by this package's own modules)."""
    _REGISTRY[name] = function


def available() -> list[str]:
    """Names of the registered solvers, sorted."""
    return sorted(_REGISTRY)


def get(name: str) -> SolveFunction:
    """The solve function registered as ``name``; ``UnknownSolverError`` if there is none."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownSolverError(
            f"unknown solver {name!r}; available: {', '.join(available()) or '(none)'}"
        ) from None


from solvers import fabrik  # noqa: E402  (registered below; it imports the model only)

register("fabrik", fabrik.fabrik_solve_problem)

__all__ = ["Problem", "SolverOutput", "UnknownSolverError", "available", "get", "register"]
