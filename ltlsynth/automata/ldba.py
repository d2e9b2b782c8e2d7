"""LTL to product-ready limit-deterministic Büchi automata (LDBA).

Every automaton built here has exactly one initial state, is letter-deterministic everywhere,
and expresses all nondeterminism as explicit jumps (ε-edges) from the initial part into the
deterministic accepting part, which holds every marked edge.  The RL product takes jumps as
extra actions of the agent (Hasanbeig et al., LCNFQ, Def. 3.1).

Portfolio (in the spirit of Owl's: Křetínský, Meggendorfer, Sickert, CAV'18 and ATVA'18):

* when the tableau TGBA (:mod:`ltlsynth.automata.tableau`) needs no acceptance set — every
  infinite run accepts, as for safety formulas — its subset construction is exact (an
  infinite run exists iff the subsets never run empty, by König's lemma): a deterministic
  automaton, all of it the accepting part;
* ``G F ψ`` with ``ψ`` co-safe: the deterministic automaton of ``F ψ`` restarted with a mark at
  each success, a deterministic Büchi automaton;
* ``F G ψ`` with ``G ψ`` safe: one waiting state that jumps into the deterministic safety
  automaton of ``G ψ``, every edge of which is accepting;
* ``G ψ`` with ``ψ`` co-safe: a deterministic Büchi automaton, the breakpoint construction on
  af (:func:`ltlsynth.automata.af.g_cosafety_dba`);
* a formula of the Π2 fragment (every ``F U M`` co-safe: ``G (a | F b)``, ``(F a) W b``): a
  deterministic Büchi automaton, the breakpoint construction on unfolded af-states of Owl's
  portfolio (:func:`ltlsynth.automata.pi2.pi2_dba`), within a budget set by the best
  candidate so far;
* for every formula, the asymmetric LDBA of the Master Theorem (Esparza, Křetínský, Sickert,
  LICS'18; :func:`ltlsynth.automata.af.asymmetric_ldba`), when its guesses stay few;
* a deterministic TGBA is its own LDBA;
* otherwise the breakpoint semi-determinisation of the TGBA (Courcoubetis, Yannakakis, JACM
  1995; as in Seminator, Blahoudek et al. CAV'17, and Owl's nba2ldba), made product-ready by
  running the initial part as a subset construction:

  - initial part: subsets ``S`` of TGBA states, letter-deterministic.  A subset holding a state
    whose language is universal is that state; a singleton ``{q}`` whose forward closure is
    deterministic is a copy of ``q`` (so co-safety formulas and deterministic regions come out
    deterministic, without jumps);
  - jumps: from ``S``, one per state ``q`` of ``S`` in an accepting SCC ``C``: to a copy of ``q``
    inside ``C`` when ``C`` is internally deterministic, else to the breakpoint state
    ``({q}, ∅, 0)`` of ``C``;
  - breakpoint states ``(R, B, l)``: ``R`` the states of ``C`` reachable (inside ``C``), ``B ⊆ R``
    those reached through an edge of set ``l`` since the last breakpoint; when ``B`` catches
    up with ``R`` the edge is accepting (it carries every set) and the level moves on.

  Jumping to the singleton ``{q}`` rather than to ``S ∩ C`` matters: a state of ``S ∩ C`` with
  a non-accepting infinite future would block ``B`` from ever catching up.  Correctness: if an
  accepting run ``ρ`` stays in ``C`` and the breakpoint run jumped at ``ρ(t)`` stalls at level
  ``l`` after its last breakpoint, jump again just after ``ρ`` next takes an edge of set ``l``;
  the new run's ``R`` is inside the old run's ``B``, hence strictly smaller than the old ``R``
  from then on.  So at most ``|C|`` such jumps can all fail, and some jump succeeds; the
  subsets hold ``ρ(t)`` at every time, so every such jump is offered.
"""

from __future__ import annotations

import contextlib
from collections import deque
from collections.abc import Hashable
from typing import Any, cast

