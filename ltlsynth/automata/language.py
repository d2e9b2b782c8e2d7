"""Language checks: lasso membership, product, emptiness with a lasso witness, differences.

Comparisons with a formula (which need the translator) are in
:mod:`ltlsynth.automata.compare`.

All checks work on the generalised Büchi automata of :mod:`ltlsynth.automata.automaton`
(acceptance ``Inf(0) & ... & Inf(k-1)`` on transitions, ``k = 0`` accepting every infinite run)
including LDBA jumps, which are ε-edges: a run may take them without reading a letter, and they
carry no marks.  A run must read infinitely many letters, so a cycle made of jumps alone is not
an accepting run.

The emptiness check is the SCC-based one (Couvreur's idea, here with a plain iterative Tarjan
decomposition): the language is non-empty iff some reachable strongly connected component has
an internal letter edge and, for every acceptance set, an internal edge in that set.  Checks of
the form ``Inf(S_1) & ... & Inf(S_m) & Fin(j)`` (needed to complement deterministic automata)
drop the ``j``-marked edges before decomposing, since an accepting run eventually never takes
them.

A *lasso word* ``u·v^ω`` is given as two sequences of letters; a letter is a set of the names of
the true atomic propositions (names the automaton does not know are ignored; its APs that are
missing are false).  A mapping ``name -> bool`` is accepted as a letter too.
"""

from __future__ import annotations

import itertools
import random
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.graphs import reachable, sccs
from ltlsynth.automata.transform import lift_aps
from ltlsynth.errors import AutomatonError

if TYPE_CHECKING:
    pass

__all__ = [
    "Counterexample",
    "LanguageCheck",
    "Letter",
    "accepts",
    "complete",
    "find_accepting_lasso",
    "intersects",
    "is_empty",
    "isomorphic",
    "jumps_deterministic",
    "product",
]

#: A letter: the set of names of the true atomic propositions (or a ``name -> bool`` mapping).
Letter = Iterable[str] | Mapping[str, bool]
Word = tuple[frozenset[str], ...]

# A graph for the SCC algorithms: succ[x] = list of (dst, mark bitmask, guard or None for a jump).
_Succ = list[list[tuple[int, int, int | None]]]


# ===================================================================== SCC machinery
def _tarjan(
    succ: _Succ, roots: Iterable[int], allowed: Callable[[int, int], bool]
) -> list[list[int]]:
    """Return the SCCs reachable from ``roots`` over the allowed edges (iterative Tarjan)."""
    adj = [[e[0] for i, e in enumerate(edges) if allowed(x, i)] for x, edges in enumerate(succ)]
    return sccs(adj, roots)


def _reachable(succ: _Succ, roots: Iterable[int]) -> list[int]:
    return reachable([[d for d, _, _ in edges] for edges in succ], roots)


def _accepting_component(
    succ: _Succ, init: Sequence[int], need: int, fin: int = 0
) -> tuple[set[int], Callable[[int, int], bool]] | None:
    """Find a reachable SCC with a letter edge whose marks cover ``need`` avoiding ``fin`` marks.

    ``need`` and ``fin`` are mark bitmasks; an edge with a mark in ``fin`` is removed (this decides
    ``Inf(need) & Fin(fin)`` where ``Fin`` of a mask means every set in it is seen finitely
    often).  Returns the component and the edge predicate used inside it.
    """
    reach = _reachable(succ, init)

    def allowed(x: int, i: int) -> bool:
        return not (succ[x][i][1] & fin)

    for comp in _tarjan(succ, reach, allowed):
        members = set(comp)
        seen_marks, letter = 0, False
        for x in comp:
            for dst, mask, guard in succ[x]:
                if dst in members and not mask & fin:
                    seen_marks |= mask
                    letter = letter or guard is not None
        if letter and seen_marks & need == need:
            return members, allowed
    return None


def _pick(guard: int, rng: random.Random | None) -> int:
    """A valuation of ``guard``: the smallest one, or a random one when ``rng`` is given."""
    if rng is None:
        return (guard & -guard).bit_length() - 1
    vals = list(G.valuations(guard))
    return vals[rng.randrange(len(vals))]


