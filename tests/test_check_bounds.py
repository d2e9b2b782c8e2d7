"""Tests of ltlsynth.check.bounds: binomial intervals, Okamoto's size, SPRT, confidence sequence."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import beta as beta_dist
from scipy.stats import binom, binomtest, norm

from ltlsynth.check import bounds as B
from ltlsynth.errors import CheckError

confidences = st.floats(0.5, 0.9999)


def _binomial_sd_slack(delta: float, trials: int) -> float:
    """Three binomial standard deviations of a miscoverage rate δ over ``trials`` trials."""
    return 3.0 * math.sqrt(delta * (1 - delta) / trials)


# ============================================================================ scipy agreement
@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 3000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))), confidences
)
def test_clopper_pearson_and_wilson_equal_scipy(kn, conf):
    """Catches any drift of cp/wilson from scipy's binomtest proportion_ci (exact, wilson)."""
    k, n = kn
    ref = binomtest(k, n)
    for method, name in (("cp", "exact"), ("wilson", "wilson")):
        ci = ref.proportion_ci(conf, name)
        got = B.interval(k, n, conf, method)
        assert got.lower == pytest.approx(ci.low, abs=1e-9)
        assert got.upper == pytest.approx(ci.high, abs=1e-9)
        assert (got.runs, got.successes, got.method, got.confidence) == (n, k, method, conf)


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 3000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))), confidences
)
def test_jeffreys_is_the_equal_tailed_beta_posterior_interval(kn, conf):
    """Catches a wrong prior or tail split in the Bayesian credible interval, and a missing
    edge rule (K = 0 must reach down to 0, K = N up to 1)."""
    k, n = kn
    got = B.interval(k, n, conf, "bayes")
    post = beta_dist(k + 0.5, n - k + 0.5)
    half = (1 - conf) / 2
    if k == 0:
        assert got.lower == 0.0
    else:
        assert got.lower == pytest.approx(post.ppf(half), abs=1e-9)
        # the tail really holds δ/2 (relative: quantiles near 0/1 are ill-conditioned)
        assert post.cdf(got.lower) == pytest.approx(half, rel=1e-5)
    if k == n:
        assert got.upper == 1.0
    else:
        assert got.upper == pytest.approx(post.ppf(1 - half), abs=1e-9)
        assert post.sf(got.upper) == pytest.approx(half, rel=1e-5)
    # at least 1−δ of the posterior mass, exactly 1−δ away from the edges
    mass = post.cdf(got.upper) - post.cdf(got.lower)
    assert mass >= conf - 1e-9
    if 0 < k < n:
        assert mass == pytest.approx(conf, abs=1e-7)


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 3000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))), confidences
)
def test_hoeffding_interval_is_the_clipped_symmetric_bound(kn, conf):
    """Catches a wrong half-width or missing clipping in the Okamoto–Hoeffding interval."""
    k, n = kn
    got = B.interval(k, n, conf, "hoeffding")
    half = math.sqrt(math.log(2 / (1 - conf)) / (2 * n))
    assert got.lower == pytest.approx(max(0.0, k / n - half), abs=1e-12)
    assert got.upper == pytest.approx(min(1.0, k / n + half), abs=1e-12)
    assert got.estimate == k / n


def test_okamoto_size_for_one_percent_at_99_percent():
    """Catches a wrong Okamoto formula: the issue's published figure is 26 492 runs."""
    assert B.hoeffding_runs(0.01, 0.99) == 26_492


@settings(max_examples=100, deadline=None)
@given(st.floats(1e-3, 0.5), confidences)
def test_okamoto_size_is_the_smallest_that_meets_the_bound(eps, conf):
    """Catches an off-by-one: N must satisfy 2exp(−2Nε²) ≤ δ and N − 1 must not."""
    n = B.hoeffding_runs(eps, conf)
    delta = 1 - conf
    assert 2 * math.exp(-2 * n * eps * eps) <= delta * (1 + 1e-12)
    assert n == 1 or 2 * math.exp(-2 * (n - 1) * eps * eps) > delta * (1 - 1e-12)


# ============================================================================ coverage
def _exact_coverage(method: str, n: int, ps: np.ndarray, conf: float) -> np.ndarray:
    """The exact probability over K ~ Bin(n, p) that the method's interval contains p, per p."""
    ivs = [B.interval(k, n, conf, method) for k in range(n + 1)]
    lo = np.array([iv.lower for iv in ivs])
    hi = np.array([iv.upper for iv in ivs])
    ks = np.arange(n + 1)
    return np.array(
        [binom.pmf(ks, n, p)[(lo <= p) & (p <= hi)].sum() for p in ps.tolist()], dtype=float
    )


