"""The quick experiments reproduce the committed results/quick/ numbers.

A change that moves a published number fails here until results/ is regenerated
(`hretr-bench reproduce --quick`, and the full `hretr-bench reproduce`) and committed.
Timings are not compared. Tolerances: statuses, counts and iterations exactly; every other
number within 1e-9 absolute or 1e-6 relative (same machine kind: bitwise equal in practice;
the slack absorbs last-digit differences of another CPU's floating point).
"""

import io
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hretr_bench.experiments import reproduce

COMMITTED = Path(__file__).resolve().parent.parent / "results" / "quick"
TIMING = {"time_s", "build_time_s", "paper_time_s", "total_time_s", "paper_total_time_s"}
TIMING |= {"median_time_s", "p95_time_s", "median_build_time_s"}


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    reproduce(out, quick=True, stream=io.StringIO())
    return out / "quick"


@pytest.mark.parametrize(
    "name",
    [
        "table3.csv",
        "table3_solvers.csv",
        "table3_paper_configuration.csv",
        "trajectories.csv",
        "table4.csv",
        "table4_height.csv",
        "actuators.csv",
        "convergence.csv",
        "convergence_eps.csv",
        "compare.csv",
        "compare_summary.csv",
        "obstacles.csv",
        "obstacles_path.csv",
        "obstacles_summary.csv",
    ],
)
def test_quick_results_match_the_committed_ones(fresh, name):
    committed = pd.read_csv(COMMITTED / name)
    new = pd.read_csv(fresh / name)
    assert list(new.columns) == list(committed.columns)
    assert len(new) == len(committed)
    for col in committed.columns:
        if col in TIMING:
            continue
        a, b = committed[col], new[col]
        if pd.api.types.is_float_dtype(a) or pd.api.types.is_float_dtype(b):
            np.testing.assert_allclose(
                b.to_numpy(float),
                a.to_numpy(float),
                rtol=1e-6,
                atol=1e-9,
                err_msg=f"{name}: column {col} moved",
                equal_nan=True,
            )
        else:
            assert b.tolist() == a.tolist(), f"{name}: column {col} moved"
