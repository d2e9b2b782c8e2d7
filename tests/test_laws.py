"""The laws of LTL hold under the lasso semantics, with random subformulas for the variables."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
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
from ltlsynth.ltl.semantics import holds, truth_vector
from ltlsynth.testing.strategies import formulas, lasso_words

Law = Callable[[Formula, Formula, Formula], tuple[Formula, Formula]]

# Each law maps subformulas (a, b, c) to two formulas that must agree at every position.
LAWS: dict[str, Law] = {
    "F a = true U a": lambda a, b, c: (F(a), U(TRUE, a)),
    "G a = false R a": lambda a, b, c: (G(a), R(FALSE, a)),
    "G a = !F !a": lambda a, b, c: (G(a), Not(F(Not(a)))),
    "F a = !G !a": lambda a, b, c: (F(a), Not(G(Not(a)))),
    "a W b = (a U b) | G a": lambda a, b, c: (W(a, b), Or(U(a, b), G(a))),
    "a M b = b U (a & b)": lambda a, b, c: (M(a, b), U(b, And(a, b))),
    "a R b = !(!a U !b)": lambda a, b, c: (R(a, b), Not(U(Not(a), Not(b)))),
    "a U b = !(!a R !b)": lambda a, b, c: (U(a, b), Not(R(Not(a), Not(b)))),
    "a W b = !(!a M !b)": lambda a, b, c: (W(a, b), Not(M(Not(a), Not(b)))),
    "a M b = !(!a W !b)": lambda a, b, c: (M(a, b), Not(W(Not(a), Not(b)))),
    "a W b = b R (a | b)": lambda a, b, c: (W(a, b), R(b, Or(a, b))),
    "a R b = b W (a & b)": lambda a, b, c: (R(a, b), W(b, And(a, b))),
    "a U b = (a W b) & F b": lambda a, b, c: (U(a, b), And(W(a, b), F(b))),
    "a M b = (a R b) & F a": lambda a, b, c: (M(a, b), And(R(a, b), F(a))),
    "a R b = (a M b) | G b": lambda a, b, c: (R(a, b), Or(M(a, b), G(b))),
    # expansion laws (fixpoint characterisations)
    "a U b = b | (a & X(a U b))": lambda a, b, c: (U(a, b), Or(b, And(a, X(U(a, b))))),
    "a R b = b & (a | X(a R b))": lambda a, b, c: (R(a, b), And(b, Or(a, X(R(a, b))))),
    "a W b = b | (a & X(a W b))": lambda a, b, c: (W(a, b), Or(b, And(a, X(W(a, b))))),
    "a M b = b & (a | X(a M b))": lambda a, b, c: (M(a, b), And(b, Or(a, X(M(a, b))))),
    "G a = a & X G a": lambda a, b, c: (G(a), And(a, X(G(a)))),
    "F a = a | X F a": lambda a, b, c: (F(a), Or(a, X(F(a)))),
    # X is self-dual and distributes over everything
    "!X a = X !a": lambda a, b, c: (Not(X(a)), X(Not(a))),
    "X(a & b) = X a & X b": lambda a, b, c: (X(And(a, b)), And(X(a), X(b))),
    "X(a | b) = X a | X b": lambda a, b, c: (X(Or(a, b)), Or(X(a), X(b))),
    "X(a U b) = X a U X b": lambda a, b, c: (X(U(a, b)), U(X(a), X(b))),
    "X(a R b) = X a R X b": lambda a, b, c: (X(R(a, b)), R(X(a), X(b))),
    "X F a = F X a": lambda a, b, c: (X(F(a)), F(X(a))),
    "X G a = G X a": lambda a, b, c: (X(G(a)), G(X(a))),
    # distributivity
    "F(a | b) = F a | F b": lambda a, b, c: (F(Or(a, b)), Or(F(a), F(b))),
    "G(a & b) = G a & G b": lambda a, b, c: (G(And(a, b)), And(G(a), G(b))),
    "GF(a | b) = GF a | GF b": lambda a, b, c: (G(F(Or(a, b))), Or(G(F(a)), G(F(b)))),
    "FG(a & b) = FG a & FG b": lambda a, b, c: (F(G(And(a, b))), And(F(G(a)), F(G(b)))),
    "a U (b | c) = (a U b) | (a U c)": lambda a, b, c: (U(a, Or(b, c)), Or(U(a, b), U(a, c))),
    "(a & b) U c = (a U c) & (b U c)": lambda a, b, c: (U(And(a, b), c), And(U(a, c), U(b, c))),
    "a R (b & c) = (a R b) & (a R c)": lambda a, b, c: (R(a, And(b, c)), And(R(a, b), R(a, c))),
    "(a | b) R c = (a R c) | (b R c)": lambda a, b, c: (R(Or(a, b), c), Or(R(a, c), R(b, c))),
    "(a & b) W c = (a W c) & (b W c)": lambda a, b, c: (W(And(a, b), c), And(W(a, c), W(b, c))),
    "a M (b & c) = (a M b) & (a M c)": lambda a, b, c: (M(a, And(b, c)), And(M(a, b), M(a, c))),
    # idempotence and absorption of the hierarchy
    "F F a = F a": lambda a, b, c: (F(F(a)), F(a)),
    "G G a = G a": lambda a, b, c: (G(G(a)), G(a)),
    "F G F a = G F a": lambda a, b, c: (F(G(F(a))), G(F(a))),
    "G F G a = F G a": lambda a, b, c: (G(F(G(a))), F(G(a))),
    "a U (a U b) = a U b": lambda a, b, c: (U(a, U(a, b)), U(a, b)),
    "(a U b) U b = a U b": lambda a, b, c: (U(U(a, b), b), U(a, b)),
    "a R (a R b) = a R b": lambda a, b, c: (R(a, b), R(a, R(a, b))),
    "a M (a M b) = a M b": lambda a, b, c: (M(a, M(a, b)), M(a, b)),
    "(a W b) W b = a W b": lambda a, b, c: (W(W(a, b), b), W(a, b)),
    # boolean connectives
    "a -> b = !a | b": lambda a, b, c: (Implies(a, b), Or(Not(a), b)),
    "a <-> b = (a -> b) & (b -> a)": lambda a, b, c: (
        Equiv(a, b),
        And(Implies(a, b), Implies(b, a)),
    ),
    "a xor b = !(a <-> b)": lambda a, b, c: (Xor(a, b), Not(Equiv(a, b))),
}


SUB = formulas(max_depth=2)


@pytest.mark.parametrize("name", list(LAWS))
@settings(max_examples=60)  # x 50 laws
@given(a=SUB, b=SUB, c=SUB, lasso=lasso_words(max_prefix=3, max_loop=3))
def test_law(name: str, a: Formula, b: Formula, c: Formula, lasso) -> None:  # type: ignore[no-untyped-def]
    lhs, rhs = LAWS[name](a, b, c)
    prefix, loop = lasso
    # compare at every position of the lasso, not only at 0
    assert truth_vector(lhs, prefix, loop) == truth_vector(rhs, prefix, loop), (str(a), str(b))


@given(formulas(max_depth=3), lasso_words(max_prefix=3, max_loop=3))
def test_excluded_middle_and_double_negation(f: Formula, lasso) -> None:  # type: ignore[no-untyped-def]
    prefix, loop = lasso
    assert holds(Or(f, Not(f)), prefix, loop)
    assert not holds(And(f, Not(f)), prefix, loop)
    assert holds(Not(Not(f)), prefix, loop) == holds(f, prefix, loop)


@pytest.mark.parametrize(
    ("lhs", "rhs", "prefix", "loop"),
    [
        (F(And(TRUE, X(FALSE))), FALSE, [], [set()]),
        (G(F(Or(X(TRUE), FALSE))), TRUE, [], [set()]),
    ],
)
def test_constant_cases(lhs: Formula, rhs: Formula, prefix, loop) -> None:  # type: ignore[no-untyped-def]
    assert holds(lhs, prefix, loop) == holds(rhs, prefix, loop)


@given(formulas(aps=("a", "b"), max_depth=2), formulas(aps=("a", "b"), max_depth=2), st.data())
def test_one_way_laws(a: Formula, b: Formula, data: st.DataObject) -> None:
    # F(a & b) -> F a & F b and G a | G b -> G(a | b) hold (their converses do not).
    lasso = data.draw(lasso_words(aps=("a", "b"), max_prefix=2, max_loop=2))
    prefix, loop = lasso
    if holds(F(And(a, b)), prefix, loop):
        assert holds(And(F(a), F(b)), prefix, loop)
    if holds(Or(G(a), G(b)), prefix, loop):
        assert holds(G(Or(a, b)), prefix, loop)


def test_known_non_equivalences_have_witnesses() -> None:
    from ltlsynth.ltl.formula import Ap

    a, b = Ap("a"), Ap("b")
    # F a & F b but not F(a & b): a and b alternate
    assert holds(And(F(a), F(b)), [], [{"a"}, {"b"}])
    assert not holds(F(And(a, b)), [], [{"a"}, {"b"}])
    # G(a | b) but not G a | G b
    assert holds(G(Or(a, b)), [], [{"a"}, {"b"}])
    assert not holds(Or(G(a), G(b)), [], [{"a"}, {"b"}])
    # G F a & G F b but not G F(a & b)
    assert not holds(G(F(And(a, b))), [], [{"a"}, {"b"}])
    # a W b but not a U b
    assert holds(W(a, b), [], [{"a"}]) and not holds(U(a, b), [], [{"a"}])
    # a R b but not a M b
    assert holds(R(a, b), [], [{"b"}]) and not holds(M(a, b), [], [{"b"}])
