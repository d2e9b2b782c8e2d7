"""The Voronoi-quantiser baseline of LCNFQ's Table 1 (Hasanbeig, Abate, Kroening, arXiv 1809.07823).

The paper's VQ: the continuous env states are quantised online, per automaton state q, into
the Voronoi cells of a growing set of centroids; a new centroid is added where the current
state is farther than Δ from every centroid of its automaton state; and episodic Q-learning
(Watkins & Dayan 1992) runs on the finite product ``(centroid, q)``, with the same reward,
product and exploration as LCNFQ (ε-greedy with held exploratory actions, count-guided
where the env declares its move length).  Δ is in the env's units: the Mars maps are in
km and their moves are at most D = 2 km (the paper's D = 2), so Δ = 0.4, 1.2 and 2 are the
paper's figures read in km — cells of a fifth of a move, of 0.6 moves and of one move.

Training runs ``batch`` episodes side by side, Q-learning online at every step, with
exploratory actions held as LCNFQ's are; every ``eval_every`` episodes it runs the greedy
policy on one fixed set of test runs (stream "test"; their env steps are counted); it stops
once ``stop_after_perfect`` evaluations succeeded in every run, or at the sample or
episode budget.  The result is a :class:`CentroidTable` -- the policy file's value
model for this algorithm -- and the figures of Table 1.

Written by hand: no library provides Q-learning on an online Voronoi quantisation.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from ltlsynth import config as C
from ltlsynth.errors import LtlsynthError
from ltlsynth.synth.experience import (
    VisitCounts,
    argmax_random_ties,
    count_guided_actions,
    mask_table,
)
from ltlsynth.synth.lcnfq.rollouts import RolloutResult, rollout, stream
from ltlsynth.synth.protocol import BoundedEnv, ProductLike
from ltlsynth.synth.qnets import masked_argmax

__all__ = ["CentroidTable", "VqConfig", "VqResult", "train_vq"]


@dataclass(frozen=True)
class VqConfig:
    """The settings of the VQ baseline (the paper's Δ values: 0.4, 1.2, 2)."""

    #: Δ: a state farther than this from every centroid of its automaton state becomes one.
    delta: float = 1.2
    #: Discount (a spec's ``discount``).
    gamma: float = C.DISCOUNT
    #: Q-learning step size.
    alpha: float = 0.5
    #: Exploration: linear decay from ``epsilon_start`` to ``epsilon_end`` over
    #: ``epsilon_decay`` episodes.
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay: int = 500
    #: Mean steps an exploratory action is held (as LCNFQ's ``explore_hold``).
    explore_hold: float = 16.0
    #: Episodes run side by side.
    batch: int = 8
    #: Count-guided exploration as LCNFQ's (its cell side in env units; None: uniform) and
    #: the share of exploratory actions drawn uniformly instead.
    explore_counts: float | None = None
    explore_uniform: float = 0.5
    #: Steps of one episode (a spec's ``episode_length``).
    episode_length: int = C.EPISODE_LENGTH
    #: Most episodes (the paper's "iterations").
    episodes: int = 4000
    #: Most experience samples (env steps of the episodes); None: no limit.  The default is
    #: about twice the paper's largest VQ count (27886), so that a Δ that fails (the
    #: paper's Δ = 2) ends.
    max_samples: int | None = 60_000
    #: Greedy test runs every ``eval_every`` episodes (counted as env steps).
    eval_every: int = 50
    test_runs: int = C.TEST_RUNS
    test_horizon: int | None = C.HORIZON
    stop_after_perfect: int = 3
    #: The most centroids per automaton state (a guard against a Δ far too small).
    max_centroids: int = 50_000
    seed: int = C.SEED

    def __post_init__(self) -> None:
        checks = [
            (self.delta > 0, "delta must be > 0"),
            (0.0 <= self.gamma < 1.0, "gamma must be in [0, 1)"),
            (0.0 < self.alpha <= 1.0, "alpha must be in (0, 1]"),
            (
                0.0 <= self.epsilon_end <= self.epsilon_start <= 1.0,
                "need 0 <= eps_end <= eps_start <= 1",
            ),
            (self.epsilon_decay >= 1, "epsilon_decay must be >= 1"),
            (self.explore_hold >= 1.0, "explore_hold must be >= 1"),
            (self.batch >= 1, "batch must be >= 1"),
            (self.explore_counts is None or self.explore_counts > 0, "explore_counts must be > 0"),
            (0.0 <= self.explore_uniform <= 1.0, "explore_uniform must be in [0, 1]"),
            (self.episode_length >= 1, "episode_length must be >= 1"),
            (self.episodes >= 1, "episodes must be >= 1"),
            (self.max_samples is None or self.max_samples >= 1, "max_samples must be >= 1"),
            (self.eval_every >= 1, "eval_every must be >= 1"),
            (self.test_runs >= 1, "test_runs must be >= 1"),
            (self.stop_after_perfect >= 1, "stop_after_perfect must be >= 1"),
            (self.max_centroids >= 1, "max_centroids must be >= 1"),
        ]
        for ok, msg in checks:
            if not ok:
                raise LtlsynthError(f"bad VQ option: {msg}")

    @property
    def horizon(self) -> int:
        """The test horizon H (defaults to the episode length)."""
        return self.test_horizon if self.test_horizon is not None else self.episode_length

    def to_dict(self) -> dict[str, Any]:
        """A plain dict for the policy file."""
        return asdict(self)


class CentroidTable(nn.Module):
    """A Q-table over the Voronoi cells of per-automaton-state centroids: the VQ value model.

    ``centroids[q, :sizes[q]]`` are q's centroids, ``table[q, c]`` the values of the actions
    at centroid c.  ``forward(s, q)`` returns the values of the nearest centroid of q
    (``[N, A]``); an automaton state without centroids has all values 0.
    """

    kind = "centroids"

    def __init__(self, num_q: int, state_dim: int, num_actions: int, capacity: int) -> None:
        super().__init__()
        self.num_q, self.state_dim, self.num_actions = num_q, state_dim, num_actions
        self.centroids: torch.Tensor
        self.sizes: torch.Tensor
        self.table: torch.Tensor
        self.register_buffer("centroids", torch.zeros((num_q, capacity, state_dim)))
        self.register_buffer("sizes", torch.zeros(num_q, dtype=torch.long))
        self.register_buffer("table", torch.zeros((num_q, capacity, num_actions)))

    @classmethod
    def from_lists(
        cls, centroids: list[np.ndarray], tables: list[np.ndarray], num_actions: int, state_dim: int
    ) -> CentroidTable:
        """Build from per-q arrays of centroids ``[C_q, n]`` and tables ``[C_q, A]``."""
        cap = max(1, max((c.shape[0] for c in centroids), default=1))
        m = cls(len(centroids), state_dim, num_actions, cap)
        with torch.no_grad():
            for q, (c, t) in enumerate(zip(centroids, tables, strict=True)):
                m.centroids[q, : c.shape[0]] = torch.as_tensor(c, dtype=torch.float32)
                m.table[q, : t.shape[0]] = torch.as_tensor(t, dtype=torch.float32)
                m.sizes[q] = c.shape[0]
        return m

    def forward(self, s: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """The values of the nearest centroid of ``q[i]`` to ``s[i]``: ``[N, A]``."""
        q = q.long()
        c = self.centroids[q]  # [N, C, n]
        d = ((c - s.to(c.dtype)[:, None, :]) ** 2).sum(dim=2)
        cap = c.shape[1]
        valid = torch.arange(cap, device=s.device)[None, :] < self.sizes[q][:, None]
        d = torch.where(valid, d, torch.full_like(d, math.inf))
        nearest = d.argmin(dim=1)
        vals = self.table[q, nearest]
        return torch.where((self.sizes[q] > 0)[:, None], vals, torch.zeros_like(vals))

    def config(self) -> dict[str, int | str]:
        """The architecture for the policy file."""
        return {
            "kind": self.kind,
            "num_q": self.num_q,
            "state_dim": self.state_dim,
            "num_actions": self.num_actions,
            "capacity": int(self.centroids.shape[1]),
        }

    @classmethod
    def from_config(cls, arch: dict[str, Any]) -> CentroidTable:
        """An empty table of the architecture ``arch`` (then ``load_state_dict``)."""
        return cls(
            int(arch["num_q"]),
            int(arch["state_dim"]),
            int(arch["num_actions"]),
            int(arch["capacity"]),
        )


@dataclass
class VqResult:
    """The outcome of :func:`train_vq`."""

    model: CentroidTable
    history: list[dict[str, Any]]
    samples: int
    env_steps: int
    episodes: int
    seconds: float
    value_s0: float
    success_rate: float
    stop_reason: str
    centroids: list[int] = field(default_factory=list)


class _Quantiser:
    """The growing centroid sets and Q-tables, one per automaton state."""

    def __init__(self, num_q: int, n: int, num_actions: int, delta: float, cap: int) -> None:
        self.c = [np.zeros((0, n)) for _ in range(num_q)]
        self.t = [np.zeros((0, num_actions)) for _ in range(num_q)]
        self.delta2, self.cap, self.num_actions = delta * delta, cap, num_actions

    def cell(self, s: np.ndarray, q: int, grow: bool = True) -> int:
        """The index of the centroid of ``s`` at ``q`` (a new one when farther than Δ)."""
        c = self.c[q]
        if c.shape[0]:
            d = ((c - s) ** 2).sum(axis=1)
            i = int(d.argmin())
            if d[i] <= self.delta2 or not grow:
                return i
        if c.shape[0] >= self.cap:
            raise LtlsynthError(
                f"VQ: more than {self.cap} centroids at automaton state {q} (Δ too small)"
            )
        self.c[q] = np.vstack([c, s[None, :]])
        self.t[q] = np.vstack([self.t[q], np.zeros((1, self.num_actions))])
        return self.c[q].shape[0] - 1


def train_vq(product: ProductLike, config: VqConfig) -> VqResult:
    """Learn a VQ policy on ``product`` (module docstring); deterministic for a seed.

    ``batch`` episodes run side by side (one numpy step for all); their Q-learning updates
    are applied one run after the other, in a fixed order, at every step.
    """
    cfg, p = config, product
    rng = stream(cfg.seed, "train")
    mask = mask_table(p)
    n_env = p.num_env_actions
    quant = _Quantiser(p.num_q, p.env.state_dim, p.num_actions, cfg.delta, cfg.max_centroids)
    samples = eval_steps = perfect = 0
    history: list[dict[str, Any]] = []
    stop = f"episode budget ({cfg.episodes})"
    t0 = time.perf_counter()
    last: RolloutResult | None = None
    model = _model(quant, p)
    episode = 0
    next_eval = cfg.eval_every
    p_end = 1.0 / cfg.explore_hold
    counts = None
    if cfg.explore_counts is not None and isinstance(p.env, BoundedEnv):
        lo, hi = p.env.bounds()
        counts = VisitCounts.grid(lo, hi, cfg.explore_counts, p.num_q)
    d_sum = np.zeros((n_env, p.env.state_dim))
    d_num = np.zeros(n_env)
    jump_targets = np.asarray(p.jump_targets, dtype=np.int64)
    while episode < cfg.episodes:
        nb_ep = min(cfg.batch, cfg.episodes - episode)
        frac = min(1.0, episode / cfg.epsilon_decay)
        eps = cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)
        episode += nb_ep
        batch = p.reset(nb_ep, rng)
        held = np.zeros(nb_ep, dtype=np.int64)
        left = np.zeros(nb_ep, dtype=np.int64)
        cells = [quant.cell(batch.s[k], int(batch.q[k])) for k in range(nb_ep)]
        for _ in range(cfg.episode_length):
            alive = np.asarray(batch.alive, dtype=bool)
            if not alive.any() or (cfg.max_samples is not None and samples >= cfg.max_samples):
                break
            qc = np.maximum(batch.q, 0)
            vals = np.stack(
                [np.where(mask[qc[k]], quant.t[qc[k]][cells[k]], -np.inf) for k in range(nb_ep)]
            )
            greedy = argmax_random_ties(vals, rng)
            fresh = argmax_random_ties(np.where(mask[qc], 0.0, -np.inf), rng)
            if counts is not None:
                reach = cfg.explore_hold * d_sum / np.maximum(d_num, 1.0)[:, None]
                guided = count_guided_actions(
                    counts, mask, batch.s, batch.q, reach, jump_targets, rng
                )
                fresh = np.where(rng.random(nb_ep) < cfg.explore_uniform, fresh, guided)
            still = (left > 0) & mask[qc, held]
            start = ~still & (rng.random(nb_ep) < eps)
            held = np.where(start, fresh, held)
            left = np.where(start, rng.geometric(p_end, size=nb_ep), np.where(still, left, 0))
            acts = np.where(still | start, held, greedy)
            left = np.maximum(left - 1, 0)
            res = p.step(batch, acts, rng)
            nb = res.batch
            moved = alive & (acts < n_env)
            np.add.at(d_sum, acts[moved], nb.s[moved] - batch.s[moved])
            d_num += np.bincount(acts[moved], minlength=n_env)
            if counts is not None:
                counts.add(batch.s[alive], batch.q[alive])
            new_cells = list(cells)
            for k in np.flatnonzero(alive).tolist():
                q, i, a = int(batch.q[k]), cells[k], int(acts[k])
                samples += int(a < n_env)
                target = float(res.reward[k])
                if bool(nb.alive[k]):
                    q2 = int(nb.q[k])
                    j = quant.cell(nb.s[k], q2)
                    new_cells[k] = j
                    nxt = np.where(mask[q2], quant.t[q2][j], -np.inf)
                    target += cfg.gamma * float(np.max(nxt))
                quant.t[q][i, a] += cfg.alpha * (target - quant.t[q][i, a])
            cells = new_cells
            batch = nb
        out_of_samples = cfg.max_samples is not None and samples >= cfg.max_samples
        if episode >= next_eval or out_of_samples or episode >= cfg.episodes:
            next_eval += cfg.eval_every
            model = _model(quant, p)
            last = rollout(
                p, _greedy(model, mask), cfg.test_runs, cfg.horizon, stream(cfg.seed, "test")
            )
            eval_steps += last.steps
            perfect = perfect + 1 if last.success_rate >= 1.0 else 0
            history.append(
                {
                    "cycle": episode,
                    "samples": samples,
                    "env_steps": samples + eval_steps,
                    "success_rate": last.success_rate,
                    "value_s0": _value_s0(model, p, mask, cfg),
                    "seconds": time.perf_counter() - t0,
                }
            )
            if perfect >= cfg.stop_after_perfect:
                stop = f"every test run succeeded in {cfg.stop_after_perfect} evaluations"
                break
            if out_of_samples:
                stop = f"sample budget ({cfg.max_samples})"
                break
    model = _model(quant, p)
    return VqResult(
        model=model,
        history=history,
        samples=samples,
        env_steps=samples + eval_steps,
        episodes=episode,
        seconds=time.perf_counter() - t0,
        value_s0=_value_s0(model, p, mask, cfg),
        success_rate=0.0 if last is None else last.success_rate,
        stop_reason=stop,
        centroids=[int(c.shape[0]) for c in quant.c],
    )


def _model(quant: _Quantiser, p: ProductLike) -> CentroidTable:
    return CentroidTable.from_lists(quant.c, quant.t, p.num_actions, p.env.state_dim)


def _greedy(model: CentroidTable, mask: np.ndarray) -> Any:
    mask_t = torch.as_tensor(mask)

    def choose(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            st = torch.as_tensor(s, dtype=torch.float32)
            qt = torch.as_tensor(q).long()
            return masked_argmax(model(st, qt), mask_t[qt]).numpy().astype(np.int64)

    return choose


def _value_s0(model: CentroidTable, p: ProductLike, mask: np.ndarray, cfg: VqConfig) -> float:
    batch = p.reset(cfg.test_runs, stream(cfg.seed, "test"))
    with torch.no_grad():
        st = torch.as_tensor(batch.s, dtype=torch.float32)
        qt = torch.as_tensor(batch.q).long()
        vals = torch.where(torch.as_tensor(mask)[qt], model(st, qt), torch.full((1,), -math.inf))
    return float(vals.max(dim=1).values.mean())
