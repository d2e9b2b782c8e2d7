"""The packed fit's hand-written gradient and the targets' row-wise evaluation: bit for bit.

:class:`ltlsynth.synth.packing.PackedFit` and :meth:`Trainer.target_plan` are speed-ups
that must not change a single float of the training (``benchmarks/lcnfq_speed.py`` checks
whole runs); these tests check the pieces against autograd and the dense evaluation on
random products, nets and settings.
"""

from __future__ import annotations

import copy
import dataclasses

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from test_lcnfq import FAST, _collected, fg_t, reach_avoid

from ltlsynth.synth import packing
from ltlsynth.synth.lcnfq import LcnfqConfig, Trainer
from ltlsynth.synth.qnets import QNets
from ltlsynth.synth.rprop import FlatRprop

SETTINGS = st.fixed_dictionaries(
    {
        "value_map": st.sampled_from(["identity", "log"]),
        "activation": st.sampled_from(["tanh", "relu"]),
        "fit_clip": st.sampled_from([None, 0.5]),
        "fit_space": st.sampled_from(["relative", "log", "floor"]),
        "zero_init": st.booleans(),
    }
)


def _trainer(seed: int, jumps: bool, extra: dict[str, object]) -> Trainer:
    p, e = _collected(fg_t() if jumps else reach_avoid(), seed)
    cfg = LcnfqConfig(**{**FAST.to_dict(), **extra, "seed": seed % 997})
    tr = Trainer(p, cfg)
    tr.experience = e
    if not cfg.zero_init:
        return tr
    with torch.no_grad():  # zero output weights would give zero hidden-layer gradients
        tr.nets.w2.uniform_(-0.5, 0.5, generator=torch.Generator().manual_seed(seed))
    return tr


