"""Interval MDPs: end components under the support condition, and robust reachability from above.

An :class:`IntervalMDP` has, like :class:`~ltlsynth.check.mdp.FiniteMDP`, states that own
rows (choices) that own entries, but each entry ``e`` carries an interval
``[low[e], up[e]]`` instead of a probability: a choice may resolve to any distribution
``p`` with ``low <= p <= up`` and ``sum p = 1`` (the interval polytope; Givan, Leach & Dean,
*Bounded-parameter Markov decision processes*, AIJ 2000; Lahijanian, Andersson & Belta,
*Formal verification and synthesis for discrete-time stochastic systems*, IEEE TAC 2015).
``marks[e]`` is the bitmask of the generalised-Büchi acceptance sets the entry's transition
carries.

Everything here is **one-player**: the choice of the row and the resolution of its interval
are made by the same side, which either maximises or minimises a probability.  The sound
abstraction needs exactly that (:mod:`ltlsynth.check.sound.certify`): for the lower bound,
the policy's unresolved actions, the kernel's unresolved probabilities and a cell's
unresolved letter all act against acceptance; for the upper bound, all for it.

Algorithms (all vectorised numpy; scipy finds the SCCs):

* :func:`end_components` — maximal end components with the *support condition*: a row can
  stay inside a set ``T`` iff every entry with ``low > 0`` leads into ``T`` and the upper
  bounds of the entries inside ``T`` sum to at least 1 (then some distribution of the
  polytope has support exactly the entries inside ``T`` with ``up > 0``).  The iterated SCC
  refinement of de Alfaro (1997) / Baier & Katoen (Alg. 47) with that test (Dutreix &
  Coogan, *Satisfiability bounds for ω-regular properties in interval-valued Markov chains*,
  CDC 2018, use the same graph view for IMCs).
* :func:`max_reach` — ``Pmax(F target)`` over rows *and* interval resolutions, computed by
  *interval iteration* (Haddad & Monmege, *Interval iteration algorithm for MDPs and IMDPs*,
  TCS 2018; Baier, Klein, Leuschner, Parker & Wunderlich, CAV 2017): the states that cannot
  reach the target are fixed to 0, the maximal end components outside the target are
  collapsed into one state each (their staying rows dropped), and then two value iterations
  run side by side, one from 1 (above) and one from 0 (below), with the robust Bellman step
  ``max_rows max_{p in polytope} sum p x`` computed by sorting the successors by value and
  filling the free mass ``1 - sum low`` into the best ones first (Givan et al. 2000).
  **Convergence criterion**: stop when ``upper - lower <= tol`` on every state (or on the
  states of interest), or when the sweep or time budget is spent.  The iterate from above
  never goes below the true value (the operator is monotone and the true value is its
  fixpoint), so a result taken at *any* sweep is a sound upper bound; that is the figure
  the certificate uses.  Mass that the sort-and-fill cannot place because rounding made
  ``sum up`` fall just below 1 is counted as value 1 from above and 0 from below.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ltlsynth.errors import CheckError

__all__ = [
    "IntervalMDP",
    "ReachResult",
    "accepting_region",
    "end_components",
    "max_reach",
    "rejecting_region",
    "robust_step",
]

#: How far the sums of an interval row may stray from a proper polytope (sum low <= 1 <= sum up).
SUM_TOLERANCE = 1e-9
#: Slack of the support condition where admitting a set as an end component errs on the safe
#: side (the adversary's winning region for the lower bound; the accepting region for the
#: upper bound): sum up >= 1 - SLACK.
SLACK = 1e-9


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    offsets = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(np.asarray(starts, dtype=np.int64), counts) + offsets


@dataclass(frozen=True, eq=False)
class IntervalMDP:
    """A finite interval MDP (module docstring); validated on construction."""

    row_groups: np.ndarray
    row_ptr: np.ndarray
    succ: np.ndarray
    low: np.ndarray
    up: np.ndarray
    marks: np.ndarray

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("row_groups", "row_ptr", "succ", "marks"):
            set_(self, name, np.ascontiguousarray(np.asarray(getattr(self, name)), dtype=np.int64))
        for name in ("low", "up"):
            set_(
                self, name, np.ascontiguousarray(np.asarray(getattr(self, name)), dtype=np.float64)
            )
        rg, rp = self.row_groups, self.row_ptr
        n, m, e = len(rg) - 1, len(rp) - 1, len(self.succ)
        if n < 1 or rg[0] != 0 or rg[-1] != m or bool((np.diff(rg) < 1).any()):
            raise CheckError("interval MDP: every state needs at least one row")
        if rp[0] != 0 or rp[-1] != e or bool((np.diff(rp) < 1).any()):
            raise CheckError("interval MDP: every row needs at least one entry")
        if not (len(self.low) == len(self.up) == len(self.marks) == e):
            raise CheckError("interval MDP: entry arrays of different lengths")
        if e and (int(self.succ.min()) < 0 or int(self.succ.max()) >= n):
            raise CheckError("interval MDP: successor out of range")
        lo, up = self.low, self.up
        if not (np.isfinite(lo).all() and np.isfinite(up).all()):
            raise CheckError("interval MDP: non-finite interval bound")
        if bool((lo < 0).any() or (up > 1).any() or (lo > up).any()):
            raise CheckError("interval MDP: an interval outside 0 <= low <= up <= 1")
        row = self.row_of_entry
        slo = np.bincount(row, lo, minlength=m)
        sup = np.bincount(row, up, minlength=m)
        if bool((slo > 1 + SUM_TOLERANCE).any() or (sup < 1 - SUM_TOLERANCE).any()):
            raise CheckError("interval MDP: a row whose intervals admit no distribution")

    @property
    def num_states(self) -> int:
        """The number of states."""
        return len(self.row_groups) - 1

    @property
    def num_rows(self) -> int:
        """The number of rows (choices)."""
        return len(self.row_ptr) - 1

    @property
    def row_of_entry(self) -> np.ndarray:
        """The row of each entry."""
        return np.repeat(np.arange(self.num_rows, dtype=np.int64), np.diff(self.row_ptr))

    @property
    def state_of_row(self) -> np.ndarray:
        """The state of each row."""
        return np.repeat(np.arange(self.num_states, dtype=np.int64), np.diff(self.row_groups))

    @classmethod
    def from_rows(
        cls, rows: list[list[dict[int, tuple[float, float] | tuple[float, float, int]]]]
    ) -> IntervalMDP:
        """Build from ``rows[s][r] = {succ: (low, up[, marks])}`` (tests and small examples)."""
        rg, rp, su, lo, up, mk = [0], [0], [], [], [], []
        for state_rows in rows:
            for r in state_rows:
                for t, iv in r.items():
                    su.append(t)
                    lo.append(iv[0])
                    up.append(iv[1])
                    mk.append(iv[2] if len(iv) > 2 else 0)
                rp.append(len(su))
            rg.append(len(rp) - 1)
        return cls(
            np.array(rg), np.array(rp), np.array(su), np.array(lo), np.array(up), np.array(mk)
        )


# ---------------------------------------------------------------------- graph analysis
def _sccs(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    g = sp.csr_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n))
    _, comp = csgraph.connected_components(g, directed=True, connection="strong")
    return np.asarray(comp, dtype=np.int64)


def _backward_reach(n: int, src: np.ndarray, dst: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """States that can reach a ``seeds`` state over edges ``src -> dst``."""
    if not seeds.any():
        return np.zeros(n, dtype=bool)
    root = n
    s = np.concatenate([dst, np.full(int(seeds.sum()), root)])
    d = np.concatenate([src, np.flatnonzero(seeds)])
    g = sp.csr_matrix((np.ones(len(s), dtype=np.int8), (s, d)), shape=(n + 1, n + 1))
    order = csgraph.breadth_first_order(g, root, directed=True, return_predecessors=False)
    out = np.zeros(n + 1, dtype=bool)
    out[order] = True
    return out[:n]


def end_components(
    imdp: IntervalMDP,
    states: np.ndarray | None = None,
    allowed: np.ndarray | None = None,
    slack: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(component, rows)``: the maximal end components under the support condition.

    ``component[s]`` numbers the MEC holding ``s`` (``-1``: none); ``rows`` marks the rows
    that can stay inside their state's MEC.  ``states`` (a mask) restricts the search to a
    sub-model; ``allowed`` (a mask over entries) treats every other entry as leaving (an
    entry with ``low > 0`` that is not allowed rules its row out, one with ``low = 0`` is
    simply not used).  A row stays inside a candidate set ``T`` iff its ``low > 0`` entries
    all lead into ``T`` and are allowed, and its allowed entries into ``T`` have upper bounds
    summing to at least ``1 - slack``.
    """
    n, m = imdp.num_states, imdp.num_rows
    e_row = imdp.row_of_entry
    e_src = imdp.state_of_row[e_row]
    e_dst = imdp.succ
    ok_entry = np.ones(len(e_dst), dtype=bool) if allowed is None else np.asarray(allowed, bool)
    alive_state = np.ones(n, dtype=bool) if states is None else np.asarray(states, bool).copy()
    row_alive = alive_state[imdp.state_of_row].copy()
    forced = imdp.low > 0
    usable = imdp.up > 0
    while True:
        alive_state = np.bincount(imdp.state_of_row[row_alive], minlength=n) > 0
        row_alive &= alive_state[imdp.state_of_row]
        live = row_alive[e_row] & ok_entry & usable & alive_state[e_dst]
        comp = _sccs(n, e_src[live], e_dst[live])
        inside = row_alive[e_row] & ok_entry & alive_state[e_dst] & (comp[e_src] == comp[e_dst])
        # forced entries that leave (or are not allowed) kill their row
        bad = np.zeros(m, dtype=bool)
        bad[e_row[forced & ~inside]] = True
        cap = np.bincount(e_row, np.where(inside, imdp.up, 0.0), minlength=m)
        keep = row_alive & ~bad & (cap >= 1.0 - slack)
        if np.array_equal(keep, row_alive):
            break
        row_alive = keep
    alive_state = np.bincount(imdp.state_of_row[row_alive], minlength=n) > 0
    out = np.full(n, -1, dtype=np.int64)
    if alive_state.any():
        _, dense = np.unique(comp[alive_state], return_inverse=True)
        out[alive_state] = dense
    return out, row_alive


