"""Tests of the LTL → TGBA/NBA/LDBA translation: differential against the lasso semantics."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.language import accepts
from ltlsynth.automata.translate import is_cosafety, is_safety, normalise, translate
from ltlsynth.errors import FormulaError, ResourceLimitError
from ltlsynth.ltl.formula import And, Ap, F, G, Not, Or, U, X
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b", "c")
lassos = st.lists(lasso_words(APS, max_prefix=3, max_loop=3), min_size=6, max_size=6)

COMBOS = [
    (kind, acc, gen, mini)
    for kind, acc, gen, mini in itertools.product(
        ("ldba", "tgba", "nba"), ("transition", "state"), (True, False), (True, False)
    )
    if not (kind != "ldba" and not gen)
]


def _check_shape(a, kind, acc, gen):
    assert a.num_sets >= 1
    if kind == "ldba":
        assert a.is_product_ready(), "every LDBA must be product-ready"
        assert a.is_limit_deterministic()
        if not gen:
            assert a.num_sets == 1
    if kind == "nba":
        assert a.num_sets == 1
    if acc == "state":
        assert a.state_based
        for q in range(a.num_states):
            assert len({e.marks for e in a.out[q]}) <= 1


@settings(max_examples=60)
@given(formulas(APS, max_depth=3), lassos)
def test_every_kind_agrees_with_the_semantics(f, words):
    truth = [holds(f, u, v) for u, v in words]
    for kind, acc, gen, mini in COMBOS:
        a = translate(f, kind=kind, acceptance=acc, generalised=gen, minimise=mini)
        _check_shape(a, kind, acc, gen)
        for (u, v), t in zip(words, truth, strict=True):
            assert accepts(a, u, v) == t, (str(f), kind, acc, gen, mini, u, v)


@settings(max_examples=150)
@given(formulas(APS, max_depth=4), lassos)
def test_ldba_agrees_with_the_semantics_deeper(f, words):
    a = translate(f)
    assert a.is_product_ready()
    for u, v in words:
        assert accepts(a, u, v) == holds(f, u, v), (str(f), u, v)


@settings(max_examples=60)
@given(formulas(APS, max_depth=4), lassos)
def test_without_simplification(f, words):
    a = translate(f, simplify=False)
    assert a.is_product_ready()
    for u, v in words:
        assert accepts(a, u, v) == holds(f, u, v)


@settings(max_examples=100)
@given(formulas(APS, max_depth=4), lassos)
def test_normalise_preserves_truth(f, words):
    g = normalise(f)
    for u, v in words:
        assert holds(g, u, v) == holds(f, u, v)


FAMILIES = [
    "GFa & GFb & GFc",
    "GF(a & XXb) & GF(c & Xa)",
    "FGa | FGb | FG(c | Xa)",
    "Ga | FGb | GFc",
    "G((a & Fb) | (c & Fd))",
    "F((a | Gb) & (c | Gd))",
    "GF(a R Xb) & FG(c U b)",
    "(a U b) U c",
    "G(a -> X(b U c))",
    "FG(a -> XXb) & GF(c M b)",
    "(GFa -> GFb) & (GFc -> GFd)",
    "FG!a & (F(b & X!a) | F(!b & Xa))",
    "(a U b) & (GFa | FGb)",
    "GF(a & Xb) & GF(c | XXa) & GFd",
    "Ga | Gb | FGc | FGd | GF(a & Xc)",
]


@pytest.mark.parametrize("text", FAMILIES)
@settings(max_examples=40)
@given(words=st.lists(lasso_words(("a", "b", "c", "d"), 4, 4), min_size=8, max_size=8))
def test_families_agree_with_the_semantics(text, words):
    f = parse(text)
    for kind in ("ldba", "tgba"):
        a = translate(f, kind=kind)
        for u, v in words:
            assert accepts(a, u, v) == holds(f, u, v), (text, kind, u, v)


# ------------------------------------------------------------------ hand-checked sizes
SIZES = [
    ("true", 1),
    ("false", 1),
    ("a", 2),
    ("Fa", 2),
    ("Ga", 1),
    ("Xa", 3),
    ("a U b", 2),
    ("a R b", 2),
    ("GFa", 1),
    ("FGa", 2),
    ("G(a -> F b)", 2),
    ("GFa & GFb", 1),
    ("FGa | FGb", 3),
]


@pytest.mark.parametrize(("text", "states"), SIZES)
def test_ldba_sizes(text, states):
    a = translate(text)
    assert a.num_states == states, a
    assert a.is_product_ready()


def test_fragments_are_deterministic():
    for text in [
        "G(a -> X b)",
        "a U (b & X c)",
        "G(a | XXb)",
        "F(a & X(b U c))",
        "GF(a & Xb)",
        "GFa & GFb",
        "G(a -> F b)",
        "a W b",
        "a M b",
    ]:
        a = translate(text)
        assert a.is_deterministic(), text
        assert not a.jumps


def test_fg_has_jumps_and_is_product_ready():
    a = translate("FG(a | Xb)")
    assert a.jumps
    assert a.is_product_ready()


def test_tgba_of_gfa_gfb_is_one_state_two_sets():
    a = translate("GFa & GFb", kind="tgba")
    assert (a.num_states, a.num_sets) == (1, 2)
    n = translate("GFa & GFb", kind="nba")
    assert n.num_sets == 1


def test_syntactic_fragments():
    a, b = Ap("a"), Ap("b")
    assert is_safety(normalise(G(Or(a, X(b)))))
    assert not is_safety(normalise(F(a)))
    assert is_cosafety(normalise(U(a, And(b, X(Not(a))))))
    assert not is_cosafety(normalise(G(a)))


def test_resource_limit():
    f = parse("G(F a1 & F a2 & F a3) & F G(b1 | X X X X b2)")
    with pytest.raises(ResourceLimitError, match="max_states"):
        translate("(a1 U X X X X X b) | G(c | X X X X d)", max_states=5)
    big = parse(" & ".join(f"(p{i} U X X X q{i})" for i in range(5)))
    with pytest.raises(ResourceLimitError):
        translate(big, max_states=50)
    assert f  # the formula is well formed


def test_bad_arguments():
    with pytest.raises(FormulaError):
        translate("a", kind="dra")  # type: ignore[arg-type]
    with pytest.raises(FormulaError):
        translate("a", acceptance="co-buchi")  # type: ignore[arg-type]
    with pytest.raises(FormulaError):
        translate(42)  # type: ignore[arg-type]


def test_string_and_formula_agree():
    a = translate("G(a -> F b)")
    b = translate(parse("G(a -> F b)"))
    assert (a.num_states, a.edges) == (b.num_states, b.edges)


def test_deterministic_output():
    f = "GF(a & Xb) | FG(c U a) | (a U (b R c))"
    a, b = translate(f), translate(f)
    assert a.edges == b.edges and a.jumps == b.jumps
