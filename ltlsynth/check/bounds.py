"""Bound a Bernoulli success probability from Monte Carlo runs: intervals and sequential tests.

A statistical check reduces to a binomial experiment: ``N`` runs, ``K`` of them satisfy the
property, and the figure to certify is the unknown success probability ``p``.  This module
holds every way the checker can bound ``p`` (the ``--method`` option):

* fixed-size intervals from ``(K, N)`` — :func:`interval`: Clopper–Pearson (exact, two-sided),
  Wilson's score interval, the Okamoto/Chernoff–Hoeffding interval and the Jeffreys-prior
  Bayesian credible interval;
* :func:`hoeffding_runs`, Okamoto's sample size for a ±ε interval;
* :class:`SPRT`, Wald's sequential probability ratio test for ``p ≥ θ``;
* :class:`ConfidenceSequence`, an anytime-valid confidence sequence (Waudby-Smith & Ramdas,
  JRSS-B 2023), valid under optional stopping — the basis of ``--epsilon`` stopping;
* :func:`sequential`, which draws batches of runs until the chosen method is done.

Where scipy has the same thing (Clopper–Pearson, Wilson, the Beta quantiles), the numbers are
scipy's: Clopper–Pearson and Jeffreys are Beta quantiles from :func:`scipy.stats.beta.ppf`,
which equal ``scipy.stats.binomtest(k, n).proportion_ci(...)`` to about 1e-12; Wilson is the
closed form scipy uses (Newcombe 1998), written out so that it is vectorisable and does not
root-find.  Bad inputs raise :class:`~ltlsynth.errors.CheckError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.optimize import brentq
from scipy.special import ndtri
from scipy.stats import beta as _beta

from ltlsynth.errors import CheckError

__all__ = [
    "DESCRIPTIONS",
    "FIXED_METHODS",
    "METHODS",
    "NAMES",
    "SEQUENTIAL_METHODS",
    "SPRT",
    "ConfidenceSequence",
    "Interval",
    "SequentialResult",
    "hoeffding_runs",
    "interval",
    "interval_from_outcomes",
    "sequential",
]

Method = Literal["cp", "wilson", "hoeffding", "bayes", "sprt", "cs"]

#: Every ``--method``, in the order the report lists them.
METHODS: tuple[str, ...] = ("cp", "wilson", "hoeffding", "bayes", "sprt", "cs")
#: The methods that bound ``p`` from the counts ``(K, N)`` of a fixed number of runs.
FIXED_METHODS: tuple[str, ...] = ("cp", "wilson", "hoeffding", "bayes")
#: The methods that decide how many runs to draw as they go.
SEQUENTIAL_METHODS: tuple[str, ...] = ("sprt", "cs")

#: Display names for the report.
NAMES: dict[str, str] = {
    "cp": "Clopper–Pearson",
    "wilson": "Wilson score",
    "hoeffding": "Okamoto–Hoeffding",
    "bayes": "Jeffreys (Bayesian)",
    "sprt": "Wald's SPRT",
    "cs": "Betting confidence sequence",
}

#: One-line descriptions for the report.
DESCRIPTIONS: dict[str, str] = {
    "cp": "exact two-sided binomial confidence interval; coverage at least the nominal level "
    "for every p and N (Clopper & Pearson 1934)",
    "wilson": "score interval; close to nominal coverage on average but not guaranteed for "
    "every p, especially near 0 and 1 (Wilson 1927)",
    "hoeffding": "p̂ ± sqrt(ln(2/δ)/(2N)); guaranteed but conservative, and fixes N in advance "
    "for a ±ε interval (Okamoto 1959, Hoeffding 1963)",
    "bayes": "equal-tailed credible interval of the Beta(K+1/2, N−K+1/2) posterior under the "
    "Jeffreys prior (0 or 1 at the edges, Brown, Cai & DasGupta 2001) — a Bayesian credible "
    "interval, not a frequentist confidence interval",
    "sprt": "Wald's sequential probability ratio test of p ≥ θ+δ against p ≤ θ−δ with error "
    "bounds α, β; stops as soon as the evidence decides (Wald 1945)",
    "cs": "anytime-valid confidence sequence from a hedged betting capital process; coverage "
    "holds at every number of runs at once, so it may stop when the interval is ±ε wide "
    "(Waudby-Smith & Ramdas, JRSS-B 2023)",
}


# ============================================================================ the interval
@dataclass(frozen=True)
class Interval:
    """Bounds ``[lower, upper]`` on a success probability from ``successes`` of ``runs``.

    ``confidence`` is the nominal level 1−δ; for ``method="bayes"`` it is the posterior mass
    of a credible interval, not a frequentist coverage.
    """

    lower: float
    upper: float
    method: str
    confidence: float
    runs: int
    successes: int

    @property
    def estimate(self) -> float:
        """The empirical success rate ``successes / runs`` (NaN when there are no runs)."""
        return self.successes / self.runs if self.runs else math.nan

    @property
    def width(self) -> float:
        """``upper − lower``."""
        return self.upper - self.lower

    def contains(self, p: float) -> bool:
        """Return whether ``lower ≤ p ≤ upper``."""
        return self.lower <= p <= self.upper

    @property
    def name(self) -> str:
        """The method's display name."""
        return NAMES.get(self.method, self.method)


