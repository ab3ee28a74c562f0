"""Statistics for the benchmark tables: thin wrappers over scipy with the tables' input checks.

- :func:`fisher_exact` -- Fisher's exact test on a 2 x 2 table, two-sided
  (``scipy.stats.fisher_exact(..., alternative="two-sided")``: the probability, under the hypergeometric
  null with the margins fixed, of a table as or less likely than the one observed; R's ``fisher.test``
  uses the same definition).
- :func:`wilson_interval` -- the Wilson score interval for a binomial proportion
  (``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``; Wilson 1927, the method Newcombe 1998
  recommends over the Wald interval, which collapses to zero width at 0 or n successes, the very cases small
  benchmark cells produce).

Both refuse counts that are not non-negative ints with a ValueError naming the values; ``tests/test_stats.py``
holds them to published worked examples (Fisher's tea tasting, Newcombe 1998 Table I).

The paper reports Fisher's exact two-sided p of each policy's pooled successes against MuseVLA's.
"""

from __future__ import annotations

import math

from scipy import stats as _sps

Z_95 = 1.959963984540054  # the two-sided 95 % normal quantile


def _is_count(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def fisher_exact(a: int, b: int, c: int, d: int) -> float:
    """Two-sided p of the table [[a, b], [c, d]] (e.g. successes / failures of two policies); 1.0 for an
    empty table or one with an empty row or column."""
    if not all(_is_count(v) for v in (a, b, c, d)):
        raise ValueError(f"fisher_exact: counts must be non-negative ints, got {(a, b, c, d)}")
    return float(_sps.fisher_exact([[a, b], [c, d]], alternative="two-sided").pvalue)


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval (low, high) for k successes in n trials at the two-sided normal quantile
    ``z`` (default 1.96: 95 %); (0.0, 1.0) when n == 0 (no trials say nothing)."""
    if not (_is_count(k) and _is_count(n)) or k > n:
        raise ValueError(f"wilson_interval: need 0 <= k <= n (ints), got k={k!r}, n={n!r}")
    if isinstance(z, bool) or not isinstance(z, (int, float)) or not math.isfinite(z) or z <= 0:
        raise ValueError(f"wilson_interval: z must be a positive finite number, got {z!r}")
    if n == 0:
        return 0.0, 1.0
    confidence = 1 - 2 * _sps.norm.sf(z)  # z = 1.96 -> 0.95
    if not confidence < 1:
        raise ValueError(f"wilson_interval: z={z!r} is a confidence level of 1 to float precision; use z < 8")
    ci = _sps.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)
