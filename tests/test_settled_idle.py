"""The idle rule settles rows without the nets only where no value could change the choice.

:meth:`Policy.act` with letters (the checker's path) takes the idle action on rows whose
code is BEST (an accepting idle loop, clear of any label change) without evaluating the
nets, because the rule sets the idle column to ``+inf`` there.  That is the argmax only
when no other value is ``+inf`` or NaN, which :class:`FiniteGrid` guarantees by interval
bounds.  These tests check the bound against the nets' own outputs, that the settled
choice is the full choice on trained-like and on overflowing nets, and that without the
bound (planted) an overflowing net's choice would change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.check.run import policy_setup
from ltlsynth.spec import load_spec
from ltlsynth.synth.idle import ClearanceMemo, FiniteGrid, stay_margin
from ltlsynth.synth.policy import Policy, policy_from_nets
from ltlsynth.synth.qnets import QNets

ROOT = Path(__file__).resolve().parents[1]


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 10**6),
    st.floats(0.1, 60.0),
    st.sampled_from(["log", "identity"]),
    st.integers(1, 3),
)
def test_a_finite_cell_bounds_every_score_of_its_net(
    seed: int, scale: float, value_map: str, dim: int
) -> None:
    """Where the grid says finite, every score the nets compute is within MAX_SCORE (and
    the values are finite); states outside the input box are never finite.  Breaks if the
    interval bound misses a sign (|w1|, |w2|), a bias, or the cell index is off."""
    g = torch.Generator().manual_seed(seed)
    nets = QNets(
        3, dim, 4, 8, value_map=value_map, low=np.zeros(dim), high=np.full(dim, 10.0), generator=g
    )
    with torch.no_grad():
        nets.w2.uniform_(-scale, scale, generator=g)
        nets.b2.uniform_(-scale / 4, scale / 4, generator=g)
    grid = FiniteGrid.of(nets)
    assert grid is not None
    rng = np.random.default_rng(seed)
    s = rng.uniform(-1.0, 11.0, size=(600, dim))
    q = rng.integers(0, 3, size=600)
    ok = grid.finite(s, q)
    outside = ((s < 0) | (s > 10)).any(axis=1)
    assert not ok[outside].any()
    with torch.no_grad():
        z = nets.forward_all(torch.as_tensor(s, dtype=torch.float32))  # [Q, N, A]
        z = z[torch.as_tensor(q), torch.arange(600)]
        vals = nets.to_value(z)
    assert bool((z[torch.as_tensor(ok)].abs() <= FiniteGrid.MAX_SCORE).all())
    assert bool(torch.isfinite(vals[torch.as_tensor(ok)]).all())
    if scale < 1.0:  # small nets: the bound must be useful, not only sound
        assert ok[~outside].all()


def _policy(seed: int, big: float = 0.0, inward: bool = False) -> tuple[Policy, object]:
    """Untrained nets on Mars Experiment 1 with the idle rule (``inward``: with its inward
    step); ``big`` adds to the first action's score in the accepting states (``exp``
    overflows float32 past 88.7)."""
    spec_path = ROOT / "specs" / "mars_exp1.ltl"
    product = load_spec(spec_path).product()
    g = torch.Generator().manual_seed(seed)
    lo, hi = product.env.bounds()
    nets = QNets(
        product.num_q,
        2,
        product.num_actions,
        16,
        value_map="log",
        low=np.asarray(lo),
        high=np.asarray(hi),
        generator=g,
    )
    pol = policy_from_nets(
        nets,
        product,
        spec_text=spec_path.read_text(),
        spec_path=str(spec_path),
        idle_rule=True,
        stay_margin=stay_margin(float(product.env.idle_jitter), 300),
        inward=inward,
    )
    assert pol._idle is not None and pol._idle.inward == inward
    with torch.no_grad():
        pol.nets.b2[torch.as_tensor(pol._idle.best_q), 0] += big
    return pol, product


def _rows(pol: Policy, product, n: int = 400) -> tuple[np.ndarray, ...]:
    """States inside target 2 (far from its rim) and near it, in every automaton state."""
    rng = np.random.default_rng(1)
    centre = np.array([236.0, 160.0])
    r = np.sqrt(rng.random(n)) * 9.5
    th = rng.uniform(0, 2 * np.pi, n)
    s = centre + np.column_stack([r * np.cos(th), r * np.sin(th)])
    q = rng.integers(0, product.num_q, n)
    letters = product.labels_to_valuation(product.env.labels_batch(s))
    return s, q, letters


@pytest.mark.parametrize(("big", "inward"), [(0.0, False), (200.0, False), (0.0, True)])
def test_the_settled_choice_is_the_full_choice(big: float, inward: bool) -> None:
    """With letters and a memo (the settled path) the actions are those of the plain call;
    on ordinary nets many rows are settled, on overflowing ones none of theirs is; the
    inward step's rows (within the margin) are left to the full choice."""
    pol, product = _policy(3, big, inward)
    s, q, letters = _rows(pol, product)
    plain = pol.act(s, q)
    seen: list[int] = []
    greedy = pol._greedy

    def counting(st, ql, *a):
        seen.append(len(ql))
        return greedy(st, ql, *a)

    pol._greedy = counting  # type: ignore[method-assign]
    memo = ClearanceMemo(len(q), 2)
    fast = pol.act(s, q, letters=letters, runs=np.arange(len(q)), memo=memo)
    np.testing.assert_array_equal(fast, plain)
    settled = len(q) - sum(seen)
    if big:
        assert settled == 0
        assert (plain[pol._idle.best_q[q]] != pol.idle_action).any()  # +inf wins there
    else:
        assert settled > 20


def test_without_the_bound_an_overflowing_net_would_change_the_choice(monkeypatch) -> None:
    """Planted: a grid that calls every cell finite settles the overflowing rows on the
    idle action, where the plain choice takes the overflowing first action."""
    pol, product = _policy(3, 200.0)
    s, q, letters = _rows(pol, product)
    plain = pol.act(s, q)
    monkeypatch.setattr(FiniteGrid, "finite", lambda self, st, ql: np.ones(len(ql), bool))
    bad = pol.act(s, q, letters=letters, runs=np.arange(len(q)), memo=ClearanceMemo(len(q), 2))
    assert (bad != plain).any()


def test_a_check_of_a_settling_policy_matches_its_plain_simulation() -> None:
    """The whole traces of a Mars chunk, settled path against the letter-free choice."""
    from ltlsynth.check import traces as T
    from tests.test_check_fast_path import _plain_act, _same, reference_chunk

    pol, _ = _policy(5)
    setup = policy_setup(pol)
    kw = dict(aps=setup.aps, label_columns=setup.label_columns, gamma=0.9, keep_states=3)
    fast = T.simulate_chunk(setup.product, pol.act, 64, 150, T.chunk_rng(7, 0), **kw)
    ref = reference_chunk(setup.product, _plain_act(pol), 64, 150, T.chunk_rng(7, 0), **kw)
    _same(fast, ref)
