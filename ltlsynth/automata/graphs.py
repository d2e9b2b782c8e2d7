"""Graph algorithms on automata, in one place: SCCs, reachability, accepting SCCs.

Used by minimisation (:mod:`ltlsynth.automata.minimise`), the LDBA constructions, the
language checks (:mod:`ltlsynth.automata.language`) and the cross-checker.  Graphs are plain
successor lists ``succ[x]`` over nodes ``0..n-1``; everything is iterative, so long paths do
not hit Python's recursion limit.  Written by hand rather than through networkx because the
automata code calls them in inner loops on small graphs, where building a networkx graph costs
more than the algorithm.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ltlsynth.automata.automaton import Automaton

__all__ = ["accepting_sccs", "reachable", "scc_ids", "sccs", "spread"]


def sccs(succ: Sequence[Sequence[int]], roots: Iterable[int] | None = None) -> list[list[int]]:
    """Return the SCCs of the graph ``succ`` reachable from ``roots`` (iterative Tarjan).

    ``succ[x]`` lists the successors of node ``x`` (nodes are ``0..len(succ)-1``); ``roots``
    defaults to every node.  Components come in the order Tarjan closes them (sinks first),
    each listing its nodes in the order they leave the stack; iterative so that long paths do
    not overflow Python's recursion limit (Tarjan, SIAM J. Comput. 1972).
    """
    n = len(succ)
    index = [-1] * n
    low = [0] * n
    on = [False] * n
    stack: list[int] = []
    out: list[list[int]] = []
    counter = 0
    for root in range(n) if roots is None else roots:
        if index[root] >= 0:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on[root] = True
        # each frame resumes its node's successor iterator where it left off
        work = [(root, iter(succ[root]))]
        while work:
            x, it = work[-1]
            for y in it:
                if index[y] < 0:
                    index[y] = low[y] = counter
                    counter += 1
                    stack.append(y)
                    on[y] = True
                    work.append((y, iter(succ[y])))
                    break
                if on[y] and index[y] < low[x]:
                    low[x] = index[y]
            else:
                work.pop()
                if work:
                    p = work[-1][0]
                    if low[x] < low[p]:
                        low[p] = low[x]
                if low[x] == index[x]:
                    comp = []
                    while True:
                        y = stack.pop()
                        on[y] = False
                        comp.append(y)
                        if y == x:
                            break
                    out.append(comp)
    return out


def spread(succ: Sequence[Sequence[int]], marked: Sequence[bool]) -> list[bool]:
    """Return which nodes are reachable in ``succ`` from a ``marked`` node (those included).

    With predecessor lists for ``succ`` this marks the nodes that can reach a marked node.
    """
    out = list(marked)
    stack = [x for x, m in enumerate(out) if m]
    while stack:
        x = stack.pop()
        for y in succ[x]:
            if not out[y]:
                out[y] = True
                stack.append(y)
    return out


def scc_ids(n: int, pairs: Sequence[tuple[int, int]]) -> list[int]:
    """Number the SCCs of the graph ``0..n-1`` with the given edges (iterative Tarjan).

    Components are numbered in the order Tarjan closes them (sinks first).
    """
    succ: list[list[int]] = [[] for _ in range(n)]
    for s, d in pairs:
        succ[s].append(d)
    comp = [-1] * n
    for c, nodes in enumerate(sccs(succ)):
        for x in nodes:
            comp[x] = c
    return comp


def accepting_sccs(aut: Automaton) -> tuple[list[int], set[int]]:
    """Return the SCC number of each state (letter edges only) and the accepting SCCs."""
    comp = scc_ids(aut.num_states, [(e.src, e.dst) for e in aut.edges])
    need = (1 << aut.num_sets) - 1
    seen: dict[int, int] = {}
    for e in aut.edges:
        c = comp[e.src]
        if c == comp[e.dst]:
            m = 0
            for i in e.marks:
                m |= 1 << i
            seen[c] = seen.get(c, 0) | m
    return comp, {c for c, m in seen.items() if m == need}


def reachable(succ: Sequence[Sequence[int]], roots: Iterable[int]) -> list[int]:
    """Return the nodes reachable from ``roots`` (included), in breadth-first order."""
    seen = dict.fromkeys(roots)
    queue = deque(seen)
    while queue:
        x = queue.popleft()
        for y in succ[x]:
            if y not in seen:
                seen[y] = None
                queue.append(y)
    return list(seen)
