"""Delayed simulation on the accepting part, Löding's weak minimisation, and what they keep.

The claims (module docstrings of :mod:`ltlsynth.automata.simulation` and
:func:`ltlsynth.automata.minimise.merge_bisimilar`): the quotient by delayed-simulation
equivalence (union of the members' marks) keeps acceptance run by run, hence the language
and the good-for-MDPs property; pruning jumps to delayed-dominated targets keeps both; the
colour quotient of a weak part keeps acceptance run by run and is minimal on deterministic
weak automata.  Tested here on words (lassos), against Spot (language) and against Storm
(``Pmax``), with two planted wrong merges that the same checks must catch.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as Gd
from ltlsynth.automata import ldba as L
from ltlsynth.automata.af import asymmetric_ldba
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.constructors import is_cosafety, is_safety, normalise
from ltlsynth.automata.language import accepts
from ltlsynth.automata.minimise import direct_simulation, merge_bisimilar, minimise, trim
from ltlsynth.automata.simulation import (
    delayed_simulation,
    included,
    quotient_by_delayed_simulation,
    reduce_by_delayed_simulation,
)
from ltlsynth.automata.translate import translate
from ltlsynth.ltl.formula import TRUE
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.rewrite import simplify
from ltlsynth.testing.strategies import formulas


# ----------------------------------------------------------------------------- helpers
def _from(aut: Automaton, q: int) -> Automaton:
    """``aut`` started in ``q`` (to test languages state by state)."""
    return aut.with_(initial=(q,))


def _lassos(rng: random.Random, k: int, count: int) -> list[tuple[list[int], list[int]]]:
    """Random lasso words over ``k`` APs as (prefix, loop) lists of valuations."""
    out = []
    for _ in range(count):
        pre = [rng.randrange(1 << k) for _ in range(rng.randint(0, 4))]
        loop = [rng.randrange(1 << k) for _ in range(rng.randint(1, 5))]
        out.append((pre, loop))
    return out


def _accepts(aut: Automaton, word: tuple[list[int], list[int]]) -> bool:
    pre, loop = word
    names = aut.aps
    return accepts(
        aut, [Gd.letter_of(v, names) for v in pre], [Gd.letter_of(v, names) for v in loop]
    )


@st.composite
def deterministic_parts(draw: st.DrawFn) -> Automaton:
    """A random complete-or-partial deterministic automaton over one AP, 1–2 sets.

    Every state is the accepting part (no jumps), so the relations of this module apply to
    all of it.
    """
    n = draw(st.integers(1, 6))
    k = draw(st.integers(1, 2))
    full = Gd.full(1)
    a = Gd.literal(0, 1, True)
    edges = []
    for q in range(n):
        split = draw(st.booleans())
        for g in (a, full & ~a) if split else (full,):
            if draw(st.integers(0, 5)) == 0:
                continue  # a missing letter: the run dies
            d = draw(st.integers(0, n - 1))
            marks = frozenset(i for i in range(k) if draw(st.booleans()))
            edges.append(Edge(q, g, d, marks))
    return Automaton(
        aps=("a",),
        num_states=n,
        initial=(0,),
        edges=tuple(edges),
        num_sets=k,
        accepting_part=frozenset(range(n)),
    )


# ----------------------------------------------------------------------------- the relation
def _two_step_loop() -> Automaton:
    """``p --/∅--> q --/{0}--> p`` on every letter: language Σ^ω from both states."""
    full = Gd.full(1)
    return Automaton(
        aps=("a",),
        num_states=2,
        initial=(0,),
        edges=(Edge(0, full, 1), Edge(1, full, 0, frozenset({0}))),
        num_sets=1,
        accepting_part=frozenset({0, 1}),
    )


def test_delayed_simulation_relates_what_direct_simulation_cannot():
    """p and q of the two-step loop delay each other's marks by one step: delayed-equivalent."""
    a = _two_step_loop()
    d = delayed_simulation(a, [0, 1])
    assert d == {0: {0, 1}, 1: {0, 1}}
    # Direct simulation needs the marks step by step: neither state directly simulates the
    # other (q beats p now, but then p must simulate q's successor, which is p's... q).
    assert direct_simulation(a, [0, 1]) == {0: {0}, 1: {1}}


