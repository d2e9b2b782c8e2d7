"""Lasso words for cross-checks: shortest accepting lassos, witnesses, printing."""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence

import numpy as np

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.graphs import sccs, spread
from ltlsynth.automata.language import accepts

Letter = frozenset[str]
#: A lasso word ``prefix · loop^ω`` as two tuples of letters (sets of true AP names).
Lasso = tuple[tuple[Letter, ...], tuple[Letter, ...]]

# ===================================================================== graph algorithms
# A marked graph: nodes 0..n-1, succ[x] = list of (y, marks bitmask, valuation or -1 for ε).
_Graph = list[list[tuple[int, int, int]]]


def _accepting_nodes(succ: _Graph, need: int) -> tuple[list[int], list[int]]:
    """Return (component id per node, ids of accepting components).

    A component accepts when its internal edges read at least one letter and carry every
    mark of ``need``.
    """
    comps = sccs([[y for y, _, _ in edges] for edges in succ])
    comp_of = [0] * len(succ)
    for c, nodes in enumerate(comps):
        for x in nodes:
            comp_of[x] = c
    good = []
    for c, nodes in enumerate(comps):
        seen, letter = 0, False
        for x in nodes:
            for y, m, v in succ[x]:
                if comp_of[y] == c:
                    seen |= m
                    letter = letter or v >= 0
        if letter and seen & need == need:
            good.append(c)
    return comp_of, good


def _can_accept(succ: _Graph, need: int) -> list[bool]:
    """For each node: whether an accepting run starts there."""
    comp_of, good = _accepting_nodes(succ, need)
    goodset = set(good)
    pred: list[list[int]] = [[] for _ in succ]
    for x, edges in enumerate(succ):
        for y, _, _ in edges:
            pred[y].append(x)
    return spread(pred, [comp_of[x] in goodset for x in range(len(succ))])


def _simplest(guard: int) -> int:
    """The valuation of a guard with the fewest true atoms (then the smallest)."""
    return min(G.valuations(guard), key=lambda v: (v.bit_count(), v))


def shortest_accepting_lasso(a: Automaton, max_candidates: int = 64) -> Lasso | None:
    """Return a short accepted lasso word of ``a`` (``None`` when its language is empty).

    Among the loop states of the accepting SCCs nearest the initial states (at most
    ``max_candidates``), pick the one minimising ``|prefix| + |loop|``: prefix by 0-1 BFS
    (jumps cost nothing), loop by BFS over (state, marks seen) inside the SCC, so each loop is
    the shortest through that state.  Letters prefer valuations with fewer true atoms.
    """
    k = a.num_sets
    need = (1 << (k + 1)) - 1  # bit k: the loop has read a letter
    letter_bit = 1 << k
    succ: list[list[tuple[int, int, int, int]]] = [[] for _ in range(a.num_states)]
    for e in a.edges:
        m = letter_bit
        for j in e.marks:
            m |= 1 << j
        succ[e.src].append((e.dst, m, e.guard, 1))
    for s, d in a.jumps:
        succ[s].append((d, 0, 0, 0))
    plain: _Graph = [[(y, m, 0 if c else -1) for y, m, _, c in edges] for edges in succ]
    comp_of, good = _accepting_nodes(plain, need)
    if not good:
        return None
    goodset = set(good)
    # 0-1 BFS from the initial states.
    INF = float("inf")
    dist: list[float] = [INF] * a.num_states
    parent: list[tuple[int, int] | None] = [None] * a.num_states
    dq: deque[int] = deque()
    for q in dict.fromkeys(a.initial):
        dist[q] = 0
        dq.append(q)
    while dq:
        x = dq.popleft()
        for y, _, g, c in succ[x]:
            if dist[x] + c < dist[y]:
                dist[y] = dist[x] + c
                parent[y] = (x, g if c else -1)
                dq.appendleft(y) if c == 0 else dq.append(y)
    cands = sorted(
        (q for q in range(a.num_states) if comp_of[q] in goodset and dist[q] < INF),
        key=lambda q: (dist[q], q),
    )[:max_candidates]
    best: tuple[float, int, list[int]] | None = None
    for s in cands:
        if best is not None and dist[s] >= best[0]:
            break
        loop = _shortest_loop(succ, comp_of, s, need)
        if loop is None:
            continue
        total = dist[s] + len(loop)
        if best is None or total < best[0]:
            best = (total, s, loop)
    if best is None:  # pragma: no cover - an accepting SCC always has such a loop
        return None
    _, s, loop_guards = best
    prefix_guards: list[int] = []
    x = s
    while parent[x] is not None:
        p = parent[x]
        assert p is not None
        if p[1] >= 0:
            prefix_guards.append(p[1])
        x = p[0]
    prefix_guards.reverse()

    def letters(gs: Iterable[int]) -> tuple[Letter, ...]:
        return tuple(G.letter_of(_simplest(g), a.aps) for g in gs)

    return canonical_lasso((letters(prefix_guards), letters(loop_guards)))


