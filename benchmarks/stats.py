"""Statistics for the benchmark tables, as pure functions (no scipy needed at run time).

- :func:`fisher_exact` -- Fisher's exact test on a 2 x 2 table, two-sided: the probability, under the
  hypergeometric null with the margins fixed, of a table as or less likely than the one observed (the
  definition R's ``fisher.test`` and ``scipy.stats.fisher_exact`` use, with the same relative tolerance
  for ties in probability).
- :func:`wilson_interval` -- the Wilson score interval for a binomial proportion (Wilson 1927; the method
  Newcombe 1998 recommends over the Wald interval, which collapses to zero width at 0 or n successes, the
  very cases small benchmark cells produce).

The paper reports Fisher's exact two-sided p of each policy's pooled successes against MuseVLA's.
"""

from __future__ import annotations

import math


def _log_comb(n: int, k: int) -> float:
    return math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1)


def fisher_exact(a: int, b: int, c: int, d: int) -> float:
    """Two-sided p of the table [[a, b], [c, d]] (e.g. successes / failures of two policies)."""
    for v in (a, b, c, d):
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise ValueError(f"fisher_exact: counts must be non-negative ints, got {(a, b, c, d)}")
    row1, col1, n = a + b, a + c, a + b + c + d
    if n == 0:
        return 1.0
    lo, hi = max(0, col1 - (n - row1)), min(row1, col1)
    denom = _log_comb(n, col1)

    def logp(x: int) -> float:
        return _log_comb(row1, x) + _log_comb(n - row1, col1 - x) - denom

    observed = logp(a)
    # relative tolerance as in R / scipy: tables whose probability equals the observed one up to rounding
    # count as "as extreme"
    cutoff = observed + math.log1p(1e-7)
    p = sum(math.exp(logp(x)) for x in range(lo, hi + 1) if logp(x) <= cutoff)
    return min(1.0, p)


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval (low, high) for k successes in n trials (default 95 %)."""
    if not (isinstance(k, int) and isinstance(n, int)) or n < 0 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: need 0 <= k <= n (ints), got k={k!r}, n={n!r}")
    if n == 0:
        return 0.0, 1.0
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)
