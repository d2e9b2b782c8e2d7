"""Delayed simulation on the deterministic accepting part of an LDBA, and the quotient by it.

*Delayed simulation* (Etessami, Wilke, Schuller, "Fair simulation relations, parity games,
and state space reduction for Büchi automata", SIAM J. Comput. 34(5), 2005, Sec. 2–4) is
the game in which Spoiler moves a pebble from ``q`` and Duplicator answers from ``p`` on the
same letter; Duplicator loses if she cannot answer, or if Spoiler takes an edge of
acceptance set ``i`` and Duplicator never takes one of set ``i`` at that step or later.  With
several sets the obligations are independent, one pending bit per set (the generalised
delayed simulation of Juvekar and Piterman, "Minimizing generalized Büchi automata",
CAV 2006).  ``p`` *delayed-simulates* ``q`` (``q ≤de p``) when Duplicator wins from
``(q, p)`` with nothing pending.  Direct simulation implies delayed simulation, which implies
fair simulation; EWS show that quotients by delayed-simulation equivalence keep the
language, and that quotients by fair-simulation equivalence need not.

On a deterministic part both players have at most one move per letter, so the game is a
graph: :func:`delayed_simulation` computes it by three fixed points over pairs of states
(numpy boolean arrays over pairs × the letter classes that the guards induce, one
vectorised sweep per iteration):

* ``S``: Duplicator can always answer (the greatest fixed point of "every letter that ``q``
  reads, ``p`` reads, and the successors are in ``S``");
* for each set ``i``, ``Stuck_i``: pairs from which some word keeps Duplicator off set ``i``
  forever (greatest fixed point of "some common letter whose ``p``-edge lacks ``i`` leads
  into ``Stuck_i``");
* ``Lose_i(b)``: pairs, with ``b`` the pending bit of set ``i``, from which some word
  reaches ``Stuck_i`` with the bit set (least fixed point; the bit becomes
  ``(b or q's edge has i) and not p's edge has i``).

Then ``q ≤de p`` iff ``S(q, p)`` and ``not Lose_i(0)(q, p)`` for every ``i``.

:func:`reduce_by_delayed_simulation` uses it on an LDBA's accepting part ``Q_D`` (which is
deterministic, closed under edges and holds every marked edge), in two steps:

1. **Quotient.**  Delayed-simulation equivalence ``≈`` is a congruence on a deterministic
   part: if ``q ≈ p`` then their ``σ``-successors are equivalent (a won position with
   obligations pending is won without them).  So each class has one successor class per
   letter and the quotient is deterministic.  Its edge on ``σ`` carries the *union* of the
   marks of the class members' ``σ``-edges (EWS's quotient: a class is accepting when a
   member is).  Claim: on every word, the quotient's run from ``[q]`` is the image of the
   run from ``q`` (by the congruence) and accepts **iff** that run accepts.  "If": the union
   contains the run's own marks.  "Only if": if the quotient's run carries set ``i`` at
   time ``t``, some ``q'' ≈ q_t`` has ``i`` on its edge at ``t``; ``q_t`` delayed-simulates
   ``q''`` and both runs are infinite (each simulates the other), so ``q_t``'s run carries
   ``i`` at some ``t' ≥ t``; infinitely many such ``t`` give infinitely many ``i`` on the
   original run.
2. **Jumps.**  A jump ``s ⇒ d`` is dropped when ``s`` also keeps a jump to some ``d' ≠ d``
   with ``L(d) ⊆ L(d')`` — implied by ``d ≤de d'``, else decided by :func:`included`
   (fair simulation, which on a deterministic part *is* language inclusion).  Fair
   simulation may not merge states, but it may prune jumps: after a jump the run is fixed
   by the word, so the run from ``d'`` accepts every word the run from ``d`` accepts.

**Good for MDPs.**  The initial part, its edges and the jump sources are untouched; jump
and edge targets in ``Q_D`` are replaced by their classes.  By step 1 the paths of
``MDP × quotient`` are the images of those of ``MDP × LDBA`` under the map ``q ↦ [q]``, a
bijection on paths for the same scheduler choices, and a path accepts iff its preimage
does; so every scheduler reaches acceptance with the same probability in both, and
``Pmax`` is unchanged.  Step 2 removes choices only (``Pmax`` cannot rise) and a scheduler
that would jump to ``d`` may jump to ``d'`` at the same moment instead, accepting on every
path where it did, because the path's word from then on is in ``L(d) ⊆ L(d')`` (``Pmax``
cannot drop).  Neither step touches the initial part, so the
LDBA keeps one initial state, letter-determinism and jumps only from the initial part.

What would be wrong (and ``tests/test_delayed_simulation.py`` plants both, caught by the Storm and
Spot tests' machinery): merging *fair*-simulation-equivalent (here: language-equivalent)
states — the union-of-marks quotient may accept more — or merging delayed-equivalent
states but keeping the representative's marks, which may accept less.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

from ltlsynth.automata import guards as Gd
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.graphs import reachable, sccs

__all__ = [
    "DELAYED_MAX_CELLS",
    "DELAYED_MAX_STATES",
    "INCLUSION_MAX_NODES",
    "POSTPONE_MAX_NODES",
    "WIDEN_MAX_NODES",
    "delayed_simulation",
    "included",
    "prune_postponable_jumps",
    "quotient_by_delayed_simulation",
    "reduce_by_delayed_simulation",
    "share_jumps",
    "widen_jump_targets",
]

#: :func:`reduce_by_delayed_simulation` skips accepting parts larger than this.
DELAYED_MAX_STATES = 300

#: :func:`delayed_simulation` returns only the identity past this many pair-letter cells
#: (pairs of states × letter classes), to bound its time (each fixed-point sweep costs that).
DELAYED_MAX_CELLS = 400_000

#: Below this many pair-letter cells (pairs of states × letter classes) the simulations run
#: on Python ints as bitsets (:func:`_bit_tables`): for the small automata of most
#: formulas that is faster than numpy's sweeps, and ``ltlsynth translate`` then never
#: imports numpy (whose import alone costs a tenth of a second).  Both paths compute the
#: same unique fixed points, so the relation does not depend on which one runs
#: (``tests/test_simulation.py`` compares them).
BITSET_MAX_CELLS = 30_000

if TYPE_CHECKING:
    import numpy as np


def letter_classes_of(aut: Automaton, states: Sequence[int]) -> list[int]:
    """The letter classes that the guards of ``states``' edges induce."""
    out = aut.out
    return Gd.letter_classes(
        sorted({e.guard for q in states for e in out[q]}), Gd.full(aut.num_aps)
    )


