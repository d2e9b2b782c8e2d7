"""Idle rows (the env's "stay" read at every seen state) and the survival factorisation."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.envs.maps import Dynamics, MapEnv, load_map
from ltlsynth.synth import packing
from ltlsynth.synth.experience import (
    ExperienceSet,
    collect_episodes,
    counterfactual,
    with_idle_rows,
)
from ltlsynth.synth.lcnfq import LcnfqConfig, Trainer
from ltlsynth.synth.qnets import QNets
from tests.test_lcnfq import FAST, Bridge, bridge_product, fg_t, reach_avoid

MAPS = Path(__file__).resolve().parents[1] / "specs" / "maps"


class IdleBridge(Bridge):
    """The bridge, declaring its "stay" (action 2, which never moves) as the idle action."""

    idle_action = 2


def _collected(seed: int, jumps: bool = False) -> tuple[object, ExperienceSet]:
    from ltlsynth.product import Product, RewardConfig

    p = Product(IdleBridge(), fg_t() if jumps else reach_avoid(), reward=RewardConfig())
    e = ExperienceSet(2)
    collect_episodes(
        p, e, episodes=6, length=8, epsilon=1.0, values=None, rng=np.random.default_rng(seed)
    )
    return p, e


# ---------------------------------------------------------------------- idle rows
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), stride=st.integers(1, 4), jumps=st.booleans())
def test_idle_rows_add_a_stay_at_every_strided_env_state(
    seed: int, stride: int, jumps: bool
) -> None:
    """E is kept as it is; the new rows are (s, idle, s) from every stride-th env row, q = -1."""
    p, e = _collected(seed, jumps)
    n_env = p.num_env_actions  # type: ignore[attr-defined]
    out = with_idle_rows(e, 2, n_env, stride)
    n = len(e)
    for name in ("s", "q", "a", "s2", "q2", "r", "done"):
        np.testing.assert_array_equal(getattr(out, name)[:n], getattr(e, name))
    src = np.flatnonzero(e.a < n_env)[::stride]
    assert len(out) == n + src.size
    np.testing.assert_array_equal(out.s[n:], e.s[src])
    np.testing.assert_array_equal(out.s2[n:], e.s[src])
    assert (out.a[n:] == 2).all() and (out.q[n:] == -1).all()


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_an_idle_row_moves_the_automaton_on_the_states_own_letter(seed: int) -> None:
    """From every automaton state, an idle row goes to delta(q, L(s)) with its own reward."""
    p, e = _collected(seed)
    n_env = p.num_env_actions  # type: ignore[attr-defined]
    order = p.backward_order()  # type: ignore[attr-defined]
    cf = counterfactual(p, with_idle_rows(e, 2, n_env), order)
    base = counterfactual(p, e, order)
    extra = slice(base.s.shape[0], None)
    v = p.labels_to_valuation(p.env.labels_batch(cf.s[extra]))  # type: ignore[attr-defined]
    for k, q in enumerate(order):
        d = p.delta[q, v]  # type: ignore[attr-defined]
        want = np.where((d >= 0) & ~p.dead[np.maximum(d, 0)], d, -1)  # type: ignore[attr-defined]
        assert (cf.q2[k, extra] == want).all()
        hit = (p.marks[q, v] != 0) & (want >= 0)  # type: ignore[attr-defined]
        assert ((cf.r[k, extra] > 0) == hit).all()


def test_the_trainer_reads_idle_rows_only_where_the_env_declares_an_idle_action() -> None:
    from ltlsynth.product import Product, RewardConfig

    plain = Trainer(bridge_product(), FAST)
    idle = Trainer(
        Product(IdleBridge(), reach_avoid(), reward=RewardConfig()), FAST.replace(idle_rows=True)
    )
    off = Trainer(Product(IdleBridge(), reach_avoid(), reward=RewardConfig()), FAST)
    _, e = _collected(5)
    for t in (plain, idle, off):
        t.experience = e
    n_env = int((e.a < 3).sum())
    assert plain.counterfactual_set().s.shape[0] == n_env
    assert off.counterfactual_set().s.shape[0] == n_env
    assert idle.counterfactual_set().s.shape[0] == 2 * n_env


def test_a_map_declares_its_stay_idle_only_when_the_jitter_is_small() -> None:
    env = load_map(MAPS / "mars-melas.toml")
    assert env.idle_action == env.actions.index("stay")
    spec = env.spec
    wide = dataclasses.replace(spec.dynamics, stay_radius=0.5)  # a quarter of a 2 km move
    assert MapEnv(dataclasses.replace(spec, dynamics=wide)).idle_action is None
    moves = Dynamics(actions=(("left", (-1.0, 0.0)), ("right", (1.0, 0.0))))
    assert MapEnv(dataclasses.replace(spec, dynamics=moves)).idle_action is None


# ---------------------------------------------------------------------- survival
def _nets(seed: int, value_map: str = "log", num_q: int = 3, zero: bool = False) -> QNets:
    return QNets(
        num_q,
        2,
        4,
        8,
        generator=torch.Generator().manual_seed(seed),
        value_map=value_map,
        value_offset=0.01,
        survival=True,
        zero_output=zero,
    )


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    value_map=st.sampled_from(["identity", "log"]),
    qs=st.lists(st.integers(0, 2), min_size=1, max_size=12),
)
def test_survival_value_is_the_alive_probability_times_the_alive_value(
    seed: int, value_map: str, qs: list[int]
) -> None:
    """forward == P(alive) * Q_alive from the raw outputs, on every path (dense, per net)."""
    nets = _nets(seed, value_map)
    s = torch.as_tensor(np.random.default_rng(seed).normal(size=(len(qs), 2)), dtype=torch.float32)
    q = torch.as_tensor(qs)
    raw = nets.raw_head(nets.normalise(s)[None].expand(3, -1, -1))  # [Q, N, 2A]
    raw = raw[q, torch.arange(len(qs))]
    z, logit = raw[:, :4], raw[:, 4:]
    alive_value = (z.exp() - 0.01).clamp(min=0) if value_map == "log" else z
    want = torch.sigmoid(-logit) * alive_value
    torch.testing.assert_close(nets(s, q), want, rtol=1e-4, atol=1e-5)
    for k in set(qs):
        rows = q == k
        got = nets.to_value(nets.forward_one(s[rows], k))
        torch.testing.assert_close(got, want[rows], rtol=1e-4, atol=1e-5)


def test_survival_nets_start_at_value_zero() -> None:
    nets = _nets(1, zero=True)
    v = nets(torch.randn(6, 2), torch.tensor([0, 1, 2, 0, 1, 2]))
    torch.testing.assert_close(v, torch.zeros_like(v), atol=1e-6, rtol=0)


def test_dead_rows_train_the_death_logit_and_leave_the_value_alone() -> None:
    """The value output gets no gradient from a dead row; the logit is pushed toward death."""
    from tests.test_lcnfq import _collected as collected

    p, e = collected(reach_avoid(), 11)
    tr = Trainer(p, FAST.replace(survival=True, value_map="log", zero_init=False))
    tr.experience = e
    cf = tr.counterfactual_set()
    pats = packing.pack(cf, tr.nets, tr.device)
    flat = tr.targets(cf)
    dead_flat = tr.dead_flags(cf)
    assert bool(dead_flat.any()) and not bool(dead_flat.all())
    targets = [flat[b.target_index] for b in pats.batches]
    for which in (True, False):  # only dead rows, then only live rows
        dead = [dead_flat[b.target_index] for b in pats.batches]
        batches = [
            dataclasses.replace(b, w=b.w * (d == which).float())
            for b, d in zip(pats.batches, dead, strict=True)
        ]
        tr.nets.zero_grad()
        packing.losses(tr.nets, batches, targets, dead).sum().backward()
        grad = tr.nets.w2.grad
        assert grad is not None
        a = tr.nets.num_actions
        value_grad, logit_grad = grad[..., :a].abs().sum(), grad[..., a:].abs().sum()
        assert logit_grad > 0
        assert (value_grad == 0) == which


def test_survival_losses_refuse_missing_dead_flags() -> None:
    nets = _nets(0)
    b = packing.PackedBatch(
        x=torch.zeros(1, 2, 2),
        states=torch.tensor([0]),
        actions=torch.zeros(1, 2, 1, dtype=torch.long),
        target_index=torch.zeros(1, 2, dtype=torch.long),
        w=torch.ones(1, 2),
        count=torch.tensor([2.0]),
    )
    with pytest.raises(ValueError, match="dead"):
        packing.losses(nets, [b], [torch.zeros(1, 2)])


def test_survival_needs_the_counterfactual_fit() -> None:
    from ltlsynth.errors import LtlsynthError

    with pytest.raises(LtlsynthError, match="survival"):
        LcnfqConfig(survival=True, fit="projection")


def test_a_survival_policy_file_round_trips(tmp_path: Path) -> None:
    from ltlsynth.policyfile import load_policy, save_policy
    from ltlsynth.synth.policy import policy_from_nets

    p = bridge_product()
    nets = QNets(
        p.num_q, 2, p.num_actions, 8, generator=torch.Generator().manual_seed(3), survival=True
    )
    pol = policy_from_nets(nets, p, config={}, history=[], summary={}, seed=0)
    path = tmp_path / "p.pt"
    save_policy(pol, path)
    back = load_policy(path)
    s = torch.rand(5, 2) * 3
    q = torch.tensor([0, 1, 0, 1, 0])
    assert back.nets.survival  # type: ignore[union-attr]
    torch.testing.assert_close(back.nets(s, q), nets(s, q))


def test_a_policy_file_whose_survival_weights_have_the_wrong_width_is_refused(
    tmp_path: Path,
) -> None:
    from ltlsynth.errors import PolicyError
    from ltlsynth.policyfile import load_policy, save_policy
    from ltlsynth.synth.policy import policy_from_nets

    p = bridge_product()
    nets = QNets(p.num_q, 2, p.num_actions, 8, generator=torch.Generator().manual_seed(3))
    pol = policy_from_nets(nets, p, config={}, history=[], summary={}, seed=0)
    d = pol.to_dict()
    d["architecture"]["survival"] = True  # claims two outputs per action, has one
    path = tmp_path / "p.pt"
    torch.save(d, path)
    with pytest.raises(PolicyError):
        load_policy(path)
    save_policy(pol, tmp_path / "ok.pt")  # the honest file still loads
    load_policy(tmp_path / "ok.pt")


# ---------------------------------------------------------------------- the spec options
SPECS = Path(__file__).resolve().parents[1] / "specs"


#: The options a bundled spec may set (docs/lcnfq.md, "What a spec sets"): the task's facts
#: (the horizon H, the threshold), the run's seed, the experiment's sample budget, and the
#: one learner option left, the exploration episode length.
SPEC_OPTIONS = {"seed", "horizon", "threshold", "samples", "episode_length"}


def test_no_bundled_spec_sets_a_learner_option_and_the_options_still_reach_the_engine() -> None:
    """No bundled spec sets a learner option beyond :data:`SPEC_OPTIONS` (one default for
    every task: mars_exp2 no longer sets clipped_double_q and idle_rows); a spec that sets
    them still reaches the engine.  Breaks if a bundled spec carries a fit option again, or
    the two options stop reaching :class:`LcnfqConfig`."""
    from ltlsynth.pipeline import lcnfq_config
    from ltlsynth.spec import load_spec, parse_spec

    assert not LcnfqConfig().twin and not LcnfqConfig().idle_rows
    for path in sorted(SPECS.glob("*.ltl")):
        spec = load_spec(path)
        assert set(spec.options.non_default()) <= SPEC_OPTIONS, path.name
        cfg = lcnfq_config(spec)
        assert not cfg.twin and not cfg.idle_rows
    text = (
        "env mars-coprates\noption clipped_double_q = true\noption idle_rows = true\n"
        "formula F target\n"
    )
    cfg = lcnfq_config(parse_spec(text))
    assert cfg.twin and cfg.idle_rows
    assert not lcnfq_config(parse_spec(text), twin=False).twin


def test_an_inline_region_keeps_the_maps_idle_action() -> None:
    """A spec that binds an AP to a region wraps the env; the wrapper keeps "stay" idle."""
    from ltlsynth.spec import WithRegions, parse_spec

    text = "env mars-melas\nap g = disc(214, 158, 5)\nformula F g\n"
    env = parse_spec(text).product().env
    assert isinstance(env, WithRegions)  # the case under test: a wrapped map
    assert env.idle_action == env.actions.index("stay")


@pytest.mark.parametrize("twin", [False, True])
def test_survival_nets_learn_the_bridge(twin: bool) -> None:
    """The survival fit (autograd path, with and without the twin) reaches the optimum 0.729."""
    from ltlsynth.synth.experience import mask_table
    from ltlsynth.synth.lcnfq import make_greedy, rollout, train

    p = bridge_product()
    cfg = FAST.replace(value_map="log", survival=True, twin=twin)
    res = train(p, cfg)
    assert res.nets.survival
    out = rollout(p, make_greedy(res.nets, mask_table(p)), 4000, 12, np.random.default_rng(99))
    assert out.success_rate == pytest.approx(0.729, abs=0.04)
