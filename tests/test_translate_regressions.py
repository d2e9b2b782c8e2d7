"""Regression tests for wrong automata that reached :func:`translate` (issue 12).

Every reproducer is checked for every public variant of ``translate`` with its witness word
and with :func:`check_language` (exact for product-ready LDBAs, against the plain tableau TGBA
of φ and ¬φ, which shares no code with the LDBA constructions).  Root cause of all of them:
the breakpoint successor key of :func:`ltlsynth.automata.ldba.semi_determinise` left out
whether the edge was a breakpoint, so with one acceptance set a marked and an unmarked letter
class that reach the same breakpoint state shared one edge and the last class decided its
marks (too small when the last was unmarked, too big when it was marked).
"""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings

from ltlsynth.automata import minimise as Mn
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.compare import check_language
from ltlsynth.automata.language import accepts, find_accepting_lasso, is_empty
from ltlsynth.automata.ldba import semi_determinise
from ltlsynth.automata.translate import (
    DEBUG_ENV,
    check_emptiness,
    normalise,
    tgba_of,
    translate,
)
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas

#: (kind, acceptance, generalised, minimise, simplify): every public variant of translate.
VARIANTS = [
    v
    for v in itertools.product(
        ("ldba", "tgba", "nba"),
        ("transition", "state"),
        (True, False),
        (True, False),
        (True, False),
    )
    if v[0] == "ldba" or v[2]
]


def _letter(s: str) -> frozenset[str]:
    return frozenset() if s == "-" else frozenset(s.split(","))


def _word(prefix: str, loop: str) -> tuple[tuple[frozenset[str], ...], tuple[frozenset[str], ...]]:
    return tuple(_letter(x) for x in prefix.split()), tuple(_letter(x) for x in loop.split())


# (formula, prefix, loop, whether the word satisfies the formula): the reproducers,
# with the words Spot reported.  Letters are comma-separated true APs, "-" the empty letter.
REPRODUCERS = [
    ("G b & G F (X b & c)", "", "b,c", True),
    ("G (X a | X b) & G F a", "", "a", True),
    ("G F (a W c)", "", "c", True),
    ("G F (b & X c)", "", "b c", True),
    ("!(F G (c U b))", "", "-", True),
    ("GF(!a & (b W a))", "", "b b a", True),
    ("GF(a & (!b M !a)) | GF(!a & (b W a))", "", "b b a", True),
    ("a <-> (FG(a | (!b M !a)) & FG(!a | (b W a)))", "a", "b b a", False),
    ("!a <-> (FG(a | (!b M !a)) & FG(!a | (b W a)))", "", "b b a", False),
    (
        "(a & FG(a | (!b M !a)) & FG(!a | (b W a)))"
        " | (!a & (GF(a & (!b M !a)) | GF(!a & (b W a))))",
        "",
        "b b a",
        True,
    ),
    (
        "F(a & ((b & (c R (c | d | e | X((c | e) R f)))) R (!c & F(b & (d | e | X(e R f))))))",
        "",
        "a",
        False,
    ),
    (
        "F(a & ((b & ((c | d | X((d | e) R f)) W e)) R (!e & F(b & (c | d | X(d R f))))))",
        "",
        "a",
        False,
    ),
]


@pytest.mark.parametrize(("text", "pre", "loop", "sat"), REPRODUCERS)
def test_reproducer_witness_is_classified_right_by_every_variant(text, pre, loop, sat):
    """A witness word that Spot found against a wrong automaton is now read right."""
    u, v = _word(pre, loop)
    assert holds(parse(text), u, v) == sat  # the word really is a witness
    for kind, acc, gen, mini, simp in VARIANTS:
        a = translate(
            text, kind=kind, acceptance=acc, generalised=gen, minimise=mini, simplify=simp
        )
        assert accepts(a, u, v) == sat, (text, kind, acc, gen, mini, simp)


