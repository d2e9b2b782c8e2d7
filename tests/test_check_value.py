"""The Monte Carlo value U^Pol(s0) and its calibration against the nets (ltlsynth.check.value)."""

from __future__ import annotations

import math

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.check.value import calibrate, empirical_bernstein
from ltlsynth.spec import parse_spec
from ltlsynth.synth.policy import Policy, policy_from_nets
from ltlsynth.synth.qnets import QNets

CORRIDOR_SPEC = """env corridor
option runs = 200
option horizon = 20
option confidence = 0.9
option discount = 0.9
option seed = 5
formula
  F goal & G !hole
"""


def fixed_policy(spec_text: str = CORRIDOR_SPEC, action: int = 1, value: float = 1.0) -> Policy:
    """A policy that takes ``action`` everywhere and whose nets predict ``value`` for it.

    On the corridor action 1 ('right') is optimal, so the check's figures have exact values
    (:meth:`Corridor.bounded_value`).
    """
    spec = parse_spec(spec_text)
    product = spec.product()
    nets = QNets(
        product.num_q,
        product.env.state_dim,
        product.num_actions,
        4,
        zero_output=True,
        generator=torch.Generator().manual_seed(0),
    )
    with torch.no_grad():
        nets.b2[:, action] = value
    return policy_from_nets(
        nets,
        product,
        config={"gamma": spec.options.discount},
        spec_text=spec_text,
        spec_sha256="0" * 64,
        env_ref=spec.env_ref,
        seed=spec.options.seed,
    )


@settings(max_examples=20, deadline=None)
@given(
    st.floats(0.0, 1.0),
    st.floats(0.05, 5.0),
    st.integers(10, 400),
    st.sampled_from([0.8, 0.9, 0.99]),
)
def test_empirical_bernstein_brackets_the_mean_and_stays_in_range(
    p: float, b: float, n: int, conf: float
) -> None:
    """Catches an interval outside [0, b] or one that excludes its own sample mean."""
    x = b * (np.random.default_rng(n).random(n) < p)
    mean, lo, hi = empirical_bernstein(x, b, conf)
    assert 0.0 <= lo <= mean <= hi <= b * (1 + 1e-12)  # the float mean of b, b, ... may round up
    assert math.isclose(mean, float(x.mean()))


def test_empirical_bernstein_covers_at_its_level() -> None:
    """Catches a too-narrow bound: coverage of a known mean over 400 repeated samples.

    Returns are ``b · Beta(2, 5)`` (mean 2b/7); at confidence 0.9 the bound must cover in at
    least 90 % of repetitions (it is conservative, so no tolerance is needed).
    """
    rng = np.random.default_rng(123)
    b = 10.0
    truth = b * 2.0 / 7.0
    hits = 0
    for _ in range(400):
        x = b * rng.beta(2.0, 5.0, size=60)
        _, lo, hi = empirical_bernstein(x, b, 0.9)
        hits += lo <= truth <= hi
    assert hits / 400 >= 0.9


def test_small_variance_gives_a_narrower_bound_than_hoeffding() -> None:
    """Catches a Bernstein bound that ignores the variance (it would be as wide as Hoeffding)."""
    b, n, conf = 10.0, 5000, 0.99
    x = np.full(n, 3.0) + np.random.default_rng(0).normal(0, 0.01, n)
    _, lo, hi = empirical_bernstein(x, b, conf)
    hoeffding = b * math.sqrt(math.log(2 / (1 - conf)) / (2 * n))
    assert (hi - lo) / 2 < hoeffding / 4


def test_calibration_flags_a_wrong_prediction_and_adds_the_tail() -> None:
    """Catches the calibrated flag ignoring the prediction, or a missing truncation term."""
    rng = np.random.default_rng(1)
    returns = rng.uniform(0.4, 0.6, 2000)
    good = calibrate(
        returns, np.full(10, 0.5), gamma=0.9, reward_max=1.0, horizon=200, confidence=0.95
    )
    bad = calibrate(
        returns, np.full(10, 2.0), gamma=0.9, reward_max=1.0, horizon=200, confidence=0.95
    )
    assert good.calibrated and not bad.calibrated
    assert math.isclose(bad.gap, 2.0 - float(returns.mean()))
    assert math.isclose(good.truncation, 0.9**201 * 10.0)
    _, _, hi = empirical_bernstein(returns, 10.0, 0.95)
    assert math.isclose(good.upper, min(10.0, hi + good.truncation))
    assert "outside" in bad.sentence() and "inside" in good.sentence()


def test_check_estimates_the_value_from_the_runs_returns() -> None:
    """Catches a value estimate not made from the checked runs, or the wrong prediction.

    A reach-and-avoid corridor policy earns r_p = 1 at every frontier hit; its nets predict
    exactly 1.0 everywhere.  The estimate must be the mean discounted return of the runs
    (recomputed here from their hits) and the prediction 1.0.
    """
    from ltlsynth.check.run import check_policy, policy_setup
    from ltlsynth.check.traces import CHUNK, TraceSampler

    pol = fixed_policy()
    cert = check_policy(pol, runs=300)
    v = cert.value
    assert v is not None
    setup = policy_setup(pol)
    ts = TraceSampler(
        setup.product,
        pol.act,
        20,
        5,
        aps=setup.aps,
        label_columns=setup.label_columns,
        gamma=0.9,
        chunk=CHUNK,
    )
    tr = ts.draw(300)
    t = np.arange(21)
    expect = (tr.hits * np.where(t > 0, 0.9 ** (t - 1.0), 0.0)).sum(axis=1).mean()
    assert math.isclose(v["estimate"], float(expect), rel_tol=1e-12)
    assert math.isclose(v["predicted_mean"], 1.0, rel_tol=1e-6)
    assert v["lower"] <= v["estimate"] <= v["upper"]