from ltlsynth import limits
from ltlsynth.automata import graphs as Gr
from ltlsynth.automata import guards as Gd
from ltlsynth.automata import minimise as Mn
from ltlsynth.automata.af import MAX_GUESSES, asymmetric_ldba, g_cosafety_dba
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.constructors import is_cosafety, is_safety, suspendable
from ltlsynth.automata.pi2 import pi2_candidate
from ltlsynth.automata.tableau import DEFAULT_MAX_STATES, tgba_of
from ltlsynth.automata.transform import lift_aps
from ltlsynth.errors import ResourceLimitError
from ltlsynth.ltl.formula import FALSE, And, F, Formula, G, Or

__all__ = ["empty_ldba", "ldba_of", "semi_determinise", "subset_automaton"]


#: The letter classes of a set of guards (one implementation, in guards.py).
_classes = Gd.letter_classes


def _low(c: int) -> int:
    return (c & -c).bit_length() - 1


class _Builder:
    """Numbers output states in BFS order and enforces the state budget."""

    def __init__(self, what: str, max_states: int) -> None:
        self.what, self.max_states = what, max_states
        # Keys are tuples of several shapes; Any keeps the unpacking sites readable.
        self.index: dict[Any, int] = {}
        self.keys: list[Any] = []
        self.queue: deque[Any] = deque()
        self.edges: list[Edge] = []
        self.jumps: list[tuple[int, int]] = []

    def node(self, key: Hashable) -> int:
        x = self.index.get(key)
        if x is None:
            if len(self.keys) >= self.max_states:
                raise ResourceLimitError(
                    f"the automaton of {self.what} exceeds {self.max_states} states "
                    "(raise max_states / --max-states to allow more)"
                )
            x = self.index[key] = len(self.keys)
            self.keys.append(key)
            self.queue.append(key)
        return x

    def edge(self, src: int, guard: int, dst: int, marks: frozenset[int] = frozenset()) -> None:
        self.edges.append(Edge(src, guard, dst, marks))
        limits.check_edges(len(self.edges), self.what)  # the edge and time budget


def _universal_states(t: Automaton) -> set[int]:
    """States with a self-loop reading every letter and carrying every set (language Σ^ω)."""
    full, allm = Gd.full(t.num_aps), frozenset(range(t.num_sets))
    return {e.src for e in t.edges if e.src == e.dst and e.guard == full and e.marks >= allm}


def _deterministic_closure(t: Automaton) -> list[bool]:
    """Which states reach only letter-deterministic states (themselves included)."""
    n = t.num_states
    bad = [False] * n
    for q in range(n):
        seen = 0
        for e in t.out[q]:
            if seen & e.guard:
                bad[q] = True
                break
            seen |= e.guard
    pred: list[list[int]] = [[] for _ in range(n)]
    for e in t.edges:
        pred[e.dst].append(e.src)
    return [not b for b in Gr.spread(pred, bad)]


def subset_automaton(
    t: Automaton, *, what: str = "the formula", max_states: int = DEFAULT_MAX_STATES
) -> Automaton:
    """Determinise a TGBA whose every infinite run accepts (``num_sets == 0``) by subsets.

    The result has one acceptance set carried by every edge, is deterministic, and is all
    accepting part.  Exact by König's lemma: finitely branching, so the subsets stay
    non-empty forever iff some run is infinite.
    """
    if t.num_sets != 0:
        raise ValueError("subset_automaton needs an automaton without acceptance sets")
    full = Gd.full(t.num_aps)
    b = _Builder(what, max_states)
    if not t.initial:
        return empty_ldba(t.aps)
    universal = _universal_states(t)

    def key(s: frozenset[int]) -> frozenset[int]:
        u = s & universal
        return frozenset({min(u)}) if u else s

    b.node(key(frozenset(t.initial)))
    out = t.out
    mark = frozenset({0})
    while b.queue:
        s = b.queue.popleft()
        src = b.index[s]
        succ: dict[frozenset[int], int] = {}
        for d0, c in Gd.split_by_targets(
            ((e.guard, e.dst) for q in sorted(s) for e in out[q]), full
        ).items():
            d = key(d0)
            succ[d] = succ.get(d, 0) | c
        for d, g in succ.items():
            b.edge(src, g, b.node(d), mark)
    n = len(b.keys)
    return Automaton(
        aps=t.aps,
        num_states=n,
        initial=(0,),
        edges=tuple(b.edges),
        num_sets=1,
        accepting_part=frozenset(range(n)),
    )


