"""The cross-method benchmark runs under both leg-frame models, each on its own targets,
every solver alone and under the restart policy."""

import pandas as pd

from hretr_bench.experiments import compare
from tests.helpers import INFO


def test_both_models_each_with_admissible_targets(tmp_path):
    tables = compare.run(n_targets=4, n_hard=2, solvers=("fabrik", "dls"))
    df, s = tables["compare"], tables["compare_summary"]
    assert set(df["leg_frames"]) == set(s["leg_frames"]) == {"chain", "paper"}
    per_model = df.groupby("leg_frames").size()
    # solvers x (random from two starts + two hard sets) x (alone, with restarts)
    assert per_model["chain"] == per_model["paper"] == 2 * (4 * 2 + 2 * 2) * 2
    # no reported success breaks a limit, under either model's judge
    assert (df[df["converged"]]["constraints_ok"]).all()
    text = compare.report(tables, INFO)
    assert "| chain | random | fabrik | straight | 0 |" in text
    assert f"| paper | random | fabrik | straight | {compare.RESTARTS} |" in text
    paths = compare.figures(tables, tmp_path)
    assert tmp_path / "compare_pareto.png" in paths


def test_the_policy_row_is_the_local_row_where_that_converged():
    """One solve gives both rows: where the solver alone converged, the policy tried no
    restart, so its row is the same answer; elsewhere it can only do better."""
    df = compare.run(n_targets=6, n_hard=2, solvers=("fabrik", "dls"), leg_frames=("chain",))[
        "compare"
    ]
    keys = ["leg_frames", "case", "target_id", "solver", "start"]
    alone = df[df["restarts"] == 0].set_index(keys)
    helped = df[df["restarts"] == compare.RESTARTS].set_index(keys).loc[alone.index]
    same = alone["converged"]
    cols = ["status", "iterations", "time_s", "position_error_m", "worst_margin"]
    pd.testing.assert_frame_equal(alone.loc[same, cols], helped.loc[same, cols])
    assert (helped["converged"] >= alone["converged"]).all()
    assert (helped["iterations"] >= alone["iterations"]).all()
    s = compare.summary(df)
    assert (s["unaided_rate"] == s["success_rate"]).all()  # no hand-over in fabrik or dls
