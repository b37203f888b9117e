"""hretr-bench: inverse displacement of a hyper-redundant elephant's trunk robot.

The model layer (:class:`Robot`, :class:`Target`, :class:`Result`) is imported first;
solvers build on it.
"""

# Entry points last: they import the solvers, which import the model above.
from hretr_bench.api import solve  # noqa: E402, I001
from hretr_bench.batch import BatchResult, solve_batch  # noqa: E402
from hretr_bench.constraints import ConstraintReport, Violation
from hretr_bench.problem import Problem
from hretr_bench.result import Result, SolverOutput, Status
from hretr_bench.robot import Module, Robot
from hretr_bench.target import Target

__version__ = "0.1.0"

__all__ = [
    "ConstraintReport",
    "Module",
    "Problem",
    "Result",
    "Robot",
    "SolverOutput",
    "Status",
    "Target",
    "Violation",
    "solve",
    "solve_batch",
    "BatchResult",
    "__version__",
]
