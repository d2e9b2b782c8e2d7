"""Finite MDPs, their end components, maximal reachability, and the product with an LDBA.

The exact side of the checker: a finite abstraction of an environment (or any finite MDP) is
a :class:`FiniteMDP`; its product with a product-ready LDBA is a :class:`ProductMDP`, whose
transitions keep their acceptance marks.  The maximal probability of the LTL property is
then the maximal probability of reaching an *accepting end component* of the product
(Courcoubetis & Yannakakis, JACM 1995; de Alfaro, PhD thesis, Stanford 1997; Baier &
Katoen, *Principles of Model Checking*, 2008, Sec. 10.6), which equals ``Pmax(φ)`` when the
LDBA is good for MDPs (Hahn, Li, Schewe, Turrini, Zhang, CONCUR 2015; Sickert et al., CAV
2016).

Storage (numpy, CSR-like, the layout of Storm's sparse matrices with row groups): state
``s`` owns the *choices* (rows) ``row_groups[s] .. row_groups[s+1]-1``; row ``r`` owns the
entries ``row_ptr[r] .. row_ptr[r+1]-1``, each a successor ``succ[e]`` with probability
``prob[e]``.  ``row_action[r]`` names the action of a row (an index into ``action_names``).
``labels[s]`` is a valuation bitmask over ``aps`` (bit ``i`` set iff ``aps[i]`` holds, the
convention of :mod:`ltlsynth.automata.guards`).

Everything here is numpy and scipy; cvxpy is imported only by the LP (the ``lp`` extra).
The graph algorithms (MECs, the prob-0/prob-1 precomputations, bottom SCCs of a policy's
chain) are written here on top of scipy's SCC and breadth-first search because no Python
library we depend on offers them for MDPs; Storm has them but is an optional extra, and it
serves as the independent reference in the tests instead.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Literal

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.sparse.linalg import spsolve

from ltlsynth.errors import CheckError, LtlsynthError
from ltlsynth.product import Product

if TYPE_CHECKING:
    from ltlsynth.automata.automaton import Automaton
    from ltlsynth.product import Product

__all__ = [
    "MAX_ENTRIES",
    "MAX_STATES",
    "FiniteMDP",
    "ProductMDP",
    "accepting_end_components",
    "accepting_states",
    "max_acceptance",
    "max_ec_probability",
    "max_reachability",
    "maximal_end_components",
    "policy_probability",
    "product",
    "reachable_part",
]

#: The most states a :class:`FiniteMDP` may have.
MAX_STATES = 20_000_000
#: The most transition entries (state, choice, successor) a :class:`FiniteMDP` may have.
MAX_ENTRIES = 100_000_000
#: How far a row's probabilities may sum away from 1.
PROB_TOLERANCE = 1e-9
#: Value iteration stops when no value moves by more than this.
VI_TOLERANCE = 1e-12
#: ... or after this many sweeps (then CheckError: the tolerance was not reached).
VI_MAX_SWEEPS = 1_000_000

Method = Literal["vi", "lp"]


def _ints(a: object, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 1 or not (arr.size == 0 or np.issubdtype(arr.dtype, np.integer)):
        raise CheckError(f"finite MDP: {name} must be a 1-D integer array")
    return np.ascontiguousarray(arr, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class FiniteMDP:
    """A finite MDP with labelled states (layout in the module docstring).

    ``initial`` is the start state; ``start`` (optional) a start *distribution* over the
    states instead (then ``initial`` is only its most likely state, kept for display).
    Validated on construction: every state has at least one choice, every choice at least
    one entry, probabilities are non-negative and sum to 1 within ``1e-9``, indices are in
    range, and the sizes stay under :data:`MAX_STATES` and :data:`MAX_ENTRIES`.
    """

    row_groups: np.ndarray
    row_ptr: np.ndarray
    succ: np.ndarray
    prob: np.ndarray
    labels: np.ndarray
    aps: tuple[str, ...]
    initial: int = 0
    row_action: np.ndarray | None = None
    action_names: tuple[str, ...] = ()
    start: np.ndarray | None = None

    def __post_init__(self) -> None:
        rg = _ints(self.row_groups, "row_groups")
        rp = _ints(self.row_ptr, "row_ptr")
        su = _ints(self.succ, "succ")
        pr = np.ascontiguousarray(np.asarray(self.prob, dtype=np.float64))
        lab = _ints(self.labels, "labels")
        set_ = object.__setattr__
        set_(self, "aps", tuple(str(a) for a in self.aps))
        n = len(rg) - 1
        if n < 1:
            raise CheckError("finite MDP: it needs at least one state")
        if n > MAX_STATES:
            raise CheckError(f"finite MDP: {n} states, over the limit of {MAX_STATES}")
        if len(su) > MAX_ENTRIES:
            raise CheckError(f"finite MDP: {len(su)} transitions, over the limit of {MAX_ENTRIES}")
        m = len(rp) - 1
        if rg[0] != 0 or rg[-1] != m or bool((np.diff(rg) < 1).any()):
            raise CheckError("finite MDP: every state needs at least one choice (row_groups)")
        if rp[0] != 0 or rp[-1] != len(su) or bool((np.diff(rp) < 1).any()):
            raise CheckError("finite MDP: every choice needs at least one successor (row_ptr)")
        if pr.shape != su.shape:
            raise CheckError("finite MDP: succ and prob must have the same length")
        if su.size and (int(su.min()) < 0 or int(su.max()) >= n):
            raise CheckError(f"finite MDP: a successor lies outside the states 0..{n - 1}")
        if not bool(np.isfinite(pr).all()) or bool((pr < 0).any()):
            raise CheckError("finite MDP: probabilities must be finite and non-negative")
        sums = np.add.reduceat(pr, rp[:-1])
        bad = np.flatnonzero(np.abs(sums - 1.0) > PROB_TOLERANCE)
        if bad.size:
            r = int(bad[0])
            s = int(np.searchsorted(rg, r, side="right") - 1)
            raise CheckError(
                f"finite MDP: the probabilities of choice {r - int(rg[s])} of state {s} sum to "
                f"{sums[r]!r}, not 1"
            )
        if len(lab) != n:
            raise CheckError(f"finite MDP: {len(lab)} labels for {n} states")
        k = len(self.aps)
        if k > 62 or len(set(self.aps)) != k:
            raise CheckError("finite MDP: the APs must be distinct, at most 62")
        if lab.size and (int(lab.min()) < 0 or int(lab.max()) >= 1 << k):
            raise CheckError(f"finite MDP: a label is not a valuation of the {k} APs")
        if not 0 <= int(self.initial) < n:
            raise CheckError(f"finite MDP: initial state {self.initial} outside 0..{n - 1}")
        set_(self, "initial", int(self.initial))
        names = tuple(str(a) for a in self.action_names)
        if self.row_action is None:
            ra = (np.arange(m, dtype=np.int64) - np.repeat(rg[:-1], np.diff(rg))).astype(np.int64)
            if not names:
                names = tuple(f"a{i}" for i in range(int(np.diff(rg).max())))
        else:
            ra = _ints(self.row_action, "row_action")
            if len(ra) != m:
                raise CheckError(f"finite MDP: {len(ra)} row actions for {m} choices")
            if not names and ra.size:
                names = tuple(f"a{i}" for i in range(int(ra.max()) + 1))
        if ra.size and (int(ra.min()) < 0 or int(ra.max()) >= len(names)):
            raise CheckError("finite MDP: a row action has no name")
        if self.start is not None:
            st = np.ascontiguousarray(np.asarray(self.start, dtype=np.float64))
            if st.shape != (n,) or not bool(np.isfinite(st).all()) or bool((st < 0).any()):
                raise CheckError("finite MDP: start must be a distribution over the states")
            if abs(float(st.sum()) - 1.0) > PROB_TOLERANCE:
                raise CheckError(f"finite MDP: the start distribution sums to {st.sum()!r}")
            set_(self, "start", st)
        for name, arr in (("row_groups", rg), ("row_ptr", rp), ("succ", su), ("labels", lab)):
            arr.setflags(write=False)
            set_(self, name, arr)
        pr.setflags(write=False)
        ra.setflags(write=False)
        set_(self, "prob", pr)
        set_(self, "row_action", ra)
        set_(self, "action_names", names)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_choices(
        cls,
        choices: Sequence[Sequence[Mapping[int, float]]],
        labels: Sequence[int],
        aps: Sequence[str],
        initial: int = 0,
        *,
        actions: Sequence[Sequence[int]] | None = None,
        action_names: Sequence[str] = (),
    ) -> FiniteMDP:
        """Build from ``choices[s][c] = {successor: probability}`` (for tests and examples)."""
        groups = [0]
        ptr = [0]
        succ: list[int] = []
        prob: list[float] = []
        for rows in choices:
            for row in rows:
                for t, p in row.items():
                    succ.append(int(t))
                    prob.append(float(p))
                ptr.append(len(succ))
            groups.append(len(ptr) - 1)
        ra = None if actions is None else np.array([a for s in actions for a in s], np.int64)
        return cls(
            np.array(groups, np.int64),
            np.array(ptr, np.int64),
            np.array(succ, np.int64),
            np.array(prob, np.float64),
            np.array(labels, np.int64),
            tuple(aps),
            initial,
            ra,
            tuple(action_names),
        )

    # ------------------------------------------------------------------ views
    @property
    def num_states(self) -> int:
        """The number of states."""
        return len(self.row_groups) - 1

    @property
    def num_choices(self) -> int:
        """The number of choices (rows) over all states."""
        return len(self.row_ptr) - 1

    @property
    def num_transitions(self) -> int:
        """The number of entries (state, choice, successor with positive or zero probability)."""
        return len(self.succ)

    @property
    def actions_of_rows(self) -> np.ndarray:
        """``int64[num_choices]``: the action (index into ``action_names``) of each row."""
        assert self.row_action is not None  # filled in by __post_init__
        return self.row_action

    @cached_property
    def state_of_row(self) -> np.ndarray:
        """``int64[num_choices]``: the state that owns each row."""
        return np.repeat(np.arange(self.num_states, dtype=np.int64), np.diff(self.row_groups))

    @cached_property
    def row_of_entry(self) -> np.ndarray:
        """``int64[num_transitions]``: the row that owns each entry."""
        return np.repeat(np.arange(self.num_choices, dtype=np.int64), np.diff(self.row_ptr))

    @cached_property
    def matrix(self) -> sp.csr_matrix:
        """The transition matrix, ``num_choices x num_states`` (duplicate entries summed)."""
        return sp.csr_matrix(
            (self.prob, self.succ, self.row_ptr), shape=(self.num_choices, self.num_states)
        )

    def start_distribution(self) -> np.ndarray:
        """The start distribution (a point mass on ``initial`` unless ``start`` is given)."""
        if self.start is not None:
            return self.start.copy()
        out = np.zeros(self.num_states)
        out[self.initial] = 1.0
        return out

    def choices(self, s: int) -> list[dict[int, float]]:
        """The choices of state ``s`` as ``{successor: probability}`` dictionaries."""
        out = []
        for r in range(int(self.row_groups[s]), int(self.row_groups[s + 1])):
            row: dict[int, float] = {}
            for e in range(int(self.row_ptr[r]), int(self.row_ptr[r + 1])):
                t = int(self.succ[e])
                row[t] = row.get(t, 0.0) + float(self.prob[e])
            out.append(row)
        return out


# ---------------------------------------------------------------------- graph helpers
def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenate ``arange(starts[i], starts[i] + counts[i])`` over ``i`` (vectorised)."""
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    offsets = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(np.asarray(starts, dtype=np.int64), counts) + offsets