def empty_ldba(aps: tuple[str, ...]) -> Automaton:
    """The product-ready automaton of ``false``: one state, no edges."""
    return Automaton(
        aps=aps, num_states=1, initial=(0,), edges=(), num_sets=1, accepting_part=frozenset({0})
    )


def semi_determinise(
    t: Automaton, *, what: str = "the formula", max_states: int = DEFAULT_MAX_STATES
) -> Automaton:
    """Build a product-ready LDBA from a TGBA (see the module docstring for the construction).

    ``t`` should be trimmed (:func:`ltlsynth.automata.minimise.trim`).  A TGBA without
    acceptance sets is treated as having one set carried by every edge.
    """
    if not t.initial or t.num_states == 0:
        return empty_ldba(t.aps)
    if t.num_sets == 0:
        t = t.with_(
            edges=tuple(Edge(e.src, e.guard, e.dst, frozenset({0})) for e in t.edges), num_sets=1
        )
    k = t.num_sets
    allm = frozenset(range(k))
    full = Gd.full(t.num_aps)
    out = t.out
    comp, acc_sccs = Gr.accepting_sccs(t)
    universal = _universal_states(t)
    det = _deterministic_closure(t)
    # Is each accepting SCC deterministic on its internal edges?
    scc_det: dict[int, bool] = {c: True for c in acc_sccs}
    for q in range(t.num_states):
        c = comp[q]
        if c not in scc_det or not scc_det[c]:
            continue
        seen = 0
        for e in out[q]:
            if comp[e.dst] != c:
                continue
            if seen & e.guard:
                scc_det[c] = False
                break
            seen |= e.guard
    b = _Builder(what, max_states)

    def subset_key(s: frozenset[int]) -> Hashable:
        u = s & universal
        if u:
            return ("D", min(u))
        if len(s) == 1:
            (q,) = s
            if det[q]:
                return ("D", q)
        return ("S", s)

    b.node(subset_key(frozenset(t.initial)))
    while b.queue:
        key = b.queue.popleft()
        src = b.index[key]
        tag = key[0]
        if tag == "D":
            q = key[1]
            for e in out[q]:
                b.edge(src, e.guard, b.node(("D", e.dst)), e.marks)
        elif tag == "C":
            q = key[1]
            c = comp[q]
            for e in out[q]:
                if comp[e.dst] == c:
                    b.edge(src, e.guard, b.node(("C", e.dst)), e.marks)
        elif tag == "S":
            s: frozenset[int] = key[1]
            order = sorted(s)
            succ: dict[Hashable, int] = {}
            pairs = ((e.guard, e.dst) for q in order for e in out[q])
            for d, cl in Gd.split_by_targets(pairs, full).items():
                dk = subset_key(d)
                succ[dk] = succ.get(dk, 0) | cl
            for dk, g in succ.items():
                b.edge(src, g, b.node(dk))
            for q in order:
                c = comp[q]
                if c not in acc_sccs:
                    continue
                if det[q]:
                    target: Hashable = ("D", q)
                elif scc_det[c]:
                    target = ("C", q)
                else:
                    target = ("B", c, frozenset({q}), frozenset(), 0)
                b.jumps.append((src, b.node(target)))
        else:  # breakpoint state
            _, c, r, bs, lvl = key
            es = [e for q in sorted(r) for e in out[q] if comp[e.dst] == c]
            # Keyed by (successor, hit): with one acceptance set a breakpoint edge and an
            # ordinary one can reach the same successor (R, ∅, l); they must stay apart,
            # one marked and one not, or the last class read would decide both marks.
            succ2: dict[tuple[Hashable, bool], int] = {}
            for cl in _classes((e.guard for e in es), full):
                v = _low(cl)
                r2 = frozenset(e.dst for e in es if e.guard >> v & 1)
                if not r2:
                    continue
                b2 = frozenset(
                    e.dst for e in es if e.guard >> v & 1 and (e.src in bs or lvl in e.marks)
                )
                hit = b2 == r2
                dk = ("B", c, r2, frozenset() if hit else b2, (lvl + 1) % k if hit else lvl)
                succ2[dk, hit] = succ2.get((dk, hit), 0) | cl
            for (dk, hit), g in succ2.items():
                b.edge(src, g, b.node(dk), allm if hit else frozenset())
    n = len(b.keys)
    acc = frozenset(i for i, key in enumerate(b.keys) if key[0] != "S")
    return Automaton(
        aps=t.aps,
        num_states=n,
        initial=(0,),
        edges=tuple(b.edges),
        num_sets=k,
        jumps=tuple(dict.fromkeys(b.jumps)),
        accepting_part=acc,
    )


