"""The public hypothesis strategies generate what they promise and shrink to small examples."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.errors import NoSuchExample

from ltlsynth.ltl.formula import FALSE, TRUE, And, Ap, Formula, Or, U
from ltlsynth.testing.strategies import (
    ALL_OPERATORS,
    formulas,
    lasso_words,
    letters,
    spot_strings,
    words,
)

_OP_CLASSES = {
    "!": "Not",
    "X": "X",
    "F": "F",
    "G": "G",
    "&": "And",
    "|": "Or",
    "->": "Implies",
    "<->": "Equiv",
    "xor": "Xor",
    "U": "U",
    "R": "R",
    "W": "W",
    "M": "M",
}


def _find(strategy: st.SearchStrategy, condition):  # type: ignore[no-untyped-def]
    from hypothesis import find

    return find(strategy, condition, settings=settings(database=None, max_examples=2000))


@given(st.integers(0, 5).flatmap(lambda d: st.tuples(st.just(d), formulas(max_depth=d))))
def test_depth_is_bounded(case: tuple[int, Formula]) -> None:
    depth, f = case
    assert isinstance(f, Formula)
    assert f.depth() <= depth


@given(formulas(aps=("p", "q"), max_depth=3))
def test_aps_are_a_subset(f: Formula) -> None:
    assert f.aps() <= {"p", "q"}


@given(formulas(aps=("p",), max_depth=3, constants=False))
def test_no_constants_when_disabled(f: Formula) -> None:
    assert TRUE not in set(f.subformulas())
    assert FALSE not in set(f.subformulas())


@given(formulas(max_depth=4, operators=["!", "&", "U"]))
def test_operators_restrict(f: Formula) -> None:
    allowed = {"Not", "And", "U", "Ap", "Constant"}
    assert {type(n).__name__ for n in f.subformulas()} <= allowed


@pytest.mark.parametrize("op", ALL_OPERATORS)
def test_every_operator_is_generated(op: str) -> None:
    name = _OP_CLASSES[op]
    f = _find(
        formulas(max_depth=2, operators=[op]),
        lambda f: any(type(n).__name__ == name for n in f.subformulas()),
    )
    # the minimal example is the operator applied to the first AP
    assert f.depth() == 1
    assert f.aps() == {"a"}


def test_unknown_operator_rejected() -> None:
    with pytest.raises(ValueError, match="unknown operators"):
        formulas(operators=["U", "Y"])


def test_shrinks_to_atom() -> None:
    assert _find(formulas(), lambda f: True) == Ap("a")


def test_shrinks_to_minimal_until() -> None:
    f = _find(formulas(), lambda f: any(isinstance(n, U) for n in f.subformulas()))
    assert f == U(Ap("a"), Ap("a"))


def test_shrinks_to_two_aps() -> None:
    f = _find(formulas(), lambda f: len(f.aps()) >= 2)
    assert f.size() == 3 and f.aps() == {"a", "b"}


def test_shrinks_nested() -> None:
    f = _find(formulas(), lambda f: f.depth() >= 3)
    assert f.depth() == 3
    assert f.size() == 4  # a chain of three unary operators over one atom
    assert f.aps() == {"a"}


def test_nary_nodes_are_flat() -> None:
    @given(formulas(max_depth=3, operators=["&", "|"]))
    def check(f: Formula) -> None:
        for n in f.subformulas():
            if isinstance(n, And | Or):
                assert len(n.args) >= 2
                assert all(type(a) is not type(n) for a in n.args)

    check()


@given(letters(("a", "b")))
def test_letters(letter: frozenset[str]) -> None:
    assert isinstance(letter, frozenset)
    assert letter <= {"a", "b"}


def test_letters_empty_aps() -> None:
    assert _find(letters(()), lambda x: True) == frozenset()


@given(lasso_words(("a", "b"), max_prefix=2, max_loop=4))
def test_lasso_words_shape(word: tuple[list[frozenset[str]], list[frozenset[str]]]) -> None:
    prefix, loop = word
    assert isinstance(prefix, list) and isinstance(loop, list)
    assert len(prefix) <= 2
    assert 1 <= len(loop) <= 4
    assert all(isinstance(x, frozenset) and x <= {"a", "b"} for x in prefix + loop)


def test_lasso_words_shrink() -> None:
    assert _find(lasso_words(), lambda w: True) == ([], [frozenset()])
    prefix, loop = _find(lasso_words(), lambda w: any("b" in x for x in w[0] + w[1]))
    assert prefix == [] and loop == [frozenset({"b"})]


def test_lasso_words_reject_empty_loop() -> None:
    with pytest.raises(ValueError):
        lasso_words(max_loop=0)


@given(words(("a",), 1, 3))
def test_words(w: list[frozenset[str]]) -> None:
    assert 1 <= len(w) <= 3


@given(spot_strings(max_depth=3))
def test_spot_strings_are_strings(s: str) -> None:
    assert isinstance(s, str) and s


def test_find_fails_when_impossible() -> None:
    with pytest.raises(NoSuchExample):
        _find(formulas(aps=("a",), max_depth=1), lambda f: len(f.aps()) > 1)


def test_strategy_repr_stays_short() -> None:
    # A deep strategy must not spell out every level (hypothesis warns past a few kB).
    assert len(repr(formulas(max_depth=8))) < 1000
