"""The one automaton type: transition-based generalised Büchi, with optional LDBA structure.

States are ``0..n-1``; edges are ``(src, guard, dst, marks)`` with ``guard`` a valuation bitset
(:mod:`ltlsynth.automata.guards`) and ``marks`` the acceptance sets the edge belongs to.  The
acceptance condition is ``Inf(0) & ... & Inf(k-1)`` over transitions (``k = 0`` accepts every
infinite run); state-based acceptance is the special case where all edges leaving a state carry
the same marks (``state_based=True`` records that the automaton was built that way).

An LDBA additionally names its *accepting part* ``Q_D`` (the deterministic part that holds
every marked edge; the other states form the *initial part* ``Q_N``) and its *jumps*: explicit
ε-edges ``(src, dst)`` from ``Q_N`` into ``Q_D``.  A run may take a jump at any point without
reading a letter; the RL agent sees jumps as extra actions (Hasanbeig et al., LCNFQ, Def. 3.1).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING

from ltlsynth.automata import guards as G
from ltlsynth.errors import AutomatonError

if TYPE_CHECKING:
    import networkx as nx

__all__ = ["Automaton", "Edge"]


@dataclass(frozen=True, slots=True, order=True)
class Edge:
    """One transition ``src --guard / marks--> dst``."""

    src: int
    guard: int
    dst: int
    marks: frozenset[int] = frozenset()


@dataclass(frozen=True, eq=False)
class Automaton:
    """A transition-based generalised Büchi automaton (see the module docstring)."""

    aps: tuple[str, ...]
    num_states: int
    initial: tuple[int, ...]
    edges: tuple[Edge, ...]
    num_sets: int = 1
    jumps: tuple[tuple[int, int], ...] = ()
    accepting_part: frozenset[int] | None = None
    state_based: bool = False
    state_names: tuple[str, ...] | None = None
    name: str = ""

    def __post_init__(self) -> None:
        G.check_ap_count(len(self.aps))
        n, full = self.num_states, G.full(len(self.aps))
        if len(set(self.aps)) != len(self.aps):
            raise AutomatonError(f"duplicate atomic propositions in {self.aps}")
        if n < 0 or self.num_sets < 0:
            raise AutomatonError("negative state or acceptance-set count")
        for q in self.initial:
            if not 0 <= q < n:
                raise AutomatonError(f"initial state {q} out of range 0..{n - 1}")
        for e in self.edges:
            if not (0 <= e.src < n and 0 <= e.dst < n):
                raise AutomatonError(f"edge {e.src}->{e.dst} out of range 0..{n - 1}")
            if not 0 <= e.guard <= full:
                raise AutomatonError(f"edge {e.src}->{e.dst}: guard out of range")
            if any(not 0 <= m < self.num_sets for m in e.marks):
                raise AutomatonError(f"edge {e.src}->{e.dst}: mark out of 0..{self.num_sets - 1}")
        for s, d in self.jumps:
            if not (0 <= s < n and 0 <= d < n):
                raise AutomatonError(f"jump {s}->{d} out of range 0..{n - 1}")
        if self.accepting_part is not None and any(not 0 <= q < n for q in self.accepting_part):
            raise AutomatonError("accepting part names a state out of range")
        if self.state_names is not None and len(self.state_names) != n:
            raise AutomatonError("state_names must name every state")

    # ----------------------------------------------------------------- basic views
    @property
    def num_aps(self) -> int:
        """The number of atomic propositions."""
        return len(self.aps)

    @property
    def num_edges(self) -> int:
        """The number of letter edges (jumps not counted)."""
        return len(self.edges)

    @property
    def is_ldba(self) -> bool:
        """Whether the automaton carries an LDBA partition (see :meth:`is_limit_deterministic`)."""
        return self.accepting_part is not None

    @property
    def initial_part(self) -> frozenset[int]:
        """The states outside the accepting part (all states if there is no partition)."""
        acc = self.accepting_part or frozenset()
        return frozenset(q for q in range(self.num_states) if q not in acc)

    @cached_property
    def out(self) -> tuple[tuple[Edge, ...], ...]:
        """The letter edges leaving each state, indexed by state."""
        buckets: list[list[Edge]] = [[] for _ in range(self.num_states)]
        for e in self.edges:
            buckets[e.src].append(e)
        return tuple(tuple(b) for b in buckets)

    @cached_property
    def jumps_from(self) -> tuple[tuple[int, ...], ...]:
        """The ε-jump targets of each state, indexed by state."""
        buckets: list[list[int]] = [[] for _ in range(self.num_states)]
        for s, d in self.jumps:
            buckets[s].append(d)
        return tuple(tuple(sorted(set(b))) for b in buckets)

    def successors(self, q: int, valuation: int) -> Iterator[Edge]:
        """Yield the letter edges that leave ``q`` on ``valuation``."""
        for e in self.out[q]:
            if e.guard >> valuation & 1:
                yield e

    # ----------------------------------------------------------------- properties
    def _deterministic_on(self, states: frozenset[int] | range) -> bool:
        for q in states:
            seen = 0
            for e in self.out[q]:
                if seen & e.guard:
                    return False
                seen |= e.guard
        return True

    def is_deterministic(self) -> bool:
        """At most one initial state, no jumps, at most one successor per state and letter."""
        return (
            len(set(self.initial)) <= 1
            and not self.jumps
            and self._deterministic_on(range(self.num_states))
        )

    def is_complete(self) -> bool:
        """Every state has a letter edge for every valuation (and there is an initial state)."""
        full = G.full(self.num_aps)
        if not self.initial:
            return False
        for q in range(self.num_states):
            g = 0
            for e in self.out[q]:
                g |= e.guard
            if g != full:
                return False
        return True

    def is_limit_deterministic(self) -> bool:
        """Check the LDBA conditions with ``accepting_part`` as the witness partition.

        (1) the accepting part is closed under letter edges and deterministic, (2) every
        marked edge lies inside it, (3) jumps go from the initial part into the accepting
        part.  Without a partition, the automaton is limit-deterministic iff it is
        deterministic (the whole automaton then serves as accepting part).
        """
        acc = self.accepting_part
        if acc is None:
            return self.is_deterministic()
        for q in acc:
            for e in self.out[q]:
                if e.dst not in acc:
                    return False
        if not self._deterministic_on(acc):
            return False
        for e in self.edges:
            if e.marks and e.src not in acc:
                return False
        return all(s not in acc and d in acc for s, d in self.jumps)

    def is_product_ready(self) -> bool:
        """Limit-deterministic, one initial state, and letter-deterministic everywhere.

        Then every nondeterministic choice is an explicit jump, which is what the on-the-fly
        product needs: letter moves are functions and jumps are actions.
        """
        return (
            len(set(self.initial)) == 1
            and self.is_limit_deterministic()
            and self._deterministic_on(range(self.num_states))
        )

    # ----------------------------------------------------------------- graph view
    def to_networkx(self) -> nx.MultiDiGraph:
        """A networkx view: nodes are states, edges carry ``guard``, ``marks`` and ``jump``."""
        import networkx as nx

        g = nx.MultiDiGraph()
        g.add_nodes_from(range(self.num_states))
        for e in self.edges:
            g.add_edge(e.src, e.dst, guard=e.guard, marks=e.marks, jump=False)
        for s, d in self.jumps:
            g.add_edge(s, d, guard=None, marks=frozenset(), jump=True)
        return g

    def with_(self, **changes: object) -> Automaton:
        """A copy with some fields replaced (the caches are not carried over)."""
        return replace(self, **changes)  # type: ignore[arg-type]
