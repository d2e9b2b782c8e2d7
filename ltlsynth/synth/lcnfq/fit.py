"""The fit of LCNFQ: fitted Q-iteration of the nets B_q with Rprop on full-batch targets.

Section 3 of Hasanbeig, Abate, Kroening (arXiv 1809.07823): for each automaton state q,
targets ``r + γ · max_{a' valid at q'} B_q'(s', a')`` read from the nets as they are, ``r``
for a transition into the rejecting sink, and ``epochs`` epochs of Rprop (Riedmiller &
Braun 1993; torch's ``Rprop`` update bit for bit, :class:`~ltlsynth.synth.rprop.FlatRprop`)
on the squared error of the taken action.  A :class:`FitStrategy` is chosen once from
``config.fit``:

- :class:`CounterfactualFit` (the default): every net on the *counterfactual product
  experience* (:func:`counterfactual_set`; Toro Icarte et al.'s counterfactual reasoning for
  reward machines, ICML 2018 / JAIR 2022, applied to the LDBA product), all nets fitted
  together on packed batches (:mod:`ltlsynth.synth.packing`);
- :class:`ProjectionFit`: the paper's B_q on its projection E_q, backwards through the
  automaton.

The targets (:func:`targets`) read only the pairs ``(q', s')`` that some row bootstraps
from, as fixed once per cycle by :func:`target_plan`; :func:`dead_flags` marks the rows
that end in the sink or a dead automaton state (the survival nets' labels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import torch

from ltlsynth.synth import packing
from ltlsynth.synth.experience import (
    CounterfactualSet,
    VisitCounts,
    counterfactual,
    with_idle_rows,
)
from ltlsynth.synth.lcnfq.rollouts import stream
from ltlsynth.synth.qnets import masked_argmax, masked_max
from ltlsynth.synth.rprop import FlatRprop

if TYPE_CHECKING:
    from ltlsynth.synth.lcnfq.loop import Trainer

__all__ = [
    "FIT_STRATEGIES",
    "CounterfactualFit",
    "FitStrategy",
    "ProjectionFit",
    "counterfactual_set",
    "dead_flags",
    "max_valid_all",
    "max_valid_rows",
    "supported_actions",
    "target_plan",
    "targets",
]


@dataclass
class TargetPlan:
    """The per-cycle constants of :func:`targets` (see :func:`target_plan`)."""

    cf: CounterfactualSet
    rows_s2: RowPlan
    q2: torch.Tensor  # long[K, N], the sink clamped to 0 (masked by ``done``)
    cols: torch.Tensor
    done: torch.Tensor
    r: torch.Tensor
    rows_vis: RowPlan | None = None
    jq2: torch.Tensor | None = None
    jr: torch.Tensor | None = None


@dataclass(frozen=True)
class RowPlan:
    """Where :func:`max_valid_rows` evaluates the nets: per net its rows, or densely.

    ``groups`` per automaton state (None: no row reads it); ``groups`` None: every net on
    every row of ``s`` (``support``: its support mask), for the small sets where the dense
    batched matmul does not use BLAS (see :func:`target_plan`).
    """

    n: int
    groups: list[RowGroup | None] | None
    s: torch.Tensor | None = None
    support: torch.Tensor | None = None


@dataclass(frozen=True)
class RowGroup:
    """The rows one net is evaluated on in the targets: indices, inputs, support, a buffer."""

    idx: torch.Tensor  # long[R], into the rows of s' (or of the visited states)
    x: torch.Tensor  # float[R, n], those rows normalised
    support: torch.Tensor | None  # bool[R, A]
    h: torch.Tensor  # float[R, H], the hidden layer's buffer


class FitStrategy(Protocol):
    """How one cycle fits the nets on the experience (chosen once, from ``config.fit``)."""

    def fit(self, trainer: Trainer) -> float:
        """Run the cycle's ``sweeps`` of fitted Q-iteration; return the last mean loss."""
        ...


