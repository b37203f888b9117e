"""Regenerate results/scaling.{csv,md,png}: solver cost against the number of modules.

Usage: python experiments/scaling.py [--out results] [--targets 12]
"""

from __future__ import annotations

import argparse

from hretr_bench import scaling


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--targets", type=int, default=12, help="targets per trunk size")
    args = parser.parse_args()
    for path in scaling.write(scaling.run(n_targets=args.targets), args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
