"""Small statistics for the sweep report: proportions with intervals, ECDFs, paired tests."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import binomtest

Z95 = 1.959963984540054
"""Two-sided 95 % normal quantile."""


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion (95 % by default); ``(nan, nan)`` for ``n = 0``.

    Chosen over the normal (Wald) interval because success rates near 0 or 1 are the interesting
    ones here, where Wald collapses to zero width."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def ecdf(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(x, F(x))`` step points of the empirical CDF of the finite ``values``; non-finite values
    (runs that never formed) count in the denominator, so the curve ends at the success share."""
    v = np.asarray(values, dtype=np.float64)
    n = v.size
    x = np.sort(v[np.isfinite(v)])
    return x, np.arange(1, x.size + 1) / max(n, 1)


@dataclass(frozen=True)
class PairedResult:
    """A sign test on paired differences ``a - b`` (ties dropped)."""

    n_pairs: int
    a_smaller: int
    b_smaller: int
    median_difference: float
    p_value: float
    """Two-sided exact binomial (sign test) p-value; ``nan`` with no untied pair."""


def sign_test(a: np.ndarray, b: np.ndarray) -> PairedResult:
    """Sign test of paired samples ``a``, ``b`` (same length, finite pairs only)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ok = np.isfinite(a) & np.isfinite(b)
    d = a[ok] - b[ok]
    lo, hi = int(np.sum(d < 0)), int(np.sum(d > 0))
    p = binomtest(lo, lo + hi).pvalue if lo + hi else math.nan
    med = float(np.median(d)) if d.size else math.nan
    return PairedResult(int(d.size), lo, hi, med, float(p))


def mcnemar(a_ok: np.ndarray, b_ok: np.ndarray) -> PairedResult:
    """Exact McNemar test of paired successes: counts ``a`` only / ``b`` only (as ``a_smaller``
    / ``b_smaller``: "a fails less"), p-value of the discordant pairs."""
    a_ok = np.asarray(a_ok, dtype=bool)
    b_ok = np.asarray(b_ok, dtype=bool)
    only_a, only_b = int(np.sum(a_ok & ~b_ok)), int(np.sum(~a_ok & b_ok))
    p = binomtest(only_a, only_a + only_b).pvalue if only_a + only_b else math.nan
    return PairedResult(int(a_ok.size), only_a, only_b, math.nan, float(p))
