"""FlatRprop performs torch.optim.Rprop's update bit for bit (the fit's weights depend on it)."""

from __future__ import annotations

from collections.abc import Sequence

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.synth.rprop import FlatRprop


def _problem(seed: int, shapes: list[tuple[int, ...]]) -> tuple[list[torch.Tensor], torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    params = [torch.randn(s, generator=g) for s in shapes]
    target = torch.randn(7, generator=g)
    return params, target


def _loss(params: Sequence[torch.Tensor], target: torch.Tensor, zero_first: bool) -> torch.Tensor:
    # a non-convex loss whose gradient changes sign often, so every Rprop branch is taken;
    # with zero_first the first parameter gets an exactly zero gradient (the "sign 0" branch)
    total = torch.zeros(())
    for i, p in enumerate(params):
        if zero_first and i == 0:
            total = total + 0.0 * p.sum()
            continue
        flat = p.reshape(-1)
        k = min(flat.numel(), target.numel())
        total = total + (torch.sin(3.0 * flat[:k]) - target[:k]).pow(2).sum()
        total = total + 0.1 * flat.pow(4).sum()
    return total


def _bits(t: torch.Tensor) -> list[int]:
    return t.detach().contiguous().view(torch.int32).reshape(-1).tolist()


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    shapes=st.lists(
        st.lists(st.integers(1, 5), min_size=1, max_size=3).map(tuple), min_size=1, max_size=4
    ),
    lr=st.sampled_from([1e-3, 0.01, 0.1, 1.0, 40.0]),
    steps=st.integers(1, 25),
    zero_first=st.booleans(),
)
def test_flat_rprop_equals_torch_rprop_bit_for_bit(
    seed: int, shapes: list[tuple[int, ...]], lr: float, steps: int, zero_first: bool
) -> None:
    """Catches any reordering or rewriting of Rprop's ops that changes one float."""
    init, target = _problem(seed, shapes)
    ref = [torch.nn.Parameter(p.clone()) for p in init]
    mine = [torch.nn.Parameter(p.clone()) for p in init]
    opt_ref = torch.optim.Rprop(ref, lr=lr)
    opt_mine = FlatRprop(mine, lr=lr)
    for _ in range(steps):
        opt_ref.zero_grad(set_to_none=False)
        _loss(ref, target, zero_first).backward()
        opt_ref.step()
        opt_mine.zero_grad()
        _loss(mine, target, zero_first).backward()
        opt_mine.step()
    for a, b in zip(ref, mine, strict=True):
        assert _bits(a) == _bits(b)
    steps_ref = torch.cat([opt_ref.state[p]["step_size"].reshape(-1) for p in ref])
    assert _bits(steps_ref) == _bits(opt_mine.step_size)


def test_flat_rprop_keeps_grads_as_views_of_its_buffer() -> None:
    """Catches autograd replacing a param's grad (the step would then read stale zeros)."""
    p = torch.nn.Parameter(torch.tensor([1.0, -2.0]))
    q = torch.nn.Parameter(torch.tensor([[0.5]]))
    opt = FlatRprop([p, q], lr=0.1)
    for _ in range(3):
        opt.zero_grad()
        (p.pow(2).sum() + 3.0 * q.sum()).backward()
        assert opt.grad.tolist() == pytest.approx([2 * p[0].item(), 2 * p[1].item(), 3.0])
        opt.step()
    # three steps with unchanged gradient signs: steps 0.1, 0.12, 0.144 against the gradient
    assert q.item() == pytest.approx(0.5 - (0.1 + 0.12 + 0.144))


def test_flat_rprop_takes_back_a_replaced_grad() -> None:
    """Catches a step that ignores a grad someone set to a new tensor (or to None)."""
    p = torch.nn.Parameter(torch.tensor([1.0]))
    opt = FlatRprop([p], lr=0.5)
    p.grad = torch.tensor([-4.0])
    opt.step()
    assert p.item() == pytest.approx(1.5)
    p.grad = None
    opt.zero_grad()
    assert p.grad is not None and p.grad.data_ptr() == opt.grad.data_ptr()


def test_flat_rprop_refuses_bad_settings() -> None:
    """Catches silently accepting etas that are not Rprop's (shrink < 1 < grow)."""
    p = torch.nn.Parameter(torch.zeros(2))
    with pytest.raises(ValueError):
        FlatRprop([p], etas=(1.2, 0.5))
    with pytest.raises(ValueError):
        FlatRprop([])
    with pytest.raises(ValueError):
        FlatRprop([p, torch.nn.Parameter(torch.zeros(1, dtype=torch.float64))])
