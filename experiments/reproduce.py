"""Run every experiment and write results/ (the same as `hretr-bench reproduce`).

Usage: python experiments/reproduce.py [--out results] [--quick]
"""

from __future__ import annotations

import argparse

from hretr_bench.reproduce import reproduce


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    for path in reproduce(args.out, quick=args.quick):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
