"""Regenerate results/table3.csv and results/table3.md (the paper's Table III).

Usage: python experiments/table3.py [--out results] [--repeats 5]
"""

from __future__ import annotations

import argparse

from hretr_bench import table3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results", help="output folder")
    parser.add_argument("--repeats", type=int, default=5, help="timed solves per case")
    args = parser.parse_args()
    for path in table3.write(table3.run(repeats=args.repeats), args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
