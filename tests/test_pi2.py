"""The deterministic Büchi automata of the Π2 fragment (:mod:`ltlsynth.automata.pi2`).

Language: against the reference semantics on lasso words (hypothesis) and, when Spot is
installed, exactly against Spot on random Π2 formulas, both with and without the transient
``X`` optimisation, raw and minimised.  Good for MDPs: a deterministic automaton is, and the
portfolio's results for the Π2 formulas below are checked against Storm in the last test.
"""

from __future__ import annotations

import time

import pytest
from hypothesis import HealthCheck, assume, given, settings

from ltlsynth.automata import minimise as Mn
from ltlsynth.automata.constructors import normalise
from ltlsynth.automata.language import accepts
from ltlsynth.automata.pi2 import is_pi2, pi2_candidate, pi2_dba
from ltlsynth.automata.translate import translate
from ltlsynth.errors import ResourceLimitError
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b", "c")
#: No negation: with literals only at the leaves, most of these formulas are Π2.
PI2_OPS = ("&", "|", "X", "F", "G", "U", "R", "W", "M")

#: Formulas of Owl's table where Owl's LDBA portfolio (Křetínský, Meggendorfer, Sickert,
#: ATVA'18; Owl 21's published ``ldba.asymmetric.portfolio`` sizes) was smaller than our
#: portfolio before the Π2 construction, with Owl's size: ours must not be larger.
OWL_PORTFOLIO = [
    ("G((Fa & Gb) | ((a W c) & (c W d)))", 6),
    ("G(a | G(b | XG!c | XF(c & Fd)))", 5),
    ("G(a | XG!b | XF(b & Fc))", 4),
    ("G((a R b) | (Fa & Gc))", 4),
    ("G(a | (b W (c | (b & d & X(b U e)))))", 3),
    ("G(Ga | (Fb & G(b | c)))", 4),
    ("XG(a | Gb | ((Xb) U c))", 4),
    ("G(a | b | G!b | (c U (b | d)))", 3),
    ("((F!a & X!b) | (Ga & Xb)) R (Fc & Xa)", 17),
    ("(Ga) R (Fb)", 2),
    ("G(Fa | (b R c))", 2),
    ("G(a | G!b | (c U b))", 3),
    ("!a W (a & ((b U c) | G(b | XGd)))", 4),
    ("G(Fa | (b M c))", 2),
    ("G(Fa | (b U c))", 2),
    ("G(a | (!a U Xa))", 1),
    ("a W (a & b & X(a U c))", 3),
    ("a W (a | (b W (b & c & X(b U d))))", 4),
]


def _pi2(f: Formula) -> Formula:
    g = normalise(f)
    assume(is_pi2(g))
    return g


def test_fragment_membership():
    """Π2 means: every F, U, M has a co-safe operand; G R W may hold anything co-safe."""
    inside = ["G (a | F b)", "(F a) W b", "G F a", "a U b", "G a", "(a U b) R (X F c)"]
    outside = ["F G a", "F (a & G b)", "(G a) U b", "a M (b W c)", "G F G a"]
    assert all(is_pi2(normalise(parse(t))) for t in inside)
    assert not any(is_pi2(normalise(parse(t))) for t in outside)
    with pytest.raises(ValueError, match="Π2"):
        pi2_dba(parse("F G a"))
    assert not is_pi2(parse("!(a U b)"))  # not in negation normal form
    assert not is_pi2(parse("a -> F b"))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(formulas(APS, max_depth=3, operators=PI2_OPS), lasso_words(APS, 3, 3))
def test_language_matches_the_semantics_on_lassos(f, word):
    """Both variants accept a lasso iff it satisfies the formula (catches a wrong breakpoint)."""
    g = _pi2(f)
    expected = holds(g, *word)
    for transient in (True, False):
        a = pi2_dba(g, aps=APS, transient=transient, max_states=2000)
        assert a.is_deterministic()
        assert accepts(a, *word) == expected, (str(g), transient, word)


def test_obligations_nested_in_a_release_are_watched():
    """``G a R F b`` hides ``F b`` inside the ``R`` atom: a watch that ignored it would mark
    every edge and accept ``a^ω``, where ``F b`` fails (the first draft did)."""
    f = normalise(parse("(G a) R (F b)"))
    for transient in (True, False):
        a = pi2_dba(f, transient=transient)
        assert not accepts(a, [], [frozenset({"a"})])
        assert accepts(a, [], [frozenset({"a"}), frozenset({"b"})])
        assert accepts(a, [frozenset({"a", "b"})], [frozenset({"a"})])


def test_transient_x_atoms_are_not_waited_for_when_they_fail_to_matter():
    """``(F !a | X b) R (F c & X a)`` on ``{a}{a,c}{a}^ω``: ``F c`` fails at position 2, so
    the word is rejected; an automaton that stopped watching obligations accepted it."""
    f = normalise(parse("(F !a | X b) R (F c & X a)"))
    word = ([frozenset({"a"}), frozenset({"a", "c"})], [frozenset({"a"})])
    assert not holds(f, *word)
    for transient in (True, False):
        assert not accepts(pi2_dba(f, transient=transient), *word)


