"""Direct simulation on the accepting part of an LDBA, and the reduction built on it."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import minimise as Mn
from ltlsynth.automata.compare import check_language
from ltlsynth.automata.language import accepts
from ltlsynth.automata.translate import translate
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b", "c")


def _acc(a):
    return sorted(a.accepting_part or ())


@settings(max_examples=30)
@given(formulas(APS, max_depth=4))
def test_direct_simulation_is_a_preorder_that_implies_run_domination(f):
    """Reflexive, transitive; a simulating state's run accepts whenever the simulated one's does."""
    a = translate(f, minimise=False)
    states = _acc(a)
    sim = Mn.direct_simulation(a, states)
    for q in states:
        assert q in sim[q]
        for p in sim[q]:
            for r in sim[p]:
                assert r in sim[q], (str(f), q, p, r)


@settings(max_examples=30)
@given(
    formulas(APS, max_depth=4),
    st.lists(lasso_words(APS, max_prefix=3, max_loop=3), min_size=6, max_size=6),
)
def test_simulated_states_accept_less(f, words):
    """If p simulates q (inside the accepting part), every word q accepts p accepts."""
    a = translate(f, minimise=False)
    states = _acc(a)
    sim = Mn.direct_simulation(a, states)
    for q in states[:6]:
        for p in sorted(sim[q])[:6]:
            for u, v in words:
                if accepts(a.with_(initial=(q,), jumps=()), u, v):
                    assert accepts(a.with_(initial=(p,), jumps=()), u, v), (str(f), q, p)


@settings(max_examples=40)
@given(formulas(APS, max_depth=4), st.sampled_from(["transition", "state"]))
def test_reduction_keeps_the_language_and_product_readiness(f, acc):
    """reduce_by_simulation never adds states, stays product-ready, keeps the language (exact)."""
    a = Mn.trim(translate(f, acceptance=acc, minimise=False))
    b = Mn.trim(Mn.reduce_by_simulation(a))
    assert b.num_states <= a.num_states
    assert b.is_product_ready() or b.num_states == 0
    res = check_language(b, f)
    assert res.counterexample is None, (str(f), res.counterexample)


@settings(max_examples=30)
@given(formulas(APS, max_depth=4))
def test_jump_targets_of_translations_are_an_antichain(f):
    """After translate no state jumps to two targets of which one simulates the other."""
    a = translate(f)
    sim = Mn.direct_simulation(a, _acc(a))
    for src in range(a.num_states):
        ts = a.jumps_from[src]
        for d in ts:
            assert not any(d2 != d and d2 in sim[d] for d2 in ts), (str(f), src, d)


def test_dominated_jump_is_dropped():
    """A jump to ``G (a & b)`` next to one to ``G a`` is dominated and goes.

    (The asymmetric construction no longer builds such a jump for ``FG a & (FG b | FG c)``,
    so the automaton is written out: a waiting state jumping to both loops.)
    """
    from ltlsynth.automata import guards as Gd
    from ltlsynth.automata.automaton import Automaton, Edge

    full, a, b = Gd.full(2), Gd.literal(0, 2, True), Gd.literal(1, 2, True)
    before = Automaton(
        aps=("a", "b"),
        num_states=3,
        initial=(0,),
        edges=(Edge(0, full, 0), Edge(1, a & b, 1, frozenset({0})), Edge(2, a, 2, frozenset({0}))),
        num_sets=1,
        jumps=((0, 1), (0, 2)),
        accepting_part=frozenset({1, 2}),
    )
    after = Mn.minimise(before)
    assert len(set(after.jumps)) < len(set(before.jumps))
    assert after.num_states < Mn.merge_bisimilar(before).num_states
    assert accepts(after, [], [{"a"}]) and not accepts(after, [], [{"b"}])