class _BitTables:
    """A deterministic part's successor and mark tables over the letter classes, as lists.

    ``succ[x][c]`` is the index of ``x``'s successor on class ``c`` (-1: none) and
    ``marks[x][c]`` its mark bits; ``inv[c][t]`` is the bitset of the states whose
    ``c``-successor is ``t`` and ``has[c]`` that of the states with a ``c``-edge.
    """

    __slots__ = ("classes", "has", "inv", "marks", "n", "succ")

    def __init__(self, succ: list[list[int]], marks: list[list[int]], classes: int) -> None:
        n = len(succ)
        self.n, self.classes, self.succ, self.marks = n, classes, succ, marks
        self.inv = [[0] * n for _ in range(classes)]
        self.has = [0] * classes
        for y in range(n):
            bit = 1 << y
            for c, t in enumerate(succ[y]):
                if t >= 0:
                    self.inv[c][t] |= bit
                    self.has[c] |= bit

    def pre(self, c: int, row: int) -> int:
        """The states whose ``c``-successor is in the bitset ``row``."""
        inv = self.inv[c]
        out = 0
        while row:
            low = row & -row
            out |= inv[low.bit_length() - 1]
            row ^= low
        return out

    def refine(self, rel: list[int]) -> None:
        """Shrink ``rel`` in place to the greatest fixed point of "every letter that ``x``
        reads, ``y`` reads, and the successors are related" below it."""
        succ, pre = self.succ, self.pre
        changed = True
        while changed:
            changed = False
            for x in range(self.n):
                r = old = rel[x]
                for c, t in enumerate(succ[x]):
                    if t >= 0:
                        r &= pre(c, rel[t])
                        if not r:
                            break
                if r != old:
                    rel[x] = r
                    changed = True

    def relation(self, states: Sequence[int], rel: list[int]) -> dict[int, set[int]]:
        """``rel`` as ``states[x] -> {states[y]}``."""
        out: dict[int, set[int]] = {}
        for x, q in enumerate(states):
            row, got = rel[x], set()
            while row:
                low = row & -row
                got.add(states[low.bit_length() - 1])
                row ^= low
            out[q] = got
        return out


def _bit_tables(
    aut: Automaton, states: Sequence[int], classes: list[int], *, check: bool
) -> _BitTables:
    """The tables of :class:`_BitTables` (``check``: refuse non-closed or nondeterministic
    ``states`` with ``ValueError``, as :func:`_tables` does)."""
    idx = {q: i for i, q in enumerate(states)}
    out = aut.out
    k = len(classes)
    succ: list[list[int]] = []
    marks: list[list[int]] = []
    for q in states:
        srow, mrow = [-1] * k, [0] * k
        for e in out[q]:
            d = idx.get(e.dst)
            if d is None:
                if check:
                    raise ValueError("delayed_simulation needs states closed under edges")
                continue
            m = 0
            for i in e.marks:
                m |= 1 << i
            g = e.guard
            for c, cl in enumerate(classes):
                if cl & g:
                    if check and srow[c] >= 0:
                        raise ValueError("delayed_simulation needs deterministic states")
                    srow[c] = d
                    mrow[c] = m
        succ.append(srow)
        marks.append(mrow)
    return _BitTables(succ, marks, k)


def direct_simulation_bits(
    aut: Automaton, states: Sequence[int], classes: list[int]
) -> dict[int, set[int]]:
    """:func:`ltlsynth.automata.minimise.direct_simulation` on Python-int bitsets.

    The same greatest fixed point (so the same relation), refined row by row in place: the
    initial relation asks, on every class ``x`` reads, an edge of ``y`` with at least ``x``'s
    marks, and :meth:`_BitTables.refine` then asks for related successors.
    """
    t = _bit_tables(aut, states, classes, check=False)
    n = t.n
    ok: dict[tuple[int, int], int] = {}
    rel = []
    for x in range(n):
        r = (1 << n) - 1
        for c, s in enumerate(t.succ[x]):
            if s < 0:
                continue
            m = t.marks[x][c]
            mask = ok.get((c, m))
            if mask is None:
                mask = 0
                for y in range(n):
                    if t.succ[y][c] >= 0 and not m & ~t.marks[y][c]:
                        mask |= 1 << y
                ok[c, m] = mask
            r &= mask
        rel.append(r)
    t.refine(rel)
    return t.relation(states, rel)


def _delayed_simulation_bits(
    aut: Automaton, states: Sequence[int], classes: list[int]
) -> dict[int, set[int]]:
    """:func:`delayed_simulation` on Python-int bitsets: the same three fixed points.

    Greatest fixed points are refined from the top and least ones grown from the bottom in
    place (a monotone operator reaches the same extreme fixed point in any update order).
    """
    t = _bit_tables(aut, states, classes, check=True)
    n, succ, pre, has = t.n, t.succ, t.pre, t.has
    rel = []
    for x in range(n):
        r = (1 << n) - 1
        for c, s in enumerate(succ[x]):
            if s >= 0:
                r &= has[c]
        rel.append(r)
    t.refine(rel)
    for i in range(aut.num_sets):
        if all(rel[x] == 1 << x for x in range(n)):
            break  # only the identity is left: no set can remove more
        mx = [[(t.marks[x][c] >> i) & 1 for c in range(t.classes)] for x in range(n)]
        on = [0] * t.classes  # states whose c-edge carries set i
        for x in range(n):
            for c in range(t.classes):
                if mx[x][c]:
                    on[c] |= 1 << x
        if not any(on):
            continue  # no edge carries set i: nothing is ever pending
        off = [has[c] & ~on[c] for c in range(t.classes)]
        # Stuck_i (greatest fixed point): some common letter whose y-edge lacks i leads on.
        stuck = [(1 << n) - 1] * n
        changed = True
        while changed:
            changed = False
            for x in range(n):
                r = 0
                for c, s in enumerate(succ[x]):
                    if s >= 0:
                        r |= pre(c, stuck[s]) & off[c]
                r &= stuck[x]
                if r != stuck[x]:
                    stuck[x] = r
                    changed = True
        # Lose_i(b) (least fixed point); the bit after a letter is (b or x's edge has i)
        # and not y's edge has i.
        lose0 = [0] * n
        lose1 = list(stuck)
        changed = True
        while changed:
            changed = False
            for x in range(n):
                r0, r1 = lose0[x], lose1[x]
                for c, s in enumerate(succ[x]):
                    if s < 0:
                        continue
                    g0, g1 = pre(c, lose0[s]), pre(c, lose1[s])
                    both = (g1 & off[c]) | (g0 & on[c])
                    r1 |= both
                    r0 |= both if mx[x][c] else g0
                if r0 != lose0[x] or r1 != lose1[x]:
                    lose0[x], lose1[x] = r0, r1
                    changed = True
        for x in range(n):
            rel[x] &= ~lose0[x]
    return t.relation(states, rel)


