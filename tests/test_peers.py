"""Outside IK libraries as peers: registered when installed, named with their install line
when not, and judged by the shared model like every solver.

Each peer's tests skip cleanly when its library is missing (``pytest.importorskip``); the
pink adapter is the one CI installs (docs/peers.md: ``pip install -e ".[test,pink]"``).
"""

import importlib
import importlib.util
import os
import sys

import numpy as np
import pytest

from hretr_bench import Status, Target, paper, solve, solvers
from hretr_bench.cli import main
from hretr_bench.collision import CollisionModel, CollisionWorld
from hretr_bench.experiments import peers, provenance
from hretr_bench.limits import State
from hretr_bench.problem import default_normal_tol, settings_from_options
from hretr_bench.scene import Obstacle, Scene
from hretr_bench.solvers import PeerRunnerError, _peer
from hretr_bench.targets import random_targets

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)
# peer name -> the module its adapter needs
LIBRARIES = {
    "pink": "pink",
    "pink-limits": "pink",
    "ikpy": "ikpy",
    "trac-ik": "trac_ik",
    "rtb": "roboticstoolbox",
    "pybullet": "pybullet",
    "mink": "mink",
}


def test_every_peer_is_available_or_says_what_to_install():
    assert set(solvers.PEERS) == set(LIBRARIES) | {"placo"}  # placo: a Python of its own
    missing = solvers.unavailable()
    for name, module in LIBRARIES.items():
        if importlib.util.find_spec(module) is None:
            assert name not in solvers.available()
            assert "pip install" in missing[name] and "hretr-bench[" in missing[name]
            with pytest.raises(solvers.UnknownSolverError, match="not available"):
                solvers.get(name)
        else:
            assert name in solvers.peers()


def test_the_base_solvers_do_not_depend_on_any_peer():
    assert {"fabrik", "dls", "fabrik-plus"} <= set(solvers.available())
    assert not set(solvers.PEERS) & {"fabrik", "dls", "fabrik-plus", "ipopt"}


def test_mechanism_margins_agree_with_check(any_robot, rng):
    Q = rng.uniform(-0.6, 0.6, (20, any_robot.nq))
    margins = _peer.mechanism_margins(any_robot, Q)
    for q, row in zip(Q, margins, strict=True):
        report = any_robot.check(q)
        cone = np.cos(q[0::2]) * np.cos(q[1::2]) - np.cos(any_robot.theta_max_rad)
        np.testing.assert_allclose(row[: any_robot.n_modules], cone, atol=1e-15)
        legs = np.concatenate(
            [report.margins[k].ravel() for k in ("leg_length", "leg_u", "spherical")]
        )
        np.testing.assert_allclose(row[any_robot.n_modules :], legs, atol=1e-12)
        assert (row.min() >= 0) == report.ok or abs(row.min()) < 1e-9