@pytest.mark.parametrize("method", ["cp", "hoeffding"])
@pytest.mark.parametrize("n", [10, 57, 200])
def test_guaranteed_intervals_cover_at_every_p(method, n):
    """Catches a cp/hoeffding interval whose exact coverage falls below 1−δ for some p."""
    conf = 0.95
    ps = np.random.default_rng(2024).uniform(0.0, 1.0, size=200)
    assert _exact_coverage(method, n, ps, conf).min() >= conf - 1e-9


@pytest.mark.parametrize("method", ["wilson", "bayes"])
def test_approximate_intervals_cover_on_average(method):
    """Catches a broken wilson/bayes interval: their mean coverage over p is near nominal.

    Neither is guaranteed pointwise (Brown, Cai & DasGupta 2001 show dips near 0 and 1), so
    the law tested is the average over p uniform on (0, 1), within 0.01 of 1−δ.
    """
    conf = 0.95
    ps = np.random.default_rng(99).uniform(0.0, 1.0, size=200)
    assert _exact_coverage(method, 80, ps, conf).mean() >= conf - 0.01


@pytest.mark.parametrize("method", ["cp", "hoeffding", "wilson", "bayes"])
def test_coverage_by_simulation(method):
    """Catches an interval that misses p more often than δ in repeated checks (fixed seed).

    2000 repeated checks of 300 runs at p drawn once from a fixed seed in (0.2, 0.8), where
    all four methods are known to cover (for wilson/bayes only approximately: the slack is
    three binomial standard deviations of the miscoverage count plus 0.01).
    """
    conf, n, trials = 0.9, 300, 2000
    rng = np.random.default_rng(31337)
    p = float(rng.uniform(0.2, 0.8))
    ks = rng.binomial(n, p, size=trials)
    hits = sum(B.interval(int(k), n, conf, method).contains(p) for k in ks)
    slack = _binomial_sd_slack(1 - conf, trials) + (0.0 if method in ("cp", "hoeffding") else 0.01)
    assert hits / trials >= conf - slack


# ============================================================================ SPRT
def _fixed_size_for_sprt(test: B.SPRT) -> int:
    """The normal-approximation size of the fixed-n one-sided test with the same α, β, δ."""
    za, zb = norm.ppf(1 - test.alpha), norm.ppf(1 - test.beta)
    p0, p1 = test.p0, test.p1
    root = za * math.sqrt(p0 * (1 - p0)) + zb * math.sqrt(p1 * (1 - p1))
    return math.ceil((root / (p0 - p1)) ** 2)


@pytest.mark.parametrize(("p", "want"), [(0.999, "accept"), (0.6, "reject"), (0.0, "reject")])
def test_sprt_decides_easy_cases_with_fewer_runs_than_the_fixed_test(p, want):
    """Catches wrong hypotheses or thresholds: far from θ the SPRT must decide right, fast."""
    rng = np.random.default_rng(5)
    decisions, used = [], []
    for _ in range(100):
        r = B.sequential(
            lambda k: rng.random(k) < p, method="sprt", threshold=0.9, confidence=0.99, batch=16
        )
        decisions.append(r.decision)
        used.append(r.runs)
        assert r.stopped == "decision" and r.interval.runs == r.runs
    assert decisions.count(want) == 100
    fixed = _fixed_size_for_sprt(B.SPRT(0.9, 0.01, 0.01, 0.01))
    assert max(used) < fixed / 5
    assert B.hoeffding_runs(0.01, 0.99) > fixed  # the Okamoto size is larger still


def test_sprt_error_rate_at_the_boundary_of_h0():
    """Catches a swapped α/β or llr sign: at p = θ+δ the test rejects at most ≈ α of the time."""
    rng = np.random.default_rng(11)
    test0 = B.SPRT(0.5, 0.1, alpha=0.1, beta=0.1)
    trials, rejects = 400, 0
    for _ in range(trials):
        t = B.SPRT(0.5, 0.1, alpha=0.1, beta=0.1)
        while t.decision is None:
            t.update_outcomes(rng.random(64) < test0.p0)
        rejects += t.decision == "reject"
    # Wald: P(reject | p0) ≤ α/(1−β) up to overshoot
    assert rejects / trials <= 0.1 / 0.9 + _binomial_sd_slack(0.1, trials)


def test_sprt_llr_and_block_updates():
    """Catches an llr that is not Wald's ratio, or block updates that differ from run-by-run."""
    t = B.SPRT(0.8, 0.05, 0.05, 0.05)
    p0, p1 = 0.85, 0.75
    assert t.llr_of(30, 40) == pytest.approx(30 * math.log(p1 / p0) + 10 * math.log(0.25 / 0.15))
    xs = np.random.default_rng(3).random(500) < 0.8
    a = B.SPRT(0.8, 0.05, 0.05, 0.05)
    used = a.update_outcomes(xs)
    b = B.SPRT(0.8, 0.05, 0.05, 0.05)
    for i in range(used):
        b.update(int(xs[i]), 1)
    assert (a.decision, a.runs, a.successes) == (b.decision, b.runs, b.successes)
    assert b.decided_at == (used if b.decision else None)


