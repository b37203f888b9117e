import numpy as np

from hretr_bench import paper
from hretr_bench.experiments import table3
from tests.helpers import INFO


def test_table3_rows_and_report():
    df = table3.run(readings="quick", repeats=0)["table3"]
    assert len(df) == 2 * 4 * 6
    mine = df[df["run"] == "default"]
    assert set(mine["status"]) == {"converged"} and mine["converged"].all()
    # the paper's iterations sit beside ours, epsilon by epsilon
    per_eps = mine.groupby("eps_mm")["paper_iterations"].first()
    assert per_eps.to_dict() == dict(zip(paper.TABLE3_EPS_MM, paper.TABLE3_ITERATIONS, strict=True))
    # distances are recomputable from the centres in the same row
    centres = mine[["x_m", "y_m", "z_m"]].to_numpy()
    paper_centres = mine[["paper_x_m", "paper_y_m", "paper_z_m"]].to_numpy()
    np.testing.assert_allclose(
        mine["centre_distance_mm"], 1e3 * np.linalg.norm(centres - paper_centres, axis=1)
    )
    # the tip is on the target at the finest epsilon; the cone-only reading is infeasible
    finest = mine[mine["eps_mm"] == 1e-10]
    assert finest["centre_distance_mm"].iloc[-1] < 1e-9
    assert set(df[df["run"] == "cone-only"]["status"]) == {"infeasible"}
    text = table3.report({"table3": df}, INFO)
    assert "| 1e-10 | converged |" in text and "`cone-only`" in text
    assert "`cone-only` reaches the target but breaks a limit" in text


def test_findings_are_computed_from_the_table():
    df = table3.run(readings=(table3.DEFAULT_READING,), repeats=0)["table3"]
    finest = (df["eps_mm"] == 1e-10) & (df["module"] <= 4)
    text = table3.report({"table3": df}, INFO)
    moved = df.copy()
    moved.loc[finest, "centre_distance_mm"] = 0.5  # P1-P4 now within 1 mm
    moved_text = table3.report({"table3": moved}, INFO)
    assert "Centres within 1 mm of the paper's: P1, P2, P3, P4" in moved_text
    assert moved_text != text
    # a leg at its sleeve is named with its length
    at_sleeve = df.copy()
    at_sleeve.loc[(df["eps_mm"] == 1e-10) & (df["module"] == 3), "leg2_m"] = 0.1421
    assert "module 3 leg 2 at its sleeve (0.1421 m)" in table3.report({"table3": at_sleeve}, INFO)