def test_delayed_simulation_needs_the_obligation_met():
    """A state that marks forever is not simulated by one that stops marking."""
    full, x = Gd.full(1), Gd.literal(0, 1, True)
    # 0: loops marked on every letter; 1: marked on !a, on a it moves to 2 which never marks.
    a = Automaton(
        aps=("a",),
        num_states=3,
        initial=(0,),
        edges=(
            Edge(0, full, 0, frozenset({0})),
            Edge(1, full & ~x, 1, frozenset({0})),
            Edge(1, x, 2),
            Edge(2, full, 2),
        ),
        num_sets=1,
        accepting_part=frozenset({0, 1, 2}),
    )
    d = delayed_simulation(a, [0, 1, 2])
    assert d[2] == {0, 1, 2}  # the never-marking 2 is simulated by everyone
    assert d[1] == {0, 1}  # 0 answers every letter of 1 with a mark; 2 stops marking
    assert d[0] == {0}  # on a^ω state 0 accepts and state 1 does not


@settings(max_examples=80, deadline=None)
@given(deterministic_parts(), st.integers(0, 10**6))
def test_delayed_simulation_is_between_direct_simulation_and_inclusion(a, seed):
    """direct ⊆ delayed, a preorder, and q ≤de p implies L(q) ⊆ L(p) on random lassos."""
    states = list(range(a.num_states))
    de = delayed_simulation(a, states)
    di = direct_simulation(a, states)
    words = _lassos(random.Random(seed), 1, 25)
    for q in states:
        assert di[q] <= de[q]
        assert q in de[q]
        for p in de[q]:
            assert de[p] <= de[q]  # transitive: whatever simulates p simulates q
            for w in words:
                if _accepts(_from(a, q), w):
                    assert _accepts(_from(a, p), w), (q, p, w)


@settings(max_examples=80, deadline=None)
@given(deterministic_parts(), st.integers(0, 10**6))
def test_delayed_quotient_keeps_acceptance_state_by_state(a, seed):
    """Every state of the quotient accepts exactly the lassos its members accept."""
    states = list(range(a.num_states))
    sim = delayed_simulation(a, states)
    qa = quotient_by_delayed_simulation(a, states, sim)
    assert qa.is_deterministic()
    rep = {q: min(p for p in sim[q] if q in sim[p]) for q in states}
    for w in _lassos(random.Random(seed), 1, 25):
        for q in states:
            assert _accepts(_from(qa, rep[q]), w) == _accepts(_from(a, q), w), (q, w)


@settings(max_examples=150, deadline=None)
@given(deterministic_parts(), st.integers(0, 10**6))
def test_weak_colour_quotient_keeps_acceptance(a, seed):
    """merge_bisimilar (Löding colours where weak) keeps the language of the automaton."""
    m = merge_bisimilar(trim(a))
    assert m.is_deterministic()
    for w in _lassos(random.Random(seed), 1, 30):
        assert _accepts(m, w) == _accepts(a, w), w


@settings(max_examples=80, deadline=None)
@given(deterministic_parts(), st.integers(0, 10**6))
def test_inclusion_is_implied_by_delayed_simulation_and_holds_on_words(a, seed):
    """q ≤de p implies included(q, p); included(q, p) implies L(q) ⊆ L(p) on random lassos."""
    states = list(range(a.num_states))
    de = delayed_simulation(a, states)
    words = _lassos(random.Random(seed), 1, 25)
    for q in states:
        for p in states:
            inc = included(a, q, p)
            if p in de[q]:
                assert inc, (q, p)
            if inc:
                for w in words:
                    if _accepts(_from(a, q), w):
                        assert _accepts(_from(a, p), w), (q, p, w)


def test_inclusion_sees_what_delayed_simulation_cannot():
    """The two states of the repeated-letter DBA have one language; delayed sees neither way."""
    a = _same_letter_twice()
    assert included(a, 0, 1) and included(a, 1, 0)
    assert delayed_simulation(a, [0, 1]) == {0: {0}, 1: {1}}
    # Σ^ω from both states of the two-step loop; a never-marking state is included in all.
    t = _two_step_loop()
    assert included(t, 0, 1) and included(t, 1, 0)
    x = Gd.literal(0, 1, True)
    m = Automaton(
        aps=("a",),
        num_states=2,
        initial=(0,),
        edges=(Edge(0, x, 0, frozenset({0})), Edge(1, Gd.full(1), 1)),
        num_sets=1,
        accepting_part=frozenset({0, 1}),
    )
    assert included(m, 1, 0) and not included(m, 0, 1)


