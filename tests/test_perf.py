"""The performance report states each goal against the measured median."""

import numpy as np
import pandas as pd

from hretr_bench.experiments import perf
from tests.helpers import INFO


def _row(case, run, median_s, **extra):
    return {
        "case": case,
        "run": run,
        "solver": run,
        "median_time_s": median_s,
        "p95_time_s": median_s,
        **extra,
    }


def test_goals_are_marked_met_or_not_per_case_and_solver():
    df = pd.DataFrame(
        [
            _row("table3 solver call", "fabrik", 19e-6),
            _row("table3 solver call", "ipopt", 30e-3),  # no goal for ipopt here
            _row("random targets solve(), warm start", "ipopt", 6e-3),
            _row("random targets solve(), warm start", "dls", 0.4e-3),
            _row(
                "batch, per target",
                "fabrik",
                8e-6,
                throughput_per_s=125e3,
                time_per_iteration_s=4e-7,
            ),
            _row(
                "batch, limits off",
                "fabrik",
                6e-6,
                throughput_per_s=16e4,
                time_per_iteration_s=3e-7,
            ),
        ]
    )
    df["ratio_to_fabrik"] = np.nan
    table = perf.report({"perf": df}, INFO).splitlines()
    lines = {
        (cells[1].strip(), cells[2].strip()): cells[-2].strip()
        for cells in (line.split("|") for line in table)
        if len(cells) > 8 and cells[1].strip() != "case"
    }
    assert lines[("table3 solver call", "fabrik")] == "goal <= 20 us per call: met"
    assert lines[("table3 solver call", "ipopt")] == ""
    assert lines[("random targets solve(), warm start", "ipopt")].endswith("not met")
    assert lines[("random targets solve(), warm start", "dls")].endswith(": met")
    assert lines[("batch, per target", "fabrik")] == (
        "125,000 targets/s, 0.40 us per iteration; goal >= 200,000 targets/s: not met"
    )
    assert lines[("batch, limits off", "fabrik")] == "160,000 targets/s, 0.30 us per iteration"
