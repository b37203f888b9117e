"""The cross-method benchmark runs under both leg-frame models, each on its own targets."""

from hretr_bench.experiments import compare
from tests.helpers import INFO


def test_both_models_each_with_admissible_targets():
    tables = compare.run(n_targets=4, n_hard=2, solvers=("fabrik", "dls"))
    df, s = tables["compare"], tables["compare_summary"]
    assert set(df["leg_frames"]) == set(s["leg_frames"]) == {"chain", "paper"}
    per_model = df.groupby("leg_frames").size()
    assert per_model["chain"] == per_model["paper"] == 2 * (4 * 2 + 2 * 2)
    # no reported success breaks a limit, under either model's judge
    assert (df[df["converged"]]["constraints_ok"]).all()
    text = compare.report(tables, INFO)
    assert "| chain | random | fabrik | straight |" in text
    assert "| paper | random | fabrik | straight |" in text