# ----------------------------------------------------------------------------- planted merges
def _same_letter_twice() -> Automaton:
    """``GF((a & Xa) | (!a & X!a))`` as a DBA whose two states have the same language.

    State 0 means "the last letter was a", state 1 "it was !a"; reading the same letter
    again is marked.  L(0) = L(1) (both: infinitely often a letter repeats), so the states
    are fair-simulation equivalent — but not delayed-equivalent: on ``(a !a)^ω`` from 0 the
    run never marks, yet the union-of-marks quotient of {0, 1} would mark every step.
    """
    x = Gd.literal(0, 1, True)
    nx = Gd.full(1) & ~x
    return Automaton(
        aps=("a",),
        num_states=2,
        initial=(0,),
        edges=(
            Edge(0, x, 0, frozenset({0})),
            Edge(0, nx, 1),
            Edge(1, x, 0),
            Edge(1, nx, 1, frozenset({0})),
        ),
        num_sets=1,
        accepting_part=frozenset({0, 1}),
    )


def _redirect_keeping_marks(aut: Automaton, sim: dict[int, set[int]]) -> Automaton:
    """A *wrong* quotient: redirect every state to its class's least state, keeping its marks."""
    rep = {q: min(p for p in sim[q] if q in sim[p]) for q in sim}
    edges = tuple(
        Edge(e.src, e.guard, rep[e.dst], e.marks) for e in aut.edges if rep[e.src] == e.src
    )
    return aut.with_(edges=edges, initial=(rep[aut.initial[0]],))  # untrimmed: may be empty


def test_planted_fair_merge_is_wrong_and_delayed_refuses_it():
    """Merging language-equivalent states (fair simulation) accepts (a !a)^ω; delayed won't."""
    a = _same_letter_twice()
    assert delayed_simulation(a, [0, 1]) == {0: {0}, 1: {1}}
    fair = {0: {0, 1}, 1: {0, 1}}
    bad = trim(quotient_by_delayed_simulation(a, [0, 1], fair))
    assert bad.num_states == 1
    alternating = ([], [1, 0])  # valuations: a, !a, a, !a, ...
    assert not _accepts(a, alternating)
    assert _accepts(bad, alternating)  # the wrong merge accepts more
    assert reduce_by_delayed_simulation(a) is a  # the right one leaves it alone


def test_planted_representative_marks_merge_is_wrong():
    """Delayed-equivalent states merged with the representative's own marks lose the run."""
    a = _two_step_loop()
    sim = delayed_simulation(a, [0, 1])
    bad = _redirect_keeping_marks(a, sim)
    good = trim(reduce_by_delayed_simulation(a))
    word = ([], [0])
    assert _accepts(a, word) and _accepts(good, word)
    assert good.num_states == 1
    assert not _accepts(bad, word)  # one state, an unmarked loop: the empty language


# ----------------------------------------------------------------------------- Storm and Spot
try:  # Storm's side of the good-for-MDPs test (stormpy is a test extra)
    import stormpy  # noqa: F401

    from tests.test_gfm import _compare as _storm_compare
    from tests.test_gfm import random_mdp as _random_mdp
except ImportError:  # pragma: no cover - without stormpy those tests skip
    _storm_compare = _random_mdp = None


def _gfm_tools():
    if _storm_compare is None:
        pytest.skip("stormpy is not installed")
    return _storm_compare, _random_mdp


def test_storm_catches_the_planted_merges():
    """Both wrong merges change Pmax on random MDPs; the delayed reduction does not."""
    _compare, random_mdp = _gfm_tools()
    from ltlsynth.check.mdp import FiniteMDP

    # Random MDPs, and the two-state cycle a, !a, a, ... (where no letter ever repeats).
    cycle = FiniteMDP.from_choices([[{1: 1.0}], [{0: 1.0}]], [1, 0], ("a",))
    mdps = [cycle, *(random_mdp(seed, aps=("a",)) for seed in range(12))]
    f = parse("G F ((a & X a) | (!a & X !a))")
    a = _same_letter_twice()
    fair_bad = trim(quotient_by_delayed_simulation(a, [0, 1], {0: {0, 1}, 1: {0, 1}}))
    assert _compare(f, {"fair merge": fair_bad}, mdps), "no MDP exposed the fair merge"
    assert _compare(f, {"delayed": minimise(a), "original": a}, mdps) == []
    t = _two_step_loop()
    rep_bad = _redirect_keeping_marks(t, delayed_simulation(t, [0, 1]))
    assert _compare(TRUE, {"representative marks": rep_bad}, mdps)
    assert _compare(TRUE, {"delayed": reduce_by_delayed_simulation(t)}, mdps) == []


