"""benchmarks.stats against published worked examples, its input checks, and the tables' use of it."""

from __future__ import annotations

import pytest
from scipy import stats as sps

from benchmarks import tables
from benchmarks.stats import fisher_exact, wilson_interval


def test_fisher_lady_tasting_tea():
    # Fisher (1935): 8 cups, 4 milk-first, all 4 named right -> one-sided 1/70; two-sided 2/70
    assert fisher_exact(4, 0, 0, 4) == pytest.approx(2 / 70, rel=1e-12)
    assert fisher_exact(3, 1, 1, 3) == pytest.approx(34 / 70, rel=1e-12)
    assert isinstance(fisher_exact(4, 0, 0, 4), float)  # a plain float, as the tables' JSON wants


def test_fisher_empty_margins_give_one():
    assert fisher_exact(0, 0, 0, 0) == 1.0
    assert fisher_exact(0, 0, 3, 4) == 1.0


def test_wilson_newcombe_example():
    # Newcombe (1998), Table I: 81/263 -> 0.2553 to 0.3662; 0/10 -> 0 to 0.2775
    lo, hi = wilson_interval(81, 263)
    assert (round(lo, 4), round(hi, 4)) == (0.2553, 0.3662)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and round(hi, 4) == 0.2775
    assert wilson_interval(0, 0) == (0.0, 1.0)  # no trials: nothing known


def test_wilson_z_is_the_two_sided_normal_quantile():
    # z = 2.5758 is 99 %: wider than the default 95 % interval, and scipy's 99 % Wilson interval
    lo95, hi95 = wilson_interval(7, 12)
    lo99, hi99 = wilson_interval(7, 12, z=2.5758293035489004)
    assert lo99 < lo95 and hi99 > hi95
    ci = sps.binomtest(7, 12).proportion_ci(confidence_level=0.99, method="wilson")
    assert (lo99, hi99) == pytest.approx((ci.low, ci.high), abs=1e-12)


@pytest.mark.parametrize("counts", [(-1, 2, 3, 4), (1.0, 2, 3, 4), (True, 2, 3, 4)])
def test_bad_fisher_counts_are_refused(counts):
    with pytest.raises(ValueError, match="fisher_exact: counts must be non-negative ints"):
        fisher_exact(*counts)


@pytest.mark.parametrize("args", [(5, 4), (-1, 4), (1, 2.0), (1, 4, 0.0), (1, 4, float("nan")), (1, 4, 40.0)])
def test_bad_wilson_inputs_are_refused(args):
    with pytest.raises(ValueError, match="wilson_interval"):
        wilson_interval(*args)


def _rec(policy: str, env_id: str, seed: int, success: bool) -> dict:
    return {"policy": policy, "env_id": env_id, "seed": seed, "task_success": success, "score": float(success),
            "sensing_success": success, "manipulation_success": success}


@pytest.mark.parametrize("ref_wins, wins", [(9, 2), (12, 0), (6, 6), (40, 23)])
def test_table1_p_values_are_scipys(ref_wins, wins):
    # the reference row and one other on the three base IDs: Table 1's p is scipy's two-sided Fisher p of the
    # pooled counts
    n = 24
    recs = []
    for i, env_id in enumerate(tables.MODALITIES):
        recs += [_rec(tables.REFERENCE, env_id, s, i * n + s < ref_wins) for s in range(n)]
        recs += [_rec("other", env_id, s, i * n + s < wins) for s in range(n)]
    rows = {r["policy"]: r for r in tables.table1(recs)}
    N = 3 * n
    want = sps.fisher_exact([[wins, N - wins], [ref_wins, N - ref_wins]], alternative="two-sided").pvalue
    assert rows["other"]["p_vs_reference"] == pytest.approx(want, rel=1e-12)
    assert rows["other"]["avg_success"] == wins
    ci = sps.binomtest(wins, N).proportion_ci(method="wilson")
    assert (rows["other"]["wilson_lo"], rows["other"]["wilson_hi"]) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_fisher_power_is_the_rejection_rate_of_the_test():
    """Exact power against a simulation of the same design; the size under the null stays under alpha (the
    exact test is conservative); power grows with the gap and with the trials."""
    import numpy as np

    from benchmarks.stats import fisher_exact, fisher_power, trials_for_power

    rng = np.random.default_rng(0)
    n, p1, p2 = 24, 0.6, 0.2
    sims = [fisher_exact(int(a), n - int(a), int(b), n - int(b)) <= 0.05
            for a, b in zip(rng.binomial(n, p1, 2000), rng.binomial(n, p2, 2000))]
    assert abs(fisher_power(p1, p2, n, n) - np.mean(sims)) < 0.03  # 3.5 standard errors
    assert fisher_power(0.3, 0.3, 30, 30) <= 0.05
    assert fisher_power(0.5, 0.1, 24, 24) > fisher_power(0.4, 0.1, 24, 24) > fisher_power(0.4, 0.1, 12, 12)
    n80 = trials_for_power(0.6, 0.2)
    assert n80 <= 40 and fisher_power(0.6, 0.2, n80, n80) >= 0.8
    assert all(fisher_power(0.6, 0.2, n, n) < 0.8 for n in range(2, n80))
    from benchmarks.stats import _fisher_rejects

    for n1, n2 in ((7, 9), (12, 12)):  # the vectorised rejection region is scipy's test, cell by cell
        want = np.array([[fisher_exact(a, n1 - a, b, n2 - b) <= 0.05 for b in range(n2 + 1)] for a in range(n1 + 1)])
        assert np.array_equal(_fisher_rejects(n1, n2, 0.05), want)
    assert trials_for_power(0.3, 0.3) is None
    with pytest.raises(ValueError):
        fisher_power(1.5, 0.2, 10, 10)