def _tables(
    aut: Automaton, states: Sequence[int], classes: list[int]
) -> tuple[np.ndarray, np.ndarray] | None:
    """Successor and mark tables over the letter classes, or ``None`` past the budget."""
    import numpy as np  # deferred: `ltlsynth translate` starts without numpy

    n = len(states)
    idx = {q: i for i, q in enumerate(states)}
    out = aut.out
    if n * n * len(classes) > DELAYED_MAX_CELLS:
        return None
    succ = np.full((n, len(classes)), -1, dtype=np.int64)
    marks = np.zeros((n, len(classes)), dtype=np.int64)
    for q in states:
        for e in out[q]:
            if e.dst not in idx:
                raise ValueError("delayed_simulation needs states closed under edges")
            m = 0
            for i in e.marks:
                m |= 1 << i
            for c, cl in enumerate(classes):
                if cl & e.guard:
                    if succ[idx[q], c] >= 0:
                        raise ValueError("delayed_simulation needs deterministic states")
                    succ[idx[q], c] = idx[e.dst]
                    marks[idx[q], c] = m
    return succ, marks


def delayed_simulation(aut: Automaton, states: Sequence[int]) -> dict[int, set[int]]:
    """Delayed simulation on deterministic, edge-closed ``states``: ``q -> {p : q ≤de p}``.

    See the module docstring for the game and the fixed points.  Past
    :data:`DELAYED_MAX_CELLS` only the identity is returned (a valid, if useless, relation).
    """
    n = len(states)
    classes = letter_classes_of(aut, states)
    if n * n * len(classes) <= BITSET_MAX_CELLS:
        return _delayed_simulation_bits(aut, states, classes)
    import numpy as np  # deferred: `ltlsynth translate` starts without numpy

    got = _tables(aut, states, classes)
    if got is None:
        return {q: {q} for q in states}
    succ, marks = got
    has = succ >= 0
    # Missing successors point at a sentinel row/column n; every sweep is one gather of
    # shape (n, n, classes) over the padded matrix (within DELAYED_MAX_CELLS).
    sx = np.where(has, succ, n)[:, None, :]
    sy = np.where(has, succ, n)[None, :, :]
    hx, hy = has[:, None, :], has[None, :, :]
    both = hx & hy

    def gather(m: np.ndarray) -> np.ndarray:
        pad = np.zeros((n + 1, n + 1), dtype=bool)
        pad[:n, :n] = m
        return pad[sx, sy]

    # S: Duplicator can always answer.
    rel = np.all(~hx | hy, axis=2)
    while True:
        new = rel & np.all(~hx | (hy & gather(rel)), axis=2)
        if np.array_equal(new, rel):
            break
        rel = new

    eye = np.eye(n, dtype=bool)
    for i in range(aut.num_sets):
        if np.array_equal(rel, eye):
            break  # only the identity is left: no set can remove more
        mi = (marks >> i) & 1 == 1
        if not mi.any():
            continue  # no edge carries set i: nothing is ever pending
        mx, my = mi[:, None, :], mi[None, :, :]
        # Stuck_i: some word keeps p off set i forever (greatest fixed point).
        keep_off = both & ~my
        stuck = np.ones((n, n), dtype=bool)
        while True:
            new = stuck & np.any(keep_off & gather(stuck), axis=2)
            if np.array_equal(new, stuck):
                break
            stuck = new
        # Lose_i(b): some word reaches Stuck_i with the bit set (least fixed point); the bit
        # after a letter is (b or q's edge has i) and not p's edge has i.
        set_from0 = mx & ~my
        lose0 = np.zeros((n, n), dtype=bool)
        lose1 = stuck.copy()
        while True:
            g0, g1 = gather(lose0), gather(lose1)
            n0 = lose0 | np.any(both & np.where(set_from0, g1, g0), axis=2)
            n1 = lose1 | np.any(both & np.where(~my, g1, g0), axis=2)
            if np.array_equal(n0, lose0) and np.array_equal(n1, lose1):
                break
            lose0, lose1 = n0, n1
        rel &= ~lose0
    return {q: {states[int(j)] for j in np.flatnonzero(rel[k])} for k, q in enumerate(states)}


def _classes_of(states: Sequence[int], sim: dict[int, set[int]]) -> dict[int, int]:
    """Each state's representative: the least state of its delayed-equivalence class."""
    return {q: min(p for p in sim[q] if q in sim[p]) for q in states}


def quotient_by_delayed_simulation(
    aut: Automaton, states: Sequence[int], sim: dict[int, set[int]]
) -> Automaton:
    """Merge delayed-equivalent ``states`` (deterministic, edge-closed) into one each.

    The representative keeps its edges, each carrying the union of the marks that the class
    members' edges carry on the same letters (see the module docstring, step 1); every edge,
    jump and initial state into a merged state goes to its representative.  The merged-away
    states are left unreachable (``trim`` drops them).
    """
    rep = _classes_of(states, sim)
    if all(rep[q] == q for q in states):
        return aut
    members: dict[int, list[int]] = {}
    for q in states:
        members.setdefault(rep[q], []).append(q)
    out = aut.out
    edges: list[Edge] = []
    for e in aut.edges:
        r = rep.get(e.src)
        if r is not None and r != e.src:
            continue  # a merged-away state: its edges go with it
        d = rep.get(e.dst, e.dst)
        if r is None or len(members[r]) == 1:
            edges.append(Edge(e.src, e.guard, d, e.marks) if d != e.dst else e)
            continue
        # Split the representative's edge by the marks the other members carry.
        parts: dict[frozenset[int], int] = {frozenset(e.marks): e.guard}
        for m in members[r]:
            if m == r:
                continue
            for f in out[m]:
                if not f.marks:
                    continue
                nxt: dict[frozenset[int], int] = {}
                for mk, g in parts.items():
                    a = g & f.guard
                    if a:
                        nxt[mk | f.marks] = nxt.get(mk | f.marks, 0) | a
                    if g & ~f.guard:
                        nxt[mk] = nxt.get(mk, 0) | (g & ~f.guard)
                parts = nxt
        for mk, g in parts.items():
            edges.append(Edge(e.src, g, d, mk))
    jumps = tuple(dict.fromkeys((s, rep.get(d, d)) for s, d in aut.jumps))
    initial = tuple(dict.fromkeys(rep.get(q, q) for q in aut.initial))
    return aut.with_(edges=tuple(edges), jumps=jumps, initial=initial)


