"""Smart constructors for NNF formulas, and the normalisation built on them.

Each constructor builds its operator with language-preserving simplifications applied on the
spot (constant folding, ``F F a = F a``, ``F (a U b) = F b``, ``G (a & b) = G a & G b``, ``X``
of a prefix-invariant formula is the formula itself, ``F (a & G F b) = F a & G F b`` ...;
Babiak et al., TACAS'12, Sec. 3).  :func:`normalise` applies them bottom-up to the negation
normal form.  This module is the bottom of the translation: the tableau
(:mod:`ltlsynth.automata.tableau`) and af (:mod:`ltlsynth.automata.af`) build on it, the LDBA
constructions (:mod:`ltlsynth.automata.ldba`) on those, and :mod:`ltlsynth.automata.translate`
on all of them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from ltlsynth.errors import FormulaError
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Constant,
    F,
    Formula,
    G,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
)
from ltlsynth.ltl.rewrite import NnfBuilders, nnf, rebuild

__all__ = [
    "and_",
    "eventually",
    "globally",
    "is_cosafety",
    "is_fg",
    "is_gf",
    "is_safety",
    "neg_literal",
    "next_",
    "normalise",
    "or_",
    "release",
    "sort_key",
    "strong_release",
    "suspendable",
    "until",
    "weak_until",
]

_STR: dict[Formula, str] = {}


def sort_key(f: Formula) -> str:
    """``str(f)``, memoised (printing is the slow part of sorting formulas)."""
    r = _STR.get(f)
    if r is None:
        if len(_STR) > 1 << 16:
            _STR.clear()
        r = _STR[f] = str(f)
    return r


def _junction(op: type[And] | type[Or], args: Iterable[Formula]) -> Formula:
    """Build a simplified ``op`` of ``args`` (flattened, deduplicated, constants folded).

    ``p`` together with its negation (for a literal ``p``) folds to the absorbing constant.
    """
    unit, absorbing = (TRUE, FALSE) if op is And else (FALSE, TRUE)
    out: list[Formula] = []
    seen: set[Formula] = set()
    for a in args:
        parts = a.args if isinstance(a, op) else (a,)
        for p in parts:
            if p is unit:
                continue
            if p is absorbing:
                return absorbing
            if p in seen:
                continue
            if neg_literal(p) in seen:
                return absorbing
            seen.add(p)
            out.append(p)
    return op(*out)


def and_(args: Iterable[Formula]) -> Formula:
    """Build the conjunction of ``args``, simplified (see :func:`_junction`)."""
    # G a & G b = G (a & b) is not applied: separate G obligations share states better.
    return _junction(And, args)


def or_(args: Iterable[Formula]) -> Formula:
    """Build the disjunction of ``args``, simplified (see :func:`_junction`)."""
    return _junction(Or, args)


def neg_literal(f: Formula) -> Formula | None:
    """The negation of a literal ``f`` (``None`` when ``f`` is not a literal)."""
    if isinstance(f, Ap):
        return Not(f)
    if isinstance(f, Not) and isinstance(f.arg, Ap):
        return f.arg
    return None


def is_gf(f: Formula) -> bool:
    """Whether ``f`` is ``G F ψ``."""
    return isinstance(f, G) and isinstance(f.arg, F)


def is_fg(f: Formula) -> bool:
    """Whether ``f`` is ``F G ψ``."""
    return isinstance(f, F) and isinstance(f.arg, G)


def suspendable(f: Formula) -> bool:
    """Whether ``f`` is insensitive to finite prefixes, syntactically (``GF a``, ``FG a``, ...)."""
    if is_gf(f) or is_fg(f):
        return True
    if isinstance(f, And | Or):
        return all(suspendable(a) for a in f.args)
    return False


def next_(a: Formula) -> Formula:
    """Build ``X a``; ``X`` of a constant or a prefix-invariant formula is the formula."""
    if isinstance(a, Constant) or suspendable(a):
        return a
    return X(a)


def eventually(a: Formula) -> Formula:
    """Build ``F a``, simplified (``F F a = F a``, ``F (a U b) = F b``, ...)."""
    if isinstance(a, (Constant, F)) or suspendable(a):
        return a
    if isinstance(a, U):
        return eventually(a.right)
    if isinstance(a, M):
        return eventually(and_((a.left, a.right)))
    if isinstance(a, X):
        return next_(eventually(a.arg))
    if isinstance(a, G) and isinstance(a.arg, F):
        return a
    if isinstance(a, Or):
        # F distributes over |; keep the disjunction inside unless parts are suspendable.
        sus = [b for b in a.args if suspendable(b)]
        if sus:
            rest = [b for b in a.args if not suspendable(b)]
            return or_([*sus, eventually(or_(rest))])
    if isinstance(a, And):
        sus = [b for b in a.args if suspendable(b)]
        if sus:
            rest = [b for b in a.args if not suspendable(b)]
            return and_([*sus, eventually(and_(rest))])
    return F(a)


def globally(a: Formula) -> Formula:
    """Build ``G a``, simplified (``G G a = G a``, ``G (a & b) = G a & G b``, ...)."""
    if isinstance(a, (Constant, G)) or suspendable(a):
        return a
    if isinstance(a, R):
        return globally(a.right)
    if isinstance(a, W):
        return globally(or_((a.left, a.right)))
    if isinstance(a, X):
        return next_(globally(a.arg))
    if isinstance(a, F) and isinstance(a.arg, G):
        return a
    if isinstance(a, And):
        return and_(globally(b) for b in a.args)
    if isinstance(a, Or):
        sus = [b for b in a.args if suspendable(b)]
        if sus:
            rest = [b for b in a.args if not suspendable(b)]
            return or_([*sus, globally(or_(rest))])
    return G(a)


def until(a: Formula, b: Formula) -> Formula:
    """Build ``a U b``, simplified (``a U F b = F b``, ``true U b = F b``, ...)."""
    if isinstance(b, Constant) or a is FALSE or a == b:
        return b
    if a is TRUE:
        return eventually(b)
    if suspendable(b):
        return b
    if isinstance(b, F) and a != b:
        return b  # a U F b = F b
    return U(a, b)


def release(a: Formula, b: Formula) -> Formula:
    """Build ``a R b``, simplified (``a R G b = G b``, ``false R b = G b``, ...)."""
    if isinstance(b, Constant) or a is TRUE or a == b:
        return b
    if a is FALSE:
        return globally(b)
    if suspendable(b):
        return b
    if isinstance(b, G):
        return b  # a R G b = G b
    return R(a, b)


def weak_until(a: Formula, b: Formula) -> Formula:
    """Build ``a W b``, simplified (``a W false = G a``, ...)."""
    if a is TRUE or b is TRUE:
        return TRUE
    if a is FALSE or a == b:
        return b
    if b is FALSE:
        return globally(a)
    if suspendable(a):
        return or_((a, b))
    return W(a, b)


def strong_release(a: Formula, b: Formula) -> Formula:
    """Build ``a M b``, simplified (``a M true = F a``, ...)."""
    if a is FALSE or b is FALSE:
        return FALSE
    if a is TRUE or a == b:
        return b
    if b is TRUE:
        return eventually(a)
    if suspendable(b):
        return and_((eventually(a), b))
    return M(a, b)


_BUILD: dict[type[Formula], Callable[[Formula, Formula], Formula]] = {
    U: until,
    R: release,
    W: weak_until,
    M: strong_release,
}


def normalise(f: Formula) -> Formula:
    """Return an equivalent formula in negation normal form, lightly simplified.

    The result uses only constants, literals, ``& | X F G U R W M``.  The rewrites are
    language-preserving identities (constant folding, ``F F a = F a``, ``F (a U b) = F b``,
    ``G (a & b) = G a & G b``, ``X`` of a suspendable formula such as ``G F a`` is the formula
    itself, ``F (a & G F b) = F a & G F b`` ...; Babiak et al., TACAS'12, Sec. 3), applied
    bottom-up to :func:`ltlsynth.ltl.rewrite.nnf` of ``f``.
    """
    if not isinstance(f, Formula):
        raise FormulaError(f"translate() takes a Formula or a string, not {type(f).__name__}")

    ops = NnfBuilders(and_, or_, next_, eventually, globally, _BUILD)
    return rebuild(nnf(f), ops, "translate")


def is_safety(f: Formula) -> bool:
    """Whether the NNF formula ``f`` is syntactically safe (no ``U``, ``F``, ``M``)."""
    return not any(isinstance(s, U | F | M) for s in f.subformulas())


def is_cosafety(f: Formula) -> bool:
    """Whether the NNF formula ``f`` is syntactically co-safe (no ``R``, ``G``, ``W``)."""
    return not any(isinstance(s, R | G | W) for s in f.subformulas())
