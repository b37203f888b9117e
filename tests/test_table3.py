import numpy as np
from hretr_bench.experiments import table3

from hretr_bench import paper


def test_table3_rows_and_report(tmp_path):
    df = table3.run(readings=(table3.DEFAULT_READING, table3.READINGS[-1]), repeats=0)
    assert len(df) == 2 * 4 * 6
    mine = df[df["reading"] == "default"]
    assert set(mine["status"]) == {"converged"}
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
    assert set(df[df["reading"] == "cone-only"]["status"]) == {"infeasible"}
    paths = table3.write(df, tmp_path)
    text = paths[1].read_text()
    assert "| 1e-10 | converged |" in text and "`cone-only`" in text
    assert "numpy" in text and "machine:" in text  # provenance header