def _restart_on_success(d: Automaton, success: set[int]) -> Automaton:
    """Redirect edges into ``success`` states to the initial state, marked (GF of co-safety)."""
    q0 = d.initial[0]
    edges = []
    for e in d.edges:
        if e.dst in success:
            edges.append(Edge(e.src, e.guard, q0, frozenset({0})))
        elif e.src not in success:
            edges.append(Edge(e.src, e.guard, e.dst))
    n = d.num_states
    return Mn.trim(d.with_(edges=tuple(edges), num_sets=1, accepting_part=frozenset(range(n))))


def _cosafety_dfa(f: Formula, max_states: int) -> tuple[Automaton, set[int]]:
    """The deterministic automaton of a co-safe formula and its accepting sink states."""
    t, _, _ = tgba_of(f, max_states=max_states)
    t = Mn.trim(t)
    a = semi_determinise(t, what=str(f), max_states=max_states)
    a = Mn.trim(a)
    full, allm = Gd.full(a.num_aps), frozenset(range(a.num_sets))
    sinks = {e.src for e in a.edges if e.src == e.dst and e.guard == full and e.marks >= allm}
    return a, sinks


def _fg_safety(f: Formula, max_states: int, *, late: bool = False) -> Automaton:
    """``F G ψ``: a waiting state with a jump into the safety automaton of ``G ψ``.

    ``f.arg`` may also be a conjunction of ``G`` formulas (a ``G`` formula all the same).

    With ``late``, the jumps go to the successors ``δ(s0, σ)`` of the safety automaton's
    initial state instead of ``s0`` itself (``s0`` then often becomes unreachable).  Sound
    because ``G ψ`` is suffix-closed: ``σ w ⊨ G ψ`` implies ``w ⊨ G ψ``, so every word
    accepted from ``δ(s0, σ)`` satisfies ``G ψ``; complete because a run that would jump to
    ``s0`` at time ``t`` can jump to ``δ(s0, w_t)`` at time ``t + 1``.  Good for MDPs for the
    same reason: a scheduler that jumps to ``s0`` after some history can instead wait one
    step and jump to the successor for the label it has then seen, and from there the two
    product runs coincide.
    """
    t, _, _ = tgba_of(f.arg, max_states=max_states)  # type: ignore[attr-defined]
    s = subset_automaton(Mn.trim(t), what=str(f), max_states=max_states)
    s = Mn.minimise(s)
    if s.num_states == 0:
        return empty_ldba(s.aps)
    n = s.num_states
    shift = [Edge(e.src + 1, e.guard, e.dst + 1, e.marks) for e in s.edges]
    full = Gd.full(s.num_aps)
    s0 = s.initial[0]
    targets = sorted({e.dst for e in s.out[s0]}) if late else [s0]
    return Automaton(
        aps=s.aps,
        num_states=n + 1,
        initial=(0,),
        edges=(Edge(0, full, 0), *shift),
        num_sets=1,
        jumps=tuple((0, d + 1) for d in targets),
        accepting_part=frozenset(range(1, n + 1)),
    )


