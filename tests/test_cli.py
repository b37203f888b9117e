import json
import math
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from hretr_bench import Robot, cli, paper, solve, solvers
from hretr_bench.cli import main
from hretr_bench.jit import NOTICE


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    # the one line said when this process first compiles the kernels (hretr_bench.jit)
    return code, out, err.replace(NOTICE + "\n", "")


def test_fk_json_straight(capsys):
    code, out, err = run(capsys, "fk", *["0"] * 12, "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert set(data) >= {"points", "normal", "legs", "constraints_ok", "violations"}
    np.testing.assert_allclose(data["points"][-1], [0, 0, 1.2], atol=1e-15)
    np.testing.assert_allclose(data["legs"], math.hypot(0.2, 0.025))
    assert data["constraints_ok"] is True and data["violations"] == []


def test_fk_degrees_and_violation_report(capsys):
    q = ["0"] * 12
    q[2] = "-45"  # module 2 phi_y, past the 40 deg limit
    code, out, _ = run(capsys, "fk", *q, "--deg", "--json")
    data = json.loads(out)
    assert code == 0 and data["constraints_ok"] is False
    central = [v for v in data["violations"] if v["kind"] == "central_u"]
    assert central == [
        {
            "kind": "central_u",
            "module": 2,
            "leg": None,
            "value": central[0]["value"],
            "limit": math.radians(40),
            "margin": central[0]["margin"],
        }
    ]
    assert central[0]["value"] == __import__("pytest").approx(math.radians(45))
    code, out, _ = run(capsys, "fk", *q, "--deg")
    assert code == 0 and "module 2: central_u 45 deg" in out


def test_fk_accepts_exponent_negatives(capsys):
    code, out, _ = run(capsys, "fk", "-1e-3", *["0"] * 11, "--json")
    assert code == 0
    assert json.loads(out)["points"][2][0] < 0


def test_fk_bad_input_is_a_clear_error(capsys):
    for argv, needle in [
        (["fk", "0", "0"], "12 joint angles"),
        (["fk", *["0"] * 11, "nan"], "not finite"),
        (["fk", *["0"] * 11, "abc"], "not a number"),
    ]:
        code, out, err = run(capsys, *argv)
        assert code == 2 and needle in err and "Traceback" not in err and out == ""


def test_urdf_command(tmp_path, capsys):
    path = tmp_path / "t.urdf"
    code, out, _ = run(capsys, "urdf", str(path))
    assert code == 0 and path.exists()
    assert pin.buildModelFromUrdf(str(path)).nq == 12
    code, _, err = run(capsys, "urdf", str(tmp_path / "missing" / "t.urdf"))
    assert code == 2 and "cannot write" in err


def test_console_script_entry_point():
    # the script pip installs beside this interpreter (the README's set-up installs it)
    script = Path(sysconfig.get_path("scripts")) / "hretr-bench"
    assert script.exists(), f"{script} is missing: install the package (pip install -e .)"
    proc = subprocess.run(
        [str(script), "fk", "1", "2"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 2 and "fk needs 12 joint angles, got 2" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_module_entry_point():
    proc = subprocess.run(
        [sys.executable, "-m", "hretr_bench.cli", "run", "no-such-experiment"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and "known: table3, trajectories" in proc.stderr


@pytest.mark.parametrize("name", ["perf", "scaling"])
def test_run_a_timing_experiment_quick(tmp_path, capsys, name):
    # the other experiments' quick runs are the golden test (tests/test_reproduce.py)
    code, out, err = run(capsys, "run", name, "--quick", "--out", str(tmp_path))
    assert code == 0, err
    csv, md = tmp_path / "quick" / f"{name}.csv", tmp_path / "quick" / f"{name}.md"
    assert f"wrote {csv}" in out and f"wrote {md}" in out
    df = pd.read_csv(csv)
    assert set(df["solver"]) >= set(solvers.ours())  # every solver of ours, timed
    if name == "perf":  # the quick size: 10 random targets, the Table III solves converged
        random = df[(df["case"] == "random targets solve()") & (df["run"] == "fabrik")]
        assert random["n_samples"].tolist() == [10] and random["success_rate"].tolist() == [1.0]
        table3 = df[df["case"] == "table3 solve()"]
        assert set(table3["status"]) == {"converged"}
        assert set(df["case"]) >= {"one target: solve_batch of 1", "one target: solve()"}
    else:  # one row per trunk length and solver, every target converged on the short trunks
        assert sorted(set(df["n_modules"])) == [6, 12]
        assert len(df) == 2 * len(solvers.ours())
    assert (df["p95_time_s"] >= df["median_time_s"]).all()
    assert "machine:" in md.read_text()  # provenance


def test_run_bad_input(capsys, tmp_path):
    code, out, err = run(capsys, "run", "nope", "--out", str(tmp_path / "x"))
    assert code == 2 and "unknown experiment 'nope'" in err and out == ""
    assert not (tmp_path / "x").exists()  # nothing made before the name is checked
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, out, err = run(capsys, "run", "table3", "--out", str(blocker / "sub"))
    assert code == 2 and "cannot write" in err
    code, _, err = run(capsys, "table3", "--repeats", "-1", "--out", str(tmp_path))
    assert code == 2 and "--repeats" in err


def test_solve_json_has_the_documented_keys(capsys):
    code, out, err = run(
        capsys, "solve", "--target", "0.4", "0.4", "0.9", "--normal", "0", "0", "1", "--json"
    )
    data = json.loads(out)
    assert code == 0 and err == ""
    assert set(data) >= {
        "solver",
        "status",
        "converged",
        "iterations",
        "q",
        "points",
        "position_error_m",
        "normal_error_rad",
        "constraints_ok",
        "time_s",
        "history",
    }
    assert data["status"] == "converged" and data["converged"] is True
    assert data["position_error_m"] <= 1e-6  # --tol-mm defaults to 1e-3
    assert len(data["q"]) == 12 and len(data["history"]) == data["iterations"]
    np.testing.assert_allclose(data["points"][-1], [0.4, 0.4, 0.9], atol=1e-6)


def _in_a_fresh_process(code: str) -> list[str]:
    """What ``python -c code`` prints, line by line."""
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return out.stdout.strip().splitlines()


def test_a_reference_solve_from_python_loads_no_numba():
    # solve(..., backend="reference"), FABRIK's declared reference variant, is judged by the
    # NumPy evaluator: nothing compiled loads in a fresh process
    code = (
        "import sys; from hretr_bench import Robot, solve; "
        "r = solve(Robot.paper(), (0.4, 0.4, 0.9), backend='reference'); "
        "print(r.status.value, 'numba' in sys.modules)"
    )
    assert _in_a_fresh_process(code) == ["converged False"]


def test_a_single_fabrik_solve_runs_the_reference_without_numba():
    # a fresh process: the default solve loads no compiled code, and answers as the
    # reference does (judged by the NumPy evaluator)
    code = (
        "import json, sys; from hretr_bench.cli import main; "
        "main(['solve', '--target', '0.4', '0.4', '0.9', '--normal', '0', '0', '1', '--json']); "
        "print(json.dumps('numba' in sys.modules))"
    )
    lines = _in_a_fresh_process(code)
    data, numba_loaded = json.loads(lines[0]), json.loads(lines[1])
    assert data["backend"] == "reference" and data["status"] == "converged"
    assert numba_loaded is False
    robot, target = Robot.paper(), (paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    want = solve(robot, target, tol=1e-6, backend="reference")
    assert data["q"] == want.q.tolist() and data["iterations"] == want.iterations
    assert want.worst_margin == robot.check(want.q).worst_margin  # the evaluator's own


@pytest.mark.parametrize("quick", [5, 100])
def test_a_longer_solve_is_handed_to_the_kernel(capsys, monkeypatch, quick):
    # beyond QUICK_ITERATIONS the compiled kernel solves again from the start: the
    # answer is exactly solve()'s; within them, the reference's
    monkeypatch.setattr(cli, "QUICK_ITERATIONS", quick)
    argv = ["solve", "--target", "0.4", "0.4", "0.9", "--normal", "0", "0", "1", "--json"]
    code, out, _ = run(capsys, *argv)
    data = json.loads(out)
    robot, target = Robot.paper(), (paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
    backend = "compiled" if quick < 19 else "reference"  # Table III takes 19 iterations
    want = solve(robot, target, tol=1e-6, backend=backend)
    assert want.iterations == 19
    assert data["q"] == want.q.tolist() and data.get("backend") == want.info.get("backend")
    code, out, _ = run(capsys, *argv, "--backend", "compiled")
    assert json.loads(out)["q"] == solve(robot, target, tol=1e-6).q.tolist()
    code, _, err = run(capsys, *argv, "--solver", "dls", "--backend", "reference")
    assert code == 2 and "backend" in err


def test_solve_unreachable_is_reported_not_raised(capsys):
    code, out, _ = run(capsys, "solve", "--target", "2", "0", "0.2", "--json")
    data = json.loads(out)
    assert code == 1 and data["status"] == "unreachable" and data["converged"] is False


def test_solve_bad_input(capsys):
    for argv, needle in [
        (
            ["solve", "--solver", "nope", "--target", "0", "0", "1"],
            "available: " + ", ".join(solvers.available()),  # the installed peers too
        ),
        (["solve", "--target", "0", "nan", "1"], "not finite"),
        (["solve", "--target", "0", "0", "1", "--normal", "0", "0", "0"], "non-zero"),
        (["solve", "--target", "0", "0", "1", "--tol-mm", "-1"], "--tol-mm"),
        (["solve", "--target", "0", "0", "1", "--max-iter", "0"], "--max-iter"),
    ]:
        code, out, err = run(capsys, *argv)
        assert code == 2 and needle in err and out == "", (argv, err)


def test_solve_with_each_baseline(capsys):
    for name in ("ipopt", "dls"):
        code, out, _ = run(
            capsys,
            "solve",
            "--solver",
            name,
            "--target",
            "0.4",
            "0.4",
            "0.9",
            "--normal",
            "0",
            "0",
            "1",
            "--json",
            "--max-iter",
            "1000",
        )
        data = json.loads(out)
        assert code == 0 and data["solver"] == name and data["converged"] is True
        assert data["constraints_ok"] is True and data["position_error_m"] <= 1e-6


def test_leg_frames_at_the_command_line(capsys):
    q = paper.table3_q(Robot.paper())
    angles = [f"{x:.17g}" for x in q]
    outputs = {}
    for model in ("chain", "paper"):
        code, out, err = run(capsys, "fk", *angles, "--leg-frames", model, "--json")
        assert code == 0 and err == ""
        outputs[model] = json.loads(out)
        assert outputs[model]["leg_frames"] == model
    # the same chain, other legs; the paper's frames give its printed legs
    np.testing.assert_allclose(outputs["chain"]["points"], outputs["paper"]["points"])
    legs = np.array(outputs["paper"]["legs"])
    assert np.abs(legs - paper.TABLE3_LEGS_M).max() <= 0.15e-3
    assert np.abs(np.array(outputs["chain"]["legs"]) - paper.TABLE3_LEGS_M).max() > 0.02
    code, out, _ = run(
        capsys, "solve", "--target", "0.4", "0.4", "0.9", "--leg-frames", "paper", "--json"
    )
    data = json.loads(out)
    assert code == 0 and data["leg_frames"] == "paper" and data["constraints_ok"]
    code, out, _ = run(capsys, "solve", "--target", "0.4", "0.4", "0.9", "--leg-frames", "paper")
    assert "leg frames: paper" in out


def test_unknown_leg_frames_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:  # argparse's own refusal: exit status 2
        main(["fk", *["0"] * 12, "--leg-frames", "physical"])
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == ""
    assert "invalid choice: 'physical'" in err and "'chain', 'paper'" in err


def test_bad_input_exits_2_but_a_bug_shows_as_one(capsys, monkeypatch):
    # validation's InputError (a ValueError): one line, exit 2
    code, _, err = run(capsys, "solve", "--target", "0.4", "0.4", "0.9", "--tol-mm", "-1")
    assert code == 2 and err.count("\n") == 1 and "tol" in err
    # any other exception, a ValueError included, is not dressed up as a usage error
    from hretr_bench import cli  # noqa: PLC0415

    def broken(*args, **kwargs):
        raise ValueError("an internal invariant broke")

    monkeypatch.setattr(cli, "solve", broken)
    with pytest.raises(ValueError, match="internal invariant"):
        main(["solve", "--target", "0.4", "0.4", "0.9", "--solver", "dls"])
    assert capsys.readouterr().err == ""
