"""Tests of the LDBA constructions: product-readiness, fragments, unions and products."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.language import accepts
from ltlsynth.automata.ldba import ldba_of, product_ldba, semi_determinise, union_ldba
from ltlsynth.automata.minimise import trim
from ltlsynth.automata.translate import normalise, tgba_of, translate
from ltlsynth.ltl.formula import And, Or
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b", "c")
lassos = st.lists(lasso_words(APS, 3, 3), min_size=6, max_size=6)


@settings(max_examples=80)
@given(formulas(APS, max_depth=4), lassos)
def test_plain_semi_determinisation_is_exact(f, words):
    """The general construction alone (no portfolio), unminimised."""
    g = normalise(f)
    t, _, _ = tgba_of(g)
    a = semi_determinise(trim(t))
    assert a.is_product_ready()
    for u, v in words:
        assert accepts(a, u, v) == holds(f, u, v)


@settings(max_examples=60)
@given(formulas(APS, max_depth=3), formulas(APS, max_depth=3), lassos)
def test_union_and_product(f1, f2, words):
    g1, g2 = normalise(f1), normalise(f2)
    a1, a2 = ldba_of(g1), ldba_of(g2)
    from ltlsynth.automata.constructors import suspendable as _suspendable

    u = union_ldba([a1, a2], [_suspendable(g1), _suspendable(g2)])
    assert u.is_product_ready()
    p = product_ldba([a1, a2])
    if p is not None:
        assert p.is_product_ready()
    for w, v in words:
        assert accepts(u, w, v) == holds(Or(f1, f2), w, v)
        if p is not None:
            assert accepts(p, w, v) == holds(And(f1, f2), w, v)


def test_breakpoint_jumps_to_singletons():
    # A state with a never-accepting future in the same subset must not block acceptance.
    f = parse("F G a | G F (a & X a)")
    a = semi_determinise(trim(tgba_of(normalise(f))[0]))
    assert accepts(a, [], [{"a"}])
    assert accepts(a, [{"a"}, set()], [{"a"}, {"a"}, set()])
    assert not accepts(a, [], [{"a"}, set()])


def test_fragment_shapes():
    assert translate("GF(a & X b)").is_deterministic()  # GF(co-safety): DBA
    fg = translate("FG(a | X b)")  # FG(safety): one waiting state + jump
    assert fg.initial_part == frozenset({fg.initial[0]})
    assert len(fg.jumps) == 1
    rr = translate("GF(a & Xb) & GF(c & Xa)")
    assert rr.is_deterministic()
    assert translate("FGa | FGb | FGc").num_states == 4


def test_every_ldba_has_marks_only_in_accepting_part():
    for text in ["G(a -> F b) & FG c", "(a U b) | FG c", "F(a & G b) | G F c"]:
        a = translate(text)
        assert a.is_product_ready()
        for e in a.edges:
            if e.marks:
                assert e.src in a.accepting_part