#: :func:`included` gives up (answers "not known to be included") past this many pair nodes;
#: :func:`reduce_by_delayed_simulation` shares four times that among all its inclusion checks.
INCLUSION_MAX_NODES = 1_500


class _Inclusion:
    """Language inclusion between states of a deterministic part, with a node budget."""

    def __init__(self, aut: Automaton, budget: int) -> None:
        self.full = Gd.full(aut.num_aps)
        self.k = aut.num_sets
        self.budget = budget
        # Per state: (guard, destination, marks as a bitmask), computed once.
        self.out = [[(e.guard, e.dst, sum(1 << m for m in e.marks)) for e in es] for es in aut.out]

    def __call__(self, q: int, p: int) -> bool:
        if q == p:
            return True
        if self.k == 0:
            return False  # not needed by the LDBAs here (they carry a set): "not known"
        out, full = self.out, self.full
        need = (1 << self.k) - 1
        # Product nodes (x, y) with y = -1 once p's run has died.
        index: dict[tuple[int, int], int] = {(q, p): 0}
        nodes = [(q, p)]
        edges: list[list[tuple[int, int, int]]] = []  # per node: (dst, x marks, y marks)
        limit = min(INCLUSION_MAX_NODES, self.budget)
        i = 0
        while i < len(nodes):
            x, y = nodes[i]
            i += 1
            row: list[tuple[int, int, int]] = []
            ys = out[y] if y >= 0 else ()
            for g, xd, xm in out[x]:
                rest = g
                for h, yd, ym in ys:
                    if not rest & h:
                        continue
                    rest &= ~h
                    d = index.get((xd, yd))
                    if d is None:
                        d = index[xd, yd] = len(nodes)
                        nodes.append((xd, yd))
                    row.append((d, xm, ym))
                if rest & full:
                    d = index.get((xd, -1))
                    if d is None:
                        d = index[xd, -1] = len(nodes)
                        nodes.append((xd, -1))
                    row.append((d, xm, 0))
            edges.append(row)
            if len(nodes) > limit:
                self.budget -= len(nodes)
                return False
        self.budget -= len(nodes)
        # Every product node was reached from (q, p); the lasso's cycle must avoid set j on
        # p's side, the path to it need not.
        everything = range(len(nodes))
        for j in range(self.k):
            bit = 1 << j
            succ = [[d for d, _, ym in row if not ym & bit] for row in edges]
            for comp in sccs(succ, everything):
                members = set(comp)
                seen, cyclic = 0, False
                for a in comp:
                    for d, xm, ym in edges[a]:
                        if d in members and not ym & bit:
                            cyclic = True
                            seen |= xm
                if cyclic and seen & need == need:
                    return False  # q accepts a word on which p misses set j forever or dies
        return True


def included(aut: Automaton, q: int, p: int) -> bool:
    """Whether ``L(q) ⊆ L(p)`` for states of a deterministic, edge-closed accepting part.

    On a deterministic part this is fair simulation (the game is trivial: Duplicator's
    answer is forced).  Decided on the product of the runs from ``q`` and ``p`` (``p``'s run
    may die: a sink that carries no set): a word of ``L(q) \\ L(p)`` exists iff for some set
    ``j`` the product restricted to the letters where ``p``'s side misses ``j`` has a
    reachable SCC whose ``q``-side edges carry every set (a lasso accepted from ``q`` on
    which ``p`` sees ``j`` finitely often).  Past :data:`INCLUSION_MAX_NODES` product nodes
    the answer is ``False`` (sound for pruning: nothing is dropped).
    """
    return _Inclusion(aut, INCLUSION_MAX_NODES)(q, p)


def reduce_by_delayed_simulation(aut: Automaton) -> Automaton:
    """Quotient an LDBA's accepting part by delayed simulation and prune dominated jumps.

    See the module docstring for both steps and why they keep the language and the
    good-for-MDPs property.  Jumps are pruned by delayed simulation and, among the few
    targets of one source, by language inclusion (:func:`included`; on a deterministic part
    inclusion is all the step-2 argument needs).  Automata without a partition, with a
    nondeterministic accepting part, or with one larger than :data:`DELAYED_MAX_STATES` come
    back unchanged (the result is not trimmed).
    """
    part = aut.accepting_part
    if part is None or len(part) < 2 or len(part) > DELAYED_MAX_STATES:
        return aut
    if not aut.is_limit_deterministic():
        return aut
    acc = sorted(part)
    sim = delayed_simulation(aut, acc)
    q = quotient_by_delayed_simulation(aut, acc, sim)
    jumps: list[tuple[int, int]] = []
    by_src: dict[int, list[int]] = {}
    for s, d in q.jumps:
        by_src.setdefault(s, []).append(d)
    memo: dict[tuple[int, int], bool] = {}
    inclusion = _Inclusion(q, 4 * INCLUSION_MAX_NODES)

    def below(d: int, d2: int) -> bool:
        """``L(d) ⊆ L(d2)`` (delayed simulation first: it is cheaper and implies it)."""
        if d2 in sim[d]:
            return True
        r = memo.get((d, d2))
        if r is None:
            r = memo[d, d2] = inclusion(d, d2)
        return r

    for s, ts in by_src.items():
        ts = sorted(set(ts))
        keep = list(ts)
        for d in ts:
            # Drop d when a kept target includes it (mutual inclusion: the larger one goes).
            if any(
                d2 != d and d2 in keep and below(d, d2) and (not below(d2, d) or d2 < d)
                for d2 in ts
            ):
                keep.remove(d)
        jumps.extend((s, d) for d in keep)
    if q is aut and len(jumps) == len(aut.jumps):
        return aut
    return q.with_(jumps=tuple(jumps))


