"""Acceptance-shape transformations: degeneralisation, state-based acceptance, one-set normal form.

All three keep the language and determinism (every new state is a pair of an old state and a
bit of bookkeeping, and each old edge yields one new edge per pair), and keep an LDBA's
partition: the bookkeeping only changes inside the accepting part, whose edges are the only
marked ones.  :func:`lift_aps` only widens the alphabet (the new APs are unconstrained), as the
products and language checks need when two automata have different APs.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable
from typing import Any

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge

__all__ = [
    "at_least_one_set",
    "degeneralise",
    "eliminate_jumps",
    "jump_closure",
    "jump_copies",
    "lift_aps",
    "to_state_based",
]


def lift_aps(a: Automaton, aps: tuple[str, ...]) -> Automaton:
    """Re-express ``a`` over ``aps``, a superset of its APs (``a`` itself when they are equal).

    Each guard is widened by :func:`ltlsynth.automata.guards.lift`: the new APs are free.
    """
    if a.aps == aps:
        return a
    return a.with_(
        aps=aps,
        edges=tuple(Edge(e.src, G.lift(e.guard, a.aps, aps), e.dst, e.marks) for e in a.edges),
    )


def jump_closure(a: Automaton, q: int) -> list[int]:
    """The states reachable from ``q`` by one or more jumps, in increasing order."""
    seen: set[int] = set()
    stack = list(a.jumps_from[q])
    while stack:
        d = stack.pop()
        if d not in seen:
            seen.add(d)
            stack.extend(a.jumps_from[d])
    return sorted(seen)


def jump_copies(a: Automaton) -> list[Edge]:
    """The letter edges that stand for "jump, then read a letter", one per closure edge.

    ``q --g--> d'`` for every state ``d`` in the jump closure of ``q`` and edge
    ``d --g / M--> d'``.  When ``a`` is limit-deterministic by its own partition the copies
    carry no marks: a copy leads from the initial part into the accepting part, which no
    edge leaves, so a run takes at most one and its marks cannot matter; otherwise a copy
    keeps ``M`` (it may lie on a cycle).  Either way the language is unchanged.
    """
    bare = bool(a.jumps) and a.is_limit_deterministic()
    out: list[Edge] = []
    for q in range(a.num_states):
        for d in jump_closure(a, q):
            out.extend(Edge(q, e.guard, e.dst, frozenset() if bare else e.marks) for e in a.out[d])
    return out


def eliminate_jumps(a: Automaton) -> Automaton:
    """The same language without ε-jumps: :func:`jump_copies` added, jumps and partition gone.

    The result is an ordinary (nondeterministic) generalised Büchi automaton.
    """
    if not a.jumps:
        return a.with_(accepting_part=None)
    return a.with_(edges=a.edges + tuple(jump_copies(a)), jumps=(), accepting_part=None)


def at_least_one_set(aut: Automaton) -> Automaton:
    """Turn ``num_sets == 0`` (every infinite run accepts) into one set carried by every edge.

    For an LDBA only the accepting part's edges are marked; the LDBA constructions never leave
    an infinite run inside the initial part when there are no sets, so this is exact.
    """
    if aut.num_sets > 0:
        return aut
    acc = aut.accepting_part
    edges = tuple(
        Edge(e.src, e.guard, e.dst, frozenset({0})) if acc is None or e.src in acc else e
        for e in aut.edges
    )
    return aut.with_(edges=edges, num_sets=1)


class _Pairs:
    """Numbering of ``(old state, bookkeeping)`` pairs in discovery order, with a worklist."""

    def __init__(self) -> None:
        self.index: dict[tuple[int, Hashable], int] = {}
        self.order: list[tuple[int, Any]] = []
        self.queue: deque[tuple[int, Any]] = deque()

    def node(self, q: int, extra: Hashable) -> int:
        key = (q, extra)
        x = self.index.get(key)
        if x is None:
            x = self.index[key] = len(self.order)
            self.order.append(key)
            self.queue.append(key)
        return x


def _split(
    aut: Automaton,
    pairs: _Pairs,
    init: tuple[int, ...],
    edges: list[Edge],
    jumps: list[tuple[int, int]],
    name: Callable[[str, Any], str],
    **changes: Any,
) -> Automaton:
    """The automaton on ``pairs``: the LDBA partition and state names follow the old states."""
    acc_part = aut.accepting_part
    return aut.with_(
        num_states=len(pairs.order),
        initial=init,
        edges=tuple(edges),
        jumps=tuple(jumps),
        accepting_part=None
        if acc_part is None
        else frozenset(i for i, (q, _) in enumerate(pairs.order) if q in acc_part),
        state_names=None
        if aut.state_names is None
        else tuple(name(aut.state_names[q], x) for q, x in pairs.order),
        **changes,
    )


def degeneralise(aut: Automaton) -> Automaton:
    """Turn ``Inf(0)&...&Inf(k-1)`` into one set with a level counter (k > 1).

    State ``(q, l)`` waits for set ``l``; an edge advances the level past every consecutive
    set it carries, and an edge that completes the round carries set 0 and restarts at level 0
    (skipping again the sets it carries).  Jumps keep the level; the initial part, having no
    marks, stays at level 0.
    """
    k = aut.num_sets
    if k <= 1:
        return aut
    pairs = _Pairs()
    init = tuple(pairs.node(q, 0) for q in dict.fromkeys(aut.initial))
    edges: list[Edge] = []
    jumps: list[tuple[int, int]] = []
    out, jf = aut.out, aut.jumps_from
    while pairs.queue:
        q, lvl = pairs.queue.popleft()
        src = pairs.index[(q, lvl)]
        for e in out[q]:
            nl, acc = lvl, False
            while nl < k and nl in e.marks:
                nl += 1
            if nl == k:
                acc, nl = True, 0
                while nl < k - 1 and nl in e.marks:
                    nl += 1
            edges.append(
                Edge(src, e.guard, pairs.node(e.dst, nl), frozenset({0}) if acc else frozenset())
            )
        for d in jf[q]:
            jumps.append((src, pairs.node(d, lvl)))
    return _split(aut, pairs, init, edges, jumps, lambda n, lvl: f"{n} [{lvl}]", num_sets=1)


def to_state_based(aut: Automaton) -> Automaton:
    """Make acceptance state-based: split each state by the marks of its incoming edge.

    State ``(q, M)`` is ``q`` entered by an edge with marks ``M``; every edge leaving it carries
    ``M``, so an infinite run visits each set infinitely often in both automata alike.  The
    initial states and jump targets are entered with no marks.
    """
    if aut.state_based:
        return aut
    pairs = _Pairs()
    empty: frozenset[int] = frozenset()
    init = tuple(pairs.node(q, empty) for q in dict.fromkeys(aut.initial))
    edges: list[Edge] = []
    jumps: list[tuple[int, int]] = []
    out, jf = aut.out, aut.jumps_from
    while pairs.queue:
        q, m = pairs.queue.popleft()
        src = pairs.index[(q, m)]
        for e in out[q]:
            edges.append(Edge(src, e.guard, pairs.node(e.dst, e.marks), m))
        for d in jf[q]:
            jumps.append((src, pairs.node(d, empty)))

    def name(n: str, m: frozenset[int]) -> str:
        return n + (" {" + ",".join(map(str, sorted(m))) + "}" if m else "")

    return _split(aut, pairs, init, edges, jumps, name, state_based=True)