def _is_wait(a: Automaton, q: int) -> bool:
    """Whether ``q`` only loops on every letter without marks (the waiting state of ``F G``)."""
    es = a.out[q]
    return len(es) == 1 and es[0].dst == q and es[0].guard == Gd.full(a.num_aps) and not es[0].marks


def _entries(a: Automaton) -> list[int] | None:
    """Accepting-part states to jump to at any time for a prefix-invariant formula's LDBA."""
    q0 = a.initial[0]
    if a.accepting_part is not None and q0 in a.accepting_part:
        return [q0]
    if _is_wait(a, q0):
        return list(a.jumps_from[q0])
    return None


def union_ldba(
    parts: list[Automaton],
    prefix_invariant: list[bool],
    *,
    what: str = "the formula",
    max_states: int = DEFAULT_MAX_STATES,
) -> Automaton:
    """The product-ready LDBA of a disjunction, from product-ready LDBAs of its disjuncts.

    The initial part runs the disjuncts side by side (tuples of their states, ``None`` once a
    disjunct has no run), letter-deterministically; from a tuple, a run may jump wherever one
    of its components may jump, or into the accepting-part state a component is in.  The
    accepting parts are kept as disjoint copies.  A disjunct whose language is
    prefix-invariant (``G F ψ``, ``F G ψ``, ...) is not tracked: its entry states are offered
    as jumps from every tuple, which is exact because entering it later loses nothing.
    """
    aps = tuple(sorted({p for a in parts for p in a.aps}))
    parts = [lift_aps(a, aps) for a in parts]
    full = Gd.full(len(aps))
    tracked, loose = [], []
    for a, inv in zip(parts, prefix_invariant, strict=True):
        ent = _entries(a) if inv else None
        if ent is None:
            tracked.append(a)
        else:
            loose.append((a, ent))
    b = _Builder(what, max_states)
    # Accepting parts first (copies), keyed by (part number, state).
    allp = tracked + [a for a, _ in loose]
    k = max(a.num_sets for a in allp)

    def widen(m: frozenset[int], a: Automaton) -> frozenset[int]:
        # A part with fewer sets than k: its edge sets 0..j-1 stand; the missing ones are
        # implied by set 0 (all of a degeneralised-equivalent run's marks), so copy set 0.
        if a.num_sets == k or not m:
            return m
        return m | frozenset(range(a.num_sets, k)) if 0 in m else m

    def acc_node(i: int, q: int) -> int:
        return b.node(("A", i, q))

    loose_entries = [(len(tracked) + j, ent) for j, (_, ent) in enumerate(loose)]
    init = tuple(a.initial[0] for a in tracked)
    b.node(("T", init))
    while b.queue:
        key = b.queue.popleft()
        src = b.index[key]
        if key[0] == "A":
            _, i, q = key
            a = allp[i]
            for e in a.out[q]:
                b.edge(src, e.guard, acc_node(i, e.dst), widen(e.marks, a))
            continue
        tup = key[1]
        es = [(j, e) for j, x in enumerate(tup) if x is not None for e in tracked[j].out[x]]
        succ: dict[tuple[int | None, ...], int] = {}
        for cl in _classes((e.guard for _, e in es), full):
            v = _low(cl)
            nxt: list[int | None] = [None] * len(tup)
            for j, e in es:
                if e.guard >> v & 1:
                    nxt[j] = e.dst
            t2 = tuple(nxt)
            if any(x is not None for x in t2) or loose:
                succ[t2] = succ.get(t2, 0) | cl
        for t2, g in succ.items():
            b.edge(src, g, b.node(("T", t2)))
        for j, x in enumerate(tup):
            if x is None:
                continue
            a = tracked[j]
            if a.accepting_part is not None and x in a.accepting_part:
                b.jumps.append((src, acc_node(j, x)))
            for d in a.jumps_from[x]:
                b.jumps.append((src, acc_node(j, d)))
        for i, ent in loose_entries:
            for d in ent:
                b.jumps.append((src, acc_node(i, d)))
    n = len(b.keys)
    return Automaton(
        aps=aps,
        num_states=n,
        initial=(0,),
        edges=tuple(b.edges),
        num_sets=k,
        jumps=tuple(dict.fromkeys(b.jumps)),
        accepting_part=frozenset(i for i, key in enumerate(b.keys) if key[0] == "A"),
    )


