import numpy as np
import pandas as pd
import pytest

from hretr_bench.experiments import scaling
from tests.helpers import INFO


def test_exponents_recover_a_power_law():
    n = np.array([6, 12, 24, 48, 96])
    df = pd.DataFrame(
        {
            "n_modules": np.r_[n, n],
            "solver": ["a"] * 5 + ["b"] * 5,
            "median_time_s": np.r_[1e-6 * n, 1e-6 * n.astype(float) ** 2.5],
        }
    )
    k = scaling.exponents(df)
    assert k["a"] == pytest.approx(1.0) and k["b"] == pytest.approx(2.5)


def test_small_scaling_run_and_its_report():
    tables = scaling.run(modules=(3, 6), solvers=("fabrik",), n_targets=3)
    df = tables["scaling"]
    assert list(df["n_modules"]) == [3, 6] and (df["success_rate"] == 1.0).all()
    assert (df["median_iterations"] > 1).all()
    text = scaling.report(tables, INFO)
    # the exponent in the report is the one fitted to the table's rows
    assert f"fabrik k = {scaling.exponents(df)['fabrik']:.2f}" in text
    assert text.count("| fabrik |") == 2
