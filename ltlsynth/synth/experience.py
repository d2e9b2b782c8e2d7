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
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "ExperienceSet",
    "argmax_random_ties",
    "collect_episodes",
    "mask_table",
    "random_valid_actions",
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
    epsilon: float,
    values: Values | None,
    rng: np.random.Generator,
    max_new: int | None = None,
    hold: float = 1.0,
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
    """
    mask = mask_table(product)
    batch = product.reset(episodes, rng)
    held = np.zeros(episodes, dtype=np.int64)
    left = np.zeros(episodes, dtype=np.int64)
    p_end = 1.0 / max(hold, 1.0)
    added = 0
    for _ in range(length):
        alive = np.asarray(batch.alive, dtype=bool)
        if not alive.any():
            break
        s, q = batch.s, batch.q
        qc = np.maximum(q, 0)
        still = (left > 0) & mask[qc, held]
        fresh = random_valid_actions(mask, qc, rng)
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
                actions[exploit] = argmax_random_ties(values(s[exploit], q[exploit]), rng)
        left = np.maximum(left - 1, 0)
        res = product.step(batch, actions, rng)
        nb = res.batch
        rows = np.flatnonzero(alive)
        if max_new is not None and added + rows.size > max_new:
            rows = rows[: max_new - added]
        if rows.size:
            experience.add(
                s[rows],
                q[rows],
                actions[rows],
                nb.s[rows],
                nb.q[rows],
                np.asarray(res.reward)[rows],
                np.asarray(res.died, dtype=bool)[rows],
            )
            added += int(rows.size)
        batch = nb
        if max_new is not None and added >= max_new:
            break
    return added
