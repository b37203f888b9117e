import json
import math
import subprocess
import sys

import numpy as np
import pinocchio as pin

from hretr_bench.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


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
    proc = subprocess.run(
        [sys.executable, "-m", "hretr_bench.cli", "fk", "1", "2"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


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


def test_solve_unreachable_is_reported_not_raised(capsys):
    code, out, _ = run(capsys, "solve", "--target", "2", "0", "0.2", "--json")
    data = json.loads(out)
    assert code == 1 and data["status"] == "unreachable" and data["converged"] is False


def test_solve_bad_input(capsys):
    for argv, needle in [
        (["solve", "--solver", "nope", "--target", "0", "0", "1"], "available: dls, fabrik, ipopt"),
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