def product_ldba(
    parts: list[Automaton], *, what: str = "the formula", max_states: int = DEFAULT_MAX_STATES
) -> Automaton | None:
    """The product-ready LDBA of a conjunction, when at most one conjunct is not deterministic.

    Tuples of states, generalised acceptance with the conjuncts' sets side by side; a tuple is
    in the accepting part when every component is, and only those tuples' edges keep marks
    (before that the run has finitely many steps).  Jumps are the one nondeterministic
    conjunct's.  Returns ``None`` when two conjuncts need jumps.
    """
    aps = tuple(sorted({p for a in parts for p in a.aps}))
    parts = [lift_aps(a, aps) for a in parts]
    if sum(not a.is_deterministic() for a in parts) > 1:
        return None
    full = Gd.full(len(aps))
    offs, k = [], 0
    for a in parts:
        offs.append(k)
        k += a.num_sets
    # A deterministic conjunct is a DBA as a whole: all of it counts as accepting part.
    accs = [
        frozenset(range(a.num_states))
        if a.accepting_part is None or a.is_deterministic()
        else a.accepting_part
        for a in parts
    ]
    b = _Builder(what, max_states)
    b.node(tuple(a.initial[0] for a in parts))
    while b.queue:
        tup = cast(tuple[int, ...], b.queue.popleft())
        src = b.index[tup]
        in_acc = all(x in acc for x, acc in zip(tup, accs, strict=True))
        es = [(j, e) for j, x in enumerate(tup) for e in parts[j].out[x]]
        succ: dict[tuple[tuple[int, ...], frozenset[int]], int] = {}
        for cl in _classes((e.guard for _, e in es), full):
            v = _low(cl)
            nxt = list(tup)
            hit = [False] * len(nxt)
            marks: set[int] = set()
            for j, e in es:
                if e.guard >> v & 1:
                    nxt[j] = e.dst
                    hit[j] = True
                    if in_acc:
                        marks.update(offs[j] + m for m in e.marks)
            if all(hit):
                key = (tuple(nxt), frozenset(marks))
                succ[key] = succ.get(key, 0) | cl
        for (t2, fm), g in succ.items():
            b.edge(src, g, b.node(t2), fm)
        for j, x in enumerate(tup):
            for y in parts[j].jumps_from[x]:
                t3 = list(tup)
                t3[j] = y
                b.jumps.append((src, b.node(tuple(t3))))
    acc = frozenset(
        i
        for i, key in enumerate(b.keys)
        if all(x in a for x, a in zip(cast(tuple[int, ...], key), accs, strict=True))
    )
    return Automaton(
        aps=aps,
        num_states=len(b.keys),
        initial=(0,),
        edges=tuple(b.edges),
        num_sets=max(k, 1),
        jumps=tuple(dict.fromkeys(b.jumps)),
        accepting_part=acc,
    )


def _round_robin(dfas: list[tuple[Automaton, set[int]]], what: str, max_states: int) -> Automaton:
    """``GF ψ1 & ... & GF ψn`` (ψi co-safe): wait for ψ1, then ψ2, ...; a full round is marked."""
    aps = tuple(sorted({p for a, _ in dfas for p in a.aps}))
    dfas = [(lift_aps(a, aps), s) for a, s in dfas]
    n = len(dfas)
    b = _Builder(what, max_states)
    b.node((0, dfas[0][0].initial[0]))
    while b.queue:
        i, q = cast(tuple[int, int], b.queue.popleft())
        src = b.index[(i, q)]
        a, sinks = dfas[i]
        for e in a.out[q]:
            if e.dst in sinks:
                j = (i + 1) % n
                b.edge(
                    src,
                    e.guard,
                    b.node((j, dfas[j][0].initial[0])),
                    frozenset({0}) if j == 0 else frozenset(),
                )
            else:
                b.edge(src, e.guard, b.node((i, e.dst)))
    m = len(b.keys)
    return Automaton(
        aps=aps,
        num_states=m,
        initial=(0,),
        edges=tuple(b.edges),
        num_sets=1,
        accepting_part=frozenset(range(m)),
    )


