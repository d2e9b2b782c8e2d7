"""Hypothesis strategies for automata: random generalised Büchi automata and LDBAs.

Built with :func:`hypothesis.strategies.composite` from integers, booleans and lists (no
``SearchStrategy`` subclass), and laid out so that hypothesis shrinks towards small automata:
the state count first (towards 1), then, per state and valuation, "no edge" before an edge,
targets towards state 0, marks towards none, and nondeterministic guards towards a single
valuation.  State 0 is always the initial state.
"""

from __future__ import annotations

from collections.abc import Sequence

from hypothesis import strategies as st

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge

__all__ = ["automata", "ldbas"]

_ACCEPTANCE = ("buchi", "generalised", "all")


def _num_sets(draw: st.DrawFn, acceptance: str, num_sets: int | None) -> int:
    if acceptance not in _ACCEPTANCE:
        raise ValueError(f"acceptance must be one of {_ACCEPTANCE}, not {acceptance!r}")
    if acceptance == "all":
        return 0
    if acceptance == "buchi":
        return 1
    if num_sets is not None:
        if num_sets < 0:
            raise ValueError("num_sets must be >= 0")
        return num_sets
    return draw(st.integers(1, 3))


def _marks(draw: st.DrawFn, k: int) -> frozenset[int]:
    if k == 0:
        return frozenset()
    return frozenset(draw(st.sets(st.integers(0, k - 1), max_size=k)))


def _deterministic_edges(
    draw: st.DrawFn,
    src: int,
    targets: Sequence[int],
    k: int,
    nvals: int,
    complete: bool,
    mark_ok: bool,
) -> list[Edge]:
    """One successor (or none) per valuation; valuations with equal (dst, marks) share an edge."""
    choice: dict[tuple[int, frozenset[int]], int] = {}
    for v in range(nvals):
        if not complete and not draw(st.booleans()):
            continue
        dst = targets[draw(st.integers(0, len(targets) - 1))]
        marks = _marks(draw, k) if mark_ok else frozenset()
        choice[(dst, marks)] = choice.get((dst, marks), 0) | 1 << v
    return [Edge(src, g, dst, marks) for (dst, marks), g in sorted(choice.items())]


@st.composite
def automata(
    draw: st.DrawFn,
    aps: Sequence[str] = ("a", "b"),
    max_states: int = 4,
    acceptance: str = "buchi",
    num_sets: int | None = None,
    deterministic: bool = False,
    complete: bool = False,
) -> Automaton:
    """Return a strategy for transition-based generalised Büchi automata over ``aps``.

    ``acceptance``: ``"buchi"`` (one set), ``"generalised"`` (``num_sets`` sets, or 1..3
    drawn), ``"all"`` (no set: every infinite run accepts).  ``deterministic`` gives at most one
    successor per state and valuation; ``complete`` at least one.  States: 1..``max_states``,
    state 0 initial, every state's outgoing edges drawn independently (unreachable states are
    possible, as in real translator output).
    """
    aps = tuple(aps)
    if max_states < 1:
        raise ValueError("max_states must be >= 1")
    k = _num_sets(draw, acceptance, num_sets)
    n = draw(st.integers(1, max_states))
    nvals = G.num_valuations(len(aps))
    full = G.full(len(aps))
    edges: list[Edge] = []
    targets = list(range(n))
    for q in range(n):
        if deterministic:
            edges += _deterministic_edges(draw, q, targets, k, nvals, complete, True)
            continue
        covered = 0
        for _ in range(draw(st.integers(0, 3))):
            dst = draw(st.integers(0, n - 1))
            guard = draw(st.integers(1, full))
            edges.append(Edge(q, guard, dst, _marks(draw, k)))
            covered |= guard
        if complete and covered != full:
            edges.append(Edge(q, full & ~covered, draw(st.integers(0, n - 1)), _marks(draw, k)))
    return Automaton(
        aps=aps, num_states=n, initial=(0,), edges=tuple(dict.fromkeys(edges)), num_sets=k
    )


@st.composite
def ldbas(
    draw: st.DrawFn,
    aps: Sequence[str] = ("a", "b"),
    max_states: int = 4,
    num_sets: int = 1,
    complete: bool = False,
) -> Automaton:
    """Return a strategy for product-ready LDBAs (Hasanbeig et al., LCNFQ, Def. 3.1).

    States ``0..m-1`` form the initial part ``Q_N`` (``m`` may be 0), the rest the accepting
    part ``Q_D``.  Letter edges are deterministic everywhere; ``Q_N`` moves within ``Q_N`` or
    into ``Q_D``, ``Q_D`` is closed; only ``Q_D`` edges carry marks; the nondeterminism is in
    the jumps (ε-edges from ``Q_N`` into ``Q_D``).  So every draw satisfies
    :meth:`Automaton.is_product_ready` by construction.
    """
    aps = tuple(aps)
    if max_states < 1:
        raise ValueError("max_states must be >= 1")
    if num_sets < 0:
        raise ValueError("num_sets must be >= 0")
    # The two part sizes are drawn independently so that each shrinks on its own.
    m = draw(st.integers(0, max_states - 1))
    n = m + draw(st.integers(1, max_states - m))
    nvals = G.num_valuations(len(aps))
    q_d = list(range(m, n))
    edges: list[Edge] = []
    jumps: list[tuple[int, int]] = []
    for q in range(n):
        if q < m:
            edges += _deterministic_edges(draw, q, list(range(n)), 0, nvals, complete, False)
            for _ in range(draw(st.integers(0, 2))):
                jumps.append((q, q_d[draw(st.integers(0, len(q_d) - 1))]))
        else:
            edges += _deterministic_edges(draw, q, q_d, num_sets, nvals, complete, True)
    return Automaton(
        aps=aps,
        num_states=n,
        initial=(0,),
        edges=tuple(edges),
        num_sets=num_sets,
        jumps=tuple(dict.fromkeys(jumps)),
        accepting_part=frozenset(q_d),
    )