def test_full_pose_rotation_has_the_target_normal_and_the_start_spin(robot, rng):
    q0 = rng.uniform(-0.3, 0.3, robot.nq)
    n = np.array([0.3, -0.2, 0.9])
    n /= np.linalg.norm(n)
    R = _peer.full_pose_rotation(robot, q0, n)
    np.testing.assert_allclose(R[:, 2], n, atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    start = _peer.end_rotation(robot, q0)
    np.testing.assert_allclose(_peer.full_pose_rotation(robot, q0, start[:, 2]), start, atol=1e-12)


@pytest.mark.parametrize("name", list(LIBRARIES))
def test_a_peer_is_judged_by_the_shared_model(robot, name):
    pytest.importorskip(LIBRARIES[name])
    _, positions, normals = random_targets(robot, 6, seed=7)
    reached = 0
    for p, n in zip(positions, normals, strict=True):
        res = solve(robot, Target(p, n), solver=name, tol=1e-6)
        assert res.solver == name and res.q.shape == (robot.nq,)
        normal_tol = default_normal_tol(robot, 1e-6)
        on_target = res.position_error_m <= 1e-6 and res.normal_error_rad <= normal_tol
        assert res.reached == on_target
        reached += on_target
        # the framework's verdict, never the library's: converged only with every limit
        if res.converged:
            assert on_target and robot.check(res.q).ok
        elif on_target:
            assert res.status is Status.INFEASIBLE and not robot.check(res.q).ok
        assert len(res.history) == res.iterations >= 1
    assert reached >= 3, f"{name}: {reached} of 6 reached"


def test_pink_with_the_mechanism_limits_keeps_them(robot):
    pytest.importorskip("pink")
    _, positions, normals = random_targets(robot, 8, seed=7)
    for p, n in zip(positions, normals, strict=True):
        res = solve(robot, Target(p, n), solver="pink-limits", tol=1e-6)
        assert res.constraints_ok, res.constraints.summary()
        assert res.info["mechanism_limits"] is True
    # without them, pink breaks a leg stroke on the paper's own target
    free = solve(robot, TABLE3, solver="pink", tol=1e-6)
    assert free.status is Status.INFEASIBLE
    assert any(v.kind == "leg_length" for v in free.constraints.violations)


def test_peer_options_are_validated(robot):
    pytest.importorskip("pink")
    with pytest.raises(ValueError, match="box_restarts must be an integer >= 0"):
        solve(robot, TABLE3, solver="pink", box_restarts=-1)
    with pytest.raises(ValueError, match="restarts must be an integer >= 0"):  # the policy's
        solve(robot, TABLE3, solver="pink", restarts=-1)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['nope'\]"):
        solve(robot, TABLE3, solver="pink", nope=1)
    with pytest.raises(ValueError, match="qp_solver must be one of the installed"):
        solve(robot, TABLE3, solver="pink", qp_solver="no-such-qp")
    with pytest.raises(ValueError, match="mechanism_limits is always True"):
        solve(robot, TABLE3, solver="pink-limits", mechanism_limits=False)


# peer -> (its settings class, the defaults docs/peers.md and its docstring give, one bad
# value per setting)
DOCUMENTED = {
    "pink": (
        "peer_pink.PinkSettings",
        {"qp_solver": None, "dt": 1.0, "lm_damping": 1e-6, "limit_gain": 0.5},
        {"dt": 0.0, "lm_damping": -1.0, "limit_gain": 1.5, "qp_solver": 3},
    ),
    "ikpy": ("peer_ikpy.IkpySettings", {"box_restarts": 0}, {"box_restarts": -1}),
    "trac-ik": (
        "peer_tracik.TracIkSettings",
        {"timeout_s": 0.005, "solve_type": "Speed", "box_restarts": 0},
        {"timeout_s": 0.0, "solve_type": "Fastest"},
    ),
    "rtb": (
        "peer_rtb.RtbSettings",
        {"searches": 4, "method": "chan"},
        {"searches": 0, "method": "nr"},
    ),
    "pybullet": (
        "peer_pybullet.PybulletSettings",
        {"max_num_iterations": 5000, "residual_threshold": None, "respins": 3, "null_space": False},
        {"max_num_iterations": 0, "residual_threshold": -1.0, "respins": -1, "null_space": 2},
    ),
    "placo": ("peer_placo.PlacoSettings", {"box_restarts": 0, "box_seed": 0}, {"box_seed": -1}),
    "mink": (
        "peer_mink.MinkSettings",
        {"dt": 1.0, "lm_damping": 1e-6, "collision_gain": 0.85, "detection_m": 0.05},
        {"dt": 0.0, "lm_damping": -1.0, "collision_gain": 1.5, "detection_m": 0.0},
    ),
}


@pytest.mark.parametrize("name", list(DOCUMENTED))
def test_each_adapter_has_its_documented_settings_and_validates_them(name):
    if name != "placo":
        pytest.importorskip(LIBRARIES[name])
    path, defaults, bad = DOCUMENTED[name]
    module, cls = path.split(".")
    settings = getattr(importlib.import_module(f"hretr_bench.solvers.{module}"), cls)()
    assert {k: getattr(settings, k) for k in defaults} == defaults
    for option, value in bad.items():
        with pytest.raises(ValueError, match=option):
            type(settings)(**{option: value})
    with pytest.raises(ValueError, match="box_restarts|unknown"):
        settings_from_options(type(settings), name, {"box_restarts": -1, "nope": 1})


def test_pybullet_respins_toward_the_spin_it_reached(robot):
    pytest.importorskip("pybullet")
    # one call without respins; with them, a call per miss at most
    _, positions, normals = random_targets(robot, 4, seed=7)
    for p, n in zip(positions, normals, strict=True):
        one = solve(robot, Target(p, n), solver="pybullet", respins=0)
        assert one.iterations == 1
        more = solve(robot, Target(p, n), solver="pybullet")
        if one.reached:  # the same first call, and no respin after a hit
            assert more.reached and more.iterations == 1
            np.testing.assert_array_equal(more.q, one.q)
        else:  # a miss is followed by a respin, three at most
            assert 2 <= more.iterations <= 4


# ---------------------------------------------------------------- placo, in its own Python


@pytest.fixture
def placo_python(monkeypatch):
    """Set HRETR_PLACO_PYTHON for one test, the registry forgetting placo before and after."""

    def forget():
        solvers._REGISTRY.pop("placo", None)
        solvers._MISSING.pop("placo", None)

    def point(value):
        forget()
        if value is None:
            monkeypatch.delenv("HRETR_PLACO_PYTHON", raising=False)
        else:
            monkeypatch.setenv("HRETR_PLACO_PYTHON", str(value))

    yield point
    forget()


def _fake_python(tmp_path, answer: str):
    """An executable that passes the runner's probe and set-up, then answers ``answer``."""
    path = tmp_path / "fake-python"
    path.write_text(
        "#!/bin/sh\n"
        'if [ "$2" = "--probe" ]; then echo \'{"placo": "fake"}\'; exit 0; fi\n'
        "read setup\n"
        'echo \'{"ready": true, "placo": "fake"}\'\n'
        "read request\n"
        f"echo '{answer}'\n"
    )
    path.chmod(0o755)
    return path


def test_placo_without_its_python_says_how_to_make_one(placo_python, robot):
    placo_python(None)
    assert "placo" not in solvers.available()
    why = solvers.unavailable()["placo"]
    assert "HRETR_PLACO_PYTHON" in why and "pip install placo" in why
    with pytest.raises(solvers.UnknownSolverError, match="HRETR_PLACO_PYTHON"):
        solve(robot, TABLE3, solver="placo")


def test_a_python_without_placo_is_named_in_one_line(placo_python, robot):
    placo_python(sys.executable)  # this package's Python: no placo here
    if importlib.util.find_spec("placo") is not None:
        pytest.skip("placo imports in this Python")
    with pytest.raises(solvers.UnknownSolverError) as caught:
        solve(robot, TABLE3, solver="placo")
    message = str(caught.value)
    assert sys.executable in message and "cannot import placo" in message
    assert "\n" not in message


@pytest.mark.skipif(sys.platform == "win32", reason="a shell script as the interpreter")
@pytest.mark.parametrize(
    ("answer", "says"),
    [
        ("not json at all", "answered what is not its JSON: 'not json at all'"),
        ('{"q": [0.1, 0.2]}', "answered a malformed record"),
        ('{"q": [0.1, 0.2], "tips": [], "time_s": 0.001}', "answered 2 joint angles, not 12"),
        ('{"error": "the QP broke"}', "the QP broke"),
    ],
)
def test_a_malformed_answer_is_named_in_one_line(placo_python, tmp_path, robot, answer, says):
    fake = _fake_python(tmp_path, answer)
    placo_python(fake)
    fresh = type(robot).paper()  # a robot of its own: its runner is this fake
    with pytest.raises(PeerRunnerError) as caught:
        solve(fresh, TABLE3, solver="placo")
    assert says in str(caught.value) and str(fake) in str(caught.value)
    assert "\n" not in str(caught.value)
    with pytest.raises(PeerRunnerError, match="has exited"):  # and it is not asked again
        solve(fresh, TABLE3, solver="placo")


@pytest.mark.skipif(sys.platform == "win32", reason="a shell script as the interpreter")
def test_the_command_line_names_a_broken_runner_in_one_line(placo_python, tmp_path, capsys):
    fake = _fake_python(tmp_path, "garbage")
    placo_python(fake)
    code = main(["solve", "--target", "0.4", "0.4", "0.9", "--solver", "placo"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(fake) in err and "not its JSON" in err


@pytest.mark.skipif(sys.platform == "win32", reason="a shell script as the interpreter")
def test_a_failed_placo_run_writes_no_peer_row(placo_python, tmp_path, robot):
    placo_python(_fake_python(tmp_path, "garbage"))
    tables = peers.run(n_targets=2, solver_names=["fabrik", "placo"], robot=type(robot).paper())
    assert set(tables["peers"]["solver"]) == {"fabrik"}
    failed = tables["peers_failed"]
    assert list(failed["solver"]) == ["placo"] and "not its JSON" in failed["reason"].iloc[0]
    text = peers.report(tables, provenance())
    assert "Failed runs (no row written)" in text and "`placo`: " in text


@pytest.mark.skipif(
    not os.environ.get("HRETR_PLACO_PYTHON"), reason="placo's Python is not configured"
)
def test_placo_from_its_own_python_is_judged_by_the_shared_model(robot):
    _, positions, normals = random_targets(robot, 6, seed=7)
    for p, n in zip(positions, normals, strict=True):
        res = solve(robot, Target(p, n), solver="placo", tol=1e-6)
        assert res.reached, res
        assert res.converged == robot.check(res.q).ok
        assert 0.0 < res.info["library_time_s"] <= res.time_s
        assert len(res.history) == res.iterations >= 1
    # a warm start is honoured: from the answer, nothing is left to do
    again = solve(robot, Target(positions[-1], normals[-1]), solver="placo", tol=1e-6, q0=res.q)
    assert again.iterations <= res.iterations


# ---------------------------------------------------------------- peers among obstacles
def _ball_in_the_way(robot):
    """A target and a ball centred on link 4 of FABRIK's free-space answer to it."""
    target = Target(np.array([0.35, 0.25, 0.95]))
    P = solve(robot, target).points
    return target, Scene((Obstacle.sphere(0.05, 0.5 * (P[3] + P[4]), name="ball"),))


def test_mink_reads_the_same_chain_and_bodies(robot, rng):
    pytest.importorskip("mink")
    import mujoco  # noqa: PLC0415

    from hretr_bench.solvers.peer_mink import mjcf_string  # noqa: PLC0415

    _, scene = _ball_in_the_way(robot)
    model = mujoco.MjModel.from_xml_string(mjcf_string(robot, scene=scene))
    data = mujoco.MjData(model)
    world = CollisionWorld(robot, scene, CollisionModel())
    ball = model.geom("obstacle ball").id
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, robot.nq)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        points, normal = robot.forward(q)
        site = model.site("end").id
        np.testing.assert_allclose(data.site_xpos[site], points[-1], atol=1e-12)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3)[:, 2], normal, atol=1e-12)
        judged = world.distances(State(robot, q[None]))[0, :, 0]
        for b, body in enumerate(world.bodies):  # every rigid body, as far from the ball
            if body.kind == "leg" or judged[b] <= 0:
                continue
            geom = model.geom(body.name).id
            d = mujoco.mj_geomDistance(model, data, geom, ball, 1.0, None)
            assert d == pytest.approx(judged[b], abs=1e-6), body.name


@pytest.mark.parametrize("name", ["mink", "pink"])
def test_a_told_peer_gets_the_scene_and_is_judged_by_coal(robot, name):
    pytest.importorskip(LIBRARIES[name])
    assert name in solvers.select(peer=True, takes="scene")
    target, scene = _ball_in_the_way(robot)
    told = solve(robot, target, solver=name, scene=scene, tol=1e-4)
    blind = solve(robot, target, solver=name, scene=scene, tol=1e-4, withhold_scene=True)
    assert told.info["scene"] is True and blind.info["scene"] is False
    for result in (told, blind):  # coal's distances, the legs included, whatever it knew
        assert result.constraints.closest == robot.check(result.q, scene).closest
        if result.converged:
            assert result.constraints.closest[1] >= CollisionModel().safety_m