def _bfs_path(
    succ: _Succ,
    starts: Iterable[int],
    goal: Callable[[int], bool],
    keep: Callable[[int, int], bool],
    rng: random.Random | None,
) -> tuple[int, list[tuple[int, int]]] | None:
    """Shortest path (as (node, edge index) steps) from ``starts`` to a node satisfying ``goal``."""
    parent: dict[int, tuple[int, int] | None] = {}
    queue: deque[int] = deque()
    for s in starts:
        if s not in parent:
            parent[s] = None
            queue.append(s)
    while queue:
        x = queue.popleft()
        if goal(x):
            path: list[tuple[int, int]] = []
            y = x
            while parent[y] is not None:
                step = parent[y]
                assert step is not None
                path.append(step)
                y = step[0]
            path.reverse()
            return x, path
        order = list(range(len(succ[x])))
        if rng is not None:
            rng.shuffle(order)
        for i in order:
            dst = succ[x][i][0]
            if dst not in parent and keep(x, i):
                parent[dst] = (x, i)
                queue.append(dst)
    return None


def _lasso_in(
    succ: _Succ,
    init: Sequence[int],
    comp: set[int],
    allowed: Callable[[int, int], bool],
    need: int,
    rng: random.Random | None = None,
) -> tuple[list[int], list[int]]:
    """Build a lasso (prefix valuations, loop valuations) that ends cycling inside ``comp``."""

    def letters(path: list[tuple[int, int]]) -> list[int]:
        out = []
        for x, i in path:
            guard = succ[x][i][2]
            if guard is not None:
                out.append(_pick(guard, rng))
        return out

    def inside(x: int, i: int) -> bool:
        return succ[x][i][0] in comp and allowed(x, i)

    found = _bfs_path(succ, init, comp.__contains__, lambda x, i: True, rng)
    assert found is not None
    entry, prefix_path = found
    cycle: list[tuple[int, int]] = []
    covered, has_letter, cur = 0, False, entry
    if rng is not None:
        # A random detour inside the component, so that sampled loops vary beyond the
        # shortest covering cycle.
        for _ in range(rng.randrange(2 * len(comp) + 3)):
            moves = [i for i in range(len(succ[cur])) if inside(cur, i)]
            i = rng.choice(moves)
            cycle.append((cur, i))
            covered |= succ[cur][i][1]
            has_letter = has_letter or succ[cur][i][2] is not None
            cur = succ[cur][i][0]
    while covered & need != need or not has_letter:
        missing = need & ~covered

        def good_edge(x: int, missing: int = missing) -> bool:
            return any(
                inside(x, i) and (succ[x][i][1] & missing if missing else succ[x][i][2] is not None)
                for i in range(len(succ[x]))
            )

        hit = _bfs_path(succ, [cur], good_edge, inside, rng)
        assert hit is not None
        x, path = hit
        cands = [
            i
            for i in range(len(succ[x]))
            if inside(x, i) and (succ[x][i][1] & missing if missing else succ[x][i][2] is not None)
        ]
        i = cands[0] if rng is None else rng.choice(cands)
        path.append((x, i))
        for y, j in path:
            covered |= succ[y][j][1]
            has_letter = has_letter or succ[y][j][2] is not None
        cycle.extend(path)
        cur = succ[x][i][0]
    back = _bfs_path(succ, [cur], lambda x: x == entry, inside, rng)
    assert back is not None
    cycle.extend(back[1])
    return letters(prefix_path), letters(cycle)


def _mask(marks: Iterable[int], shift: int = 0) -> int:
    m = 0
    for k in marks:
        m |= 1 << (k + shift)
    return m


def _graph(a: Automaton) -> _Succ:
    succ: _Succ = [[] for _ in range(a.num_states)]
    for e in a.edges:
        if e.guard:
            succ[e.src].append((e.dst, _mask(e.marks), e.guard))
    for s, d in a.jumps:
        succ[s].append((d, 0, None))
    return succ


