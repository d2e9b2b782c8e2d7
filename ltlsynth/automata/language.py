"""Language checks: lasso membership, product, emptiness with a lasso witness, counterexamples.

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

import random
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.errors import AutomatonError

if TYPE_CHECKING:
    pass

__all__ = [
    "Letter",
    "accepts",
    "find_accepting_lasso",
    "intersects",
    "is_empty",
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
    index: dict[int, int] = {}
    low: dict[int, int] = {}
    on_stack: set[int] = set()
    stack: list[int] = []
    comps: list[list[int]] = []
    counter = 0
    for root in roots:
        if root in index:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        work: list[tuple[int, int]] = [(root, 0)]
        while work:
            x, i = work[-1]
            edges = succ[x]
            advanced = False
            while i < len(edges):
                dst = edges[i][0]
                i += 1
                if not allowed(x, i - 1):
                    continue
                if dst not in index:
                    work[-1] = (x, i)
                    index[dst] = low[dst] = counter
                    counter += 1
                    stack.append(dst)
                    on_stack.add(dst)
                    work.append((dst, 0))
                    advanced = True
                    break
                if dst in on_stack and index[dst] < low[x]:
                    low[x] = index[dst]
            if advanced:
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                if low[x] < low[parent]:
                    low[parent] = low[x]
            if low[x] == index[x]:
                comp: list[int] = []
                while True:
                    y = stack.pop()
                    on_stack.discard(y)
                    comp.append(y)
                    if y == x:
                        break
                comps.append(comp)
    return comps


def _reachable(succ: _Succ, roots: Iterable[int]) -> list[int]:
    seen = dict.fromkeys(roots)
    queue = deque(seen)
    while queue:
        x = queue.popleft()
        for dst, _, _ in succ[x]:
            if dst not in seen:
                seen[dst] = None
                queue.append(dst)
    return list(seen)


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
            prefix, loop = prefix.prefix, prefix.loop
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
