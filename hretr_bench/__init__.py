"""hretr-bench: inverse displacement of a hyper-redundant elephant's trunk robot.

Layers, bottom up; each imports only those below it:

1. the model -- :class:`Robot` and :class:`Module` (``robot``), ``geometry``, the limits
   every answer is judged by, each one object (:class:`Limit`, ``limits``), their report
   (``constraints``, with ``margins``, the compiled worst margin), ``parameters``,
   ``urdf``, ``paper``, ``validation``, the problem generators of ``targets``, and the
   obstacles: :class:`Scene` and :class:`Obstacle` (``scene``), the collision model and
   the clearance limit (``collision``, coal through Pinocchio);
2. the records -- :class:`Target`, :class:`Problem`, :class:`BatchProblem` (``target``,
   ``problem``) and :class:`Result`, :class:`BatchResult` with the judges (``result``);
3. the solvers -- ``hretr_bench.solvers``, one module per solver behind one registry;
4. the entry points -- :func:`solve` and :func:`solve_batch` (``api``), and
   :func:`solutions`, many distinct answers to one target (``redundancy``);
5. the experiments -- ``hretr_bench.experiments``, one module per experiment;
6. the command line -- ``hretr_bench.cli``.

Importing the model loads NumPy and Pinocchio only: the entry points below are loaded on
first use, and each solver's own dependencies (numba, SciPy, CasADi) when it is first used.
"""

import importlib

from hretr_bench.constraints import ConstraintReport, Violation
from hretr_bench.limits import Limit, Row
from hretr_bench.problem import BatchProblem, Problem
from hretr_bench.result import BatchResult, Result, SolverOutput, Status
from hretr_bench.robot import Module, Robot
from hretr_bench.scene import Obstacle, Scene
from hretr_bench.target import Target

__version__ = "0.1.0"

# Loaded on first access (PEP 562), so that the model imports without the solvers.
_ENTRY_POINTS = {
    "solve": "hretr_bench.api",
    "solve_batch": "hretr_bench.api",
    "solutions": "hretr_bench.redundancy",
}
_SUBPACKAGES = ("solvers", "experiments")


def __getattr__(name: str):
    if name in _ENTRY_POINTS:
        value = getattr(importlib.import_module(_ENTRY_POINTS[name]), name)
    elif name in _SUBPACKAGES:
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module 'hretr_bench' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ENTRY_POINTS) | set(_SUBPACKAGES))


__all__ = [
    "BatchProblem",
    "BatchResult",
    "ConstraintReport",
    "Limit",
    "Module",
    "Obstacle",
    "Problem",
    "Result",
    "Robot",
    "Row",
    "Scene",
    "SolverOutput",
    "Status",
    "Target",
    "Violation",
    "__version__",
    "solve",
    "solve_batch",
]
