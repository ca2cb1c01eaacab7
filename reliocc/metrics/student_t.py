"""Student's t distribution for integer degrees of freedom, in closed form (no scipy): the two-sided
probability, p-values and quantiles the report's intervals and tests use (``docs/statistics.md``).

P(|T| <= t) follows Abramowitz & Stegun 26.7.3 (odd df) and 26.7.4 (even df); a quantile is found by
bisection and cached. A non-integer df (Satterthwaite's) is rounded down by the callers, which makes
every interval a little wider, never narrower.
"""

from __future__ import annotations

import functools
import math


def _check_df(df: int) -> int:
    if isinstance(df, bool) or int(df) != df or df < 1:
        raise ValueError(f"degrees of freedom must be an integer >= 1; got {df!r}")
    return int(df)


def two_sided_probability(t: float, df: int) -> float:
    """P(|T| <= t) for Student's t with integer ``df`` >= 1 (0 for t <= 0, 1 for t = inf)."""
    df = _check_df(df)
    if not t > 0:
        return 0.0
    if math.isinf(t):
        return 1.0
    theta = math.atan(t / math.sqrt(df))
    c2 = math.cos(theta) ** 2
    if df % 2:  # odd: 2/pi (theta + sin cos (1 + 2/3 c^2 + 2*4/(3*5) c^4 + ...)), up to c^(df-3)
        term, total = 1.0, 1.0 if df > 1 else 0.0
        for k in range(1, (df - 1) // 2):
            term *= c2 * (2 * k) / (2 * k + 1)
            total += term
        return min(1.0, 2.0 / math.pi * (theta + math.sin(theta) * math.cos(theta) * total))
    term, total = 1.0, 1.0  # even: sin (1 + 1/2 c^2 + 1*3/(2*4) c^4 + ...), up to c^(df-2)
    for k in range(1, df // 2):
        term *= c2 * (2 * k - 1) / (2 * k)
        total += term
    return min(1.0, math.sin(theta) * total)


def two_sided_p(t: float, df: int) -> float:
    """The two-sided p-value P(|T| >= |t|); NaN for an undefined ``t``."""
    if math.isnan(t):
        return math.nan
    return max(0.0, 1.0 - two_sided_probability(abs(t), df))


def _density(t: float, df: int) -> float:
    """The density of Student's t at ``t``."""
    log_norm = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    return math.exp(log_norm - (df + 1) / 2 * math.log1p(t * t / df))


@functools.lru_cache(maxsize=65536)
def t_quantile(level: float, df: int) -> float:
    """The two-sided ``level`` quantile of Student's t: ``t_quantile(0.95, 2)`` = t_{0.975, 2} = 4.303.

    Safeguarded Newton on P(|T| <= t) = level (a bisection step wherever Newton would leave the bracket), to
    about 1e-13 relative."""
    df = _check_df(df)
    if not 0.0 < level < 1.0:
        raise ValueError(f"t quantile needs 0 < level < 1; got {level!r}")
    low, high = 0.0, 1.0
    while two_sided_probability(high, df) < level:
        low, high = high, high * 2.0
    t = (low + high) / 2
    for _ in range(200):
        gap = two_sided_probability(t, df) - level
        if gap < 0:
            low = t
        else:
            high = t
        slope = 2.0 * _density(t, df)
        step = t - gap / slope if slope > 0 else math.nan
        following = step if low < step < high else (low + high) / 2
        if abs(following - t) <= 1e-13 * max(t, 1e-300) or high - low <= 1e-13 * high:
            return following
        t = following
    return t