# ===================================================================== lasso membership
def _valuation(letter: Letter, aps: Sequence[str]) -> int:
    if isinstance(letter, Mapping):
        return G.valuation_of((k for k, v in letter.items() if v), aps)
    if isinstance(letter, str):
        raise AutomatonError(f"a letter is a set of AP names, not the string {letter!r}")
    return G.valuation_of(letter, aps)


def _split_lasso(prefix: object, loop: object) -> tuple[Sequence[Letter], Sequence[Letter]]:
    if loop is None:
        if hasattr(prefix, "prefix") and hasattr(prefix, "loop"):
            prefix, loop = prefix.prefix, prefix.loop  # type: ignore[attr-defined]
        elif isinstance(prefix, tuple) and len(prefix) == 2:
            prefix, loop = prefix
        else:
            raise AutomatonError("a lasso word is a pair (prefix, loop) of letter sequences")
    pre, lp = list(prefix), list(loop)  # type: ignore[call-overload]
    if not lp:
        raise AutomatonError("the loop of a lasso word u·v^ω must be non-empty")
    return pre, lp


def accepts(a: Automaton, prefix: object, loop: object = None) -> bool:
    """Decide whether ``a`` accepts the lasso word ``prefix · loop^ω``.

    ``accepts(a, (u, v))`` and ``accepts(a, lasso)`` for an object with ``prefix`` and ``loop``
    attributes work too.  The check is the emptiness check of the product of ``a`` with the
    lasso's positions (``|u| + |v|`` of them, the last looping back to ``|u|``).
    """
    pre, lp = _split_lasso(prefix, loop)
    word = [_valuation(x, a.aps) for x in (*pre, *lp)]
    m, length = len(pre), len(pre) + len(lp)
    out, jumps = a.out, a.jumps_from
    ids: dict[tuple[int, int], int] = {}
    succ: _Succ = []
    queue: deque[tuple[int, int]] = deque()

    def node(q: int, i: int) -> int:
        key = (q, i)
        x = ids.get(key)
        if x is None:
            x = ids[key] = len(succ)
            succ.append([])
            queue.append(key)
        return x

    init = [node(q, 0) for q in dict.fromkeys(a.initial)]
    while queue:
        q, i = queue.popleft()
        x = ids[(q, i)]
        v, nxt = word[i], (i + 1 if i + 1 < length else m)
        edges = succ[x]
        for e in out[q]:
            if e.guard >> v & 1:
                edges.append((node(e.dst, nxt), _mask(e.marks), 1 << v))
        for d in jumps[q]:
            edges.append((node(d, i), 0, None))
    need = (1 << a.num_sets) - 1
    return _accepting_component(succ, init, need) is not None


# ===================================================================== product, emptiness
def _unified_aps(a: Automaton, b: Automaton) -> tuple[str, ...]:
    return a.aps + tuple(p for p in b.aps if p not in a.aps)


def product(a: Automaton, b: Automaton) -> Automaton:
    """Build the synchronous product ``a ⊗ b`` (reachable part), accepting the intersection.

    The APs are unified by name (``a``'s first, then ``b``'s new ones); the marks of ``b`` are
    shifted by ``a.num_sets``; a jump of either automaton is taken alone, the other one staying
    put.  State ``i`` of the product is named ``"p,q"`` in ``state_names``.
    """
    aps = _unified_aps(a, b)
    G.check_ap_count(len(aps))
    ga = {g: G.lift(g, a.aps, aps) for g in {e.guard for e in a.edges}}
    gb = {g: G.lift(g, b.aps, aps) for g in {e.guard for e in b.edges}}
    shift = a.num_sets
    ids: dict[tuple[int, int], int] = {}
    order: list[tuple[int, int]] = []

    def node(p: int, q: int) -> int:
        x = ids.get((p, q))
        if x is None:
            x = ids[(p, q)] = len(order)
            order.append((p, q))
        return x

    init = tuple(node(p, q) for p in dict.fromkeys(a.initial) for q in dict.fromkeys(b.initial))
    edges: list[Edge] = []
    jumps: list[tuple[int, int]] = []
    k = 0
    while k < len(order):
        p, q = order[k]
        for ea in a.out[p]:
            g1 = ga[ea.guard]
            if not g1:
                continue
            for eb in b.out[q]:
                g = g1 & gb[eb.guard]
                if g:
                    marks = ea.marks | frozenset(m + shift for m in eb.marks)
                    edges.append(Edge(k, g, node(ea.dst, eb.dst), marks))
        for d in a.jumps_from[p]:
            jumps.append((k, node(d, q)))
        for d in b.jumps_from[q]:
            jumps.append((k, node(p, d)))
        k += 1
    return Automaton(
        aps=aps,
        num_states=len(order),
        initial=init,
        edges=tuple(edges),
        num_sets=a.num_sets + b.num_sets,
        jumps=tuple(dict.fromkeys(jumps)),
        state_based=a.state_based and b.state_based,
        state_names=tuple(f"{p},{q}" for p, q in order),
    )