class CounterfactualFit:
    """Every live B_q on all of the counterfactual experience, all nets fitted together.

    Each net's pattern set is every env transition of E read from its automaton state (and
    its jumps at every visited state), restricted to the consistent rows (``cf.weight``,
    ``cf.jump_w``).  Rprop adapts each weight's step from the sign of its own gradient only,
    and no weight of B_q enters another net's loss, so one optimiser over the sum of the
    per-net losses takes exactly the steps that one optimiser per net would.  The pattern
    sets are packed once per cycle (:mod:`ltlsynth.synth.packing`).  The targets are read
    from the nets as they are at the start of each sweep (every sweep moves values one step
    further backwards, where the paper's schedule moves them through the whole automaton
    order at once); with ``rprop_carry`` the sweeps of a cycle share Rprop's step sizes.
    """

    def fit(self, trainer: Trainer) -> float:
        cfg = trainer.config
        pats = packing.pack(trainer.counterfactual_set(), trainer.nets, trainer.device)
        if not pats.batches:
            return math.nan
        if trainer.nets.survival:
            return self.fit_autograd(trainer, pats)

        twin = trainer.twin
        sets = [trainer.nets] if twin is None else [trainer.nets, twin]
        # The nets' weights are fitted packed per batch (packing.PackedFit), the twin nets'
        # too (they fit the same targets): the same floats as one optimiser per set over
        # the nets' own weights, sweep after sweep.
        kernel = packing.PackedFit(pats, sets)
        plan = trainer.target_plan(pats.cf)

        def rprop() -> FlatRprop:
            return FlatRprop([kernel.param], lr=cfg.rprop_lr)

        carried = rprop() if cfg.rprop_carry else None
        loss = math.nan
        for i in range(cfg.sweeps):
            if i:
                kernel.store()  # the targets read the nets
            loss = self.sweep(trainer, pats, carried or rprop(), kernel, plan)
        kernel.store()
        return loss

    @staticmethod
    def sweep(
        trainer: Trainer,
        pats: packing.PackedPatterns,
        opt: FlatRprop,
        kernel: packing.PackedFit,
        plan: TargetPlan | None = None,
    ) -> float:
        """One sweep: fresh targets, then ``epochs`` Rprop epochs; return the mean loss.

        :class:`FlatRprop` is ``torch.optim.Rprop``'s update bit for bit, in fewer calls;
        :class:`~ltlsynth.synth.packing.PackedFit` is the gradient of
        ``packing.losses(...).sum()`` bit for bit on its packed weights (``opt`` steps
        them; the nets must hold them, :meth:`~ltlsynth.synth.packing.PackedFit.store`).
        The loss is the first set's.  ``plan``: the cycle's :func:`target_plan`.
        """
        flat = trainer.targets(pats.cf, plan)
        targets = [flat[b.target_index] for b in pats.batches]
        per = torch.full((1,), math.nan)
        for _ in range(trainer.config.epochs):
            opt.zero_grad()
            per = kernel.epoch(targets)
            opt.step()
        return float(per.detach().mean())

    @staticmethod
    def fit_autograd(trainer: Trainer, pats: packing.PackedPatterns) -> float:
        """The fit by autograd on the nets' own weights, for the survival factorisation.

        :class:`~ltlsynth.synth.packing.PackedFit`'s hand-written backward covers the plain
        value loss; the survival nets' second output and logistic loss
        (:func:`ltlsynth.synth.packing.losses`) go through autograd instead.
        """
        cfg = trainer.config
        sets = [trainer.nets] if trainer.twin is None else [trainer.nets, trainer.twin]
        carried = [FlatRprop(n.parameters(), lr=cfg.rprop_lr) for n in sets]
        flags = trainer.dead_flags(pats.cf)
        dead = [flags[b.target_index] for b in pats.batches]
        loss = math.nan
        for _ in range(cfg.sweeps):
            flat = trainer.targets(pats.cf)
            targets = [flat[b.target_index] for b in pats.batches]
            for k, nets in enumerate(sets):
                opt = (
                    carried[k] if cfg.rprop_carry else FlatRprop(nets.parameters(), lr=cfg.rprop_lr)
                )
                per = torch.full((1,), math.nan)
                for _ in range(cfg.epochs):
                    opt.zero_grad()
                    per = packing.losses(nets, pats.batches, targets, dead)
                    per.sum().backward()
                    opt.step()
                if k == 0:
                    loss = float(per.detach().mean())
        return loss


