"""The Dask sweep: its grid, its tasks, equivalence of where it runs, resuming, bad input."""

import io
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from distributed import LocalCluster

from hretr_bench import sweep as sw
from hretr_bench.api import solve, solve_batch
from hretr_bench.cli import main
from hretr_bench.experiments import run as run_experiment
from hretr_bench.experiments import workspace as experiment
from hretr_bench.experiments.plotting import plt
from hretr_bench.scene import Obstacle, Scene

SMALL = {"solvers": ("fabrik", "dls"), "targets": 32, "task_size": 8, "leg_frames": ("chain",)}


def small(**changes) -> sw.SweepSpec:
    return sw.SweepSpec(**(SMALL | changes))


def without_time(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns="time_s")


# ---------------------------------------------------------------------- the grid and tasks
def test_grid_places_each_target_on_its_half_plane_with_its_normal():
    spec = sw.SweepSpec(targets=200, azimuths_deg=(0, 45, 90), tilts_deg=(0, 30))
    robot = sw.sweep_robot(6, "chain")
    g = sw.grid_targets(spec, robot)
    assert len(g) == spec.n_targets and g.target_id.tolist() == list(range(len(g)))
    offset = g[["px", "py", "pz"]].to_numpy() - robot.p1_m
    np.testing.assert_allclose(np.hypot(offset[:, 0], offset[:, 1]), g.target_r_m, atol=1e-15)
    np.testing.assert_allclose(offset[:, 2], g.target_z_m, atol=1e-15)
    np.testing.assert_allclose(
        np.degrees(np.arctan2(offset[:, 1], offset[:, 0])), g.azimuth_deg, atol=1e-9
    )
    n = g[["nx", "ny", "nz"]].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.degrees(np.arccos(n[:, 2])), g.tilt_deg, atol=1e-9)
    # outward: the normal's horizontal part points along the target's azimuth
    tilted = g.tilt_deg > 0
    np.testing.assert_allclose(
        np.arctan2(n[tilted, 1], n[tilted, 0]), np.radians(g.azimuth_deg[tilted]), atol=1e-12
    )
    lo, hi = spec.z_range
    assert g.target_r_m.between(0, robot.reach_m).all()
    assert g.target_z_m.between(lo * robot.reach_m, hi * robot.reach_m).all()


def test_tasks_cover_every_target_once_per_combination():
    spec = small(eps_mm=(0.1, 0.01), starts=("straight", "random"), task_size=5)
    tasks = spec.tasks()
    names = [t.name for t in tasks]
    assert len(set(names)) == len(names)
    combos = {}
    for t in tasks:
        combos.setdefault((t.solver, t.eps_mm, t.start), []).extend(range(t.first, t.stop))
    assert len(combos) == 2 * 2 * 2
    for ids in combos.values():
        assert sorted(ids) == list(range(spec.n_targets))


def test_spec_key_follows_the_spec_and_the_code(monkeypatch):
    key = small().key()
    # the same spec in another process (another hash seed) has the same key: a rerun
    # resumes into the same folder
    code = "from tests.test_sweep import small; print(small().key())"
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    other = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True,
        cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
    )  # fmt: skip
    assert other.stdout.strip() == key
    # any field of the grid makes another key
    for change in ({"targets": 33}, {"seed": 1}, {"eps_mm": (0.01,)}, {"solvers": ("fabrik",)}):
        assert small(**change).key() != key, change
    monkeypatch.setattr(sw, "source_id", lambda: "0.0.0+other")
    assert small().key() != key
    assert small().key() != small(task_size=4).key()
    assert small().key() != small(eps_mm=(0.01,)).key()


