"""The policy's discounted return U^Pol(s0), estimated by Monte Carlo, beside the nets' value.

LCNFQ (Hasanbeig, Abate, Kroening, arXiv 1809.07823, Sec. 3) learns ``Q(s, q, a)`` for the
accepting-frontier reward with discount ``gamma``; the greedy value ``max_a Q(s0, q0, a)`` is
what the learner calls ``U(s0)``.  The checker measures the same quantity directly: the mean
of the runs' discounted returns ``sum_k gamma^k r_k`` (jumps are product transitions, so they
count in ``k``).  The two side by side — the *calibration* — say whether the learned values
can be trusted (a net that predicts 0.9 where the policy earns 0.3 has not converged, however
good the policy's success rate looks).

The interval.  One run's return lies in ``[0, b]`` with ``b = r_max / (1 - gamma)``
(``r_max`` the largest one-step reward), so the empirical-Bernstein bound of Maurer and
Pontil (*Empirical Bernstein Bounds and Sample Variance Penalization*, COLT 2009, Thm. 4),
used two-sided with ``delta/2`` per side, gives a finite-sample interval that is tight when
the returns vary little:

    |mean - U| <= sqrt(2 V ln(4/delta) / n) + 7 b ln(4/delta) / (3 (n - 1))

(``V`` the sample variance).  The runs stop at the horizon, so the estimate is of the
*truncated* return; the tail beyond ``H`` steps is at most ``gamma^(H+1) b`` and is added to
the upper bound.  A Student-t interval (asymptotic, no range needed) is reported beside it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["ValueCalibration", "calibrate", "empirical_bernstein"]


@dataclass(frozen=True)
class ValueCalibration:
    """The Monte Carlo estimate of U^Pol(s0) with its bounds, and the nets' prediction."""

    gamma: float
    runs: int
    estimate: float
    lower: float
    upper: float
    confidence: float
    method: str
    t_lower: float
    t_upper: float
    truncation: float
    return_bound: float
    predicted_mean: float
    predicted_min: float
    predicted_max: float
    trained_value: float | None

    @property
    def gap(self) -> float:
        """The nets' mean prediction minus the Monte Carlo estimate."""
        return self.predicted_mean - self.estimate

    @property
    def calibrated(self) -> bool:
        """Whether the nets' mean prediction lies inside the estimate's interval."""
        return self.lower <= self.predicted_mean <= self.upper

    def sentence(self) -> str:
        """One line for the report."""
        verdict = "inside" if self.calibrated else "outside"
        return (
            f"U^Pol(s0) = {self.estimate:.4f} (γ = {self.gamma:g}), "
            f"{self.confidence:.0%} interval [{self.lower:.4f}, {self.upper:.4f}] "
            f"({self.method}, {self.runs} runs); the nets predict {self.predicted_mean:.4f}, "
            f"{verdict} that interval (gap {self.gap:+.4f})"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data."""
        return asdict(self)


def empirical_bernstein(
    x: np.ndarray, bound: float, confidence: float
) -> tuple[float, float, float]:
    """Return ``(mean, lower, upper)``: Maurer–Pontil's two-sided bound for values in [0, b]."""
    x = np.asarray(x, dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return math.nan, 0.0, bound
    mean = float(x.mean())
    if n < 2 or bound <= 0:
        return mean, min(mean, 0.0), max(mean, bound)
    delta = 1.0 - confidence
    log = math.log(4.0 / delta)
    var = float(x.var(ddof=1))
    half = math.sqrt(2.0 * var * log / n) + 7.0 * bound * log / (3.0 * (n - 1))
    # clipped to the range, but never past the mean itself (rounding can put it a hair outside)
    return mean, min(mean, max(0.0, mean - half)), max(mean, min(bound, mean + half))


def _t_interval(x: np.ndarray, confidence: float) -> tuple[float, float]:
    n = int(x.size)
    if n < 2:
        return -math.inf, math.inf
    mean = float(x.mean())
    se = float(x.std(ddof=1)) / math.sqrt(n)
    if se == 0.0:
        return mean, mean
    lo, hi = stats.t.interval(confidence, n - 1, loc=mean, scale=se)
    return float(lo), float(hi)


def calibrate(
    returns: np.ndarray,
    predicted: np.ndarray,
    *,
    gamma: float,
    reward_max: float,
    horizon: int,
    confidence: float,
    trained_value: float | None = None,
) -> ValueCalibration:
    """Compare the runs' discounted ``returns`` with the nets' ``predicted`` values at s0.

    ``reward_max`` is the largest one-step reward (``M + y·m`` with LCNFQ's random term,
    else ``M``); ``horizon`` the steps each run took (for the truncation bound).
    """
    r = np.asarray(returns, dtype=np.float64)
    pred = np.asarray(predicted, dtype=np.float64)
    b = reward_max / (1.0 - gamma) if gamma < 1.0 else math.inf
    mean, lo, hi = empirical_bernstein(r, b, confidence)
    tail = gamma ** (horizon + 1) * b if gamma < 1.0 else math.inf
    t_lo, t_hi = _t_interval(r, confidence)
    finite = pred[np.isfinite(pred)]
    return ValueCalibration(
        gamma=float(gamma),
        runs=int(r.size),
        estimate=mean,
        lower=lo,
        upper=min(b, hi + tail),
        confidence=float(confidence),
        method="empirical Bernstein (Maurer & Pontil 2009)",
        t_lower=t_lo,
        t_upper=t_hi,
        truncation=float(tail),
        return_bound=float(b),
        predicted_mean=float(finite.mean()) if finite.size else math.nan,
        predicted_min=float(finite.min()) if finite.size else math.nan,
        predicted_max=float(finite.max()) if finite.size else math.nan,
        trained_value=None if trained_value is None else float(trained_value),
    )