class ProjectionFit:
    """The paper's fit (Section 3): B_q on its projection E_q, accepting states first.

    Targets ``r + γ max_{a' valid at q'} B_q'(s', a')`` are read from the nets as they are at
    that moment, so values flow backwards through the automaton within one sweep; a
    transition into the rejecting sink has target ``r``.  A fresh Rprop per net and sweep.
    """

    def fit(self, trainer: Trainer) -> float:
        loss = math.nan
        for _ in range(trainer.config.sweeps):
            loss = self.sweep(trainer)
        return loss

    @staticmethod
    def sweep(trainer: Trainer) -> float:
        """One backward pass over the automaton states; return the mean loss."""
        cfg, e, dev, nets = trainer.config, trainer.experience, trainer.device, trainer.nets
        if len(e) == 0:
            return math.nan
        f32 = torch.float32
        s = torch.as_tensor(e.s, dtype=f32, device=dev)
        s2 = torch.as_tensor(e.s2, dtype=f32, device=dev)
        q2 = torch.as_tensor(e.q2, device=dev)
        a = torch.as_tensor(e.a, device=dev)
        r = torch.as_tensor(e.r, dtype=f32, device=dev)
        done = torch.as_tensor(e.done, device=dev)
        losses: list[float] = []
        for q in trainer.order:
            idx = torch.as_tensor(e.projection(q), device=dev)
            if idx.numel() == 0:
                continue
            with torch.no_grad():
                q2i = q2[idx]
                # q' = -1 is the rejecting sink (the product folds dead states into it)
                stop = done[idx] | (q2i < 0) | trainer.dead_t[q2i.clamp(min=0)]
                qi = q2i.clamp(min=0)
                nxt = masked_max(nets(s2[idx], qi), trainer.mask_t[qi])
                target = r[idx] + cfg.gamma * torch.where(stop, torch.zeros_like(nxt), nxt)
                target = target.clamp(trainer.v_lo, trainer.v_hi)
            xs, acts = s[idx], a[idx]
            opt = FlatRprop(nets.parameters(), lr=cfg.rprop_lr)
            loss = torch.zeros(())
            for _ in range(cfg.epochs):
                opt.zero_grad()
                pred = nets.forward_one(xs, q).gather(1, acts[:, None]).squeeze(1)
                loss = torch.mean(nets.fit_loss(pred, target))
                loss.backward()
                opt.step()
            losses.append(float(loss.detach()))
        return float(np.mean(losses)) if losses else math.nan


FIT_STRATEGIES: dict[str, type[FitStrategy]] = {
    "counterfactual": CounterfactualFit,
    "projection": ProjectionFit,
}


def counterfactual_set(tr: Trainer) -> CounterfactualSet:
    """E expanded to every live automaton state (:func:`counterfactual`).

    The random reward term of the counterfactual rows (if the product has one) is drawn
    from the cycle's own "reward_noise" stream, so a resumed run redraws the same.
    """
    key = (tr.cycle, len(tr.experience))
    if tr._cf_cache is not None and tr._cf_cache[:2] == key:
        return tr._cf_cache[2]
    noise = stream(tr.config.seed, "reward_noise", tr.cycle)
    e = tr.experience
    idle = tr.product.env.idle_action
    if idle is not None and tr.config.idle_rows:
        e = with_idle_rows(e, int(idle), tr.product.num_env_actions)
    cf = counterfactual(tr.product, e, tr.order, noise)
    tr._cf_cache = (*key, cf)
    return cf


def targets(tr: Trainer, cf: CounterfactualSet, plan: TargetPlan | None = None) -> torch.Tensor:
    """The fitted Q-iteration targets of every counterfactual row, flat (env, then jumps).

    ``r + γ max_{a' valid at q'} B_q'(s', a')`` from the nets as they are now, ``r``
    where the row ends in the sink; clipped to the value range.  Only the pairs
    ``(q', s')`` that some row bootstraps from are evaluated (:func:`target_plan`, about
    a quarter of all ``|Q| x N`` on the Mars tasks); the others are never read.  ``plan``:
    :func:`target_plan` of ``cf``, made once for the sweeps of a cycle (default: anew).
    """
    cfg = tr.config
    if plan is None or plan.cf is not cf:
        plan = target_plan(tr, cf)
    with torch.no_grad():
        v2 = max_valid_rows(tr, plan.rows_s2)  # [Q, N]
        nxt = v2[plan.q2, plan.cols]
        target = plan.r + cfg.gamma * torch.where(plan.done, torch.zeros_like(nxt), nxt)
        out = [target.clamp(tr.v_lo, tr.v_hi).reshape(-1)]
        if cf.jump_q.shape[0]:
            assert plan.rows_vis is not None and plan.jq2 is not None and plan.jr is not None
            vv = max_valid_rows(tr, plan.rows_vis)
            jn = vv[plan.jq2.clamp(min=0)]
            jn = torch.where((plan.jq2 >= 0)[:, None], jn, torch.zeros_like(jn))
            jt = plan.jr + cfg.gamma * jn
            out.append(jt.clamp(tr.v_lo, tr.v_hi).reshape(-1))
        return torch.cat(out)


