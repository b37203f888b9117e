"""The registry, the column vocabulary and the package's layering hold."""

import ast
import inspect
import io
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from hretr_bench import experiments, solvers
from hretr_bench.experiments.reporting import COLUMNS, unknown_columns, write_tables
from tests.helpers import INFO

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"


@pytest.mark.parametrize("name", list(experiments.EXPERIMENTS))
def test_every_experiment_has_the_interface(name):
    experiment = experiments.get(name)
    module = experiment.load()
    assert isinstance(module.TITLE, str) and module.TITLE.strip()
    run = inspect.signature(module.run).parameters
    assert list(inspect.signature(module.report).parameters)[:2] == ["tables", "info"]
    for quick in (True, False):
        size = experiment.size(quick)
        # every setting the registry gives this size is one that run() and steps() take
        assert set(size) <= set(run), f"{name}: run() does not take {set(size) - set(run)}"
        steps = module.steps(**size)
        assert isinstance(steps, int) and steps >= 1


def test_unknown_experiment_lists_the_known_ones():
    with pytest.raises(ValueError, match="known: table3, trajectories, convergence"):
        experiments.get("table-3")


def test_an_unknown_size_is_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match=r"compare: unknown size\(s\) \['foo'\]"):
        experiments.run("compare", tmp_path, quick=True, foo=1)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("path", sorted(RESULTS.rglob("*.csv")), ids=lambda p: p.name)
def test_committed_tables_use_the_one_vocabulary(path):
    assert unknown_columns(pd.read_csv(path, nrows=1).columns) == []


def test_results_readme_lists_the_vocabulary():
    text = (RESULTS / "README.md").read_text()
    missing = [c for c in COLUMNS if f"`{c}`" not in text]
    assert missing == []


def test_the_writer_refuses_a_column_outside_the_vocabulary(tmp_path):
    good = pd.DataFrame({"solver": ["fabrik"], "paper_iterations": [7], "q3": [0.1]})
    assert [p.name for p in write_tables({"t": good}, "# r", "r", tmp_path)] == ["t.csv", "r.md"]
    with pytest.raises(ValueError, match=r"outside the vocabulary: \['found', 'paper_nope'\]"):
        write_tables({"t": good.assign(found=True, paper_nope=1)}, None, "r", tmp_path / "x")
    assert not (tmp_path / "x").exists()  # refused before anything is written


# ---------------------------------------------------------------------- layering
# Each layer imports only from itself and the layers below it.
LAYERS = {
    "model": 0,  # every other module of hretr_bench/: robot, geometry, margins, targets, ...
    "records": 1,  # target, problem, result, and the package's face (hretr_bench/__init__)
    "solvers": 2,
    "entry points": 3,  # api, the restart policy around its solves, redundancy's solutions
    "sweeps": 4,  # hretr_bench/sweep.py: tasks of the entry points on Dask
    "experiments": 5,
    "cli": 6,
}
RECORDS = {"target", "problem", "result", "__init__"}