def test_obligations_implied_by_a_globally_are_still_watched():
    """``G((a & b) | (F a & F !b & F c))`` on ``{a} ({} {b,c})^ω`` (``F a`` fails at 1).

    ``G ψ`` implies ``F a``, so a syntactic simplification of the af-state drops ``F a``
    next to it; the watch, which does not look inside ``G`` atoms, then never waited for
    ``a`` and accepted the word (the second draft did)."""
    f = normalise(parse("G((a & b) | (F a & F !b & F c))"))
    word = ([frozenset({"a"})], [frozenset(), frozenset({"b", "c"})])
    assert not holds(f, *word)
    for transient in (True, False):
        assert not accepts(pi2_dba(f, transient=transient), *word)


def test_attempts_of_an_eventually_are_watched_to_the_end():
    """``G F (a & X b & X X c)`` on ``{a}{a,b}{a,b,c} ({a,b})^ω`` (no ``c`` in the loop).

    After ``a``, the attempt at ``F (a & X b & X X c)`` is ``b & X c``; a watch that dropped
    the transient ``X c`` took every ``b`` as success and accepted (the third draft did)."""
    f = normalise(parse("G F (a & X b & X X c)"))
    ab = frozenset({"a", "b"})
    word = ([frozenset({"a"}), ab, frozenset({"a", "b", "c"})], [ab])
    assert not holds(f, *word)
    for transient in (True, False):
        assert not accepts(pi2_dba(f, transient=transient), *word)


def test_budget_gives_up_quickly():
    """Past its budgets the candidate is ``None`` (and fast), not an error or a long wait."""
    f = normalise(parse("G(a | F b) & G(c | F d) & G(e | F f) & G(g | F h)"))
    t0 = time.perf_counter()
    assert pi2_candidate(f, 1, 10_000) is None  # a 1-state rival: 2048 steps are not enough
    assert time.perf_counter() - t0 < 5
    assert pi2_candidate(normalise(parse("G F a & G F b")), None, 100) is None  # round robin
    assert pi2_candidate(normalise(parse("F G a")), None, 100) is None
    with pytest.raises(ResourceLimitError):
        pi2_dba(normalise(parse("G((a & X X b) | (b & X X c) | (c & X F d))")), max_states=5)


@pytest.mark.parametrize(("text", "owl"), OWL_PORTFOLIO)
def test_portfolio_is_no_larger_than_owls(text, owl):
    """The formulas Owl's portfolio won; the LDBA stays deterministic-or-product-ready."""
    a = translate(text)
    assert a.is_product_ready()
    assert a.num_states <= owl, (text, a.num_states, owl)


def test_minimised_dba_keeps_the_language_on_lassos():
    """Minimisation (bisimulation with marks) keeps the DBA's language on small lassos."""
    from itertools import product

    f = normalise(parse("G((a & X X b) | (b & X F c))"))
    a = pi2_dba(f)
    m = Mn.minimise(a)
    letters = [frozenset(s) for s in ([], ["a"], ["b"], ["c"], ["a", "b"])]
    for u, v in product(product(letters, repeat=2), product(letters, repeat=2)):
        assert accepts(a, list(u), list(v)) == accepts(m, list(u), list(v)) == holds(f, u, v)


# ------------------------------------------------------------------------------ Spot, exactly
def _random_pi2(n: int, seed: int) -> list[Formula]:
    spot = pytest.importorskip("spot")
    out: list[Formula] = []
    for sf in spot.randltl(list(APS), seed=seed, tree_size=14):
        g = normalise(parse(str(sf)))
        if is_pi2(g) and g not in out:
            out.append(g)
        if len(out) == n:
            break
    return out


def _spot_mismatches(fs: list[Formula]) -> list[str]:
    from ltlsynth.crosscheck import compare_with_spot

    bad = []
    for g in fs:
        for transient in (True, False):
            try:
                a = pi2_dba(g, transient=transient, max_states=500)
            except ResourceLimitError:
                continue
            for b in (a, Mn.minimise(a)):
                r = compare_with_spot(b, g)
                if r.too_big or r.too_small:
                    bad.append(f"{g} transient={transient}: {r}")
    return bad


def test_random_pi2_formulas_equal_spot():
    """Exact language equality with Spot on random Π2 formulas (default run: a few)."""
    assert _spot_mismatches(_random_pi2(25, seed=7)) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_many_random_pi2_formulas_equal_spot(seed):
    """The same on many more random Π2 formulas (slow)."""
    assert _spot_mismatches(_random_pi2(150, seed=1000 + seed)) == []


# ------------------------------------------------------------------------------ Storm (GFM)
def test_portfolio_results_are_good_for_mdps():
    """Pmax of MDP × LDBA equals Storm's Pmax for the Π2 formulas Owl's portfolio won."""
    pytest.importorskip("stormpy")
    from tests.test_gfm import _compare, random_mdp

    mdps = [random_mdp(500 + i) for i in range(3)]
    bad = []
    for text, _ in OWL_PORTFOLIO:
        f = parse(text)
        if f.aps() <= set(APS):
            bad += _compare(f, {"default": translate(f)}, mdps)
    assert bad == []
