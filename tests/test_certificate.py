"""The certificate: what a check establishes, its JSON form, and its coverage on known tasks."""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ltlsynth.check.certificate import LIMITS, Certificate, judge, judgement_rule
from ltlsynth.check.finite import evaluate_finite
from ltlsynth.check.run import check_policy
from ltlsynth.check.traces import TraceSampler
from ltlsynth.envs.tasks import Corridor
from ltlsynth.errors import CheckError
from ltlsynth.spec import parse_spec
from tests.test_check_value import CORRIDOR_SPEC, fixed_policy

FORMULA = "F goal & G !hole"


@pytest.fixture(scope="module")
def cert() -> Certificate:
    return check_policy(fixed_policy(), runs=300, threshold=0.9)


def test_json_round_trip_is_exact(cert: Certificate) -> None:
    """Catches a field lost or retyped on the way through JSON."""
    again = Certificate.from_json(cert.to_json())
    assert again == cert
    d = json.loads(cert.to_json())
    for key in (
        "runs",
        "horizon",
        "bounded_satisfied",
        "estimate",
        "lower",
        "upper",
        "confidence",
        "method",
        "satisfied",
        "violated",
        "undetermined",
        "infinite_lower",
        "infinite_upper",
        "schema_version",
        "sentence",
        "rule",
    ):
        assert key in d


def test_the_figures_are_consistent(cert: Certificate) -> None:
    """Catches an estimate not made of the counts, or bounds that do not bracket it."""
    assert cert.runs == 300
    assert math.isclose(cert.estimate, cert.bounded_satisfied / cert.runs)
    assert cert.lower <= cert.estimate <= cert.upper
    assert cert.satisfied + cert.violated + cert.undetermined == cert.runs
    assert cert.infinite_lower <= cert.infinite_upper
    # F goal & G !hole has no good prefix (after the goal the hole could still come)
    assert cert.no_good_prefix and cert.satisfied == 0
    assert any("No finite run can show" in s for s in cert.not_established)
    rows = {r.method: r for r in cert.bounds}
    assert set(rows) == {"cp", "wilson", "hoeffding", "bayes", "sprt", "cs"}
    assert rows["cp"].lower == cert.lower and rows["cp"].upper == cert.upper
    assert rows["hoeffding"].lower <= rows["cp"].lower  # Hoeffding is the most conservative
    assert sum(cert.first_hit_counts) + cert.never_hit == cert.runs
    assert cert.judgement == judge(cert.lower, cert.upper, 0.9)


def test_verdict_sentence_says_what_how_and_how_many(cert: Certificate) -> None:
    """Catches a sentence that drops the horizon, confidence, method or run count."""
    assert cert.sentence == (
        f"P(φ within 20 steps) ≥ {cert.lower:.4f} with confidence 0.9 — Clopper–Pearson, 300 runs"
    )
    assert "PASS when the lower bound is ≥ θ" in cert.rule


@given(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1))
def test_judgement_rule(a: float, b: float, theta: float) -> None:
    """Catches a PASS whose lower bound is below θ or a FAIL whose upper bound reaches it."""
    lo, hi = min(a, b), max(a, b)
    j = judge(lo, hi, theta)
    assert (j == "PASS") == (lo >= theta)
    assert (j == "FAIL") == (hi < theta)
    assert judge(lo, hi, None) is None
    assert "No threshold" in judgement_rule(None, "cp")


def _mutations() -> list[tuple[str, Any]]:
    big = "x" * (LIMITS["text"] + 1)
    nested: Any = 0
    for _ in range(LIMITS["depth"] + 3):
        nested = [nested]
    return [
        ("schema", "other"),
        ("schema_version", 99),
        ("runs", "300"),
        ("runs", True),
        ("runs", -1),
        ("estimate", 1.5),
        ("confidence", 1.0),
        ("method", "magic"),
        ("judgement", "MAYBE"),
        ("spec_text", big),
        ("first_hit_counts", list(range(LIMITS["list"] + 1))),
        ("abstraction", {"deep": nested}),
        ("versions", {"numpy": 2}),
        ("bounds", [{"method": "cp"}]),
        ("trajectories", [{"points": [[0.0, "a"]], "verdict": 1}]),
        ("trajectories", [{"run": 0, "points": [], "bounded": True, "verdict": 7}]),
        ("satisfied", 10**6),  # counts no longer add up to the runs
        ("lower", 1.0),  # lower above upper (upper < 1 in this certificate)
    ]


