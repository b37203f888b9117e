"""placo (a QP per step on Pinocchio, C++) as a peer, run in an environment of its own.

placo pins ``pin==3.8.0``, which would downgrade this package's Pinocchio, so it cannot be
an extra of this install. The adapter runs :mod:`solvers.placo_runner` under the Python
named by the environment variable :data:`PYTHON_VARIABLE` (one with placo installed, e.g.
``python -m venv .placo && .placo/bin/pip install placo``), one process per robot, kept for
the robot's lifetime and fed one target a line over a pipe: targets in, joint angles out,
judged here by the shared FK and ``Robot.check`` like every solver.

What placo is given (the runner's docstring has the loop): the URDF's chain and joint
limits, a soft position task on the end frame and a soft axis-align task taking its z axis
onto the normal, a 5-D target like ours; no other mechanism limit. ``time_s`` includes the
pipe's round trip; ``info["library_time_s"]`` is the solve in the runner alone.

Without the variable, ``placo`` is listed by :func:`solvers.unavailable` with the commands
above. A variable naming a Python that cannot import placo, a runner that does not answer,
or an answer that is not the runner's JSON raises :class:`PeerRunnerError` naming the
interpreter, in one line.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import select
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hretr_bench.problem import Problem, settings_from_options
from hretr_bench.result import SolverOutput
from hretr_bench.solvers import PeerRunnerError, _peer

PYTHON_VARIABLE = "HRETR_PLACO_PYTHON"
RUNNER = Path(__file__).with_name("placo_runner.py")
SETUP = (
    'python -m venv .placo && .placo/bin/pip install placo && export HRETR_PLACO_PYTHON="$PWD/'
    '.placo/bin/python"'
)
TIMEOUT_S = 120.0  # for the runner to start (placo's import) or to answer one target


def python() -> str:
    """The interpreter named by :data:`PYTHON_VARIABLE`, or ``PeerRunnerError``."""
    path = os.environ.get(PYTHON_VARIABLE, "").strip()
    if not path:
        raise PeerRunnerError(f"{PYTHON_VARIABLE} is not set; make placo's environment: {SETUP}")
    return path


def check_available() -> None:
    """Raise ``RuntimeError`` saying what is wrong if the configured Python cannot run placo
    (the registry then lists ``placo`` as unavailable with this reason)."""
    exe = python()
    try:
        done = subprocess.run(
            [exe, str(RUNNER), "--probe"],
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise PeerRunnerError(f"{PYTHON_VARIABLE}={exe} cannot be run: {exc}") from None
    answer = _parse(exe, done.stdout.strip().splitlines()[-1] if done.stdout.strip() else "")
    if "error" in answer or "placo" not in answer:
        raise PeerRunnerError(f"{PYTHON_VARIABLE}={exe}: {answer.get('error', answer)}")


def _parse(exe: str, line: str) -> dict:
    try:
        answer = json.loads(line)
    except json.JSONDecodeError:
        answer = None
    if not isinstance(answer, dict):
        shown = line.strip()[:120] or "(nothing)"
        raise PeerRunnerError(f"placo runner ({exe}) answered what is not its JSON: {shown!r}")
    return answer


class _Runner:
    """One runner process: started with the robot's URDF, asked one target at a time."""

    def __init__(self, robot, exe: str) -> None:
        self.exe = exe
        try:
            self.process = subprocess.Popen(
                [exe, str(RUNNER)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
                bufsize=1,
            )
        except OSError as exc:
            raise PeerRunnerError(f"{PYTHON_VARIABLE}={exe} cannot be run: {exc}") from None
        atexit.register(self.close)
        self.lock = threading.Lock()
        joints = [robot.model.names[j + 1] for j in range(robot.nq)]  # q's order
        answer = self.ask(
            {"urdf": str(_peer.urdf_path(robot)), "joints": joints, "frame": _peer.END_FRAME}
        )
        if answer.get("ready") is not True:
            raise PeerRunnerError(f"placo runner ({exe}) did not start: {answer}")
        self.version = str(answer.get("placo", "unknown"))

    def ask(self, request: dict) -> dict:
        with self.lock:
            if self.process.poll() is not None:
                raise PeerRunnerError(
                    f"placo runner ({self.exe}) has exited (status {self.process.returncode})"
                )
            try:
                self.process.stdin.write(json.dumps(request) + "\n")
                self.process.stdin.flush()
            except OSError as exc:
                exited = self.process.wait(timeout=TIMEOUT_S)  # a closed pipe: it has gone
                raise PeerRunnerError(
                    f"placo runner ({self.exe}) has exited (status {exited}): {exc}"
                ) from None
            line = _read_line(self.process, TIMEOUT_S)
        if line is None:  # silent for the whole timeout
            self.close()
            raise PeerRunnerError(f"placo runner ({self.exe}) gave no answer in {TIMEOUT_S:g} s")
        if not line:  # end of its output: it has gone
            exited = self.process.wait(timeout=TIMEOUT_S)
            raise PeerRunnerError(f"placo runner ({self.exe}) has exited (status {exited})")
        try:
            answer = _parse(self.exe, line)
        except PeerRunnerError:
            self.close()  # out of step with its protocol: not asked again
            raise
        if "error" in answer:
            raise PeerRunnerError(f"placo runner ({self.exe}): {answer['error']}")
        return answer

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


def _read_line(process, timeout_s: float) -> str | None:
    """The runner's next line, "" at the end of its output (it has exited), or None if it
    sends nothing within the timeout."""
    if sys.platform == "win32":  # no select on pipes: a blocking read
        return process.stdout.readline()
    ready, _, _ = select.select([process.stdout], [], [], timeout_s)
    if not ready:
        return None
    return process.stdout.readline()


def _answer_q(exe: str, answer: dict, nq: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        q = np.asarray(answer["q"], dtype=float)
        tips = np.asarray(answer["tips"], dtype=float).reshape(-1, 3)
        float(answer["time_s"])
    except (KeyError, TypeError, ValueError):
        raise PeerRunnerError(
            f"placo runner ({exe}) answered a malformed record: {str(answer)[:120]}"
        ) from None
    if q.shape != (nq,):
        raise PeerRunnerError(f"placo runner ({exe}) answered {q.size} joint angles, not {nq}")
    return q, tips


@dataclass(frozen=True)
class PlacoSettings:
    """Settings of the placo peer.

    Attributes:
        box_restarts: Seeded random starts in the joint box after the problem's start. 0 by
            default: the framework's restart policy (``solve(..., restarts=N)``) is the one
            every solver shares.
        box_seed: Seed of those starts.
    """

    box_restarts: int = 0
    box_seed: int = 0

    def __post_init__(self) -> None:
        _peer.check_box_restarts(self)


def placo_solve_problem(problem: Problem, **options) -> SolverOutput:
    """Solve with placo in its runner: one step of its loop is one iteration."""
    settings = settings_from_options(PlacoSettings, "placo", options)
    robot, target = problem.robot, problem.target
    exe = python()
    runner = robot.memo(("placo", exe), lambda: _Runner(robot, exe))
    library_time = []

    def attempt(q_start):
        answer = runner.ask(
            {
                "q0": np.asarray(q_start, dtype=float).tolist(),
                "position": np.asarray(_peer.aim(problem), dtype=float).tolist(),
                "normal": None if target.normal is None else list(map(float, target.normal)),
                "tol": float(problem.tol_m),
                "normal_tol": float(problem.normal_tol_rad),
                "max_iter": int(problem.max_iter),
            }
        )
        q, tips = _answer_q(exe, answer, robot.nq)
        library_time.append(float(answer["time_s"]))
        goal = np.asarray(target.position, dtype=float)  # the real target, not the aim
        errors = [math.hypot(*(tip - goal)) for tip in tips]
        return q, errors or [_peer.errors(problem, q)[0]], bool(answer.get("ok", True))

    info = {"peer": "placo", "placo_version": runner.version}
    out = _peer.run_with_restarts(problem, attempt, settings.box_restarts, settings.box_seed, info)
    out.info["library_time_s"] = float(sum(library_time))
    return out
