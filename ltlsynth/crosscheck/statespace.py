"""Random labelled state spaces and the states from which an automaton accepts a path."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.language import product
from ltlsynth.crosscheck.words import Lasso, Letter, _can_accept, _Graph, shortest_accepting_lasso


# ===================================================================== state spaces
@dataclass(frozen=True)
class StateSpace:
    """A finite labelled transition system without deadlocks (LBTT's random "state space").

    ``labels[s]`` is the valuation (over ``aps``) of state ``s``; ``succ[s]`` its successors.
    A path ``s0 s1 ...`` spells the word ``labels[s0] labels[s1] ...``.
    """

    aps: tuple[str, ...]
    labels: tuple[int, ...]
    succ: tuple[tuple[int, ...], ...]

    @property
    def num_states(self) -> int:
        """The number of states."""
        return len(self.labels)

    def letter(self, s: int) -> Letter:
        """The letter (set of true APs) of state ``s``."""
        return G.letter_of(self.labels[s], self.aps)


def random_state_space(
    aps: Sequence[str], num_states: int, density: float, rng: np.random.Generator
) -> StateSpace:
    """Draw a state space: each edge present with probability ``density``, each state given
    at least one successor, each atom true in a state with probability 1/2 (as LBTT does)."""
    if num_states < 1:
        raise ValueError("a state space needs at least one state")
    k = len(aps)
    labels = (
        tuple(int(v) for v in rng.integers(0, 1 << k, size=num_states)) if k else (0,) * num_states
    )
    adj = rng.random((num_states, num_states)) < density
    succ = []
    for s in range(num_states):
        row = [int(t) for t in np.flatnonzero(adj[s])]
        if not row:
            row = [int(rng.integers(0, num_states))]
        succ.append(tuple(row))
    return StateSpace(tuple(aps), labels, tuple(succ))


def _kripke_product(a: Automaton, space: StateSpace) -> tuple[_Graph, dict[tuple[int, int], int]]:
    """The product graph of ``a`` with every state of ``space`` as a possible start."""
    lifted = [G.valuation_of(space.letter(s), a.aps) for s in range(space.num_states)]
    ids: dict[tuple[int, int], int] = {}
    succ: _Graph = []
    queue: deque[tuple[int, int]] = deque()

    def node(s: int, q: int) -> int:
        x = ids.get((s, q))
        if x is None:
            x = ids[(s, q)] = len(succ)
            succ.append([])
            queue.append((s, q))
        return x

    for s in range(space.num_states):
        for q in dict.fromkeys(a.initial):
            node(s, q)
    out, jumps = a.out, a.jumps_from
    while queue:
        s, q = queue.popleft()
        x = ids[(s, q)]
        v = lifted[s]
        for e in out[q]:
            if e.guard >> v & 1:
                m = 0
                for j in e.marks:
                    m |= 1 << j
                for t in space.succ[s]:
                    succ[x].append((node(t, e.dst), m, v))
        for d in jumps[q]:
            succ[x].append((node(s, d), 0, -1))
    return succ, ids


def accepting_states(a: Automaton, space: StateSpace) -> frozenset[int]:
    """The states of ``space`` from which some path spells a word that ``a`` accepts."""
    succ, ids = _kripke_product(a, space)
    ok = _can_accept(succ, (1 << a.num_sets) - 1)
    init = set(a.initial)
    return frozenset(s for (s, q), x in ids.items() if q in init and ok[x])


def _path_lasso(space: StateSpace, s: int) -> Lasso:
    """Some lasso path of ``space`` from ``s`` (first successors until a state repeats)."""
    seen: dict[int, int] = {}
    path: list[int] = []
    while s not in seen:
        seen[s] = len(path)
        path.append(s)
        s = space.succ[s][0]
    i = seen[s]
    return (
        tuple(space.letter(t) for t in path[:i]),
        tuple(space.letter(t) for t in path[i:]),
    )


def _lasso_from(a: Automaton, space: StateSpace, s: int) -> Lasso | None:
    """A word spelt by a path of ``space`` from ``s`` and accepted by ``a``."""
    # The space as an automaton started in s: its product's accepted lassos are such words.

    lifted_aps = tuple(dict.fromkeys(space.aps + a.aps))
    ss_aut_edges = []
    for t in range(space.num_states):
        g = 1 << G.valuation_of(space.letter(t), lifted_aps)
        for u in space.succ[t]:
            ss_aut_edges.append(Edge(t, g, u))
    ss = Automaton(lifted_aps, space.num_states, (s,), tuple(ss_aut_edges), num_sets=0)
    word = shortest_accepting_lasso(product(ss, a))
    if word is None:
        return None
    keep = set(space.aps)
    return (
        tuple(frozenset(x & keep) for x in word[0]),
        tuple(frozenset(x & keep) for x in word[1]),
    )
