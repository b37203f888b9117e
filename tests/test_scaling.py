import numpy as np
import pandas as pd
import pytest
from hretr_bench.experiments import scaling


def test_exponents_recover_a_power_law():
    n = np.array([6, 12, 24, 48, 96])
    df = pd.DataFrame(
        {
            "modules": np.r_[n, n],
            "solver": ["a"] * 5 + ["b"] * 5,
            "median_time_s": np.r_[1e-6 * n, 1e-6 * n.astype(float) ** 2.5],
        }
    )
    k = scaling.exponents(df)
    assert k["a"] == pytest.approx(1.0) and k["b"] == pytest.approx(2.5)


def test_small_scaling_run(tmp_path):
    df = scaling.run(modules=(3, 6), solvers=("fabrik",), n_targets=3)
    assert list(df["modules"]) == [3, 6] and (df["success_rate"] == 1.0).all()
    paths = scaling.write(df, tmp_path)
    assert all(p.exists() for p in paths)
    assert "fabrik k =" in paths[1].read_text()
    assert (df["median_iterations"] > 1).all()
    assert (df["median_time_per_iteration_s"] < df["median_time_s"]).all()
