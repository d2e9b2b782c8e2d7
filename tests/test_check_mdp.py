"""Finite MDPs: validation, MECs, maximal reachability (VI, LP), the product, policies."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.translate import translate
from ltlsynth.check.mdp import (
    FiniteMDP,
    Method,
    accepting_end_components,
    max_acceptance,
    max_ec_probability,
    max_reachability,
    maximal_end_components,
    policy_probability,
    product,
)
from ltlsynth.errors import CheckError

METHODS: tuple[Method, ...] = ("vi", "lp")

# ------------------------------------------------------------------ strategies


@st.composite
def mdps(draw: st.DrawFn, max_states: int = 7, max_choices: int = 3, aps: int = 2) -> FiniteMDP:
    """Random small MDPs: sparse rows with random weights, random labels over ``aps`` APs."""
    n = draw(st.integers(1, max_states))
    choices = []
    for _ in range(n):
        rows = []
        for _ in range(draw(st.integers(1, max_choices))):
            succ = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=3, unique=True))
            w = [draw(st.integers(1, 4)) for _ in succ]
            rows.append({t: wi / sum(w) for t, wi in zip(succ, w, strict=True)})
        choices.append(rows)
    labels = [draw(st.integers(0, (1 << aps) - 1)) for _ in range(n)]
    names = ("a", "b", "c")[:aps]
    return FiniteMDP.from_choices(choices, labels, names, draw(st.integers(0, n - 1)))


def _chain_reach(P: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Reachability in a Markov chain by a dense linear solve (graph-pruned)."""
    can = target.copy()
    while True:
        new = can | ((P > 0) & can[None, :]).any(axis=1)
        if np.array_equal(new, can):
            break
        can = new
    x = target.astype(float)
    t = np.flatnonzero(can & ~target)
    if t.size:
        A = np.eye(len(t)) - P[np.ix_(t, t)]
        b = P[np.ix_(t, np.flatnonzero(target))].sum(axis=1)
        x[t] = np.linalg.solve(A, b)
    return x


def _brute_pmax(mdp: FiniteMDP, target: np.ndarray) -> np.ndarray:
    """Pmax(F target) by trying every memoryless deterministic policy (they suffice)."""
    n = mdp.num_states
    dense = mdp.matrix.toarray()
    best = np.zeros(n)
    ranges = [range(int(mdp.row_groups[s]), int(mdp.row_groups[s + 1])) for s in range(n)]
    for rows in itertools.product(*ranges):
        best = np.maximum(best, _chain_reach(dense[list(rows)], target))
    return best


def _brute_mecs(mdp: FiniteMDP) -> set[frozenset[tuple[int, int]]]:
    """MECs by definition: maximal sets of (state, local choice) pairs that form an EC."""
    n = mdp.num_states
    pairs = [
        (s, c) for s in range(n) for c in range(int(mdp.row_groups[s + 1] - mdp.row_groups[s]))
    ]
    succ = {(s, c): {t for t, p in mdp.choices(s)[c].items() if p > 0} for s, c in pairs}

    def is_ec(sel: frozenset[tuple[int, int]]) -> bool:
        states = {s for s, _ in sel}
        if any(not succ[p] <= states for p in sel):
            return False
        start = next(iter(states))
        for root in states:  # strongly connected: everyone reaches everyone
            seen, stack = {root}, [root]
            while stack:
                x = stack.pop()
                for s, c in sel:
                    if s == x:
                        for t in succ[(s, c)]:
                            if t not in seen:
                                seen.add(t)
                                stack.append(t)
            if seen != states:
                return False
        return bool(start in states)

    ecs = [
        frozenset(sel)
        for k in range(1, len(pairs) + 1)
        for sel in itertools.combinations(pairs, k)
        if is_ec(frozenset(sel))
    ]
    return {e for e in ecs if not any(e < f for f in ecs)}


# ------------------------------------------------------------------ validation


def test_rejects_probabilities_that_do_not_sum_to_one() -> None:
    """Catches: a row summing to 0.9 accepted (the LP would then be about a sub-MDP)."""
    with pytest.raises(CheckError, match="sum to"):
        FiniteMDP.from_choices([[{0: 0.9}]], [0], ())


def test_rejects_negative_probability_and_bad_successor() -> None:
    """Catches: negative probabilities or out-of-range successors slipping through."""
    with pytest.raises(CheckError, match="non-negative"):
        FiniteMDP.from_choices([[{0: 1.5, 1: -0.5}], [{1: 1.0}]], [0, 0], ())
    with pytest.raises(CheckError, match="outside the states"):
        FiniteMDP.from_choices([[{3: 1.0}]], [0], ())