APS = ("a", "b", "c")


@settings(max_examples=10, deadline=None)
@given(formulas(APS, max_depth=3), st.integers(0, 10**6))
def test_delayed_reduction_of_unreduced_ldbas_is_good_for_mdps(f, seed):
    """The unminimised LDBA, reduced by delayed simulation alone, still gives Storm's Pmax."""
    _compare, random_mdp = _gfm_tools()
    raw = translate(f, minimise=False)
    red = reduce_by_delayed_simulation(raw)  # merged-away states stay, unreachable
    assert red.is_product_ready()
    mdps = [random_mdp(seed), random_mdp(seed + 1, max_states=6)]
    assert _compare(simplify(f), {"raw": raw, "delayed": red}, mdps) == []


@settings(max_examples=25, deadline=None)
@given(formulas(APS, max_depth=3))
def test_delayed_reduction_keeps_the_language_against_spot(f):
    """Spot finds no word that the delayed-reduced LDBA adds or loses (both directions)."""
    pytest.importorskip("spot")
    from ltlsynth.crosscheck import compare_with_spot

    raw = translate(f, minimise=False)
    red = reduce_by_delayed_simulation(raw)
    res = compare_with_spot(red, simplify(f))
    assert res.too_big is None and res.too_small is None, (str(f), res)


# ----------------------------------------------------------------------------- exactness
@settings(max_examples=40, deadline=None)
@given(formulas(APS, max_depth=4))
def test_safety_and_cosafety_constructions_tie_after_minimisation(f):
    """Löding's minimisation is exact: af's and the tableau's automata minimise to one size.

    This is what lets the portfolio build only one of them for (co-)safety formulas.
    """
    # The largest (co-)safety subformulas of a random formula: random (co-)safety formulas.
    subs = [s for s in normalise(simplify(f)).subformulas() if is_safety(s) or is_cosafety(s)]
    size = max(len(str(s)) for s in subs)
    for g in {s for s in subs if len(str(s)) == size}:
        a = minimise(asymmetric_ldba(g))
        b = minimise(L._general(g, 10_000, True))
        assert a.is_deterministic() and b.is_deterministic()
        assert a.num_states == b.num_states, str(g)


@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(formulas(APS, max_depth=5))
def test_safety_and_cosafety_constructions_tie_thoroughly(f):
    """The tie of the (co-)safety constructions on many larger random formulas (slow)."""
    test_safety_and_cosafety_constructions_tie_after_minimisation.hypothesis.inner_test(f)


#: Formulas over a, b, c whose LDBAs shrink when jumps are pruned by language inclusion
#: (11 -> 8, 11 -> 5 and 21 -> 7 states when this was written).
PRUNED_BY_INCLUSION = [
    "(FGa | GFb) & (FGc | GFa | (FGb & GFc))",
    "FG((a & Fb) | ((Fc) U (a & Fc)))",
    "(FGa | GF(b & XXc)) & (GFc | FG(a | X(b & Xa)))",
]


@pytest.mark.parametrize("text", PRUNED_BY_INCLUSION)
def test_inclusion_pruned_ldbas_are_good_for_mdps(text):
    """Every LDBA variant of a formula where inclusion prunes jumps gives Storm's Pmax."""
    _compare, random_mdp = _gfm_tools()
    from tests.test_gfm import _mismatches

    f = parse(text)
    # Seeds divisible by 3 give branchy MDPs, where a jump taken too early is punished.
    assert _mismatches(f, [random_mdp(3 * i, max_states=6) for i in range(2)]) == []


@pytest.mark.slow
@pytest.mark.parametrize("text", PRUNED_BY_INCLUSION)
def test_inclusion_pruned_ldbas_on_many_mdps(text):
    """The same on 20 random MDPs up to 8 states, a third of them branchy (slow)."""
    _compare, random_mdp = _gfm_tools()
    from tests.test_gfm import _mismatches

    mdps = [random_mdp(7000 + i, max_states=8) for i in range(20)]
    assert _mismatches(parse(text), mdps) == []
