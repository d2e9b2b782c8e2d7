"""Assertions for property tests of automata: fail with a small counterexample lasso.

``assert_equivalent(a, b)`` and ``assert_accepts(a, formula)`` raise :class:`AssertionError`
whose message shows the shortest separating lasso word found, so a failing hypothesis test
reports a readable witness.  The search first enumerates every lasso up to a small total
length (so short witnesses are exactly the shortest), then falls back on
:func:`ltlsynth.automata.compare.find_counterexample` (exact when the automaton on the
right of an inclusion is deterministic, a subset-construction search otherwise) and shrinks
its word greedily while it still separates.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.compare import find_counterexample
from ltlsynth.automata.language import accepts
from ltlsynth.crosscheck import format_word
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.semantics import holds

__all__ = ["assert_accepts", "assert_equivalent", "minimal_separating_lasso"]

Letter = frozenset[str]
Lasso = tuple[tuple[Letter, ...], tuple[Letter, ...]]


def _short_lassos(aps: Sequence[str], budget: int) -> list[Lasso]:
    letters = [G.letter_of(v, aps) for v in range(G.num_valuations(len(aps)))]
    out: list[Lasso] = []
    total = 1
    while True:
        batch = []
        for loop_len in range(1, total + 1):
            pre_len = total - loop_len
            for pre in itertools.product(letters, repeat=pre_len):
                for loop in itertools.product(letters, repeat=loop_len):
                    batch.append((tuple(pre), tuple(loop)))
        if len(out) + len(batch) > budget:
            return out
        out += batch
        total += 1


def _shrink(word: Lasso, bad: Callable[[Lasso], bool]) -> Lasso:
    """Greedily drop letters and true atoms while ``bad`` still holds."""
    changed = True
    while changed:
        changed = False
        pre, loop = word
        cands: list[Lasso] = []
        if pre:
            cands.append(((), loop))
        cands += [(pre[:i] + pre[i + 1 :], loop) for i in range(len(pre))]
        cands += [(pre, loop[:i] + loop[i + 1 :]) for i in range(len(loop)) if len(loop) > 1]
        for i, x in enumerate(pre):
            for p in sorted(x):
                cands.append(((*pre[:i], x - {p}, *pre[i + 1 :]), loop))
        for i, x in enumerate(loop):
            for p in sorted(x):
                cands.append((pre, (*loop[:i], x - {p}, *loop[i + 1 :])))
        for c in cands:
            if bad(c):
                word, changed = c, True
                break
    return word


def minimal_separating_lasso(
    bad: Callable[[Lasso], bool],
    aps: Sequence[str],
    fallback: Callable[[], Lasso | None],
    budget: int = 400,
) -> Lasso | None:
    """The shortest lasso (up to ``budget`` enumerated) with ``bad``, else a shrunk fallback."""
    for w in _short_lassos(tuple(aps), budget):
        if bad(w):
            return w
    found = fallback()
    return None if found is None else _shrink(found, bad)


def _show(w: Lasso, aps: Sequence[str]) -> str:
    return format_word(w, aps)


def assert_equivalent(a: Automaton, b: Automaton, *, samples: int = 200) -> None:
    """Fail unless ``a`` and ``b`` accept the same words (see the module docstring)."""

    def bad(w: Lasso) -> bool:
        return accepts(a, *w) != accepts(b, *w)

    def fallback() -> Lasso | None:
        ce = find_counterexample(a, b, samples=samples)
        return None if ce is None else (tuple(ce.prefix), tuple(ce.loop))

    aps = tuple(dict.fromkeys(a.aps + b.aps))
    w = minimal_separating_lasso(bad, aps, fallback)
    if w is not None:
        first = "accepts" if accepts(a, *w) else "rejects"
        second = "rejects" if first == "accepts" else "accepts"
        raise AssertionError(
            f"automata differ on the lasso {_show(w, aps)}: the first {first} it, "
            f"the second {second} it"
        )


def assert_accepts(a: Automaton, formula: Formula, *, samples: int = 200) -> None:
    """Fail unless ``a`` accepts exactly the words on which ``formula`` holds."""

    def bad(w: Lasso) -> bool:
        return accepts(a, *w) != holds(formula, *w)

    def fallback() -> Lasso | None:
        ce = find_counterexample(a, formula, samples=samples)
        return None if ce is None else (tuple(ce.prefix), tuple(ce.loop))

    aps = tuple(dict.fromkeys(tuple(sorted(formula.aps())) + a.aps))
    w = minimal_separating_lasso(bad, aps, fallback)
    if w is not None:
        if accepts(a, *w):
            what = f"accepts {_show(w, aps)}, on which {formula} does not hold"
        else:
            what = f"rejects {_show(w, aps)}, on which {formula} holds"
        raise AssertionError(f"the automaton {what}")
