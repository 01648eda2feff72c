"""Fuzz `expression.bounds` against an independent mpmath reference (tests/expression_reference.py).

Random expressions over the whole grammar (including integer exponents in every written form,
1e6*t, 1e15*t and 1e15 as constants), random t-intervals (wide, narrow down to 1e-15, points,
edges), several sampled t in each: every defined value must lie in the enclosure, every
undefined point must be flagged, and nothing flagged undefined everywhere may be defined.
Also measures numpy's library functions against mpmath, the basis of rounded.LIB_ULPS.

    python benchmarks/fuzz_bounds.py [--examples 100000] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mpmath
import numpy as np
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from expression_reference import Tally, check, expressions, t_intervals

from region_engine.errors import QueryError
from region_engine.tasks import expression, rounded


def library_ulps(n: int, rng: np.random.Generator) -> dict[str, float]:
    """Largest error in ulps of numpy's functions against mpmath (200 bits) on varied inputs."""
    xs = np.concatenate(
        [rng.uniform(-10, 10, n), rng.uniform(-1e6, 1e6, n // 4), 10 ** rng.uniform(-300, 15, n // 4),
         rng.uniform(-1, 1, n), np.pi / 2 + rng.uniform(-1e-6, 1e-6, n // 4)]
    )  # fmt: skip
    funcs = {
        "sin": (np.sin, mpmath.sin, xs),
        "cos": (np.cos, mpmath.cos, xs),
        "tan": (np.tan, mpmath.tan, xs),
        "exp": (np.exp, mpmath.exp, xs[np.abs(xs) < 700]),
        "log": (np.log, mpmath.log, np.abs(xs[xs != 0])),
        "atan": (np.arctan, mpmath.atan, xs),
        "asin": (np.arcsin, mpmath.asin, xs[np.abs(xs) <= 1]),
        "acos": (np.arccos, mpmath.acos, xs[np.abs(xs) <= 1]),
    }
    out = {}
    with mpmath.workprec(1200):  # enough for the reduction of the largest sin / cos arguments used
        for name, (f, mf, x) in funcs.items():
            r = f(x)
            worst = 0.0
            for xi, ri in zip(x, r, strict=True):
                err = abs(mpmath.mpf(float(ri)) - mf(mpmath.mpf(float(xi))))
                worst = max(worst, float(err / mpmath.mpf(float(abs(np.spacing(ri))))))
            out[name] = worst
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    tally, failures, counts = Tally(), [], {"examples": 0, "rejected": 0}

    @seed(args.seed)
    @settings(max_examples=args.examples, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(expressions, st.lists(t_intervals(), min_size=1, max_size=4), st.integers(0, 2**32 - 1))
    def run(expr, intervals, s):
        counts["examples"] += 1
        if counts["examples"] % 10_000 == 0:
            print(f"  {counts['examples']} examples, {len(failures)} failures", flush=True)
        try:
            expression.parse(expr.text)
        except QueryError:
            counts["rejected"] += 1
            return
        failures.extend(check(expr, expression.bounds, intervals, np.random.default_rng(s), tally))

    t0 = time.perf_counter()
    run()
    elapsed = time.perf_counter() - t0
    print(f"bounds() fuzz: {counts['examples']} examples ({counts['rejected']} beyond the grammar's limits), "
          f"{tally.points} sampled points: {tally.defined} defined, {tally.undefined} undefined, "
          f"{tally.skipped} beyond 1e200 (no claim); failures: {len(failures)}; {elapsed:.0f} s")  # fmt: skip
    for f in failures[:20]:
        print("  ", f)
    ulps = library_ulps(4000, np.random.default_rng(args.seed))
    print(f"numpy library functions against mpmath, worst error in ulps (widening used: {rounded.LIB_ULPS:g}):")
    print("  " + "  ".join(f"{k} {v:.3f}" for k, v in ulps.items()))
    sys.exit(1 if failures or max(ulps.values()) > rounded.LIB_ULPS else 0)


if __name__ == "__main__":
    main()
