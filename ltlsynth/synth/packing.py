"""Packed per-net pattern batches: the speed-up of the counterfactual fit.

The counterfactual fit (:class:`ltlsynth.synth.lcnfq.CounterfactualFit`) trains every net
B_q on its own consistent rows of the counterfactual experience.  Evaluating every net on
every row and masking would cost ``|Q| x N`` rows where only about ``2.2 N`` are consistent
on the Mars tasks; instead each net's rows (its env rows and its ε-jump rows) are packed into
a few padded batches of nets with similar row counts, so that a net pays only for its own
rows and one Rprop epoch is a handful of batched matmuls whatever the number of nets.

Written by hand: torch has no segment-batched matmul for a few small per-net row sets.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ltlsynth.synth.experience import CounterfactualSet
from ltlsynth.synth.qnets import QNets

__all__ = ["PackedBatch", "PackedPatterns", "losses", "pack", "pad_buckets"]


@dataclass(frozen=True)
class PackedBatch:
    """One padded batch of pattern rows: ``G`` nets, ``W`` rows each (padding has weight 0)."""

    x: torch.Tensor  # float[G, W, n], normalised inputs
    states: torch.Tensor  # long[G], the nets
    actions: torch.Tensor  # long[G, W, 1]
    target_index: torch.Tensor  # long[G, W], into the flat targets (env rows, then jumps)
    w: torch.Tensor  # float[G, W]
    count: torch.Tensor  # float[G], the weight of each net's rows


@dataclass(frozen=True)
class PackedPatterns:
    """The counterfactual set of a cycle and its packed pattern batches."""

    cf: CounterfactualSet
    batches: list[PackedBatch]


def pack(cf: CounterfactualSet, nets: QNets, dev: torch.device) -> PackedPatterns:
    """Pack the consistent rows of ``cf`` into padded per-net batches (once per cycle).

    The flat target index of env row i of net slot j is ``j * N + i``; of jump pair m at
    visited state u it is ``K * N + m * U + u`` (the layout of the fit's flat targets).
    """
    f32 = torch.float32
    n, k = cf.s.shape[0], cf.states.shape[0]
    m, u = cf.jump_w.shape
    x_all = torch.as_tensor(cf.s, dtype=f32, device=dev)
    if m:
        x_all = torch.cat([x_all, torch.as_tensor(cf.visited, dtype=f32, device=dev)])
    # the pattern rows of each net slot: (input row, action, flat target index, weight)
    rows: list[tuple[np.ndarray, ...]] = []
    slot = {int(q): j for j, q in enumerate(cf.states.tolist())}
    slot_of_jump = np.asarray([slot[int(q)] for q in cf.jump_q.tolist()], dtype=np.int64)
    for j in range(k):
        i = np.flatnonzero(cf.weight[j])
        parts = [(i, cf.a[i], j * n + i, cf.weight[j, i])]
        for mm in np.flatnonzero(slot_of_jump == j).tolist():
            v = np.flatnonzero(cf.jump_w[mm])
            act = np.full(v.size, cf.jump_a[mm], dtype=np.int64)
            parts.append((n + v, act, k * n + mm * u + v, cf.jump_w[mm, v]))
        rows.append(tuple(np.concatenate(c) for c in zip(*parts, strict=True)))
    batches = []
    for group in pad_buckets([r_[0].size for r_ in rows]):
        width = max(rows[j][0].size for j in group)
        xi = np.zeros((len(group), width), dtype=np.int64)
        ai = np.zeros((len(group), width), dtype=np.int64)
        ti = np.zeros((len(group), width), dtype=np.int64)
        wi = np.zeros((len(group), width), dtype=np.float64)
        for g, j in enumerate(group):
            size = rows[j][0].size
            xi[g, :size], ai[g, :size], ti[g, :size], wi[g, :size] = rows[j]
        w = torch.as_tensor(wi, dtype=f32, device=dev)
        with torch.no_grad():
            x = nets.normalise(x_all[torch.as_tensor(xi, device=dev)])  # [G, W, n]
        batches.append(
            PackedBatch(
                x=x,
                states=torch.as_tensor(cf.states[group], device=dev),
                actions=torch.as_tensor(ai, device=dev)[:, :, None],
                target_index=torch.as_tensor(ti, device=dev),
                w=w,
                count=w.sum(dim=1).clamp(min=1e-12),
            )
        )
    return PackedPatterns(cf=cf, batches=batches)


def losses(
    nets: QNets,
    batches: Sequence[PackedBatch],
    targets: Sequence[torch.Tensor],
    dead: Sequence[torch.Tensor] | None = None,
) -> torch.Tensor:
    """The loss of each net of the packed batches (weighted mean squared fit error).

    With the nets' survival factorisation (:meth:`QNets.combine`), ``dead`` (bool, like the
    targets) marks the rows that end in the sink or a dead automaton state: the value output
    is fitted on the other rows, the death logit on all by the logistic loss.
    """
    out = []
    if not nets.survival:
        for b, tgt in zip(batches, targets, strict=True):
            pred = nets.head(b.x, b.states).gather(2, b.actions).squeeze(2)  # [G, W]
            out.append((b.w * nets.fit_loss(pred, tgt)).sum(dim=1) / b.count)
        return torch.cat(out)
    if dead is None:
        raise ValueError("packing.losses: the survival factorisation needs the dead flags")
    a = nets.num_actions
    for b, tgt, d in zip(batches, targets, dead, strict=True):
        raw = nets.raw_head(b.x, b.states)
        z = raw[..., :a].gather(2, b.actions).squeeze(2)
        logit = raw[..., a:].gather(2, b.actions).squeeze(2)
        value = torch.where(d, torch.zeros_like(z), nets.fit_loss(z, tgt))
        death = torch.nn.functional.binary_cross_entropy_with_logits(
            logit, d.to(logit.dtype), reduction="none"
        )
        out.append((b.w * (value + death)).sum(dim=1) / b.count)
    return torch.cat(out)


def pad_buckets(sizes: list[int], slack: float = 1.5) -> list[list[int]]:
    """Group the indices of ``sizes`` (pattern-set sizes) into batches padded to their largest.

    Indices with size 0 are left out.  The rest, largest first (ties by index), join the
    current batch while padding it to its first (largest) member's size keeps it within
    ``slack`` times the patterns it really holds; otherwise they open a new batch.  So the
    padded work is at most ``slack`` times the real work, in as few batches as that allows
    for a greedy pass.
    """
    if slack < 1.0:
        raise ValueError("slack must be >= 1")
    order = sorted((i for i, n in enumerate(sizes) if n > 0), key=lambda i: (-sizes[i], i))
    out: list[list[int]] = []
    width = held = 0
    for i in order:
        if out and width * (len(out[-1]) + 1) <= slack * (held + sizes[i]):
            out[-1].append(i)
            held += sizes[i]
        else:
            out.append([i])
            width = held = sizes[i]
    return out
