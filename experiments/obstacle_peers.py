"""Peers among obstacles: the outside IK libraries (the installed extras) on the obstacles
experiment's tight clutter and window targets, each told of the scene in its own way where
it has one, and judged by the same coal distances as ours.

Told (``solvers.select(peer=True, takes="scene")``): ``pink`` and ``pink-limits`` (pink's
``SelfCollisionBarrier`` on the URDF's geometry and the obstacles) and ``mink`` (MuJoCo; its
``CollisionAvoidanceLimit`` on the obstacles as geoms). The others are told nothing: they
run without the scene and are judged with it. Each told peer also runs with the scene
withheld, so that what telling it buys shows. None of them knows the legs (no rigid body of
a URDF), nor, but ``pink-limits``, the mechanism's limits beyond the joint box; a
collision of a leg or a broken leg limit is judged all the same. Every solver from the
straight start, alone (the framework's restarts are the obstacles experiment's question;
here, what each library's own mechanism does).
"""

from __future__ import annotations

import pandas as pd

from hretr_bench import solvers as registry
from hretr_bench.api import solve
from hretr_bench.experiments import obstacles
from hretr_bench.experiments.reporting import markdown_header
from hretr_bench.robot import Robot
from hretr_bench.target import Target
from hretr_bench.validation import InputError

TITLE = "Peers among obstacles: told of the scene in their own way, judged by coal"
FAMILIES = ("clutter", "window")


def runs() -> list[tuple[str, bool]]:
    """(peer, told of the scene): every installed peer withheld, and told where it can be."""
    told = set(registry.select(peer=True, takes="scene"))
    out = []
    for name in registry.peers():
        if name in told:
            out.append((name, True))
        out.append((name, False))
    return out


def steps(n_targets: int = 30, **_) -> int:
    return max(1, len(FAMILIES) * len(runs()))


def run(n_targets: int = 30, seed: int = 11, robot: Robot | None = None, progress=None) -> dict:
    """Every peer on the first ``n_targets`` cases of each family (the obstacles
    experiment's, same seed), alone."""
    if not runs():
        raise InputError(
            'obstacle_peers: no peer is installed; pip install -e ".[peers]" '
            "(solvers.unavailable() says what each needs)"
        )
    robot = Robot.paper() if robot is None else robot
    rows = []
    for family in FAMILIES:
        made = obstacles.cases(robot, family, n_targets, seed)
        for solver, given in runs():
            for case, (q, scene) in enumerate(made):
                result = solve(
                    robot, Target(robot.end_position(q)), solver=solver, tol=obstacles.TOL_M,
                    scene=scene, withhold_scene=not given,
                )  # fmt: skip
                rows.append(
                    obstacles._row(family, case, solver, given, 0, result, robot, scene, 0.0)
                )
            if progress is not None:
                progress()
    df = pd.DataFrame(rows)
    if len(df):
        df.insert(0, "seed", seed)
    return {
        "obstacle_peers": df,
        "obstacle_peers_summary": obstacles.summary(df) if len(df) else df,
    }


def report(tables: dict, info: dict) -> str:
    table = tables["obstacle_peers_summary"]
    told = set(registry.select(peer=True, takes="scene"))
    lines = [
        markdown_header(TITLE, info),
        "The obstacles experiment's targets (seed 11; every target the tip of a witness "
        f"configuration at least {obstacles.MODEL.safety_m * 1e3:g} mm from the scene built "
        f"around it), tolerance {obstacles.TOL_M * 1e3:g} mm, from the straight start, "
        "alone. `told`: the peer is given the scene through its own mechanism (pink's "
        "`SelfCollisionBarrier`, mink's `CollisionAvoidanceLimit`, on the platforms and "
        "central links of the URDF: no peer sees the legs); `not told`: solved without it, "
        "judged with it. Converged: reached, every limit of the mechanism holding, every "
        "body's clearance at least the safety distance, by coal. Regenerate with "
        '`pip install -e ".[peers]"` and `hretr-bench run obstacle_peers`.',
        "",
        f"Told of a scene where given one: {', '.join(sorted(told)) or 'none'}; the others "
        "are told nothing.",
        "",
        "| family | peer | scene | targets | converged | collision-free | median [ms] | "
        "p95 [ms] | smallest clearance [mm] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        lines.append(
            f"| {r.family} | {r.solver} | {'told' if r.scene_given else 'not told'} | "
            f"{r.n_targets} | {100 * r.success_rate:.1f} % | {100 * r.collision_free_rate:.1f} % "
            f"| {r.median_time_s * 1e3:.2f} | {r.p95_time_s * 1e3:.2f} | "
            f"{r.min_clearance_m * 1e3:.2f} |"
        )
    lines += obstacles.false_successes(table)
    return "\n".join(lines)