def dead_flags(tr: Trainer, cf: CounterfactualSet) -> torch.Tensor:
    """Which flat targets (layout of :func:`targets`) end in the sink or a dead state."""
    env = torch.as_tensor(cf.done, device=tr.device).reshape(-1)
    if not cf.jump_q.shape[0]:
        return env
    jq2 = torch.as_tensor(cf.jump_q2, device=tr.device)
    jumps = (jq2 < 0)[:, None].expand(-1, cf.visited.shape[0]).reshape(-1)
    return torch.cat([env, jumps])


def target_plan(tr: Trainer, cf: CounterfactualSet) -> TargetPlan:
    """What :func:`targets` reads of ``cf``, as tensors: which rows each net is evaluated on.

    Within a cycle's fit the targets are recomputed every sweep from the same ``cf``,
    experience, configuration and input box, so the counterfactual fit makes this once
    per cycle: the tensors of ``cf``, the rows per net, their normalised inputs and
    support masks, and the hidden-layer buffers.  The inputs are normalised by the
    first nets' box, which the twin nets share (:meth:`Trainer._scale_from_data`).
    """
    dev, f32 = tr.device, torch.float32
    num_q, n = tr.nets.num_q, cf.s.shape[0]
    hidden, state_dim, acts = tr.nets.hidden, tr.nets.state_dim, tr.nets.num_actions

    def groups(states: np.ndarray, need: np.ndarray) -> RowPlan:
        st = torch.as_tensor(states, dtype=f32, device=dev)
        sup = supported_actions(tr, states)
        rows = states.shape[0]
        # torch's batched matmul multiplies a pair with rows * inner * columns < 400 by
        # a plain loop of its own instead of BLAS (torch.mm always uses BLAS; measured:
        # the floats differ), so the row-wise evaluation gives the dense floats only
        # where the dense one uses BLAS in both layers; smaller sets stay dense.
        if rows * state_dim * hidden < 400 or rows * hidden * acts < 400:
            return RowPlan(rows, None, st, sup)
        out: list[RowGroup | None] = []
        with torch.no_grad():
            for q in range(num_q):
                if not need[q].any():
                    out.append(None)
                    continue
                picked = np.flatnonzero(need[q])
                # BLAS multiplies a single row by another kernel (a matrix-vector
                # product): evaluate it twice, as a matrix of two rows
                padded = np.repeat(picked, 2) if picked.size == 1 else picked
                idx = torch.as_tensor(picked, device=dev)
                x = tr.nets.normalise(st[torch.as_tensor(padded, device=dev)])
                h = torch.empty((x.shape[0], hidden), dtype=x.dtype, device=dev)
                sub = None if sup is None else sup[torch.as_tensor(padded, device=dev)]
                out.append(RowGroup(idx, x, sub, h))
        return RowPlan(rows, out)

    need = np.zeros((num_q, n), dtype=bool)
    for j in range(cf.q2.shape[0]):
        live = np.flatnonzero(cf.q2[j] >= 0)
        need[cf.q2[j, live], live] = True
    plan = TargetPlan(
        cf=cf,
        rows_s2=groups(cf.s2, need),
        q2=torch.as_tensor(cf.q2, device=dev).clamp(min=0),
        cols=torch.arange(n, device=dev)[None, :],
        done=torch.as_tensor(cf.done, device=dev),
        r=torch.as_tensor(cf.r, dtype=f32, device=dev),
    )
    if cf.jump_q.shape[0]:
        jneed = np.zeros((num_q, cf.visited.shape[0]), dtype=bool)
        jneed[cf.jump_q2[cf.jump_q2 >= 0]] = True
        plan.rows_vis = groups(cf.visited, jneed)
        plan.jq2 = torch.as_tensor(cf.jump_q2, device=dev)
        plan.jr = torch.as_tensor(cf.jump_r, dtype=f32, device=dev)
    return plan