#: :func:`prune_postponable_jumps` keeps a jump whose product (see there) exceeds this many
#: nodes, and stops looking at jumps once all its products together have used four times
#: that (and its inclusion checks share :data:`INCLUSION_MAX_NODES` × 2 nodes), to bound
#: its time on automata with many jumps (:func:`share_jumps` likewise).
POSTPONE_MAX_NODES = 256


def prune_postponable_jumps(aut: Automaton) -> Automaton:
    """Drop the jumps that a scheduler could as well take later, from another state.

    A jump ``s ⇒ d`` is dropped when, on every word ``w ∈ L(d)``, the run of the initial
    part from ``s`` reaches, at some time ``t``, a state ``p_t`` with another jump ``p_t ⇒ e``
    such that ``L(d_t) ⊆ L(e)``, ``d_t`` being the run from ``d`` at time ``t`` (or a letter
    edge of the initial part leads straight into the accepting part, to a state ``e`` with
    ``L(d_t) ⊆ L(e)``).  Decided on the product of the two runs from ``(s, d)`` (``d``'s run
    deterministic, ``s``'s run letter-deterministic), cut at the pairs where such a jump
    exists: the jump is redundant iff no reachable SCC of the cut product has internal
    edges whose ``d``-side marks carry every set (no lasso of ``L(d)`` avoids the cut).
    Inclusion is :func:`included` (fair simulation: on a deterministic part, inclusion).
    This generalises step 2 of :func:`reduce_by_delayed_simulation` (``t = 0``) to later
    times, as Owl's automata for ``(F a) U (G b)`` show is needed: after ``¬a ∧ ¬b`` our
    construction guesses ``G b`` with ``a`` still owed, which waiting for the next ``a``
    and guessing ``G b`` there covers.

    Language and good-for-MDPs property: the language cannot grow (jumps are only removed).
    A scheduler of ``MDP × LDBA`` that took the dropped jump at some moment instead stays in
    the initial part and takes the first jump ``p_t ⇒ e`` of the kind above — a choice that
    depends on the past only (the current pair of states).  On every path where the run
    from ``d`` accepted, the path's word from the jump on is in ``L(d)``, so such a ``t``
    comes and the run from ``e`` accepts the rest of the word (``L(d_t) ⊆ L(e)``, and the
    accepting part is deterministic); so ``Pmax`` does not drop.  Jumps are dropped one at
    a time, each checked against the jumps left (so two jumps never justify each other).
    LDBAs whose accepting part is larger than :data:`DELAYED_MAX_STATES`, or that are not
    limit-deterministic, come back unchanged.
    """
    part = aut.accepting_part
    if part is None or not aut.jumps or len(part) > DELAYED_MAX_STATES:
        return aut
    if aut.num_sets == 0 or not aut.is_limit_deterministic():
        return aut
    cover = _Cover(aut)
    jumps = sorted(set(aut.jumps))
    live = set(jumps)
    targets: dict[int, set[int]] = {}
    for s, d in jumps:
        targets.setdefault(s, set()).add(d)
    for s, d in jumps:
        if cover.spent > 4 * POSTPONE_MAX_NODES:
            break
        targets[s].discard(d)
        if cover(s, d, targets):
            live.discard((s, d))
        else:
            targets[s].add(d)
    if len(live) == len(jumps):
        return aut
    return aut.with_(jumps=tuple(j for j in aut.jumps if j in live))


class _Cover:
    """Whether the initial part's run from ``s`` covers ``L(d)`` by later jumps (see above)."""

    def __init__(self, aut: Automaton) -> None:
        self.part = aut.accepting_part or frozenset()
        self.full = Gd.full(aut.num_aps)
        self.need = (1 << aut.num_sets) - 1
        self.inclusion = _Inclusion(aut, 2 * INCLUSION_MAX_NODES)
        self.memo: dict[tuple[int, int], bool] = {}
        self.out = [[(e.guard, e.dst, sum(1 << m for m in e.marks)) for e in es] for es in aut.out]
        self.spent = 0

    def below(self, q: int, e: int) -> bool:
        r = self.memo.get((q, e))
        if r is None:
            r = self.memo[q, e] = self.inclusion(q, e)
        return r

    def __call__(self, s: int, d: int, targets: dict[int, set[int]]) -> bool:
        """Whether every word of ``L(d)`` leads ``s``'s run to a jump (in ``targets``) covering it.

        The product of the runs from ``(s, d)``, cut at the pairs ``(p, q)`` where ``p`` has
        a jump to some ``e`` with ``L(q) ⊆ L(e)`` (or ``p`` is in the accepting part and
        ``L(q) ⊆ L(p)``); covered iff no SCC of the rest has ``d``-side marks of every set.
        ``False`` past :data:`POSTPONE_MAX_NODES` nodes.
        """
        part, out, full, below = self.part, self.out, self.full, self.below

        def good(p: int, q: int) -> bool:
            if p < 0:
                return False
            if p in part:
                return below(q, p)
            return any(below(q, e) for e in sorted(targets.get(p, ())))

        index: dict[tuple[int, int], int] = {(s, d): 0}
        nodes = [(s, d)]
        rows: list[list[tuple[int, int]]] = []  # per node: (successor node, d-side marks)
        cut = [good(s, d)]
        i = 0
        while i < len(nodes):
            p, q = nodes[i]
            i += 1
            row: list[tuple[int, int]] = []
            if not cut[i - 1]:
                ps = out[p] if p >= 0 else []
                for g, qd, qm in out[q]:
                    rest = g
                    for h, pd, _ in ps:
                        if rest & h:
                            rest &= ~h
                            row.append((_node(index, nodes, cut, (pd, qd), good), qm))
                    if rest & full:
                        row.append((_node(index, nodes, cut, (-1, qd), good), qm))
            rows.append(row)
            if len(nodes) > POSTPONE_MAX_NODES:
                self.spent += len(nodes)
                return False
        self.spent += len(nodes)
        return not _accepting_lasso(rows, cut, self.need)