def _prefix_invariant(f: Formula) -> bool:
    return suspendable(f)


def _fg_safe(f: Formula) -> bool:
    """``F G ψ`` with ``G ψ`` safe; ``F (G ψ1 & G ψ2 & ...)`` counts (it is ``F G (ψ1 & ...)``)."""
    if not isinstance(f, F) or not is_safety(f.arg):
        return False
    g = f.arg
    return isinstance(g, G) or (isinstance(g, And) and all(isinstance(x, G) for x in g.args))


def _gf_cosafety(f: Formula) -> bool:
    return isinstance(f, G) and isinstance(f.arg, F) and is_cosafety(f.arg)


def _general(f: Formula, max_states: int, minimise: bool) -> Automaton:
    what = str(f)
    t, _, _ = tgba_of(f, max_states=max_states)
    t = Mn.minimise(t) if minimise else Mn.trim(t)
    if t.num_states == 0:
        return empty_ldba(t.aps)
    if t.num_sets == 0:
        return subset_automaton(t, what=what, max_states=max_states)
    if t.is_deterministic():
        return t.with_(accepting_part=frozenset(range(t.num_states)))
    return semi_determinise(t, what=what, max_states=max_states)


#: The LDBAs built so far in the current top-level :func:`ldba_of` call, by (formula,
#: state budget, minimise, jump sharing on): a conjunct's automaton is asked for again by the
#: F G merge and by products of the same conjuncts, and every construction is deterministic.
_BUILT: list[dict[tuple[Any, ...], Automaton]] = []


def ldba_of(
    f: Formula, *, max_states: int = DEFAULT_MAX_STATES, minimise: bool = True
) -> Automaton:
    """Build a product-ready LDBA for an NNF formula (see the module docstring's portfolio).

    Every applicable construction is tried, the smallest result wins; the general one runs
    last with a state budget derived from the best result so far, so that a blow-up it would
    suffer is cut short.  Within one call, the automaton of a subformula asked for twice is
    built once (the same automaton: the constructions are deterministic).
    """
    key = (f, max_states, minimise, Mn.sharing_on())
    if _BUILT:
        memo = _BUILT[-1]
        got = memo.get(key)
        if got is None:
            got = memo[key] = _ldba_of(f, max_states=max_states, minimise=minimise)
        return got
    _BUILT.append({})
    try:
        return _ldba_of(f, max_states=max_states, minimise=minimise)
    finally:
        _BUILT.pop()


