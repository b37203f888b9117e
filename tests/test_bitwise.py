"""The compiled loops give the same bits whatever the CPU: no BLAS, no fast-math, no
reduction whose order depends on the machine.

Each compiled kernel (FABRIK, DLS, the limit projection, the judge's worst margin, and the
compiled parts of the QP-step DLS and the SQP, whose QPs DAQP's C code solves) is
run three ways on the same problems: compiled here for this CPU; interpreted by Python
(``NUMBA_DISABLE_JIT=1``: every ``@njit`` function is the plain-Python function it was
written as, with Python's float arithmetic and the same libm); and compiled for a generic
x86-64 (``NUMBA_CPU_NAME=generic``: no AVX, no FMA, other vector widths). The answers must
agree to the last bit. A BLAS call, a fused multiply-add or a reordered sum inside a
kernel breaks this: the DLS stall at 1e-13 m on Table III under the paper's frames runs
about 200 iterations, over which one differing rounding grows into other iterations.

OPENBLAS_CORETYPE is deliberately not set here (docs/reproducibility.md).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


# numba's BLAS and LAPACK entry points (numba_xxgemm, numba_xxdot, numba_xgesv, ...), a
# fast-math flag on a floating-point instruction, and a fused multiply-add
OFFENCES = re.compile(
    r"@numba_x\w+|@numba_ez_\w+"
    r"|\bf(?:add|sub|mul|div|neg|rem|cmp)\s+(?:fast|reassoc|contract|afn|arcp|nnan|ninf|nsz)\b"
    r"|@llvm\.fma\.|@llvm\.fmuladd\."
)
KERNEL_MODULES = (
    "hretr_bench.core",
    "hretr_bench.distance",
    "hretr_bench.margins",
    "hretr_bench.solvers._polish",
    "hretr_bench.solvers._avoid_kernel",
    "hretr_bench.solvers._fabrik_kernel",
    "hretr_bench.solvers._dls_kernel",
    "hretr_bench.solvers._linalg",
    "hretr_bench.solvers.admissible",
    "hretr_bench.solvers.dls_qp",
    "hretr_bench.solvers.sqp",
)


def compiled_offences() -> dict[str, list[str]]:
    """For every compiled signature of the kernel modules (compiled in this process, not
    loaded from a cache), the offending calls and flags its optimised LLVM IR contains."""
    import importlib  # noqa: PLC0415

    from numba.core.registry import CPUDispatcher  # noqa: PLC0415

    found = {}
    for name in KERNEL_MODULES:
        module = importlib.import_module(name)
        for attr, fn in vars(module).items():
            if isinstance(fn, CPUDispatcher) and fn.__module__ == name:
                for sig in fn.signatures:
                    ir = fn.inspect_llvm(sig)
                    found[f"{name}.{attr}{sig}"] = sorted(set(OFFENCES.findall(ir)))
    return found


def probe(path: str, inspect: bool = False) -> None:
    """Solve a fixed set of problems with every compiled path; save the answers to ``path``
    (and, with ``inspect``, :func:`compiled_offences` beside it as JSON)."""
    from hretr_bench import Obstacle, Robot, Scene, Target, paper, solve, solve_batch  # noqa: PLC0415  # noqa: PLC0415
    from hretr_bench.targets import near_full_reach_targets, random_targets  # noqa: PLC0415

    out = {}
    for frames in ("chain", "paper"):
        robot = Robot.paper(leg_frames=frames)
        _, positions, normals = random_targets(robot, 3, seed=5)
        _, far_p, far_n = near_full_reach_targets(robot, 1, seed=5)
        positions = np.vstack([paper.TABLE3_TARGET_M, positions, far_p])
        normals = np.vstack([paper.TABLE3_NORMAL, normals, far_n])
        batch = solve_batch(robot, positions, normals, tol=1e-10, workers=1)
        out[f"{frames}/fabrik/q"] = batch.q
        out[f"{frames}/fabrik/iterations"] = batch.iterations
        out[f"{frames}/fabrik/worst_margin"] = batch.worst_margin
        rows = []
        for solver, tol in (
            ("dls", 1e-13),
            ("dls", 1e-6),
            ("fabrik-plus", 1e-9),
            ("dls-qp", 1e-9),
            ("sqp", 1e-9),
        ):
            for p, n in zip(positions, normals, strict=True):
                res = solve(robot, Target(p, n), solver=solver, tol=tol, max_iter=400)
                rows.append([*res.q, res.iterations, res.worst_margin, res.position_error_m])
        for p, n in zip(positions, normals, strict=True):  # the margin polish
            res = solve(robot, Target(p, n), tol=1e-4, polish="margin")
            rows.append([*res.q, res.info.get("polish_iterations", -1), res.worst_margin, 0.0])
        out[f"{frames}/local"] = np.array(rows)
        # among obstacles: the distance core under each aware solver (a ball and a plate
        # beside the Table III answer, so that closed forms and GJK both run)
        answer = solve(robot, Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)).q
        P = robot.points_geometric(answer)
        scene = Scene(
            (
                Obstacle.sphere(0.05, 0.5 * (P[2] + P[3]) + [0.03, 0.0, 0.0], name="ball"),
                Obstacle.box([0.4, 0.4, 0.02], P[4] + [0.3, -0.3, 0.05], name="plate"),
            )
        )
        rows = []
        for solver in ("fabrik", "dls-qp", "sqp"):
            res = solve(robot, paper.TABLE3_TARGET_M, solver=solver, tol=1e-6, scene=scene)
            rows.append([*res.q, res.iterations, res.worst_margin, res.position_error_m])
        out[f"{frames}/scene"] = np.array(rows)
    np.savez(path, **out)
    if inspect:
        Path(path).with_suffix(".json").write_text(json.dumps(compiled_offences()))


def _run_probe(tmp_path: Path, name: str, inspect: bool = False, **env) -> subprocess.Popen:
    target = tmp_path / f"{name}.npz"
    code = f"from tests.test_bitwise import probe; probe({str(target)!r}, {inspect})"
    return subprocess.Popen(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env={**os.environ, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


# The child probes when tests/conftest.py started them as the session's tests were known:
# "children" (start_children), taken by the first use of ``answers``, and "tmp", their
# folder, which conftest removes when the session ends.
STARTED: dict = {}


def start_children(tmp: Path) -> dict[str, subprocess.Popen]:
    """The probe interpreted and compiled for a generic CPU: two child processes, side by
    side. The generic one compiles into an empty cache under ``tmp`` (minutes), so that its
    code can be inspected (numba cannot show the IR of cached code)."""
    return {
        "interpreted": _run_probe(tmp, "interpreted", NUMBA_DISABLE_JIT="1"),
        "generic": _run_probe(
            tmp, "generic", True, NUMBA_CPU_NAME="generic", NUMBA_CACHE_DIR=str(tmp / "cache")
        ),
    }


@pytest.fixture(scope="module")
def answers(tmp_path_factory):
    """The probe compiled here (this process), interpreted and compiled for a generic CPU
    (:func:`start_children`: started with the session where it runs these tests, so that
    their compiling overlaps the tests before these)."""
    if "children" in STARTED:
        tmp, children = STARTED["tmp"], STARTED.pop("children")
    else:
        tmp = tmp_path_factory.mktemp("bitwise")
        children = start_children(tmp)
    probe(str(tmp / "here.npz"))
    logs = {}
    for name, child in children.items():
        logs[name], _ = child.communicate(timeout=900)
        assert child.returncode == 0, f"{name} probe failed:\n{logs[name]}"
    # the same again from the generic cache the first run filled: loaded, not compiled
    again = _run_probe(
        tmp, "generic-cached", NUMBA_CPU_NAME="generic", NUMBA_CACHE_DIR=str(tmp / "cache")
    )
    logs["generic-cached"], _ = again.communicate(timeout=900)
    assert again.returncode == 0, logs["generic-cached"]
    out = {name: dict(np.load(tmp / f"{name}.npz")) for name in ("here", *children)}
    out["offences"] = json.loads((tmp / "generic.json").read_text())
    out["logs"] = logs
    return out


def test_no_blas_fast_math_or_fma_in_the_compiled_code(answers):
    offences = answers["offences"]
    # the check saw the loops it is about, each compiled for the probe's problems
    for name in ("_dls_kernel.dls_kernel", "_fabrik_kernel.fabrik_batch", "margins.judge_many"):
        assert any(name in key for key in offences), name
    assert {key: found for key, found in offences.items() if found} == {}


@pytest.mark.parametrize("other", ["interpreted", "generic"])
def test_compiled_kernels_equal_bit_for_bit(answers, other):
    here, there = answers["here"], answers[other]
    assert sorted(here) == sorted(there)
    for key, value in here.items():
        # bit patterns, so that -0.0 / 0.0 and NaN payloads count too
        a = np.ascontiguousarray(value).view(np.uint8)
        b = np.ascontiguousarray(there[key]).view(np.uint8)
        assert np.array_equal(a, b), f"{key}: compiled here != {other}"


def test_the_probe_is_sensitive(answers):
    # the DLS stall that moved with the BLAS kernel is among the probe's rows, and it runs
    # long enough for one rounding to matter: Table III, paper frames, 1e-13 m
    local = answers["here"]["paper/local"]
    assert local[0, 12] > 100


def test_a_first_compile_says_so_once_and_a_cache_load_does_not(answers):
    from hretr_bench.jit import NOTICE  # noqa: PLC0415

    logs = answers["logs"]
    assert logs["generic"].count(NOTICE) == 1  # an empty cache: every kernel compiled
    assert NOTICE not in logs["generic-cached"]
    assert NOTICE not in logs["interpreted"]
