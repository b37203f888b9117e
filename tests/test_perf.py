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
            _row("table3 solver call", "fabrik", 14e-6),
            _row("table3 solve()", "fabrik", 55e-6),
            _row("table3 solver call", "ipopt", 30e-3),  # no goal for ipopt here
            _row("random targets solve()", "fabrik", 50e-6),
            _row("random targets solve()", "ipopt", 8e-3),
            _row("random targets solve()", "dls", 0.2e-3),
            _row("random targets solve()", "fabrik-plus", 60e-6),
            _row("random targets solve(), warm start", "ipopt", 2.5e-3),
            _row(
                "batch judged, 1 worker(s)",
                "fabrik",
                12.5e-6,
                throughput_per_s=80e3,
                time_per_iteration_s=7e-7,
                workers=1,
            ),
            _row(
                "batch judged, 2 worker(s)",
                "fabrik",
                6.7e-6,
                throughput_per_s=150e3,
                time_per_iteration_s=3.7e-7,
                workers=2,
            ),
        ]
    )
    df["ratio_to_fabrik"] = np.nan
    text = perf.report({"perf": df}, INFO)
    table = text.splitlines()
    lines = {
        (cells[1].strip(), cells[2].strip()): cells[-2].strip()
        for cells in (line.split("|") for line in table)
        if len(cells) > 8 and cells[1].strip() != "case"
    }
    assert lines[("table3 solver call", "fabrik")] == "goal <= 15 us per call: met"
    assert lines[("table3 solve()", "fabrik")] == "goal <= 40 us per solve(): not met"
    assert lines[("table3 solver call", "ipopt")] == ""
    assert lines[("random targets solve()", "ipopt")].endswith("not met")
    assert lines[("random targets solve()", "dls")].endswith(": met")
    assert lines[("random targets solve(), warm start", "ipopt")].endswith(": met")
    assert lines[("batch judged, 2 worker(s)", "fabrik")] == (
        "150,000 targets/s, 0.37 us per iteration"
    )
    # the ratios come from the same rows
    assert "ipopt takes 160.0 times FABRIK's median" in text
    assert "150,000 targets/s on 2 worker(s), parallel efficiency 94 %" in text
    assert "efficiency: not met" in text