def _same(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Equal bit for bit: the same dtype, shape and bytes (so -0.0 differs from 0.0)."""
    return (
        a.dtype == b.dtype
        and a.shape == b.shape
        and a.contiguous().view(torch.uint8).tolist() == b.contiguous().view(torch.uint8).tolist()
    )


def _autograd_grads(
    nets: QNets, pats: packing.PackedPatterns, targets: list[torch.Tensor]
) -> tuple[torch.Tensor, list[torch.Tensor]]:
    opt = FlatRprop(nets.parameters())
    opt.zero_grad()
    per = packing.losses(nets, pats.batches, targets)
    per.sum().backward()
    return per.detach(), [p.grad.clone() for p in nets.parameters()]  # type: ignore[union-attr]


def _packed_grads(
    sets: list[QNets], pats: packing.PackedPatterns, targets: list[torch.Tensor]
) -> tuple[torch.Tensor, list[list[torch.Tensor]]]:
    kernel = packing.PackedFit(pats, sets)
    opt = FlatRprop([kernel.param])
    opt.zero_grad()
    per = kernel.epoch(targets)
    assert kernel.param.grad is not None
    return per, kernel.unpacked(kernel.param.grad)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), jumps=st.booleans(), extra=SETTINGS)
def test_packed_fit_gradient_is_autograds_bit_for_bit(
    seed: int, jumps: bool, extra: dict[str, object]
) -> None:
    """The hand-written backward gives autograd's losses and gradients, every bit.

    Would catch an op of the backward in another order or form than autograd's (a fused
    multiply-add, a bias summed another way), a slot/state mix-up, or a dropped padding row.
    """
    tr = _trainer(seed, jumps, extra)
    cf = tr.counterfactual_set()
    pats = packing.pack(cf, tr.nets, tr.device)
    if not pats.batches:
        return
    flat = tr.targets(cf)
    targets = [flat[b.target_index] for b in pats.batches]
    ref_loss, ref_grads = _autograd_grads(copy.deepcopy(tr.nets), pats, targets)
    loss, (grads,) = _packed_grads([copy.deepcopy(tr.nets)], pats, targets)
    assert _same(loss, ref_loss)
    for g, r in zip(grads, ref_grads, strict=True):
        assert _same(g, r)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), jumps=st.booleans(), extra=SETTINGS)
def test_stacked_sets_fit_as_if_alone(seed: int, jumps: bool, extra: dict[str, object]) -> None:
    """Two sets of nets in one stacked pass get each the gradient of a pass of its own.

    Would catch the twin nets' rows, targets or gradients crossing over into the first
    set's (or a batched matmul whose per-element result depends on the batch size).
    """
    tr = _trainer(seed, jumps, extra)
    twin = copy.deepcopy(tr.nets)
    with torch.no_grad():
        for p in twin.parameters():
            p.uniform_(-0.7, 0.7, generator=torch.Generator().manual_seed(seed + 1))
    cf = tr.counterfactual_set()
    pats = packing.pack(cf, tr.nets, tr.device)
    if not pats.batches:
        return
    flat = tr.targets(cf)
    targets = [flat[b.target_index] for b in pats.batches]
    alone = [_packed_grads([copy.deepcopy(n)], pats, targets) for n in (tr.nets, twin)]
    loss, grads = _packed_grads([copy.deepcopy(tr.nets), copy.deepcopy(twin)], pats, targets)
    assert _same(loss, alone[0][0])
    for j in range(2):
        for g, r in zip(grads[j], alone[j][1][0], strict=True):
            assert _same(g, r)


def test_packed_fit_rprop_epochs_keep_the_autograd_weights() -> None:
    """Many Rprop epochs on the hand-written gradient end on autograd's weights, every bit.

    Would catch a gradient left over between epochs (a buffer not overwritten), grads
    written where the optimiser does not read them, or packed weights stored back into the
    wrong nets.
    """
    tr = _trainer(11, True, {"value_map": "log", "zero_init": True})
    cf = tr.counterfactual_set()
    pats = packing.pack(cf, tr.nets, tr.device)
    flat = tr.targets(cf)
    targets = [flat[b.target_index] for b in pats.batches]
    a, b = copy.deepcopy(tr.nets), copy.deepcopy(tr.nets)
    kernel = packing.PackedFit(pats, [b])
    opt_a, opt_b = FlatRprop(a.parameters()), FlatRprop([kernel.param])
    for _ in range(25):
        opt_a.zero_grad()
        packing.losses(a, pats.batches, targets).sum().backward()
        opt_a.step()
        opt_b.zero_grad()
        kernel.epoch(targets)
        opt_b.step()
    kernel.store()
    start = tr.nets.parameters()
    moved = any(not torch.equal(p, q) for p, q in zip(a.parameters(), start, strict=True))
    assert moved
    for p, q in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert _same(p, q)


def test_packed_fit_refuses_sets_of_different_nets() -> None:
    """Stacking needs one architecture and one loss; anything else is refused, not mixed."""
    tr = _trainer(0, False, {})
    pats = packing.pack(tr.counterfactual_set(), tr.nets, tr.device)
    other = QNets(tr.nets.num_q, 2, tr.nets.num_actions, tr.nets.hidden + 1)
    with pytest.raises(ValueError, match="differ"):
        packing.PackedFit(pats, [tr.nets, other])
    with pytest.raises(ValueError, match="at least one"):
        packing.PackedFit(pats, [])


def test_targets_row_wise_on_a_larger_set_with_single_row_nets() -> None:
    """Row-wise targets on a set large enough for BLAS, a net read by a single row included.

    A single row is evaluated as two copies of it (BLAS multiplies one row by its
    matrix-vector kernel, whose floats can differ: measured for 64 x 64 layers); would catch
    that padding leaking into the values or the row's value landing in the wrong place.
    """
    tr = _trainer(5, True, {"hidden": 64})
    cf = tr.counterfactual_set()
    plan = tr.target_plan(cf)
    assert plan.rows_s2.groups is not None
    # make one net the target of exactly one row: point every other row's q' elsewhere
    q2 = cf.q2.copy()
    live = q2 >= 0
    q2[live] = 0
    q2[0, 0] = 1
    tr2 = copy.copy(tr)
    cf2 = dataclasses.replace(cf, q2=q2, done=q2 < 0)
    tr2.counterfactual_set = lambda: cf2  # type: ignore[method-assign]
    plan2 = tr2.target_plan(cf2)
    assert plan2.rows_s2.groups is not None
    one = plan2.rows_s2.groups[1]
    assert one is not None and one.idx.shape[0] == 1
    assert _same(tr2.targets(cf2, plan2), _dense_targets(tr2))


def _dense_targets(tr: Trainer) -> torch.Tensor:
    """The targets as the dense evaluation gives them: every net on every row."""
    cf = tr.counterfactual_set()
    f32, n = torch.float32, cf.s.shape[0]
    with torch.no_grad():
        v2 = tr._max_valid_all(torch.as_tensor(cf.s2, dtype=f32), tr._support(cf.s2))
        q2 = torch.as_tensor(cf.q2)
        nxt = v2[q2.clamp(min=0), torch.arange(n)[None, :]]
        done = torch.as_tensor(cf.done)
        r = torch.as_tensor(cf.r, dtype=f32)
        out = [(r + tr.config.gamma * torch.where(done, 0.0, nxt)).clamp(tr.v_lo, tr.v_hi)]
        if cf.jump_q.shape[0]:
            vis = torch.as_tensor(cf.visited, dtype=f32)
            vv = tr._max_valid_all(vis, tr._support(cf.visited))
            jq2 = torch.as_tensor(cf.jump_q2)
            jn = torch.where((jq2 >= 0)[:, None], vv[jq2.clamp(min=0)], 0.0)
            jt = torch.as_tensor(cf.jump_r, dtype=f32) + tr.config.gamma * jn
            out.append(jt.clamp(tr.v_lo, tr.v_hi))
    return torch.cat([o.reshape(-1) for o in out])


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    jumps=st.booleans(),
    twin=st.booleans(),
    support=st.booleans(),
    extra=SETTINGS,
)
def test_targets_on_the_needed_rows_equal_the_dense_targets(
    seed: int, jumps: bool, twin: bool, support: bool, extra: dict[str, object]
) -> None:
    """Each net evaluated on only the rows that bootstrap from it: the same targets, every bit.

    Would catch a row left out that some target reads, a net read on another net's rows,
    the twin's clipped double-Q or the support mask applied to the wrong rows.
    """
    more = {"twin": twin, "support_max": support, "explore_counts": 0.5 if support else None}
    tr = _trainer(seed, jumps, {**extra, **more})
    with torch.no_grad():
        for n in (tr.nets, tr.twin):
            if n is not None:
                n.b2.add_(torch.rand(n.b2.shape, generator=torch.Generator().manual_seed(seed)))
    cf = tr.counterfactual_set()
    plan = tr.target_plan(cf)
    n, h = cf.s.shape[0], tr.nets.hidden
    small = n * 2 * h < 400 or n * h * tr.nets.num_actions < 400
    assert (plan.rows_s2.groups is None) == small  # row-wise wherever the dense pass uses BLAS
    assert _same(tr.targets(cf, plan), _dense_targets(tr))
    # the plan is reusable across sweeps: the nets move, the plan's rows do not
    with torch.no_grad():
        tr.nets.w1.mul_(1.5)
    assert _same(tr.targets(cf, plan), _dense_targets(tr))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 300),
    num_q=st.integers(1, 9),
    hidden=st.sampled_from([3, 16, 64]),
    used=st.integers(1, 4),
    activation=st.sampled_from(["tanh", "relu"]),
    value_map=st.sampled_from(["identity", "log"]),
)
def test_forward_grouped_is_forward_bit_for_bit(
    seed: int, n: int, num_q: int, hidden: int, used: int, activation: str, value_map: str
) -> None:
    """Each net on only its own rows gives the dense forward's values, every bit.

    Would catch a row given another net's values (or a single row's padding leaking), or a
    small batch leaving the dense path while torch's batched matmul uses its own loop there
    (measured: other floats).
    """
    g = torch.Generator().manual_seed(seed)
    nets = QNets(num_q, 2, 5, hidden, activation=activation, value_map=value_map, generator=g)
    with torch.no_grad():
        nets.w2.mul_(3.0)
    s = torch.rand((n, 2), generator=g) * 4 - 2
    states = torch.randperm(num_q, generator=g)[: min(used, num_q)]
    q = states[torch.randint(0, states.numel(), (n,), generator=g)]
    with torch.inference_mode():
        assert _same(nets.forward_grouped(s, q), nets.forward(s, q))