def test_the_pose_reach_is_the_reach_of_the_links_before_the_last():
    robot = sw.sweep_robot(6, "chain")
    d = robot.link_lengths_m
    up = np.array([0.0, 0.0, 1.0])
    inner = d[1:-1].sum()
    at = robot.p1_m + d[-1] * up  # the last link's base on the axis
    outside = at + np.array([inner * 1.001, 0, 0])
    inside = at + np.array([inner * 0.999, 0, 0])
    beyond = robot.beyond_reach(np.array([inside, outside]), np.array([up, up]))
    assert beyond.tolist() == [False, True]
    assert robot.beyond_reach(inside, up) is False  # one target: a bool
    # the position alone is within reach either way: the normal is what rules it out
    assert not robot.beyond_reach(np.array([inside, outside])).any()
    # a configuration at full reach along its own normal lies on the pose's boundary
    tip, normal = robot.forward(np.zeros(robot.nq))[0][-1], np.array([0.0, 0.0, 1.0])
    assert not robot.beyond_reach(tip, normal)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"solvers": ()}, "at least one of solvers"),
        ({"solvers": ("fabrik", "nope")}, "nope"),
        ({"eps_mm": (0.0,)}, "eps_mm"),
        ({"eps_mm": (math.nan,)}, "eps_mm"),
        ({"modules": (0,)}, "modules"),
        ({"leg_frames": ("mirror",)}, "leg_frames"),
        ({"starts": ("near",)}, "starts"),
        ({"targets": 0}, "targets"),
        ({"task_size": -3}, "task_size"),
        ({"tilts_deg": (95.0,)}, "tilts_deg"),
        ({"solvers": ("dls", "dls")}, "repeated"),
    ],
)
def test_bad_specs_are_refused_naming_the_problem(changes, message):
    with pytest.raises(ValueError, match=message):
        small(**changes)


# ---------------------------------------------------------------------- a task's rows
def test_a_task_equals_the_entry_points_it_stands_for():
    spec = small(starts=("random",), leg_frames=("paper",))
    robot = sw.sweep_robot(6, "paper")
    g = sw.grid_targets(spec, robot)
    q0 = sw._random_starts(spec, 6, "paper")
    tol = 1e-4
    for solver in ("dls", "fabrik"):
        task = next(t for t in spec.tasks() if t.solver == solver and t.first == 8)
        rows = sw.run_task(task)
        assert list(rows.columns) == list(sw.COLUMNS)
        assert rows.target_id.tolist() == list(range(8, 16))
        P = g[["px", "py", "pz"]].to_numpy()[8:16]
        N = g[["nx", "ny", "nz"]].to_numpy()[8:16]
        if solver == "fabrik":
            b = solve_batch(robot, P, N, tol=tol, max_iter=spec.max_iter, q0=q0[8:16])
            assert rows.status.tolist() == b.status.tolist()
            np.testing.assert_array_equal(rows.position_error_m, b.position_error_m)
            np.testing.assert_array_equal(rows.worst_margin, b.worst_margin)
        for i, r in enumerate(rows.itertuples()):
            res = solve(robot, (P[i], N[i]), solver=solver, tol=tol, q0=q0[8 + i])
            assert r.status == res.status.value and r.iterations == res.iterations
            assert r.converged == res.converged
            assert r.position_error_m == pytest.approx(res.position_error_m, abs=1e-12)
            assert r.reached == res.reached  # the judge's rule, not a copy of it


def test_a_sweep_maps_a_scene(tmp_path):
    # a ball across part of the grid: the targets in it are not converged, the others are
    # what solve(..., scene=) says; the spec's key follows the obstacles
    ball = Scene((Obstacle.sphere(0.1, [0.38, 0.0, 1.01], name="ball"),))
    path = ball.save(tmp_path / "ball.json")
    spec = small(scene=str(path))
    assert spec.scene == small(scene=ball).scene and spec.key() != small().key()
    assert small(scene=Scene()).scene is None and small(scene=spec.scene).key() == spec.key()
    robot = sw.sweep_robot(6, "chain")
    g = sw.grid_targets(spec, robot)
    P, N = g[["px", "py", "pz"]].to_numpy(), g[["nx", "ny", "nz"]].to_numpy()
    inside = np.linalg.norm(P - [0.38, 0.0, 1.01], axis=1) < 0.1
    assert inside.any() and not inside.all()
    sw.run_sweep(spec, tmp_path / "data", scheduler="serial")
    df = sw.read_dataset(spec, tmp_path / "data")
    for solver in ("fabrik", "dls"):
        rows = df[df.solver == solver].sort_values("target_id")
        assert not rows.converged.to_numpy()[inside].any(), solver
        for i in (0, 5, 17):  # each row is the entry point's, the scene given
            res = solve(
                robot, (P[i], N[i]), solver=solver, tol=1e-4, scene=sw.sweep_scene(spec.scene)
            )
            assert rows.status.iloc[i] == res.status.value, solver
    with pytest.raises(ValueError, match="scene"):
        small(scene="{not json")


