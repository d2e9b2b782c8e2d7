"""LTL to product-ready limit-deterministic Büchi automata (LDBA).

Every automaton built here has exactly one initial state, is letter-deterministic everywhere,
and expresses all nondeterminism as explicit jumps (ε-edges) from the initial part into the
deterministic accepting part, which holds every marked edge.  The RL product takes jumps as
extra actions of the agent (Hasanbeig et al., LCNFQ, Def. 3.1).

Portfolio (in the spirit of Owl's: Křetínský, Meggendorfer, Sickert, CAV'18 and ATVA'18):

* when the tableau TGBA (:mod:`ltlsynth.automata.translate`) needs no acceptance set — every
  infinite run accepts, as for safety formulas — its subset construction is exact (an
  infinite run exists iff the subsets never run empty, by König's lemma): a deterministic
  automaton, all of it the accepting part;
* ``G F ψ`` with ``ψ`` co-safe: the deterministic automaton of ``F ψ`` restarted with a mark at
  each success, a deterministic Büchi automaton;
* ``F G ψ`` with ``G ψ`` safe: one waiting state that jumps into the deterministic safety
  automaton of ``G ψ``, every edge of which is accepting;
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

from collections import deque
from collections.abc import Hashable, Iterable

from ltlsynth.automata import guards as Gd
from ltlsynth.automata import minimise as Mn
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.translate import DEFAULT_MAX_STATES, is_cosafety, is_safety, tgba_of
from ltlsynth.errors import ResourceLimitError
from ltlsynth.ltl.formula import FALSE, F, Formula, G

__all__ = ["empty_ldba", "ldba_of", "semi_determinise", "subset_automaton"]


def _classes(guards: Iterable[int], full: int) -> list[int]:
    """Partition the valuations into the classes no guard distinguishes."""
    parts = [full]
    for g in dict.fromkeys(guards):
        nxt = []
        for c in parts:
            a = c & g
            if a and a != c:
                nxt.append(a)
                nxt.append(c & ~g)
            else:
                nxt.append(c)
        parts = nxt
    return parts


def _low(c: int) -> int:
    return (c & -c).bit_length() - 1


class _Builder:
    """Numbers output states in BFS order and enforces the state budget."""

    def __init__(self, what: str, max_states: int) -> None:
        self.what, self.max_states = what, max_states
        self.index: dict[Hashable, int] = {}
        self.keys: list[Hashable] = []
        self.queue: deque[Hashable] = deque()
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
    stack = [q for q in range(n) if bad[q]]
    while stack:
        q = stack.pop()
        for p in pred[q]:
            if not bad[p]:
                bad[p] = True
                stack.append(p)
    return [not b for b in bad]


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
        es = [e for q in sorted(s) for e in out[q]]  # type: ignore[attr-defined]
        succ: dict[frozenset[int], int] = {}
        for c in _classes((e.guard for e in es), full):
            v = _low(c)
            d = key(frozenset(e.dst for e in es if e.guard >> v & 1))
            if d:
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
    comp, acc_sccs = Mn.accepting_sccs(t)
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
        tag = key[0]  # type: ignore[index]
        if tag == "D":
            q = key[1]  # type: ignore[index]
            for e in out[q]:
                b.edge(src, e.guard, b.node(("D", e.dst)), e.marks)
        elif tag == "C":
            q = key[1]  # type: ignore[index]
            c = comp[q]
            for e in out[q]:
                if comp[e.dst] == c:
                    b.edge(src, e.guard, b.node(("C", e.dst)), e.marks)
        elif tag == "S":
            s: frozenset[int] = key[1]  # type: ignore[index]
            order = sorted(s)
            es = [e for q in order for e in out[q]]
            succ: dict[Hashable, int] = {}
            for cl in _classes((e.guard for e in es), full):
                v = _low(cl)
                d = frozenset(e.dst for e in es if e.guard >> v & 1)
                if d:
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
            _, c, r, bs, lvl = key  # type: ignore[misc]
            es = [e for q in sorted(r) for e in out[q] if comp[e.dst] == c]
            succ2: dict[Hashable, tuple[int, bool]] = {}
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
                g0, _ = succ2.get(dk, (0, hit))
                succ2[dk] = (g0 | cl, hit)
            for dk, (g, hit) in succ2.items():
                b.edge(src, g, b.node(dk), allm if hit else frozenset())
    n = len(b.keys)
    acc = frozenset(i for i, key in enumerate(b.keys) if key[0] != "S")  # type: ignore[index]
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


def _fg_safety(f: Formula, max_states: int) -> Automaton:
    """``F G ψ``: a waiting state with a jump into the safety automaton of ``G ψ``."""
    t, _, _ = tgba_of(f.arg, max_states=max_states)  # type: ignore[attr-defined]
    s = subset_automaton(Mn.trim(t), what=str(f), max_states=max_states)
    s = Mn.minimise(s)
    if s.num_states == 0:
        return empty_ldba(s.aps)
    n = s.num_states
    shift = [Edge(e.src + 1, e.guard, e.dst + 1, e.marks) for e in s.edges]
    full = Gd.full(s.num_aps)
    return Automaton(
        aps=s.aps,
        num_states=n + 1,
        initial=(0,),
        edges=(Edge(0, full, 0), *shift),
        num_sets=1,
        jumps=((0, s.initial[0] + 1),),
        accepting_part=frozenset(range(1, n + 1)),
    )


def ldba_of(
    f: Formula, *, max_states: int = DEFAULT_MAX_STATES, minimise: bool = True
) -> Automaton:
    """Build a product-ready LDBA for an NNF formula (see the module docstring's portfolio)."""
    what = str(f)
    if f is FALSE:
        return empty_ldba(tuple(sorted(f.aps())))
    if isinstance(f, G) and isinstance(f.arg, F) and is_cosafety(f.arg):
        d, sinks = _cosafety_dfa(f.arg, max_states)
        a = d if d.initial[0] in sinks else _restart_on_success(d, sinks)
    elif isinstance(f, F) and isinstance(f.arg, G) and is_safety(f.arg):
        a = _fg_safety(f, max_states)
    else:
        t, _, _ = tgba_of(f, max_states=max_states)
        t = Mn.minimise(t) if minimise else Mn.trim(t)
        if t.num_states == 0:
            return empty_ldba(t.aps)
        if t.num_sets == 0:
            a = subset_automaton(t, what=what, max_states=max_states)
        elif t.is_deterministic():
            a = t.with_(accepting_part=frozenset(range(t.num_states)))
        else:
            a = semi_determinise(t, what=what, max_states=max_states)
    if minimise:
        a = Mn.minimise(a)
    if a.num_states == 0:
        return empty_ldba(a.aps)
    return a
