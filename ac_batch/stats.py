"""How sure a campaign is: a one-sided Clopper–Pearson bound on the failure probability.

With k failures among n independent scenarios, the exact one-sided (1 − α) upper bound
p_u on the probability p of a failure solves P(X ≤ k | n, p_u) = α for X ~ Bin(n, p_u),
i.e. p_u = Beta⁻¹(1 − α; k + 1, n − k) (Clopper and Pearson, 1934); k = n gives 1 and
k = 0 gives 1 − α^(1/n).  scipy's beta quantile is used when scipy is installed, else a
bisection on the binomial CDF (the same number to 1e-12).  No ROS import.
"""

from __future__ import annotations

import math


def clopper_pearson_upper(failures: int, trials: int, confidence: float = 0.95) -> float:
    """One-sided upper confidence bound on the failure probability.

    Parameters
    ----------
    failures
        k, scenarios that left the bound (0 ≤ k ≤ n).
    trials
        n ≥ 1 scenarios.
    confidence
        1 − α, in (0, 1).

    Returns
    -------
    float
        p_u with P(X ≤ k | n, p_u) = α.
    """
    if trials < 1 or not 0 <= failures <= trials:
        raise ValueError(f'need 0 ≤ failures ≤ trials and trials ≥ 1, got {failures} of {trials}')
    if not 0.0 < confidence < 1.0:
        raise ValueError(f'confidence must be in (0, 1), got {confidence!r}')
    if failures == trials:
        return 1.0
    alpha = 1.0 - confidence
    if failures == 0:
        return 1.0 - alpha ** (1.0 / trials)
    try:
        from scipy.stats import beta
    except ImportError:
        return _bisect(failures, trials, alpha)
    return float(beta.ppf(confidence, failures + 1, trials - failures))


def binomial_cdf(k: int, n: int, p: float) -> float:
    """P(X ≤ k) for X ~ Bin(n, p), summed in logs (n up to millions)."""
    if p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 1.0 if k >= n else 0.0
    log_p, log_q = math.log(p), math.log1p(-p)
    total = 0.0
    for i in range(k + 1):
        log_term = (
            math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1)
            + i * log_p + (n - i) * log_q
        )  # fmt: skip
        total += math.exp(log_term)
    return min(1.0, total)


def _bisect(failures: int, trials: int, alpha: float) -> float:
    lo, hi = 0.0, 1.0
    for _ in range(200):  # the CDF falls in p: halve until the bracket is one ulp wide
        mid = 0.5 * (lo + hi)
        if binomial_cdf(failures, trials, mid) > alpha:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)
