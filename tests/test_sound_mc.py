"""The sound lower bound never exceeds what 10^4 simulated runs allow (property tests).

On random continuous systems (:class:`tests.sound_util.Line`: uniform steps, clipped ends,
a jittering stay; mixed-label cells), random interval policies (with jumps where the
automaton has them) and random formulas, the lower bound L on P(φ) must not exceed

* the Clopper–Pearson upper bound (at 1 - 1e-6) on the probability that the policy's
  automaton run is still alive after H steps (an accepted run never dies), and
* the same bound on the probability of no bad prefix within H (P(φ) is at most that).

A planted bug — labels read at a cell's centre — is caught by the same comparison.  Where
``MapEnv`` has the sound kernel, random small maps with untrained nets are checked too.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ltlsynth.automata.translate import translate
from ltlsynth.check.sound.certify import sound_bounds
from ltlsynth.ltl.parser import parse
from ltlsynth.product import Product
from tests.sound_util import Line, TablePolicy, clopper_pearson_upper, monte_carlo

DELTA = 1e-6
RUNS = 10_000
HORIZON = 60

FORMULAS = [
    "F a & G !h",
    "F a",
    "G !h",
    "!h U a",
    "F (a & F b)",
    "G F a",
    "F G a",
    "G F a & G F b",
    "(F a) | G !h",
    "G (a -> F b)",
]


def random_case(seed: int, formula: str, env_cls: type[Line] = Line):
    rng = np.random.default_rng(seed)
    pts = np.sort(rng.uniform(0.5, 9.5, 6))
    regions = {
        "a": (float(pts[4]), float(pts[4] + rng.uniform(0.3, 1.5))),
        "b": (float(pts[0]), float(pts[0] + rng.uniform(0.3, 1.0))),
        "h": (float(pts[2]), float(pts[2] + rng.uniform(0.05, 0.6))),
    }
    s0 = float(rng.uniform(0.0, 9.0))
    env = env_cls(
        regions, (s0, s0 + float(rng.uniform(0.0, 1.0))), jitter=float(rng.uniform(0.05, 0.4))
    )
    prod = Product(env, translate(parse(formula)))
    k = int(rng.integers(2, 9))
    breaks = np.concatenate([[0.0], np.sort(rng.uniform(0, 10, k - 1)), [10.0 + 1e-9]])
    table = np.zeros((prod.num_q, k), dtype=np.int64)
    for q in range(prod.num_q):
        valid = np.flatnonzero(prod.action_mask(np.array([q]))[0])
        # jumps rarely, so that runs also move
        w = np.where(valid >= prod.num_env_actions, 0.3, 1.0)
        table[q] = rng.choice(valid, size=k, p=w / w.sum())
    pol = TablePolicy(breaks, table, prod.num_actions, prod.num_env_actions)
    return env, prod, pol


def violations(seed: int, formula: str, env_cls: type[Line] = Line, cells: int = 600) -> list[str]:
    _, prod, pol = random_case(seed, formula, env_cls)
    res = sound_bounds(prod, pol.possible, max_cells=cells, seconds=4.0, gap=0.005, base_cells=100)
    assert res.lower is not None and res.upper is not None, res.reason
    mc = monte_carlo(prod, pol.act, parse(formula), RUNS, HORIZON, seed=seed)
    out = []
    ub_alive = clopper_pearson_upper(mc["alive"], RUNS, DELTA)
    ub_bad = clopper_pearson_upper(mc["not_violated"], RUNS, DELTA)
    if res.lower > ub_alive:
        out.append(f"{formula} seed {seed}: L = {res.lower:.4f} > {ub_alive:.4f} (runs alive at H)")
    if res.lower > ub_bad:
        out.append(f"{formula} seed {seed}: L = {res.lower:.4f} > {ub_bad:.4f} (no bad prefix)")
    if res.lower > res.upper + 1e-9:
        out.append(f"{formula} seed {seed}: L > U")
    return out


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6), st.sampled_from(FORMULAS))
def test_lower_bound_never_exceeds_monte_carlo(seed, formula):
    """L <= the Monte Carlo upper bounds on random lines, policies and formulas."""
    assert violations(seed, formula) == []


@pytest.mark.slow
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6), st.sampled_from(FORMULAS))
def test_lower_bound_never_exceeds_monte_carlo_more(seed, formula):
    """The same, on more examples."""
    assert violations(seed, formula) == []


def test_bound_is_not_trivial_on_an_easy_case():
    """A policy that walks right into ``a`` past nothing: L is high (the test above would
    pass for an abstraction that always says 0)."""
    env = Line({"a": (7.0, 9.0), "b": (0.0, 0.2), "h": (0.0, 0.1)}, (3.0, 3.5))
    prod = Product(env, translate(parse("F a")))
    breaks = np.array([0.0, 7.5, 10.0 + 1e-9])
    table = np.tile(np.array([1, 2]), (prod.num_q, 1))
    pol = TablePolicy(breaks, table, prod.num_actions, prod.num_env_actions)
    res = sound_bounds(prod, pol.possible, max_cells=800, seconds=20.0)
    assert res.lower is not None and res.lower > 0.9


class CentreLabels(Line):
    """Planted bug: a cell's labels read at its centre."""

    def box_labels(self, lo, hi):
        c = (np.asarray(lo) + np.asarray(hi)) / 2
        lab = self.labels_batch(c)
        return lab, lab


def test_planted_centre_labels_are_caught():
    """A narrow hazard between the start and the target that no cell's centre sees: the
    planted variant's L exceeds the Monte Carlo upper bound; the real one's does not."""
    regions = {"a": (7.0, 8.5), "b": (0.0, 0.1), "h": (4.05, 4.12)}

    def case(cls):
        env = cls(regions, (1.0, 1.5), jitter=0.1)
        prod = Product(env, translate(parse("F a & G !h")))
        breaks = np.array([0.0, 7.2, 10.0 + 1e-9])
        table = np.tile(np.array([1, 2]), (prod.num_q, 1))
        pol = TablePolicy(breaks, table, prod.num_actions, prod.num_env_actions)
        # 40 cells of 0.275: no cell centre lies in the hazard
        res = sound_bounds(prod, pol.possible, seconds=10.0, refine=False, base_cells=40)
        mc = monte_carlo(prod, pol.act, parse("F a & G !h"), RUNS, HORIZON)
        return res.lower, clopper_pearson_upper(mc["not_violated"], RUNS, DELTA)

    lo_good, ub = case(Line)
    lo_bad, ub_bad = case(CentreLabels)
    assert lo_good <= ub
    assert lo_bad > ub_bad, (lo_bad, ub_bad)
