"""The experience set E of LCNFQ and its projections E_q (arXiv 1809.07823, Section 3).

E holds one row per product transition ``(s, q, a, s', q', r, done)``: the env state and
automaton state before the move, the action (env actions first, then the ε-jumps), the state
after it, the reward and whether the run died (entered the rejecting sink), after which no
value is bootstrapped.  A run cut off by the episode length is *not* ``done``: its last target
still bootstraps from ``B_q'(s')``.  E_q, the rows whose *source* automaton state is q, is
what the net B_q is fitted on.

Episodes are simulated as one numpy batch on the product; exploration is ε-greedy on the
current nets (ε = 1 at first, i.e. uniformly random among the actions valid at q: jumps are
offered exactly where the product's action mask allows them).

**Counterfactual product experience** (:func:`counterfactual`).  Only the environment is
unknown to the learner; the automaton is its own.  So one environment transition
``(s, a, s')`` with label ``L(s')`` is a transition of the product from *every* automaton
state q, not only from the one the run was in:
``(s, q, a, s', δ(q, L(s')), r(q, L(s')))``, with the product's sink rule (no edge, or a dead
target: ``q' = -1``, reward ``r_n``, no bootstrap).  Likewise every ε-jump ``q → q'`` of the
LDBA is a product transition ``(s, q, jump, s, q', r_n)`` at every visited env state s, with
no environment sample at all.  This is the *counterfactual reasoning* of Toro Icarte,
Klassen, Valenzano, McIlraith, "Using Reward Machines for High-Level Task Specification and
Decomposition in Reinforcement Learning" (ICML 2018; CRM in the JAIR 2022 journal version,
"Reward Machines: Exploiting Reward Function Structure in Reinforcement Learning"), applied
to the LDBA product of LCNFQ.  It is model-free with respect to the MDP (nothing about the
env's transition law is assumed or estimated), and it gives every net B_q all the samples
instead of its projection E_q only.

The reward of a counterfactual move.  The accepting-frontier reward (arXiv 1902.00778,
Sec. 4) depends on the frontier, which is part of the product state but not of the nets'
input.  For the automaton state the run really was in, the real reward (real frontier, real
random term) is kept.  For every other q the move is taken from the product state
``(s, q, F = all sets)``, the frontier a run has after a reset: it hits iff it carries any
mark.  With one acceptance set (the Mars specs after minimisation, and every reach-and-stay
property) the frontier is always "all sets", so this *is* the product's reward; with several
sets it is the reward of a real product transition from the full frontier -- a correct
sample of the product, though from a frontier the runs at q may not have.

Consistent product states only.  A run is at ``(s, q)`` only if q was entered by reading
``L(s)``: q is ``δ(p, L(s))`` for some p, or an ε-jump away from such a state (the letter of
a reset state is read too, see :mod:`ltlsynth.product`).  A pair ``(s, q)`` outside this set
is never visited by any run, so its rows would only spend the net's capacity on values that
are never read (e.g. the net of "inside target 2 and must stay" on every state outside
target 2).  :func:`counterfactual` marks the consistent rows (``weight``); the fit uses only
those.  The real rows are always consistent.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "CounterfactualSet",
    "ExperienceSet",
    "VisitCounts",
    "argmax_random_ties",
    "collect_episodes",
    "count_guided_actions",
    "counterfactual",
    "hopeless_letters",
    "mask_table",
    "random_valid_actions",
    "with_idle_rows",
]

#: Action values: (env states [N, n], automaton states [N]) -> float[N, A], -inf where invalid.
Values = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class ExperienceSet:
    """A growing set of product transitions held as parallel numpy arrays."""

    state_dim: int
    s: np.ndarray = field(init=False)
    q: np.ndarray = field(init=False)
    a: np.ndarray = field(init=False)
    s2: np.ndarray = field(init=False)
    q2: np.ndarray = field(init=False)
    r: np.ndarray = field(init=False)
    done: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.state_dim
        self.s = np.zeros((0, n), dtype=np.float64)
        self.q = np.zeros(0, dtype=np.int64)
        self.a = np.zeros(0, dtype=np.int64)
        self.s2 = np.zeros((0, n), dtype=np.float64)
        self.q2 = np.zeros(0, dtype=np.int64)
        self.r = np.zeros(0, dtype=np.float64)
        self.done = np.zeros(0, dtype=bool)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def add(
        self,
        s: np.ndarray,
        q: np.ndarray,
        a: np.ndarray,
        s2: np.ndarray,
        q2: np.ndarray,
        r: np.ndarray,
        done: np.ndarray,
    ) -> None:
        """Append a block of transitions (all arrays with the same first dimension)."""
        self.s = np.concatenate([self.s, np.asarray(s, dtype=np.float64)])
        self.q = np.concatenate([self.q, np.asarray(q, dtype=np.int64)])
        self.a = np.concatenate([self.a, np.asarray(a, dtype=np.int64)])
        self.s2 = np.concatenate([self.s2, np.asarray(s2, dtype=np.float64)])
        self.q2 = np.concatenate([self.q2, np.asarray(q2, dtype=np.int64)])
        self.r = np.concatenate([self.r, np.asarray(r, dtype=np.float64)])
        self.done = np.concatenate([self.done, np.asarray(done, dtype=bool)])

    def projection(self, q: int) -> np.ndarray:
        """The row indices of E_q: transitions that leave automaton state ``q``."""
        return np.flatnonzero(self.q == q)

    def projections(self, num_q: int) -> list[np.ndarray]:
        """E_q for every automaton state ``0..num_q-1``."""
        return [self.projection(q) for q in range(num_q)]

    def to_dict(self) -> dict[str, Any]:
        """A plain dict of numpy arrays (for checkpoints)."""
        return {
            "state_dim": self.state_dim,
            "s": self.s,
            "q": self.q,
            "a": self.a,
            "s2": self.s2,
            "q2": self.q2,
            "r": self.r,
            "done": self.done,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExperienceSet:
        """Rebuild from :meth:`to_dict` (arrays may be numpy arrays or CPU tensors)."""
        e = cls(int(d["state_dim"]))
        e.add(*(np.asarray(d[k]) for k in ("s", "q", "a", "s2", "q2", "r", "done")))
        return e


def mask_table(product: Any) -> np.ndarray:
    """``bool[num_q, num_actions]``: which actions (env actions, then jumps) are valid at q."""
    return np.stack([np.asarray(product.action_mask(q), dtype=bool) for q in range(product.num_q)])


def argmax_random_ties(vals: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Row-wise argmax of ``vals`` (float[N, A]), ties broken uniformly at random."""
    best = vals.max(axis=1, keepdims=True)
    keys = rng.random(vals.shape)
    keys[~(vals >= best)] = -1.0
    return np.argmax(keys, axis=1).astype(np.int64)