def _node(
    index: dict[tuple[int, int], int],
    nodes: list[tuple[int, int]],
    cut: list[bool],
    key: tuple[int, int],
    good: Callable[[int, int], bool],
) -> int:
    """The product node of ``key``, added (with its cut flag) if new."""
    x = index.get(key)
    if x is None:
        x = index[key] = len(nodes)
        nodes.append(key)
        cut.append(good(*key))
    return x


def _accepting_lasso(rows: list[list[tuple[int, int]]], cut: list[bool], need: int) -> bool:
    """Whether the product (cut nodes removed) has an SCC whose internal marks cover ``need``."""
    n = len(rows)
    succ = [[d for d, _ in row if not cut[d]] if not cut[x] else [] for x, row in enumerate(rows)]
    for comp in sccs(succ, range(n)):
        members = set(comp)
        seen, cyclic = 0, False
        for a in comp:
            if cut[a]:
                continue
            for d, m in rows[a]:
                if d in members and not cut[d]:
                    cyclic = True
                    seen |= m
        if cyclic and seen & need == need:
            return True
    return False


def share_jumps(aut: Automaton) -> Automaton:
    """Give initial-part states with the same letter edges the union of their jumps, if sound.

    Two states of the initial part whose letter edges are the same (guards, targets, marks)
    differ only in their jumps, so bisimulation cannot merge them; constructions that
    postpone jumps (:func:`ltlsynth.automata.af.postpone_jumps`) make such pairs, e.g. the
    initial state of ``(a U G a) | (b U G b)`` and its successor on ``a ∧ b``.  A jump
    ``s ⇒ d`` may be added whenever ``L(d) ⊆ L(s)``: an LDBA's run takes one jump at most,
    so the language stays the same, and ``Pmax`` cannot drop by adding a choice nor exceed
    the language's probability (every accepting run still reads a word of the language), so
    the good-for-MDPs property stays too.  ``L(d) ⊆ L(s)`` is shown by the product of
    :func:`prune_postponable_jumps` (``s``'s run reaches a jump covering ``d``'s run on every
    word of ``L(d)``).  Only when every missing jump of a group can be added are they added
    (then :func:`ltlsynth.automata.minimise.merge_bisimilar` merges the group); otherwise the
    group is left alone, so no jump is added that no merge pays for.
    """
    part = aut.accepting_part
    if part is None or not aut.jumps or len(part) > DELAYED_MAX_STATES:
        return aut
    if aut.num_sets == 0 or not aut.is_limit_deterministic():
        return aut
    groups: dict[frozenset[tuple[int, int, frozenset[int]]], list[int]] = {}
    for q in range(aut.num_states):
        if q not in part and aut.out[q]:
            key = frozenset((e.guard, e.dst, e.marks) for e in aut.out[q])
            groups.setdefault(key, []).append(q)
    targets: dict[int, set[int]] = {}
    for s, d in aut.jumps:
        targets.setdefault(s, set()).add(d)
    cover: _Cover | None = None
    added: list[tuple[int, int]] = []
    for members in groups.values():
        if len(members) < 2:
            continue
        union = set().union(*(targets.get(q, set()) for q in members))
        missing = [(q, d) for q in members for d in sorted(union - targets.get(q, set()))]
        if not missing:
            continue
        if cover is None:
            cover = _Cover(aut)
        if cover.spent > 4 * POSTPONE_MAX_NODES:
            break
        if all(cover(q, d, targets) for q, d in missing):
            added.extend(missing)
    if not added:
        return aut
    return aut.with_(jumps=tuple(sorted(set(aut.jumps) | set(added))))


#: :func:`widen_jump_targets` stops once its products have built this many nodes in all
#: (a check cut short counts as failed: nothing is widened), to bound its time.
WIDEN_MAX_NODES = 2_000


def _transferred_marks(aut: Automaton, d1: int, d2: int) -> tuple[Edge, ...] | None:
    """``aut``'s edges with ``d1``'s marks copied onto ``d2``'s run where ``d1``'s run accepts.

    On the product of the (deterministic) runs from ``d1`` and ``d2``, every SCC whose
    ``d1``-side internal edges carry every set may end an accepting run of ``d1``; each of
    its internal edges gives the ``d2``-side edge, on the product edge's letters, the marks
    of the ``d1``-side edge.  Afterwards ``d2``'s run carries every set infinitely often on
    every word of ``L(d1)`` on which it does not die.  ``None`` when nothing changes.
    """
    out = [[(i, aut.edges[i]) for i in ids] for ids in _edge_ids(aut)]
    need = frozenset(range(aut.num_sets))
    index: dict[tuple[int, int], int] = {(d1, d2): 0}
    nodes = [(d1, d2)]
    # per node: (dst node, letters, d1-side marks, d2-side edge index)
    rows: list[list[tuple[int, int, frozenset[int], int]]] = []
    i = 0
    while i < len(nodes):
        x, y = nodes[i]
        i += 1
        row: list[tuple[int, int, frozenset[int], int]] = []
        for _, ex in out[x]:
            for j, ey in out[y]:
                g = ex.guard & ey.guard
                if g:
                    key = (ex.dst, ey.dst)
                    k = index.get(key)
                    if k is None:
                        k = index[key] = len(nodes)
                        nodes.append(key)
                    row.append((k, g, ex.marks, j))
        rows.append(row)
        if len(nodes) > POSTPONE_MAX_NODES:
            return None
    add: dict[int, list[tuple[int, frozenset[int]]]] = {}
    for comp in sccs([[d for d, _, _, _ in row] for row in rows]):
        members = set(comp)
        inner = [r for x in comp for r in rows[x] if r[0] in members]
        if frozenset().union(*(m for _, _, m, _ in inner)) < need or not inner:
            continue
        for _, g, m, j in inner:
            if not m <= aut.edges[j].marks:
                add.setdefault(j, []).append((g, m))
    if not add:
        return None
    edges: list[Edge] = []
    for j, e in enumerate(aut.edges):
        if j not in add:
            edges.append(e)
            continue
        parts: dict[frozenset[int], int] = {e.marks: e.guard}
        for g, m in add[j]:
            nxt: dict[frozenset[int], int] = {}
            for mk, h in parts.items():
                if h & g:
                    nxt[mk | m] = nxt.get(mk | m, 0) | (h & g)
                if h & ~g:
                    nxt[mk] = nxt.get(mk, 0) | (h & ~g)
            parts = nxt
        edges.extend(Edge(e.src, h, e.dst, mk) for mk, h in parts.items())
    return tuple(edges)