@pytest.mark.parametrize(("key", "value"), _mutations(), ids=lambda x: str(x)[:20])
def test_a_hostile_certificate_is_refused(cert: Certificate, key: str, value: Any) -> None:
    """Catches a certificate file whose sizes, types or sums are not checked on read."""
    d = json.loads(cert.to_json())
    if key == "lower":
        d["upper"] = 0.5
    d = copy.deepcopy(d)
    d[key] = value
    with pytest.raises(CheckError):
        Certificate.from_json(json.dumps(d))


def test_non_json_and_json_constants_are_refused() -> None:
    """Catches NaN/Infinity sneaking in as numbers, or a crash on garbage."""
    with pytest.raises(CheckError):
        Certificate.from_json('{"runs": NaN}')
    with pytest.raises(CheckError):
        Certificate.from_json(b"\xff\xfe")
    with pytest.raises(CheckError):
        Certificate.from_json("[1, 2]")
    with pytest.raises(CheckError):
        Certificate.from_json("{" * 100_000)


def test_intervals_cover_the_exact_probability_in_repeated_checks() -> None:
    """Catches intervals that miss the truth too often (the issue's coverage criterion).

    The always-right corridor policy is optimal, so ``P(φ within 20 steps)`` is
    :meth:`Corridor.bounded_value` and ``P(φ)`` is :meth:`Corridor.exact_value`.  60 checks of
    100 runs each, seeds 0..59, at confidence 0.8: each interval must contain its truth in at
    least 80 % of checks.  Tolerance: we accept 68 % (if the true coverage were exactly 80 %,
    fewer than 41 of 60 would occur with probability about 1 %); Clopper–Pearson is
    conservative, so the real rate is higher.
    """
    pol = fixed_policy()
    env = Corridor()
    bounded = env.bounded_value(FORMULA, 20)
    infinite = env.exact_value(FORMULA)
    assert bounded is not None and infinite is not None
    hit_b = hit_i = 0
    for seed in range(60):
        c = check_policy(pol, runs=100, seed=seed, confidence=0.8)
        hit_b += c.lower <= bounded <= c.upper
        hit_i += c.infinite_lower <= infinite <= c.infinite_upper
    assert hit_b / 60 >= 0.68
    assert hit_i / 60 >= 0.68


