"""Acceptance-shape transformations: degeneralisation, state-based acceptance, one-set normal form.

All three keep the language and determinism (every new state is a pair of an old state and a
bit of bookkeeping, and each old edge yields one new edge per pair), and keep an LDBA's
partition: the bookkeeping only changes inside the accepting part, whose edges are the only
marked ones.  :func:`lift_aps` only widens the alphabet (the new APs are unconstrained), as the
products and language checks need when two automata have different APs.
"""

from __future__ import annotations

from collections import deque

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge

__all__ = ["at_least_one_set", "degeneralise", "lift_aps", "to_state_based"]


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
    index: dict[tuple[int, int], int] = {}
    order: list[tuple[int, int]] = []
    queue: deque[tuple[int, int]] = deque()

    def node(q: int, lvl: int) -> int:
        key = (q, lvl)
        x = index.get(key)
        if x is None:
            x = index[key] = len(order)
            order.append(key)
            queue.append(key)
        return x

    init = tuple(node(q, 0) for q in dict.fromkeys(aut.initial))
    edges: list[Edge] = []
    jumps: list[tuple[int, int]] = []
    out, jf = aut.out, aut.jumps_from
    while queue:
        q, lvl = queue.popleft()
        src = index[(q, lvl)]
        for e in out[q]:
            nl, acc = lvl, False
            while nl < k and nl in e.marks:
                nl += 1
            if nl == k:
                acc, nl = True, 0
                while nl < k - 1 and nl in e.marks:
                    nl += 1
            edges.append(
                Edge(src, e.guard, node(e.dst, nl), frozenset({0}) if acc else frozenset())
            )
        for d in jf[q]:
            jumps.append((src, node(d, lvl)))
    acc_part = aut.accepting_part
    return aut.with_(
        num_states=len(order),
        initial=init,
        edges=tuple(edges),
        jumps=tuple(jumps),
        num_sets=1,
        accepting_part=None
        if acc_part is None
        else frozenset(i for i, (q, _) in enumerate(order) if q in acc_part),
        state_names=None
        if aut.state_names is None
        else tuple(f"{aut.state_names[q]} [{lvl}]" for q, lvl in order),
    )


def to_state_based(aut: Automaton) -> Automaton:
    """Make acceptance state-based: split each state by the marks of its incoming edge.

    State ``(q, M)`` is ``q`` entered by an edge with marks ``M``; every edge leaving it carries
    ``M``, so an infinite run visits each set infinitely often in both automata alike.  The
    initial states and jump targets are entered with no marks.
    """
    if aut.state_based:
        return aut
    index: dict[tuple[int, frozenset[int]], int] = {}
    order: list[tuple[int, frozenset[int]]] = []
    queue: deque[tuple[int, frozenset[int]]] = deque()
    empty: frozenset[int] = frozenset()

    def node(q: int, m: frozenset[int]) -> int:
        key = (q, m)
        x = index.get(key)
        if x is None:
            x = index[key] = len(order)
            order.append(key)
            queue.append(key)
        return x

    init = tuple(node(q, empty) for q in dict.fromkeys(aut.initial))
    edges: list[Edge] = []
    jumps: list[tuple[int, int]] = []
    out, jf = aut.out, aut.jumps_from
    while queue:
        q, m = queue.popleft()
        src = index[(q, m)]
        for e in out[q]:
            edges.append(Edge(src, e.guard, node(e.dst, e.marks), m))
        for d in jf[q]:
            jumps.append((src, node(d, empty)))
    acc_part = aut.accepting_part
    return aut.with_(
        num_states=len(order),
        initial=init,
        edges=tuple(edges),
        jumps=tuple(jumps),
        state_based=True,
        accepting_part=None
        if acc_part is None
        else frozenset(i for i, (q, _) in enumerate(order) if q in acc_part),
        state_names=None
        if aut.state_names is None
        else tuple(
            aut.state_names[q] + (" {" + ",".join(map(str, sorted(m))) + "}" if m else "")
            for q, m in order
        ),
    )