def _module_of(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[0] in ("solvers", "experiments"):
        parts = ["hretr_bench", *parts]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _layer(module: str) -> int:  # noqa: PLR0911 - one return per layer
    parts = module.split(".")
    if len(parts) == 1:
        return LAYERS["records"]  # the package's face
    if parts[1] == "solvers":
        return LAYERS["solvers"]
    if parts[1] == "experiments":
        return LAYERS["experiments"]
    if parts[1] in ("api", "restarts", "redundancy"):
        return LAYERS["entry points"]
    if parts[1] == "cli":
        return LAYERS["cli"]
    if parts[1] == "sweep":
        return LAYERS["sweeps"]
    return LAYERS["records"] if parts[1] in RECORDS else LAYERS["model"]


def _imports(path: Path, module: str) -> set[str]:
    """The hretr_bench modules a source file imports (at any depth of its code)."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("hretr_bench")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            if not base.startswith("hretr_bench"):
                continue
            for alias in node.names:  # `from hretr_bench import solvers` imports a module
                sub = f"{base}.{alias.name}"
                out.add(sub if _is_module(sub) else base)
    return out


def _is_module(name: str) -> bool:
    parts = name.split(".")[1:]
    if parts and parts[0] in ("solvers", "experiments"):
        folder = ROOT.joinpath(*parts)
    else:
        folder = ROOT.joinpath("hretr_bench", *parts)
    return folder.with_suffix(".py").exists() or (folder / "__init__.py").exists()


SOURCES = sorted(
    p for d in ("hretr_bench", "solvers", "experiments") for p in (ROOT / d).glob("*.py")
)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_imports_point_down_only(path):
    module = _module_of(path)
    upward = [m for m in _imports(path, module) if _layer(m) > _layer(module)]
    assert upward == [], f"{module} (layer {_layer(module)}) imports {upward}"


def test_the_layering_check_sees_an_upward_import(tmp_path):
    bad = tmp_path / "robot.py"
    bad.write_text("from hretr_bench.solvers import fabrik\nfrom hretr_bench import api\n")
    assert _imports(bad, "hretr_bench.robot") == {"hretr_bench.solvers.fabrik", "hretr_bench.api"}
    assert all(_layer(m) > _layer("hretr_bench.robot") for m in _imports(bad, "hretr_bench.robot"))


def _run(code: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, check=False
    )


def test_the_model_imports_without_the_solvers_dependencies(tmp_path):
    proc = _run(
        "import sys, numpy as np\n"
        "from hretr_bench import Robot\n"
        "r = Robot.paper(); r.forward(np.zeros(12)); r.check(np.zeros(12))\n"
        "print(sorted(m for m in ('numba', 'casadi', 'scipy', 'pandas', 'matplotlib',"
        " 'hretr_bench.solvers', 'hretr_bench.api') if m in sys.modules))\n",
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_no_generic_top_level_name_is_installed(tmp_path):
    proc = _run(
        "import importlib.util as u\n"
        "print([u.find_spec(n) is None for n in ('solvers', 'experiments')])\n"
        "import hretr_bench.solvers, hretr_bench.experiments\n",
        tmp_path,  # outside the checkout, so only what is installed is found
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[True, True]"


def test_the_package_face_loads_entry_points_and_subpackages_on_first_use(tmp_path):
    proc = _run(
        "import sys, hretr_bench as hb\n"
        "before = [m in sys.modules for m in ('hretr_bench.api', 'hretr_bench.solvers')]\n"
        "print(before, hb.solvers.available()[:1], callable(hb.solve), 'solve' in dir(hb))\n"
        "hb.no_such_name\n",
        tmp_path,
    )
    assert proc.stdout.strip() == "[False, False] ['dls'] True True"
    assert "AttributeError: module 'hretr_bench' has no attribute 'no_such_name'" in proc.stderr


def test_the_peers_experiment_runs_on_demand_only(tmp_path):
    assert experiments.EXPERIMENTS["peers"].on_demand
    paths = experiments.run("peers", tmp_path, quick=True, stream=io.StringIO())
    names = sorted(p.name for p in paths)
    assert names == ["peers.csv", "peers.md", "peers_summary.csv"]
    df = pd.read_csv(tmp_path / "quick" / "peers.csv")
    assert {"fabrik", "dls"} <= set(df["solver"]) and set(df["case"]) == {"table3", "random"}
    assert (df["converged"] <= df["reached"]).all()  # converged is reached, every limit held
    text = (tmp_path / "quick" / "peers.md").read_text()
    for name in solvers.unavailable():
        if name in solvers.PEERS:
            assert f"`{name}`: " in text and "pip install" in text


def test_a_failed_run_ends_its_progress_line(tmp_path, monkeypatch):
    stream = io.StringIO()

    def broken(**_):
        raise ValueError("the run failed")

    module = experiments.get("convergence").load()
    monkeypatch.setattr(module, "run", broken)
    with pytest.raises(ValueError, match="the run failed"):
        experiments.run("convergence", tmp_path, quick=True, stream=stream, progress=True)
    text = stream.getvalue()
    assert "convergence" in text and text.endswith("\n")  # what follows starts a line


def test_no_progress_bar_off_a_terminal(tmp_path):
    stream = io.StringIO()  # not a terminal: a CI log gets no carriage-return updates
    experiments.run("convergence", tmp_path, quick=True, stream=stream)
    assert stream.getvalue() == ""


def test_the_ipopt_option_run_compares_each_setting_with_the_default(tmp_path):
    from hretr_bench.experiments import ipopt_options  # noqa: PLC0415

    paths = experiments.run("ipopt_options", tmp_path, quick=True, stream=io.StringIO())
    assert sorted(p.name for p in paths) == [
        "ipopt_options.csv",
        "ipopt_options.md",
        "ipopt_options_summary.csv",
    ]
    df = pd.read_csv(tmp_path / "quick" / "ipopt_options.csv")
    s = pd.read_csv(tmp_path / "quick" / "ipopt_options_summary.csv")
    assert set(s["case"]) == set(ipopt_options.SETS)
    assert (s[s["setting"] == "default"]["lost_converged"] == 0).all()
    # the losses are the default's converged targets that the setting misses
    for (label, case), g in df.groupby(["setting", "case"]):
        base = df[(df["setting"] == "default") & (df["case"] == case)]
        lost = int((base["converged"].to_numpy() & ~g["converged"].to_numpy()).sum())
        row = s[(s["setting"] == label) & (s["case"] == case)]
        assert int(row["lost_converged"].iloc[0]) == lost
    best = ipopt_options.choice(s)
    assert s[s["setting"] == best]["lost_converged"].sum() == 0
    assert f"**{best}**" in (tmp_path / "quick" / "ipopt_options.md").read_text()


def test_the_ipopt_default_moves_only_for_a_gain_beyond_the_noise():
    from hretr_bench.experiments import ipopt_options  # noqa: PLC0415

    def summary(times, same, lost, builds=None):
        names = list(times)
        return pd.DataFrame(
            {
                "setting": names,
                "case": "random",
                "total_time_s": [times[k] for k in names],
                "same_as_default": [same[k] for k in names],
                "lost_converged": [lost[k] for k in names],
                "build_time_s": [0.0 if builds is None else builds[k] for k in names],
            }
        )

    # "noop" ran the default's algorithm 10 % slower: noise, so "fast" (5 % faster) is not
    # enough, and "fastest" loses a target
    times = {"default": 10.0, "noop": 11.0, "fast": 9.5, "fastest": 5.0}
    same = {"default": True, "noop": True, "fast": False, "fastest": False}
    lost = {"default": 0, "noop": 0, "fast": 0, "fastest": 1}
    s = summary(times, same, lost)
    assert ipopt_options.spread(s) == pytest.approx(0.1)
    assert ipopt_options.choice(s) == "default"
    times["fast"] = 8.0  # beyond the noise now
    assert ipopt_options.choice(summary(times, same, lost)) == "fast"
    builds = {"default": 0.1, "noop": 0.1, "fast": 5.0, "fastest": 0.1}  # its build counts
    assert ipopt_options.choice(summary(times, same, lost, builds)) == "default"


def test_the_redundancy_run_counts_distinct_answers_and_ranks_the_default():
    from hretr_bench.experiments import redundancy  # noqa: PLC0415

    tables = redundancy.run(n_targets=2, starts=5, solver_names=("fabrik",), leg_frames=("chain",))
    df = tables["redundancy"]
    sol, dft = df[df["run"] == "solutions"], df[df["run"] == "default"]
    assert len(sol) == len(dft) == 3  # Table III and 2 random targets
    assert ((sol["n_distinct"] >= 0) & (sol["n_distinct"] <= 5)).all()
    found = sol[sol["n_distinct"] > 0]
    assert (found["normalised_margin"] >= found["min_normalised_margin"]).all()
    share = dft["margin_percentile"].dropna()
    assert ((share >= 0) & (share <= 1)).all()
    # a default answer at least as good as every one found ranks at the top
    merged = dft.merge(sol, on=["case", "target_id"], suffixes=("_d", "_s"))
    top = merged["normalised_margin_d"] >= merged["normalised_margin_s"] - 1e-12
    assert (merged.loc[top, "margin_percentile_d"].dropna() == 1.0).all()
    # the polish's rows: never below the default they polish, and the report says so
    pol = df[df["run"] == "polish=margin"].merge(dft, on=["case", "target_id"], suffixes=("", "_d"))
    assert len(pol) == 3 and pol["converged"].all()
    assert (pol["normalised_margin"] >= pol["normalised_margin_d"] - 1e-12).all()
    assert len(df[df["run"] == "solutions, polish=margin"]) == 3
    text = redundancy.report(tables, INFO)
    assert "| fabrik | 100.0 % | 100.0 % (met) |" in text
