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

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ltlsynth.synth.experience import CounterfactualSet
from ltlsynth.synth.qnets import QNets

__all__ = ["PackedBatch", "PackedFit", "PackedPatterns", "losses", "pack", "pad_buckets"]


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


class PackedFit:
    """The counterfactual fit's Rprop epochs on packed weights, with a hand-written backward.

    One Rprop epoch of the counterfactual fit is memory-bound on the hidden activations
    ``[G, W, H]`` of the packed batches, and the rest of it is a hundred-odd small torch
    calls; autograd makes about a dozen passes over fresh buffers of that size per epoch and
    gathers every net's weights anew.  This class computes the same floats with fewer
    passes and calls:

    - the weights of each batch's nets live packed (``[G, ...]`` per batch, all in one flat
      parameter :attr:`param`, so one :class:`~ltlsynth.synth.rprop.FlatRprop` steps them);
      Rprop is elementwise, so stepping a permutation of the weights is stepping the
      weights, and a net in no batch has zero gradient, which Rprop leaves unchanged.
      :meth:`store` writes them back into the nets (the targets read the nets);
    - the bias is added by the batched matmul itself (``baddbmm``), the hidden layer and
      its gradient live in two buffers allocated once per cycle, and the activation's
      backward runs in place;
    - autograd is used only from the output scores ``z`` to the loss (so whatever
      :meth:`QNets.fit_loss` computes, its gradient is autograd's), on all batches' rows
      laid end to end (the loss is elementwise up to the per-net sums).

    The backward of the two layers is written with the very ops that autograd's
    ``BmmBackward0``, ``AddBackward0``, ``TanhBackward0``/``ReluBackward0`` and
    ``IndexBackward0`` run, in the same order (the gradient is accumulated into a zeroed
    buffer, ``0 + g``, as autograd does), so every gradient, hence every Rprop step, is bit
    for bit that of ``losses(...).sum().backward()`` on the nets (``tests/test_packing.py``).
    Written by hand because torch has no fused two-layer backward that keeps autograd's
    rounding.

    Several sets (the ``twin`` nets of the clipped double-Q fit, which fit the same
    targets) are stacked along the batch axis of every matmul, so one pass fits them all;
    each set's rows, reductions and gradients are those of a pass of its own (the batched
    matmul and the per-row reductions compute each batch element alike whatever the others
    are).  All sets must share the architecture and the fit's loss settings.
    """

    def __init__(self, pats: PackedPatterns, sets: Sequence[QNets]) -> None:
        if not sets:
            raise ValueError("PackedFit needs at least one set of nets")
        first = sets[0]
        key = (first.config(), first.clip, first.log_fit, first.floor_fit)
        for nets in sets[1:]:
            if (nets.config(), nets.clip, nets.log_fit, nets.floor_fit) != key:
                raise ValueError("PackedFit: the sets of nets differ in architecture or loss")
        self.sets = list(sets)
        self.batches = list(pats.batches)
        k = len(self.sets)
        hidden, acts, n_in = first.hidden, first.num_actions, first.state_dim
        dt, dev = first.w1.dtype, first.w1.device
        self._x: list[torch.Tensor] = []
        self._xt: list[torch.Tensor] = []
        self._actions: list[torch.Tensor] = []
        self._w: list[torch.Tensor] = []
        self._count: list[torch.Tensor] = []
        self._h: list[torch.Tensor] = []
        self._gh: list[torch.Tensor] = []
        shapes: list[tuple[int, ...]] = []
        for b in self.batches:
            g, width, _ = b.x.shape
            x = b.x if k == 1 else b.x.repeat(k, 1, 1)
            self._x.append(x)
            self._xt.append(x.transpose(1, 2))
            self._actions.append(b.actions if k == 1 else b.actions.repeat(k, 1, 1))
            self._w.append(b.w if k == 1 else b.w.repeat(k, 1))
            self._count.append(b.count if k == 1 else b.count.repeat(k))
            self._h.append(torch.empty((k * g, width, hidden), dtype=dt, device=dev))
            self._gh.append(torch.empty((k * g, width, hidden), dtype=dt, device=dev))
            shapes += [(k * g, n_in, hidden), (k * g, hidden), (k * g, hidden, acts), (k * g, acts)]
        self._shapes = shapes
        sizes = [math.prod(sh) for sh in shapes]
        #: The packed weights of every batch's nets, every set (a leaf for the optimiser).
        self.param = torch.nn.Parameter(torch.zeros(sum(sizes), dtype=dt, device=dev))
        self._weights = self._views(self.param.detach())
        self._bias_views = [(b1[:, None, :], b2[:, None, :]) for _, b1, _, b2 in self._weights]
        self._grad_src: torch.Tensor | None = None
        self._grads: list[tuple[torch.Tensor, ...]] = []
        self._sizes = [w.numel() for w in self._w]
        self._w_flat = torch.cat([w.reshape(-1) for w in self._w]) if self._w else torch.zeros(0)
        self._t_key: list[torch.Tensor] = []
        self._t_flat = torch.zeros(0)
        self.load()

    def _views(self, flat: torch.Tensor) -> list[tuple[torch.Tensor, ...]]:
        """``flat`` (laid out as :attr:`param`) as per-batch ``(w1, b1, w2, b2)`` views."""
        out, off, parts = [], 0, []
        for sh in self._shapes:
            n = math.prod(sh)
            parts.append(flat[off : off + n].view(sh))
            off += n
            if len(parts) == 4:
                out.append(tuple(parts))
                parts = []
        return out

    def _rows(self, bi: int, j: int) -> slice:
        g = self.batches[bi].states.shape[0]
        return slice(j * g, (j + 1) * g)

    @torch.no_grad()
    def load(self) -> None:
        """Copy the nets' weights into :attr:`param`."""
        for bi, b in enumerate(self.batches):
            for j, nets in enumerate(self.sets):
                rows = self._rows(bi, j)
                for dst, src in zip(self._weights[bi], _params(nets), strict=True):
                    dst[rows] = src.detach()[b.states]

    @torch.no_grad()
    def store(self) -> None:
        """Copy :attr:`param` back into the nets' weights (the nets in no batch keep theirs)."""
        for bi, b in enumerate(self.batches):
            for j, nets in enumerate(self.sets):
                rows = self._rows(bi, j)
                for src, dst in zip(self._weights[bi], _params(nets), strict=True):
                    dst[b.states] = src[rows]

    def unpacked(self, flat: torch.Tensor) -> list[list[torch.Tensor]]:
        """``flat`` (laid out as :attr:`param`, e.g. its gradient) per set, shaped as the nets'
        ``(w1, b1, w2, b2)``, zero for the nets in no batch."""
        out = [[torch.zeros_like(p) for p in _params(n)] for n in self.sets]
        for bi, (b, views) in enumerate(zip(self.batches, self._views(flat), strict=True)):
            for j in range(len(self.sets)):
                for full, v in zip(out[j], views, strict=True):
                    full[b.states] = v[self._rows(bi, j)]
        return out

    def _flat_targets(self, targets: Sequence[torch.Tensor]) -> torch.Tensor:
        """The batches' targets laid end to end as the loss reads them (kept while the same)."""
        if len(targets) == len(self._t_key) and all(
            a is b for a, b in zip(targets, self._t_key, strict=True)
        ):
            return self._t_flat
        k = len(self.sets)
        self._t_key = list(targets)
        self._t_flat = torch.cat([(t if k == 1 else t.repeat(k, 1)).reshape(-1) for t in targets])
        return self._t_flat

    def _grad_views(self) -> list[tuple[torch.Tensor, ...]]:
        grad = self.param.grad
        if grad is None:
            grad = self.param.grad = torch.zeros_like(self.param)
        if grad is not self._grad_src:
            self._grad_src, self._grads = grad, self._views(grad)
        return self._grads

    def epoch(self, targets: Sequence[torch.Tensor]) -> torch.Tensor:
        """Accumulate the gradient of every set's summed losses into ``param.grad``.

        ``param.grad`` must be zero (an optimiser's ``zero_grad``), as for ``backward()``.
        Return the first set's per-net losses, as :func:`losses` orders them.
        """
        loss_fn = self.sets[0].fit_loss
        relu = self.sets[0].activation == "relu"
        zs, first_losses, all_losses = [], [], []
        with torch.no_grad():
            for bi, (w1, _, w2, _) in enumerate(self._weights):
                b1, b2 = self._bias_views[bi]
                h = torch.bmm(self._x[bi], w1, out=self._h[bi]).add_(b1)
                if relu:
                    h.relu_()
                else:
                    h.tanh_()
                zs.append(torch.bmm(h, w2).add_(b2).requires_grad_(True))
        t_flat = self._flat_targets(targets)
        with torch.enable_grad():
            # elementwise up to the per-net sums: once over all batches' rows, end to end
            preds = [z.gather(2, a).reshape(-1) for z, a in zip(zs, self._actions, strict=True)]
            rows = (self._w_flat * loss_fn(torch.cat(preds), t_flat)).split(self._sizes)
            for bi, b in enumerate(self.batches):
                per = rows[bi].view(self._w[bi].shape).sum(dim=1) / self._count[bi]
                all_losses.append(per)
                first_losses.append(per[: b.states.shape[0]])
            grads = torch.autograd.grad(torch.cat(all_losses).sum(), zs)
        with torch.no_grad():
            for bi, gz in enumerate(grads):
                h, gh = self._h[bi], self._gh[bi]
                w2 = self._weights[bi][2]
                g_w1, g_b1, g_w2, g_b2 = self._grad_views()[bi]
                g_b2.add_(gz.sum(1))
                g_w2.add_(torch.bmm(h.transpose(1, 2), gz))
                torch.bmm(gz, w2.transpose(1, 2), out=gh)
                if relu:
                    torch.ops.aten.threshold_backward.grad_input(gh, h, 0, grad_input=gh)
                else:
                    torch.ops.aten.tanh_backward.grad_input(gh, h, grad_input=gh)
                g_b1.add_(gh.sum(1))
                g_w1.add_(torch.bmm(self._xt[bi], gh))
        return torch.cat(first_losses).detach()


def _params(nets: QNets) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    return nets.w1, nets.b1, nets.w2, nets.b2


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