def _ldba_of(f: Formula, *, max_states: int, minimise: bool) -> Automaton:
    """The body of :func:`ldba_of`."""
    what = str(f)
    if f is FALSE:
        return empty_ldba(tuple(sorted(f.aps())))
    cands: list[Automaton] = []

    def finish(a: Automaton) -> Automaton:
        a = Mn.minimise(a) if minimise else Mn.trim(a)
        return a if a.num_states else empty_ldba(a.aps)

    try:
        if _gf_cosafety(f):
            d, sinks = _cosafety_dfa(f.arg, max_states)  # type: ignore[attr-defined]
            if not d.initial:  # F ψ is unsatisfiable (ψ folds to false only after tableau)
                cands.append(empty_ldba(d.aps))
            else:
                cands.append(finish(d if d.initial[0] in sinks else _restart_on_success(d, sinks)))
        elif isinstance(f, G) and is_cosafety(f.arg):
            cands.append(finish(g_cosafety_dba(f, max_states=max_states)))
        elif _fg_safe(f):
            cands.append(finish(_fg_safety(f, max_states)))
            cands.append(finish(_fg_safety(f, max_states, late=True)))
        elif isinstance(f, And):
            if all(_gf_cosafety(a) for a in f.args):
                dfas = [_cosafety_dfa(a.arg, max_states) for a in f.args]  # type: ignore[attr-defined]
                if all(d.initial and d.initial[0] not in s for d, s in dfas):
                    cands.append(finish(_round_robin(dfas, what, max_states)))
            parts = [ldba_of(a, max_states=max_states, minimise=minimise) for a in f.args]
            p = product_ldba(parts, what=what, max_states=max_states)
            if p is not None:
                cands.append(finish(p))
            fgs = [a for a in f.args if _fg_safe(a)]
            if len(fgs) >= 2:
                # F G ψ1 & F G ψ2 = F G (ψ1 & ψ2): one jump instead of one per conjunct.
                merged = F(And(*(a.arg for a in fgs)))  # type: ignore[attr-defined]
                rest = [ldba_of(a, max_states=max_states, minimise=minimise) for a in f.args]
                rest = [r for a, r in zip(f.args, rest, strict=True) if a not in fgs]
                m = ldba_of(merged, max_states=max_states, minimise=minimise)
                p = product_ldba([m, *rest], what=what, max_states=max_states) if rest else m
                if p is not None:
                    cands.append(finish(p))
        elif isinstance(f, Or):
            parts = [ldba_of(a, max_states=max_states, minimise=minimise) for a in f.args]
            inv = [_prefix_invariant(a) for a in f.args]
            cands.append(finish(union_ldba(parts, inv, what=what, max_states=max_states)))
    except ResourceLimitError:
        if not cands:
            pass
    best = min(cands, key=lambda a: a.num_states, default=None)
    budget = max_states if best is None else min(max_states, max(64, 8 * best.num_states))
    # The guesses are what the asymmetric construction costs; with a small candidate in hand
    # a construction that needs thousands of them is cut short (deterministically).
    guesses = MAX_GUESSES if best is None else min(MAX_GUESSES, max(1024, 64 * best.num_states))
    # For safety and co-safety formulas both the asymmetric and the general construction
    # give deterministic weak automata, which minimise() makes minimal (Löding's
    # minimisation, minimise.merge_bisimilar): they tie, so only the cheaper one is built
    # (subsets for safety, af for co-safety; tests/test_delayed_simulation.py checks the tie).
    safe, cosafe = minimise and is_safety(f), minimise and is_cosafety(f)
    asym_done = False
    guessed = not safe
    for mu_form in (False, True):  # the Master Theorem's [X]ν form, Owl's [Y]μ remainder form
        with contextlib.suppress(ResourceLimitError):
            if guessed:  # without jumps both forms build the same automaton
                a = asymmetric_ldba(f, max_states=budget, max_guesses=guesses, mu_form=mu_form)
                guessed = bool(a.jumps)
                cands.append(finish(a))
                asym_done = True
                # On Owl's table form μ, where it wins, is at most 1.25 times form ν unminimised.
                budget = min(budget, 2 * a.num_states + 8)
    if cosafe and asym_done:
        return min(cands, key=lambda a: a.num_states)
    # Π2: a deterministic Büchi automaton (breakpoint on unfolded af-states), budgeted.
    # Skipped once the time is up: it unfolds before its first check, and it swallows
    # the time error like a lost candidate.
    if not safe and not _time_is_up():
        best = min(cands, key=lambda a: a.num_states, default=None)
        dba = pi2_candidate(f, None if best is None else best.num_states, max_states)
        if dba is not None:
            cands.append(finish(dba))
    best = min(cands, key=lambda a: a.num_states, default=None)
    budget = max_states if best is None else min(max_states, max(64, 8 * best.num_states))
    try:
        limits.check()
        cands.append(finish(_general(f, budget, minimise)))
    except ResourceLimitError:
        if best is None:
            raise
    return min(cands, key=lambda a: a.num_states)


def _time_is_up() -> bool:
    """Whether the current translation's time budget is spent (:func:`limits.check`)."""
    try:
        limits.check()
    except ResourceLimitError:
        return True
    return False
