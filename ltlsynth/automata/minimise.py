"""Shrink automata without changing their language or their limit-determinism.

:func:`minimise` chains the steps, each language-preserving on its own:

1. :func:`trim`: drop states that are unreachable (over letter edges and jumps) or *dead* — a
   state is alive iff it reaches an SCC whose internal letter edges carry every acceptance set
   (the Couvreur-style SCC criterion for generalised Büchi non-emptiness);
2. :func:`strip_transient`: remove the marks of edges between SCCs (a run takes such an edge at
   most once, so its marks never matter; kept for state-based automata so that the
   state-based shape survives);
3. :func:`drop_redundant_sets`: remove acceptance set ``i`` when another set ``j`` is carried
   by a subset of ``i``'s edges inside SCCs (then ``Inf(j)`` implies ``Inf(i)``, so ``i`` adds
   nothing); fewer sets also mean a simpler accepting frontier for the product's reward;
4. :func:`merge_bisimilar`: quotient by the coarsest bisimulation that respects marks, jumps
   and the LDBA partition (signature-based partition refinement, as in Moore's algorithm: a
   state's signature maps each (successor block, marks) to the union of its guards).  On a
   deterministic part this is Moore minimisation with marks on transitions; merging never
   mixes the initial and the accepting part, and the quotient of a deterministic part is
   deterministic, so an LDBA stays product-ready.
"""

from __future__ import annotations

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.graphs import accepting_sccs, scc_ids, sccs, spread

# The graph algorithms moved to :mod:`ltlsynth.automata.graphs`; these names stay importable
# from here for existing callers.

__all__ = [
    "accepting_sccs",
    "drop_redundant_sets",
    "merge_bisimilar",
    "minimise",
    "scc_ids",
    "sccs",
    "spread",
    "strip_transient",
    "trim",
]


def _restrict(aut: Automaton, keep: list[bool]) -> Automaton:
    """The sub-automaton on the kept states, renumbered in increasing order."""
    new: dict[int, int] = {}
    for q in range(aut.num_states):
        if keep[q]:
            new[q] = len(new)
    edges = tuple(
        Edge(new[e.src], e.guard, new[e.dst], e.marks)
        for e in aut.edges
        if e.src in new and e.dst in new
    )
    jumps = tuple((new[s], new[d]) for s, d in aut.jumps if s in new and d in new)
    acc = (
        None
        if aut.accepting_part is None
        else frozenset(new[q] for q in aut.accepting_part if q in new)
    )
    names = (
        None
        if aut.state_names is None
        else tuple(aut.state_names[q] for q in range(aut.num_states) if q in new)
    )
    return aut.with_(
        num_states=len(new),
        initial=tuple(new[q] for q in aut.initial if q in new),
        edges=edges,
        jumps=jumps,
        accepting_part=acc,
        state_names=names,
    )


def trim(aut: Automaton) -> Automaton:
    """Drop unreachable and dead states (and the edges and jumps touching them)."""
    n = aut.num_states
    succ: list[list[int]] = [[] for _ in range(n)]
    pred: list[list[int]] = [[] for _ in range(n)]
    for e in aut.edges:
        succ[e.src].append(e.dst)
        pred[e.dst].append(e.src)
    for s, d in aut.jumps:
        succ[s].append(d)
        pred[d].append(s)
    init = set(aut.initial)
    reach = spread(succ, [q in init for q in range(n)])
    comp, acc = accepting_sccs(aut)
    alive = spread(pred, [comp[q] in acc for q in range(n)])
    keep = [reach[q] and alive[q] for q in range(n)]
    if all(keep):
        return aut
    return _restrict(aut, keep)


def strip_transient(aut: Automaton) -> Automaton:
    """Remove marks that no accepting run can use (no effect on state-based automata).

    Those are the marks of edges between SCCs (taken at most once) and of edges inside SCCs
    that are not accepting (no run that stays there accepts).
    """
    if aut.state_based:
        return aut
    comp, acc = accepting_sccs(aut)
    changed = False
    edges = []
    for e in aut.edges:
        if e.marks and (comp[e.src] != comp[e.dst] or comp[e.src] not in acc):
            e = Edge(e.src, e.guard, e.dst)
            changed = True
        edges.append(e)
    return aut.with_(edges=tuple(edges)) if changed else aut


