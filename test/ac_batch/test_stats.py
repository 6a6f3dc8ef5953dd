"""The Clopper–Pearson bound against values that follow from its definition."""

from __future__ import annotations

import math

import pytest

from ac_batch import stats
from ac_batch.stats import binomial_cdf, clopper_pearson_upper


@pytest.mark.parametrize('n', [1, 10, 59, 1000, 100000])
def test_no_failure_of_n_gives_one_minus_alpha_to_the_one_over_n(n):
    # P(X ≤ 0) = (1 − p)^n = 0.05  ⇔  p = 1 − 0.05^(1/n)
    assert clopper_pearson_upper(0, n) == pytest.approx(1.0 - 0.05 ** (1.0 / n), rel=1e-12)


def test_the_rule_of_three():
    # 0 of n: p_u ≈ 3/n for large n (−ln 0.05 = 2.996)
    assert clopper_pearson_upper(0, 10**6) * 10**6 == pytest.approx(-math.log(0.05), rel=1e-5)


def test_all_failures_give_one():
    assert clopper_pearson_upper(7, 7) == 1.0


@pytest.mark.parametrize('k, n', [(1, 10), (3, 50), (10, 1000), (49, 100)])
def test_the_bound_solves_the_binomial_tail_equation(k, n):
    p = clopper_pearson_upper(k, n)
    assert binomial_cdf(k, n, p) == pytest.approx(0.05, abs=1e-9)


def test_one_of_ten_is_the_tabulated_value():
    # The exact one-sided 95 % upper limit for 1 event in 10 trials: 0.3942 (CP tables).
    assert clopper_pearson_upper(1, 10) == pytest.approx(0.39416, abs=1e-5)


def test_without_scipy_the_bisection_gives_the_same(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_scipy(name, *args, **kwargs):
        if name.startswith('scipy'):
            raise ImportError('no scipy')
        return real_import(name, *args, **kwargs)

    with_scipy = clopper_pearson_upper(4, 200)
    monkeypatch.setattr(builtins, '__import__', no_scipy)
    assert stats.clopper_pearson_upper(4, 200) == pytest.approx(with_scipy, abs=1e-12)


@pytest.mark.parametrize('k, n', [(-1, 5), (6, 5), (0, 0)])
def test_impossible_counts_are_refused(k, n):
    with pytest.raises(ValueError, match='failures'):
        clopper_pearson_upper(k, n)