def _edge_ids(aut: Automaton) -> list[list[int]]:
    """The indices into ``aut.edges`` of the edges leaving each state."""
    ids: list[list[int]] = [[] for _ in range(aut.num_states)]
    for j, e in enumerate(aut.edges):
        ids[e.src].append(j)
    return ids


def _det_difference(
    rows: Mapping[int, Sequence[tuple[int, int, int]]],
    x0: int,
    yout: Sequence[Sequence[tuple[int, int, int]]],
    y0: int,
    k: int,
    budget: list[int],
) -> bool:
    """Whether a word's run from ``x0`` in ``rows`` accepts while the run from ``y0`` rejects.

    Both are deterministic graphs over letter guards, rows as ``(dst, guard, marks mask)``
    (``yout`` as ``(guard, dst, mask)``); the ``y``-run may die (a rejecting sink).  As
    :func:`included`: some set ``j`` and a reachable SCC of the product, over the edges where
    ``y``'s side lacks ``j``, whose ``x``-side marks carry all ``k`` sets.  Costs its
    product's nodes from ``budget[0]``; past it the answer is ``True`` (not known to differ
    is not claimed).
    """
    need = (1 << k) - 1
    index: dict[tuple[int, int], int] = {(x0, y0): 0}
    nodes = [(x0, y0)]
    edges: list[list[tuple[int, int, int]]] = []
    i = 0
    while i < len(nodes):
        x, y = nodes[i]
        i += 1
        row: list[tuple[int, int, int]] = []
        ys = yout[y] if y >= 0 else ()
        for xd, g, xm in rows[x]:
            rest = g
            for h, yd, ym in ys:
                if rest & h:
                    rest &= ~h
                    key = (xd, yd)
                    d = index.get(key)
                    if d is None:
                        d = index[key] = len(nodes)
                        nodes.append(key)
                    row.append((d, xm, ym))
            if rest:
                key = (xd, -1)
                d = index.get(key)
                if d is None:
                    d = index[key] = len(nodes)
                    nodes.append(key)
                row.append((d, xm, 0))
        edges.append(row)
        if len(nodes) > budget[0]:
            budget[0] = 0
            return True
    budget[0] -= len(nodes)
    return any(_fair_cycle(edges, need, 1 << j) for j in range(k))


def _fair_cycle(edges: Sequence[Sequence[tuple[int, int, int]]], need: int, avoid: int) -> bool:
    """Whether an SCC over the edges whose second mask lacks ``avoid`` has first masks ``need``."""
    succ = [[d for d, _, ym in row if not ym & avoid] for row in edges]
    for comp in sccs(succ):
        members = set(comp)
        inner = [xm for a in comp for d, xm, ym in edges[a] if d in members and not ym & avoid]
        seen = 0
        for xm in inner:
            seen |= xm
        if inner and seen & need == need:
            return True
    return False


def _widening_keeps_language(aut: Automaton, wide: Automaton, budget: list[int]) -> bool:
    """Whether ``L(wide) ⊆ L(aut)``, for ``wide`` = ``aut`` with more marks in ``Q_D``.

    An accepting run of ``wide`` enters the accepting part ``Q_D`` once, by a jump
    ``s ⇒ d`` (a letter edge from the initial part into a widened state, or a widened
    initial state, makes this check answer ``False``), after a prefix that ``aut`` reads
    too; so it suffices that ``L_wide(d) ⊆ L_aut(s)`` for each jump into a state whose
    language changed.  A word of ``L_wide(d) \\ L_aut(d)`` (the rest lie in
    ``L_aut(d) ⊆ L_aut(s)``) has a set ``j`` that ``aut``'s marks on the run from ``d`` carry
    finitely often, so the product ``Π`` of the initial part's run from ``s`` and the run
    from ``d`` ends in an SCC ``K`` of ``Π`` restricted to the edges where ``aut``'s ``d``-side
    lacks ``j``, with ``wide``'s marks of every set on ``K``'s internal edges.  Call a node
    ``(p, q)`` of ``K`` *covered* when ``p`` jumps (in ``aut``) to some ``e`` — or is itself
    in ``Q_D``, ``e = p`` — such that every word whose run from ``(p, q)`` stays on ``K``'s
    edges and carries ``wide``'s sets accepts from ``e`` (:func:`_det_difference`).  If the
    uncovered nodes of every such ``K`` hold no SCC with ``wide``'s sets, every such word's
    run visits covered nodes infinitely often after it stays in ``K``; at such a visit ``aut``
    may jump to ``e`` and accept the rest.  This is sufficient, not necessary (``False`` may
    be an answer that is only not proven; so is running out of ``budget[0]`` nodes).
    """
    part = aut.accepting_part or frozenset()
    k = aut.num_sets
    need = (1 << k) - 1
    changed = {e.src for e in set(wide.edges) - set(aut.edges)}
    pred: dict[int, set[int]] = {}
    for e in aut.edges:
        if e.src in part:
            pred.setdefault(e.dst, set()).add(e.src)
    affected = set(changed)
    stack = list(changed)
    while stack:
        q = stack.pop()
        for p in pred.get(q, ()):
            if p not in affected:
                affected.add(p)
                stack.append(p)
    if any(q in affected for q in aut.initial):
        return False
    if any(e.src not in part and e.dst in affected for e in aut.edges):
        return False

    def mask(m: frozenset[int]) -> int:
        return sum(1 << i for i in m)

    yout = [[(e.guard, e.dst, mask(e.marks)) for e in es] for es in aut.out]
    # Per Q_D state: (guard, dst, old mask, new mask) on the common refinement of both edges.
    qout: dict[int, list[tuple[int, int, int, int]]] = {}
    for q in part:
        row = []
        for ew in wide.out[q]:
            for ea in aut.out[q]:
                g = ew.guard & ea.guard
                if g:
                    row.append((g, ew.dst, mask(ea.marks), mask(ew.marks)))
        qout[q] = row
    jumps = aut.jumps_from
    for s, d in sorted(set(aut.jumps)):
        if d not in affected:
            continue
        index: dict[tuple[int, int], int] = {(s, d): 0}
        nodes = [(s, d)]
        rows: list[list[tuple[int, int, int, int]]] = []  # (dst, guard, old, new)
        i = 0
        while i < len(nodes):
            p, q = nodes[i]
            i += 1
            row = []
            ps = yout[p] if p >= 0 else []
            for g, qd, old, new in qout[q]:
                rest = g
                for h, pd, _ in ps:
                    if rest & h:
                        row.append((_pair(index, nodes, (pd, qd)), rest & h, old, new))
                        rest &= ~h
                if rest:
                    row.append((_pair(index, nodes, (-1, qd)), rest, old, new))
            rows.append(row)
            if len(nodes) > budget[0]:
                budget[0] = 0
                return False
        budget[0] -= len(nodes)
        for j in range(k):
            bit = 1 << j
            starved = [[r[0] for r in row if not r[2] & bit] for row in rows]
            for comp in sccs(starved):
                members = set(comp)
                # K's internal edges (not starved of set j on the d-side), by member.
                kin = {
                    x: [(r[0], r[1], r[3]) for r in rows[x] if not r[2] & bit and r[0] in members]
                    for x in comp
                }
                if not _covers(kin, comp, need):
                    continue
                covered = set()
                for x in comp:
                    p, q = nodes[x]
                    if p < 0:
                        continue
                    es = [p] if p in part else list(jumps[p])
                    if any(not _det_difference(kin, x, yout, e, k, budget) for e in es):
                        covered.add(x)
                    if budget[0] <= 0:
                        return False
                uncovered = [x for x in comp if x not in covered]
                local = {x: i for i, x in enumerate(uncovered)}
                sub = [[local[r[0]] for r in kin[x] if r[0] in local] for x in uncovered]
                for c2 in sccs(sub):
                    inside = {uncovered[i] for i in c2}
                    k2 = {x: [r for r in kin[x] if r[0] in inside] for x in inside}
                    if _covers(k2, list(inside), need):
                        return False
    return True


