"""Jumps that a scheduler may postpone to a later state, and the transient-mark choice.

Claims (:func:`ltlsynth.automata.simulation.prune_postponable_jumps`): a jump ``s ⇒ d`` is
dropped only when, on every word of ``L(d)``, the initial part's run from ``s`` reaches a
state with a jump whose target includes the language left of ``d``'s run; that keeps the
language and the good-for-MDPs property.  (:func:`ltlsynth.automata.minimise.fill_transient`):
any marks on edges between SCCs keep every run's verdict.  Tested on words, against Spot and
against Storm, and on the formula from Owl's table that motivated the pruning.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.language import accepts
from ltlsynth.automata.minimise import fill_transient, minimise
from ltlsynth.automata.simulation import prune_postponable_jumps, share_jumps
from ltlsynth.automata.translate import translate
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.rewrite import simplify
from ltlsynth.testing.strategies import formulas
from tests.storm_util import _compare, _mismatches, random_mdp
from tests.storm_util import need_storm as _storm

APS = ("a", "b", "c")


def _lassos(
    rng: random.Random, aps: tuple[str, ...], count: int
) -> list[tuple[list[set[str]], list[set[str]]]]:
    """Random lasso words over ``aps`` (letters as sets of true names)."""

    def letter() -> set[str]:
        return {p for p in aps if rng.random() < 0.5}

    return [
        (
            [letter() for _ in range(rng.randint(0, 4))],
            [letter() for _ in range(rng.randint(1, 4))],
        )
        for _ in range(count)
    ]


def _fa_u_gb() -> Automaton:
    """Our LDBA for ``(F a) U (G b)`` before the pruning: 4 states, jumps 0 ⇒ 2 and 1 ⇒ 3.

    State 1 owes an ``a``; its jump guesses ``G b`` with ``G F a`` (state 3), which waiting
    for the ``a`` (back to state 0) and guessing ``G b`` there (state 2) covers.
    """
    a, b = 1, 2  # valuation bits of a and b
    es = []
    for v in range(4):
        if v & (a | b):
            es.append(Edge(0, 1 << v, 0))
        else:
            es.append(Edge(0, 1 << v, 1))
        es.append(Edge(1, 1 << v, 0 if v & a else 1))
        if v & b:
            es.append(Edge(2, 1 << v, 2, frozenset({0})))
            es.append(Edge(3, 1 << v, 3, frozenset({0}) if v & a else frozenset()))
    return Automaton(
        aps=("a", "b"),
        num_states=4,
        initial=(0,),
        edges=tuple(es),
        jumps=((0, 2), (1, 3)),
        accepting_part=frozenset({2, 3}),
    )


def test_postponable_jump_is_dropped_and_the_needed_one_kept():
    """The jump 1 ⇒ 3 of ``(F a) U (G b)`` goes, 0 ⇒ 2 stays; words keep their verdicts."""
    aut = _fa_u_gb()
    assert aut.is_product_ready()
    pruned = prune_postponable_jumps(aut)
    assert sorted(pruned.jumps) == [(0, 2)]
    rng = random.Random(5)
    for word in _lassos(rng, aut.aps, 300):
        assert accepts(pruned, *word) == accepts(aut, *word), word
    # Minimisation now reaches Owl's 3 states (Owl's portfolio: 3).
    assert minimise(aut).num_states == 3


def test_only_jump_of_fg_is_kept():
    """``F G a``'s single jump cannot be postponed anywhere: pruning leaves it."""
    raw = translate(parse("F G a"), minimise=False)
    assert prune_postponable_jumps(raw).jumps == raw.jumps


@settings(max_examples=30, deadline=None)
@given(formulas(APS, max_depth=3), st.integers(0, 10**6))
def test_pruned_raw_ldbas_keep_their_words(f, seed):
    """Pruning an unminimised LDBA keeps the verdict on random lassos, and product-readiness."""
    raw = translate(f, minimise=False)
    pruned = prune_postponable_jumps(raw)
    assert pruned.is_product_ready()
    rng = random.Random(seed)
    for word in _lassos(rng, raw.aps, 40):
        assert accepts(pruned, *word) == accepts(raw, *word), (str(f), word)


