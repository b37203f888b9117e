"""Regenerate the configuration figures (Figs. 9-11, 13-14, 16-17) from results/.

Reads results/trajectories.csv (run experiments/trajectories.py first).
Usage: python experiments/figures.py [--out results]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from hretr_bench import Robot, figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    args = parser.parse_args()
    df = pd.read_csv(Path(args.out) / "trajectories.csv")
    for path in figures.write(Robot.paper(), df, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
