"""`python -m tests.fuzz N [--seed S] [--compile F]`: run N fuzz cases and print the issue's
table and every failing case (what `./run fuzz N` does)."""

from __future__ import annotations

import argparse
import sys
import time

from .generate import mixed_cases
from .runner import failures, run_cases, table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="./run fuzz", description=__doc__)
    parser.add_argument("cases", type=int, nargs="?", default=500)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--compile", type=float, default=0.1, dest="compile_fraction",
                        help="fraction of the random cases that compile (the rest check)")
    parser.add_argument("--timeout", type=float, default=20.0, help="seconds before a case is killed")
    args = parser.parse_args(argv)
    cases = mixed_cases(args.seed, args.cases, args.compile_fraction)
    start = time.monotonic()

    def progress(i, outcome):
        if (i + 1) % 100 == 0:
            print(f"  {i + 1}/{len(cases)} cases, {time.monotonic() - start:.0f} s", file=sys.stderr)

    outcomes = run_cases(cases, timeout=args.timeout, progress=progress)
    print(table(outcomes))
    bad = failures(outcomes)
    print(f"\n{len(outcomes)} cases in {time.monotonic() - start:.0f} s; {len(bad)} failing")
    for line in bad:
        print(line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