def max_valid_rows(tr: Trainer, plan: RowPlan) -> torch.Tensor:
    """:func:`max_valid_all` on the rows of ``plan`` only (per q); 0 elsewhere: ``[Q, n]``.

    Every entry is the same float as in the dense evaluation: a net's output on a row
    does not depend on the other rows of the BLAS matmul (``tests/test_packing.py``).
    """
    if plan.groups is None:
        assert plan.s is not None
        return max_valid_all(tr, plan.s, plan.support)
    out = torch.zeros((tr.nets.num_q, plan.n), dtype=tr.nets.w1.dtype, device=tr.device)
    for q, g in enumerate(plan.groups):
        if g is None:
            continue
        mask = tr.mask_t[q][None, :]
        if g.support is not None:
            mask = mask & g.support
        first = tr.nets.head_one(g.x, q, out=g.h)
        if tr.twin is not None:
            # clipped double Q, as in _max_valid_all
            best = masked_argmax(first, mask)[:, None]
            second = tr.twin.head_one(g.x, q, out=g.h)
            pair = torch.minimum(first.gather(1, best), second.gather(1, best))
            values = tr.nets.to_value(pair.squeeze(1))
            none = ~mask.expand_as(first).any(dim=1)
            values = torch.where(none, torch.zeros_like(values), values)
        else:
            values = tr.nets.to_value(masked_max(first, mask, empty=math.nan))
            values = torch.where(torch.isnan(values), torch.zeros_like(values), values)
        out[q, g.idx] = values[: g.idx.shape[0]]
    return out


def max_valid_all(
    tr: Trainer, s: torch.Tensor, support: torch.Tensor | None = None
) -> torch.Tensor:
    """``max_{a valid at q} B_q(s, a)`` for every automaton state q, as values: ``[Q, N]``.

    With ``support`` (bool ``[N, A]``) only over the supported actions; 0 where none is.
    """
    mask = tr.mask_t[:, None, :]
    if support is not None:
        mask = mask & support[None, :, :]
    if tr.twin is not None:
        # clipped double Q: the first nets choose, the smaller of the two values counts
        first = tr.nets.forward_all(s)
        best = masked_argmax(first, mask)[..., None]  # [Q, N, 1]
        pair = torch.minimum(first.gather(2, best), tr.twin.forward_all(s).gather(2, best))
        values = tr.nets.to_value(pair.squeeze(2))
        none = ~mask.expand_as(first).any(dim=2)
        return torch.where(none, torch.zeros_like(values), values)
    scores = masked_max(tr.nets.forward_all(s), mask, empty=math.nan)
    values = tr.nets.to_value(scores)
    return torch.where(torch.isnan(values), torch.zeros_like(values), values)


def supported_actions(tr: Trainer, s: np.ndarray) -> torch.Tensor | None:
    """Which actions E holds from the count cell of each state (``support_max``).

    Batch-constrained fitted Q-iteration (Fujimoto, Meger, Precup, "Off-Policy Deep
    Reinforcement Learning without Exploration", ICML 2019): a bootstrapped max over
    actions never taken near s' reads the nets where they only extrapolate, and fitted
    Q-iteration feeds such overestimates back into themselves (a greedy policy that
    "stays" at the start valued like the goal).  Env transitions count from any
    automaton state (they are product moves from every consistent one); ε-jumps are
    always supported (they are counterfactual rows at every visited state).
    """
    cell = tr.config.explore_counts
    if not tr.config.support_max or cell is None:
        return None
    e, n_env = tr.experience, tr.product.num_env_actions
    lo, hi = tr.count_box
    grid = VisitCounts.grid(lo, hi, cell, 1, tr.mask.shape[1])
    env_rows = e.a < n_env
    grid.add(e.s[env_rows], np.zeros(int(env_rows.sum()), dtype=np.int64), e.a[env_rows])
    tried = grid.tried[0, grid.cells(s)] > 0  # [N, A]
    tried[:, n_env:] = True
    return torch.as_tensor(tried, device=tr.device)
