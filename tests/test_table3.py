import numpy as np

from hretr_bench import paper
from hretr_bench.experiments import table3
from tests.helpers import INFO


def test_table3_rows_and_report():
    tables = table3.run(readings="quick", repeats=0, solvers=("fabrik",))
    df = tables["table3"]
    assert len(df) == 2 * 2 * 4 * 6  # models, readings, epsilons, modules
    assert set(df["leg_frames"]) == {"chain", "paper"}
    df = df[df["leg_frames"] == "chain"]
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
    assert "| chain | 1e-10 | converged |" in text and "`cone-only`" in text
    assert "`cone-only` (`chain`) reaches the target but breaks a limit" in text
    full = table3.report(tables, INFO)
    assert "## The paper's own configuration under both leg-frame models" in full
    assert "| chain | fabrik | converged |" in full and "| paper | fabrik | converged |" in full


def test_findings_are_computed_from_the_table():
    df = table3.run(
        readings=(table3.DEFAULT_READING,), repeats=0, leg_frames=("chain",), solvers=()
    )["table3"]
    finest = (df["eps_mm"] == 1e-10) & (df["module"] <= 4)
    text = table3.report({"table3": df}, INFO)
    moved = df.copy()
    moved.loc[finest, "centre_distance_mm"] = 0.5  # P1-P4 now within 1 mm
    moved_text = table3.report({"table3": moved}, INFO)
    assert "`chain`: centres within 1 mm of the paper's: P1, P2, P3, P4" in moved_text
    assert moved_text != text
    # a leg at its sleeve is named with its length
    at_sleeve = df.copy()
    at_sleeve.loc[(df["eps_mm"] == 1e-10) & (df["module"] == 3), "leg2_m"] = 0.1421
    assert "module 3 leg 2 at its sleeve (0.1421 m)" in table3.report({"table3": at_sleeve}, INFO)


def test_paper_configuration_reproduces_the_printed_legs_under_the_paper_frames():
    config = table3.paper_configuration()
    assert len(config) == 2 * 4 * 2 * 6  # models, epsilon columns, sources, modules
    ours = config[config["leg_frames"] == "paper"]
    chain = config[config["leg_frames"] == "chain"]
    from_centres = ours[ours["source"] == "centres"]
    assert from_centres["leg_error_mm"].max() <= 0.15
    assert from_centres["angle_error_deg"].max() <= 0.1
    assert chain[chain["source"] == "centres"]["leg_error_mm"].max() > 20.0
    # the angles are the paper's convention: the same under both models
    np.testing.assert_allclose(
        ours["phi_x_deg"].to_numpy(), chain["phi_x_deg"].to_numpy(), atol=1e-12
    )
    spins = from_centres[from_centres["eps_mm"] == 1e-10]["spin_deg"].to_numpy()
    np.testing.assert_allclose(spins, [0.0, 1.5, 14.8, 18.6, -20.0, -5.3], atol=0.06)
    text = table3.report(
        {
            "table3": table3.run(readings=(table3.DEFAULT_READING,), repeats=0, solvers=())[
                "table3"
            ],
            "table3_paper_configuration": config,
        },
        INFO,
    )
    assert "| paper | 1e-10 | 0.141 |" in text