def _lasso_letters(a: Automaton, pre: list[int], loop: list[int]) -> tuple[Word, Word]:
    return (
        tuple(G.letter_of(v, a.aps) for v in pre),
        tuple(G.letter_of(v, a.aps) for v in loop),
    )


def _find_lasso(
    a: Automaton, need: int, fin: int = 0, rng: random.Random | None = None
) -> tuple[Word, Word] | None:
    succ = _graph(a)
    init = list(dict.fromkeys(a.initial))
    found = _accepting_component(succ, init, need, fin)
    if found is None:
        return None
    comp, allowed = found
    pre, loop = _lasso_in(succ, init, comp, allowed, need, rng)
    return _lasso_letters(a, pre, loop)


def is_empty(a: Automaton) -> bool:
    """Decide whether ``a`` accepts no word."""
    succ = _graph(a)
    return _accepting_component(succ, list(dict.fromkeys(a.initial)), (1 << a.num_sets) - 1) is None


def find_accepting_lasso(
    a: Automaton, *, seed: int | random.Random | None = None
) -> tuple[Word, Word] | None:
    """Return a short accepted lasso word ``(prefix, loop)`` of ``a``, or ``None`` if it is empty.

    Letters are frozensets of AP names.  Without ``seed`` the word is built from shortest paths
    and the smallest valuation of every guard; with a seed, ties and valuations are drawn at
    random (still an accepted word), which is how counterexample search samples words.
    """
    rng = seed if isinstance(seed, random.Random) else None if seed is None else random.Random(seed)
    return _find_lasso(a, (1 << a.num_sets) - 1, 0, rng)


def intersects(a: Automaton, b: Automaton) -> bool:
    """Decide whether some word is accepted by both ``a`` and ``b``."""
    return not is_empty(product(a, b))


# ===================================================================== isomorphism
def isomorphic(a: Automaton, b: Automaton) -> bool:
    """Decide whether ``a`` and ``b`` are equal up to a renumbering of the states.

    APs (in order), acceptance-set indices, initial states, the multiset of letter edges with
    their guards and marks, the jumps and the LDBA partition must all correspond; state names
    and the automaton name are ignored.  Uses networkx's VF2 matcher.
    """
    from networkx.algorithms import isomorphism as iso

    if (a.aps, a.num_states, a.num_sets, len(a.edges), len(set(a.jumps))) != (
        b.aps,
        b.num_states,
        b.num_sets,
        len(b.edges),
        len(set(b.jumps)),
    ):
        return False
    if (a.accepting_part is None) != (b.accepting_part is None):
        return False

    def graph(x: Automaton) -> object:
        g = x.with_(jumps=tuple(sorted(set(x.jumps)))).to_networkx()
        acc = x.accepting_part or frozenset()
        init = set(x.initial)
        for q in range(x.num_states):
            g.nodes[q]["tag"] = (q in init, q in acc)
        return g

    edge_match = iso.generic_multiedge_match(
        ["guard", "marks", "jump"], [None, frozenset(), False], [_eq, _eq, _eq]
    )
    return bool(
        iso.MultiDiGraphMatcher(
            graph(a),
            graph(b),
            node_match=lambda x, y: x["tag"] == y["tag"],
            edge_match=edge_match,
        ).is_isomorphic()
    )


