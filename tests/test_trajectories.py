"""The trajectories experiment: both leg-frame models, the height sensitivity, actuator space."""

import numpy as np
import pandas as pd

from hretr_bench import Robot
from hretr_bench.experiments import trajectories
from tests.helpers import INFO

RUNS = (("fabrik", "fabrik", {}), ("dls", "dls", {}))


def _tables():
    return trajectories.run(n_points=8, eps_mm=(1e-1,), runs=RUNS, heights_m=(0.9, 0.92))


def test_every_table_holds_both_models():
    tables = _tables()
    df, s, heights, acts = (
        tables[k] for k in ("trajectories", "table4", "table4_height", "actuators")
    )
    for table in (df, s, heights, acts):
        assert set(table["leg_frames"]) == {"chain", "paper"}
    assert len(df) == 2 * 2 * 2 * 8  # models, trajectories, runs, points
    assert len(heights) == 2 * 2  # models, heights
    assert len(acts) == 2 * 2 * 2 * 8 * 18  # ... and 18 legs per point
    # each model's answer, with that model's own legs: the lengths of Robot.leg_lengths under
    # the row's leg frames, and not those of the other model
    q_cols = [f"q{j}" for j in range(12)]
    pick = {"run": "fabrik", "trajectory": 2, "point": 3}
    for model, other in (("chain", "paper"), ("paper", "chain")):
        rows = acts[(acts[list(pick)] == pd.Series(pick)).all(axis=1)]
        rows = rows[rows["leg_frames"] == model].sort_values(["module", "leg"])
        point = df[(df[list(pick)] == pd.Series(pick)).all(axis=1) & (df["leg_frames"] == model)]
        q = point[q_cols].to_numpy()[0]
        own = Robot.paper(leg_frames=model).leg_lengths(q).ravel()
        np.testing.assert_allclose(rows["length_m"].to_numpy(), own, atol=1e-12)
        elsewhere = Robot.paper(leg_frames=other).leg_lengths(q).ravel()
        assert np.abs(own - elsewhere).max() > 1e-3  # the models differ here by millimetres
    # stroke margins are recomputable from the row
    margin = np.minimum(acts["length_m"] - acts["leg_min_m"], acts["leg_max_m"] - acts["length_m"])
    np.testing.assert_allclose(acts["stroke_margin_m"], margin, atol=1e-15)
    # a converged point keeps every leg in its stroke
    assert (acts[acts["converged"]]["stroke_margin_m"] >= -1e-12).all()
    text = trajectories.report(tables, INFO)
    assert "## Sensitivity to the circle's height" in text and "## Actuator space" in text
    assert "| chain | 1 | fabrik | 0.1 |" in text and "| paper | 1 | fabrik | 0.1 |" in text


def test_the_best_height_is_computed_from_the_table():
    rows = []
    for model, its in (("chain", (500, 400)), ("paper", (392, 700))):
        for height, total in zip((0.90, 0.92), its, strict=True):
            rows.append(
                {
                    "leg_frames": model,
                    "trajectory": 1,
                    "height_m": height,
                    "run": "fabrik",
                    "solver": "fabrik",
                    "eps_mm": 0.1,
                    "n_targets": 60,
                    "n_converged": 60 if total != 392 else 59,
                    "total_iterations": total,
                    "paper_total_iterations": 391,
                }
            )
    fit = trajectories.height_fit(pd.DataFrame(rows))
    # the closest total (392) did not converge everywhere: the best is chain at 0.92 m
    best = fit.iloc[0]
    assert (best.leg_frames, best.height_m) == ("chain", 0.92)
    text = "\n".join(trajectories._height_section(pd.DataFrame(rows)))
    assert "`chain` frames at 0.92 m" in text and "(59 of 60 converged)" in text


def test_restarts_and_the_stroke_reading_are_runs_of_their_own():
    runs = (
        ("fabrik", "fabrik", {}),
        ("fabrik +restarts", "fabrik", {"restarts": 8}),
        ("fabrik-stroke", "fabrik", {"leg_rules": ("leg_length",)}),
    )
    tables = trajectories.run(
        n_points=12, eps_mm=(1e-3,), runs=runs, heights_m=(), leg_frames=("paper",)
    )
    df, s = tables["trajectories"], tables["table4"]
    assert dict(zip(s["run"], s["restarts"], strict=False)) == {
        "fabrik": 0,
        "fabrik +restarts": 8,
        "fabrik-stroke": 0,
    }
    plain = s[(s["run"] == "fabrik") & (s["trajectory"] == 1)].iloc[0]
    helped = s[(s["run"] == "fabrik +restarts") & (s["trajectory"] == 1)].iloc[0]
    assert plain.n_converged < plain.n_targets == helped.n_converged  # the restarts help
    # a limit named as broken exactly where the path's smallest margin is negative
    for r in s.itertuples():
        assert bool(r.broken_limits) == (r.min_worst_margin < -1e-12), r
    broken = df[df["broken_limit"] != ""]
    assert (broken["worst_margin"] < -1e-12).all() and not broken["converged"].any()
