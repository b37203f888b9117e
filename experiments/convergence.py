"""Regenerate results/convergence.{csv,png} and results/convergence_eps.csv.

Usage: python experiments/convergence.py [--out results] [--random 3]
"""

from __future__ import annotations

import argparse

from hretr_bench import convergence


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--random", type=int, default=3, help="random targets beside Table III")
    args = parser.parse_args()
    history, by_eps = convergence.run(n_random=args.random)
    for path in convergence.write(history, by_eps, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
