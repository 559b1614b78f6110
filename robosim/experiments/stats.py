"""Means with confidence intervals over seeds: Student's t, computed here (no SciPy needed).
The one interval of every report (``robosim compare``, ``robosim report``, the benchmarks).

For ``n`` values with mean ``x̄`` and sample standard deviation ``s``, the interval at level
``1 - α`` is ``x̄ ± t_{1-α/2, n-1} · s / sqrt(n)``, with ``t`` the quantile of Student's t with
``n - 1`` degrees of freedom. It assumes the values are independent draws from a distribution
near enough to normal; for a 0/1 outcome (success) it is a rough interval, reported the same way
so that every column reads alike. One value has no interval (NaN bounds).

The quantile ``t`` is exact (:func:`t_quantile`: bisection on the CDF from the regularised
incomplete beta function, to 1e-12), for every ``n`` and every level: a table of 4-digit
quantiles with an asymptotic expansion beyond it is off by up to 5e-5 and knows one level only.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TypedDict


class MeanCI(TypedDict):
    """A mean and its two-sided confidence interval: ``mean``, bounds ``lo`` and ``hi`` (the
    values' unit; NaN where undefined) and ``n``, the number of values it is over."""

    mean: float
    lo: float
    hi: float
    n: int


def _betacf(a: float, b: float, x: float) -> float:
    """The continued fraction of the regularised incomplete beta function (modified Lentz)."""
    tiny, eps = 1e-300, 1e-15
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < eps:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """The regularised incomplete beta function I_x(a, b), for a, b > 0 and x in [0, 1]."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x)
                + b * math.log1p(-x))
    front = math.exp(ln_front)
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(a, b, x) / a
    return 1.0 - front * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """P(T <= t) for Student's t with ``df`` degrees of freedom."""
    tail = 0.5 * betainc(0.5 * df, 0.5, df / (df + t * t))
    return 1.0 - tail if t > 0 else tail


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df`` degrees of freedom (bisection on
    :func:`t_cdf`, to 1e-12): e.g. ``t_quantile(0.975, 9) = 2.2622``."""
    if not (0.0 < p < 1.0) or not df > 0:
        raise ValueError(f"t_quantile: need 0 < p < 1 and df > 0, got p={p}, df={df}")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    lo, hi = 0.0, 1.0
    while t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


def mean_ci(values: Iterable[float | None], *, level: float = 0.95) -> MeanCI:
    """:class:`MeanCI` of the finite ``values`` (NaN and None left out): the mean
    and the two-sided t interval at ``level`` (see the module's docstring); NaN where there is no
    value (mean) or fewer than two (bounds)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return MeanCI(mean=math.nan, lo=math.nan, hi=math.nan, n=0)
    mean = math.fsum(xs) / n
    if n < 2:
        return MeanCI(mean=mean, lo=math.nan, hi=math.nan, n=1)
    var = math.fsum((x - mean) ** 2 for x in xs) / (n - 1)
    half = t_quantile(0.5 + 0.5 * level, n - 1) * math.sqrt(var / n)
    return MeanCI(mean=mean, lo=mean - half, hi=mean + half, n=n)