# ============================================================================ validation
def _check_confidence(confidence: object) -> float:
    if isinstance(confidence, bool) or not isinstance(confidence, int | float | np.floating):
        raise CheckError(f"the confidence must be a number in (0, 1), not {confidence!r}")
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise CheckError(f"the confidence must lie strictly between 0 and 1, not {c}")
    return c


def _check_count(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise CheckError(f"the number of {what} must be an integer, not {value!r}")
    v = int(value)
    if v < 0:
        raise CheckError(f"the number of {what} must be non-negative, not {v}")
    return v


def _check_counts(successes: object, runs: object) -> tuple[int, int]:
    k = _check_count(successes, "successes")
    n = _check_count(runs, "runs")
    if n == 0:
        raise CheckError("an interval needs at least one run")
    if k > n:
        raise CheckError(f"{k} successes out of {n} runs: successes cannot exceed runs")
    return k, n


def _check_epsilon(epsilon: object) -> float:
    if isinstance(epsilon, bool) or not isinstance(epsilon, int | float | np.floating):
        raise CheckError(f"epsilon must be a number in (0, 1), not {epsilon!r}")
    e = float(epsilon)
    if not 0.0 < e < 1.0 or math.isnan(e):
        raise CheckError(f"epsilon must lie strictly between 0 and 1, not {e}")
    return e


def _check_method(method: object, allowed: tuple[str, ...]) -> str:
    if method not in allowed:
        raise CheckError(f"unknown method {method!r}; choose one of {', '.join(allowed)}")
    return str(method)


# ============================================================================ fixed-size
def _cp(k: int, n: int, delta: float) -> tuple[float, float]:
    lo = 0.0 if k == 0 else float(_beta.ppf(delta / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(_beta.ppf(1 - delta / 2, k + 1, n - k))
    return lo, hi


def _wilson(k: int, n: int, delta: float) -> tuple[float, float]:
    # Newcombe (1998), method 3 — the same expression and edge rules as scipy's binomtest.
    p = k / n
    z = float(ndtri(1 - delta / 2))
    denom = 2 * (n + z * z)
    center = (2 * n * p + z * z) / denom
    half = z / denom * math.sqrt(4 * n * p * (1 - p) + z * z)
    lo = 0.0 if k == 0 else max(0.0, center - half)
    hi = 1.0 if k == n else min(1.0, center + half)
    return lo, hi


def _hoeffding(k: int, n: int, delta: float) -> tuple[float, float]:
    half = math.sqrt(math.log(2 / delta) / (2 * n))
    p = k / n
    return max(0.0, p - half), min(1.0, p + half)


def _jeffreys(k: int, n: int, delta: float) -> tuple[float, float]:
    # Equal-tailed posterior quantiles, with the edge rule of Brown, Cai & DasGupta (2001):
    # lower = 0 when k = 0 and upper = 1 when k = n.  Without it a policy that never fails
    # (p = 1, so k = n in every check) would get an interval that always excludes the truth;
    # with it the set still holds at least 1−δ of the posterior mass.
    lo = 0.0 if k == 0 else float(_beta.ppf(delta / 2, k + 0.5, n - k + 0.5))
    hi = 1.0 if k == n else float(_beta.ppf(1 - delta / 2, k + 0.5, n - k + 0.5))
    return lo, hi


_FIXED: dict[str, Callable[[int, int, float], tuple[float, float]]] = {
    "cp": _cp,
    "wilson": _wilson,
    "hoeffding": _hoeffding,
    "bayes": _jeffreys,
}


def interval(successes: int, runs: int, confidence: float, method: str = "cp") -> Interval:
    """Return the two-sided ``method`` interval for ``successes`` out of ``runs`` at ``confidence``.

    ``method`` is one of :data:`FIXED_METHODS`:

    * ``"cp"`` — Clopper–Pearson: the Beta quantiles ``B(δ/2; K, N−K+1)`` and
      ``B(1−δ/2; K+1, N−K)``, 0 and 1 at the edges; coverage ≥ 1−δ for every ``p``.
    * ``"wilson"`` — Wilson's score interval (the inversion of the normal score test);
      coverage close to 1−δ on average over ``p`` but below it for some ``p`` and ``N``.
    * ``"hoeffding"`` — ``K/N ± sqrt(ln(2/δ)/(2N))`` clipped to [0, 1] (Hoeffding's
      inequality, in the sample-size form of Okamoto 1959); coverage ≥ 1−δ, conservative.
    * ``"bayes"`` — the equal-tailed 1−δ credible interval of the posterior
      ``Beta(K+1/2, N−K+1/2)`` under the Jeffreys prior ``Beta(1/2, 1/2)``, widened to 0
      when ``K = 0`` and to 1 when ``K = N`` (Brown, Cai & DasGupta, Stat. Sci. 2001: else
      it excludes p = 0 or 1 whenever every run agrees).  This is a statement of posterior
      belief, not a confidence interval: its frequentist coverage is near 1−δ for most ``p``
      but not guaranteed.

    The sequential methods (``"sprt"``, ``"cs"``) need the order of the outcomes, not only
    their counts: use :func:`interval_from_outcomes` or :func:`sequential` for them.
    """
    k, n = _check_counts(successes, runs)
    c = _check_confidence(confidence)
    if method in SEQUENTIAL_METHODS:
        raise CheckError(
            f"method {method!r} needs the sequence of outcomes, not only their counts"
            " (use interval_from_outcomes or sequential)"
        )
    m = _check_method(method, FIXED_METHODS)
    lo, hi = _FIXED[m](k, n, 1.0 - c)
    return Interval(lo, hi, m, c, n, k)


def hoeffding_runs(epsilon: float, confidence: float) -> int:
    """Return Okamoto's number of runs for a ±``epsilon`` interval at ``confidence``.

    ``N = ceil(ln(2/δ) / (2 ε²))`` makes ``P(|p̂ − p| > ε) ≤ 2 exp(−2Nε²) ≤ δ`` for every
    ``p`` (Okamoto 1959; Hoeffding 1963).  ±0.01 at 99 % needs 26 492 runs.
    """
    e = _check_epsilon(epsilon)
    c = _check_confidence(confidence)
    return math.ceil(math.log(2 / (1 - c)) / (2 * e * e))


# ============================================================================ Wald's SPRT
class SPRT:
    """Wald's sequential probability ratio test of ``p ≥ θ`` with an indifference region.

    Hypotheses (the convention of Younes & Simmons, CAV 2002, for statistical model checking):

    * ``H0: p ≥ p0`` with ``p0 = min(θ + δ, 1)`` — the property holds with margin;
    * ``H1: p ≤ p1`` with ``p1 = max(θ − δ, 0)`` — it fails with margin.

    ``alpha`` bounds the probability of rejecting H0 when it holds (deciding "reject" when in
    fact ``p ≥ p0``), ``beta`` the probability of accepting H0 when H1 holds.  Inside the
    indifference region ``(p1, p0)`` either answer may come out.  The test tracks the
    log-likelihood ratio of H1 to H0 after ``K`` successes in ``N`` runs,

        ``llr = K ln(p1/p0) + (N − K) ln((1 − p1)/(1 − p0))``,

    and decides "reject" (``p < θ``) once ``llr ≥ ln((1 − β)/α)`` and "accept" (``p ≥ θ``)
    once ``llr ≤ ln(β/(1 − α))`` (Wald, Ann. Math. Stat. 1945).  With these thresholds the
    actual error probabilities satisfy ``α' ≤ α/(1 − β)``, ``β' ≤ β/(1 − α)`` and
    ``α' + β' ≤ α + β`` (Wald's inequalities; the overshoot past a threshold only helps).
    "accept" thus means "p ≥ θ, and had p been ≤ θ − δ this would have happened with
    probability ≤ β'"; "reject" the converse with α'.  At the edges ``p0 = 1`` one failure
    rejects, and ``p1 = 0`` one success accepts.

    Expected number of runs (Wald's approximation, ignoring overshoot), with
    ``a = ln(β/(1−α))`` and ``b = ln((1−β)/α)``: under ``p = p0`` it is
    ``((1−α) a + α b) / E₀[z]`` and under ``p = p1`` ``(β a + (1−β) b) / E₁[z]``, where ``z``
    is one run's increment of ``llr``; :meth:`expected_runs` computes it for any ``p`` via the
    operating characteristic.  When ``p`` is far from θ (near 0 or 1 for a θ in the middle)
    the test stops after a few dozen runs, where a fixed-size test at the same ±δ needs
    thousands.
    """

    def __init__(
        self,
        theta: float,
        indifference: float = 0.01,
        alpha: float = 0.01,
        beta: float = 0.01,
    ) -> None:
        for name, value in (("theta", theta), ("indifference", indifference)):
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise CheckError(f"the SPRT's {name} must be a number, not {value!r}")
        if not 0.0 < float(theta) < 1.0:
            raise CheckError(f"the SPRT's threshold θ must lie strictly in (0, 1), not {theta}")
        if not 0.0 < float(indifference) < 1.0:
            raise CheckError(
                f"the SPRT's indifference δ must lie strictly in (0, 1), not {indifference}"
            )
        for name, value in (("alpha", alpha), ("beta", beta)):
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise CheckError(f"the SPRT's {name} must be a number, not {value!r}")
            if not 0.0 < float(value) < 0.5:
                raise CheckError(f"the SPRT's {name} must lie strictly in (0, 0.5), not {value}")
        self.theta = float(theta)
        self.indifference = float(indifference)
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.p0 = min(self.theta + self.indifference, 1.0)
        self.p1 = max(self.theta - self.indifference, 0.0)
        if self.p1 == 0.0 and self.p0 == 1.0:
            raise CheckError(
                f"θ ± δ = {self.theta} ± {self.indifference} covers all of [0, 1]:"
                " the SPRT would have nothing to tell apart (use a smaller indifference)"
            )
        self.lower_threshold = math.log(self.beta / (1 - self.alpha))
        self.upper_threshold = math.log((1 - self.beta) / self.alpha)
        self.successes = 0
        self.runs = 0
        self._decision: str | None = None
        self.decided_at: int | None = None

    # per-run increments of the log-likelihood ratio for a success and a failure
    @property
    def _z1(self) -> float:
        return -math.inf if self.p1 == 0.0 else math.log(self.p1 / self.p0)

    @property
    def _z0(self) -> float:
        return math.inf if self.p0 == 1.0 else math.log((1 - self.p1) / (1 - self.p0))

    def llr_of(self, successes: int, runs: int) -> float:
        """Return the log-likelihood ratio ln(L(p1)/L(p0)) after ``successes`` of ``runs``."""
        k, n = successes, runs
        s = 0.0
        if k:
            s += k * self._z1
        if n - k:
            s += (n - k) * self._z0
        return s

    @property
    def llr(self) -> float:
        """The current log-likelihood ratio of H1 (``p ≤ p1``) to H0 (``p ≥ p0``)."""
        return self.llr_of(self.successes, self.runs)

    @property
    def decision(self) -> str | None:
        """``"accept"`` (p ≥ θ), ``"reject"`` (p < θ), or None while undecided."""
        return self._decision

    def _judge(self, llr: float) -> str | None:
        if llr >= self.upper_threshold:
            return "reject"
        if llr <= self.lower_threshold:
            return "accept"
        return None

    def update(self, successes: int, runs: int) -> str | None:
        """Add ``successes`` out of ``runs`` more runs; return the decision (None if open).

        The counts are taken as a block: the decision is judged at the end of the block only,
        which is a valid stopping rule (the test merely stops at a later time than it could).
        Use :meth:`update_outcomes` to judge after every single run.  Updates after a decision
        are ignored.
        """
        k, n = _check_count(successes, "successes"), _check_count(runs, "runs")
        if k > n:
            raise CheckError(f"{k} successes out of {n} runs: successes cannot exceed runs")
        if self._decision is not None:
            return self._decision
        self.successes += k
        self.runs += n
        self._decision = self._judge(self.llr)
        if self._decision is not None:
            self.decided_at = self.runs
        return self._decision

    def update_outcomes(self, outcomes: np.ndarray) -> int:
        """Feed 0/1 ``outcomes`` in order, stopping at the first run that decides.

        Return how many of them were used (all of them when the test stays open).
        """
        xs = _outcomes(outcomes)
        if self._decision is not None or xs.size == 0:
            return 0
        ks = self.successes + np.cumsum(xs, dtype=np.int64)
        ns = self.runs + np.arange(1, xs.size + 1, dtype=np.int64)
        with np.errstate(invalid="ignore"):
            llr = _llr_vec(ks, ns, self._z1, self._z0)
        hit = np.flatnonzero((llr >= self.upper_threshold) | (llr <= self.lower_threshold))
        used = int(hit[0]) + 1 if hit.size else xs.size
        self.successes = int(ks[used - 1])
        self.runs = int(ns[used - 1])
        self._decision = self._judge(float(llr[used - 1]))
        if self._decision is not None:
            self.decided_at = self.runs
        return used

    def expected_runs(self, p: float) -> float:
        """Return Wald's approximation of the expected number of runs when the truth is ``p``.

        Wald's operating characteristic: with ``r1 = p1/p0`` and ``r0 = (1−p1)/(1−p0)`` the
        map ``h ↦ p(h) = (1 − r0^h)/(r1^h − r0^h)`` is increasing (``h = −1`` gives ``p1``,
        ``h = 1`` gives ``p0``); for the ``h`` with ``p(h) = p`` the probability of accepting
        is ``L = (e^{bh} − 1)/(e^{bh} − e^{ah})`` and ``E[N] ≈ (L a + (1 − L) b)/E_p[z]``
        (``a``, ``b`` the log thresholds, ``z`` one run's llr increment; at the balance point
        ``E_p[z] = 0`` it is ``−ab/E_p[z²]``).  Overshoot is ignored, so this slightly
        underestimates.  Needs ``0 < p1 < p0 < 1``.
        """
        if not (0.0 < self.p1 < self.p0 < 1.0):
            raise CheckError("expected_runs needs 0 < θ−δ and θ+δ < 1")
        if isinstance(p, bool) or not 0.0 <= p <= 1.0:
            raise CheckError(f"a probability lies in [0, 1], not {p}")
        a, b = self.lower_threshold, self.upper_threshold
        z1, z0 = self._z1, self._z0
        mean = p * z1 + (1 - p) * z0
        if p in (0.0, 1.0):
            return (b if p == 0.0 else a) / mean
        if abs(mean) < 1e-12:
            return -a * b / (p * z1 * z1 + (1 - p) * z0 * z0)

        def gap(h: float) -> float:
            # p(h) − p, computed as (r0^h − 1)/(r0^h − r1^h) − p without overflow for h > 0
            e0, e1 = h * z0, h * z1
            top = -math.expm1(e0) if abs(e0) < 700 else -math.copysign(math.inf, e0)
            bot = math.exp(min(e1, 700)) - math.exp(min(e0, 700))
            return top / bot - p

        if mean < 0:  # p above the balance point: h > 0
            hi = 1.0
            while gap(hi) < 0 and hi < 512:
                hi *= 2
            h = float(brentq(gap, 1e-12, hi, xtol=1e-14))
        else:
            lo = -1.0
            while gap(lo) > 0 and lo > -512:
                lo *= 2
            h = float(brentq(gap, lo, -1e-12, xtol=1e-14))
        ea, eb = math.exp(max(min(a * h, 700), -700)), math.exp(max(min(b * h, 700), -700))
        oc = (eb - 1) / (eb - ea)
        return (oc * a + (1 - oc) * b) / mean


def _llr_vec(ks: np.ndarray, ns: np.ndarray, z1: float, z0: float) -> np.ndarray:
    fails = ns - ks
    s1 = np.where(ks > 0, ks * z1, 0.0)
    s0 = np.where(fails > 0, fails * z0, 0.0)
    return np.asarray(s1 + s0, dtype=float)


def _outcomes(outcomes: object) -> np.ndarray:
    xs = np.asarray(outcomes)
    if xs.ndim != 1:
        raise CheckError(f"outcomes must be a 1-d array of 0/1, not of shape {xs.shape}")
    if xs.dtype == np.bool_:
        return xs.astype(np.int8)
    if not np.issubdtype(xs.dtype, np.integer) and not np.issubdtype(xs.dtype, np.floating):
        raise CheckError(f"outcomes must be 0/1 numbers or booleans, not {xs.dtype}")
    if xs.size and not np.all((xs == 0) | (xs == 1)):
        raise CheckError("outcomes must be 0 or 1")
    return xs.astype(np.int8)


# ============================================================================ betting CS
class ConfidenceSequence:
    """An anytime-valid confidence sequence for the mean of 0/1 outcomes (betting, hedged).

    The construction is the *hedged capital process* with *predictable plug-in* bets of
    Waudby-Smith & Ramdas ("Estimating means of bounded random variables by betting", JRSS-B
    2023, Theorem 3 and eq. (26)–(27)), written out by hand because no maintained Python
    library implements it for our batch/grid use.  For each candidate mean ``m`` two gamblers
    bet on the outcomes ``X_1, X_2, …``:

        ``K⁺_t(m) = Π_i (1 + λ⁺_i(m)(X_i − m))``,  ``K⁻_t(m) = Π_i (1 − λ⁻_i(m)(X_i − m))``,

    with ``λ⁺_i(m) = min(λ_i, c/m)``, ``λ⁻_i(m) = min(λ_i, c/(1 − m))``, ``c = 3/4`` (one of
    the paper's two suggested caps) and the predictable plug-in
    ``λ_i = sqrt(2 ln(2/δ) / (σ̂²_{i−1} · i · ln(1 + i)))``, where
    ``σ̂²_t = (1/4 + Σ_{j≤t} (X_j − μ̂_j)²)/(t + 1)`` and ``μ̂_t = (1/2 + Σ_{j≤t} X_j)/(t + 1)``
    use only the past.  When a target half-width ``epsilon`` is given the bets are instead
    ``λ_i = ε / σ̂²_{i−1}``, the growth-optimal (Kelly) bet against a mean ε away: any
    predictable bets give a valid sequence (the paper's Theorem 3 needs nothing else), so this
    does not touch coverage, it only makes the sequence tightest near ±ε — about the Okamoto
    size at p = 1/2 and far fewer runs near 0 and 1, where the plug-in bets of a sequence tuned
    for every time at once pay a ``log t`` factor (about 6× more runs at p = 1/2, ±0.01).

    Under the true mean both capitals are nonnegative martingales starting at 1, so by
    Ville's inequality ``P(∃t: max(K⁺_t, K⁻_t) ≥ 2/δ) ≤ δ``:
    the set ``C_t = {m : K⁺_t(m) < 2/δ and K⁻_t(m) < 2/δ}`` contains the mean at every ``t``
    simultaneously with probability ≥ 1−δ.  (This is ``max(θK⁺, (1−θ)K⁻) < 1/δ`` with θ = 1/2.)

    Candidate means live on a grid of ``grid`` points in [0, 1].  ``K⁺_t(m)`` is nonincreasing
    in ``m`` and ``K⁻_t(m)`` nondecreasing (each factor is, because ``λ⁺ m = min(λ m, c)``
    grows with m), so the rejected candidates form a down-set and an up-set: reporting the
    *largest grid point rejected by K⁺* as the lower bound and the *smallest rejected by K⁻*
    as the upper bound is conservative — the grid only ever widens the interval, by at most one
    grid step on each side.  Intervals are intersected over time (running max of lower, min
    of upper), which keeps the simultaneous coverage; a grid point once rejected is never
    updated again, so the work per run shrinks as the interval narrows.
    """

    def __init__(
        self,
        confidence: float,
        *,
        epsilon: float | None = None,
        grid: int = 4001,
        c: float = 0.75,
    ) -> None:
        self.confidence = _check_confidence(confidence)
        self.epsilon = None if epsilon is None else _check_epsilon(epsilon)
        if isinstance(grid, bool) or not isinstance(grid, int) or grid < 3:
            raise CheckError(f"the confidence sequence's grid needs at least 3 points, not {grid}")
        if not 0.0 < c < 1.0:
            raise CheckError(f"the bet cap c must lie in (0, 1), not {c}")
        self.delta = 1.0 - self.confidence
        self.c = float(c)
        self._m = np.linspace(0.0, 1.0, grid)
        self._log_threshold = math.log(2.0 / self.delta)
        self._log_kp = np.zeros(grid)
        self._log_km = np.zeros(grid)
        # indices [lo_i, hi_i] of the grid points not yet rejected on either side
        self._lo_i = 0
        self._hi_i = grid - 1
        self.runs = 0
        self.successes = 0
        self._sum_x = 0.0
        self._sum_sq = 0.0  # Σ (X_j − μ̂_j)²

    @property
    def lower(self) -> float:
        """The current (running-intersection) lower bound."""
        return float(self._m[self._lo_i - 1]) if self._lo_i > 0 else 0.0

    @property
    def upper(self) -> float:
        """The current (running-intersection) upper bound."""
        g = self._m.size
        return float(self._m[self._hi_i + 1]) if self._hi_i < g - 1 else 1.0

    def interval(self) -> Interval:
        """Return the current interval, valid simultaneously over every number of runs."""
        lo, hi = self.lower, self.upper
        if lo > hi:  # the sequence crossed (a miscoverage event, probability ≤ δ)
            lo = hi = 0.5 * (lo + hi)
        return Interval(lo, hi, "cs", self.confidence, self.runs, self.successes)

    def update(self, xs: np.ndarray, chunk: int = 128) -> Interval:
        """Feed a batch of 0/1 outcomes in order; return the interval after them."""
        x = _outcomes(xs).astype(float)
        for start in range(0, x.size, chunk):
            self._update(x[start : start + chunk])
        return self.interval()

    def _update(self, x: np.ndarray) -> None:
        b = x.size
        if b == 0:
            return
        t = self.runs + np.arange(1, b + 1, dtype=float)  # the time index of each outcome
        csum = self._sum_x + np.cumsum(x)
        mu = (0.5 + csum) / (t + 1)  # μ̂_t, after X_t
        sq = self._sum_sq + np.cumsum((x - mu) ** 2)
        sigma2 = (0.25 + sq) / (t + 1)  # σ̂²_t
        sigma2_prev = np.concatenate(([(0.25 + self._sum_sq) / (self.runs + 1)], sigma2[:-1]))
        lam = np.sqrt(2.0 * self._log_threshold / (sigma2_prev * t * np.log1p(t)))
        if self.epsilon is not None:
            lam = self.epsilon / sigma2_prev
        self.runs += b
        self.successes += int(x.sum())
        self._sum_x = float(csum[-1])
        self._sum_sq = float(sq[-1])
        if self._lo_i > self._hi_i:
            return
        sl = slice(self._lo_i, self._hi_i + 1)
        m = self._m[sl]
        with np.errstate(divide="ignore"):
            cap_p = np.where(m > 0, self.c / np.maximum(m, 1e-300), np.inf)
            cap_m = np.where(m < 1, self.c / np.maximum(1 - m, 1e-300), np.inf)
        lam_p = np.minimum(lam[:, None], cap_p[None, :])
        lam_m = np.minimum(lam[:, None], cap_m[None, :])
        diff = x[:, None] - m[None, :]
        inc_p = np.cumsum(np.log1p(lam_p * diff), axis=0)
        inc_m = np.cumsum(np.log1p(-lam_m * diff), axis=0)
        kp = self._log_kp[sl][None, :] + inc_p  # log K⁺ after each outcome of the batch
        km = self._log_km[sl][None, :] + inc_m
        self._log_kp[sl] = kp[-1]
        self._log_km[sl] = km[-1]
        # rejected at any time within the batch (the running intersection)
        rej_p = (kp >= self._log_threshold).any(axis=0)
        rej_m = (km >= self._log_threshold).any(axis=0)
        idx = np.arange(self._lo_i, self._hi_i + 1)
        if rej_p.any():
            self._lo_i = max(self._lo_i, int(idx[rej_p].max()) + 1)
        if rej_m.any():
            self._hi_i = min(self._hi_i, int(idx[rej_m].min()) - 1)


# ============================================================================ driver
@dataclass(frozen=True)
class SequentialResult:
    """The outcome of :func:`sequential`.

    ``interval`` bounds ``p`` with the method's guarantee (for ``"sprt"`` it is the betting
    confidence sequence run alongside, so that it stays valid at the SPRT's data-dependent
    stopping time).  ``stopped`` says why drawing stopped: ``"runs"`` (the fixed size was
    reached), ``"width"`` (the confidence sequence reached ±ε), ``"decision"`` (the SPRT
    decided) or ``"max_runs"`` (the budget ran out first).  ``history`` lists
    ``(runs, lower, upper)`` after every batch, for the report's convergence picture.
    """

    interval: Interval
    runs: int
    decision: str | None
    stopped: str
    method: str
    threshold: float | None = None
    epsilon: float | None = None
    history: tuple[tuple[int, float, float], ...] = field(default=(), repr=False)


def interval_from_outcomes(
    outcomes: np.ndarray, confidence: float, method: str = "cp", **options: float
) -> Interval:
    """Return ``method``'s interval on the 0/1 ``outcomes`` read in order.

    The fixed-size methods use only the counts.  ``"cs"`` feeds the outcomes to a
    :class:`ConfidenceSequence` (the result is valid at this and every earlier count);
    ``"sprt"`` has no interval of its own and reports the confidence sequence too.
    ``options`` go to :class:`ConfidenceSequence` (``grid``, ``c``).
    """
    xs = _outcomes(outcomes)
    m = _check_method(method, METHODS)
    if m in FIXED_METHODS:
        return interval(int(xs.sum()), int(xs.size), confidence, m)
    if xs.size == 0:
        raise CheckError("an interval needs at least one run")
    cs = ConfidenceSequence(confidence, **options)  # type: ignore[arg-type]
    iv = cs.update(xs)
    return Interval(iv.lower, iv.upper, m, iv.confidence, iv.runs, iv.successes)


def sequential(
    draw: Callable[[int], np.ndarray],
    *,
    method: str,
    confidence: float,
    epsilon: float | None = None,
    runs: int | None = None,
    threshold: float | None = None,
    indifference: float = 0.01,
    batch: int = 256,
    max_runs: int = 1_000_000,
    alpha: float | None = None,
    beta: float | None = None,
    grid: int = 4001,
) -> SequentialResult:
    """Draw batches of 0/1 outcomes with ``draw(k)`` until ``method`` is done; bound ``p``.

    * Fixed-size methods (``cp``, ``wilson``, ``hoeffding``, ``bayes``) draw exactly ``runs``
      runs, or :func:`hoeffding_runs` ``(epsilon, confidence)`` of them when only ``epsilon``
      is given (so that even the most conservative of them is ±ε wide).
    * ``cs`` draws until the confidence sequence is at most ``2ε`` wide (``epsilon`` needed),
      or until ``runs`` runs if only ``runs`` is given; the interval keeps its coverage
      although the stopping time depends on the data.
    * ``sprt`` draws until Wald's test of ``p ≥ threshold`` (indifference ``indifference``,
      error bounds ``alpha`` and ``beta``, both ``1 − confidence`` by default) decides; the
      reported interval is the confidence sequence on the same runs.

    ``draw(k)`` must return ``k`` outcomes (booleans or 0/1); batches are ``batch`` runs, the
    last one cut to the budget.  Given the same draws the result is the same.  ``max_runs``
    caps the sequential methods (``stopped="max_runs"`` says the cap was hit); ``grid`` is the
    confidence sequence's number of candidate means (its intervals are conservative by at
    most one grid step, ``1/(grid − 1)``, on each side).
    """
    m = _check_method(method, METHODS)
    conf = _check_confidence(confidence)
    eps = None if epsilon is None else _check_epsilon(epsilon)
    if runs is not None:
        runs = _check_count(runs, "runs")
        if runs == 0:
            raise CheckError("the number of runs must be at least 1")
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise CheckError(f"the batch size must be a positive integer, not {batch!r}")
    if isinstance(max_runs, bool) or not isinstance(max_runs, int) or max_runs < 1:
        raise CheckError(f"max_runs must be a positive integer, not {max_runs!r}")

    def pull(k: int) -> np.ndarray:
        xs = _outcomes(draw(k))
        if xs.size != k:
            raise CheckError(f"the sampler returned {xs.size} outcomes where {k} were asked for")
        return xs

    history: list[tuple[int, float, float]] = []
    if m in FIXED_METHODS:
        if runs is None and eps is None:
            raise CheckError(f"method {m!r} needs either a number of runs or an epsilon")
        n = runs if runs is not None else hoeffding_runs(eps, conf)  # type: ignore[arg-type]
        k = done = 0
        while done < n:
            xs = pull(min(batch, n - done))
            k += int(xs.sum())
            done += xs.size
            iv = interval(k, done, conf, m)
            history.append((done, iv.lower, iv.upper))
        return SequentialResult(
            interval(k, n, conf, m), n, None, "runs", m, threshold, eps, tuple(history)
        )

    cs = ConfidenceSequence(conf, epsilon=eps if m == "cs" else None, grid=grid)
    if m == "cs":
        if eps is None and runs is None:
            raise CheckError("method 'cs' needs an epsilon (stop at ±ε) or a number of runs")
        budget = runs if runs is not None else max_runs
        stopped = "runs" if runs is not None else "max_runs"
        while cs.runs < budget:
            iv = cs.update(pull(min(batch, budget - cs.runs)))
            history.append((cs.runs, iv.lower, iv.upper))
            if eps is not None and iv.width <= 2 * eps:
                stopped = "width"
                break
        return SequentialResult(
            cs.interval(), cs.runs, None, stopped, m, threshold, eps, tuple(history)
        )

    # sprt
    if threshold is None:
        raise CheckError("method 'sprt' needs a threshold θ (the test is of p ≥ θ)")
    delta = 1.0 - conf
    test = SPRT(
        threshold,
        indifference,
        alpha=delta if alpha is None else alpha,
        beta=delta if beta is None else beta,
    )
    budget = max_runs if runs is None else runs
    while test.runs < budget:
        xs = pull(min(batch, budget - test.runs))
        used = test.update_outcomes(xs)
        # The CS sees exactly the runs the test used, so the pair is a function of the draws.
        iv = cs.update(xs[:used])
        history.append((cs.runs, iv.lower, iv.upper))
        if test.decision is not None:
            break
    stopped = "decision" if test.decision is not None else ("runs" if runs else "max_runs")
    iv = cs.interval()
    return SequentialResult(
        Interval(iv.lower, iv.upper, "sprt", conf, iv.runs, iv.successes),
        test.runs,
        test.decision,
        stopped,
        m,
        float(threshold),
        eps,
        tuple(history),
    )
