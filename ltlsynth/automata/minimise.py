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
   deterministic, so an LDBA stays product-ready;
5. for an LDBA, :func:`reduce_by_simulation`: merge states of the deterministic accepting
   part that directly simulate each other, and drop jumps to a state that another jump target
   of the same source simulates (language and good-for-MDPs property kept, pathwise).
"""

from __future__ import annotations

from collections.abc import Sequence

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.graphs import accepting_sccs, scc_ids, sccs, spread

# The graph algorithms moved to :mod:`ltlsynth.automata.graphs`; these names stay importable
# from here for existing callers.

__all__ = [
    "SIMULATION_MAX_CELLS",
    "SIMULATION_MAX_STATES",
    "accepting_sccs",
    "direct_simulation",
    "drop_redundant_sets",
    "merge_bisimilar",
    "minimise",
    "reduce_by_simulation",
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


#: :func:`reduce_by_simulation` skips accepting parts larger than this (its cost is quadratic).
SIMULATION_MAX_STATES = 400


#: :func:`direct_simulation` gives up (returns the identity) past this many pair-letter cells.
SIMULATION_MAX_CELLS = 2_000_000


def _letter_classes(guards: set[int], full: int) -> list[int]:
    """Partition the valuations into the classes no guard distinguishes."""
    parts = [full]
    for g in sorted(guards):
        nxt = []
        for c in parts:
            a = c & g
            if a and a != c:
                nxt += [a, c & ~g]
            else:
                nxt.append(c)
        parts = nxt
    return parts


def direct_simulation(aut: Automaton, states: Sequence[int]) -> dict[int, set[int]]:
    """Direct simulation on a deterministic, edge-closed set of states: ``q -> {p ≥ q}``.

    ``p`` directly simulates ``q`` when for every edge ``q --σ/M--> q'`` there is an edge
    ``p --σ/M'--> p'`` with ``M' ⊇ M`` and ``p'`` simulating ``q'`` (Dill, Hu, Wong-Toi,
    CAV'91; Etessami, Wilke, Schuller, SIAM J. Comput. 2005, for Büchi automata; with marks on
    transitions the condition is on the edges' marks).  ``states`` must be closed under edges
    and deterministic, so each letter enables at most one edge per state: the relation is the
    greatest fixed point of ``R(q, p) ⇐ ∀σ: q's σ-edge exists ⇒ p's does, with more marks,
    and R(q', p')``, refined from all pairs with numpy over the letter classes the guards
    induce (a boolean matrix per sweep).  On such states, if ``p`` simulates ``q`` then on
    every word the run from ``p`` exists whenever the run from ``q`` does and carries at least
    its marks at every step, so it accepts whenever that one does.  Past
    :data:`SIMULATION_MAX_CELLS` (pairs, or edges, × letter classes) only the identity is
    returned (a valid, if useless, simulation), to bound the time.
    """
    import numpy as np

    n = len(states)
    idx = {q: i for i, q in enumerate(states)}
    out = aut.out
    guards = {e.guard for q in states for e in out[q]}
    classes = _letter_classes(guards, (1 << (1 << aut.num_aps)) - 1)
    num_edges = sum(len(out[q]) for q in states)
    if max(n * n, num_edges) * len(classes) > SIMULATION_MAX_CELLS:
        return {q: {q} for q in states}
    succ = np.full((n, len(classes)), -1, dtype=np.int64)
    marks = np.zeros((n, len(classes)), dtype=np.int64)
    for q in states:
        for e in out[q]:
            m = 0
            for i in e.marks:
                m |= 1 << i
            for c, cl in enumerate(classes):
                if cl & e.guard:
                    succ[idx[q], c] = idx[e.dst]
                    marks[idx[q], c] = m
    rel = np.ones((n, n), dtype=bool)
    for c in range(len(classes)):
        has = succ[:, c] >= 0
        more = (marks[:, c][:, None] & ~marks[:, c][None, :]) == 0
        rel &= ~has[:, None] | (has[None, :] & more)
    while True:
        before = rel.copy()
        for c in range(len(classes)):
            s = succ[:, c]
            rows, cols = np.flatnonzero(s >= 0), np.flatnonzero(s >= 0)
            if rows.size:
                cell = np.ix_(rows, cols)
                rel[cell] &= rel[np.ix_(s[rows], s[cols])]
        if np.array_equal(before, rel):
            break
    return {q: {states[int(j)] for j in np.flatnonzero(rel[idx[q]])} for q in states}


def reduce_by_simulation(aut: Automaton) -> Automaton:
    """Shrink an LDBA by direct simulation on its deterministic accepting part.

    Two steps, both by :func:`direct_simulation` on the accepting part ``Q_D``:

    1. states of ``Q_D`` that simulate each other are merged: every edge and jump into such a
       state goes to the smallest of its class instead; likewise an initial-part state that
       may jump to a universal state of ``Q_D`` (a self-loop on every letter with every
       mark) is replaced by that state, since it accepts every continuation;
    2. a jump ``s ⇒ d`` is dropped when ``s`` also jumps to some ``d'`` (not equivalent to
       ``d``) that simulates ``d``.

    Both keep the language and the good-for-MDPs property, pathwise: after a jump the run is
    fixed by the word (``Q_D`` is deterministic), and on every word the run from the
    simulating state accepts whenever the run from the simulated one does.  So a scheduler of
    MDP × LDBA that would enter ``d`` (or a merged-away state) can enter its representative at
    the same moment instead and accepts on every path where it did; hence the maximal
    acceptance probability does not drop, and it cannot rise because the language does not
    grow (every run of the result is a run of ``aut`` up to simulation-equivalent states).
    Automata without a partition, with a nondeterministic ``Q_D`` or with ``Q_D`` larger than
    :data:`SIMULATION_MAX_STATES` come back unchanged.
    """
    part = aut.accepting_part
    if part is None or (not aut.jumps and len(part) < 2):
        return aut
    acc = sorted(part)
    if len(acc) > SIMULATION_MAX_STATES or not aut.is_limit_deterministic():
        return aut
    sim = direct_simulation(aut, acc)
    rep = {q: min(p for p in sim[q] if q in sim[p]) for q in acc}
    # A universal state of Q_D (a self-loop on every letter with every mark) accepts every
    # continuation, so an initial-part state that may jump there loses nothing by being it.
    full = (1 << (1 << aut.num_aps)) - 1
    allm = frozenset(range(aut.num_sets))
    universal = {
        e.src for e in aut.edges if e.src == e.dst and e.guard == full and e.marks >= allm
    } & part
    if universal:
        for q in range(aut.num_states):
            if q not in part:
                hit = sorted(set(aut.jumps_from[q]) & universal)
                if hit:
                    rep[q] = rep[hit[0]]
    jumps: list[tuple[int, int]] = []
    for src in range(aut.num_states):
        if rep.get(src, src) != src and src not in part:
            continue  # merged into a universal state: its jumps are not needed
        targets = sorted({rep[d] for d in aut.jumps_from[src]})
        for d in targets:
            if not any(d2 != d and d2 in sim[d] for d2 in targets):
                jumps.append((src, d))
    edges = tuple(
        Edge(e.src, e.guard, rep.get(e.dst, e.dst), e.marks) if e.dst in rep else e
        for e in aut.edges
    )
    initial = tuple(dict.fromkeys(rep.get(q, q) for q in aut.initial))
    if edges == aut.edges and set(jumps) == set(aut.jumps) and initial == aut.initial:
        return aut
    return aut.with_(edges=edges, jumps=tuple(jumps), initial=initial)


def minimise(aut: Automaton) -> Automaton:
    """Trim, strip transient marks, merge bisimilar states and reduce an LDBA by simulation.

    See the module docstring; :func:`reduce_by_simulation` runs on LDBAs only (a partition is
    given), after which the other steps run once more if it changed anything.
    """
    a = trim(aut)
    a = strip_transient(a)
    a = drop_redundant_sets(a)
    a = merge_bisimilar(a)
    a = trim(a)
    if a.accepting_part is not None:
        b = reduce_by_simulation(a)
        if b is not a:
            a = trim(b)
            a = strip_transient(a)
            a = merge_bisimilar(a)
            a = trim(a)
    return a
