"""Exploration that finds the accepting frontier where random walks do not.

LCNFQ learns nothing until a run has met the accepting frontier: every target is 0 before
the first reward.  Exploration that dithers from the start state (ε-greedy, even held and
count-guided) covers a disc around it, and a task whose reward lies beyond a narrow pass,
behind an earlier target that must be avoided, or at the end of a long sequence, fails
after the whole cycle budget.  This module uses what the learner knows for sure, its own
automaton, and what it has seen, its experience set E; it assumes nothing about the
environment's transition law (model-free), only that a run can be started from a state it
has already visited (as Go-Explore's exploration phase does):

- :func:`distance_to_acceptance`: for every automaton state, the fewest automaton moves
  (letters or ε-jumps) to a state with an accepting edge, by a breadth-first search over
  the reversed automaton graph (dead states excluded). It is 0 exactly at the accepting
  states and drops by one along some edge everywhere else: a run's progress through the
  task.
- :class:`Archive`: the (cell, automaton state) pairs E's runs reached after an
  environment step, each with its first state seen and its visit count -- Go-Explore's
  archive of cells (Ecoffet, Huizinga, Lehman, Stanley, Clune, "First return, then
  explore", Nature 2021), with the automaton state as the domain knowledge of its cells.
  :meth:`Archive.pick` draws restart states among the most advanced level (the smallest
  distance to acceptance reached), a cell with probability proportional to
  ``1 / sqrt(1 + visits)``, the count-based novelty weight of Go-Explore.
- :func:`progress`: how far E got (the most advanced level and when it was first reached),
  from which the trainer stops a run early, with the reason, when no run has met the
  frontier and the level has not advanced for a budget of samples.

Everything here is a pure function of E (and the automaton's tables): the archive is
rebuilt from E each cycle, so a resumed training explores exactly as the uninterrupted one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "UNREACHABLE",
    "Archive",
    "Explorer",
    "Progress",
    "can_restart",
    "distance_to_acceptance",
    "grid_sides",
    "plausible_letters",
    "product_distance",
    "progress",
    "restart_batch",
]

#: The distance of an automaton state from which no accepting state can be reached.
UNREACHABLE = np.iinfo(np.int64).max


def distance_to_acceptance(
    delta: np.ndarray,
    jump_targets: np.ndarray,
    accepting: np.ndarray,
    dead: np.ndarray,
    letters: np.ndarray | None = None,
) -> np.ndarray:
    """Return ``int64[num_q]``: the fewest automaton moves from each state to an accepting one.

    ``delta[q, v]`` is the successor on letter v (-1: none), ``jump_targets[q, i]`` the
    ε-jumps (-1: none), ``accepting[q]`` whether q has an accepting edge, ``dead[q]`` whether
    q can never accept (a run entering it dies), ``letters[v]`` (default: all) whether
    letter v's edges count.  A letter edge and a jump count one move each.  Dead states, and
    states that cannot reach an accepting state through live ones, get
    :data:`UNREACHABLE`.  Breadth-first from the accepting states over reversed edges.
    """
    delta = np.asarray(delta, dtype=np.int64)
    if letters is not None:
        delta = np.where(np.asarray(letters, dtype=bool)[None, :], delta, -1)
    n = delta.shape[0]
    jt = np.asarray(jump_targets, dtype=np.int64).reshape(n, -1)
    acc = np.asarray(accepting, dtype=bool).reshape(n)
    dead = np.asarray(dead, dtype=bool).reshape(n)
    preds: list[set[int]] = [set() for _ in range(n)]
    for q in range(n):
        if dead[q]:
            continue
        for d in np.concatenate([delta[q], jt[q]]):
            if d >= 0 and not dead[d]:
                preds[int(d)].add(q)
    dist = np.full(n, UNREACHABLE, dtype=np.int64)
    frontier = [q for q in range(n) if acc[q] and not dead[q]]
    dist[frontier] = 0
    level = 0
    while frontier:
        level += 1
        nxt = []
        for q in frontier:
            for p in sorted(preds[q]):
                if dist[p] == UNREACHABLE:
                    dist[p] = level
                    nxt.append(p)
        frontier = nxt
    return dist


def plausible_letters(num_aps: int, seen: np.ndarray | None = None) -> np.ndarray:
    """``bool[2**num_aps]``: the letters with at most one AP true, and those ``seen``.

    Labelled regions rarely overlap, so a letter in which two APs hold at once (``t1 & t2``
    on Exp 1's disjoint sites) is taken as possible only once a run has read it: otherwise
    the distance would count the automaton's shortcut through it, and every state of a
    sequence would look one move from acceptance.
    """
    v = np.arange(1 << num_aps)
    ones = np.array([bin(int(x)).count("1") for x in v])
    out = ones <= 1
    if seen is not None:
        out = out | np.asarray(seen, dtype=bool)
    return out


def product_distance(product: Any, seen: np.ndarray | None = None) -> np.ndarray:
    """:func:`distance_to_acceptance` of a :class:`~ltlsynth.product.Product`'s automaton
    over its :func:`plausible_letters` (``seen``: ``bool[num_letters]``, letters read)."""
    acc = np.zeros(product.num_q, dtype=bool)
    acc[list(product.accepting_states)] = True
    letters = plausible_letters(int(product.automaton.num_aps), seen)
    return distance_to_acceptance(product.delta, product.jump_targets, acc, product.dead, letters)


def grid_sides(
    lo: np.ndarray, hi: np.ndarray, cell: float | None, per_axis: int = 16
) -> np.ndarray:
    """The archive's cell sides: ``cell`` on every axis, else the box's span over ``per_axis``."""
    lo = np.asarray(lo, dtype=np.float64).reshape(-1)
    hi = np.asarray(hi, dtype=np.float64).reshape(-1)
    if cell is not None and cell > 0:
        return np.full(lo.shape, float(cell))
    span = np.where(np.isfinite(hi - lo) & (hi > lo), hi - lo, 1.0)
    return span / per_axis


@dataclass(frozen=True)
class Archive:
    """The (cell, automaton state) pairs reached after an environment step, in order of discovery.

    ``cell[k]`` is a flat index of the grid of sides ``sides`` from ``lo`` (states outside
    the box clamp to its border cells), ``q[k]`` the automaton state, ``s[k]`` the first env
    state seen there, ``visits[k]`` how many rows of E reached the pair, ``first[k]`` the
    row of E that first did, ``level[k]`` the pair's distance to acceptance.
    """

    cell: np.ndarray
    q: np.ndarray
    s: np.ndarray
    visits: np.ndarray
    first: np.ndarray
    level: np.ndarray

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @classmethod
    def of(
        cls,
        s2: np.ndarray,
        q2: np.ndarray,
        keep: np.ndarray,
        distance: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        sides: np.ndarray,
    ) -> Archive:
        """Build the archive of the rows ``keep`` of E (their successors ``s2``, ``q2``).

        The grid covers ``[lo, hi]`` with cells of ``sides``; rows whose ``q2`` is the sink
        (-1) or cannot reach acceptance are left out.
        """
        s2 = np.asarray(s2, dtype=np.float64)
        q2 = np.asarray(q2, dtype=np.int64)
        dist = np.asarray(distance, dtype=np.int64)
        n = s2.shape[1]
        rows = np.flatnonzero(np.asarray(keep, dtype=bool) & (q2 >= 0))
        rows = rows[dist[q2[rows]] != UNREACHABLE]
        if rows.size == 0:
            z = np.zeros(0, dtype=np.int64)
            return cls(z, z, np.zeros((0, n)), z, z, z)
        lo = np.asarray(lo, dtype=np.float64).reshape(n)
        sides = np.asarray(sides, dtype=np.float64).reshape(n)
        shape = np.maximum(np.ceil((np.asarray(hi, dtype=np.float64) - lo) / sides), 1)
        shape = shape.astype(np.int64)
        idx = np.floor((s2[rows] - lo) / sides).astype(np.int64)
        idx = np.clip(idx, 0, shape - 1)
        strides = np.concatenate([np.cumprod(shape[::-1])[::-1][1:], [1]]).astype(np.int64)
        flat = idx @ strides
        key = flat * (int(dist.shape[0]) + 1) + q2[rows]
        _, first_pos, counts = np.unique(key, return_index=True, return_counts=True)
        order = np.argsort(first_pos, kind="stable")
        first_row = rows[first_pos[order]]
        q = q2[first_row]
        return cls(
            cell=flat[first_pos[order]],
            q=q,
            s=s2[first_row].copy(),
            visits=counts[order].astype(np.int64),
            first=first_row.astype(np.int64),
            level=dist[q],
        )

    def pick(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``k`` entries (indices, with replacement) at the most advanced level.

        An entry of the level is drawn with probability proportional to
        ``1 / sqrt(1 + visits)`` (Go-Explore's count-based selection weight).
        """
        if len(self) == 0 or k <= 0:
            return np.zeros(0, dtype=np.int64)
        best = self.level.min()
        cand = np.flatnonzero(self.level == best)
        w = 1.0 / np.sqrt(1.0 + self.visits[cand])
        return cand[rng.choice(cand.size, size=k, p=w / w.sum())]


@dataclass(frozen=True)
class Progress:
    """How far exploration has got, read off E (see :func:`progress`)."""

    #: whether some row of E met the accepting frontier (earned the reward)
    hit: bool
    #: the smallest distance to acceptance reached after an env step (UNREACHABLE: none)
    level: int
    #: automaton states reached after an env step
    reached: tuple[int, ...]
    #: the row of E after which the most advanced level was first reached (0: at the start)
    since: int
    #: rows of E
    rows: int

    @property
    def stalled_for(self) -> int:
        """Rows of E since the most advanced level was first reached: samples without progress."""
        return self.rows - self.since


def progress(archive: Archive, rows: int, hit: bool) -> Progress:
    """Summarise the archive of E's ``rows`` rows (``hit``: some row earned the reward)."""
    if len(archive) == 0:
        return Progress(hit, int(UNREACHABLE), (), 0, rows)
    level = int(archive.level.min())
    at = archive.level == level
    return Progress(
        hit=hit,
        level=level,
        reached=tuple(sorted({int(q) for q in archive.q})),
        since=int(archive.first[at].min()) + 1,
        rows=rows,
    )


def can_restart(env: Any) -> bool:
    """Whether runs may start from any state of ``env``: every stateless env; a FromGym one
    (which keeps its own runs) only with its ``set_state``.  Wrappers (``.env``) are looked
    through."""
    seen = 0
    while env is not None and seen < 8:
        if hasattr(env, "set_state") and getattr(env, "set_state", None) is None:
            return False
        env = getattr(env, "env", None) if hasattr(env, "label_names") else None
        seen += 1
    return True


def restart_batch(batch: Any, rows: np.ndarray, s: np.ndarray, q: np.ndarray, full: int) -> Any:
    """``batch`` with the runs ``rows`` (indices) started at env states ``s``, automaton ``q``.

    The frontier is full (all acceptance sets), as after a reset or a hit, and the step
    counter 0.  The env state is taken as it was seen, so the env must allow it
    (:func:`can_restart`).
    """
    out = {
        name: np.array(getattr(batch, name), copy=True)
        for name in ("s", "q", "frontier", "alive", "t")
    }
    rows = np.asarray(rows, dtype=np.int64)
    out["s"][rows] = s
    out["q"][rows] = q
    out["frontier"][rows] = full
    out["alive"][rows] = True
    out["t"][rows] = 0
    return type(batch)(**out)


@dataclass
class Explorer:
    """The trainer's exploration aid: restarts from the archive, and the early stop.

    Built once per training (:meth:`of`); every answer is a function of the experience set
    E it is given.  Until some row of E has met the accepting frontier, a share
    ``restart_share`` of each cycle's episodes starts from archive entries picked by
    :meth:`Archive.pick` instead of the reset distribution (where the env allows it,
    :func:`can_restart`); after that, collection is the learner's own.  ``patience``: when
    no row has met the frontier and the most advanced level of the archive was first
    reached that many rows of E ago (no progress through the automaton since),
    :meth:`stalled` gives the reason to stop.
    """

    product: Any
    lo: np.ndarray
    hi: np.ndarray
    sides: np.ndarray
    restart_share: float = 0.5
    patience: int | None = 8000
    restart: bool = True
    #: restarts go on until this many rows of E have met the frontier
    hits_needed: int = 1
    _letters: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def of(
        cls,
        product: Any,
        box: tuple[np.ndarray, np.ndarray],
        cell: float | None,
        restart_share: float,
        patience: int | None,
        hits_needed: int = 1,
    ) -> Explorer:
        """The explorer of ``product``: cells of ``cell`` over ``box`` (:func:`grid_sides`)."""
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(-1) for b in box)
        return cls(
            product,
            lo,
            hi,
            grid_sides(lo, hi, cell),
            restart_share,
            patience,
            can_restart(product.env),
            hits_needed,
        )

    def _seen(self, e: Any) -> np.ndarray:
        """``bool[num_letters]``: the letters E's successor states were read as (cached by rows)."""
        n_old = self._letters.shape[0]
        if len(e) > n_old:
            new = self.product.labels_to_valuation(self.product.env.labels_batch(e.s2[n_old:]))
            self._letters = np.concatenate([self._letters, np.asarray(new, dtype=np.int64)])
        seen = np.zeros(self.product.num_letters, dtype=bool)
        seen[self._letters[: len(e)]] = True
        return seen

    def archive(self, e: Any) -> Archive:
        """The archive of E's environment rows (a jump moves the automaton only)."""
        dist = product_distance(self.product, self._seen(e))
        env_rows = np.asarray(e.a) < int(self.product.num_env_actions)
        return Archive.of(e.s2, e.q2, env_rows, dist, self.lo, self.hi, self.sides)

    def hits(self, e: Any) -> int:
        """How many rows of E met the accepting frontier (earned the reward M)."""
        return int(np.count_nonzero(np.asarray(e.r) >= 0.5 * float(self.product.reward.M)))

    def hit(self, e: Any) -> bool:
        """Whether some row of E met the accepting frontier."""
        return self.hits(e) > 0

    def starts(self, e: Any, episodes: int, rng: np.random.Generator) -> Any:
        """The ``start`` of :func:`~ltlsynth.synth.experience.collect_episodes`, or None.

        None while E is empty, once ``hits_needed`` of its rows have met the frontier, or
        where the env cannot be restarted: then collection draws nothing more from ``rng``
        than without it.
        """
        k = round(self.restart_share * episodes)
        if not self.restart or k <= 0 or len(e) == 0 or self.hits(e) >= self.hits_needed:
            return None
        arch = self.archive(e)
        if len(arch) == 0:
            return None
        full = int(self.product.full)

        def start(batch: Any) -> Any:
            pick = arch.pick(k, rng)
            rows = np.arange(len(batch) - k, len(batch))
            return restart_batch(batch, rows, arch.s[pick], arch.q[pick], full)

        return start

    def stalled(self, e: Any) -> str | None:
        """Why exploration has stalled (one sentence), or None while it has not."""
        if self.patience is None or len(e) == 0 or self.hit(e):
            return None
        arch = self.archive(e)
        pr = progress(arch, len(e), hit=False)
        if pr.stalled_for < self.patience:
            return None
        dist = arch.level
        never = [
            q
            for q in range(self.product.num_q)
            if q not in pr.reached and not bool(self.product.dead[q])
        ]
        if len(arch) == 0:
            where = "no run survived an environment step"
        else:
            best = sorted({int(q) for q, d in zip(arch.q, dist, strict=True) if d == pr.level})
            cells = int((dist == pr.level).sum())
            where = (
                f"the closest to acceptance reached is automaton state(s) "
                f"{', '.join(map(str, best))}, {pr.level} automaton move(s) from it, in "
                f"{cells} cell(s), and no closer one in the {pr.stalled_for} samples since "
                "it was first reached"
            )
        return (
            f"exploration stalled: no run met the accepting frontier in {len(e)} samples; "
            f"{where}; automaton states never reached: "
            f"{', '.join(map(str, never)) if never else 'none'}"
        )