def _eq(x: object, y: object) -> bool:
    return x == y


# ===================================================================== counterexamples
@dataclass(frozen=True)
class Counterexample:
    """A lasso word ``prefix · loop^ω`` on which two languages disagree.

    ``accepted_by`` names the side whose language contains the word: ``"automaton"`` (the
    automaton accepts it, the formula does not hold) or ``"formula"`` when comparing with a
    formula; ``"first"`` or ``"second"`` when comparing two automata.  ``exact`` says whether
    the word came from an exact product check or from sampling; either way it has been
    re-checked on both sides, so it really separates them.
    """

    prefix: Word
    loop: Word
    accepted_by: str
    message: str
    exact: bool = True

    @property
    def lasso(self) -> tuple[Word, Word]:
        """The word as a ``(prefix, loop)`` pair."""
        return self.prefix, self.loop


@dataclass(frozen=True)
class LanguageCheck:
    """The outcome of :func:`check_language`.

    ``exact`` is true when both inclusions were decided exactly, so ``counterexample is None``
    proves equality of the languages (relative to the translations used for a formula);
    when false, the inclusion named in ``method`` was only sampled and ``None`` is evidence,
    not proof.
    """

    counterexample: Counterexample | None
    exact: bool
    method: str


def complete(a: Automaton) -> Automaton:
    """Add a rejecting sink (when needed) so every state has an edge for every valuation.

    The language is unchanged.  An automaton with no acceptance sets gets one (on all of its
    own edges) when a sink is added, since with none the sink would accept.
    """
    full = G.full(a.num_aps)
    missing = []
    for q in range(a.num_states):
        g = 0
        for e in a.out[q]:
            g |= e.guard
        if g != full:
            missing.append((q, full & ~g))
    if not missing and a.initial:
        return a
    sink, sets, edges0 = a.num_states, a.num_sets, a.edges
    if sets == 0:
        # Without acceptance sets every run accepts, the sink's too: add one set on every
        # original edge so that only the sink rejects.
        sets, edges0 = 1, tuple(Edge(e.src, e.guard, e.dst, frozenset({0})) for e in a.edges)
    edges = [*edges0, *(Edge(q, g, sink) for q, g in missing), Edge(sink, full, sink)]
    names = None if a.state_names is None else (*a.state_names, "sink")
    return a.with_(
        num_states=sink + 1,
        num_sets=sets,
        initial=a.initial or (sink,),
        edges=tuple(edges),
        state_names=names,
        accepting_part=None if a.accepting_part is None else a.accepting_part | {sink},
    )


def _det_complement_parts(a: Automaton) -> Automaton:
    """Complete a deterministic ``a`` and add set ``k`` on every edge that avoids the sink.

    ``a`` rejects a word iff the completed automaton's unique run satisfies
    ``Fin(0) | ... | Fin(k)``: it reaches the sink (where set ``k`` stops) or sees some
    original set finitely often.
    """
    c = complete(a)
    k = c.num_sets
    sink_edges = c.num_states > a.num_states
    sink = a.num_states
    edges = tuple(
        e if sink_edges and (e.dst == sink) else Edge(e.src, e.guard, e.dst, e.marks | {k})
        for e in c.edges
    )
    return c.with_(edges=edges, num_sets=k + 1, accepting_part=None)


def _difference_exact(x: Automaton, y: Automaton) -> tuple[Word, Word] | None:
    """A word of ``L(x) \\ L(y)`` for deterministic ``y`` (exact), or ``None``."""
    yc = _det_complement_parts(y)
    p = product(x, yc)
    need = (1 << x.num_sets) - 1
    for j in range(yc.num_sets):
        lasso = _find_lasso(p, need, 1 << (x.num_sets + j))
        if lasso is not None:
            return lasso
    return None