def test_sprt_expected_runs_matches_simulation():
    """Catches a wrong operating characteristic: Wald's E[N] within 15 % of the simulated mean."""
    rng = np.random.default_rng(8)
    t0 = B.SPRT(0.9, 0.02, 0.05, 0.05)
    for p in (0.8, 0.95):
        runs = []
        for _ in range(200):
            t = B.SPRT(0.9, 0.02, 0.05, 0.05)
            while t.decision is None:
                t.update_outcomes(rng.random(32) < p)
            runs.append(t.runs)
        assert t0.expected_runs(p) == pytest.approx(np.mean(runs), rel=0.15)


def test_sprt_edge_thresholds():
    """Catches inf/nan llr at p0 = 1: one failure must reject, all successes accept."""
    t = B.SPRT(0.995, 0.01, 0.01, 0.01)
    assert t.p0 == 1.0
    assert t.update(10, 10) is None
    assert t.update(0, 1) == "reject"
    s = B.SPRT(0.995, 0.01, 0.01, 0.01)
    s.update_outcomes(np.ones(5000, dtype=bool))
    assert s.decision == "accept"


# ============================================================================ the CS
def test_confidence_sequence_keeps_coverage_under_optional_stopping():
    """Catches a CS that is only valid at a fixed time: peeking after every batch must not
    push its miscoverage over δ, while the fixed-n Clopper–Pearson interval does go over."""
    conf, trials, batches, size = 0.9, 200, 20, 50
    rng = np.random.default_rng(2718)
    p = 0.3
    cs_miss = cp_miss = 0
    for _ in range(trials):
        cs = B.ConfidenceSequence(conf, grid=1001)
        k = n = 0
        cs_bad = cp_bad = False
        for _ in range(batches):
            xs = rng.random(size) < p
            iv = cs.update(xs)
            k += int(xs.sum())
            n += size
            cs_bad |= not iv.contains(p)
            cp_bad |= not B.interval(k, n, conf, "cp").contains(p)
        cs_miss += cs_bad
        cp_miss += cp_bad
    slack = _binomial_sd_slack(1 - conf, trials)
    assert cs_miss / trials <= (1 - conf) + slack
    assert cp_miss / trials > (1 - conf) + slack  # peeking breaks the fixed-n interval


def test_stopping_at_plus_minus_epsilon_keeps_coverage():
    """Catches --epsilon stopping that loses coverage or stops before the interval is ±ε."""
    conf, trials, eps = 0.9, 150, 0.05
    rng = np.random.default_rng(1618)
    p = float(rng.uniform(0.05, 0.95))
    miss = 0
    for _ in range(trials):
        r = B.sequential(
            lambda k: rng.random(k) < p,
            method="cs",
            epsilon=eps,
            confidence=conf,
            batch=64,
            grid=1001,
        )
        assert r.stopped == "width" and r.interval.width <= 2 * eps
        miss += not r.interval.contains(p)
    assert miss / trials <= (1 - conf) + _binomial_sd_slack(1 - conf, trials)


def test_sequential_methods_need_far_fewer_runs_near_one():
    """Catches a CS or SPRT that cannot exploit small variance: at p ≈ 1 both must stop long
    before Okamoto's 26 492 runs for ±0.01 at 99 %."""
    okamoto = B.hoeffding_runs(0.01, 0.99)
    rng = np.random.default_rng(4)
    cs = B.sequential(lambda k: rng.random(k) < 0.998, method="cs", epsilon=0.01, confidence=0.99)
    sprt = B.sequential(
        lambda k: rng.random(k) < 0.998, method="sprt", threshold=0.95, confidence=0.99
    )
    assert cs.runs < okamoto / 10 and sprt.runs < okamoto / 10
    assert sprt.decision == "accept" and cs.interval.contains(0.998)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=400), st.sampled_from([0.8, 0.95, 0.99]))
def test_confidence_sequence_is_nested_and_grid_conservative(xs, conf):
    """Catches a non-monotone running intersection, or a grid that narrows the interval."""
    xs_arr = np.array(xs)
    fine = B.ConfidenceSequence(conf, grid=4001)
    coarse = B.ConfidenceSequence(conf, grid=1001)  # its points are among the fine grid's
    prev = (0.0, 1.0)
    for start in range(0, len(xs), 37):
        f = fine.update(xs_arr[start : start + 37])
        c = coarse.update(xs_arr[start : start + 37])
        assert prev[0] <= f.lower <= f.upper <= prev[1]
        assert c.lower <= f.lower and f.upper <= c.upper
        prev = (f.lower, f.upper)
    # every time inside a batch counts, so one batch or many pieces end in the same interval
    whole = B.ConfidenceSequence(conf, grid=4001).update(xs_arr)
    assert (whole.lower, whole.upper) == pytest.approx(prev, abs=1e-12)


