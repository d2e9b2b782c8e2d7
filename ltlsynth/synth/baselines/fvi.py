"""The fitted-value-iteration baseline of LCNFQ's Table 1 (arXiv 1809.07823, Sec. 4).

Fitted value iteration (Gordon 1995; Munos & Szepesvári, "Finite-Time Bounds for Fitted
Value Iteration", JMLR 2008) with the simulator as the model -- not model-free, unlike
LCNFQ.  Per automaton state q it draws ``points`` support points uniformly in a box around
the start states; from every support point x and env action a it draws ``next_samples``
successors ``s' ~ P(. | x, a)`` from the simulator once (these draws are the sample
complexity), reads their letters and the product move ``q' = δ(q, L(s'))`` with the
accepting-frontier reward (from the full frontier, as the counterfactual rows of
:mod:`ltlsynth.synth.experience`; exact for one acceptance set), and then iterates

    V_{k+1}(x, q) = max_a mean_{s'} [ r + γ V̂_k(s', q') ]      (ε-jumps: γ V̂_k(x, q_j) + r_n)

to convergence (sup-norm change below ``tol``) or ``iterations``, where ``V̂(s, q)`` is a
Nadaraya-Watson kernel regression (Gaussian kernel over the ``neighbours`` nearest support
points of q, bandwidth = the support spacing) -- an averager, so the iteration is a
γ-contraction and converges (Gordon 1995).  The policy is greedy on the interpolated
``Q(s, q, a)`` of the support points: a :class:`KernelQ`, the policy file's value model.

Written by hand: the kernel averager with per-automaton-state supports and the product's
bootstrapping is specific to the LDBA product; scipy's cKDTree does the neighbour search.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn

from ltlsynth import config as C
from ltlsynth.errors import LtlsynthError
from ltlsynth.synth.experience import mask_table
from ltlsynth.synth.lcnfq.rollouts import rollout, stream
from ltlsynth.synth.protocol import BoundedEnv, ProductLike
from ltlsynth.synth.qnets import masked_argmax, masked_max

__all__ = ["FviConfig", "FviResult", "KernelQ", "train_fvi"]


@dataclass(frozen=True)
class FviConfig:
    """The settings of the FVI baseline."""

    #: Support points per automaton state.
    points: int = 1000
    #: Simulator draws per support point and env action.
    next_samples: int = 1
    #: Half-side of the support box around the start states (env units); None: the env's
    #: declared bounds.
    radius: float | None = None
    #: Nearest support points of a kernel regression.
    neighbours: int = 8
    #: Kernel bandwidth in units of the support spacing.
    bandwidth: float = 1.0
    gamma: float = C.DISCOUNT
    #: Most value iterations (the paper's "iterations": 80) and the sup-norm stopping change.
    iterations: int = 80
    tol: float = 1e-4
    test_runs: int = C.TEST_RUNS
    test_horizon: int = C.HORIZON
    seed: int = C.SEED

    def __post_init__(self) -> None:
        checks = [
            (self.points >= 1, "points must be >= 1"),
            (self.next_samples >= 1, "next_samples must be >= 1"),
            (self.radius is None or self.radius > 0, "radius must be > 0"),
            (self.neighbours >= 1, "neighbours must be >= 1"),
            (self.bandwidth > 0, "bandwidth must be > 0"),
            (0.0 <= self.gamma < 1.0, "gamma must be in [0, 1)"),
            (self.iterations >= 1, "iterations must be >= 1"),
            (self.tol > 0, "tol must be > 0"),
            (self.test_runs >= 1, "test_runs must be >= 1"),
            (self.test_horizon >= 1, "test_horizon must be >= 1"),
        ]
        for ok, msg in checks:
            if not ok:
                raise LtlsynthError(f"bad FVI option: {msg}")

    def to_dict(self) -> dict[str, Any]:
        """A plain dict for the policy file."""
        return asdict(self)


class KernelQ(nn.Module):
    """Kernel-interpolated action values: the FVI value model.

    ``support[q]`` (``[M, n]``) are q's support points and ``qvals[q]`` (``[M, A]``) the
    action values there; ``forward(s, q)`` is the Gaussian-kernel weighted mean of the
    ``neighbours`` nearest support points of ``q[i]``: ``[N, A]``.
    """

    kind = "kernel"

    def __init__(
        self, num_q: int, state_dim: int, num_actions: int, points: int, neighbours: int
    ) -> None:
        super().__init__()
        self.num_q, self.state_dim, self.num_actions = num_q, state_dim, num_actions
        self.neighbours = min(neighbours, points)
        self.support: torch.Tensor
        self.qvals: torch.Tensor
        self.bandwidth: torch.Tensor
        self.register_buffer(
            "support", torch.zeros((num_q, points, state_dim), dtype=torch.float64)
        )
        self.register_buffer(
            "qvals", torch.zeros((num_q, points, num_actions), dtype=torch.float64)
        )
        self.register_buffer("bandwidth", torch.ones((), dtype=torch.float64))

    def forward(self, s: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """Interpolated action values ``[N, A]`` at env states ``s`` and automaton states ``q``."""
        q = q.long()
        out = torch.zeros((s.shape[0], self.num_actions), dtype=torch.float64, device=s.device)
        for qq in torch.unique(q).tolist():
            rows = torch.nonzero(q == qq).squeeze(1)
            w, idx = _kernel_weights(
                s[rows].double(), self.support[qq], self.neighbours, float(self.bandwidth)
            )
            out[rows] = (w[:, :, None] * self.qvals[qq][idx]).sum(dim=1)
        return out.float()

    def config(self) -> dict[str, int | str]:
        """The architecture for the policy file."""
        return {
            "kind": self.kind,
            "num_q": self.num_q,
            "state_dim": self.state_dim,
            "num_actions": self.num_actions,
            "points": int(self.support.shape[1]),
            "neighbours": self.neighbours,
        }

    @classmethod
    def from_config(cls, arch: dict[str, Any]) -> KernelQ:
        """An empty model of the architecture ``arch`` (then ``load_state_dict``)."""
        return cls(
            int(arch["num_q"]),
            int(arch["state_dim"]),
            int(arch["num_actions"]),
            int(arch["points"]),
            int(arch["neighbours"]),
        )


def _kernel_weights(
    s: torch.Tensor, support: torch.Tensor, k: int, h: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Normalised Gaussian weights ``[N, k]`` of the ``k`` nearest support points, and them."""
    d2 = torch.cdist(s, support) ** 2
    near, idx = torch.topk(d2, k, dim=1, largest=False)
    logits = -(near - near[:, :1]) / (2.0 * h * h)
    return torch.softmax(logits, dim=1), idx