def _positive(mdp: FiniteMDP) -> np.ndarray:
    """Entries with positive probability (zero entries are not edges of the graph)."""
    return mdp.prob > 0


def _sccs_of(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """SCC label of each node of the graph ``0..n-1`` with edges ``src -> dst`` (scipy)."""
    g = sp.csr_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n))
    _, comp = csgraph.connected_components(g, directed=True, connection="strong")
    return np.asarray(comp, dtype=np.int64)


def _reach(n: int, src: np.ndarray, dst: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Nodes reachable from a ``seeds`` node (a mask) over edges ``src -> dst``."""
    if not seeds.any():
        return np.zeros(n, dtype=bool)
    root = n  # a virtual node with an edge to every seed
    s = np.concatenate([src, np.full(int(seeds.sum()), root)])
    d = np.concatenate([dst, np.flatnonzero(seeds)])
    g = sp.csr_matrix((np.ones(len(s), dtype=np.int8), (s, d)), shape=(n + 1, n + 1))
    order = csgraph.breadth_first_order(g, root, directed=True, return_predecessors=False)
    out = np.zeros(n + 1, dtype=bool)
    out[order] = True
    return out[:n]


def _mec_rows(mdp: FiniteMDP, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(component, rows)`` of the maximal end components of ``mdp``.

    ``component[s]`` numbers the MEC holding ``s`` (``-1``: none), ``rows`` is the mask of
    the choices that belong to a MEC.  The iterated SCC refinement of de Alfaro (1997) and
    Baier & Katoen (Alg. 47): take the SCCs of the graph of the remaining choices, drop the
    choices that may leave their state's SCC, drop the states left without a choice, repeat
    until nothing changes.  Vectorised over entries; scipy finds the SCCs.  ``rows`` restricts
    the MDP to a sub-MDP (its other choices are dropped first).
    """
    n, m = mdp.num_states, mdp.num_choices
    pos = _positive(mdp)
    e_row = mdp.row_of_entry[pos]
    e_dst = mdp.succ[pos]
    e_src = mdp.state_of_row[e_row]
    row_alive = np.ones(m, dtype=bool) if rows is None else rows.copy()
    state_alive = np.bincount(mdp.state_of_row[row_alive], minlength=n) > 0
    while True:
        live = row_alive[e_row]
        comp = _sccs_of(n, e_src[live], e_dst[live])
        bad = live & (~state_alive[e_dst] | (comp[e_src] != comp[e_dst]))
        if not bad.any():
            break
        row_alive[e_row[bad]] = False
        # Cascade before the next (costly) SCC pass: a state left without choices dies, and
        # so does every choice that may enter it.
        while True:
            state_alive = np.bincount(mdp.state_of_row[row_alive], minlength=n) > 0
            row_alive &= state_alive[mdp.state_of_row]
            into_dead = row_alive[e_row] & ~state_alive[e_dst]
            if not into_dead.any():
                break
            row_alive[e_row[into_dead]] = False
    # Renumber the surviving components 0..k-1; dead states get -1.
    out = np.full(n, -1, dtype=np.int64)
    if state_alive.any():
        _, dense = np.unique(comp[state_alive], return_inverse=True)
        out[state_alive] = dense
    return out, row_alive


def _components(
    mdp: FiniteMDP, comp: np.ndarray, rows: np.ndarray
) -> list[tuple[tuple[int, ...], dict[int, tuple[int, ...]]]]:
    out: list[tuple[tuple[int, ...], dict[int, tuple[int, ...]]]] = []
    if not (comp >= 0).any():
        return out
    local = np.arange(mdp.num_choices) - mdp.row_groups[mdp.state_of_row]
    rows_of: dict[int, list[int]] = {}
    for r in np.flatnonzero(rows).tolist():
        rows_of.setdefault(int(mdp.state_of_row[r]), []).append(int(local[r]))
    for c in range(int(comp.max()) + 1):
        states = tuple(int(s) for s in np.flatnonzero(comp == c))
        out.append((states, {s: tuple(rows_of[s]) for s in states}))
    return out


def maximal_end_components(
    mdp: FiniteMDP,
) -> list[tuple[tuple[int, ...], dict[int, tuple[int, ...]]]]:
    """Return the MECs of ``mdp`` as ``(states, {state: its choices in the MEC})``.

    Choices are local indices (``0..`` per state).  An end component is a set of states and,
    for each, a non-empty set of its choices that never leave the set, whose graph is strongly
    connected; a MEC is one contained in no other (Baier & Katoen, Def. 10.117, Alg. 47).
    """
    comp, rows = _mec_rows(mdp)
    return _components(mdp, comp, rows)


def reachable_part(mdp: FiniteMDP) -> tuple[FiniteMDP, np.ndarray]:
    """Return the sub-MDP of the states reachable from the start, and their old numbers.

    States keep their relative order; every choice of a kept state is kept (its successors
    are reachable too).
    """
    pos = _positive(mdp)
    src = mdp.state_of_row[mdp.row_of_entry[pos]]
    keep = _reach(mdp.num_states, src, mdp.succ[pos], mdp.start_distribution() > 0)
    old = np.flatnonzero(keep)
    if len(old) == mdp.num_states:
        return mdp, old
    new_of = np.full(mdp.num_states, -1, dtype=np.int64)
    new_of[old] = np.arange(len(old))
    k = np.diff(mdp.row_groups)[old]
    rows = _ranges(mdp.row_groups[old], k)
    cnt = mdp.row_ptr[rows + 1] - mdp.row_ptr[rows]
    ents = _ranges(mdp.row_ptr[rows], cnt)
    start = None if mdp.start is None else mdp.start[old]
    sub = FiniteMDP(
        np.concatenate([[0], np.cumsum(k)]),
        np.concatenate([[0], np.cumsum(cnt)]),
        new_of[mdp.succ[ents]],
        mdp.prob[ents],
        mdp.labels[old],
        mdp.aps,
        int(new_of[mdp.initial]) if keep[mdp.initial] else int(new_of[old[0]]),
        mdp.actions_of_rows[rows],
        mdp.action_names,
        start,
    )
    return sub, old


# ---------------------------------------------------------------------- reachability
def _prob0(mdp: FiniteMDP, target: np.ndarray) -> np.ndarray:
    """States with ``Pmax(F target) = 0``: those that cannot reach ``target`` at all."""
    pos = _positive(mdp)
    src = mdp.state_of_row[mdp.row_of_entry[pos]]
    return ~_reach(mdp.num_states, mdp.succ[pos], src, target)


def _prob1(mdp: FiniteMDP, target: np.ndarray) -> np.ndarray:
    """States with ``Pmax(F target) = 1`` (Baier & Katoen, Alg. 46: the nested fixpoint).

    Repeatedly keep the states that can reach ``target`` using only choices whose every
    successor is still kept.  Each round is one backward search (scipy), and rounds only
    shrink the set.
    """
    n = mdp.num_states
    pos = _positive(mdp)
    e_row = mdp.row_of_entry[pos]
    e_dst = mdp.succ[pos]
    e_src = mdp.state_of_row[e_row]
    keep = np.ones(n, dtype=bool)
    while True:
        leaves = np.zeros(mdp.num_choices, dtype=bool)
        leaves[e_row[~keep[e_dst]]] = True
        ok = ~leaves[e_row] & keep[e_src]
        new = _reach(n, e_dst[ok], e_src[ok], target & keep) | (target & keep)
        if np.array_equal(new, keep):
            return keep
        keep = new


def max_reachability(
    mdp: FiniteMDP, target: np.ndarray, method: Method = "vi", *, solver: str | None = None
) -> np.ndarray:
    """Return ``Pmax(F target)`` for every state (``target``: a boolean mask over the states).

    Both methods first fix the states of probability 0 (no path to ``target``) and 1
    (Baier & Katoen, Alg. 45 and 46), which makes the fixpoint unique.  ``"vi"``: value
    iteration from 0 on the rest, a sweep ``x_s = max_a Σ P(s,a,s') x_s'`` until no value
    moves by more than ``1e-12`` (Puterman, *Markov Decision Processes*, 1994, 7.2; from
    below it converges to the least fixpoint).  ``"lp"``: the linear program ``min Σ x_s``
    subject to ``x_s >= Σ P(s,a,s') x_s'`` for every choice, ``x_target = 1``,
    ``x_s = 0`` where ``Pmax = 0`` (Baier & Katoen, Thm. 10.105), in cvxpy (scipy's HiGHS
    by default; ``solver`` names another cvxpy solver).
    """
    target = np.asarray(target, dtype=bool)
    n = mdp.num_states
    if target.shape != (n,):
        raise CheckError(f"target mask of shape {target.shape}, expected ({n},)")
    if method not in ("vi", "lp"):
        raise CheckError(f"unknown method {method!r} (vi or lp)")
    zero = _prob0(mdp, target)
    one = _prob1(mdp, target)
    x = one.astype(np.float64)
    unknown = ~(zero | one)
    if not unknown.any():
        return x
    if method == "lp":
        return _lp(mdp, x, unknown, solver)
    return _vi(mdp, x, unknown)


def _sub_rows(mdp: FiniteMDP, unknown: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """The rows of the unknown states: ``(P restricted, owner index among unknown, rows)``."""
    rows = np.flatnonzero(unknown[mdp.state_of_row])
    return mdp.matrix[rows], mdp.state_of_row[rows], rows


def _vi(mdp: FiniteMDP, x: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    P, owner, _ = _sub_rows(mdp, unknown)
    idx = np.flatnonzero(unknown)
    # Rows of the unknown states are contiguous per state (row groups), so reduceat applies.
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    for _ in range(VI_MAX_SWEEPS):
        v = np.maximum.reduceat(P @ x, starts)
        delta = float(np.max(np.abs(v - x[idx])))
        x[idx] = v
        if delta <= VI_TOLERANCE:
            return x
    raise CheckError(
        f"value iteration did not reach the tolerance {VI_TOLERANCE} in {VI_MAX_SWEEPS} sweeps "
        "(use method='lp')"
    )


def _lp(mdp: FiniteMDP, x: np.ndarray, unknown: np.ndarray, solver: str | None) -> np.ndarray:
    try:
        import cvxpy as cp
    except ImportError:  # pragma: no cover - depends on the installation
        raise CheckError(
            "the LP needs cvxpy, a dependency of ltlsynth (pip install cvxpy); or use method='vi'"
        ) from None
    P, owner, _ = _sub_rows(mdp, unknown)
    idx = np.flatnonzero(unknown)
    pos = np.full(mdp.num_states, -1, dtype=np.int64)
    pos[idx] = np.arange(len(idx))
    k = len(idx)
    # A x_u + b <= 0 with A = P[:, unknown] - E_owner and b = P[:, one] 1.
    b = np.asarray(P @ x).ravel()  # x is 1 on the prob-1 states, 0 elsewhere so far
    Pu = P[:, idx]
    E = sp.csr_matrix(
        (np.ones(len(owner)), (np.arange(len(owner)), pos[owner])), shape=(len(owner), k)
    )
    A = (Pu - E).tocsr()
    xv = cp.Variable(k)
    problem = cp.Problem(cp.Minimize(cp.sum(xv)), [A @ xv + b <= 0, xv >= 0, xv <= 1])
    if solver is None:
        # scipy's HiGHS (a simplex/IPM LP solver, exact to ~1e-9 here) prints nothing; the
        # highspy build behind cvxpy's "HIGHS" writes a banner on the C-level stdout, which
        # would corrupt `ltlsynth check --json`.
        solver = "SCIPY" if "SCIPY" in cp.installed_solvers() else None
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise CheckError(f"the LP solver failed: {exc}") from None
    if problem.status not in ("optimal", "optimal_inaccurate") or xv.value is None:
        raise CheckError(f"the LP solver ended with status {problem.status!r}")
    x[idx] = np.clip(np.asarray(xv.value, dtype=np.float64), 0.0, 1.0)
    return x


# ---------------------------------------------------------------------- the product
@dataclass(frozen=True, eq=False)
class ProductMDP:
    """The product of a :class:`FiniteMDP` with a product-ready LDBA (see :func:`product`).

    ``mdp`` is the product as a finite MDP (labels: those of the environment state; the start
    state and the sink carry 0); ``marks[e]`` the acceptance-set bitmask of each of its
    entries; ``num_sets`` the number of sets (``full = 2**num_sets - 1``).  Product state
    ``x`` is the pair ``(s_of[x], q_of[x])``; the *sink* (``s_of = q_of = -1``) is where a run
    goes when the automaton has no edge or enters a dead state.  ``pre`` is the extra start
    state (``-1`` when there is none, ``s_of = -1``, ``q_of = q0``): it exists when the
    automaton's initial state has jumps (the run may jump before reading ``L(s0)``) or the
    MDP starts from a distribution.  ``action[r]`` is the product action of each row: an
    environment action ``a < num_env_actions``, or ``num_env_actions + i`` for the ``i``-th
    jump of ``q``; rows of ``pre`` carry ``-1 - i`` for its option ``i`` (``0``: read
    ``L(s0)`` without jumping, ``1 + j``: jump ``j`` first).
    """

    mdp: FiniteMDP
    marks: np.ndarray
    num_sets: int
    s_of: np.ndarray
    q_of: np.ndarray
    sink: int
    pre: int
    action: np.ndarray
    num_env_actions: int
    num_jumps: int

    @property
    def initial(self) -> int:
        """The initial product state."""
        return self.mdp.initial

    @property
    def num_states(self) -> int:
        """The number of product states."""
        return self.mdp.num_states

    @property
    def full(self) -> int:
        """The bitmask of all acceptance sets."""
        return (1 << self.num_sets) - 1


class _LabelsOnly:
    """Stand-in environment so that :class:`ltlsynth.product.Product` compiles an automaton."""

    state_dim = 0
    actions = ("_",)
    num_actions = 1
    ref = "finite-mdp"

    def __init__(self, names: tuple[str, ...]) -> None:
        self.label_names = names


def _compiled(ldba: Automaton | Product, aps: tuple[str, ...]) -> tuple[Product, np.ndarray]:
    """The :class:`Product` tables of ``ldba`` and, per automaton AP, its bit in ``aps``."""
    if isinstance(ldba, Product):
        prod = ldba
        names = tuple(prod.env.label_names)
        labels = [names[int(c)] for c in prod.label_columns]
    else:
        missing = [a for a in ldba.aps if a not in aps]
        if missing:
            raise CheckError(
                f"the automaton's APs {', '.join(missing)} are not APs of the finite MDP "
                f"({', '.join(aps) or 'none'})"
            )
        try:
            prod = Product(_LabelsOnly(aps), ldba)  # type: ignore[arg-type]
        except LtlsynthError as exc:
            raise CheckError(f"cannot build the product: {exc}") from None
        labels = list(ldba.aps)
    index = {a: i for i, a in enumerate(aps)}
    bits = []
    for lab in labels:
        if lab not in index:
            raise CheckError(f"label {lab!r} of the product is not an AP of the finite MDP")
        bits.append(index[lab])
    return prod, np.array(bits, dtype=np.int64)


def product(mdp: FiniteMDP, ldba: Automaton | Product, *, max_states: int = 0) -> ProductMDP:
    """Build the product of ``mdp`` with a product-ready LDBA, reachable part only.

    ``ldba`` is an :class:`~ltlsynth.automata.automaton.Automaton` whose APs are APs of the
    MDP, or a :class:`~ltlsynth.product.Product` whose environment labels are the MDP's APs
    (then its binding says which label each automaton AP reads).  The reading convention of
    :mod:`ltlsynth.product`: the automaton reads ``L(s0)`` at the start and ``L(s')`` on
    each move to ``s'``; a jump moves ``q`` only and reads nothing; a missing edge or a dead
    target leads to the sink.  An environment move carries the marks of the automaton edge
    it takes (transition-based generalised Büchi).  ``max_states`` (``0``: no limit) refuses
    products with more reachable states, with :class:`CheckError`.
    """
    prod, bits = _compiled(ldba, mdp.aps)
    n, nq = mdp.num_states, prod.num_q
    letter = np.zeros(n, dtype=np.int64)
    for i, b in enumerate(bits.tolist()):
        letter |= ((mdp.labels >> b) & 1) << i
    # Successor table with dead targets folded into -1 (the sink), as the product does.
    nxt = prod.delta.copy()
    nxt[(nxt >= 0) & prod.dead[np.maximum(nxt, 0)]] = -1
    mk = np.where(nxt >= 0, prod.marks, 0)
    jt = prod.jump_targets.copy()
    jt[(jt >= 0) & prod.dead[np.maximum(jt, 0)]] = nq  # offered, leads to the sink
    jt[jt < 0] = -1
    nj = prod.num_jumps
    n_env = len(mdp.action_names)

    # Encode a product state (s, q) as s * (nq + 1) + q, with q = nq the sink column; the
    # explicit states are found by a breadth-first search over these codes.
    width = nq + 1
    sink_code = n * width
    pre_code = sink_code + 1
    start = mdp.start_distribution()
    s0s = np.flatnonzero(start > 0)
    q0 = prod.q0
    options = [q0] + [int(t) for t in jt[q0] if t >= 0] if not prod.dead[q0] else [nq]
    need_pre = len(options) > 1 or len(s0s) > 1

    def after_letter(q: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        live = q < nq
        qq = np.where(live, q, 0)
        nq_ = np.where(live, nxt[qq, letter[s]], -1)
        m_ = np.where(live, mk[qq, letter[s]], 0)
        return np.where(nq_ >= 0, s * width + nq_, sink_code), np.where(nq_ >= 0, m_, 0)

    # Rows of one batch of product states (codes), in the product's row order.
    rg, rp = mdp.row_groups, mdp.row_ptr

    def expand(codes: np.ndarray) -> tuple[np.ndarray, ...]:
        s = codes // width
        q = codes % width
        k_env = rg[s + 1] - rg[s]
        k_jump = (jt[q] >= 0).sum(axis=1) if nj else np.zeros_like(s)
        # env rows
        owner_e = np.repeat(np.arange(len(codes)), k_env)
        row_e = _ranges(rg[s], k_env)
        cnt = rp[row_e + 1] - rp[row_e]
        ent = _ranges(rp[row_e], cnt)
        ent_owner = np.repeat(owner_e, cnt)
        t_code, t_marks = after_letter(q[ent_owner], mdp.succ[ent])
        # jump rows
        owner_j = np.repeat(np.arange(len(codes)), k_jump)
        jidx = _ranges(np.zeros(len(codes), np.int64), k_jump)
        jt_target = jt[q[owner_j], jidx] if nj else np.zeros(0, np.int64)
        j_code = np.where(jt_target < nq, s[owner_j] * width + jt_target, sink_code)
        return (
            k_env,
            k_jump,
            cnt,
            t_code,
            t_marks,
            mdp.prob[ent],
            mdp.actions_of_rows[row_e],
            j_code,
            jidx,
        )

    # BFS over codes.
    if need_pre:
        init_codes = [pre_code]
    else:
        c, _ = after_letter(np.array([options[0]]), s0s)
        init_codes = [int(c[0])]
    known: dict[int, int] = {}
    order: list[int] = []

    def add(codes: np.ndarray) -> np.ndarray:
        fresh = []
        for c in np.unique(codes).tolist():
            if c not in known:
                known[c] = len(order)
                order.append(c)
                fresh.append(c)
                if max_states and len(order) > max_states:
                    raise CheckError(
                        f"the product has more than {max_states} states (raise max_states, "
                        "or make the abstraction coarser)"
                    )
        return np.array(fresh, dtype=np.int64)

    frontier = add(np.array(init_codes, dtype=np.int64))
    pre_rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    while frontier.size:
        nxt_codes = []
        if need_pre and bool((frontier == pre_code).any()):
            frontier = frontier[frontier != pre_code]
            for o in options:
                c, m_ = after_letter(np.full(len(s0s), o), s0s)
                pre_rows.append((c, start[s0s], m_))
                nxt_codes.append(c)
        regular = frontier[frontier < sink_code]
        if regular.size:
            out = expand(regular)
            nxt_codes += [out[3], out[7]]
        frontier = add(np.concatenate(nxt_codes)) if nxt_codes else np.zeros(0, np.int64)
    if sink_code not in known:
        # Always keep the sink, so that ``ProductMDP.sink`` is a state.
        known[sink_code] = len(order)
        order.append(sink_code)
    codes = np.array(order, dtype=np.int64)
    num = len(codes)
    idx_of = dict(known)

    def ids(cs: np.ndarray) -> np.ndarray:
        sorter = np.argsort(codes)
        return sorter[np.searchsorted(codes, cs, sorter=sorter)]

    # Assemble the rows state by state, in the order of ``codes``.
    regular_pos = np.flatnonzero(codes < sink_code)
    out = expand(codes[regular_pos])
    k_env, k_jump, cnt, t_code, t_marks, t_prob, t_act, j_code, jidx = out
    n_rows = np.zeros(num, dtype=np.int64)
    n_rows[regular_pos] = k_env + k_jump
    sink = idx_of[sink_code]
    pre = idx_of.get(pre_code, -1)
    n_rows[sink] = 1
    if pre >= 0:
        n_rows[pre] = len(options)
    groups = np.concatenate([[0], np.cumsum(n_rows)])
    m_total = int(groups[-1])
    # Per row: entry count, and where its entries come from.
    row_cnt = np.zeros(m_total, dtype=np.int64)
    row_act = np.zeros(m_total, dtype=np.int64)
    base = groups[regular_pos]
    env_rows = _ranges(base, k_env)
    jump_rows = np.repeat(base + k_env, k_jump) + jidx
    row_cnt[env_rows] = cnt
    row_act[env_rows] = t_act
    row_cnt[jump_rows] = 1
    row_act[jump_rows] = n_env + jidx
    row_cnt[groups[sink]] = 1
    row_act[groups[sink]] = 0
    if pre >= 0:
        for i, (c, _, _) in enumerate(pre_rows):
            row_cnt[groups[pre] + i] = len(c)
            row_act[groups[pre] + i] = -1 - i
    ptr = np.concatenate([[0], np.cumsum(row_cnt)])
    total = int(ptr[-1])
    succ = np.empty(total, dtype=np.int64)
    prob = np.empty(total, dtype=np.float64)
    marks = np.zeros(total, dtype=np.int64)
    env_ent = _ranges(ptr[env_rows], cnt)
    succ[env_ent] = ids(t_code)
    prob[env_ent] = t_prob
    marks[env_ent] = t_marks
    succ[ptr[jump_rows]] = ids(j_code)
    prob[ptr[jump_rows]] = 1.0
    succ[ptr[groups[sink]]] = sink
    prob[ptr[groups[sink]]] = 1.0
    if pre >= 0:
        for i, (c, p, m_) in enumerate(pre_rows):
            at = int(ptr[groups[pre] + i])
            succ[at : at + len(c)] = ids(c)
            prob[at : at + len(c)] = p
            marks[at : at + len(c)] = m_
    s_of = np.where(codes < sink_code, codes // width, -1)
    q_of = np.where(codes < sink_code, codes % width, -1)
    if pre >= 0:
        q_of[pre] = q0
    labels = np.where(s_of >= 0, mdp.labels[np.maximum(s_of, 0)], 0)
    names = (
        tuple(mdp.action_names)
        + tuple(f"jump{i}" for i in range(nj))
        + tuple(["start"] + [f"start-jump{i}" for i in range(len(options) - 1)])
    )
    ra = np.where(row_act >= 0, row_act, n_env + nj + (-1 - row_act))
    fm = FiniteMDP(
        groups,
        ptr,
        succ,
        prob,
        labels,
        mdp.aps,
        int(idx_of[init_codes[0]]),
        ra,
        names,
    )
    return ProductMDP(
        fm,
        marks,
        prod.num_sets,
        s_of,
        q_of,
        sink,
        pre,
        row_act,
        n_env,
        nj,
    )


# ---------------------------------------------------------------------- acceptance
def accepting_states(pmdp: ProductMDP) -> np.ndarray:
    """Mask of the product states that lie in an accepting end component.

    For generalised Büchi acceptance on transitions an end component is accepting iff, for
    every set, one of its transitions (a choice of the component and a positive-probability
    successor) carries the set: a scheduler that takes every choice of the component
    infinitely often then visits every set infinitely often with probability 1 (Baier &
    Katoen, Thm. 10.127, for the generalised case: Courcoubetis & Yannakakis 1995).  A
    sub-component has a subset of the transitions, so a MEC holds an accepting end
    component iff it is accepting itself, and no refinement inside MECs is needed (it is for
    Rabin or Streett conditions).
    """
    mdp = pmdp.mdp
    comp, rows = _mec_rows(mdp)
    live = rows[mdp.row_of_entry] & (mdp.prob > 0)
    owner = comp[mdp.state_of_row[mdp.row_of_entry[live]]]
    k = int(comp.max()) + 1 if (comp >= 0).any() else 0
    seen = np.zeros(k, dtype=np.int64)
    np.bitwise_or.at(seen, owner, pmdp.marks[live])
    good = seen == pmdp.full
    return (comp >= 0) & good[np.maximum(comp, 0)]


def accepting_end_components(
    pmdp: ProductMDP,
) -> list[tuple[tuple[int, ...], dict[int, tuple[int, ...]]]]:
    """The maximal accepting end components of the product, as in :func:`maximal_end_components`."""
    acc = accepting_states(pmdp)
    comps = maximal_end_components(pmdp.mdp)
    return [c for c in comps if acc[c[0][0]]]


def max_acceptance(pmdp: ProductMDP, method: Method = "vi") -> np.ndarray:
    """Return the maximal probability of acceptance from every product state."""
    return max_reachability(pmdp.mdp, accepting_states(pmdp), method)


def max_ec_probability(
    mdp: FiniteMDP, ldba: Automaton | Product, method: Method = "vi", *, max_states: int = 0
) -> float:
    """Return ``Pmax`` of reaching an accepting EC of ``mdp ⊗ ldba`` from the initial state.

    This is ``Pmax(φ)`` of the MDP when the LDBA of φ is good for MDPs (Hahn et al., TACAS
    2020): the initial state's value, or the start distribution's average of its values.
    """
    pmdp = product(mdp, ldba, max_states=max_states)
    return float(max_acceptance(pmdp, method)[pmdp.initial])


def policy_probability(pmdp: ProductMDP, choice: np.ndarray) -> np.ndarray:
    """Return the probability of acceptance from every product state under a fixed policy.

    ``choice[x]`` is the local choice (``0..``) of product state ``x``: a memoryless policy of
    the product, i.e. a policy of the MDP with the automaton state as memory.  Its Markov
    chain is accepting on a run iff the run ends in a bottom SCC whose inner transitions
    carry every set (Baier & Katoen, Thm. 10.56 for Büchi); the probability of reaching such
    an SCC is the solution of ``(I - P_TT) x_T = P_T,acc 1`` over the transient states that
    reach it (a non-singular system: from each of them a bottom SCC is reached almost
    surely), solved by scipy's sparse LU.
    """
    mdp = pmdp.mdp
    n = mdp.num_states
    choice = np.asarray(choice, dtype=np.int64)
    k = np.diff(mdp.row_groups)
    if choice.shape != (n,) or bool((choice < 0).any()) or bool((choice >= k).any()):
        raise CheckError("policy: one valid choice per product state is needed")
    rows = mdp.row_groups[:-1] + choice
    P = mdp.matrix[rows].tocsr()
    P.eliminate_zeros()
    coo = P.tocoo()
    src, dst = coo.row.astype(np.int64), coo.col.astype(np.int64)
    comp = _sccs_of(n, src, dst)
    leaves = np.zeros(int(comp.max()) + 1, dtype=bool)
    leaves[comp[src[comp[src] != comp[dst]]]] = True
    bottom = ~leaves
    # Marks of the chosen rows' entries inside their SCC.
    e_rows = _ranges(mdp.row_ptr[rows], mdp.row_ptr[rows + 1] - mdp.row_ptr[rows])
    e_src = np.repeat(np.arange(n), mdp.row_ptr[rows + 1] - mdp.row_ptr[rows])
    e_dst = mdp.succ[e_rows]
    inner = (comp[e_src] == comp[e_dst]) & (mdp.prob[e_rows] > 0)
    seen = np.zeros(len(leaves), dtype=np.int64)
    np.bitwise_or.at(seen, comp[e_src[inner]], pmdp.marks[e_rows[inner]])
    acc_comp = bottom & (seen == pmdp.full)
    acc = acc_comp[comp]
    x = acc.astype(np.float64)
    can = _reach(n, dst, src, acc)
    trans = can & ~acc
    if trans.any():
        t = np.flatnonzero(trans)
        A = sp.identity(len(t), format="csc") - P[t][:, t].tocsc()
        b = np.asarray(P[t][:, np.flatnonzero(acc)].sum(axis=1)).ravel()

        x[t] = np.clip(np.atleast_1d(spsolve(A, b)), 0.0, 1.0)
    return x