def test_rejects_state_without_choice_and_bad_labels() -> None:
    """Catches: a deadlock state, or a label that is not a valuation of the APs."""
    with pytest.raises(CheckError, match="at least one choice"):
        FiniteMDP.from_choices([[{1: 1.0}], []], [0, 0], ())
    with pytest.raises(CheckError, match="not a valuation"):
        FiniteMDP.from_choices([[{0: 1.0}]], [4], ("a", "b"))
    with pytest.raises(CheckError, match="initial"):
        FiniteMDP.from_choices([[{0: 1.0}]], [0], (), initial=2)


def test_arrays_are_read_only() -> None:
    """Catches: a frozen MDP whose arrays can be changed behind the validation's back."""
    m = FiniteMDP.from_choices([[{0: 1.0}]], [0], ())
    with pytest.raises(ValueError):
        m.prob[0] = 0.5


# ------------------------------------------------------------------ hand examples


def _gamble() -> FiniteMDP:
    """State 0: ``risky`` reaches goal 1 w.p. 0.6 else hole 2; ``safe`` goes to 3, which
    reaches the goal w.p. 0.3 per try and otherwise returns to 0."""
    return FiniteMDP.from_choices(
        [
            [{1: 0.6, 2: 0.4}, {3: 1.0}],
            [{1: 1.0}],
            [{2: 1.0}],
            [{1: 0.3, 0: 0.7}],
        ],
        [0, 1, 2, 0],
        ("goal", "hole"),
    )


def test_hand_example_values() -> None:
    """Catches: the max taken wrongly, or the prob-1 precomputation missing loops."""
    m = _gamble()
    goal = np.array([False, True, False, False])
    # Looping through 3 reaches the goal with probability 1 (a geometric number of tries).
    for method in METHODS:
        np.testing.assert_allclose(
            max_reachability(m, goal, method), np.array([1.0, 1, 0, 1]), atol=1e-9
        )
    # Without the loop back (3 -> hole instead of 0) the best is the risky 0.6.
    m2 = FiniteMDP.from_choices(
        [[{1: 0.6, 2: 0.4}, {3: 1.0}], [{1: 1.0}], [{2: 1.0}], [{1: 0.3, 2: 0.7}]],
        [0, 1, 2, 0],
        ("goal", "hole"),
    )
    for method in METHODS:
        np.testing.assert_allclose(
            max_reachability(m2, goal, method), np.array([0.6, 1, 0, 0.3]), atol=1e-9
        )


def test_hand_example_ltl() -> None:
    """Catches: the product reading letters at the wrong time, or acceptance mis-marked."""
    m = _gamble()
    assert max_ec_probability(m, translate("F goal & G !hole")) == pytest.approx(1.0)
    # ``X goal`` reads the second letter: only ``risky`` can make it, w.p. 0.6.
    assert max_ec_probability(m, translate("X goal")) == pytest.approx(0.6)
    # ``goal`` reads the first letter, L(s0) = {}: false.
    assert max_ec_probability(m, translate("goal")) == pytest.approx(0.0)
    # Recurrence of both goal and hole is impossible (both absorbing).
    assert max_ec_probability(m, translate("G F goal & G F hole")) == pytest.approx(0.0)
    # Avoiding the goal forever: only the hole (risky, 0.4) does; the loop 0-3 hits it a.s.
    assert max_ec_probability(m, translate("F G !goal"), "lp") == pytest.approx(0.4)


def test_start_distribution_averages_the_values() -> None:
    """Catches: a start distribution ignored (only ``initial`` used)."""
    m = _gamble()
    m2 = FiniteMDP(
        m.row_groups,
        m.row_ptr,
        m.succ,
        m.prob,
        m.labels,
        m.aps,
        0,
        start=np.array([0, 0.5, 0.5, 0]),
    )
    assert max_ec_probability(m2, translate("F goal")) == pytest.approx(0.5)
    assert max_ec_probability(m2, translate("goal")) == pytest.approx(0.5)


def test_mecs_of_a_hand_example() -> None:
    """Catches: choices that leave the component kept, or a component split wrongly."""
    # 0 <-> 1 by choice 0 each; 1 also has a choice to 2; 2 absorbing.
    m = FiniteMDP.from_choices(
        [[{1: 1.0}], [{0: 1.0}, {2: 0.5, 0: 0.5}], [{2: 1.0}]], [0, 0, 0], ()
    )
    mecs = sorted(maximal_end_components(m))
    assert mecs == [((0, 1), {0: (0,), 1: (0,)}), ((2,), {2: (0,)})]


# ------------------------------------------------------------------ laws


