"""Shrink a formula on which a translator fails (ltlcross's ``--grind``)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    Ap,
    Binary,
    F,
    Formula,
    M,
    Or,
    R,
    U,
    Unary,
    W,
    _NAry,
)
from ltlsynth.ltl.formula import G as Glob


# ===================================================================== grind
def mutations(f: Formula) -> list[Formula]:
    """Smaller variants of ``f``, smallest first (in the spirit of Spot's ltlgrind).

    Each is a proper subformula of ``f``, or replaces one subformula by one of its children,
    drops an operand of ``&``/``|``, weakens ``a U b`` to ``F b`` (``a R b``/``a W b`` to
    ``G b``/``G a | b``...), replaces an atom by another one of ``f``, or a subformula by
    ``true``/``false``.
    """
    atoms = sorted(f.aps())
    out: dict[Formula, None] = {}

    def variants(x: Formula) -> Iterable[Formula]:
        yield from x.children
        if isinstance(x, _NAry) and len(x.args) > 2:
            for i in range(len(x.args)):
                yield type(x)(*(x.args[:i] + x.args[i + 1 :]))
        if isinstance(x, U):
            yield F(x.right)
        if isinstance(x, M):
            yield F(x.left)
        if isinstance(x, R):
            yield Glob(x.right)
        if isinstance(x, W):
            yield Or(Glob(x.left), x.right)
        if isinstance(x, Ap):
            for n in atoms:
                if n < x.name:
                    yield Ap(n)
        if x not in (TRUE, FALSE):
            yield TRUE
            yield FALSE

    def rebuild(x: Formula) -> Iterable[Formula]:
        yield from variants(x)
        if isinstance(x, Unary):
            for c in rebuild(x.arg):
                yield type(x)(c)
        elif isinstance(x, Binary):
            for c in rebuild(x.left):
                yield type(x)(c, x.right)
            for c in rebuild(x.right):
                yield type(x)(x.left, c)
        elif isinstance(x, _NAry):
            for i, arg in enumerate(x.args):
                for c in rebuild(arg):
                    yield type(x)(*x.args[:i], c, *x.args[i + 1 :])

    for g in [*f.subformulas(), *rebuild(f)]:
        if g != f:
            out.setdefault(g, None)
    return sorted(out, key=lambda g: (g.size(), len(g.aps()), str(g)))


def grind(f: Formula, is_bogus: Callable[[Formula], bool], max_steps: int = 200) -> Formula:
    """Shrink a failing formula: repeatedly move to the smallest failing mutation.

    ``is_bogus`` re-runs the checks on a candidate; at most ``max_steps`` candidates are tried.
    """
    current, tried = f, {f}
    steps = 0
    improved = True
    while improved and steps < max_steps:
        improved = False
        for g in mutations(current):
            if g in tried or (g.size() >= current.size() and len(g.aps()) >= len(current.aps())):
                continue
            tried.add(g)
            steps += 1
            if is_bogus(g):
                current, improved = g, True
                break
            if steps >= max_steps:
                break
    return current
