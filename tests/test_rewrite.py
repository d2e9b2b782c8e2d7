"""Tests of NNF, the simplifier and the fragment classification."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ltlsynth
from ltlsynth import parse
from ltlsynth.errors import FormulaError
from ltlsynth.ltl.formula import FALSE, TRUE, And, Ap, F, Formula, G, Not, Or, U, X
from ltlsynth.ltl.rewrite import (
    classify,
    is_eventual,
    is_nnf,
    is_universal,
    nnf,
    simplify,
    syntactic_implies,
)
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

LASSOS = st.lists(lasso_words(max_prefix=3, max_loop=3), min_size=6, max_size=6)


def _same_on(f: Formula, g: Formula, lassos) -> None:  # type: ignore[no-untyped-def]
    for prefix, loop in lassos:
        assert holds(f, prefix, loop) == holds(g, prefix, loop), (str(f), str(g), prefix, loop)


# ------------------------------------------------------------------------------------ NNF


@given(formulas(max_depth=4), LASSOS)
def test_nnf_preserves_truth(f: Formula, lassos) -> None:  # type: ignore[no-untyped-def]
    _same_on(f, nnf(f), lassos)


@given(formulas(max_depth=4))
def test_nnf_is_nnf_and_idempotent(f: Formula) -> None:
    g = nnf(f)
    assert is_nnf(g)
    assert nnf(g) == g
    # negating twice gives the same NNF
    assert nnf(Not(Not(f))) == g


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("!(a U b)", "!a R !b"),
        ("!(a R b)", "!a U !b"),
        ("!(a W b)", "!a M !b"),
        ("!(a M b)", "!a W !b"),
        ("!X a", "X !a"),
        ("!F a", "G !a"),
        ("!G a", "F !a"),
        ("!(a & b)", "!a | !b"),
        ("!(a | !b)", "!a & b"),
        ("a -> b", "!a | b"),
        ("!(a -> b)", "a & !b"),
        ("a <-> b", "(a & b) | (!a & !b)"),
        ("!(a <-> b)", "(a & !b) | (!a & b)"),
        ("a xor b", "(a & !b) | (!a & b)"),
        ("!true", "false"),
        ("!!a", "a"),
        ("!G F !a", "F G a"),
        ("G(a -> F b)", "G(!a | F b)"),
    ],
)
def test_nnf_table(text: str, expected: str) -> None:
    assert nnf(parse(text)) == parse(expected)


def test_is_nnf() -> None:
    assert is_nnf(parse("G(!a | F b)"))
    assert not is_nnf(parse("!G a"))
    assert not is_nnf(parse("a -> b"))
    assert not is_nnf(parse("a xor b"))


# ------------------------------------------------------------------------------ simplify


@given(formulas(max_depth=4), LASSOS)
def test_simplify_preserves_truth(f: Formula, lassos) -> None:  # type: ignore[no-untyped-def]
    _same_on(f, simplify(f), lassos)


@given(formulas(max_depth=4))
def test_simplify_idempotent_nnf_and_small(f: Formula) -> None:
    s = simplify(f)
    assert is_nnf(s)
    assert simplify(s) == s
    assert s.size() <= nnf(f).size() + 2


@given(formulas(max_depth=3, operators=["!", "&", "|", "X", "F", "G", "U", "R"]), LASSOS)
def test_simplify_on_temporal_heavy_formulas(f: Formula, lassos) -> None:  # type: ignore[no-untyped-def]
    s = simplify(f)
    _same_on(f, s, lassos)
    assert simplify(s) == s


@given(st.lists(formulas(max_depth=2), min_size=2, max_size=4), st.randoms())
def test_simplify_is_independent_of_operand_order(parts: list[Formula], rnd) -> None:  # type: ignore[no-untyped-def]
    shuffled = list(parts)
    rnd.shuffle(shuffled)
    assert simplify(And(*parts)) == simplify(And(*shuffled))
    assert simplify(Or(*parts)) == simplify(Or(*shuffled))


RULES = [
    # constants
    ("X true", "true"),
    ("X false", "false"),
    ("F true", "true"),
    ("F false", "false"),
    ("G true", "true"),
    ("G false", "false"),
    ("a & true", "a"),
    ("a & false", "false"),
    ("a | true", "true"),
    ("a | false", "a"),
    ("a & !a", "false"),
    ("a | !a", "true"),
    ("G a & F !a", "false"),
    ("a & a & b", "a & b"),
    ("a | (b | a)", "a | b"),
    # absorption
    ("a & (a | b)", "a"),
    ("a | (a & b)", "a"),
    ("F a | a", "F a"),
    ("G a & a", "G a"),
    ("G F a & F a", "G F a"),
    ("(a U b) | b", "a U b"),
    # idempotence of F, G, and eventual / universal formulas
    ("F F a", "F a"),
    ("G G a", "G a"),
    ("F G F a", "G F a"),
    ("G F G a", "F G a"),
    ("X G F a", "G F a"),
    ("X F G a", "F G a"),
    ("F (a U b)", "F b"),
    ("G (a R b)", "G b"),
    ("F (a M b)", "F (a & b)"),
    ("G (a W b)", "G (a | b)"),
    ("F (a | F b)", "F (a | b)"),
    ("G (a & G b)", "G (a & b)"),
    ("F (a & G F b)", "F a & G F b"),
    ("G (a | G F b)", "G a | G F b"),
    ("G F X a", "G F a"),
    ("F X a", "X F a"),
    ("G X a", "X G a"),
    # merges
    ("G F a | G F b", "G F (a | b)"),
    ("F G a & F G b", "F G (a & b)"),
    ("F a | F b", "F (a | b)"),
    ("G a & G b", "G (a & b)"),
    ("X a & X b", "X (a & b)"),
    ("X a | X b", "X (a | b)"),
    ("G F a & G F b", "G F a & G F b"),  # not merged: stays a conjunction of recurrences
    ("(a U c) & (b U c)", "(a & b) U c"),
    ("(a U b) | (a U c)", "a U (b | c)"),
    ("(a R b) & (a R c)", "a R (b & c)"),
    ("(a R c) | (b R c)", "(a | b) R c"),
    ("(a W c) & (b W c)", "(a & b) W c"),
    ("(a M b) & (a M c)", "a M (b & c)"),
    ("(a U b) | G a", "a W b"),
    ("(a R b) & F a", "a M b"),
    ("(a W b) & F b", "a U b"),
    ("(a M b) | G b", "a R b"),
    # until / release
    ("true U a", "F a"),
    ("false R a", "G a"),
    ("a U false", "false"),
    ("a R true", "true"),
    ("a U true", "true"),
    ("a R false", "false"),
    ("false U a", "a"),
    ("true R a", "a"),
    ("a U a", "a"),
    ("a R a", "a"),
    ("a U (a U b)", "a U b"),
    ("(a U b) U b", "a U b"),
    ("a R (a R b)", "a R b"),
    ("(a R b) R b", "a R b"),
    ("a W (a W b)", "a W b"),
    ("(a W b) W b", "a W b"),
    ("a M (a M b)", "a M b"),
    ("(a M b) M b", "a M b"),
    ("a U F b", "F b"),
    ("a U G F b", "G F b"),
    ("a R G b", "G b"),
    ("a R F G b", "F G b"),
    ("(a & b) U b", "b"),  # a -> b gives a U b = b
    ("(a & b) W b", "b"),
    ("b R (a & b)", "a & b"),  # b -> a gives a R b = b
    ("a M (a & b)", "a & b"),
    ("!a U a", "F a"),  # a | b valid gives a U b = F b
    ("!a W a", "true"),
    ("a R !a", "G !a"),  # a & b unsatisfiable gives a R b = G b
    ("a M !a", "false"),
    ("X a U X b", "X (a U b)"),
    ("X a R X b", "X (a R b)"),
    ("a W true", "true"),
    ("a W false", "G a"),
    ("false W a", "a"),
    ("a M true", "F a"),
    ("true M a", "a"),
    ("false M a", "false"),
    ("F a M F b", "F a & F b"),
    ("G a W G b", "G a | G b"),
    # non-NNF input
    ("!F !a", "G a"),
    ("G F a -> G F b", "F G !a | G F b"),
    ("!(a U b) & !(b R a)", "(!a R !b) & (!b U !a)"),
]


@pytest.mark.parametrize(("text", "expected"), RULES)
def test_simplify_rule(text: str, expected: str) -> None:
    f, want = parse(text), parse(expected)
    got = simplify(f)
    assert got == simplify(want), f"{text}: got {got}, want {want}"
    assert got.size() <= want.size(), f"{text}: got {got}, want {want}"
    # and every rule in the table is an equivalence, checked on all small lassos
    for prefix, loop in _small_lassos(sorted(f.aps() | want.aps())):
        assert holds(f, prefix, loop) == holds(want, prefix, loop), (text, prefix, loop)


def _small_lassos(aps: list[str]):  # type: ignore[no-untyped-def]
    letters = [
        frozenset(x for x, on in zip(aps, bits, strict=True) if on)
        for bits in itertools.product([False, True], repeat=len(aps))
    ]
    for plen in range(3):
        for llen in range(1, 3):
            for word in itertools.product(letters, repeat=plen + llen):
                yield list(word[:plen]), list(word[plen:])


def test_public_exports() -> None:
    assert ltlsynth.nnf is nnf
    assert ltlsynth.simplify is simplify
    assert ltlsynth.classify is classify


def test_bad_input_and_deep_formulas() -> None:
    with pytest.raises(FormulaError):
        simplify("a")  # type: ignore[arg-type]
    with pytest.raises(FormulaError):
        nnf(3)  # type: ignore[arg-type]
    deep: Formula = Ap("a")
    for i in range(3000):
        deep = Not(deep) if i % 2 else X(deep)
    try:
        s = simplify(deep)
    except FormulaError:
        return
    assert is_nnf(s)
    assert holds(s, [], [{"a"}]) == holds(deep, [], [{"a"}])


def test_simplify_is_deterministic_in_a_fresh_process() -> None:
    import subprocess
    import sys

    code = (
        "from ltlsynth import parse, simplify;"
        "print(simplify(parse('c & G b & F a & (b | a) & X c & G F b & GF a | d')))"
    )
    outs = {
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={"PYTHONHASHSEED": seed, "PATH": ""},
        ).stdout
        for seed in ("1", "2")
    }
    assert len(outs) == 1


# ---------------------------------------------------------- implication and event/univ facts


@settings(max_examples=200)
@given(formulas(max_depth=3), formulas(max_depth=2), LASSOS)
def test_syntactic_implication_is_sound(f: Formula, g: Formula, lassos) -> None:  # type: ignore[no-untyped-def]
    nf, ng = nnf(f), nnf(g)
    # pairs built to be related often: f vs f | g, f & g vs f, G f vs F f, f U g vs F g, ...
    pairs = [(nf, ng), (nf, Or(nf, ng)), (And(nf, ng), ng), (G(nf), F(nf)), (U(nf, ng), F(ng))]
    pairs += [(simplify(p), simplify(q)) for p, q in pairs]
    for p, q in pairs:
        if syntactic_implies(p, q):
            for prefix, loop in lassos:
                assert not holds(p, prefix, loop) or holds(q, prefix, loop), (str(p), str(q))


@given(formulas(max_depth=4), LASSOS)
def test_eventual_and_universal_are_sound(f: Formula, lassos) -> None:  # type: ignore[no-untyped-def]
    for g in (nnf(f), simplify(f)):
        if is_eventual(g):
            _same_on(g, F(g), lassos)
        if is_universal(g):
            _same_on(g, G(g), lassos)


def test_eventual_universal_examples() -> None:
    assert is_eventual(parse("F a")) and not is_universal(parse("F a"))
    assert is_universal(parse("G a")) and not is_eventual(parse("G a"))
    assert is_eventual(parse("G F a")) and is_universal(parse("G F a"))
    assert is_eventual(parse("b U F a")) and not is_eventual(parse("a U b"))
    assert is_universal(parse("b R G a")) and not is_universal(parse("a R b"))


# ------------------------------------------------------------------------------ classify

CLASSES = [
    # (formula, hierarchy, names)
    ("a & !b", "propositional", "propositional, safety, co-safety, obligation, stutter-invariant"),
    ("X a | X X b", "bounded", "safety, co-safety, obligation"),
    ("G (a -> X b)", "safety", "safety, obligation"),
    ("a W b", "safety", "safety, obligation, stutter-invariant"),
    ("G a & b R c", "safety", "safety, obligation, stutter-invariant"),
    ("F a", "guarantee", "co-safety, obligation, stutter-invariant"),
    ("a U (b M c)", "guarantee", "co-safety, obligation, stutter-invariant"),
    ("G a | F b", "obligation", "obligation, stutter-invariant"),
    ("G F a", "recurrence", "recurrence, GF(co-safety), stutter-invariant"),
    ("G F (a & F b) & G F c", "recurrence", "recurrence, GF(co-safety), stutter-invariant"),
    ("G (a -> F b)", "recurrence", "recurrence, stutter-invariant"),
    ("(G a) U b", "obligation", "obligation, stutter-invariant"),  # b | (G a & F b)
    ("(G F a) U b", "recurrence", "recurrence, stutter-invariant"),
    ("F G a", "persistence", "persistence, FG(safety), stutter-invariant"),
    ("F G (a & X b) | F G c", "persistence", "persistence, FG(safety)"),
    ("F (a & G b)", "persistence", "persistence, stutter-invariant"),
    ("G F a -> G F b", "reactivity", "stutter-invariant"),
    ("G F a & F G b", "reactivity", "stutter-invariant"),
    ("G F G a", "reactivity", "stutter-invariant"),
]


@pytest.mark.parametrize(("text", "hierarchy", "names"), CLASSES)
def test_classify_table(text: str, hierarchy: str, names: str) -> None:
    c = classify(parse(text))
    assert c.hierarchy == hierarchy
    assert str(c) == names
    assert c.names() == names.split(", ")


def test_classification_of_simplified_formula_is_finer() -> None:
    assert classify(parse("G F G a")).hierarchy == "reactivity"
    assert classify(simplify(parse("G F G a"))).hierarchy == "persistence"
    assert classify(parse("F G F a")).hierarchy == "reactivity"
    assert classify(simplify(parse("F G F a"))).hierarchy == "recurrence"


@given(formulas(max_depth=4))
def test_classification_duality(f: Formula) -> None:
    c, d = classify(f), classify(Not(f))
    assert c.safety == d.cosafety and c.cosafety == d.safety
    assert c.recurrence == d.persistence and c.persistence == d.recurrence
    assert c.obligation == d.obligation
    assert c.gf_cosafety == d.fg_safety and c.fg_safety == d.gf_cosafety
    assert c.stutter_invariant == d.stutter_invariant
    assert c.propositional == d.propositional
    # the class inclusions
    assert not (c.safety or c.cosafety) or c.obligation
    assert not c.obligation or (c.recurrence and c.persistence)
    assert not c.gf_cosafety or c.recurrence
    assert not c.fg_safety or c.persistence


def _unroll(prefix, loop, n):  # type: ignore[no-untyped-def]
    word = list(prefix)
    while len(word) < n:
        word += loop
    return word[:n]


@settings(max_examples=200)
@given(formulas(max_depth=3), lasso_words(max_prefix=3, max_loop=3), lasso_words(max_loop=2))
def test_safety_violations_have_bad_prefixes(f: Formula, lasso, other) -> None:  # type: ignore[no-untyped-def]
    # For syntactic safety f, a violating lasso w has a bad prefix of length at most
    # (depth + 1) * (|u| + |v|) (each temporal operator finds its witness within one round
    # of the lasso); every continuation of that prefix violates f.  Dually for co-safety.
    c = classify(f)
    prefix, loop = lasso
    n = (f.depth() + 1) * (len(prefix) + len(loop))
    head = _unroll(prefix, loop, n)
    tail_prefix, tail_loop = other
    value = holds(f, prefix, loop)
    if c.safety and not value:
        assert not holds(f, head + tail_prefix, tail_loop)
    if c.cosafety and value:
        assert holds(f, head + tail_prefix, tail_loop)


@given(formulas(max_depth=4), lasso_words(max_prefix=3, max_loop=3), lasso_words())
def test_gf_fg_shapes_ignore_the_prefix(f: Formula, lasso, other) -> None:  # type: ignore[no-untyped-def]
    for g in (f, simplify(f), G(F(f)), F(G(f))):
        c = classify(g)
        if c.gf_cosafety or c.fg_safety:
            prefix, loop = lasso
            assert holds(g, prefix, loop) == holds(g, other[0], loop)


@given(formulas(max_depth=4, operators=["!", "&", "|", "F", "G", "U", "R", "W", "M"]))
def test_x_free_is_stutter_invariant(f: Formula) -> None:
    assert classify(f).stutter_invariant


@given(
    formulas(max_depth=3, operators=["!", "&", "|", "F", "G", "U", "R", "W", "M", "->"]),
    lasso_words(max_prefix=3, max_loop=3),
    st.lists(st.integers(1, 3), min_size=6, max_size=6),
)
def test_stutter_invariance_semantically(f: Formula, lasso, reps: list[int]) -> None:  # type: ignore[no-untyped-def]
    prefix, loop = lasso

    def stutter(word, offset):  # type: ignore[no-untyped-def]
        return [x for i, x in enumerate(word) for _ in range(reps[(i + offset) % len(reps)])]

    assert classify(f).stutter_invariant
    assert holds(f, prefix, loop) == holds(f, stutter(prefix, 0), stutter(loop, 3))


def test_classify_bad_input() -> None:
    with pytest.raises(FormulaError):
        classify(None)  # type: ignore[arg-type]


def test_constants_classify() -> None:
    for f in (TRUE, FALSE):
        c = classify(f)
        assert c.hierarchy == "propositional" and c.safety and c.cosafety
