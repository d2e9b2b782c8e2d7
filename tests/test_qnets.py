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


@settings(max_examples=40, deadline=None)
@given(
    v=st.lists(st.floats(0.0, 1e3), min_size=1, max_size=20),
    c=st.floats(1e-4, 10.0),
)
def test_log_value_map_round_trips(v: list[float], c: float) -> None:
    nets = make(value_map="log", value_offset=c)
    t = torch.tensor(v, dtype=torch.float64)
    torch.testing.assert_close(nets.to_value(nets.to_score(t)), t, rtol=1e-9, atol=1e-9 * c)
    ident = make()
    assert torch.equal(ident.to_value(t), t) and torch.equal(ident.to_score(t), t)


@pytest.mark.parametrize("value_map", ["identity", "log"])
def test_zero_output_starts_every_value_at_zero(value_map: str) -> None:
    nets = make(zero_output=True, value_map=value_map, value_offset=0.05)
    s = torch.randn(7, 2, generator=torch.Generator().manual_seed(1))
    q = torch.tensor([0, 1, 2, 0, 1, 2, 0])
    torch.testing.assert_close(nets(s, q), torch.zeros(7, 4), atol=1e-6, rtol=0.0)


def test_log_fit_error_is_minimised_at_the_mean_target() -> None:
    """The log map's relative-error fit seeks the arithmetic mean of noisy targets.

    A squared error on ``log(target + c)`` would settle at the geometric mean, which for a
    risky move (often 0, sometimes 4) is far below its expected value 1.
    """
    c = 0.01
    nets = make(value_map="log", value_offset=c)
    targets = torch.tensor([0.0, 0.0, 0.0, 4.0])
    z = torch.zeros((), requires_grad=True)
    opt = torch.optim.Rprop([z], lr=0.01)
    for _ in range(300):
        opt.zero_grad()
        (nets.fit_error(z.expand(4), targets) ** 2).mean().backward()
        opt.step()
    assert float(nets.to_value(z.detach())) == pytest.approx(1.0, rel=1e-2)
    geometric = float(torch.exp(torch.log(targets + c).mean()) - c)
    assert abs(geometric - 1.0) > 0.5


def test_bad_value_map_is_refused() -> None:
    with pytest.raises(ValueError, match="value_map"):
        make(value_map="sqrt")
    with pytest.raises(ValueError, match="value_offset"):
        make(value_map="log", value_offset=0.0)
