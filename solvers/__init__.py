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
_MISSING: dict[str, str] = {}  # solver name -> why it is not available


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
        if isinstance(name, str) and name in _MISSING:
            raise UnknownSolverError(
                f"solver {name!r} is not available: {_MISSING[name]}"
            ) from None
        raise UnknownSolverError(
            f"unknown solver {name!r}; available: {', '.join(available()) or '(none)'}"
        ) from None


from solvers import dls, fabrik  # noqa: E402  (they import the model only)

register("fabrik", fabrik.fabrik_solve_problem)
register("dls", dls.dls_solve_problem)

try:
    from solvers import ipopt  # noqa: E402
except ImportError as exc:  # CasADi missing or broken
    _MISSING["ipopt"] = f"it needs CasADi ({exc}); install it with: pip install casadi"
else:
    register("ipopt", ipopt.ipopt_solve_problem)

__all__ = ["Problem", "SolverOutput", "UnknownSolverError", "available", "get", "register"]
