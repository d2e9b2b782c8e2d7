"""Truth of LTL formulas on lasso words u·v^ω and on finite words (bounded semantics).

This module is the ground truth that every automaton of ltlsynth is tested against, so it is
written to be obviously exact rather than clever about automata.

Representation.  A lasso u·v^ω has ``n = |u| + |v|`` distinct positions ``0..n-1``; the
successor of position ``i`` is ``i + 1``, except that the successor of ``n - 1`` is ``|u|``
(the start of the loop).  Every suffix of the infinite word starts at one of these positions,
so the truth of a subformula on the word is a vector of ``n`` booleans.  Vectors are Python
ints used as bitsets, *reversed*: position ``i`` is bit ``n - 1 - i``.  With this layout the
next position is the next lower bit, so ``X`` is a left shift and the chain
``Z_i = b_i | (a_i & Z_{i+1})`` that defines ``a U b`` is exactly the carry chain of a binary
addition (carries travel from low to high bits, i.e. from later to earlier positions).

Least fixpoint ``a U b`` on the lasso.  ``a U b`` holds at ``i`` iff the first position ``j``
on the path from ``i`` where ``b`` holds exists and ``a`` holds on every position before it.
Every distinct position reachable from ``i`` is met within the positions ``i..n-1`` followed by
one more copy of the loop, so ``a U b`` on the lasso equals ``a U b`` on the finite word
``u·v·v`` read with "false after the end", restricted to its first ``n`` positions (two passes
around the loop suffice).  On that finite word the carry trick computes the whole vector with a
constant number of integer operations.  Greatest fixpoints (``R``, ``G``, ``W``) and ``M`` are
reduced to ``U`` by their dualities and definitions::

    F a = true U a        G a = !F !a          a R b = !(!a U !b)
    a W b = (a U b) | G a                      a M b = b U (a & b)

Finite words.  :func:`holds_finite` uses the usual finite-trace semantics (LTLf, De Giacomo &
Vardi, IJCAI 2013): ``X a`` is false at the last position (strong next), ``F`` looks within the
word and ``G`` up to its end; ``R``, ``G`` and ``W`` are the duals of ``U``, ``F`` and ``M``.
The same bit layout is used with nothing after the last position.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence

from ltlsynth.errors import FormulaError
from ltlsynth.ltl.formula import (
    And,
    Ap,
    Constant,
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

__all__ = ["holds", "holds_at", "holds_finite", "truth_vector", "truth_vector_finite"]

Letter = Iterable[str] | Mapping[str, bool]


def _letter(letter: object, where: str) -> frozenset[str]:
    """Return the set of AP names true in ``letter`` (a set/iterable of names or a dict)."""
    if isinstance(letter, str | bytes):
        raise FormulaError(
            f"{where}: a letter is a set of AP names, not the string {letter!r}"
            " (write {'a'} rather than 'a')"
        )
    if isinstance(letter, Mapping):
        names = [k for k, v in letter.items() if v]
    else:
        try:
            names = list(letter)  # type: ignore[call-overload]
        except TypeError:
            raise FormulaError(
                f"{where}: a letter is a set of AP names, not {type(letter).__name__}"
            ) from None
    for name in names:
        if not isinstance(name, str):
            raise FormulaError(f"{where}: AP names are strings, not {type(name).__name__}")
    return frozenset(names)


def _word(word: object, what: str) -> list[frozenset[str]]:
    if isinstance(word, str | bytes | Mapping) or not isinstance(word, Iterable):
        raise FormulaError(f"the {what} must be a sequence of letters, not {type(word).__name__}")
    return [_letter(x, f"{what} letter {i}") for i, x in enumerate(word)]


def _check_formula(formula: object) -> Formula:
    if not isinstance(formula, Formula):
        raise FormulaError(f"expected a Formula, not {type(formula).__name__}")
    return formula


_OPS = {Ap: 0, Constant: 1, Not: 2, And: 3, Or: 4, X: 5, F: 6, G: 7, U: 8, R: 9, W: 10, M: 11}
_OPS.update({Implies: 12, Equiv: 13, Xor: 14})

# A formula compiled to straight-line code over its distinct subformulas, children first:
# (AP names, [(opcode, operand)]) where the operand is an AP index, a constant, or the
# indices of the children's instructions.
_Program = tuple[tuple[str, ...], tuple[tuple[int, object], ...]]


@functools.lru_cache(maxsize=4096)
def _compile(formula: Formula) -> _Program:
    index: dict[Formula, int] = {}
    aps: dict[str, int] = {}
    code: list[tuple[int, object]] = []
    for node in formula.subformulas():
        op = _OPS.get(type(node))
        if op is None:
            raise FormulaError(f"unknown formula node {type(node).__name__}")
        arg: object
        if isinstance(node, Ap):
            arg = aps.setdefault(node.name, len(aps))
        elif isinstance(node, Constant):
            arg = node.value
        else:
            arg = tuple(index[c] for c in node.children)
        index[node] = len(code)
        code.append((op, arg))
    return tuple(aps), tuple(code)


def _ap_vectors(names: tuple[str, ...], letters: Sequence[frozenset[str]]) -> list[int]:
    n = len(letters)
    where = {name: i for i, name in enumerate(names)}
    vec = [0] * len(names)
    for i, letter in enumerate(letters):
        bit = 1 << (n - 1 - i)
        for name in letter:
            j = where.get(name)
            if j is not None:
                vec[j] |= bit
    return vec


def _until(a: int, b: int) -> int:
    """Return ``a U b`` on a finite word in the reversed layout, false after the end."""
    # Carry of x + y at bit k+1 is g_k | (p_k & c_k) with generate g = x & y = b and
    # propagate p = x ^ y = a & ~b; so the carry out of bit k is b_k | (a_k & Z_{k-1}).
    x = a | b
    return ((x + b) ^ x ^ b) >> 1


def _evaluate(formula: Formula, letters: Sequence[frozenset[str]], loop_start: int | None) -> int:
    """Return the truth vector of ``formula`` (reversed layout) on a lasso or a finite word.

    ``loop_start`` is ``|u|`` for the lasso ``letters[:|u|]·letters[|u|:]^ω`` and ``None`` for
    the finite word ``letters``.
    """
    n = len(letters)
    mask = (1 << n) - 1
    names, code = _compile(formula)
    aps = _ap_vectors(names, letters)

    if loop_start is None:

        def nxt(s: int) -> int:
            return (s << 1) & mask

        def until(a: int, b: int) -> int:
            return _until(a, b)

    else:
        period = n - loop_start
        loop_mask = (1 << period) - 1
        wrap = n - 1 - loop_start

        def nxt(s: int) -> int:
            return ((s << 1) & mask) | ((s >> wrap) & 1)

        def until(a: int, b: int) -> int:
            # Unroll one more copy of the loop (its bits are the low ``period`` bits).
            ea = (a << period) | (a & loop_mask)
            eb = (b << period) | (b & loop_mask)
            return _until(ea, eb) >> period

    vals: list[int] = []
    push = vals.append
    for op, arg in code:
        if op == 0:
            v = aps[arg]  # type: ignore[call-overload]
        elif op == 1:
            v = mask if arg else 0
        else:
            kids: tuple[int, ...] = arg  # type: ignore[assignment]
            a = vals[kids[0]]
            if op == 2:
                v = mask ^ a
            elif op == 3:
                for c in kids[1:]:
                    a &= vals[c]
                v = a
            elif op == 4:
                for c in kids[1:]:
                    a |= vals[c]
                v = a
            elif op == 5:
                v = nxt(a)
            elif op == 6:
                v = until(mask, a)
            elif op == 7:
                v = mask ^ until(mask, mask ^ a)
            else:
                b = vals[kids[1]]
                if op == 8:
                    v = until(a, b)
                elif op == 9:
                    v = mask ^ until(mask ^ a, mask ^ b)
                elif op == 10:
                    v = until(a, b) | (mask ^ until(mask, mask ^ a))
                elif op == 11:
                    v = until(b, a & b)
                elif op == 12:
                    v = (mask ^ a) | b
                elif op == 13:
                    v = mask ^ (a ^ b)
                else:
                    v = a ^ b
        push(v)
    return vals[-1]


def _lasso(prefix: object, loop: object) -> tuple[list[frozenset[str]], int]:
    u = _word(prefix, "prefix")
    v = _word(loop, "loop")
    if not v:
        raise FormulaError("the loop of a lasso word u·v^ω must be non-empty")
    return u + v, len(u)


def _bits_to_list(bits: int, n: int) -> list[bool]:
    return [bool((bits >> (n - 1 - i)) & 1) for i in range(n)]


def truth_vector(formula: Formula, prefix: Iterable[Letter], loop: Iterable[Letter]) -> list[bool]:
    """Return the truth of ``formula`` at every position ``0..|u|+|v|-1`` of the lasso u·v^ω.

    Position ``i`` stands for the suffix of the infinite word that starts there; positions
    ``|u|..|u|+|v|-1`` are the loop, which repeats forever.
    """
    f = _check_formula(formula)
    letters, start = _lasso(prefix, loop)
    return _bits_to_list(_evaluate(f, letters, start), len(letters))


def holds(formula: Formula, prefix: Iterable[Letter], loop: Iterable[Letter]) -> bool:
    """Return whether ``formula`` holds on the lasso word ``prefix·loop^ω`` (at position 0).

    Letters are sets (or any iterables) of the names of the APs that are true; APs absent from
    a letter are false.  A dict ``{name: bool}`` is accepted as a letter too.  The loop must be
    non-empty; bad input raises :class:`~ltlsynth.errors.FormulaError`.
    """
    f = _check_formula(formula)
    letters, start = _lasso(prefix, loop)
    return bool((_evaluate(f, letters, start) >> (len(letters) - 1)) & 1)


def holds_at(
    formula: Formula, prefix: Iterable[Letter], loop: Iterable[Letter], position: int
) -> bool:
    """Return whether ``formula`` holds at ``position`` (any ``>= 0``) of ``prefix·loop^ω``."""
    f = _check_formula(formula)
    letters, start = _lasso(prefix, loop)
    if not isinstance(position, int) or position < 0:
        raise FormulaError(f"a position is a non-negative integer, not {position!r}")
    n = len(letters)
    if position >= n:
        position = start + (position - start) % (n - start)
    return bool((_evaluate(f, letters, start) >> (n - 1 - position)) & 1)


def truth_vector_finite(formula: Formula, word: Iterable[Letter]) -> list[bool]:
    """Return the finite-trace truth of ``formula`` at every position of the non-empty ``word``."""
    f = _check_formula(formula)
    letters = _word(word, "word")
    if not letters:
        raise FormulaError("finite-trace semantics needs a non-empty word")
    return _bits_to_list(_evaluate(f, letters, None), len(letters))


def holds_finite(formula: Formula, word: Iterable[Letter]) -> bool:
    """Return whether ``formula`` holds on the finite, non-empty ``word`` (LTLf semantics).

    ``X a`` is false at the last letter (strong next), so ``G X true`` never holds on a finite
    word while ``X true`` holds on every word of length >= 2.  ``F a`` means "a within the
    word", ``G a`` "a up to the end".  This is the H-bounded reading of DESIGN.md's
    certificates (the word being the first H steps of a run).
    """
    f = _check_formula(formula)
    letters = _word(word, "word")
    if not letters:
        raise FormulaError("finite-trace semantics needs a non-empty word")
    return bool((_evaluate(f, letters, None) >> (len(letters) - 1)) & 1)
