"""Hypothesis strategies for LTL formulas, letters and lasso words.

Every strategy is composed from hypothesis's own combinators (``st.composite``,
``st.sampled_from``, ``st.lists``, ``st.tuples``; no subclass of ``SearchStrategy``), so it
shrinks the way hypothesis's own strategies do: formulas towards a single atomic proposition
(the first of ``aps``), words towards short words of empty letters.  Only ``hypothesis`` and
``ltlsynth`` are imported; hypothesis is a runtime dependency, so users can property-test
their own code with these strategies.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from hypothesis import strategies as st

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
from ltlsynth.ltl.printer import to_spot
from ltlsynth.testing.automata_strategies import automata as automata
from ltlsynth.testing.automata_strategies import ldbas as ldbas

__all__ = [
    "ALL_OPERATORS",
    "formulas",
    "lasso_words",
    "letters",
    "spot_strings",
    "words",
]

_UNARY: dict[str, Callable[[Formula], Formula]] = {"!": Not, "X": X, "F": F, "G": G}
_BINARY: dict[str, Callable[[Formula, Formula], Formula]] = {
    "->": Implies,
    "<->": Equiv,
    "xor": Xor,
    "U": U,
    "R": R,
    "W": W,
    "M": M,
}
_NARY: dict[str, Callable[..., Formula]] = {"&": And, "|": Or}

#: Every operator name ``formulas(operators=...)`` understands, in shrinking order
#: (hypothesis prefers the earlier ones).
ALL_OPERATORS: tuple[str, ...] = (
    "!",
    "&",
    "|",
    "X",
    "F",
    "G",
    "U",
    "R",
    "W",
    "M",
    "->",
    "<->",
    "xor",
)


def _nary(build: Callable[..., Formula]) -> Callable[[list[Formula]], Formula]:
    def apply(args: list[Formula]) -> Formula:
        return build(*args)

    return apply


def formulas(
    aps: Sequence[str] = ("a", "b", "c"),
    max_depth: int = 4,
    operators: Iterable[str] | None = None,
    *,
    constants: bool = True,
    max_arity: int = 3,
) -> st.SearchStrategy[Formula]:
    """Return a strategy for formulas over ``aps`` whose syntax tree has depth <= ``max_depth``.

    ``operators`` restricts the operators used (names from :data:`ALL_OPERATORS`, e.g.
    ``{"!", "&", "|", "X", "U"}``); ``None`` means all of them.  ``constants`` adds ``true``
    and ``false`` to the leaves.  ``And``/``Or`` nodes get 2..``max_arity`` operands (fewer
    after the constructor flattens nested ones).

    The depth bound is exact: each node, with depth budget ``d``, is either a leaf or an
    operator applied to nodes with budget ``d - 1``, and the leaf comes first so that examples
    shrink towards atoms.
    """
    aps = tuple(aps)
    if not aps and not constants:
        raise ValueError("formulas() needs at least one atomic proposition or constants=True")
    if max_depth < 0:
        raise ValueError("max_depth must be >= 0")
    if max_arity < 2:
        raise ValueError("max_arity must be >= 2")
    ops = ALL_OPERATORS if operators is None else tuple(operators)
    unknown = [o for o in ops if o not in _UNARY and o not in _BINARY and o not in _NARY]
    if unknown:
        raise ValueError(f"unknown operators {unknown!r}; known: {' '.join(ALL_OPERATORS)}")
    ordered = [o for o in ALL_OPERATORS if o in set(ops)]

    leaves: list[Formula] = [Ap(name) for name in aps]
    if constants:
        leaves += [TRUE, FALSE]
    return _formula_tree(tuple(leaves), tuple(ordered), max_depth, max_arity)


@st.composite
def _formula_tree(
    draw: st.DrawFn,
    leaves: tuple[Formula, ...],
    ops: tuple[str, ...],
    depth: int,
    max_arity: int,
) -> Formula:
    # Choice 0 spends one unit of depth on nothing (at depth 0: a leaf) and the operators
    # follow in shrinking order.  Hypothesis shrinks choices towards 0, which both replaces
    # operators by simpler ones and lifts a subtree over the operators above it, so formulas
    # shrink towards atoms.  Drawing node by node (rather than nesting one strategy per level)
    # keeps the strategy's repr short.
    while depth > 0 and ops:
        choice = draw(st.integers(0, len(ops)))
        if choice:
            break
        depth -= 1
    else:
        return draw(st.sampled_from(leaves))
    op = ops[choice - 1]
    below = _formula_tree(leaves, ops, depth - 1, max_arity)
    if op in _UNARY:
        return _UNARY[op](draw(below))
    if op in _BINARY:
        return _BINARY[op](draw(below), draw(below))
    return _NARY[op](*draw(st.lists(below, min_size=2, max_size=max_arity)))


def letters(aps: Sequence[str] = ("a", "b", "c")) -> st.SearchStrategy[frozenset[str]]:
    """Return a strategy for letters: frozensets of the AP names in ``aps`` that hold."""
    aps = tuple(aps)
    if not aps:
        return st.just(frozenset())
    # One boolean per AP (not st.frozensets) so that every AP shrinks to absent on its own.
    return st.tuples(*(st.booleans() for _ in aps)).map(
        lambda bits: frozenset(name for name, bit in zip(aps, bits, strict=True) if bit)
    )


def words(
    aps: Sequence[str] = ("a", "b", "c"), min_size: int = 0, max_size: int = 5
) -> st.SearchStrategy[list[frozenset[str]]]:
    """Return a strategy for finite words (lists of letters) of the given length range."""
    return st.lists(letters(aps), min_size=min_size, max_size=max_size)


def lasso_words(
    aps: Sequence[str] = ("a", "b", "c"), max_prefix: int = 3, max_loop: int = 3
) -> st.SearchStrategy[tuple[list[frozenset[str]], list[frozenset[str]]]]:
    """Return a strategy for lasso words ``u·v^ω`` as ``(prefix, loop)``; ``loop`` is non-empty."""
    if max_loop < 1:
        raise ValueError("max_loop must be >= 1 (the loop of a lasso is non-empty)")
    if max_prefix < 0:
        raise ValueError("max_prefix must be >= 0")
    return st.tuples(
        words(aps, 0, max_prefix),
        words(aps, 1, max_loop),
    )


def spot_strings(
    aps: Sequence[str] = ("a", "b", "c"), max_depth: int = 4
) -> st.SearchStrategy[str]:
    """Return a strategy for formula texts in Spot syntax (printed by :func:`to_spot`)."""
    return formulas(aps, max_depth).map(to_spot)
