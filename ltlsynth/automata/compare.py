"""Compare an automaton's language with a formula's or another automaton's, ltlcross-style.

Against a formula the checks translate it (and its negation) with
:func:`ltlsynth.automata.translate.translate`, which is why they live above the translator and
not in :mod:`ltlsynth.automata.language`, whose primitives (products, emptiness, the exact and
sampled differences) the translator itself uses.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.language import (
    Counterexample,
    LanguageCheck,
    Word,
    _difference,
    accepts,
    find_accepting_lasso,
    product,
)
from ltlsynth.automata.translate import translate
from ltlsynth.errors import AutomatonError
from ltlsynth.ltl.formula import Formula, Not
from ltlsynth.ltl.semantics import holds

__all__ = ["check_inclusion", "check_language", "equivalent", "find_counterexample"]


def _holds(formula: Formula, w: tuple[Word, Word]) -> bool | None:
    return bool(holds(formula, *w))


def check_language(
    a: Automaton,
    target: Automaton | Formula,
    *,
    samples: int = 200,
    max_nodes: int = 20_000,
    seed: int = 0,
) -> LanguageCheck:
    """Compare the language of ``a`` with a formula or another automaton, ltlcross-style.

    Against a formula φ (translated by :func:`ltlsynth.automata.translate.translate` to a
    TGBA ``P`` for φ and ``N`` for ¬φ):

    * ``L(a) ⊆ L(φ)`` is decided exactly: ``a ⊗ N`` must be empty (Spot's ltlcross test
      ``P_i ⊗ N_j = ∅``); its lasso is the counterexample.
    * ``L(φ) ⊆ L(a)`` needs the complement of ``a``, which is exact in two cases:

      - ``a`` deterministic: complete it; its run rejects iff ``Fin(0) | ... | Fin(k)``, so
        ``P ⊗ ¬a`` is checked for ``Inf(P's sets) & Fin(j)`` per ``j``;
      - ``a`` letter-deterministic with jumps, no jump on a cycle (every product-ready LDBA):
        an NCSB-style complement (:func:`_difference_jumps`), while its product with ``P``
        stays below ``max_nodes`` states.

      Otherwise (nondeterministic letter edges, e.g. a TGBA, or a product too large) this
      direction is *sampled*: the product of ``P`` with the subset construction of ``a``
      finds every prefix after which ``a`` has no run left and supplies candidate lassos
      through its nodes, plus random accepted lassos of ``P`` (``samples`` in all, each
      checked with :func:`accepts`); then ``samples // 2`` uniformly random lasso words are
      compared with the semantics.

    ``exact`` in the result says whether both directions were decided (relative to the
    translations of φ and ¬φ).  Every counterexample is verified with the lasso semantics
    (:func:`ltlsynth.ltl.semantics.holds`), so a wrong translation of φ or ¬φ cannot raise a
    false alarm (a word a product found but the semantics refutes is dropped).  Between two
    automata, ``L(x) ⊆ L(y)`` is decided by the same three methods, chosen by the shape of
    ``y``, in both directions.
    """
    rng = random.Random(seed)
    if isinstance(target, Formula):
        return _check_formula(a, target, samples=samples, max_nodes=max_nodes, rng=rng)
    if not isinstance(target, Automaton):
        raise AutomatonError(
            f"can compare an automaton with a formula or an automaton, not {type(target).__name__}"
        )
    exact = True
    methods = []
    for x, y, side in ((a, target, "first"), (target, a, "second")):
        w, ex, how = _difference(x, y, samples=samples, max_nodes=max_nodes, rng=rng)
        exact = exact and ex
        methods.append(f"L({side}) ⊆ L(other): {how}")
        if w is not None and accepts(x, *w) and not accepts(y, *w):
            cex = Counterexample(
                w[0],
                w[1],
                side,
                f"the {side} automaton accepts {_show(w)}, the other one rejects it",
                exact=ex,
            )
            return LanguageCheck(cex, exact, "; ".join(methods))
    return LanguageCheck(None, exact, "; ".join(methods))


def _check_formula(
    a: Automaton, phi: Formula, *, samples: int, max_nodes: int, rng: random.Random
) -> LanguageCheck:
    neg = translate(Not(phi), kind="tgba")
    methods = ["L(A) ⊆ L(φ): exact (A ⊗ A_¬φ)"]
    w = find_accepting_lasso(product(a, neg))
    if w is not None and _holds(phi, w) is not True and accepts(a, *w):
        msg = f"the automaton accepts {_show(w)}, which violates {phi}"
        return LanguageCheck(Counterexample(w[0], w[1], "automaton", msg), False, methods[0])
    pos = translate(phi, kind="tgba")
    w, exact, how = _difference(pos, a, samples=samples, max_nodes=max_nodes, rng=rng)
    methods.append(f"L(φ) ⊆ L(A): {how}")
    if w is not None and _holds(phi, w) is not False and not accepts(a, *w):
        msg = f"{_show(w)} satisfies {phi}, the automaton rejects it"
        cex = Counterexample(w[0], w[1], "formula", msg, exact=exact)
        return LanguageCheck(cex, exact, "; ".join(methods))
    if not exact:
        # Uniformly random lasso words against the semantics, in both directions.
        aps = sorted(phi.aps() | set(a.aps))
        for _ in range(samples // 2):
            u = tuple(_random_letter(aps, rng) for _ in range(rng.randrange(5)))
            v = tuple(_random_letter(aps, rng) for _ in range(1 + rng.randrange(4)))
            truth = _holds(phi, (u, v))
            if truth is not None and accepts(a, u, v) != truth:
                msg = (
                    f"{_show((u, v))} satisfies {phi}, the automaton rejects it"
                    if truth
                    else f"the automaton accepts {_show((u, v))}, which violates {phi}"
                )
                side = "formula" if truth else "automaton"
                cex = Counterexample(u, v, side, msg, exact=False)
                return LanguageCheck(cex, exact, "; ".join(methods))
        methods.append("random lasso words against the lasso semantics")
    return LanguageCheck(None, exact, "; ".join(methods))


def check_inclusion(
    a: Automaton,
    target: Automaton | Formula,
    *,
    samples: int = 200,
    max_nodes: int = 20_000,
    seed: int = 0,
) -> LanguageCheck:
    """Check ``L(a) ⊆ L(target)`` (one direction of :func:`check_language`).

    Against a formula φ it is exact: ``a ⊗ A_¬φ`` must be empty (every word found is
    re-checked with the lasso semantics).  Against an automaton ``y`` it is exact when ``y``
    is deterministic or letter-deterministic with acyclic jumps (every product-ready LDBA),
    else sampled; ``exact`` in the result says which.  The counterexample is a word ``a``
    accepts and the target rejects (``accepted_by`` is ``"automaton"`` / ``"first"``).
    """
    if isinstance(target, Formula):
        how = "L(A) ⊆ L(φ): exact (A ⊗ A_¬φ)"
        w = find_accepting_lasso(product(a, translate(Not(target), kind="tgba")))
        if w is not None and _holds(target, w) is not True and accepts(a, *w):
            msg = f"the automaton accepts {_show(w)}, which violates {target}"
            return LanguageCheck(Counterexample(w[0], w[1], "automaton", msg), True, how)
        return LanguageCheck(None, True, how)
    if not isinstance(target, Automaton):
        raise AutomatonError(
            f"can compare an automaton with a formula or an automaton, not {type(target).__name__}"
        )
    rng = random.Random(seed)
    w, exact, how = _difference(a, target, samples=samples, max_nodes=max_nodes, rng=rng)
    method = f"L(first) ⊆ L(second): {how}"
    if w is not None and accepts(a, *w) and not accepts(target, *w):
        msg = f"the first automaton accepts {_show(w)}, the second one rejects it"
        return LanguageCheck(Counterexample(w[0], w[1], "first", msg, exact=exact), exact, method)
    return LanguageCheck(None, exact, method)


def _random_letter(aps: Sequence[str], rng: random.Random) -> frozenset[str]:
    return frozenset(p for p in aps if rng.random() < 0.5)


def _show(w: tuple[Word, Word]) -> str:
    def letter(x: frozenset[str]) -> str:
        return "{" + ",".join(sorted(x)) + "}"

    pre = " ".join(letter(x) for x in w[0])
    loop = " ".join(letter(x) for x in w[1])
    return f"{pre} ({loop})^ω" if pre else f"({loop})^ω"


def find_counterexample(
    a: Automaton, target: Automaton | Formula, *, samples: int = 200, seed: int = 0
) -> Counterexample | None:
    """Return a lasso word on which ``a`` and ``target`` disagree, or ``None``.

    See :func:`check_language` for which inclusions are decided exactly and which are
    sampled; a returned word always really separates the two.
    """
    return check_language(a, target, samples=samples, seed=seed).counterexample


def equivalent(
    a: Automaton, b: Automaton | Formula, *, strict: bool = False, samples: int = 200
) -> bool:
    """Whether ``a`` and ``b`` have the same language (no counterexample was found).

    With ``strict=True`` a comparison that could only be sampled raises
    :class:`AutomatonError` instead of answering.
    """
    result = check_language(a, b, samples=samples)
    if strict and result.counterexample is None and not result.exact:
        raise AutomatonError(f"equivalence could only be sampled ({result.method})")
    return result.counterexample is None