def _inner_entries(imdp: IntervalMDP, comp: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Entries of MEC rows that stay in the MEC with positive upper bound."""
    e_row = imdp.row_of_entry
    e_src = imdp.state_of_row[e_row]
    c_src = comp[e_src]
    return rows[e_row] & (imdp.up > 0) & (c_src >= 0) & (comp[imdp.succ] == c_src)


def accepting_region(
    imdp: IntervalMDP, num_sets: int, states: np.ndarray | None = None, slack: float = SLACK
) -> np.ndarray:
    """States in an end component whose inner transitions carry every acceptance set.

    Within such a component the maximiser can stay forever and use every inner entry with
    positive probability, so it visits every set infinitely often almost surely.
    """
    comp, rows = end_components(imdp, states, slack=slack)
    if not (comp >= 0).any():
        return np.zeros(imdp.num_states, dtype=bool)
    inner = _inner_entries(imdp, comp, rows)
    seen = np.zeros(int(comp.max()) + 1, dtype=np.int64)
    src = imdp.state_of_row[imdp.row_of_entry[inner]]
    np.bitwise_or.at(seen, comp[src], imdp.marks[inner])
    full = (1 << max(num_sets, 1)) - 1
    good = seen & full == full
    return (comp >= 0) & good[np.maximum(comp, 0)]


def rejecting_region(
    imdp: IntervalMDP, num_sets: int, states: np.ndarray | None = None, slack: float = SLACK
) -> np.ndarray:
    """States in an end component that avoids some acceptance set forever.

    For each set ``i``, the end components of the model in which the entries carrying ``i``
    count as leaving; a run that stays in one sees ``i`` finitely often, so the generalised
    Büchi condition fails (a disjunction of co-Büchi conditions: it suffices to reach such a
    component, Baier & Katoen Sec. 10.6.4 for Rabin conditions).
    """
    out = np.zeros(imdp.num_states, dtype=bool)
    for i in range(max(num_sets, 1)):
        allowed = (imdp.marks >> i) & 1 == 0
        comp, _ = end_components(imdp, states, allowed=allowed, slack=slack)
        out |= comp >= 0
    return out


def _prob1(imdp: IntervalMDP, target: np.ndarray) -> np.ndarray:
    """States with ``Pmax(F target) = 1`` (the nested fixpoint of Baier & Katoen, Alg. 46,
    with the support condition).

    Keep ``X``; a row is *safe* for ``X`` when its ``low > 0`` entries all lead into ``X``
    and the upper bounds into ``X`` sum to at least 1 (exact test: admitting a row by a
    rounding error would claim probability 1 where it is not); the next ``X`` is the set of
    states that reach ``target`` over the ``up > 0`` entries of safe rows into ``X``.  The
    maximiser wins with probability 1 on the fixpoint by resolving every safe row with full
    support inside ``X``.
    """
    n, m = imdp.num_states, imdp.num_rows
    e_row = imdp.row_of_entry
    e_src = imdp.state_of_row[e_row]
    e_dst = imdp.succ
    keep = np.ones(n, dtype=bool)
    while True:
        into = keep[e_dst]
        bad = np.zeros(m, dtype=bool)
        bad[e_row[(imdp.low > 0) & ~into]] = True
        cap = np.bincount(e_row, np.where(into, imdp.up, 0.0), minlength=m)
        safe = ~bad & (cap >= 1.0) & keep[imdp.state_of_row]
        ok = safe[e_row] & into & (imdp.up > 0)
        new = _backward_reach(n, e_src[ok], e_dst[ok], target & keep) | (target & keep)
        if np.array_equal(new, keep):
            return keep
        keep = new


# ---------------------------------------------------------------------- the Bellman step
def _pad(row_ptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Padded entry indices ``[len(rows), w]`` of ``rows`` (``-1``: padding), one width."""
    deg = row_ptr[rows + 1] - row_ptr[rows]
    w = int(deg.max()) if len(rows) else 1
    col = np.arange(max(w, 1))[None, :]
    valid = col < deg[:, None]
    return np.where(valid, row_ptr[rows][:, None] + col, -1), valid


def _width_classes(deg: np.ndarray) -> list[np.ndarray]:
    """Group row indices by their entry count rounded up to a power of two."""
    width = np.ones(len(deg), dtype=np.int64)
    while True:
        small = width < deg
        if not small.any():
            break
        width[small] *= 2
    return [np.flatnonzero(width == w) for w in np.unique(width).tolist()]


class _Plain:
    """Rows stepped by sort-and-fill: ``max_{p in polytope} sum p x`` (Givan et al. 2000)."""

    def __init__(
        self,
        row_ptr: np.ndarray,
        succ: np.ndarray,
        low: np.ndarray,
        up: np.ndarray,
        rows: np.ndarray,
    ) -> None:
        self.blocks = []
        deg = row_ptr[rows + 1] - row_ptr[rows]
        for cls in _width_classes(deg):
            r = rows[cls]
            idx, valid = _pad(row_ptr, r)
            safe = np.where(valid, idx, 0)
            s = np.where(valid, succ[safe], 0)
            lo = np.where(valid, low[safe], 0.0)
            cap = np.where(valid, up[safe] - low[safe], 0.0)
            free = np.maximum(1.0 - lo.sum(axis=1), 0.0)
            self.blocks.append((cls, s, lo, cap, free))
        self.n = len(rows)

    def step(self, x: np.ndarray, leftover_value: float) -> np.ndarray:
        out = np.empty(self.n, dtype=np.float64)
        for cls, s, lo, cap, free in self.blocks:
            v = x[s]
            order = np.argsort(-v, axis=1, kind="stable")
            vs = np.take_along_axis(v, order, axis=1)
            cs = np.take_along_axis(cap, order, axis=1)
            before = np.cumsum(cs, axis=1) - cs
            extra = np.clip(free[:, None] - before, 0.0, cs)
            left = np.maximum(free - extra.sum(axis=1), 0.0)
            out[cls] = (lo * v).sum(axis=1) + (extra * vs).sum(axis=1) + left * leftover_value
        return out


class _Ratio:
    """Rows of a collapsed end component: the best exit, ``max sum_out p x / sum_out p``.

    Inside a collapsed component the maximiser may loop as long as it likes, so a row is
    worth the best *normalised* exit distribution it allows: outside entries ``o`` at
    ``low <= p <= up`` with a total outside mass ``t`` in ``[A, B]``, ``A = max(sum_o low,
    1 - sum_in up)``, ``B = min(sum_o up, 1 - sum_in low)`` (the inside must absorb the
    rest), ``t > 0``.  For a fixed ``t`` the numerator is a sort-and-fill; as a function of
    ``t`` the ratio rises while the next filled entry beats the running average and falls
    after, so its maximum lies at ``A``, ``B`` or a breakpoint of the fill, which are all
    evaluated.  A row that cannot leave (``B = 0``) is worth nothing (``-inf``).
    """

    def __init__(
        self,
        row_ptr: np.ndarray,
        succ: np.ndarray,
        low: np.ndarray,
        up: np.ndarray,
        rows: np.ndarray,
        own: np.ndarray,
    ) -> None:
        self.blocks = []
        self.n = len(rows)
        deg = row_ptr[rows + 1] - row_ptr[rows]
        for cls in _width_classes(deg):
            r = rows[cls]
            idx, valid = _pad(row_ptr, r)
            safe = np.where(valid, idx, 0)
            s = succ[safe]
            inside = valid & (s == own[cls][:, None])
            out = valid & ~inside
            lo = np.where(out, low[safe], 0.0)
            cap = np.where(out, up[safe] - low[safe], 0.0)
            in_lo = np.where(inside, low[safe], 0.0).sum(axis=1)
            in_up = np.where(inside, up[safe], 0.0).sum(axis=1)
            lo_out = lo.sum(axis=1)
            a = np.maximum(lo_out, 1.0 - in_up)
            b = np.minimum(lo_out + cap.sum(axis=1), 1.0 - in_lo)
            self.blocks.append((cls, np.where(out, s, 0), lo, cap, lo_out, a, b))

    def step(self, x: np.ndarray) -> np.ndarray:
        res = np.empty(self.n, dtype=np.float64)
        for cls, s, lo, cap, lo_out, a, b in self.blocks:
            v = x[s]
            order = np.argsort(-v, axis=1, kind="stable")
            vs = np.take_along_axis(v, order, axis=1)
            cs = np.take_along_axis(cap, order, axis=1)
            base = (lo * v).sum(axis=1)
            before = np.cumsum(cs, axis=1) - cs
            fmin = np.maximum(a - lo_out, 0.0)
            fmax = np.maximum(b - lo_out, fmin)
            # candidate fills: fmin, fmax, and every cumulative cap in between
            cand = np.concatenate([fmin[:, None], fmax[:, None], before + cs], axis=1)
            cand = np.clip(cand, fmin[:, None], fmax[:, None])
            num = base[:, None] + (
                np.clip(cand[:, :, None] - before[:, None, :], 0.0, cs[:, None, :]) * vs[:, None, :]
            ).sum(axis=2)
            den = lo_out[:, None] + cand
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(den > 0, num / den, -np.inf)
            best = ratio.max(axis=1)
            res[cls] = np.where(b > 0, best, -np.inf)
        return res


def robust_step(imdp: IntervalMDP, x: np.ndarray, maximise: bool = True) -> np.ndarray:
    """Return per row ``max`` (or ``min``) over the interval polytope of ``sum p x``."""
    rows = np.arange(imdp.num_rows)
    b = _Plain(imdp.row_ptr, imdp.succ, imdp.low, imdp.up, rows)
    x = np.asarray(x, dtype=np.float64)
    if maximise:
        return b.step(x, 0.0)
    return 1.0 - b.step(1.0 - x, 0.0)


# ---------------------------------------------------------------------- reachability
@dataclass(frozen=True)
class ReachResult:
    """Bounds ``lower <= Pmax(F target) <= upper`` per state, and how the iteration ended."""

    lower: np.ndarray
    upper: np.ndarray
    sweeps: int
    converged: bool
    seconds: float


def max_reach(
    imdp: IntervalMDP,
    target: np.ndarray,
    *,
    tol: float = 1e-9,
    watch: np.ndarray | None = None,
    max_sweeps: int = 1_000_000,
    deadline: float | None = None,
) -> ReachResult:
    """Bound ``Pmax(F target)`` over rows and interval resolutions by interval iteration.

    See the module docstring for the algorithm and the convergence criterion: the sweeps
    stop once ``upper - lower <= tol`` on the ``watch`` states (a mask; all states by
    default), after ``max_sweeps``, or at ``deadline`` (a :func:`time.monotonic` value);
    ``upper`` is a sound upper bound and ``lower`` a sound lower bound whenever they stop.
    The maximal end components of the non-target states are collapsed first; a collapsed
    component's rows are worth their best normalised exit (:class:`_Ratio`).
    """
    t0 = time.monotonic()
    n = imdp.num_states
    target = np.asarray(target, dtype=bool)
    if target.shape != (n,):
        raise CheckError(f"target mask of shape {target.shape}, expected ({n},)")
    e_row = imdp.row_of_entry
    e_src = imdp.state_of_row[e_row]
    pos = imdp.up > 0
    can = _backward_reach(n, e_src[pos], imdp.succ[pos], target)
    one = _prob1(imdp, target) & ~target
    rest = can & ~target & ~one
    target = target | one
    comp, _ = end_components(imdp, rest, slack=0.0)
    k = int(comp.max()) + 1 if (comp >= 0).any() else 0
    _, node = np.unique(np.where(comp >= 0, comp, k + np.arange(n)), return_inverse=True)
    node = node.astype(np.int64)
    num_nodes = int(node.max()) + 1 if n else 0
    fixed = np.zeros(num_nodes)
    fixed[node[target]] = 1.0
    is_rest = np.zeros(num_nodes, dtype=bool)
    is_rest[node[rest]] = True
    sor = imdp.state_of_row
    rows_all = np.flatnonzero(rest[sor])
    in_mec = comp[sor[rows_all]] >= 0
    plain_rows, mec_rows = rows_all[~in_mec], rows_all[in_mec]
    nsucc = node[imdp.succ]
    plain = _Plain(imdp.row_ptr, nsucc, imdp.low, imdp.up, plain_rows)
    ratio = _Ratio(imdp.row_ptr, nsucc, imdp.low, imdp.up, mec_rows, node[sor[mec_rows]])
    owner = np.concatenate([node[sor[plain_rows]], node[sor[mec_rows]]])
    order = np.argsort(owner, kind="stable")
    owner_sorted = owner[order]
    starts = (
        np.flatnonzero(np.r_[True, owner_sorted[1:] != owner_sorted[:-1]])
        if owner.size
        else np.zeros(0, np.int64)
    )
    groups = owner_sorted[starts] if owner.size else np.zeros(0, np.int64)
    xl = fixed.copy()
    xu = fixed.copy()
    xu[is_rest] = 1.0
    watch_mask = rest if watch is None else (np.asarray(watch, dtype=bool) & rest)
    watch_nodes = np.unique(node[watch_mask])
    sweeps, converged = 0, not bool(groups.size)

    def bellman(x: np.ndarray, leftover: float) -> np.ndarray:
        vals = np.concatenate([plain.step(x, leftover), ratio.step(x)])
        best = np.maximum.reduceat(vals[order], starts)
        return np.maximum(best, 0.0)

    while not converged and sweeps < max_sweeps:
        sweeps += 1
        # both sequences are monotone; min/max keep the sound side against rounding
        xu[groups] = np.minimum(xu[groups], bellman(xu, 1.0))
        xl[groups] = np.maximum(xl[groups], bellman(xl, 0.0))
        gap = float(np.max(xu[watch_nodes] - xl[watch_nodes])) if watch_nodes.size else 0.0
        if gap <= tol:
            converged = True
            break
        if deadline is not None and time.monotonic() > deadline:
            break
    lo, hi = xl[node], xu[node]
    lo[~can] = hi[~can] = 0.0
    lo[target] = hi[target] = 1.0
    return ReachResult(lo, hi, sweeps, converged, time.monotonic() - t0)