@settings(max_examples=60, deadline=None)
@given(mdps(), st.data())
def test_lp_equals_value_iteration(m: FiniteMDP, data: st.DataObject) -> None:
    """Catches: LP constraints built wrongly, or VI stopping at a wrong fixpoint."""
    target = np.array(
        data.draw(st.lists(st.booleans(), min_size=m.num_states, max_size=m.num_states))
    )
    vi = max_reachability(m, target, "vi")
    lp = max_reachability(m, target, "lp")
    np.testing.assert_allclose(lp, vi, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(mdps(max_states=5, max_choices=2), st.data())
def test_value_iteration_equals_best_memoryless_policy(m: FiniteMDP, data: st.DataObject) -> None:
    """Catches: VI converging to a greatest fixpoint or missing a better policy."""
    target = np.array(
        data.draw(st.lists(st.booleans(), min_size=m.num_states, max_size=m.num_states))
    )
    np.testing.assert_allclose(max_reachability(m, target), _brute_pmax(m, target), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(mdps(max_states=4, max_choices=2))
def test_mecs_match_the_definition(m: FiniteMDP) -> None:
    """Catches: MECs that are not end components, not maximal, or missed."""
    got = {
        frozenset((s, c) for s in states for c in acts[s])
        for states, acts in maximal_end_components(m)
    }
    assert got == _brute_mecs(m)


@settings(max_examples=30, deadline=None)
@given(
    mdps(max_states=5, max_choices=2),
    st.sampled_from(["F a", "G a", "F G a", "G F a", "a U b", "G F a & G F b", "F (a & X b)"]),
)
def test_policy_value_never_exceeds_the_optimum(m: FiniteMDP, f: str) -> None:
    """Catches: the policy's chain accepting more runs than any scheduler can."""
    pm = product(m, translate(f))
    opt = max_acceptance(pm)
    rng = np.random.default_rng(0)
    k = np.diff(pm.mdp.row_groups)
    for _ in range(5):
        choice = rng.integers(0, k)
        val = policy_probability(pm, choice)
        assert bool((val <= opt + 1e-9).all())


@settings(max_examples=25, deadline=None)
@given(
    mdps(max_states=4, max_choices=2),
    st.sampled_from(["F a", "G a", "a U b", "G F a", "F G a & G F b"]),
)
def test_optimum_is_attained_by_some_product_policy(m: FiniteMDP, f: str) -> None:
    """Catches: an optimum that no memoryless product policy reaches (ECs wrong)."""
    pm = product(m, translate(f))
    k = np.diff(pm.mdp.row_groups)
    if float(np.prod(k.astype(float))) > 4096:  # keep the enumeration small
        return
    opt = max_acceptance(pm)[pm.initial]
    best = 0.0
    for choice in itertools.product(*[range(int(x)) for x in k]):
        best = max(best, float(policy_probability(pm, np.array(choice))[pm.initial]))
    assert best == pytest.approx(opt, abs=1e-9)


def test_accepting_ecs_need_every_set() -> None:
    """Catches: an EC counted as accepting when it holds only some of the sets."""
    # One MEC {0, 1}: 0 <-> 1; a holds in 0 only. ``G F a & G F !a`` needs both.
    m = FiniteMDP.from_choices([[{1: 1.0}], [{0: 1.0}]], [1, 0], ("a",))
    pm = product(m, translate("G F a & G F !a"))
    assert accepting_end_components(pm)
    m2 = FiniteMDP.from_choices([[{0: 1.0}], [{0: 1.0}]], [1, 0], ("a",), initial=1)
    assert max_ec_probability(m2, translate("G F a & G F !a")) == 0.0


def test_product_refuses_unknown_aps_and_limits_size() -> None:
    """Catches: an automaton AP silently read as false, or the size limit ignored."""
    m = _gamble()
    with pytest.raises(CheckError, match="not APs of the finite MDP"):
        product(m, translate("F zzz"))
    with pytest.raises(CheckError, match="more than 2 states"):
        product(m, translate("F goal"), max_states=2)


# ------------------------------------------------------------------ Storm


def _storm_pmax(m: FiniteMDP, formula: str) -> float:
    stormpy = pytest.importorskip("stormpy")
    from ltlsynth.check.prism import storm_value

    return storm_value(m, formula, stormpy=stormpy)


@pytest.mark.parametrize("seed", range(4))
def test_ec_probability_equals_storm(seed: int) -> None:
    """Catches: the product/EC route disagreeing with Storm's own LTL model checking."""
    pytest.importorskip("stormpy")
    rng = np.random.default_rng(1000 + seed)
    n = 6
    choices = []
    for _ in range(n):
        rows = []
        for _ in range(int(rng.integers(1, 3))):
            succ = rng.choice(n, size=int(rng.integers(1, 4)), replace=False)
            w = rng.integers(1, 5, size=len(succ)).astype(float)
            rows.append({int(t): float(x) for t, x in zip(succ, w / w.sum(), strict=True)})
        choices.append(rows)
    m = FiniteMDP.from_choices(choices, rng.integers(0, 4, size=n).tolist(), ("a", "b"))
    for f in ["F a & G !b", "G F a", "F G (a | b)", "G F a & G F b", "(a U b) | G F !a"]:
        ours = max_ec_probability(m, translate(f))
        assert ours == pytest.approx(_storm_pmax(m, f), abs=1e-6), f
