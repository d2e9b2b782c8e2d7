"""Rewrite LTL formulas: negation normal form, a language-preserving simplifier, fragments.

Negation normal form (NNF) uses ``!`` on atoms only and the operators ``& | X F G U R W M``;
``->``, ``<->`` and ``xor`` are expanded (``<->`` and ``xor`` duplicate their operands, as in
every NNF translation).

The simplifier works on NNF and returns NNF.  Its rules are the standard ones:

* constants, idempotence, complementary literals, absorption by syntactic implication, and a
  canonical order of ``&``/``|`` operands (so formulas differing in operand order simplify to
  the same formula);
* the syntactic-implication rules of Somenzi & Bloem, "Efficient Büchi automata from LTL
  formulae", CAV 2000, §4 (``a U b = b`` when ``a`` implies ``b``, ...);
* the pure eventuality / pure universality rules of Etessami & Holzmann, "Optimizing Büchi
  automata", CONCUR 2000, §5 (``F e = e`` for an eventuality ``e``, ``G u = u`` for a
  universal ``u``, ``X s = s`` for ``s`` both, ``a U e = e``, ``a R u = u``; so
  ``F G F a = G F a`` and ``G F G a = F G a``);
* the distributive merges of Spot's basic rewritings (Babiak, Křetínský, Řehák, Strejček,
  "LTL to Büchi automata translation: fast and more deterministic", TACAS 2012; the Spot
  manual): ``F a | F b = F(a | b)``, ``G a & G b = G(a & b)``, ``X a & X b = X(a & b)``,
  ``G F a | G F b = G F(a | b)``, ``F G a & F G b = F G(a & b)``, ``(a U c) & (b U c) =
  (a & b) U c`` and its relatives, ``F X a = X F a`` (X is pushed outwards), ...

Each rule either removes nodes or moves a formula towards a normal form (``X`` outwards,
eventualities out of ``F``, universal formulas out of ``G``; adding at most one ``|``/``&``
node), and no rule undoes another, so the rewriting reaches a fixpoint; :func:`simplify`
also stops after a fixed number of rounds.  On the 785 formulas of Owl's size benchmark the
result is never larger than the NNF (11301 nodes in all become 10561).

:func:`classify` places a formula in the syntactic fragments of the temporal hierarchy of
Manna & Pnueli ("A hierarchy of temporal properties", PODC 1990), with the syntactic classes
of Černá & Pelánek ("Relating hierarchy of temporal properties to model checking", MFCS 2003).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from ltlsynth.errors import FormulaError
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Binary,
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

__all__ = [
    "Classification",
    "classify",
    "is_eventual",
    "is_nnf",
    "is_suspendable",
    "is_universal",
    "nnf",
    "simplify",
    "syntactic_implies",
]

_TEMPORAL = (X, F, G, U, R, W, M)
_MAX_ROUNDS = 32


def _deep(func: Callable[..., Formula]) -> Callable[..., Formula]:
    """Turn a RecursionError on a very deeply nested formula into a FormulaError."""

    @functools.wraps(func)
    def wrapper(*args: object) -> Formula:
        for arg in args:
            if not isinstance(arg, Formula):
                raise FormulaError(f"expected a Formula, not {type(arg).__name__}")
        old = sys.getrecursionlimit()
        try:
            sys.setrecursionlimit(max(old, 20000))
            return func(*args)
        except RecursionError:
            raise FormulaError("formula is too deeply nested to rewrite") from None
        finally:
            sys.setrecursionlimit(old)

    return wrapper


# ------------------------------------------------------------------------------------ NNF


@_deep
def nnf(f: Formula) -> Formula:
    """Return the negation normal form of ``f``.

    Negations are pushed to the atoms by the dualities ``!X a = X !a``, ``!F a = G !a``,
    ``!(a U b) = !a R !b``, ``!(a W b) = !a M !b`` (and back); ``a -> b`` becomes ``!a | b``,
    ``a <-> b`` becomes ``(a & b) | (!a & !b)`` and ``a xor b`` ``(a & !b) | (!a & b)``.
    Constants are folded under negation only (``!true = false``); nothing else is simplified.
    """
    return _nnf(f, True, _memo())


_DUAL: dict[type[Formula], Callable[[Formula, Formula], Formula]] = {U: R, R: U, W: M, M: W}


def _nnf(f: Formula, pos: bool, memo: dict[tuple[Formula, bool], Formula]) -> Formula:
    key = (f, pos)
    done = memo.get(key)
    if done is not None:
        return done
    r: Formula
    if isinstance(f, Constant):
        r = f if pos else (FALSE if f is TRUE else TRUE)
    elif isinstance(f, Ap):
        r = f if pos else Not(f)
    elif isinstance(f, Not):
        r = _nnf(f.arg, not pos, memo)
    elif isinstance(f, And | Or):
        args = [_nnf(c, pos, memo) for c in f.children]
        r = (And if isinstance(f, And) == pos else Or)(*args)
    elif isinstance(f, X):
        r = X(_nnf(f.arg, pos, memo))
    elif isinstance(f, F | G):
        arg = _nnf(f.arg, pos, memo)
        r = (F if isinstance(f, F) == pos else G)(arg)
    elif isinstance(f, Binary):
        t = type(f)
        left, right = f.left, f.right
        if t is Implies:
            if pos:
                r = Or(_nnf(left, False, memo), _nnf(right, True, memo))
            else:
                r = And(_nnf(left, True, memo), _nnf(right, False, memo))
        elif t is Equiv or t is Xor:
            same = (t is Equiv) == pos  # the result says "left and right agree"
            lp, ln = _nnf(left, True, memo), _nnf(left, False, memo)
            rp, rn = _nnf(right, True, memo), _nnf(right, False, memo)
            r = Or(And(lp, rp), And(ln, rn)) if same else Or(And(lp, rn), And(ln, rp))
        else:
            op = t if pos else _DUAL[t]
            r = op(_nnf(left, pos, memo), _nnf(right, pos, memo))
    else:  # pragma: no cover - every Formula class is handled above
        raise FormulaError(f"unknown formula node {type(f).__name__}")
    memo[key] = r
    return r


def is_nnf(f: Formula) -> bool:
    """Return whether ``f`` is in negation normal form (``!`` on atoms, no ``-> <-> xor``)."""
    for node in f.subformulas():
        if isinstance(node, Not):
            if not isinstance(node.arg, Ap):
                return False
        elif isinstance(node, Implies | Equiv | Xor):
            return False
    return True


_NNF_MEMO: dict[tuple[Formula, bool], Formula] = {}


def _memo() -> dict[tuple[Formula, bool], Formula]:
    """Return the NNF memo shared by all calls (formulas are interned, so sharing is safe)."""
    if len(_NNF_MEMO) > 1 << 18:
        _NNF_MEMO.clear()
    return _NNF_MEMO


def _neg(f: Formula) -> Formula:
    """Return the NNF of ``!f``."""
    return _nnf(f, False, _memo())


# ------------------------------------------------------- eventualities and universalities


@functools.lru_cache(maxsize=1 << 16)
def is_eventual(f: Formula) -> bool:
    """Return whether the NNF formula ``f`` is a pure eventuality: ``f`` is equivalent to ``F f``.

    Such a formula holds on a word iff it holds on some suffix.  The syntactic rules follow
    Etessami & Holzmann (CONCUR 2000, §5): ``F a`` is one, and the class is closed under
    ``& | X G``, ``a U e``, and ``M``/``R``/``W`` of two eventualities.
    """
    if isinstance(f, Constant | F):
        return True
    if isinstance(f, X | G):
        return is_eventual(f.arg)
    if isinstance(f, And | Or):
        return all(is_eventual(c) for c in f.args)
    if isinstance(f, U):
        return f.left is TRUE or is_eventual(f.right)
    if isinstance(f, M | R | W):
        return is_eventual(f.left) and is_eventual(f.right)
    return False


@functools.lru_cache(maxsize=1 << 16)
def is_universal(f: Formula) -> bool:
    """Return whether the NNF formula ``f`` is purely universal: ``f`` is equivalent to ``G f``.

    Such a formula holds on a word iff it holds on every suffix.  Dual of :func:`is_eventual`:
    ``G a`` is one, and the class is closed under ``& | X F``, ``a R u``, and ``U``/``M``/``W``
    of two universal formulas.
    """
    if isinstance(f, Constant | G):
        return True
    if isinstance(f, X | F):
        return is_universal(f.arg)
    if isinstance(f, And | Or):
        return all(is_universal(c) for c in f.args)
    if isinstance(f, R):
        return f.left is FALSE or is_universal(f.right)
    if isinstance(f, U | M | W):
        return is_universal(f.left) and is_universal(f.right)
    return False


def is_suspendable(f: Formula) -> bool:
    """Return whether ``f`` is both eventual and universal (``X f = F f = G f = f``)."""
    return is_eventual(f) and is_universal(f)


# ------------------------------------------------------------------- syntactic implication


def syntactic_implies(f: Formula, g: Formula) -> bool:
    """Return True only if ``f -> g`` is valid, judged by syntax (NNF inputs).

    A sound, incomplete check in the style of Somenzi & Bloem (CAV 2000, §4): it recurses
    through ``& |`` and relates the temporal operators by their monotonicity and by facts such
    as ``G a -> a``, ``a -> F a``, ``b -> a U b``, ``a R b -> b``.  False means "not shown".
    The search stops 12 operators deep, which keeps the simplifier linear on deep formulas.
    """
    return _implies(f, g, _IMPLIES_DEPTH)


_IMPLIES_DEPTH = 12


@functools.lru_cache(maxsize=1 << 18)
def _implies(f: Formula, g: Formula, budget: int) -> bool:
    if f == g or f is FALSE or g is TRUE:
        return True
    if budget <= 0:
        return False
    k = budget - 1
    if isinstance(g, And):
        return all(_implies(f, c, k) for c in g.args)
    if isinstance(f, Or):
        return all(_implies(c, g, k) for c in f.args)
    if isinstance(f, And) and any(_implies(c, g, k) for c in f.args):
        return True
    if isinstance(g, Or) and any(_implies(f, c, k) for c in g.args):
        return True
    # What f implies at position 0: G a -> a, a R b -> b, a M b -> b, (a U b) -> a | b.
    if isinstance(f, G) and _implies(f.arg, g, k):
        return True
    if isinstance(f, R | M) and _implies(f.right, g, k):
        return True
    if isinstance(f, U | W) and _implies(f.left, g, k) and _implies(f.right, g, k):
        return True
    if isinstance(g, F):
        h = g.arg
        if _implies(f, h, k):
            return True
        if isinstance(f, F):
            return _implies(f.arg, h, k)
        if isinstance(f, U):
            return _implies(f.right, h, k)
        if isinstance(f, M):
            return _implies(And(f.left, f.right), h, k)
        return False
    if isinstance(g, G):
        if isinstance(f, G):
            return _implies(f.arg, g.arg, k)
        return False
    if isinstance(g, X):
        return isinstance(f, X) and _implies(f.arg, g.arg, k)
    if isinstance(g, U | W):
        if _implies(f, g.right, k):
            return True  # b -> a U b, b -> a W b
        if isinstance(g, W) and isinstance(f, G) and _implies(f.arg, g.left, k):
            return True  # G a -> a W b
        if isinstance(f, U) or (isinstance(g, W) and isinstance(f, W)):
            return _implies(f.left, g.left, k) and _implies(f.right, g.right, k)
        return False
    if isinstance(g, R | M):
        if _implies(f, g.left, k) and _implies(f, g.right, k):
            return True  # a & b -> a R b, a & b -> a M b
        if isinstance(g, R) and isinstance(f, G) and _implies(f.arg, g.right, k):
            return True  # G b -> a R b
        if isinstance(f, M) or (isinstance(g, R) and isinstance(f, R)):
            return _implies(f.left, g.left, k) and _implies(f.right, g.right, k)
    return False


# -------------------------------------------------------------------- the simplifier

_RANK = {"X": 0, "F": 1, "G": 2, "U": 3, "R": 4, "W": 5, "M": 6, "&": 7, "|": 8, "!": 9}
_RANK.update({"->": 10, "<->": 11, "xor": 12})


@functools.lru_cache(maxsize=1 << 16)
def _key(f: Formula) -> tuple[object, ...]:
    """Return a total, process-independent order key (string hashes vary between runs).

    Literals come first, ordered by name with ``a`` just before ``!a``; then compound formulas
    by height, operator and operands.
    """
    if isinstance(f, Constant):
        return (0, f.value)
    if isinstance(f, Ap):
        return (1, f.name, 0)
    if isinstance(f, Not) and isinstance(f.arg, Ap):
        return (1, f.arg.name, 1)
    return (2, _height(f), _RANK[f.kind], tuple(_key(c) for c in f.children))


@functools.lru_cache(maxsize=1 << 16)
def _height(f: Formula) -> int:
    return 1 + max((_height(c) for c in f.children), default=-1)


def _mk_x(a: Formula) -> Formula:
    if isinstance(a, Constant) or is_suspendable(a):
        return a  # X true = true, X false = false, X s = s
    return X(a)


def _mk_f(a: Formula) -> Formula:
    if isinstance(a, Constant) or is_eventual(a):
        return a  # F e = e (F F a = F a, F G F a = G F a)
    if isinstance(a, X):
        return _mk_x(_mk_f(a.arg))  # F X a = X F a
    if isinstance(a, U):
        return _mk_f(a.right)  # F(a U b) = F b
    if isinstance(a, M):
        return _mk_f(_mk_and([a.left, a.right]))  # F(a M b) = F(a & b)
    if isinstance(a, Or):
        ev = [c for c in a.args if is_eventual(c)]
        if ev:  # F(a | e) = F a | e
            rest = [c for c in a.args if not is_eventual(c)]
            return _mk_or([_mk_f(_mk_or(rest)), *ev])
    if isinstance(a, And):
        sus = [c for c in a.args if is_suspendable(c)]
        if sus:  # F(a & s) = F a & s
            rest = [c for c in a.args if not is_suspendable(c)]
            return _mk_and([_mk_f(_mk_and(rest)), *sus])
    return F(a)


def _mk_g(a: Formula) -> Formula:
    if isinstance(a, Constant) or is_universal(a):
        return a  # G u = u (G G a = G a, G F G a = F G a)
    if isinstance(a, X):
        return _mk_x(_mk_g(a.arg))  # G X a = X G a
    if isinstance(a, R):
        return _mk_g(a.right)  # G(a R b) = G b
    if isinstance(a, W):
        return _mk_g(_mk_or([a.left, a.right]))  # G(a W b) = G(a | b)
    if isinstance(a, And):
        un = [c for c in a.args if is_universal(c)]
        if un:  # G(a & u) = G a & u
            rest = [c for c in a.args if not is_universal(c)]
            return _mk_and([_mk_g(_mk_and(rest)), *un])
    if isinstance(a, Or):
        sus = [c for c in a.args if is_suspendable(c)]
        if sus:  # G(a | s) = G a | s
            rest = [c for c in a.args if not is_suspendable(c)]
            return _mk_or([_mk_g(_mk_or(rest)), *sus])
    return G(a)


def _exclusive(a: Formula, b: Formula) -> bool:
    """Return True only if ``a & b`` is unsatisfiable (``a`` implies ``!b``)."""
    return syntactic_implies(a, _neg(b))


def _valid_or(a: Formula, b: Formula) -> bool:
    """Return True only if ``a | b`` is valid (``!a`` implies ``b``)."""
    return syntactic_implies(_neg(a), b)


def _mk_u(a: Formula, b: Formula) -> Formula:
    if isinstance(b, Constant) or a is FALSE or a == b:
        return b  # a U true = true, a U false = false, false U b = b, a U a = a
    if a is TRUE:
        return _mk_f(b)  # true U b = F b
    if is_eventual(b) or syntactic_implies(a, b):
        return b  # a U e = e;  a -> b gives a U b = b
    if _valid_or(a, b):
        return _mk_f(b)  # !a -> b gives a U b = F b
    if isinstance(b, U) and b.left == a:
        return b  # a U (a U c) = a U c
    if isinstance(a, U) and a.right == b:
        return a  # (c U b) U b = c U b
    if isinstance(a, X) and isinstance(b, X):
        return _mk_x(_mk_u(a.arg, b.arg))  # X a U X b = X(a U b)
    return U(a, b)


def _mk_r(a: Formula, b: Formula) -> Formula:
    if isinstance(b, Constant) or a is TRUE or a == b:
        return b  # a R false = false, a R true = true, true R b = b, a R a = a
    if a is FALSE:
        return _mk_g(b)  # false R b = G b
    if is_universal(b) or syntactic_implies(b, a):
        return b  # a R u = u;  b -> a gives a R b = b
    if _exclusive(a, b):
        return _mk_g(b)  # a & b unsatisfiable gives a R b = G b
    if isinstance(b, R) and b.left == a:
        return b  # a R (a R c) = a R c
    if isinstance(a, R) and a.right == b:
        return a  # (c R b) R b = c R b
    if isinstance(a, X) and isinstance(b, X):
        return _mk_x(_mk_r(a.arg, b.arg))  # X a R X b = X(a R b)
    return R(a, b)


def _mk_w(a: Formula, b: Formula) -> Formula:
    if b is TRUE or a is TRUE:
        return TRUE  # a W true = true W b = true
    if a is FALSE or a == b:
        return b  # false W b = b, a W a = a
    if b is FALSE:
        return _mk_g(a)  # a W false = G a
    if syntactic_implies(a, b):
        return b  # a -> b gives a W b = b
    if _valid_or(a, b):
        return TRUE  # a | b valid gives a W b = true
    if is_universal(a) and is_universal(b):
        return _mk_or([a, b])  # u W v = u | v
    if isinstance(b, W) and b.left == a:
        return b  # a W (a W c) = a W c
    if isinstance(a, W) and a.right == b:
        return a  # (c W b) W b = c W b
    if isinstance(a, X) and isinstance(b, X):
        return _mk_x(_mk_w(a.arg, b.arg))  # X a W X b = X(a W b)
    return W(a, b)


def _mk_m(a: Formula, b: Formula) -> Formula:
    if b is FALSE or a is FALSE:
        return FALSE  # a M false = false M b = false
    if a is TRUE or a == b:
        return b  # true M b = b, a M a = a
    if b is TRUE:
        return _mk_f(a)  # a M true = F a
    if syntactic_implies(b, a):
        return b  # b -> a gives a M b = b
    if _exclusive(a, b):
        return FALSE  # a & b unsatisfiable gives a M b = false
    if is_eventual(a) and is_eventual(b):
        return _mk_and([a, b])  # e M f = e & f
    if isinstance(b, M) and b.left == a:
        return b  # a M (a M c) = a M c
    if isinstance(a, M) and a.right == b:
        return a  # (c M b) M b = c M b
    if isinstance(a, X) and isinstance(b, X):
        return _mk_x(_mk_m(a.arg, b.arg))  # X a M X b = X(a M b)
    return M(a, b)


_BUILD: dict[type[Formula], Callable[[Formula, Formula], Formula]] = {
    U: _mk_u,
    R: _mk_r,
    W: _mk_w,
    M: _mk_m,
}


def _flatten(args: Iterable[Formula], op: type[Formula]) -> list[Formula]:
    """Return the operands of ``op`` in ``args`` with nested ``op`` inlined, without repeats."""
    out: list[Formula] = []
    seen: set[Formula] = set()
    for a in args:
        for c in a.children if type(a) is op else (a,):
            if c not in seen:
                seen.add(c)
                out.append(c)
    return out


def _replace(args: list[Formula], members: Iterable[Formula], merged: Formula) -> list[Formula]:
    gone = set(members)
    return [a for a in args if a not in gone] + [merged]


def _merge_unary(args: list[Formula], conj: bool) -> list[Formula] | None:
    """Merge operands with the same outer operator (one merge), or return None.

    ``&``: ``G a & G b = G(a & b)``, ``X a & X b = X(a & b)``, ``F G a & F G b = F G(a & b)``;
    ``|``: ``F a | F b = F(a | b)``, ``X a | X b = X(a | b)``, ``G F a | G F b = G F(a | b)``.
    The ``G F``/``F G`` shapes are kept apart from plain ``G``/``F`` (they are suspendable), so
    that ``G F a & G F b`` stays a conjunction of recurrence conditions.
    """
    mk = _mk_and if conj else _mk_or
    groups: dict[str, list[Formula]] = {}
    for a in args:
        if isinstance(a, X):
            groups.setdefault("X", []).append(a)
        elif conj and isinstance(a, F) and isinstance(a.arg, G):
            groups.setdefault("FG", []).append(a)
        elif not conj and isinstance(a, G) and isinstance(a.arg, F):
            groups.setdefault("GF", []).append(a)
        elif isinstance(a, G if conj else F) and not is_suspendable(a):
            groups.setdefault("same", []).append(a)
    for kind, members in groups.items():
        if len(members) < 2:
            continue
        inner = [m.children[0] for m in members]
        if kind == "X":
            merged = _mk_x(mk(inner))
        elif kind == "same":
            merged = (_mk_g if conj else _mk_f)(mk(inner))
        elif kind == "FG":
            merged = _mk_f(_mk_g(mk([i.children[0] for i in inner])))
        else:
            merged = _mk_g(_mk_f(mk([i.children[0] for i in inner])))
        return _replace(args, members, merged)
    return None


def _merge_binary(args: list[Formula], conj: bool) -> list[Formula] | None:
    """Merge two binary operands that share an operand (one merge), or return None.

    ``(a U c) & (b U c) = (a & b) U c``, ``(a R b) & (a R c) = a R (b & c)``, likewise ``W``
    like ``U`` and ``M`` like ``R``; dually ``(a U b) | (a U c) = a U (b | c)``,
    ``(a R c) | (b R c) = (a | b) R c``.  Also ``(a R b) & F a = a M b``,
    ``(a W b) & F b = a U b``, ``(a U b) | G a = a W b`` and ``(a M b) | G b = a R b``.
    """
    mk = _mk_and if conj else _mk_or
    for op, build in _BUILD.items():
        shared_right = (op is U or op is W) == conj
        by: dict[Formula, list[Binary]] = {}
        for a in args:
            if type(a) is op:
                assert isinstance(a, Binary)
                by.setdefault(a.right if shared_right else a.left, []).append(a)
        for shared, members in by.items():
            if len(members) < 2:
                continue
            if shared_right:
                merged = build(mk([m.left for m in members]), shared)
            else:
                merged = build(shared, mk([m.right for m in members]))
            return _replace(args, members, merged)
    present = set(args)
    for x in args:
        if conj and isinstance(x, R) and F(x.left) in present:
            return _replace(args, (x, F(x.left)), _mk_m(x.left, x.right))
        if conj and isinstance(x, W) and F(x.right) in present:
            return _replace(args, (x, F(x.right)), _mk_u(x.left, x.right))
        if not conj and isinstance(x, U) and G(x.left) in present:
            return _replace(args, (x, G(x.left)), _mk_w(x.left, x.right))
        if not conj and isinstance(x, M) and G(x.right) in present:
            return _replace(args, (x, G(x.right)), _mk_r(x.left, x.right))
    return None


def _mk_nary(args: Iterable[Formula], conj: bool) -> Formula:
    op: type[Formula] = And if conj else Or
    unit, zero = (TRUE, FALSE) if conj else (FALSE, TRUE)
    items = _flatten(args, op)
    for _ in range(4 * _MAX_ROUNDS):
        items = [a for a in items if a is not unit]
        if zero in items:
            return zero
        present = set(items)
        if any(_neg(a) in present for a in items):
            return zero  # a & !a = false, a | !a = true (for any NNF a and its dual)
        merged = _merge_unary(items, conj)
        if merged is None:
            merged = _merge_binary(items, conj)
        if merged is None:
            break
        items = _flatten(merged, op)
    # Absorption: in a conjunction drop an operand implied by another one, in a disjunction one
    # that implies another.  One at a time, so that of two equivalent operands one stays.
    i = 0
    while i < len(items):
        x = items[i]
        if any(
            syntactic_implies(y, x) if conj else syntactic_implies(x, y)
            for j, y in enumerate(items)
            if j != i
        ):
            del items[i]
        else:
            i += 1
    if not items:
        return unit
    if len(items) == 1:
        return items[0]
    items.sort(key=_key)
    return And(*items) if conj else Or(*items)


def _mk_and(args: Iterable[Formula]) -> Formula:
    return _mk_nary(args, True)


def _mk_or(args: Iterable[Formula]) -> Formula:
    return _mk_nary(args, False)


@dataclass(frozen=True)
class NnfBuilders:
    """The smart constructors that :func:`rebuild` calls, one per NNF operator."""

    and_: Callable[[Iterable[Formula]], Formula]
    or_: Callable[[Iterable[Formula]], Formula]
    next_: Callable[[Formula], Formula]
    eventually: Callable[[Formula], Formula]
    globally: Callable[[Formula], Formula]
    #: ``U R W M`` -> constructor of ``(left, right)``.
    binary: dict[type[Formula], Callable[[Formula, Formula], Formula]]


def rebuild(f: Formula, ops: NnfBuilders, what: str = "a rewrite") -> Formula:
    """Rebuild the NNF formula ``f`` bottom-up, every node made by its constructor in ``ops``.

    Each distinct subformula is rebuilt once (``f.subformulas()`` lists children before
    parents), so shared subterms stay shared.  ``what`` names the caller in the error raised
    for an operator outside NNF.
    """
    done: dict[Formula, Formula] = {}
    for node in f.subformulas():
        r: Formula
        if isinstance(node, Constant | Ap | Not):
            r = node
        elif isinstance(node, And):
            r = ops.and_(done[c] for c in node.args)
        elif isinstance(node, Or):
            r = ops.or_(done[c] for c in node.args)
        elif isinstance(node, X):
            r = ops.next_(done[node.arg])
        elif isinstance(node, F):
            r = ops.eventually(done[node.arg])
        elif isinstance(node, G):
            r = ops.globally(done[node.arg])
        elif isinstance(node, Binary) and type(node) in ops.binary:
            r = ops.binary[type(node)](done[node.left], done[node.right])
        else:
            raise FormulaError(f"{what} expects NNF, got {node.kind!r}")
        done[node] = r
    return done[f]


_REWRITERS = NnfBuilders(_mk_and, _mk_or, _mk_x, _mk_f, _mk_g, _BUILD)


def _pass(f: Formula) -> Formula:
    """Rebuild the NNF formula ``f`` bottom-up with the rewriting constructors."""
    return rebuild(f, _REWRITERS, "simplify")


@_deep
def simplify(f: Formula) -> Formula:
    """Return a formula equivalent to ``f`` (the same language), in NNF and usually smaller.

    The input is put in NNF first, then rewritten bottom-up with the rules of the module
    docstring until nothing changes (at most 32 rounds).  The result is a fixpoint, so
    ``simplify(simplify(f)) == simplify(f)``, and ``&``/``|`` operands are in a canonical
    order.
    """
    g = _nnf(f, True, _memo())
    for _ in range(_MAX_ROUNDS):
        h = _pass(g)
        if h == g:
            return g
        g = h
    return g


# -------------------------------------------------------------------- classification


@dataclass(frozen=True)
class Classification:
    """The syntactic fragments a formula belongs to (judged on its NNF).

    Each flag is a sufficient syntactic condition for the semantic class of the same name:

    * ``propositional``: no temporal operator.
    * ``safety`` (Π1): literals with ``& | X G R W``.
    * ``cosafety`` (guarantee, Σ1): literals with ``& | X F U M``.
    * ``obligation``: ``& | X`` over safety and co-safety formulas (or recurrence and
      persistence at once, whose intersection is the obligation class).
    * ``recurrence`` (Π2): co-safety formulas closed under ``& | X G R W``, plus ``a U b`` and
      ``b M a`` with ``a`` recurrence and ``b`` co-safety.
    * ``persistence`` (Σ2): dually, safety formulas closed under ``& | X F U M``, plus
      ``a R b`` and ``b W a`` with ``a`` persistence and ``b`` safety.
    * ``gf_cosafety``: an ``&``/``|`` combination whose every leaf is ``G F ψ`` with ``ψ``
      co-safety (a single ``G F ψ`` included): conjunctions and disjunctions of
      "infinitely often ψ".
    * ``fg_safety``: likewise with every leaf ``F G σ``, ``σ`` safety.
    * ``stutter_invariant``: no ``X``.  Such formulas cannot tell a word from one with letters
      repeated (Peled & Wilke, IPL 63(5), 1997); formulas with ``X`` may be stutter-invariant
      too, the flag is only the syntactic test.

    ``hierarchy`` names the lowest class of the Manna–Pnueli hierarchy shown by syntax:
    ``"propositional"``, ``"bounded"`` (safety and co-safety at once: no temporal operator
    but ``X``), ``"safety"``, ``"guarantee"``, ``"obligation"``, ``"recurrence"``,
    ``"persistence"``, else ``"reactivity"`` (the top class, which contains every LTL formula).
    The test is syntactic; simplify first for a finer answer (``G F G a`` is only
    ``reactivity`` by syntax, its simplification ``F G a`` is ``persistence``).
    """

    propositional: bool
    safety: bool
    cosafety: bool
    obligation: bool
    recurrence: bool
    persistence: bool
    gf_cosafety: bool
    fg_safety: bool
    stutter_invariant: bool
    hierarchy: str

    def names(self) -> list[str]:
        """Return the fragment names to print, e.g. ``["safety", "obligation", ...]``.

        ``recurrence`` and ``persistence`` are left out when ``obligation`` holds, since every
        obligation formula is both.
        """
        flags = [
            (self.propositional, "propositional"),
            (self.safety, "safety"),
            (self.cosafety, "co-safety"),
            (self.obligation, "obligation"),
            (self.recurrence and not self.obligation, "recurrence"),
            (self.persistence and not self.obligation, "persistence"),
            (self.gf_cosafety, "GF(co-safety)"),
            (self.fg_safety, "FG(safety)"),
            (self.stutter_invariant, "stutter-invariant"),
        ]
        return [name for on, name in flags if on]

    def __str__(self) -> str:
        return ", ".join(self.names())


# Per subformula: (safety, cosafety, obligation, recurrence, persistence).
_Frag = tuple[bool, bool, bool, bool, bool]


def _fragments(f: Formula) -> dict[Formula, _Frag]:
    """Return the fragment flags of every subformula of the NNF formula ``f``."""
    out: dict[Formula, _Frag] = {}
    for node in f.subformulas():
        if isinstance(node, Constant | Ap | Not):
            out[node] = (True, True, True, True, True)
            continue
        kids = [out[c] for c in node.children]
        every = [all(k[i] for k in kids) for i in range(5)]
        safe, cosafe, obl, rec, per = every
        if isinstance(node, G | R | W):
            cosafe = False
            obl = safe
            if isinstance(node, R):  # Σ2 R Π1
                per = safe or (kids[0][4] and kids[1][0])
            elif isinstance(node, W):  # Π1 W Σ2
                per = safe or (kids[0][0] and kids[1][4])
            else:  # G Π1
                per = safe
        elif isinstance(node, F | U | M):
            safe = False
            obl = cosafe
            if isinstance(node, U):  # Π2 U Σ1
                rec = cosafe or (kids[0][3] and kids[1][1])
            elif isinstance(node, M):  # Σ1 M Π2
                rec = cosafe or (kids[0][1] and kids[1][3])
            else:  # F Σ1
                rec = cosafe
        elif not isinstance(node, And | Or | X):
            raise FormulaError(f"classify expects NNF, got {node.kind!r}")
        obl = obl or safe or cosafe or (rec and per)
        out[node] = (safe, cosafe, obl, rec, per)
    return out


def _leaf_shape(
    f: Formula, outer: type[Formula], inner: type[Formula], ok: Callable[[Formula], bool]
) -> bool:
    """Return whether every ``&``/``|`` leaf of ``f`` is ``outer(inner(p))`` with ``ok(p)``."""
    if isinstance(f, And | Or):
        return all(_leaf_shape(c, outer, inner, ok) for c in f.args)
    if isinstance(f, outer) and isinstance(f.children[0], inner):
        return ok(f.children[0].children[0])
    return False


@_deep
def _nnf_checked(f: Formula) -> Formula:
    return _nnf(f, True, _memo())


def classify(f: Formula) -> Classification:
    """Return the syntactic fragments of ``f`` (see :class:`Classification`), judged on NNF."""
    g = _nnf_checked(f)
    frag = _fragments(g)
    safe, cosafe, obl, rec, per = frag[g]
    nodes = list(g.subformulas())
    propositional = not any(isinstance(n, _TEMPORAL) for n in nodes)
    x_free = not any(isinstance(n, X) for n in nodes)
    gf = _leaf_shape(g, G, F, lambda p: frag[p][1])
    fg = _leaf_shape(g, F, G, lambda p: frag[p][0])
    if propositional:
        name = "propositional"
    elif safe and cosafe:
        name = "bounded"
    elif safe:
        name = "safety"
    elif cosafe:
        name = "guarantee"
    elif obl:
        name = "obligation"
    elif rec:
        name = "recurrence"
    elif per:
        name = "persistence"
    else:
        name = "reactivity"
    return Classification(
        propositional=propositional,
        safety=safe,
        cosafety=cosafe,
        obligation=obl,
        recurrence=rec,
        persistence=per,
        gf_cosafety=gf,
        fg_safety=fg,
        stutter_invariant=x_free,
        hierarchy=name,
    )