def _homing_act(goal: np.ndarray, noise: float):
    """Head for ``goal`` (left/right/up/down, the Mars maps' actions), random with ``noise``."""
    rng = np.random.default_rng(2024)

    def act(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        d = goal - s
        toward = np.where(
            np.abs(d[:, 0]) >= np.abs(d[:, 1]),
            np.where(d[:, 0] < 0, 0, 1),
            np.where(d[:, 1] > 0, 2, 3),
        )
        wild = rng.random(len(s)) < noise
        return np.where(wild, rng.integers(0, 5, len(s)), toward).astype(np.int64)

    return act


@pytest.mark.parametrize("task", ["mars-melas", "mars-coprates"])
def test_old_proxy_equals_the_bounded_figure_on_reach_and_stay_mars_tasks(task: str) -> None:
    """Catches a finite-trace reading that disagrees with the learner's proxy where it must not.

    On the paper's reach-and-stay tasks the proxy of :func:`ltlsynth.synth.lcnfq.rollout`
    (a frontier hit within H and alive at H) and φ on the H-step prefix are the same event,
    run by run — except at the boundary: a run that first enters the final target *at the
    last letter* satisfies φ on the prefix (G t2 holds on a one-letter suffix) but has not
    yet crossed the accepting edge (the LDBA marks the target's self-loop), so the proxy
    misses it.  The test checks both: exact agreement on every other run, and that every
    disagreement is such a last-letter entry.  The runs come from a uniformly random policy
    (its own seeded generator), so that some reach the targets and many die in the unsafe
    terrain.
    """
    from ltlsynth.envs.mars import PAPER

    text = f"env {task}\n" + "".join(
        f"ap {ap} = {label}\n"
        for ap, label in (
            (("t1", "target1"), ("t2", "target2"), ("u", "unsafe"))
            if task == "mars-melas"
            else (("t", "target"), ("u", "unsafe"))
        )
    )
    spec = parse_spec(text + f"formula\n  {PAPER[task].formula}\n")
    product = spec.product()
    aps = tuple(sorted(spec.formula.aps()))
    cols = product.env.label_index([spec.binding_map()[a] for a in aps])
    final = "t2" if task == "mars-melas" else "t"
    region = next(r for r in product.env.spec.regions if spec.binding_map()[final] in r.labels)
    lo, hi = region.region.bounding_box()
    ts = TraceSampler(
        product,
        _homing_act((np.asarray(lo) + np.asarray(hi)) / 2, 0.5),
        300,
        11,
        aps=aps,
        label_columns=cols,
        gamma=0.9,
    )
    tr = ts.draw(1024)
    finite = evaluate_finite(spec.formula, tr.letters, aps)
    proxy = tr.proxy_success
    assert not (proxy & ~finite).any()  # the proxy never claims more than φ on the prefix
    bit = (tr.letters >> aps.index(final)) & 1
    last_entry = (bit[:, -1] == 1) & (bit[:, -2] == 0)
    np.testing.assert_array_equal(finite & ~proxy, finite & last_entry)
    np.testing.assert_array_equal(finite[~last_entry], proxy[~last_entry])
    assert proxy.any() and not finite.all() and not tr.alive.all()  # every outcome occurs


@pytest.mark.slow
def test_trained_mars_policy_proxy_matches_rollout(tmp_path: Any) -> None:
    """Catches the checker's figure drifting from the learner's rollout on a trained policy."""
    from click.testing import CliRunner

    from ltlsynth.cli import main
    from ltlsynth.policyfile import load_policy
    from ltlsynth.synth.lcnfq import rollout

    out = tmp_path / "p.pt"
    r = CliRunner().invoke(main, ["synth", "specs/mars_exp1.ltl", "-o", str(out), "-q"])
    assert r.exit_code == 0, r.output
    c = check_policy(out, runs=2000)
    assert c.proxy_successes == c.bounded_satisfied
    pol = load_policy(out)
    spec = parse_spec(pol.spec_text)
    res = rollout(spec.product(), pol.act, 2000, 300, np.random.default_rng(0))
    # two independent samples of the same probability: within 4 standard errors
    p = (c.estimate + float(res.success.mean())) / 2
    se = math.sqrt(max(p * (1 - p), 1e-4) * 2 / 2000)
    assert abs(c.estimate - float(res.success.mean())) <= 4 * se


def test_spec_defaults_reach_the_check() -> None:
    """Catches options of the spec inside the policy file being ignored."""
    text = CORRIDOR_SPEC.replace("option runs = 200", "option runs = 64").replace(
        "option horizon = 20", "option horizon = 7"
    )
    c = check_policy(fixed_policy(text), threshold=None)
    assert (c.runs, c.horizon, c.confidence, c.seed) == (64, 7, 0.9, 5)
    assert c.judgement is None


def test_recurrence_properties_carry_the_finite_semantics_warning(cert: Certificate) -> None:
    """Catches a report that lets G F a on a prefix pass for 'a infinitely often'."""
    text = CORRIDOR_SPEC.replace("F goal & G !hole", "G F goal")
    c = check_policy(fixed_policy(text), runs=64)
    assert any("again and again" in s for s in c.not_established)
    assert not any("again and again" in s for s in cert.not_established)