# ---------------------------------------------------------------------- where it runs
def test_serial_and_a_two_worker_cluster_give_identical_rows(tmp_path):
    spec = small()
    serial = sw.run_sweep(spec, tmp_path / "serial", scheduler="serial")
    cluster = sw.run_sweep(spec, tmp_path / "cluster", workers=2)
    assert serial.n_run == cluster.n_run == len(spec.tasks())
    assert cluster.workers == 2
    a = sw.read_dataset(spec, tmp_path / "serial")
    b = sw.read_dataset(spec, tmp_path / "cluster")
    assert len(a) == 2 * spec.n_targets
    pd.testing.assert_frame_equal(without_time(a), without_time(b))
    assert a.groupby("solver").size().tolist() == [spec.n_targets] * 2  # each target once


def test_a_rerun_skips_what_is_written_and_reads_back_the_same(tmp_path):
    spec = small()
    first = sw.run_sweep(spec, tmp_path, scheduler="serial")
    before = sw.read_dataset(spec, tmp_path)
    again = sw.run_sweep(spec, tmp_path, scheduler="serial")
    assert first.n_run == len(spec.tasks()) and again.n_run == 0
    pd.testing.assert_frame_equal(sw.read_dataset(spec, tmp_path), before)
    redo = sw.run_sweep(spec, tmp_path, scheduler="serial", fresh=True)
    assert redo.n_run == len(spec.tasks())
    pd.testing.assert_frame_equal(
        without_time(sw.read_dataset(spec, tmp_path)), without_time(before)
    )
    before = sw.read_dataset(spec, tmp_path)
    # another spec lives in a folder of its own and leaves this one alone
    other = small(task_size=4)
    sw.run_sweep(other, tmp_path, scheduler="serial")
    pd.testing.assert_frame_equal(sw.read_dataset(spec, tmp_path), before)
    pd.testing.assert_frame_equal(
        without_time(sw.read_dataset(other, tmp_path)), without_time(before)
    )


def test_reading_an_unfinished_sweep_names_the_missing_partitions(tmp_path):
    spec = small()
    sw.run_sweep(spec, tmp_path, scheduler="serial")
    victim = sw.partition_path(sw.dataset_dir(spec, tmp_path), spec.tasks()[3])
    victim.unlink()
    with pytest.raises(sw.SweepError, match="1 partitions missing"):
        sw.read_dataset(spec, tmp_path)


