"""The ``hretr-bench`` command line.

Units at this edge: metres and radians unless a flag says otherwise (``--deg``,
``--tol-mm``). Bad input prints one line to stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys

import numpy as np

from hretr_bench.robot import Robot


class UsageError(Exception):
    """Bad user input: reported on stderr without a traceback."""


def _floats(values: list[str], what: str) -> np.ndarray:
    out = []
    for v in values:
        try:
            x = float(v)
        except ValueError:
            raise UsageError(f"{what}: {v!r} is not a number") from None
        if not math.isfinite(x):
            raise UsageError(f"{what}: {v!r} is not finite")
        out.append(x)
    return np.array(out)


def _cmd_fk(args, robot: Robot) -> int:
    q = _floats(args.q, "joint angle")
    if q.shape != (robot.nq,):
        raise UsageError(f"fk needs {robot.nq} joint angles, got {q.size}")
    if args.deg:
        q = np.deg2rad(q)
    points, normal = robot.forward(q)
    legs = robot.leg_lengths(q)
    report = robot.check(q)
    if args.json:
        print(
            json.dumps(
                {
                    "points": points.tolist(),
                    "normal": normal.tolist(),
                    "legs": legs.tolist(),
                    "module_angles_rad": robot.module_angles(q).tolist(),
                    "constraints_ok": report.ok,
                    "worst_margin": report.worst_margin,
                    "violations": [v.as_dict() for v in report.violations],
                }
            )
        )
        return 0
    angles = np.rad2deg(robot.module_angles(q))
    print("module  phi_x[deg]  phi_y[deg]  theta[deg]   legs [m]")
    theta = np.rad2deg(report.theta_rad)
    for k in range(robot.n_modules):
        legs_s = "  ".join(f"{x:.4f}" for x in legs[k])
        phi_x, phi_y = angles[k]
        print(f"{k + 1:6d}  {phi_x:10.4f}  {phi_y:10.4f}  {theta[k]:10.4f}   {legs_s}")
    print("centres [m]:")
    for k, p in enumerate(points):
        print(f"  P{k}: {p[0]: .4f} {p[1]: .4f} {p[2]: .4f}")
    print(f"end normal: {normal[0]: .4f} {normal[1]: .4f} {normal[2]: .4f}")
    print("constraints:", report.summary())
    return 0


def _cmd_urdf(args, robot: Robot) -> int:
    try:
        path = robot.to_urdf(args.path)
    except OSError as exc:
        raise UsageError(f"cannot write {args.path}: {exc.strerror or exc}") from None
    print(f"wrote {path}")
    return 0


# argparse reads "-1e-3" as an option unless its negative-number pattern admits exponents.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _subparser(sub, name: str, **kwargs) -> argparse.ArgumentParser:
    p = sub.add_parser(name, **kwargs)
    p._negative_number_matcher = _NEGATIVE_NUMBER
    return p


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hretr-bench",
        description="Inverse displacement of the hyper-redundant elephant's trunk robot.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    parser._negative_number_matcher = _NEGATIVE_NUMBER

    p = _subparser(sub, "fk", help="forward kinematics, legs and constraints of a configuration")
    p.add_argument("q", nargs="+", help="joint angles, (phi_y, phi_x) per module, base first")
    p.add_argument("--deg", action="store_true", help="angles are in degrees")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_cmd_fk)

    p = _subparser(sub, "urdf", help="write the robot as a URDF file")
    p.add_argument("path")
    p.set_defaults(run=_cmd_urdf)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    # Negative numbers are values here, never options.
    args = parser.parse_args(argv)
    robot = Robot.paper()
    try:
        return args.run(args, robot)
    except (UsageError, ValueError) as exc:
        print(f"hretr-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
