"""Regenerate results/compare.{csv,md} and its plots: every solver on random targets.

Usage: python experiments/compare.py [--out results] [--targets 1000] [--seed 2022]
"""

from __future__ import annotations

import argparse

from hretr_bench import compare


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--targets", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=2022)
    args = parser.parse_args()
    df = compare.run(n_targets=args.targets, seed=args.seed)
    for path in compare.write(df, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