class _Lassos:
    """Accepted lassos of ``a`` from each *live* state (one from which ``a`` accepts a word)."""

    def __init__(self, a: Automaton) -> None:
        succ = self.succ = _graph(a)
        self.need = need = (1 << a.num_sets) - 1
        comps: list[set[int]] = []
        for comp in _tarjan(succ, range(a.num_states), _any_edge):
            members = set(comp)
            seen, letter = 0, False
            for x in comp:
                for dst, mask, guard in succ[x]:
                    if dst in members:
                        seen |= mask
                        letter = letter or guard is not None
            if letter and seen & need == need:
                comps.append(members)
        self.comps = comps
        self.comp_of = {x: i for i, c in enumerate(comps) for x in c}
        pred: list[list[int]] = [[] for _ in range(a.num_states)]
        for x in range(a.num_states):
            for dst, _, _ in succ[x]:
                pred[dst].append(x)
        live = set(self.comp_of)
        queue = deque(live)
        while queue:
            x = queue.popleft()
            for t in pred[x]:
                if t not in live:
                    live.add(t)
                    queue.append(t)
        self.live = live
        self._short: dict[int, tuple[list[int], list[int]]] = {}

    def shortest(self, x: int) -> tuple[list[int], list[int]]:
        """A short accepted lasso from live state ``x`` (cached)."""
        hit = self._short.get(x)
        if hit is None:
            found = _bfs_path(self.succ, [x], self.comp_of.__contains__, _any_edge, None)
            assert found is not None
            comp = self.comps[self.comp_of[found[0]]]
            hit = self._short[x] = _lasso_in(self.succ, [x], comp, _any_edge, self.need)
        return hit

    def random(self, x: int, rng: random.Random) -> tuple[list[int], list[int]]:
        """A random accepted lasso from live state ``x``: random component, paths, letters."""
        reach = _reachable(self.succ, [x])
        ids = sorted({self.comp_of[y] for y in reach if y in self.comp_of})
        comp = self.comps[rng.choice(ids)]
        return _lasso_in(self.succ, [x], comp, _any_edge, self.need, rng)


def _any_edge(x: int, i: int) -> bool:
    return True


def _closure(a: Automaton, states: Iterable[int]) -> frozenset[int]:
    seen = set(states)
    stack = list(seen)
    while stack:
        q = stack.pop()
        for d in a.jumps_from[q]:
            if d not in seen:
                seen.add(d)
                stack.append(d)
    return frozenset(seen)


class _TooLarge(Exception):
    pass


def jumps_deterministic(a: Automaton) -> bool:
    """Whether ``a`` is letter-deterministic and no jump lies on a cycle.

    Then every run takes finitely many jumps and follows one deterministic "no-jump
    continuation" from some point on, which is what the exact complement of
    :func:`_difference_jumps` needs.  Product-ready LDBAs have this shape, and so do
    deterministic automata.
    """
    for q in range(a.num_states):
        seen = 0
        for e in a.out[q]:
            if seen & e.guard:
                return False
            seen |= e.guard
    if not a.jumps:
        return True
    succ = _graph(a)
    comp_id: dict[int, int] = {}
    for i, comp in enumerate(_tarjan(succ, range(a.num_states), _any_edge)):
        for x in comp:
            comp_id[x] = i
    return all(comp_id[s] != comp_id[d] for s, d in a.jumps)