@dataclass
class VisitCounts:
    """Visit counts ``n(cell, q)`` of env states on a coarse grid, one grid per automaton state.

    The grid has cells of side ``cell`` (env units) over the box ``[lo, hi]``; states outside
    it count in the nearest border cell.  Used by count-based exploration
    (:func:`count_guided_actions`).
    """

    lo: np.ndarray
    cell: float
    shape: tuple[int, ...]
    counts: np.ndarray  # int64[num_q, prod(shape)]
    #: ``n(cell, q, a)``: how often action a was taken from the cell at q (``[num_q, cells,
    #: A]``; ``A = 0`` when only states are counted).
    tried: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0), dtype=np.int64))

    #: The most cells a grid may have (per automaton state).
    MAX_CELLS = 1 << 22

    def __post_init__(self) -> None:
        # cells(): the largest index per axis and the row-major strides of the grid
        shape = np.asarray(self.shape, dtype=np.int64)
        self._top = shape - 1
        self._strides = np.concatenate([np.cumprod(shape[::-1])[::-1][1:], [1]]).astype(np.int64)

    @classmethod
    def grid(
        cls, lo: np.ndarray, hi: np.ndarray, cell: float, num_q: int, num_actions: int = 0
    ) -> VisitCounts:
        """An all-zero grid of cells of side ``cell`` over ``[lo, hi]`` for ``num_q`` states.

        With ``num_actions`` > 0 it also counts the actions taken per cell (:attr:`tried`).
        """
        lo = np.asarray(lo, dtype=np.float64).reshape(-1)
        hi = np.asarray(hi, dtype=np.float64).reshape(-1)
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise ValueError("visit counts need a finite box")
        if cell <= 0:
            raise ValueError("visit counts need a cell side > 0")
        shape = tuple(int(max(1, np.ceil((h - l) / cell))) for l, h in zip(lo, hi, strict=True))
        size = int(np.prod(shape, dtype=np.float64))
        if size > cls.MAX_CELLS:
            raise ValueError(f"visit-count grid too fine: {size} cells (at most {cls.MAX_CELLS})")
        tried = np.zeros((num_q, size if num_actions else 0, num_actions), dtype=np.int64)
        return cls(lo, float(cell), shape, np.zeros((num_q, size), dtype=np.int64), tried)

    def cells(self, s: np.ndarray) -> np.ndarray:
        """The flat cell index of each row of ``s`` (float[..., n]; row-major over the grid)."""
        idx = np.floor((np.asarray(s, dtype=np.float64) - self.lo) / self.cell).astype(np.int64)
        np.maximum(idx, 0, out=idx)
        np.minimum(idx, self._top, out=idx)
        return idx @ self._strides

    def add(self, s: np.ndarray, q: np.ndarray, a: np.ndarray | None = None) -> None:
        """Count one visit of each ``(s[i], q[i])`` (and try of ``a[i]``); sink rows are skipped."""
        q = np.asarray(q, dtype=np.int64)
        keep = q >= 0
        cells = self.cells(np.asarray(s)[keep])
        np.add.at(self.counts, (q[keep], cells), 1)
        if a is not None and self.tried.shape[2]:
            np.add.at(self.tried, (q[keep], cells, np.asarray(a, dtype=np.int64)[keep]), 1)

    def of(self, s: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``n(cell(s[i]), q[i])`` for each row (0 for the sink)."""
        q = np.asarray(q, dtype=np.int64)
        out = self.counts[np.maximum(q, 0), self.cells(s)]
        return np.where(q >= 0, out, 0)


def count_guided_actions(
    counts: VisitCounts,
    mask: np.ndarray,
    s: np.ndarray,
    q: np.ndarray,
    reach: np.ndarray,
    jump_targets: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """Draw, per row, a valid action heading to the least-visited cell (ties uniformly at random).

    Count-based exploration (Strehl, Littman, "An analysis of model-based Interval Estimation
    for Markov Decision Processes", JCSS 2008; Bellemare et al., "Unifying Count-Based
    Exploration and Intrinsic Motivation", NeurIPS 2016; Tang et al., "#Exploration", NeurIPS
    2017, whose counts are on a hashed, here a gridded, state): env action ``a`` is scored by
    ``n(cell(s + reach[a]), q)``, the visit count where holding it is expected to lead
    (``reach[a]``, float[num_env_actions, n], is the mean displacement of a held action,
    estimated from the experience); ε-jump ``i`` by ``n(cell(s), jump_targets[q, i])``.
    """
    s = np.asarray(s, dtype=np.float64)
    q = np.asarray(q, dtype=np.int64)
    qc = np.maximum(q, 0)
    n_env = reach.shape[0]
    num_a = mask.shape[1]
    score = np.full((s.shape[0], num_a), np.inf)
    if n_env:
        # every env action's lookahead cell at once: [A, N] (the same sums as one at a time)
        ahead = counts.cells(s[None, :, :] + reach[:, None, :])
        score[:, :n_env] = np.where(q >= 0, counts.counts[qc[None, :], ahead], 0).T
    jt = np.asarray(jump_targets, dtype=np.int64)
    for i in range(num_a - n_env):
        tgt = jt[qc, i] if jt.size else np.full(q.shape, -1)
        score[:, n_env + i] = np.where(tgt >= 0, counts.of(s, tgt), np.inf)
    if counts.tried.shape[2]:
        # lexicographic: the action least tried from this cell first, then the lookahead
        tried = counts.tried[qc, counts.cells(s)].astype(np.float64)  # [N, A]
        finite = np.where(np.isfinite(score), score, 0.0)
        score = tried * (finite.max(initial=0.0) + 1.0) + score
    vals = np.where(mask[qc], -score, -np.inf)
    return argmax_random_ties(vals, rng)


def random_valid_actions(mask: np.ndarray, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Draw, for each row, an action uniformly among those valid at ``q`` (``mask[q]``)."""
    m = mask[q]
    keys = rng.random(m.shape)
    keys[~m] = -1.0
    return np.argmax(keys, axis=1).astype(np.int64)


def collect_episodes(
    product: Any,
    experience: ExperienceSet,
    *,
    episodes: int,
    length: int,
    epsilon: float | np.ndarray,
    values: Values | None,
    rng: np.random.Generator,
    max_new: int | None = None,
    hold: float = 1.0,
    counts: VisitCounts | None = None,
    uniform_share: float = 0.0,
    restart: np.ndarray | None = None,
    start: Callable[[Any], Any] | None = None,
) -> int:
    """Run ``episodes`` ε-greedy episodes of at most ``length`` steps; add them to ``experience``.

    All episodes run as one batch.  The greedy action is the argmax of ``values`` with ties
    broken uniformly at random (so a net that knows nothing yet -- all values equal, as
    zero-initialised nets are until a reward is seen -- acts randomly rather than always
    taking action 0).  With ``values`` None every action is random among the valid ones.

    ``hold`` > 1 makes exploration temporally extended ("εz-greedy", Dabney, Ostrovski,
    Barreto, ICLR 2021): an exploratory action is kept for a geometrically distributed number
    of steps with mean ``hold`` (while it stays valid), so a random run drifts instead of
    dithering in place; ``hold = 1`` is plain ε-greedy.
    ``max_new`` caps the number of transitions added (the sample budget): the last block is
    cut to fit.  Returns the number of transitions added.

    With ``counts`` (count-based exploration, :func:`count_guided_actions`) an exploratory
    action is not uniform but heads to the least-visited cell of the grid (per automaton
    state); ``counts`` is updated with every state the runs leave.  The lookahead of a held
    action is its mean displacement in ``experience`` (kept up to date as the runs go) times
    the mean hold.  This changes only which samples are gathered, not what is learned.
    ``uniform_share`` of the exploratory actions are drawn uniformly instead: with held
    actions a move looks ahead into unvisited cells while an action whose lookahead cell is
    the current one ("stay") looks at a visited cell, so pure count guidance almost never
    samples it, and its value (often the one a "stay there" property needs) is hardly fitted.

    With ``restart`` (``bool[num_letters]``, :func:`hopeless_letters`) a run that died or
    reached an env state with a hopeless letter ends its episode there and a fresh one
    starts in its place (a new reset), so the ``episodes x length`` steps of a round are
    spent on runs that can still reach the goal instead of on runs stuck in the unsafe trap.

    ``start`` (a batch -> batch function, :meth:`ltlsynth.synth.explore.Explorer.starts`)
    may put some of the fresh runs elsewhere before the first step (Go-Explore's restarts).
    """
    mask = mask_table(product)
    n_env = int(getattr(product, "num_env_actions", None) or mask.shape[1])
    jump_targets = np.asarray(getattr(product, "jump_targets", np.zeros((0, 0))), dtype=np.int64)
    if counts is not None:
        known = experience.a < n_env
        d_sum = np.zeros((n_env, experience.state_dim))
        np.add.at(d_sum, experience.a[known], experience.s2[known] - experience.s[known])
        d_num = np.bincount(experience.a[known], minlength=n_env).astype(np.float64)
    batch = product.reset(episodes, rng)
    if start is not None:
        batch = start(batch)
    held = np.zeros(episodes, dtype=np.int64)
    left = np.zeros(episodes, dtype=np.int64)
    p_end = 1.0 / max(hold, 1.0)
    added = 0
    # The steps' transitions, added to E in one block at the end (the loop never reads E):
    # appending every step would copy all of E each time.
    blocks: list[tuple[np.ndarray, ...]] = []
    for _ in range(length):
        alive = np.asarray(batch.alive, dtype=bool)
        if not alive.any():
            break
        s, q = batch.s, batch.q
        qc = np.maximum(q, 0)
        still = (left > 0) & mask[qc, held]
        if counts is None:
            fresh = random_valid_actions(mask, qc, rng)
        else:
            reach = max(hold, 1.0) * d_sum / np.maximum(d_num, 1.0)[:, None]
            fresh = count_guided_actions(counts, mask, s, q, reach, jump_targets, rng)
            if uniform_share > 0:
                uni = random_valid_actions(mask, qc, rng)
                fresh = np.where(rng.random(episodes) < uniform_share, uni, fresh)
        start = ~still & (rng.random(episodes) < epsilon)
        durations = rng.geometric(p_end, size=episodes)
        held = np.where(start, fresh, held)
        left = np.where(start, durations, np.where(still, left, 0))
        explore = still | start
        actions = held.copy()
        exploit = ~explore & alive
        if exploit.any():
            if values is None:
                actions[exploit] = fresh[exploit]
            else:
                vals = values(s[exploit], q[exploit])
                actions[exploit] = argmax_random_ties(vals, rng)
        held = np.where(explore, held, actions)
        left = np.maximum(left - 1, 0)
        res = product.step(batch, actions, rng)
        nb = res.batch
        rows = np.flatnonzero(alive)
        if max_new is not None and added + rows.size > max_new:
            rows = rows[: max_new - added]
        if rows.size:
            if counts is not None:
                counts.add(s[rows], q[rows], actions[rows])
                env_rows = rows[actions[rows] < n_env]
                np.add.at(d_sum, actions[env_rows], nb.s[env_rows] - s[env_rows])
                d_num += np.bincount(actions[env_rows], minlength=n_env)
            blocks.append(
                (
                    s[rows],
                    q[rows],
                    actions[rows],
                    nb.s[rows],
                    nb.q[rows],
                    np.asarray(res.reward)[rows],
                    np.asarray(res.died, dtype=bool)[rows],
                )
            )
            added += int(rows.size)
        batch = nb
        if max_new is not None and added >= max_new:
            break
        if restart is not None:
            letters = np.asarray(
                product.labels_to_valuation(product.env.labels_batch(nb.s)), dtype=np.int64
            )
            over = ~np.asarray(nb.alive, dtype=bool) | restart[letters]
            if over.any():
                k = int(over.sum())
                fresh_runs = product.reset(k, rng)
                batch = _replace_runs(nb, over, fresh_runs)
                left = np.where(over, 0, left)
    if blocks:
        experience.add(*(np.concatenate(col) for col in zip(*blocks, strict=True)))
    return added


def _replace_runs(batch: Any, rows: np.ndarray, fresh: Any) -> Any:
    """``batch`` with the runs at ``rows`` (bool) replaced by those of ``fresh``, in order."""
    out = {}
    for name in ("s", "q", "frontier", "alive", "t"):
        col = np.array(getattr(batch, name), copy=True)
        col[rows] = np.asarray(getattr(fresh, name))
        out[name] = col
    return type(batch)(**out)


@dataclass(frozen=True)
class CounterfactualSet:
    """The counterfactual product experience of an :class:`ExperienceSet`, held densely.

    Env block: the ``N`` environment transitions ``(s, a, s')`` of E, and for each of the
    automaton states ``states`` (``K`` of them) the product move from it: ``q2[k, i]``
    (``-1``: the sink), ``r[k, i]``, ``done[k, i]`` (no bootstrap).  Every net
    ``B_{states[k]}`` is fitted on all ``N`` rows.

    Jump block: the ``U`` distinct env states of E (``visited``), and one row per ε-jump
    ``(jump_q[m] -> jump_q2[m])``, taken as action ``jump_a[m]``; ``jump_q2[m] = -1`` when
    the target is dead.  Each jump pair holds ``U`` product transitions, with reward
    ``jump_r[m, u]`` (``r_n``).  ``weight`` and ``jump_w`` are 1 on the rows whose source
    ``(s, q)`` is consistent (module docstring), 0 elsewhere.
    """

    states: np.ndarray  # int[K]
    s: np.ndarray  # float[N, n]
    a: np.ndarray  # int[N]
    s2: np.ndarray  # float[N, n]
    q2: np.ndarray  # int[K, N]
    r: np.ndarray  # float[K, N]
    done: np.ndarray  # bool[K, N]
    visited: np.ndarray  # float[U, n]
    jump_q: np.ndarray  # int[M]
    jump_a: np.ndarray  # int[M]
    jump_q2: np.ndarray  # int[M]
    jump_r: np.ndarray  # float[M, U]
    weight: np.ndarray  # float[K, N]
    jump_w: np.ndarray  # float[M, U]

    def __len__(self) -> int:
        """The number of (consistent) product transitions it holds."""
        return int(np.count_nonzero(self.weight) + np.count_nonzero(self.jump_w))


def hopeless_letters(product: Any, seen: np.ndarray) -> np.ndarray:
    """``bool[num_letters]``: letters at which a run can no longer earn any reward, as far as seen.

    ``seen`` (``bool[num_letters]``) marks the letters the runs have read so far.  An
    automaton state is *hopeless* when no accepting edge is reachable from it along edges
    (and ε-jumps) on seen letters: for the rover, "entered unsafe terrain", or "entered
    target 2 before target 1" -- states that are alive (the unsafe trap ``G (u -> G u)`` is
    no sink) but can never succeed.  A letter v is hopeless when every automaton state a run
    can be in after reading v (:func:`consistent_states`) is hopeless: then no live net is
    fitted on rows from an env state labelled v, and a run there only spends the sample
    budget.  If the initial state is hopeless itself (no accepting edge seen yet), nothing is.

    The judgement is relative to the letters seen: a letter never observed may reopen a path
    (a region where target and unsafe overlap), so it is recomputed as new letters appear.
    """
    delta = np.asarray(product.delta, dtype=np.int64)
    marks = np.asarray(product.marks, dtype=np.int64)
    dead = np.asarray(product.dead, dtype=bool)
    jt = np.asarray(product.jump_targets, dtype=np.int64).reshape(delta.shape[0], -1)
    seen = np.asarray(seen, dtype=bool)
    live = (delta >= 0) & ~dead[np.maximum(delta, 0)] & seen[None, :]
    good = (live & (marks != 0)).any(axis=1)
    while True:
        succ = np.where(live, delta, 0)
        more = good | (live & good[succ]).any(axis=1)
        if jt.size:
            more |= ((jt >= 0) & good[np.maximum(jt, 0)]).any(axis=1)
        if (more == good).all():
            break
        good = more
    nv = delta.shape[1]
    initial = np.asarray(getattr(product, "q0", 0)).reshape(-1)
    if not good[initial].any():
        return np.zeros(nv, dtype=bool)
    ok = consistent_states(product)
    return ~(ok & good[:, None]).any(axis=0)


def consistent_states(product: Any) -> np.ndarray:
    """``bool[num_q, num_letters]``: can a run be at automaton state q just after reading v?

    True iff ``q = δ(p, v)`` for some state p (a live target), or q is reached from such a
    state by ε-jumps.
    """
    delta = np.asarray(product.delta, dtype=np.int64)
    dead = np.asarray(product.dead, dtype=bool)
    nq, nv = delta.shape
    out = np.zeros((nq, nv), dtype=bool)
    for v in range(nv):
        tgt = delta[:, v]
        tgt = tgt[(tgt >= 0)]
        out[tgt[~dead[tgt]], v] = True
    jt = np.asarray(product.jump_targets, dtype=np.int64)
    changed = jt.size > 0
    while changed:
        changed = False
        for q in range(nq):
            for d in jt[q].tolist():
                if d >= 0 and not dead[d]:
                    new = out[q] & ~out[d]
                    if new.any():
                        out[d] |= new
                        changed = True
    return out


def with_idle_rows(
    experience: ExperienceSet, idle: int, n_env: int, stride: int = 1
) -> ExperienceSet:
    """E plus an *idle* transition ``(s, idle, s)`` from every ``stride``-th env row's state.

    ``idle`` is an action that the env declares to leave its state unchanged
    (:attr:`ltlsynth.envs.base.LabelledEnv.idle_action`, a rover's "stay", whose jitter of
    0.02 km is far below the labelled regions).  Its transition is then known without taking
    it, as an ε-jump's is, so the counterfactual set can read it from the states the runs
    visited.  Without these rows the nets value "stay" only by extrapolation wherever the runs
    never tried it: inside the target of a "reach and stay" property (where it is the only
    right action) and at places where an extrapolated "stay" beats every move, so the greedy
    runs stall (``docs/lcnfq.md``).  The new rows have automaton state -1 (no run took them:
    their reward is the counterfactual one) and are not environment samples.  Without env
    rows, E itself is returned.
    """
    env_rows = np.flatnonzero(experience.a < n_env)[::stride]
    n = len(env_rows)
    if n == 0:
        return experience
    out = ExperienceSet(experience.state_dim)
    s = experience.s[env_rows]
    out.add(
        np.concatenate([experience.s, s]),
        np.concatenate([experience.q, np.full(n, -1, dtype=np.int64)]),
        np.concatenate([experience.a, np.full(n, idle, dtype=np.int64)]),
        np.concatenate([experience.s2, s]),
        np.concatenate([experience.q2, np.full(n, -1, dtype=np.int64)]),
        np.concatenate([experience.r, np.zeros(n)]),
        np.concatenate([experience.done, np.zeros(n, dtype=bool)]),
    )
    return out


def counterfactual(
    product: Any,
    experience: ExperienceSet,
    states: Any,
    noise_rng: np.random.Generator | None = None,
) -> CounterfactualSet:
    """Expand ``experience`` to the product transitions from every automaton state in ``states``.

    See the module docstring for what a counterfactual move is and which reward it earns.
    The env transitions are the rows of E with an environment action (its jump rows are
    re-derived in the jump block).  ``L(s')`` is read with the env's labelling function, as
    the run observed it.  With the product's random reward term (``RewardConfig.random``) the
    counterfactual rows draw theirs from ``noise_rng`` (required then); the real rows keep
    their own.
    """
    qs = np.asarray(list(states), dtype=np.int64)
    n_env = int(product.num_env_actions)
    rows = np.flatnonzero(experience.a < n_env)
    s, a, s2 = experience.s[rows], experience.a[rows], experience.s2[rows]
    real_q, real_r = experience.q[rows], experience.r[rows]
    v2 = np.asarray(product.labels_to_valuation(product.env.labels_batch(s2)), dtype=np.int64)
    delta = np.asarray(product.delta, dtype=np.int64)
    marks = np.asarray(product.marks, dtype=np.int64)
    dead = np.asarray(product.dead, dtype=bool)
    ok = consistent_states(product)
    v = np.asarray(product.labels_to_valuation(product.env.labels_batch(s)), dtype=np.int64)
    weight = ok[qs[:, None], v[None, :]].astype(np.float64)
    q2 = delta[qs[:, None], v2[None, :]]  # [K, N]
    q2 = np.where((q2 >= 0) & ~dead[np.maximum(q2, 0)], q2, -1)
    hit = (marks[qs[:, None], v2[None, :]] != 0) & (q2 >= 0)
    rc = product.reward
    r = np.where(hit, float(rc.M), 0.0)
    random_term = bool(getattr(rc, "random", False))
    if random_term:
        if noise_rng is None:
            raise ValueError("counterfactual: the random reward term needs noise_rng")
        r = r + rc.y * rc.m * noise_rng.random(r.shape)
    own = qs[:, None] == real_q[None, :]
    r = np.where(own, real_r[None, :], r)
    done = q2 < 0

    # ε-jumps at every visited env state
    visited = np.unique(np.concatenate([experience.s, experience.s2]), axis=0)
    jt = np.asarray(product.jump_targets, dtype=np.int64)
    jq, ja, jq2 = [], [], []
    for q in qs.tolist():
        for i, d in enumerate(jt[q].tolist() if jt.size else []):
            if d >= 0:
                jq.append(q)
                ja.append(n_env + i)
                jq2.append(-1 if dead[d] else d)
    m = len(jq)
    jr = np.zeros((m, visited.shape[0]), dtype=np.float64)
    if m:
        vv = np.asarray(
            product.labels_to_valuation(product.env.labels_batch(visited)), dtype=np.int64
        )
        jw = ok[np.asarray(jq, dtype=np.int64)[:, None], vv[None, :]].astype(np.float64)
    else:
        jw = np.zeros((0, visited.shape[0]), dtype=np.float64)
    if random_term and m:
        assert noise_rng is not None
        jr += rc.y * rc.m * noise_rng.random(jr.shape)
    return CounterfactualSet(
        states=qs,
        s=s,
        a=a,
        s2=s2,
        q2=q2,
        r=r,
        done=done,
        visited=visited,
        jump_q=np.asarray(jq, dtype=np.int64),
        jump_a=np.asarray(ja, dtype=np.int64),
        jump_q2=np.asarray(jq2, dtype=np.int64),
        jump_r=jr,
        weight=weight,
        jump_w=jw,
    )