def test_sequential_is_deterministic_given_the_draws():
    """Catches hidden randomness: the same draws give the same result and history."""

    def run(method: str) -> B.SequentialResult:
        rng = np.random.default_rng(77)
        return B.sequential(
            lambda k: rng.random(k) < 0.9,
            method=method,
            epsilon=0.02,
            confidence=0.95,
            threshold=0.8,
            batch=50,
        )

    for method in B.METHODS:
        a, b = run(method), run(method)
        assert a == b and a.history == b.history


def test_fixed_methods_draw_the_okamoto_size_for_an_epsilon():
    """Catches a fixed-size method that ignores ε or overshoots the last batch."""
    sizes: list[int] = []

    def draw(k: int) -> np.ndarray:
        sizes.append(k)
        return np.ones(k, dtype=np.int8)

    r = B.sequential(draw, method="cp", epsilon=0.05, confidence=0.95, batch=100)
    assert r.runs == sum(sizes) == B.hoeffding_runs(0.05, 0.95)
    assert r.interval.successes == r.runs and r.interval.upper == 1.0


def test_names_and_descriptions_cover_every_method():
    """Catches a method the report could not name."""
    assert set(B.NAMES) == set(B.DESCRIPTIONS) == set(B.METHODS)
    assert set(B.FIXED_METHODS) | set(B.SEQUENTIAL_METHODS) == set(B.METHODS)


# ============================================================================ bad input
@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: B.interval(5, 4, 0.95, "cp"), "cannot exceed"),
        (lambda: B.interval(-1, 4, 0.95, "cp"), "non-negative"),
        (lambda: B.interval(1, 0, 0.95, "cp"), "at least one run"),
        (lambda: B.interval(1, 4, 1.0, "cp"), "between 0 and 1"),
        (lambda: B.interval(1, 4, 0.0, "wilson"), "between 0 and 1"),
        (lambda: B.interval(1, 4, float("nan"), "cp"), "between 0 and 1"),
        (lambda: B.interval(1, 4, 0.9, "normal"), "unknown method"),
        (lambda: B.interval(1, 4, 0.9, "cs"), "sequence of outcomes"),
        (lambda: B.hoeffding_runs(0.0, 0.9), "epsilon"),
        (lambda: B.hoeffding_runs(-0.1, 0.9), "epsilon"),
        (lambda: B.hoeffding_runs(0.1, 1.5), "between 0 and 1"),
        (lambda: B.SPRT(1.2, 0.01), "threshold"),
        (lambda: B.SPRT(0.5, 0.6), "covers all"),
        (lambda: B.SPRT(0.5, 0.1, alpha=0.0), "alpha"),
        (lambda: B.ConfidenceSequence(1.0), "between 0 and 1"),
        (lambda: B.ConfidenceSequence(0.9).update(np.array([0, 2])), "0 or 1"),
        (lambda: B.sequential(lambda k: np.ones(k), method="cs", confidence=0.9), "epsilon"),
        (lambda: B.sequential(lambda k: np.ones(k), method="sprt", confidence=0.9, runs=9), "θ"),
        (lambda: B.sequential(lambda k: np.ones(k + 1), method="cp", confidence=0.9, runs=9), "9"),
        (lambda: B.sequential(lambda k: np.ones(k), method="cp", confidence=0.9), "epsilon"),
    ],
)
def test_bad_inputs_raise_check_error(call, match):
    """Catches bad counts, confidences, ε, methods or samplers slipping through unreported."""
    with pytest.raises(CheckError, match=match):
        call()


@pytest.mark.slow
@pytest.mark.parametrize("p", [0.01, 0.5, 0.99])
@pytest.mark.parametrize("epsilon", [None, 0.02])
def test_confidence_sequence_coverage_near_the_edges(p, epsilon):
    """Catches bets that break validity where they are most aggressive (p near 0 or 1, and
    the ε-tuned Kelly bets): the interval must hold at every peek in ≥ 1−δ of 1000 trials."""
    conf, trials = 0.9, 1000
    rng = np.random.default_rng([7, int(p * 100), 0 if epsilon is None else 1])
    miss = 0
    for _ in range(trials):
        cs = B.ConfidenceSequence(conf, epsilon=epsilon, grid=1001)
        bad = False
        for _ in range(30):
            bad |= not cs.update(rng.random(100) < p).contains(p)
        miss += bad
    assert miss / trials <= (1 - conf) + _binomial_sd_slack(1 - conf, trials)
