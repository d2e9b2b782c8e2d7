"""The batched per-automaton-state Q-networks."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.synth.qnets import QNets


def make(seed: int = 0, **kw: object) -> QNets:
    args: dict[str, object] = {"hidden": 8, "generator": torch.Generator().manual_seed(seed)}
    args.update(kw)
    return QNets(3, 2, 4, **args)  # type: ignore[arg-type]


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    qs=st.lists(st.integers(0, 2), min_size=1, max_size=20),
    activation=st.sampled_from(["tanh", "relu"]),
)
def test_mixed_batch_equals_per_state_nets(seed: int, qs: list[int], activation: str) -> None:
    """One gathered batched pass == evaluating each B_q on its own rows."""
    nets = make(seed, activation=activation)
    rng = np.random.default_rng(seed)
    s = torch.as_tensor(rng.normal(size=(len(qs), 2)), dtype=torch.float32)
    q = torch.as_tensor(qs)
    mixed = nets(s, q)
    assert mixed.shape == (len(qs), 4)
    for k in range(3):
        rows = q == k
        if rows.any():
            torch.testing.assert_close(mixed[rows], nets.forward_one(s[rows], k))


def test_input_box_maps_to_unit_cube() -> None:
    nets = make(low=np.array([0.0, -10.0]), high=np.array([100.0, 10.0]))
    x = nets.normalise(torch.tensor([[0.0, -10.0], [100.0, 10.0], [50.0, 0.0]]))
    torch.testing.assert_close(x, torch.tensor([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]]))
    lo, hi = nets.input_box()
    np.testing.assert_allclose(lo, [0.0, -10.0], atol=1e-5)
    np.testing.assert_allclose(hi, [100.0, 10.0], atol=1e-4)


def test_init_is_seeded() -> None:
    a, b, c = make(1), make(1), make(2)
    assert all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters(), strict=True))
    assert not torch.equal(a.w1, c.w1)


def test_nets_are_independent() -> None:
    """A gradient of B_0's output touches only B_0's slice of the weights."""
    nets = make()
    out = nets.forward_one(torch.ones(5, 2), 0).sum()
    out.backward()
    assert nets.w1.grad is not None
    assert nets.w1.grad[1:].abs().sum() == 0 and nets.w1.grad[0].abs().sum() > 0


def test_bad_architecture_is_refused() -> None:
    with pytest.raises(ValueError, match="activation"):
        make(activation="sigmoid")
    with pytest.raises(ValueError):
        QNets(0, 2, 4)
