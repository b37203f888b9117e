"""placo's kinematics solver behind a pipe: the runner the ``placo`` peer starts in a Python
of its own (placo pins ``pin==3.8.0``; this package needs a newer Pinocchio).

It imports only the standard library, NumPy and placo, never ``hretr_bench``, so it runs in
an environment that has placo and nothing else of ours::

    python -m venv .placo && .placo/bin/pip install placo
    export HRETR_PLACO_PYTHON="$PWD/.placo/bin/python"

The protocol is one JSON object a line. ``python placo_runner.py --probe`` prints
``{"placo": version}`` and exits. Otherwise the first line read is the set-up, ``{"urdf":
path, "joints": [names in q's order], "frame": end frame}``, answered with ``{"ready":
true, "placo": version}``; then each line is a target, ``{"q0": [...], "position": [x, y,
z], "normal": [x, y, z] or null, "tol": m, "normal_tol": rad, "max_iter": n}``, answered
with ``{"q": [...], "iterations": k, "tips": [tip position after each step], "ok":
bool, "time_s": s}`` (``time_s``: the solve in this process, without the pipe). A request that
fails is answered ``{"error": message}``; end of input ends the runner.

The solve is placo's own loop, as its documentation drives it: a fixed base, the URDF's
joint limits, a soft position task on the end frame and a soft axis-align task taking its z
axis onto the normal (a 5-D target, as ours); each step ``update_kinematics()`` and
``solve(True)``, stopping once placo's FK has the tip and the normal within tolerance, after
``max_iter`` steps, or when 10 steps move no joint by more than 1e-11 rad.
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import sys
import time

STALL_EVERY = 10  # steps between checks that the joints still move (a step's q costs 5 us)


def _send(obj) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


class _Solver:
    def __init__(self, placo, np, setup: dict) -> None:
        self.np = np
        self.robot = placo.RobotWrapper(str(setup["urdf"]), placo.Flags.ignore_collisions)
        self.joints = [str(name) for name in setup["joints"]]
        known = set(self.robot.joint_names())
        unknown = [name for name in self.joints if name not in known]
        if unknown:
            raise ValueError(f"the URDF has no joint(s) {unknown}")
        self.frame = str(setup["frame"])
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        self.position = self.solver.add_position_task(self.frame, np.zeros(3))
        self.position.configure("position", "soft", 1.0)
        self._add_axis_task([0.0, 0.0, 1.0])

    def _add_axis_task(self, normal) -> None:
        z = self.np.array([0.0, 0.0, 1.0])
        self.axis = self.solver.add_axisalign_task(self.frame, z, self.np.asarray(normal))
        self.axis.configure("normal", "soft", 1.0)
        self.axis_weight = 1.0

    def _step(self, normal) -> bool:
        """One ``solve(True)``. With the end axis exactly on the target normal (the straight
        start and a vertical normal), placo's axis-align task puts NaN in its QP: that step
        is taken without the task (it has nothing to correct), which is then put back."""
        try:
            self.solver.solve(True)
            return True
        except RuntimeError:  # placo's QP found no step
            if normal is None:
                return False
        self.solver.remove_task(self.axis)
        try:
            self.solver.solve(True)
            return True
        except RuntimeError:
            return False
        finally:
            self._add_axis_task(normal)

    def q(self):
        return self.np.array([self.robot.get_joint(name) for name in self.joints])

    def solve(self, request: dict) -> dict:
        np = self.np
        q0 = np.asarray(request["q0"], dtype=float)
        target = np.asarray(request["position"], dtype=float)
        normal = request.get("normal")
        normal = None if normal is None else [float(v) for v in normal]
        tol, normal_tol = float(request["tol"]), float(request["normal_tol"])
        if q0.shape != (len(self.joints),) or target.shape != (3,):
            raise ValueError(f"q0 needs {len(self.joints)} values and position 3")
        start = time.perf_counter()
        self.robot.reset()  # the neutral state (fixed base at the origin, no velocity)
        for name, value in zip(self.joints, q0, strict=True):
            self.robot.set_joint(name, float(value))
        self.position.target_world = target
        target_list = target.tolist()
        weight = 0.0 if normal is None else 1.0
        if weight != self.axis_weight:  # (re)configuring a task costs as much as a solve
            self.axis.configure("normal", "soft", weight)
            self.axis_weight = weight
        if normal is not None:
            self.axis.targetAxis_world = np.asarray(normal, dtype=float)
        tips, ok, q = [], True, self.q()
        for _ in range(int(request["max_iter"])):
            self.robot.update_kinematics()
            if not self._step(normal):
                ok = False
                break
            self.robot.update_kinematics()
            T = self.robot.get_T_world_frame(self.frame).tolist()
            tips.append((T[0][3], T[1][3], T[2][3]))
            tip = math.dist(tips[-1], target_list)
            angle = 0.0
            if normal is not None:  # atan2(|z x n|, z . n), accurate for small angles
                z, (n0, n1, n2) = (T[0][2], T[1][2], T[2][2]), normal
                c = (z[1] * n2 - z[2] * n1, z[2] * n0 - z[0] * n2, z[0] * n1 - z[1] * n0)
                angle = math.atan2(math.hypot(*c), z[0] * n0 + z[1] * n1 + z[2] * n2)
            if tip <= tol and angle <= normal_tol:
                break
            if len(tips) % STALL_EVERY == 0:  # the joints' motion, checked now and then
                previous, q = q, self.q()
                if float(np.max(np.abs(q - previous))) < 1e-12 * STALL_EVERY:
                    break
        q = self.q()
        return {
            "q": q.tolist(),
            "iterations": len(tips),
            "tips": tips,
            "ok": ok,
            "time_s": time.perf_counter() - start,
        }


def main() -> int:
    try:  # here, not at the top: a missing module is an answer, not a traceback
        import numpy as np  # noqa: PLC0415
        import placo  # noqa: PLC0415
    except ImportError as exc:
        _send({"error": f"{sys.executable} cannot import {exc.name or 'placo'} ({exc})"})
        return 1
    try:
        version = importlib.metadata.version("placo")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    if "--probe" in sys.argv[1:]:
        _send({"placo": version})
        return 0
    line = sys.stdin.readline()
    try:
        solver = _Solver(placo, np, json.loads(line))
    except Exception as exc:  # noqa: BLE001 - reported to the adapter, which raises
        _send({"error": f"set-up failed: {type(exc).__name__}: {exc}"})
        return 1
    _send({"ready": True, "placo": version})
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            _send(solver.solve(json.loads(line)))
        except Exception as exc:  # noqa: BLE001 - one bad request, the runner goes on
            _send({"error": f"{type(exc).__name__}: {exc}"})
    return 0


if __name__ == "__main__":
    sys.exit(main())