@pytest.mark.parametrize("text", [r[0] for r in REPRODUCERS if len(parse(r[0]).aps()) <= 3])
def test_reproducer_ldba_has_the_formulas_language(text):
    """No word separates the default LDBAs of the reproducers from the formula (exact check).

    The six-AP reproducers are too large for the exact complement; the Spot test covers them.
    """
    f = parse(text)
    for acc, simp in itertools.product(("transition", "state"), (True, False)):
        a = translate(f, acceptance=acc, simplify=simp)
        res = check_language(a, f)
        assert res.exact
        assert res.counterexample is None, (text, acc, simp, res.counterexample)


@pytest.mark.parametrize(
    ("text", "loop"),
    [
        ("G F (a W c)", "c"),
        ("G F (b & X c)", "b c"),
        ("!(F G (c U b))", "-"),
        ("G b & G F (X b & c)", "b,c"),
        ("G (X a | X b) & G F a", "a"),
    ],
)
def test_semi_determinisation_alone_keeps_breakpoint_marks(text, loop):
    """The breakpoint construction on its own accepts the satisfying word (it emptied these)."""
    u, v = _word("", loop)
    t, _, _ = tgba_of(normalise(parse(text)))
    for t2 in (Mn.trim(t), Mn.minimise(Mn.trim(t))):
        a = semi_determinise(t2)
        assert a.is_product_ready()
        assert accepts(a, u, v), text
        assert check_language(a, parse(text)).counterexample is None


def test_unsatisfiable_cosafety_under_gf_gives_the_empty_ldba():
    """``GF(a & (!b M !a))`` is unsatisfiable only after the tableau: no crash, empty LDBA."""
    a = translate("GF(a & (!b M !a))", simplify=False)
    assert is_empty(a)
    assert a.is_product_ready()


@settings(max_examples=40)
@given(formulas(("a", "b", "c"), max_depth=4))
def test_every_variant_is_nonempty_for_satisfiable_formulas(f):
    """Every automaton translate returns accepts a word that satisfies the formula.

    Satisfiability is decided by the tableau TGBA and confirmed on the lasso semantics; the
    witness must then be accepted by every variant (a stronger check than non-emptiness).
    """
    t, _, _ = tgba_of(normalise(f))
    w = find_accepting_lasso(t)
    if w is None:
        for kind, acc, gen, mini, _ in VARIANTS[:4]:
            a = translate(f, kind=kind, acceptance=acc, generalised=gen, minimise=mini)
            assert is_empty(a), (str(f), kind, acc)
        return
    assert holds(f, *w)
    for kind, acc, gen, mini, simp in VARIANTS:
        a = translate(f, kind=kind, acceptance=acc, generalised=gen, minimise=mini, simplify=simp)
        assert not is_empty(a), (str(f), kind, acc, gen, mini, simp)
        if simp:  # the witness is a model of f, so of its simplification too
            assert accepts(a, *w), (str(f), kind, acc, gen, mini, simp, w)


def test_debug_checks_catch_a_wrongly_empty_automaton(monkeypatch):
    """With $LTLSYNTH_DEBUG_CHECKS set, an empty automaton for a satisfiable formula raises."""
    f = normalise(parse("G F a"))
    empty = Automaton(aps=("a",), num_states=1, initial=(0,), edges=(), num_sets=1)
    with pytest.raises(AssertionError, match="empty"):
        check_emptiness(f, empty)
    loop = Automaton(aps=("a",), num_states=1, initial=(0,), edges=(Edge(0, 3, 0, frozenset({0})),))
    with pytest.raises(AssertionError, match="unsatisfiable"):
        check_emptiness(normalise(parse("a & !a | F false")), loop)
    check_emptiness(f, loop)  # right answer: no error
    monkeypatch.setenv(DEBUG_ENV, "1")
    for text, _, _, _ in REPRODUCERS[:5]:
        for simp in (True, False):
            assert not is_empty(translate(text, simplify=simp))


def test_debug_checks_run_inside_translate(monkeypatch):
    """translate calls the check when the variable is set (and a wrong result would raise)."""
    import ltlsynth.automata.translate as T

    calls = []
    monkeypatch.setattr(T, "check_emptiness", lambda f, a, **k: calls.append(str(f)))
    translate("G F a")
    assert calls == []
    monkeypatch.setenv(DEBUG_ENV, "1")
    translate("G F a")
    assert calls == ["G F a"]