def drop_redundant_sets(aut: Automaton) -> Automaton:
    """Drop acceptance sets implied by others and renumber the rest (at least one is kept).

    Only edges inside an SCC matter for ``Inf``: the infinite part of a run stays in one SCC
    and uses its internal edges.  If, on those edges, set ``j`` occurs only where set ``i``
    does, every run that sees ``j`` infinitely often sees ``i`` too.  Of two sets on exactly
    the same edges the one with the smaller index stays.
    """
    k = aut.num_sets
    if k <= 1:
        return aut
    comp = scc_ids(aut.num_states, [(e.src, e.dst) for e in aut.edges])
    carried: list[set[int]] = [set() for _ in range(k)]
    for idx, e in enumerate(aut.edges):
        if comp[e.src] == comp[e.dst]:
            for m in e.marks:
                carried[m].add(idx)
    # Keep the minimal sets of the order "fewer edges, then smaller index"; every dropped set
    # lies above a kept one by a chain of inclusions, so the kept ones imply it.
    keep = [
        i
        for i in range(k)
        if not any(
            carried[j] < carried[i] or (carried[j] == carried[i] and j < i)
            for j in range(k)
            if j != i
        )
    ]
    if len(keep) == k:
        return aut
    new_index = {old: new for new, old in enumerate(keep)}
    edges = tuple(
        Edge(e.src, e.guard, e.dst, frozenset(new_index[m] for m in e.marks if m in new_index))
        for e in aut.edges
    )
    return aut.with_(edges=edges, num_sets=len(keep))


def merge_bisimilar(aut: Automaton) -> Automaton:
    """Quotient by the coarsest mark-respecting bisimulation (see the module docstring)."""
    n = aut.num_states
    if n <= 1:
        return _merge_parallel(aut)
    acc = aut.accepting_part or frozenset()
    block = [1 if q in acc else 0 for q in range(n)]
    out = aut.out
    jumps = aut.jumps_from
    marks_key = [tuple(sorted(e.marks)) for e in aut.edges]
    eidx = {id(e): i for i, e in enumerate(aut.edges)}
    count = len(set(block))
    while True:
        sigs: dict[tuple[object, ...], int] = {}
        new = [0] * n
        for q in range(n):
            agg: dict[tuple[int, tuple[int, ...]], int] = {}
            for e in out[q]:
                key = (block[e.dst], marks_key[eidx[id(e)]])
                agg[key] = agg.get(key, 0) | e.guard
            sig = (
                block[q],
                tuple(sorted(agg.items())),
                tuple(sorted({block[d] for d in jumps[q]})),
            )
            b = sigs.get(sig)
            if b is None:
                b = sigs[sig] = len(sigs)
            new[q] = b
        block = new
        if len(sigs) == count:
            break
        count = len(sigs)
    if count == n:
        return _merge_parallel(aut)
    rep: dict[int, int] = {}
    for q in range(n):
        rep.setdefault(block[q], q)
    agg2: dict[tuple[int, int, tuple[int, ...]], int] = {}
    for b, q in rep.items():
        for e in out[q]:
            k3 = (b, block[e.dst], marks_key[eidx[id(e)]])
            agg2[k3] = agg2.get(k3, 0) | e.guard
    edges = tuple(Edge(s, g, d, frozenset(m)) for (s, d, m), g in sorted(agg2.items()))
    jset = sorted({(block[s], block[d]) for s, d in aut.jumps})
    names = (
        None if aut.state_names is None else tuple(aut.state_names[rep[b]] for b in range(count))
    )
    return aut.with_(
        num_states=count,
        initial=tuple(dict.fromkeys(block[q] for q in aut.initial)),
        edges=edges,
        jumps=tuple(jset),
        accepting_part=None if aut.accepting_part is None else frozenset(block[q] for q in acc),
        state_names=names,
    )


def _merge_parallel(aut: Automaton) -> Automaton:
    """Merge edges with the same source, destination and marks into one (guards united)."""
    agg: dict[tuple[int, int, tuple[int, ...]], int] = {}
    for e in aut.edges:
        key = (e.src, e.dst, tuple(sorted(e.marks)))
        agg[key] = agg.get(key, 0) | e.guard
    if len(agg) == len(aut.edges):
        return aut
    edges = tuple(Edge(s, g, d, frozenset(m)) for (s, d, m), g in sorted(agg.items()))
    return aut.with_(edges=edges)


def minimise(aut: Automaton) -> Automaton:
    """Trim, strip transient marks and merge bisimilar states (see the module docstring)."""
    a = trim(aut)
    a = strip_transient(a)
    a = drop_redundant_sets(a)
    a = merge_bisimilar(a)
    return trim(a)