def test_killing_a_sweep_part_way_then_rerunning_gives_the_uninterrupted_dataset(tmp_path):
    argv = [
        sys.executable, "-m", "hretr_bench.cli", "sweep", "--serial", "--solvers", "dls",
        "--leg-frames", "chain", "--targets", "64", "--task-size", "4",
    ]  # fmt: skip
    spec = sw.SweepSpec(solvers=("dls",), leg_frames=("chain",), targets=64, task_size=4)
    folder = sw.dataset_dir(spec, tmp_path / "killed" / "sweep")
    proc = subprocess.Popen(
        [*argv, "--out", str(tmp_path / "killed")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(folder.glob("part-*.parquet")):
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    written = len(list(folder.glob("part-*.parquet")))
    assert 0 < written < len(spec.tasks()), "the kill should land part-way"
    (folder / "part-stray.parquet.999.tmp").write_bytes(b"half a file")  # as a kill leaves
    resumed = sw.run_sweep(spec, tmp_path / "killed" / "sweep", scheduler="serial")
    assert resumed.n_run == len(spec.tasks()) - written
    sw.run_sweep(spec, tmp_path / "whole", scheduler="serial")
    pd.testing.assert_frame_equal(
        without_time(sw.read_dataset(spec, tmp_path / "killed" / "sweep")),
        without_time(sw.read_dataset(spec, tmp_path / "whole")),
    )


# ---------------------------------------------------------------------- the maps
def test_the_workspace_tables_hold_their_invariants(tmp_path):
    paths = run_experiment(
        "sweep", tmp_path, quick=True, stream=io.StringIO(), scheduler="serial",
        leg_frames=("chain", "paper"),
    )  # fmt: skip
    names = {p.name for p in paths}
    assert {"workspace.csv", "sweep_summary.csv", "sweep_run.csv", "sweep.md"} <= names
    ws = pd.read_csv(tmp_path / "quick" / "workspace.csv")
    cell = ["leg_frames", "tilt_deg", "target_r_m", "target_z_m"]
    wide = ws.pivot_table(index=cell, columns="solver", values="success_rate")
    assert (wide["any"] >= wide[["fabrik", "dls"]].max(axis=1) - 1e-12).all()
    assert (ws.success_rate <= ws.reached_rate + 1e-12).all()
    # a converged answer lies within the geometric reach
    assert (ws.success_rate <= ws.in_reach_rate + 1e-12).all()
    summary = pd.read_csv(tmp_path / "quick" / "sweep_summary.csv")
    per = summary[summary.solver != "any"].groupby(["leg_frames", "tilt_deg"]).n_converged.max()
    anyone = summary[summary.solver == "any"].set_index(["leg_frames", "tilt_deg"]).n_converged
    assert (anyone >= per).all()


def test_the_maps_are_drawn(tmp_path):
    tables = experiment.run(**(SMALL | {"scheduler": "serial", "out_dir": tmp_path}))
    paths = experiment.figures(tables, tmp_path)
    assert [p.name for p in paths] == ["workspace_chain.png", "workspace_time_chain.png"]
    for path in paths:  # a picture of the maps, not an empty canvas
        image = plt.imread(path)[..., :3]
        assert image.shape[0] > 300 and image.shape[1] > 600
        colours = np.unique((image * 255).astype(np.uint8).reshape(-1, 3), axis=0)
        assert len(colours) > 50
        assert (image.min(axis=2) < 0.9).mean() > 0.05  # a good part of it is drawn on


# ---------------------------------------------------------------------- the command line
def cli(capsys, *argv):
    code = main(["sweep", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_unreachable_scheduler_is_one_line_before_any_work(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(sw, "CONNECT_TIMEOUT_S", 0.5)
    code, out, err = cli(capsys, "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path))
    assert code == 2 and out == ""
    # the progress bar's line is ended, and the error is the one line after it
    last = err.rstrip("\n").split("\n")[-1]
    assert last.startswith("hretr-bench sweep: error: cannot reach the Dask scheduler at tcp://")
    assert "Traceback" not in err
    assert not list(tmp_path.rglob("*.parquet")) and not list(tmp_path.rglob("*.csv"))


def test_cli_bad_input(capsys, tmp_path):
    code, _, err = cli(capsys, "--solvers", "fabrik", "nope", "--out", str(tmp_path))
    assert code == 2 and "nope" in err and err.count("\n") == 1
    code, _, err = cli(capsys, "--serial", "--scheduler", "tcp://x:1", "--out", str(tmp_path))
    assert code == 2 and "--serial" in err
    code, _, err = cli(capsys, "--workers", "0", "--out", str(tmp_path))
    assert code == 2 and "--workers" in err
    code, _, err = cli(capsys, "--targets", "0", "--out", str(tmp_path))
    assert code == 2 and "targets" in err
    bad = tmp_path / "bad.json"
    bad.write_text('{"obstacles": [{"kind": "sphere", "radius": -1, "position": [0, 0, 0]}]}')
    code, _, err = cli(capsys, "--scene", str(bad), "--out", str(tmp_path))
    assert code == 2 and "sphere0" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as exc:  # argparse: --solvers needs a name
        main(["sweep", "--solvers"])
    assert exc.value.code == 2
    assert not list(tmp_path.rglob("*.parquet"))


def test_cli_unwritable_out_keeps_what_is_there(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("kept")
    code, _, err = cli(capsys, "--out", str(blocker / "results"))
    assert code == 2 and "cannot write" in err and err.count("\n") == 1
    assert blocker.read_text() == "kept"


def test_a_cluster_without_workers_or_without_the_package_is_refused(tmp_path, monkeypatch):
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as empty:
        with pytest.raises(sw.SweepError, match="has no workers"):
            sw.run_sweep(small(), tmp_path, scheduler=empty.scheduler_address)
    with LocalCluster(n_workers=1, processes=False, dashboard_address=":0") as cluster:

        def missing(spec):
            raise ModuleNotFoundError("No module named 'hretr_bench'")

        monkeypatch.setattr(sw, "warm_up", missing)
        with pytest.raises(sw.SweepError, match="cannot run the sweep.*hretr_bench"):
            sw.run_sweep(small(), tmp_path, scheduler=cluster.scheduler_address)
    assert not list(tmp_path.rglob("*.parquet"))