@dataclass
class FviResult:
    """The outcome of :func:`train_fvi`."""

    model: KernelQ
    history: list[dict[str, Any]]
    samples: int
    env_steps: int
    iterations: int
    seconds: float
    value_s0: float
    success_rate: float
    stop_reason: str


def train_fvi(product: ProductLike, config: FviConfig) -> FviResult:
    """Run fitted value iteration on ``product`` (module docstring); deterministic for a seed."""
    cfg, p = config, product
    t0 = time.perf_counter()
    rng = stream(cfg.seed, "train")
    env, n_env, num_a, nq = p.env, p.num_env_actions, p.num_actions, p.num_q
    mask = mask_table(p)
    lo, hi = _support_box(p, cfg)
    m, kk = cfg.points, cfg.next_samples
    spacing = float(np.prod(hi - lo) / m) ** (1.0 / env.state_dim)
    h = cfg.bandwidth * max(spacing, 1e-9)
    support = lo + (hi - lo) * rng.random((nq, m, env.state_dim))
    # one simulator draw per (q, point, env action, k): the sample complexity
    x = np.repeat(support.reshape(nq * m, -1), n_env * kk, axis=0)
    acts = np.tile(np.repeat(np.arange(n_env), kk), nq * m)
    s2 = np.asarray(env.step_batch(x, acts, rng), dtype=np.float64)
    samples = int(x.shape[0])
    v2 = np.asarray(p.labels_to_valuation(env.labels_batch(s2)), dtype=np.int64)
    src_q = np.repeat(np.arange(nq), m * n_env * kk)
    delta, marks, dead = np.asarray(p.delta), np.asarray(p.marks), np.asarray(p.dead, dtype=bool)
    q2 = delta[src_q, v2]
    q2 = np.where((q2 >= 0) & ~dead[np.maximum(q2, 0)], q2, -1)
    reward = np.where((marks[src_q, v2] != 0) & (q2 >= 0), p.reward.M, 0.0)
    # the kernel weights of every successor on its q' support, fixed over the iterations
    k = min(cfg.neighbours, m)
    w = np.zeros((s2.shape[0], k))
    col = np.zeros((s2.shape[0], k), dtype=np.int64)
    trees = [cKDTree(support[q]) for q in range(nq)]
    for q in range(nq):
        rows = np.flatnonzero(q2 == q)
        if rows.size:
            w[rows], col[rows] = _np_weights(trees[q], s2[rows], k, h)
            col[rows] += q * m
    live = q2 >= 0
    jt = np.asarray(p.jump_targets, dtype=np.int64)
    # U(s0) per iteration: the start states' kernel weights on the support of their q
    start = p.reset(cfg.test_runs, stream(cfg.seed, "test"))
    s0_q = np.maximum(np.asarray(start.q, dtype=np.int64), 0)
    s0_w = np.zeros((s0_q.size, k))
    s0_col = np.zeros((s0_q.size, k), dtype=np.int64)
    for q in np.unique(s0_q).tolist():
        rows = np.flatnonzero(s0_q == q)
        s0_w[rows], s0_col[rows] = _np_weights(trees[q], start.s[rows], k, h)
        s0_col[rows] += q * m
    # value iteration on the support values V[q, i]
    v = np.zeros(nq * m)
    history: list[dict[str, Any]] = []
    stop = f"iteration budget ({cfg.iterations})"
    it = 0
    qv = np.zeros((nq, m, num_a))
    for it in range(1, cfg.iterations + 1):
        nxt = np.where(live, (w * v[col]).sum(axis=1), 0.0)
        qenv = (reward + cfg.gamma * nxt).reshape(nq, m, n_env, kk).mean(axis=3)
        qv = np.full((nq, m, num_a), -np.inf)
        qv[:, :, :n_env] = qenv
        vq = v.reshape(nq, m)
        for q in range(nq):
            for i, d in enumerate(jt[q].tolist() if jt.size else []):
                if d >= 0 and not dead[d]:
                    qv[q, :, n_env + i] = cfg.gamma * vq[d]  # the jump keeps s (support of q)
        qv = np.where(mask[:, None, :], qv, -np.inf)
        new = qv.max(axis=2).reshape(-1)
        change = float(np.max(np.abs(new - v)))
        v = new
        history.append(
            {
                "cycle": it - 1,
                "change": change,
                "samples": samples,
                "value_s0": float((s0_w * v[s0_col]).sum(axis=1).mean()),
                "success_rate": float("nan"),  # only the final policy is tested
                "seconds": time.perf_counter() - t0,
            }
        )
        if change < cfg.tol:
            stop = f"converged (change {change:.1e} < {cfg.tol:g})"
            break
    model = KernelQ(nq, env.state_dim, num_a, m, cfg.neighbours)
    with torch.no_grad():
        model.support.copy_(torch.as_tensor(support))
        model.qvals.copy_(torch.as_tensor(np.where(np.isfinite(qv), qv, 0.0)))
        model.bandwidth.fill_(h)
    mask_t = torch.as_tensor(mask)

    def greedy(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            qt = torch.as_tensor(q).long()
            vals = model(torch.as_tensor(s, dtype=torch.float32), qt)
            return masked_argmax(vals, mask_t[qt]).numpy().astype(np.int64)

    test = rollout(p, greedy, cfg.test_runs, cfg.test_horizon, stream(cfg.seed, "test"))
    start = p.reset(cfg.test_runs, stream(cfg.seed, "test"))
    with torch.no_grad():
        qt = torch.as_tensor(start.q).long()
        vals = model(torch.as_tensor(start.s, dtype=torch.float32), qt)
        value_s0 = float(masked_max(vals, mask_t[qt]).mean())
    history[-1].update(success_rate=test.success_rate)
    return FviResult(
        model=model,
        history=history,
        samples=samples,
        env_steps=samples + test.steps,
        iterations=it,
        seconds=time.perf_counter() - t0,
        value_s0=value_s0,
        success_rate=test.success_rate,
        stop_reason=stop,
    )


def _np_weights(tree: cKDTree, s: np.ndarray, k: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    d, idx = tree.query(s, k=k)
    d = np.asarray(d, dtype=np.float64).reshape(s.shape[0], k)
    idx = np.asarray(idx, dtype=np.int64).reshape(s.shape[0], k)
    logits = -(d**2 - d[:, :1] ** 2) / (2.0 * h * h)
    w = np.exp(logits)
    return w / w.sum(axis=1, keepdims=True), idx


def _support_box(p: ProductLike, cfg: FviConfig) -> tuple[np.ndarray, np.ndarray]:
    """The box the support points are drawn in: around the start states, within the bounds."""
    env = p.env
    bounds = env.bounds() if isinstance(env, BoundedEnv) else None
    if cfg.radius is None:
        if bounds is None:
            raise LtlsynthError("FVI needs an env with declared bounds or a support radius")
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(-1) for b in bounds)
        return lo, hi
    s0 = np.asarray(env.reset_batch(64, stream(cfg.seed, "probe")), dtype=np.float64)
    lo, hi = s0.min(axis=0) - cfg.radius, s0.max(axis=0) + cfg.radius
    if bounds is not None:
        blo, bhi = (np.asarray(b, dtype=np.float64).reshape(-1) for b in bounds)
        lo, hi = np.maximum(lo, blo), np.minimum(hi, bhi)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise LtlsynthError("FVI: the support box is empty or unbounded")
    return lo, hi