def canonical_lasso(word: Lasso) -> Lasso:
    """The shortest way to write the same infinite word: loop reduced to its primitive root,
    then the prefix's tail rolled into the loop while it repeats the loop's end."""
    pre, loop = list(word[0]), list(word[1])
    n = len(loop)
    for d in range(1, n + 1):
        if n % d == 0 and loop == loop[:d] * (n // d):
            loop = loop[:d]
            break
    while pre and pre[-1] == loop[-1]:
        pre.pop()
        loop = [loop[-1], *loop[:-1]]
    return tuple(pre), tuple(loop)


def _shortest_loop(
    succ: list[list[tuple[int, int, int, int]]], comp_of: list[int], s: int, need: int
) -> list[int] | None:
    """Guards of the letter edges of a shortest cycle s -> s inside s's SCC seeing ``need``."""
    c = comp_of[s]
    start = (s, 0)
    dist = {start: 0}
    parent: dict[tuple[int, int], tuple[tuple[int, int], int, int]] = {}
    dq: deque[tuple[int, int]] = deque([start])
    goal = (s, need)
    while dq:
        node = dq.popleft()
        if node == goal:
            break
        x, seen = node
        for y, m, g, cost in succ[x]:
            if comp_of[y] != c:
                continue
            nxt = (y, seen | m)
            nd = dist[node] + cost
            if nd < dist.get(nxt, 1 << 60):
                dist[nxt] = nd
                parent[nxt] = (node, g, cost)
                dq.appendleft(nxt) if cost == 0 else dq.append(nxt)
    if goal not in dist:
        return None
    guards: list[int] = []
    node = goal
    while node != start:
        prev, g, cost = parent[node]
        if cost:
            guards.append(g)
        node = prev
    guards.reverse()
    return guards


# ===================================================================== random lassos
def _random_lasso(aps: Sequence[str], rng: np.random.Generator, max_len: int = 4) -> Lasso:
    k = len(aps)

    def letter() -> Letter:
        v = int(rng.integers(0, 1 << k)) if k else 0
        return G.letter_of(v, aps)

    pre = tuple(letter() for _ in range(int(rng.integers(0, max_len + 1))))
    loop = tuple(letter() for _ in range(int(rng.integers(1, max_len + 1))))
    return pre, loop


def witness_lassos(a: Automaton, limit: int = 200) -> list[Lasso]:
    """Accepted lasso words of ``a``, one through each of its first ``limit`` useful edges.

    For an edge ``q -> r`` with ``q`` reachable and an accepting run from ``r``: a shortest
    word leading to ``q``, the edge's letter, then a short lasso accepted from ``r``.  Checking
    every automaton on the witnesses of every other one exercises each edge, which random
    words can miss (a dropped edge of a nondeterministic automaton often hides from them).
    """
    succ: list[list[tuple[int, int, int]]] = [[] for _ in range(a.num_states)]
    for e in a.edges:
        succ[e.src].append((e.dst, e.guard, 1))
    for src, dst in a.jumps:
        succ[src].append((dst, 0, 0))
    dist: dict[int, int] = {}
    parent: dict[int, tuple[int, int, int]] = {}
    dq: deque[int] = deque()
    for q in dict.fromkeys(a.initial):
        dist[q] = 0
        dq.append(q)
    while dq:
        x = dq.popleft()
        for y, g, c in succ[x]:
            if dist[x] + c < dist.get(y, 1 << 60):
                dist[y] = dist[x] + c
                parent[y] = (x, g, c)
                dq.appendleft(y) if c == 0 else dq.append(y)

    def head(q: int) -> tuple[Letter, ...]:
        guards: list[int] = []
        x = q
        while x in parent:
            x, g, c = parent[x]
            if c:
                guards.append(g)
        return tuple(G.letter_of(_simplest(g), a.aps) for g in reversed(guards))

    tails: dict[int, Lasso | None] = {}

    def tail(r: int) -> Lasso | None:
        if r not in tails:
            tails[r] = shortest_accepting_lasso(a.with_(initial=(r,)))
        return tails[r]

    out: list[Lasso] = []
    for e in sorted(a.edges, key=lambda e: (dist.get(e.src, 1 << 60), e))[:limit]:
        if e.src not in dist:
            break
        t = tail(e.dst)
        if t is None:
            continue
        letter = G.letter_of(_simplest(e.guard), a.aps)
        out.append(((*head(e.src), letter, *t[0]), t[1]))
    return out


def _accepts(a: Automaton, word: Lasso) -> bool:
    return accepts(a, list(word[0]), list(word[1]))


def format_word(word: Lasso, aps: Sequence[str] | None = None) -> str:
    """Print a lasso like ltlcross: ``a & !b; cycle{!a; a & b}`` (``aps`` fixes the atoms)."""
    names = sorted(set().union(*word[0], *word[1])) if aps is None else list(aps)

    def letter(x: Letter) -> str:
        if not names:
            return "1"
        return " & ".join(n if n in x else f"!{n}" for n in names)

    parts = [letter(x) for x in word[0]]
    parts.append("cycle{" + "; ".join(letter(x) for x in word[1]) + "}")
    return "; ".join(parts)