def _difference_jumps(x: Automaton, y: Automaton, max_nodes: int) -> tuple[Word, Word] | None:
    """A word of ``L(x) \\ L(y)`` for ``y`` of the :func:`jumps_deterministic` shape (exact).

    The complement of ``y`` follows the NCSB idea for semi-deterministic automata (Blahoudek,
    Heizmann, Schewe, Strejček, Tsai, TACAS 2016), generalised to several acceptance sets:
    every run of ``y`` is eventually the no-jump continuation of one of the tracked states,
    and the word is rejected iff each of these continuations eventually avoids some set
    ``j``.  A product state is ``(p, C, B, S)``: ``p`` a state of ``x``; ``C`` the tracked
    ``y``-states not yet declared safe; ``S`` the pairs ``(d, j)`` declared to never see set
    ``j`` again (seeing it kills the branch); ``B ⊆ C`` the breakpoint.  After each letter
    the jump targets of all tracked states join ``C`` and any of ``C`` may be declared safe;
    an edge where ``B`` runs empty is marked (then ``B := C``).  ``x``'s sets and that mark
    must all recur.  Raises :class:`_TooLarge` past ``max_nodes`` product states.
    """
    aps = _unified_aps(x, y)
    xl, yl = lift_aps(x, aps), lift_aps(y, aps)
    k = yl.num_sets
    need = (1 << (x.num_sets + 1)) - 1
    bp = 1 << x.num_sets
    closure_cache: dict[int, frozenset[int]] = {}

    def jumps_of(q: int) -> frozenset[int]:
        c = closure_cache.get(q)
        if c is None:
            c = closure_cache[q] = _closure(yl, [q]) - {q}
        return c

    step_cache: dict[tuple[int, int], tuple[int, int] | None] = {}

    def step(q: int, v: int) -> tuple[int, int] | None:
        key = (q, v)
        if key not in step_cache:
            step_cache[key] = next(
                ((e.dst, _mask(e.marks)) for e in yl.out[q] if e.guard >> v & 1), None
            )
        return step_cache[key]

    Node = tuple[int, frozenset[int], frozenset[int], frozenset[tuple[int, int]]]
    ids: dict[Node, int] = {}
    order: list[Node] = []

    def node(n: Node) -> int:
        i = ids.get(n)
        if i is None:
            if len(order) >= max_nodes:
                raise _TooLarge
            i = ids[n] = len(order)
            order.append(n)
        return i

    start_c = (
        frozenset().union(*(_closure(yl, [q]) for q in yl.initial)) if yl.initial else frozenset()
    )
    init = [node((p, start_c, frozenset(), frozenset())) for p in dict.fromkeys(xl.initial)]
    succ: _Succ = []
    i = 0
    while i < len(order):
        p, c, b, sf = order[i]
        out: list[tuple[int, int, int | None]] = []
        for e in xl.out[p]:
            pmask = _mask(e.marks)
            for v in G.valuations(e.guard):
                s2: dict[int, int] = {}
                ok = True
                for d, j in sf:
                    r = step(d, v)
                    if r is None:
                        continue
                    if r[1] >> j & 1:
                        ok = False
                        break
                    s2.setdefault(r[0], j)
                if not ok:
                    continue
                c2: set[int] = set()
                b2: set[int] = set()
                for d in c:
                    r = step(d, v)
                    if r is not None:
                        c2.add(r[0])
                        if d in b:
                            b2.add(r[0])
                for d in list(c2) + list(s2):
                    c2 |= jumps_of(d)
                c2 -= s2.keys()
                b2 &= c2
                cands = sorted(c2)
                for choice in itertools.product(range(-1, k), repeat=len(cands)):
                    moved = {d: j for d, j in zip(cands, choice, strict=True) if j >= 0}
                    c3 = frozenset(d for d in cands if d not in moved)
                    b3 = frozenset(d for d in b2 if d not in moved)
                    mask = pmask
                    if not b3:
                        mask |= bp
                        b3 = c3
                    s3 = frozenset(s2.items()) | frozenset(moved.items())
                    out.append((node((e.dst, c3, b3, s3)), mask, 1 << v))
        succ.append(out)
        i += 1
    found = _accepting_component(succ, init, need)
    if found is None:
        return None
    comp, allowed = found
    pre, loop = _lasso_in(succ, init, comp, allowed, need)
    return _lasso_letters(xl, pre, loop)