def test_states_with_the_same_edges_share_jumps_and_merge():
    """``(a U G a) | (b U G b)``: the initial state gets its successor's jumps; 6 -> 5 states.

    The initial state and its ``a ∧ b`` successor have the same letter edges, but only the
    successor jumps (postponed jumps); sharing lets them merge, as in Owl's 5-state LDBA.
    """
    f = parse("(a U G a) | (b U G b)")
    raw = translate(f, minimise=False)
    shared = share_jumps(raw)
    assert len(shared.jumps) > len(raw.jumps)
    rng = random.Random(11)
    for word in _lassos(rng, raw.aps, 300):
        assert accepts(shared, *word) == accepts(raw, *word), word
    assert translate(f).num_states == 5


@settings(max_examples=30, deadline=None)
@given(formulas(APS, max_depth=3), st.integers(0, 10**6))
def test_shared_jumps_keep_every_verdict(f, seed):
    """Sharing jumps on a minimised LDBA changes no lasso's verdict and keeps it product-ready."""
    a = translate(f)
    shared = share_jumps(a)
    assert shared.is_product_ready()
    rng = random.Random(seed)
    for word in _lassos(rng, a.aps, 40):
        assert accepts(shared, *word) == accepts(a, *word), (str(f), word)


@settings(max_examples=30, deadline=None)
@given(formulas(APS, max_depth=3), st.integers(0, 10**6))
def test_filled_transient_marks_keep_every_verdict(f, seed):
    """All marks on edges between SCCs change no lasso's verdict."""
    raw = translate(f, minimise=False, generalised=True)
    filled = fill_transient(raw)
    rng = random.Random(seed)
    for word in _lassos(rng, raw.aps, 40):
        assert accepts(filled, *word) == accepts(raw, *word), (str(f), word)


@settings(max_examples=15, deadline=None)
@given(formulas(APS, max_depth=3))
def test_pruned_ldbas_keep_the_language_against_spot(f):
    """Spot finds no word the pruned raw LDBA adds or loses."""
    pytest.importorskip("spot")
    from ltlsynth.crosscheck import compare_with_spot

    pruned = prune_postponable_jumps(translate(f, minimise=False))
    res = compare_with_spot(pruned, simplify(f))
    assert res.too_big is None and res.too_small is None, (str(f), res)


#: Formulas from Owl's table where postponed or shared jumps shrink our LDBAs (4 -> 3, 5 -> 4,
#: 11 -> 10, 6 -> 5, 4 -> 3).
POSTPONED = [
    "(a U G a) | (b U G b)",
    "F G (a | (b M !a))",
    "(F a) U (G b)",
    "G a & F G b & (F c | X F c)",
    "F a & (F G b | (F G a & F G c))",
    "G(a | ((!b) U (((b) U ((!b & ((c) R (!b))))))))",
]


@settings(max_examples=8, deadline=None)
@given(formulas(APS, max_depth=3), st.integers(0, 10**6))
def test_pruned_raw_ldbas_are_good_for_mdps(f, seed):
    """The pruned raw LDBA gives Storm's Pmax on random MDPs (branchy ones included)."""
    _storm()

    raw = translate(f, minimise=False)
    mdps = [random_mdp(3 * seed), random_mdp(seed + 1, max_states=6)]
    assert _compare(simplify(f), {"pruned": prune_postponable_jumps(raw)}, mdps) == []


@pytest.mark.parametrize("text", POSTPONED)
def test_postponed_formulas_are_good_for_mdps(text):
    """Every LDBA variant of a formula where postponing prunes jumps gives Storm's Pmax."""
    _storm()

    f = parse(text)
    assert _mismatches(f, [random_mdp(3 * i, max_states=6) for i in range(3)]) == []


def test_mu_form_accepts_a_word_of_its_formula():
    """Form μ of the asymmetric construction accepts ``(b ∧ c)^ω`` for this formula.

    ``a R F(¬a ∧ F c)`` holds at once on ``(¬a ∧ b ∧ c)^ω`` (``a`` never, ``c`` infinitely
    often), so the ``U`` does.  Form μ used to offer no jump from the initial state: the
    guess ``Y = {a R F(¬a ∧ F c)}`` was dropped because the closure of ``X`` asked for
    ``F ¬a``, which is no subformula of ``Y``'s member (found by the Spot check on Owl's
    table, where it reached ``translate`` for ``!a <-> (...)`` and two other formulas).
    """
    from ltlsynth.automata.af import asymmetric_ldba

    f = parse("(!b & G a | b & F !a) U a R F (!a & F c)")
    word = ((), ({"b", "c"},))
    assert accepts(asymmetric_ldba(f, mu_form=False), *word)
    assert accepts(asymmetric_ldba(f, mu_form=True), *word)
