"""Regenerate results/trajectories.csv, results/table4.{csv,md} (the paper's Table IV).

Usage: python experiments/trajectories.py [--out results] [--points 60] [--tilt-deg 30]
"""

from __future__ import annotations

import argparse
import math

from hretr_bench import trajectories


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--points", type=int, default=60, help="points per circle")
    parser.add_argument("--tilt-deg", type=float, default=30.0, help="trajectory 2's tilt")
    args = parser.parse_args()
    df = trajectories.run(n_points=args.points, tilts_rad={1: 0.0, 2: math.radians(args.tilt_deg)})
    for path in trajectories.write(df, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