def _pair(
    index: dict[tuple[int, int], int], nodes: list[tuple[int, int]], key: tuple[int, int]
) -> int:
    x = index.get(key)
    if x is None:
        x = index[key] = len(nodes)
        nodes.append(key)
    return x


def _covers(
    kin: Mapping[int, Sequence[tuple[int, int, int]]], comp: Sequence[int], need: int
) -> bool:
    """Whether the internal edges ``kin`` of ``comp`` exist and their masks carry ``need``."""
    seen, cyclic = 0, False
    for x in comp:
        for _, _, m in kin[x]:
            cyclic = True
            seen |= m
    return cyclic and seen & need == need


def widen_jump_targets(aut: Automaton, shrink: Callable[[Automaton], Automaton]) -> Automaton:
    """Drop a jump ``s ⇒ d1`` by letting another target ``d2`` of ``s`` accept ``L(d1)`` too.

    Where ``L(d1) ⊄ L(d2)`` but ``d2``'s run survives every word of ``L(d1)``, copying
    ``d1``'s marks onto ``d2``'s run on the product SCCs where ``d1``'s run accepts
    (:func:`_transferred_marks`) makes ``L(d1) ⊆ L(d2)``; the jump to ``d1`` is then as good
    as the jump to ``d2`` and is dropped.  More marks can only let more runs accept, so the
    widened automaton ``A'`` is kept only where its language is shown to be still ``L(A)``
    (:func:`_widening_keeps_language`, a sufficient check): the widened states may be the
    targets of other sources, or of ``s`` at other times, and each entry must still accept
    only words of its source's language.  E.g. for
    ``G(a | (!b U (b U (c R !b))))`` the state that waits for ``c ∧ ¬b`` can mark its
    ``a``-loop, since the initial part could have jumped to ``G a`` then, which saves the
    ``G a`` state (Owl's portfolio has 9 states, we had 10).

    Good for MDPs: with ``L(A') = L(A)``, ``A'`` is good for MDPs whenever ``A`` is:
    every accepting run of ``A`` accepts in ``A'`` (``Pmax`` cannot drop), and every
    accepting run of ``A'`` reads a word of ``L(A)`` (``Pmax`` cannot exceed the language's
    probability).  Dropping ``s ⇒ d1`` then keeps it as step 2 of
    :func:`reduce_by_delayed_simulation` does (the inclusion is checked in ``A'``).  Each
    widening is kept only when the result shrunk by ``shrink`` (trim and merge, from
    :mod:`ltlsynth.automata.minimise`, which imports this module) has fewer states.
    """
    part = aut.accepting_part
    if part is None or not aut.jumps or len(part) > DELAYED_MAX_STATES:
        return aut
    if aut.num_sets == 0 or aut.state_based or not aut.is_product_ready():
        return aut  # marks copied onto some of a state's edges would break a state-based shape
    budget = [WIDEN_MAX_NODES]
    improved = True
    while improved and budget[0] > 0:
        improved = False
        by_src: dict[int, list[int]] = {}
        for s, d in aut.jumps:
            by_src.setdefault(s, []).append(d)
        succ: list[list[int]] = [list(aut.jumps_from[q]) for q in range(aut.num_states)]
        for e in aut.edges:
            succ[e.src].append(e.dst)
        everything = len(reachable(succ, aut.initial))
        for s, ts in sorted(by_src.items()):
            for d1 in sorted(set(ts)):
                # Only a jump without which some state is unreachable is worth the checks.
                succ[s].remove(d1)
                orphans = len(reachable(succ, aut.initial)) < everything
                succ[s].append(d1)
                if not orphans:
                    continue
                for d2 in sorted(set(ts)):
                    if d1 == d2 or budget[0] <= 0:
                        continue
                    edges = _transferred_marks(aut, d1, d2)
                    if edges is None:
                        continue
                    wide = aut.with_(edges=edges)
                    if not included(wide, d1, d2):
                        continue
                    cand = wide.with_(jumps=tuple(j for j in aut.jumps if j != (s, d1)))
                    cand = shrink(cand)
                    if cand.num_states >= aut.num_states:
                        continue
                    if not _widening_keeps_language(aut, wide, budget):
                        continue
                    aut = cand
                    improved = True
                    break
                if improved:
                    break
            if improved:
                break
    return aut
