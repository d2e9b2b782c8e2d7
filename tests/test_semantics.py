"""Tests of the lasso and finite-trace semantics against hand-computed tables and a reference."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ltlsynth import holds as public_holds
from ltlsynth.errors import FormulaError, LtlsynthError
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Equiv,
    F,
    Formula,
    G,
    Implies,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
    Xor,
)
from ltlsynth.ltl.semantics import (
    holds,
    holds_at,
    holds_finite,
    truth_vector,
    truth_vector_finite,
)
from ltlsynth.testing.strategies import formulas, lasso_words, words

a, b, c = Ap("a"), Ap("b"), Ap("c")
E: frozenset[str] = frozenset()
A = frozenset({"a"})
B = frozenset({"b"})
AB = frozenset({"a", "b"})


# A deliberately naive reference: per-position fixpoint iteration straight from the expansion
# laws (least fixpoint from all-false, greatest from all-true), sharing no code with semantics.py.
def _ref_vector(f: Formula, word: list[frozenset[str]], start: int) -> list[bool]:
    n = len(word)
    succ = [i + 1 for i in range(n - 1)] + [start]

    def fix(step, init: bool) -> list[bool]:  # type: ignore[no-untyped-def]
        z = [init] * n
        while True:
            nz = [step(i, z) for i in range(n)]
            if nz == z:
                return z
            z = nz

    if isinstance(f, Ap):
        return [f.name in w for w in word]
    if f == TRUE:
        return [True] * n
    if f == FALSE:
        return [False] * n
    kids = [_ref_vector(k, word, start) for k in f.children]
    if isinstance(f, Not):
        return [not x for x in kids[0]]
    if isinstance(f, And):
        return [all(k[i] for k in kids) for i in range(n)]
    if isinstance(f, Or):
        return [any(k[i] for k in kids) for i in range(n)]
    if isinstance(f, X):
        return [kids[0][succ[i]] for i in range(n)]
    if isinstance(f, F):
        x = kids[0]
        return fix(lambda i, z: x[i] or z[succ[i]], False)
    if isinstance(f, G):
        x = kids[0]
        return fix(lambda i, z: x[i] and z[succ[i]], True)
    p, q = kids
    if isinstance(f, U):
        return fix(lambda i, z: q[i] or (p[i] and z[succ[i]]), False)
    if isinstance(f, W):
        return fix(lambda i, z: q[i] or (p[i] and z[succ[i]]), True)
    if isinstance(f, R):
        return fix(lambda i, z: q[i] and (p[i] or z[succ[i]]), True)
    if isinstance(f, M):
        return fix(lambda i, z: q[i] and (p[i] or z[succ[i]]), False)
    if isinstance(f, Implies):
        return [(not p[i]) or q[i] for i in range(n)]
    if isinstance(f, Equiv):
        return [p[i] == q[i] for i in range(n)]
    if isinstance(f, Xor):
        return [p[i] != q[i] for i in range(n)]
    raise AssertionError(type(f))


def _ref_finite(f: Formula, word: list[frozenset[str]], i: int) -> bool:
    """Finite-trace truth by the textbook quantifier definitions."""
    n = len(word)
    if isinstance(f, Ap):
        return f.name in word[i]
    if f == TRUE:
        return True
    if f == FALSE:
        return False
    ch = f.children
    if isinstance(f, Not):
        return not _ref_finite(ch[0], word, i)
    if isinstance(f, And):
        return all(_ref_finite(k, word, i) for k in ch)
    if isinstance(f, Or):
        return any(_ref_finite(k, word, i) for k in ch)
    if isinstance(f, X):
        return i + 1 < n and _ref_finite(ch[0], word, i + 1)
    if isinstance(f, F):
        return any(_ref_finite(ch[0], word, j) for j in range(i, n))
    if isinstance(f, G):
        return all(_ref_finite(ch[0], word, j) for j in range(i, n))

    def until(p: Formula, q: Formula) -> bool:
        return any(
            _ref_finite(q, word, j) and all(_ref_finite(p, word, k) for k in range(i, j))
            for j in range(i, n)
        )

    p, q = ch
    if isinstance(f, U):
        return until(p, q)
    if isinstance(f, W):
        return until(p, q) or all(_ref_finite(p, word, j) for j in range(i, n))
    if isinstance(f, R):
        return not until(Not(p), Not(q))
    if isinstance(f, M):
        return until(q, And(p, q))
    if isinstance(f, Implies):
        return (not _ref_finite(p, word, i)) or _ref_finite(q, word, i)
    if isinstance(f, Equiv):
        return _ref_finite(p, word, i) == _ref_finite(q, word, i)
    if isinstance(f, Xor):
        return _ref_finite(p, word, i) != _ref_finite(q, word, i)
    raise AssertionError(type(f))


# ---------------------------------------------------------------- hand-computed lasso tables

TABLE = [
    # (formula, prefix, loop, expected)
    (a, [A], [E], True),
    (a, [], [E], False),
    (Not(a), [], [E], True),
    (X(a), [E], [A], True),
    (X(a), [], [E, A], True),
    (X(X(a)), [], [A, E], True),  # X X on a loop of length 2 returns to position 0
    (X(X(X(a))), [], [A, E], False),
    (F(a), [E, E, E], [E, A], True),
    (F(a), [A], [E], True),
    (F(a), [], [E], False),
    (G(a), [A, A], [A], True),
    (G(a), [A, A], [A, E], False),
    (G(a), [E], [A], False),
    (G(F(a)), [], [A, E], True),
    (G(F(a)), [A, A, A], [E], False),  # a only in the prefix
    (G(F(a)), [E, E], [E, E, A], True),
    (F(G(a)), [E, E], [A], True),
    (F(G(a)), [A], [A, E], False),  # a fails once per loop, forever
    (G(F(And(a, b))), [], [A, B], False),  # a and b alternate, never together
    (And(G(F(a)), G(F(b))), [], [A, B], True),
    (U(a, b), [A, A], [B], True),
    (U(a, b), [A, A], [A], False),  # b never occurs in the loop: a U b false despite G a
    (W(a, b), [A, A], [A], True),  # ... but a W b holds
    (U(a, b), [A, E], [B], False),  # a breaks before b
    (U(a, b), [B], [E], True),  # b at once
    (U(a, b), [], [A, A, B], True),
    (R(a, b), [], [B], True),  # G b
    (R(a, b), [B, AB], [E], True),  # released at position 1
    (R(a, b), [B, B], [E], False),  # b fails before a occurs
    (R(a, b), [A], [E], False),  # release needs b at the releasing position too
    (M(a, b), [], [B], False),  # M needs a eventually
    (M(a, b), [B, AB], [E], True),
    (W(a, b), [A, E], [B], False),
    (W(a, b), [A, A], [B], True),
    (F(And(a, X(b))), [], [A, B], True),
    (F(And(a, X(a))), [], [A, B], False),
    (G(Implies(a, F(b))), [A], [E, A, E, B], True),
    (G(Implies(a, F(b))), [B], [A, E], False),
    (G(Implies(a, X(b))), [], [A, B], True),
    (U(a, G(b)), [A, A], [B], True),
    (U(a, G(b)), [A, A], [B, AB, E], False),
    (Equiv(a, X(a)), [], [A], True),
    (Xor(a, X(a)), [], [A, E], True),
    (F(G(F(a))), [E], [E, A], True),
    (G(F(G(a))), [E], [A], True),
    (G(U(a, b)), [], [A, B], True),
    (G(U(a, b)), [], [A, E, B], False),
    (U(TRUE, a), [E, E], [A], True),
    (R(FALSE, a), [A], [A], True),
    (TRUE, [], [E], True),
    (FALSE, [], [E], False),
]


@pytest.mark.parametrize(("formula", "prefix", "loop", "expected"), TABLE)
def test_holds_table(formula: Formula, prefix, loop, expected: bool) -> None:  # type: ignore[no-untyped-def]
    assert holds(formula, prefix, loop) is expected
    assert _ref_vector(formula, prefix + loop, len(prefix))[0] is expected


def test_truth_vector_positions() -> None:
    # u = {}, v = {a} {} {b}: positions 0..3
    prefix, loop = [E], [A, E, B]
    assert truth_vector(a, prefix, loop) == [False, True, False, False]
    assert truth_vector(X(a), prefix, loop) == [True, False, False, True]
    assert truth_vector(U(Not(b), a), prefix, loop) == [True, True, False, False]
    assert truth_vector(F(b), prefix, loop) == [True] * 4
    assert holds_at(X(a), prefix, loop, 3)
    # position 4 is position 1 again (the loop repeats)
    assert holds_at(a, prefix, loop, 4) and not holds_at(a, prefix, loop, 5)
    assert holds_at(a, prefix, loop, 1 + 3 * 100)


def test_public_export_is_the_same_function() -> None:
    assert public_holds is holds


def test_letters_in_other_forms() -> None:
    assert holds(a, [], [["a"]])
    assert holds(a, [], [("a", "b")])
    assert holds(And(a, Not(b)), [], [{"a": True, "b": False}])
    assert holds(Not(c), [], [{"a"}])  # APs missing from a letter are false
    assert holds(F(a), iter([set()]), iter([{"a"}]))  # any iterables


@pytest.mark.parametrize(
    ("prefix", "loop", "fragment"),
    [
        ([], [], "non-empty"),
        ([{"a"}], [], "non-empty"),
        ([], ["a"], "not the string"),
        (["ab"], [{"a"}], "not the string"),
        ([], [3], "not int"),
        ([], [{1}], "strings"),
        ("abc", [{"a"}], "sequence of letters"),
        (None, [{"a"}], "sequence of letters"),
    ],
)
def test_bad_lassos_raise_formula_error(prefix, loop, fragment: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(FormulaError, match=fragment) as info:
        holds(a, prefix, loop)
    assert isinstance(info.value, LtlsynthError)


def test_bad_formula_and_position() -> None:
    with pytest.raises(FormulaError):
        holds("a", [], [{"a"}])  # type: ignore[arg-type]
    with pytest.raises(FormulaError):
        holds_at(a, [], [{"a"}], -1)
    with pytest.raises(FormulaError, match="non-empty"):
        holds_finite(a, [])


@given(formulas(max_depth=4), lasso_words(max_prefix=4, max_loop=4))
def test_matches_reference_fixpoints(f: Formula, lasso) -> None:  # type: ignore[no-untyped-def]
    prefix, loop = lasso
    assert truth_vector(f, prefix, loop) == _ref_vector(f, prefix + loop, len(prefix))


@given(formulas(max_depth=3), lasso_words(max_prefix=3, max_loop=3), st.integers(1, 3))
def test_unrolling_the_loop_changes_nothing(f: Formula, lasso, k: int) -> None:  # type: ignore[no-untyped-def]
    prefix, loop = lasso
    # u·v^ω = (u·v)·v^ω = u·(v^k)^ω
    assert holds(f, prefix, loop) == holds(f, prefix + loop, loop)
    assert holds(f, prefix, loop) == holds(f, prefix, loop * k)


@given(formulas(max_depth=3), lasso_words(max_prefix=3, max_loop=3))
def test_truth_vector_is_holds_on_suffixes(f: Formula, lasso) -> None:  # type: ignore[no-untyped-def]
    prefix, loop = lasso
    word = prefix + loop
    vec = truth_vector(f, prefix, loop)
    for i in range(len(word)):
        if i < len(prefix):
            expected = holds(f, word[i : len(prefix)], loop)
        else:
            j = i - len(prefix)
            expected = holds(f, [], loop[j:] + loop[:j])
        assert vec[i] == expected


# ---------------------------------------------------------------- finite-trace semantics

FINITE_TABLE = [
    (X(TRUE), [E], False),  # strong next
    (X(TRUE), [E, E], True),
    (G(X(TRUE)), [E, E, E], False),
    (F(a), [E, E, A], True),
    (F(a), [E, E], False),
    (G(a), [A, A], True),
    (G(a), [A, E], False),
    (U(a, b), [A, A], False),  # b must occur within the word
    (W(a, b), [A, A], True),
    (R(a, b), [B, B], True),  # G b up to the end
    (M(a, b), [B, B], False),
    (M(a, b), [B, AB], True),
    (Not(X(a)), [A], True),  # !X a at the last position: X a is false
    (G(Implies(a, X(b))), [A, B, A], False),  # the last a has no successor
    (G(Implies(a, X(b))), [A, B], True),
]


@pytest.mark.parametrize(("formula", "word", "expected"), FINITE_TABLE)
def test_holds_finite_table(formula: Formula, word, expected: bool) -> None:  # type: ignore[no-untyped-def]
    assert holds_finite(formula, word) is expected
    assert _ref_finite(formula, word, 0) is expected


@given(formulas(max_depth=4), words(min_size=1, max_size=6))
def test_finite_matches_reference(f: Formula, word) -> None:  # type: ignore[no-untyped-def]
    assert truth_vector_finite(f, word) == [_ref_finite(f, word, i) for i in range(len(word))]


def test_large_formula_is_fast_enough() -> None:
    # A size-~60 formula on a lasso of length 20 (not a timing test: it must just finish).
    f: Formula = a
    for i in range(12):
        f = U(f, X(Or(b, G(F(And(c, f)))))) if i % 2 else R(F(f), Not(b))
    prefix = [A, B, E, AB, E] * 2
    loop = [frozenset({"c"}), AB, E, A, B] * 2
    assert holds(f, prefix, loop) == _ref_vector(f, prefix + loop, len(prefix))[0]