def _difference_sampled(
    x: Automaton, y: Automaton, *, samples: int, max_nodes: int, rng: random.Random
) -> tuple[Word, Word] | None:
    """Search ``L(x) \\ L(y)`` without complementing ``y`` (a sound but incomplete search).

    Explores the product of ``x`` with the subset construction of ``y`` (ε-closed sets of
    ``y``-states reached on the same prefix).  A node ``(p, ∅)`` with ``p`` live in ``x`` is a
    certain counterexample (``y`` has no run left).  Otherwise every explored node ``(p, S)``
    yields candidates: its prefix followed by an accepted lasso of ``x`` from ``p``, the
    shortest one for the first ``samples // 2`` nodes in breadth-first order, then random
    ones (random accepting component, paths, letters and detours) after random nodes, up to
    ``samples`` candidates in all, each checked against ``y`` by :func:`accepts`.
    """
    aps = _unified_aps(x, y)
    G.check_ap_count(len(aps))
    xl, yl = lift_aps(x, aps), lift_aps(y, aps)
    ls = _Lassos(xl)
    succ, live = ls.succ, ls.live
    start = [(p, _closure(yl, yl.initial)) for p in dict.fromkeys(xl.initial) if p in live]
    if not start:
        return None
    parent: dict[tuple[int, frozenset[int]], tuple[tuple[int, frozenset[int]], int] | None] = {
        s: None for s in start
    }
    order = list(start)
    queue = deque(start)
    post_cache: dict[tuple[frozenset[int], int], frozenset[int]] = {}
    while queue and len(order) < max_nodes:
        node = queue.popleft()
        p, s = node
        for dst, _, guard in succ[p]:
            if dst not in live:
                continue
            if guard is None:
                nxt = (dst, s)
                if nxt not in parent:
                    parent[nxt] = (node, -1)
                    order.append(nxt)
                    queue.append(nxt)
                continue
            for v in G.valuations(guard):
                key = (s, v)
                t = post_cache.get(key)
                if t is None:
                    t = post_cache[key] = _closure(
                        yl, (e.dst for q in s for e in yl.out[q] if e.guard >> v & 1)
                    )
                nxt = (dst, t)
                if nxt not in parent:
                    parent[nxt] = (node, v)
                    order.append(nxt)
                    queue.append(nxt)

    def word_to(node: tuple[int, frozenset[int]]) -> list[int]:
        out: list[int] = []
        while (step := parent[node]) is not None:
            node, v = step
            if v >= 0:
                out.append(v)
        out.reverse()
        return out

    def try_word(pre: list[int], loop: list[int]) -> tuple[Word, Word] | None:
        w = _lasso_letters(xl, pre, loop)
        return None if accepts(y, *w) else w

    # 1. a node where y has no run left: a certain counterexample
    for node in order:
        if not node[1]:
            pre, loop = ls.shortest(node[0])
            w = try_word(word_to(node) + pre, loop)
            if w is not None:
                return w
            break
    # 2. half the budget: the shortest lasso after each explored node, breadth-first
    budget = samples
    for node in order[: max(1, samples // 2)]:
        pre, loop = ls.shortest(node[0])
        budget -= 1
        if (w := try_word(word_to(node) + pre, loop)) is not None:
            return w
    # 3. the rest: random lassos after random explored nodes
    for _ in range(max(0, budget)):
        node = order[rng.randrange(len(order))]
        pre, loop = ls.random(node[0], rng)
        if (w := try_word(word_to(node) + pre, loop)) is not None:
            return w
    return None


def _difference(
    x: Automaton, y: Automaton, *, samples: int, max_nodes: int, rng: random.Random
) -> tuple[tuple[Word, Word] | None, bool, str]:
    """Search ``L(x) \\ L(y)``: (a word or None, whether the search was exact, the method)."""
    if y.is_deterministic():
        return _difference_exact(x, y), True, "exact (complement of deterministic automaton)"
    if jumps_deterministic(y):
        try:
            return (
                _difference_jumps(x, y, max_nodes),
                True,
                "exact (NCSB-style complement of letter-deterministic automaton with jumps)",
            )
        except _TooLarge:
            pass
    w = _difference_sampled(x, y, samples=samples, max_nodes=max_nodes, rng=rng)
    return w, False, "sampled (product with the subset construction, random lassos)"
