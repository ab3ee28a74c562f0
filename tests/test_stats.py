"""benchmarks.stats against scipy and published worked examples."""

from __future__ import annotations

import itertools

import pytest
from scipy import stats as sps

from benchmarks.stats import fisher_exact, wilson_interval


def test_fisher_lady_tasting_tea():
    # Fisher (1935): 8 cups, 4 milk-first, all 4 named right -> one-sided 1/70; two-sided 2/70
    assert fisher_exact(4, 0, 0, 4) == pytest.approx(2 / 70, rel=1e-12)
    assert fisher_exact(3, 1, 1, 3) == pytest.approx(34 / 70, rel=1e-12)


def test_fisher_matches_scipy_on_benchmark_sized_tables():
    # every table of two 12-trial cells (the paper's multi-stage cells), and a sample of 72-trial pools
    cases = [(a, 12 - a, c, 12 - c) for a, c in itertools.product(range(13), range(13))]
    cases += [(55, 17, c, 72 - c) for c in range(0, 73, 3)]
    for t in cases:
        expected = sps.fisher_exact([[t[0], t[1]], [t[2], t[3]]], alternative="two-sided").pvalue
        assert fisher_exact(*t) == pytest.approx(expected, rel=1e-9, abs=1e-15), t


def test_wilson_newcombe_example_and_scipy():
    # Newcombe (1998), Table I: 81/263 -> 0.2553 to 0.3662; 0/10 -> 0 to 0.2775
    lo, hi = wilson_interval(81, 263)
    assert (round(lo, 4), round(hi, 4)) == (0.2553, 0.3662)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and round(hi, 4) == 0.2775
    for k, n in [(0, 24), (3, 24), (12, 24), (24, 24), (7, 12), (55, 72)]:
        ci = sps.binomtest(k, n).proportion_ci(method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_bad_counts_are_refused():
    with pytest.raises(ValueError):
        fisher_exact(-1, 2, 3, 4)
    with pytest.raises(ValueError):
        wilson_interval(5, 4)
