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
   deterministic part this is Moore minimisation with marks on transitions; the quotient of
   a deterministic part is deterministic, so an LDBA stays product-ready.  Where the
   automaton (or an LDBA's accepting part) is *weak* — every SCC accepting on all its edges
   or rejecting — the marks are first replaced by Löding's colours (:func:`weak_colours`),
   which makes the quotient of a deterministic weak automaton minimal; only a deterministic
   LDBA without jumps may then merge across its partition (see the function);
5. for an LDBA, :func:`reduce_by_simulation`: merge states of the deterministic accepting
   part that directly simulate each other, and drop jumps to a state that another jump target
   of the same source simulates (language and good-for-MDPs property kept, pathwise); then
   :func:`ltlsynth.automata.simulation.reduce_by_delayed_simulation`, the same with delayed
   simulation (Etessami, Wilke, Schuller 2005), whose quotient unites the members' marks;
6. for an LDBA, :func:`ltlsynth.automata.simulation.prune_postponable_jumps` (drop a jump
   when a later jump of the initial part's run covers every word it accepts) and
   :func:`ltlsynth.automata.simulation.share_jumps` (give initial-part states with the same
   letter edges each other's jumps, where inclusion allows, so that they merge); each is kept
   only when the result, merged again, has fewer states;
7. for a transition-based LDBA, :func:`ltlsynth.automata.simulation.widen_jump_targets`:
   where a source jumps to ``d1`` and ``d2``, copy ``d1``'s marks onto ``d2``'s run so that
   ``L(d1) ⊆ L(d2)`` and drop the jump to ``d1``, when a check shows that every entry into
   the widened states still accepts only its source's language (kept only when it saves
   states).

Step 4 runs twice, once with the marks of edges between SCCs stripped and once with every
set on them (:func:`fill_transient`), and keeps the smaller quotient: those marks never
decide acceptance, and which choice lets more states merge depends on the automaton.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from typing import TYPE_CHECKING, Any

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.graphs import accepting_sccs, scc_ids, sccs, spread
from ltlsynth.automata.simulation import (
    BITSET_MAX_CELLS,
    direct_simulation_bits,
    letter_classes_of,
    prune_postponable_jumps,
    reduce_by_delayed_simulation,
    share_jumps,
    widen_jump_targets,
)

# The graph algorithms moved to :mod:`ltlsynth.automata.graphs`; these names stay importable
# from here for existing callers.

__all__ = [
    "SIMULATION_MAX_CELLS",
    "SIMULATION_MAX_STATES",
    "accepting_sccs",
    "direct_simulation",
    "drop_redundant_sets",
    "fill_transient",
    "merge_bisimilar",
    "minimise",
    "reduce_by_simulation",
    "scc_ids",
    "sccs",
    "spread",
    "strip_transient",
    "trim",
    "weak_colours",
    "without_shared_jumps",
]

if TYPE_CHECKING:
    pass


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


def fill_transient(aut: Automaton) -> Automaton:
    """Put every acceptance set on the edges between SCCs (no effect on state-based automata).

    The dual of :func:`strip_transient`: a run takes an edge between SCCs at most once, so
    its marks never decide acceptance, and any choice keeps the language and every run's
    verdict (hence the good-for-MDPs property).  "All marks" lets a state whose transient
    edges go where another state's internal, fully marked edges go be merged with it; which
    of the two choices merges more depends on the automaton, so :func:`minimise` tries both.
    Marks put on edges of the initial part of an LDBA this way are taken off again by
    :func:`strip_transient` after the quotient (a quotient cycle through such an edge would
    stand for an original run taking a transient edge infinitely often, so the edges stay
    transient in the quotient).
    """
    if aut.state_based or aut.num_sets == 0:
        return aut
    comp = scc_ids(aut.num_states, [(e.src, e.dst) for e in aut.edges])
    allm = frozenset(range(aut.num_sets))
    changed = False
    edges = []
    for e in aut.edges:
        if comp[e.src] != comp[e.dst] and e.marks != allm:
            e = Edge(e.src, e.guard, e.dst, allm)
            changed = True
        edges.append(e)
    return aut.with_(edges=tuple(edges)) if changed else aut


def _merge_best(aut: Automaton) -> Automaton:
    """Quotient with transient marks stripped and filled; keep the smaller (stripped) result.

    Both are quotients of automata that differ from ``aut`` only in the marks of edges
    between SCCs (:func:`strip_transient`, :func:`fill_transient`), so both keep the
    language and each run's verdict.  Ties go to the stripped one.
    """
    stripped = merge_bisimilar(strip_transient(aut))
    filled_in = fill_transient(aut)
    if filled_in is aut and strip_transient(aut) is aut:
        return stripped
    filled = merge_bisimilar(filled_in)
    if filled.num_states < stripped.num_states:
        return strip_transient(trim(filled))
    return stripped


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


def weak_colours(aut: Automaton, states: Sequence[int]) -> dict[int, int] | None:
    """Colour an edge-closed weak region so that the colour's parity decides acceptance.

    The region (closed under letter edges) is *weak* when each of its SCCs is either
    accepting with every internal edge carrying every set, or rejecting (some set missing
    from all its internal edges); then a run that ends in the region accepts iff its last SCC
    is accepting.  Colours follow Löding's normal form for deterministic weak automata
    (Löding, "Efficient minimization of deterministic weak ω-automata", IPL 79(3), 2001):
    SCCs are coloured sinks first, an SCC with a cycle gets the largest colour of its
    parity (even = accepting) not above its successors' colours, a transient state the least
    of its successors' colours; a state missing some letter counts a rejecting sink among
    its successors (as the completed automaton would have), so colours never drop along an
    edge, every run's colour becomes constant, and that colour's parity is its verdict.  In
    this form language-equivalent states of a deterministic weak automaton get the same
    colour, and Moore refinement from the colours yields the minimal automaton (Löding,
    Thm. 2).  Returns ``None`` when the region is not weak.
    """
    inside = set(states)
    idx = {q: i for i, q in enumerate(states)}
    out = aut.out
    succ = [[idx[e.dst] for e in out[q]] for q in states]
    if any(e.dst not in inside for q in states for e in out[q]):
        raise ValueError("weak_colours needs a region closed under letter edges")
    comps = sccs(succ)  # sinks first
    comp = [0] * len(states)
    for c, nodes in enumerate(comps):
        for x in nodes:
            comp[x] = c
    need = frozenset(range(aut.num_sets))
    full = (1 << (1 << aut.num_aps)) - 1
    top = 2 * len(comps) + 2  # even, above every colour given
    colour: list[int] = [0] * len(states)
    for c, nodes in enumerate(comps):
        cyclic = len(nodes) > 1 or any(d == nodes[0] for d in succ[nodes[0]])
        bound = top
        union: set[int] = set()
        all_full = True
        for x in nodes:
            q = states[x]
            seen = 0
            for e in out[q]:
                seen |= e.guard
                y = idx[e.dst]
                if comp[y] != c:
                    bound = min(bound, colour[y])
                else:
                    union |= e.marks
                    all_full = all_full and e.marks >= need
            if seen != full:
                bound = min(bound, top - 1)  # the missing letters lead to a rejecting sink
        if not cyclic:
            col = bound
        else:
            accepting = union >= need
            if accepting and not all_full:
                return None  # acceptance inside this SCC depends on the cycle: not weak
            col = bound if (bound % 2 == 0) == accepting else bound - 1
        for x in nodes:
            colour[x] = col
    return {q: colour[i] for i, q in enumerate(states)}


def _weak_region(aut: Automaton) -> list[int]:
    """The states whose marks :func:`merge_bisimilar` may replace by colours (if weak).

    For an LDBA that is deterministic without jumps, or an automaton without partition, all
    states; for other LDBAs the accepting part (closed under edges, holding every mark).
    """
    if aut.accepting_part is None or (not aut.jumps and aut.is_deterministic()):
        return list(range(aut.num_states))
    return sorted(aut.accepting_part)


def merge_bisimilar(aut: Automaton) -> Automaton:
    """Quotient by the coarsest mark-respecting bisimulation (see the module docstring).

    Where the automaton (or an LDBA's accepting part) is weak (:func:`weak_colours`), marks
    there are replaced by Löding colours before refining: states are split by colour instead
    of by the marks of their edges, and the quotient's edges from an even-coloured state
    carry every set.  A run of the quotient has the colours of the runs it stands for, so it
    accepts exactly when they do (the colour it settles on is that of its last SCC, whose
    parity is its verdict); for a deterministic weak automaton this is Löding's
    minimisation, exact.  For an LDBA with jumps the partition is kept (no class mixes the
    two parts).  A deterministic LDBA without jumps is coloured as a whole and its classes
    may mix the parts: a class is in the accepting part when a member is (so that part is
    closed under edges and no larger than before; the constructions that combine LDBAs copy
    accepting parts).  A class of initial-part members only carries no marks, and needs
    none: a run stays in it forever only if the original run stays among its members,
    which lie in rejecting SCCs or are transient.
    """
    n = aut.num_states
    if n <= 1:
        return _merge_parallel(aut)
    region = _weak_region(aut)
    colours = weak_colours(aut, region)
    acc = aut.accepting_part or frozenset()
    # A deterministic LDBA without jumps is weak as a whole: its classes may mix the two
    # parts (see the docstring); otherwise the partition is never crossed.
    whole = colours is not None and aut.accepting_part is not None and len(region) == n
    if colours is not None and whole:
        block = [colours[q] for q in range(n)]
    elif colours is not None:
        block = [
            2 * (colours[q] + 1) + int(q in acc) if q in colours else int(q in acc)
            for q in range(n)
        ]
    else:
        block = [int(q in acc) for q in range(n)]
    # Per state: (destination, marks id, guard), parallel edges united once.
    mark_ids: dict[frozenset[int], int] = {}
    succ: list[list[tuple[int, int, int]]] = []
    for q in range(n):
        agg0: dict[tuple[int, int], int] = {}
        for e in aut.out[q]:
            m = frozenset() if colours is not None and q in colours else e.marks
            mid = mark_ids.setdefault(m, len(mark_ids))
            agg0[e.dst, mid] = agg0.get((e.dst, mid), 0) | e.guard
        succ.append([(d, mid, g) for (d, mid), g in agg0.items()])
    jumps = aut.jumps_from
    count = len(set(block))
    while True:
        sigs: dict[tuple[object, ...], int] = {}
        new = [0] * n
        for q in range(n):
            agg: dict[tuple[int, int], int] = {}
            for d, mid, g in succ[q]:
                key = (block[d], mid)
                agg[key] = agg.get(key, 0) | g
            jq = jumps[q]
            sig = (
                block[q],
                tuple(sorted(agg.items())),
                tuple(sorted({block[d] for d in jq})) if jq else (),
            )
            b = sigs.get(sig)
            if b is None:
                b = sigs[sig] = len(sigs)
            new[q] = b
        block = new
        if len(sigs) == count:
            break
        count = len(sigs)
    if count == n and colours is None:
        return _merge_parallel(aut)
    rep: dict[int, int] = {}
    for q in range(n):
        rep.setdefault(block[q], q)
    allm = frozenset(range(aut.num_sets))
    part = None if aut.accepting_part is None else frozenset(block[q] for q in acc)
    agg2: dict[tuple[int, int, frozenset[int]], int] = {}
    for b, q in rep.items():
        for e in aut.out[q]:
            if colours is not None and q in colours:
                # A class of initial-part states only is cyclic only where its members are
                # (in a rejecting SCC: they carry no marks), so an even one is transient:
                # leaving it unmarked keeps the LDBA shape.
                even = colours[q] % 2 == 0 and (part is None or b in part)
                m = allm if even else frozenset()
            else:
                m = e.marks
            k3 = (b, block[e.dst], m)
            agg2[k3] = agg2.get(k3, 0) | e.guard
    edges = tuple(
        Edge(s, g, d, m)
        for (s, d, m), g in sorted(agg2.items(), key=lambda x: (x[0][0], x[0][1], sorted(x[0][2])))
    )
    jset = sorted({(block[s], block[d]) for s, d in aut.jumps})
    names = (
        None if aut.state_names is None else tuple(aut.state_names[rep[b]] for b in range(count))
    )
    return aut.with_(
        num_states=count,
        initial=tuple(dict.fromkeys(block[q] for q in aut.initial)),
        edges=edges,
        jumps=tuple(jset),
        accepting_part=part,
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
    n = len(states)
    idx = {q: i for i, q in enumerate(states)}
    out = aut.out
    classes = letter_classes_of(aut, states)
    num_edges = sum(len(out[q]) for q in states)
    if max(n * n, num_edges) * len(classes) > SIMULATION_MAX_CELLS:
        return {q: {q} for q in states}
    if n * n * len(classes) <= BITSET_MAX_CELLS:
        return direct_simulation_bits(aut, states, classes)
    import numpy as np  # deferred: `ltlsynth translate` starts without numpy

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
    has = succ >= 0
    # One vectorised sweep per iteration over pairs × classes; missing successors point at
    # a sentinel row/column n.
    sx = np.where(has, succ, n)[:, None, :]
    sy = np.where(has, succ, n)[None, :, :]
    hx, hy = has[:, None, :], has[None, :, :]
    more = (marks[:, None, :] & ~marks[None, :, :]) == 0
    rel = np.all(~hx | (hy & more), axis=2)
    pad = np.zeros((n + 1, n + 1), dtype=bool)
    while True:
        pad[:n, :n] = rel
        new = rel & np.all(~hx | pad[sx, sy], axis=2)
        if np.array_equal(new, rel):
            break
        rel = new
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


#: How many times :func:`minimise` kept shared jumps or widened targets (in this process; a
#: hint for :func:`ltlsynth.automata.translate.translate`, which reads it around a build).
shared_jumps_kept = [0]

#: Whether :func:`minimise` shares jumps and widens targets (see :func:`without_shared_jumps`).
_SHARING: ContextVar[bool] = ContextVar("ltlsynth_share_jumps", default=True)


@contextmanager
def without_shared_jumps() -> Iterator[None]:
    """Make :func:`minimise` skip steps 6's sharing and 7 (jumps shared, targets widened).

    Both pay on transition-based LDBAs, but the state-based conversion of the result can be
    larger than that of the LDBA without them (on Owl's table sharing made 20 state-based
    LDBAs larger, 474 -> 528 states in all; widening copies marks onto some of a state's
    edges, which the conversion may have to split), so ``translate(acceptance="state")``
    converts both and keeps the smaller.
    """
    token = _SHARING.set(False)
    try:
        yield
    finally:
        _SHARING.reset(token)


def sharing_on() -> bool:
    """Whether :func:`minimise` shares jumps and widens targets (:func:`without_shared_jumps`)."""
    return bool(_SHARING.get())


#: Within :func:`remembering` (one translation), the results of :func:`minimise` by the
#: automaton's content and the sharing mode: the portfolio minimises the same automaton
#: many times over (a conjunct's candidate in every product, the same remainder in both
#: asymmetric forms).  Each entry keeps how many times that call counted in
#: :data:`shared_jumps_kept`, which a hit counts again.  None: not remembering.
_RESULTS: list[OrderedDict[tuple[Any, ...], tuple[Automaton, int]]] = []
#: Entries of a :data:`_RESULTS` table kept (least recently used dropped first).
RESULTS_KEPT = 512


@contextmanager
def remembering() -> Iterator[None]:
    """Let :func:`minimise` hand out its earlier result for an automaton met again.

    Scoped (``translate`` opens one per translation), so that nothing carries from one
    translation to the next, and code that replaces a step of minimisation (a test that
    plants a bug) sees its own results.
    """
    _RESULTS.append(OrderedDict())
    try:
        yield
    finally:
        _RESULTS.pop()


def minimise(aut: Automaton) -> Automaton:
    """Trim, strip transient marks, merge bisimilar states and reduce an LDBA by simulation.

    See the module docstring; :func:`reduce_by_simulation` runs on LDBAs only (a partition is
    given), after which the other steps run once more if it changed anything.  The function
    is pure (its result depends only on the automaton and :func:`sharing_on`), so the result
    for an automaton met before within :func:`remembering` is handed out again.
    """
    if not _RESULTS:
        return _minimise(aut)
    memo = _RESULTS[-1]
    key = (
        aut.aps,
        aut.num_states,
        aut.initial,
        aut.edges,
        aut.num_sets,
        aut.jumps,
        aut.accepting_part,
        aut.state_based,
        aut.state_names,
        aut.name,
        sharing_on(),
    )
    got = memo.get(key)
    if got is not None:
        memo.move_to_end(key)
        shared_jumps_kept[0] += got[1]
        return got[0]
    before = shared_jumps_kept[0]
    out = _minimise(aut)
    memo[key] = (out, shared_jumps_kept[0] - before)
    if len(memo) > RESULTS_KEPT:
        memo.popitem(last=False)
    return out


def _minimise(aut: Automaton) -> Automaton:
    """The body of :func:`minimise`."""
    a = trim(aut)
    a = strip_transient(a)
    a = drop_redundant_sets(a)
    a = _merge_best(a)
    a = trim(a)
    if a.accepting_part is not None:
        b = reduce_by_simulation(a)
        b = reduce_by_delayed_simulation(b)
        if b is not a:
            a = trim(b)
            a = _merge_best(a)
            a = trim(a)
        # Pruning and sharing jumps are kept only where they save states: a jump moved to a
        # later state can make the products and unions built from this LDBA larger.
        c = prune_postponable_jumps(a)
        if c is not a:
            c = trim(_merge_best(trim(c)))
            if c.num_states < a.num_states:
                a = c
        c = share_jumps(a) if _SHARING.get() else a
        if c is not a:
            c = trim(prune_postponable_jumps(trim(_merge_best(c))))
            if c.num_states < a.num_states:
                a = c
                shared_jumps_kept[0] += 1
        if _SHARING.get():
            c = widen_jump_targets(a, lambda x: trim(_merge_best(trim(x))))
            if c is not a:
                a = c
                shared_jumps_kept[0] += 1
    return a
