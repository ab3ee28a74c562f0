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


def _fisher_rejects(n1: int, n2: int, alpha: float) -> "np.ndarray":
    """(n1 + 1, n2 + 1) bool: whether the table [[k1, n1 - k1], [k2, n2 - k2]] has a two-sided Fisher p at
    most ``alpha``, for every (k1, k2) at once. Per total of successes the hypergeometric null's pmf is
    computed once and p(k1) is the sum of the pmf values no larger than pmf(k1) * (1 + 1e-14), scipy's
    definition (``fisher_exact`` agrees to 1e-12 on every cell: tests/test_stats.py)."""
    import numpy as np

    out = np.zeros((n1 + 1, n2 + 1), bool)
    k1 = np.arange(n1 + 1)
    for total in range(n1 + n2 + 1):
        lo, hi = max(0, total - n2), min(n1, total)
        ks = k1[lo:hi + 1]
        pmf = _sps.hypergeom.pmf(ks, n1 + n2, n1, total)
        pvals = np.array([pmf[pmf <= q * (1 + 1e-14)].sum() for q in pmf])
        out[ks, total - ks] = np.minimum(pvals, 1.0) <= alpha
    return out


def fisher_power(p1: float, p2: float, n1: int, n2: int, alpha: float = 0.05) -> float:
    """The probability that Fisher's exact two-sided test rejects at ``alpha`` when one row's successes are
    Binomial(n1, p1) and the other's Binomial(n2, p2): the sum over every outcome (k1, k2) of its
    probability where the test's p is at most ``alpha`` (exact enumeration, no simulation). How many trials
    a comparison of two measured rates needs before its table can tell them apart."""
    for name, p in (("p1", p1), ("p2", p2)):
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0 <= p <= 1:
            raise ValueError(f"fisher_power: {name} must be a probability in [0, 1], got {p!r}")
    if not (_is_count(n1) and _is_count(n2)) or n1 == 0 or n2 == 0:
        raise ValueError(f"fisher_power: n1 and n2 must be positive ints, got {n1!r}, {n2!r}")
    if not 0 < alpha < 1:
        raise ValueError(f"fisher_power: alpha must be in (0, 1), got {alpha!r}")
    w1 = _sps.binom.pmf(range(n1 + 1), n1, p1)
    w2 = _sps.binom.pmf(range(n2 + 1), n2, p2)
    return float((w1[:, None] * w2[None, :])[_fisher_rejects(n1, n2, alpha)].sum())


def trials_for_power(p1: float, p2: float, power: float = 0.8, alpha: float = 0.05, n_max: int = 2000) -> int | None:
    """The fewest trials per row (equal rows) at which :func:`fisher_power` reaches ``power``; None if not
    by ``n_max``. Power is not monotone in n for an exact test (it saws), so this is the first n reaching it."""
    if p1 == p2:
        return None
    n = 2
    while n <= n_max:
        if fisher_power(p1, p2, n, n, alpha) >= power:
            return n
        n = n + 1 if n < 40 else int(n * 1.05) + 1
    return None
