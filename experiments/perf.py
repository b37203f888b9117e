"""Regenerate results/perf.csv and results/perf.md: timings of every solver.

Usage: python experiments/perf.py [--out results]
"""

from __future__ import annotations

import argparse

from hretr_bench import perf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    args = parser.parse_args()
    for path in perf.write(perf.run(), args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
