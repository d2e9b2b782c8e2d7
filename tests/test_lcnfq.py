"""LCNFQ engine tests: experience projections, exploration masks, determinism, optimality."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.envs.base import LabelledEnv
from ltlsynth.errors import LtlsynthError
from ltlsynth.product import Product, RewardConfig
from ltlsynth.synth import packing
from ltlsynth.synth.experience import (
    ExperienceSet,
    VisitCounts,
    collect_episodes,
    count_guided_actions,
    mask_table,
    random_valid_actions,
)
from ltlsynth.synth.lcnfq import LcnfqConfig, Trainer, rollout, train

# guards over aps (t, u): valuation v has bit0 = t, bit1 = u; guard bit v set iff v satisfies
NT_NU = 1 << 0b00
T_NU = 1 << 0b01


class Bridge(LabelledEnv):
    """x in {0..3} on a bridge; 'right' (+1) falls off (y = 1, unsafe) with probability 0.1.

    'dash' jumps straight to x = 3 but falls with probability 0.5; 'stay' is safe.  For
    ``F t & G !u`` (t: x >= 3) the optimal probability is 0.9^3 = 0.729 (walk, never dash).
    """

    state_dim = 2
    actions = ("right", "dash", "stay")
    label_names = ("t", "u")
    ref = "tests:bridge"

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.0, 0.0]), np.array([3.0, 1.0])

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.zeros((n, 2))

    def step_batch(self, s: np.ndarray, a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        s = s.copy()
        u = rng.random(len(a))
        on = s[:, 1] < 0.5
        walk = on & (a == 0) & (s[:, 0] < 3)
        dash = on & (a == 1) & (s[:, 0] < 3)
        s[walk, 0] += 1.0
        s[walk & (u < 0.1), 1] = 1.0
        s[dash, 0] = 3.0
        s[dash & (u < 0.5), 1] = 1.0
        return s

    def labels_batch(self, s: np.ndarray) -> np.ndarray:
        return np.stack([s[:, 0] >= 3, s[:, 1] >= 0.5], axis=1)


def reach_avoid() -> Automaton:
    """F t & G !u: q0 waits (no t, no u), q1 = reached t, stays while !u (marked)."""
    g_not_u = NT_NU | T_NU
    return Automaton(
        aps=("t", "u"),
        num_states=2,
        initial=(0,),
        edges=(Edge(0, NT_NU, 0), Edge(0, T_NU, 1), Edge(1, g_not_u, 1, frozenset({0}))),
        num_sets=1,
        accepting_part=frozenset({1}),
    )


def fg_t() -> Automaton:
    """F G (t & !u) as an LDBA: q0 loops on anything and may jump to q1 (t & !u forever)."""
    full = (1 << 4) - 1
    return Automaton(
        aps=("t", "u"),
        num_states=2,
        initial=(0,),
        edges=(Edge(0, full, 0), Edge(1, T_NU, 1, frozenset({0}))),
        num_sets=1,
        jumps=((0, 1),),
        accepting_part=frozenset({1}),
    )


def bridge_product(aut: Automaton | None = None) -> Product:
    return Product(Bridge(), aut or reach_avoid(), reward=RewardConfig())


FAST = LcnfqConfig(
    hidden=16,
    gamma=0.9,
    episodes=16,
    episode_length=12,
    cycles=12,
    epochs=40,
    sweeps=2,
    epsilon_decay=4,
    patience=12,
    test_runs=20,
    seed=3,
    # the paper's plain setting: identity values, plain epsilon-greedy, fresh Rprop per sweep
    value_map="identity",
    explore_hold=1.0,
    explore_uniform=0.0,
    rprop_carry=False,
    stop_after_perfect=None,
    # the fixed block of test runs every cycle (the sequential selection has its own tests)
    sequential=False,
)


# ---------------------------------------------------------------------- experience
def test_projection_partitions_experience() -> None:
    p = bridge_product()
    e = ExperienceSet(2)
    added = collect_episodes(
        p, e, episodes=8, length=10, epsilon=1.0, values=None, rng=np.random.default_rng(0)
    )
    assert added == len(e) > 0
    parts = e.projections(p.num_q)
    assert sorted(np.concatenate(parts).tolist()) == list(range(len(e)))
    for q, idx in enumerate(parts):
        assert (e.q[idx] == q).all()
    # transitions into the sink are exactly the ones marked done
    assert ((e.q2 < 0) == e.done).all()


def test_sample_budget_is_exact() -> None:
    p = bridge_product()
    e = ExperienceSet(2)
    added = collect_episodes(
        p,
        e,
        episodes=8,
        length=10,
        epsilon=1.0,
        values=None,
        rng=np.random.default_rng(0),
        max_new=13,
    )
    assert added == len(e) == 13


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hold=st.sampled_from([1.0, 3.0]))
def test_exploration_takes_jumps_only_where_offered(seed: int, hold: float) -> None:
    p = bridge_product(fg_t())
    e = ExperienceSet(2)
    collect_episodes(
        p,
        e,
        episodes=6,
        length=8,
        epsilon=1.0,
        values=None,
        rng=np.random.default_rng(seed),
        hold=hold,
    )
    mask = mask_table(p)
    assert mask[e.q, e.a].all()
    jumps = e.a >= p.num_env_actions
    assert (e.q[jumps] == 0).all()
    assert (e.q2[jumps] == 1).all()


@given(seed=st.integers(0, 2**32 - 1))
def test_random_valid_actions_respect_mask(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mask = rng.random((4, 6)) < 0.5
    mask[:, 0] = True
    q = rng.integers(0, 4, size=50)
    a = random_valid_actions(mask, q, rng)
    assert mask[q, a].all()


def test_visit_counts_count_cells_per_automaton_state() -> None:
    c = VisitCounts.grid(np.zeros(2), np.array([10.0, 10.0]), 2.0, num_q=2)
    assert c.shape == (5, 5)
    c.add(np.array([[1.0, 1.0], [1.5, 0.2], [3.0, 1.0], [-4.0, 99.0], [5.0, 5.0]]),
          np.array([0, 0, 1, 0, -1]))  # fmt: skip
    probe = np.array([[0.5, 0.5], [3.0, 1.0], [3.0, 1.0], [0.0, 9.9], [5.0, 5.0]])
    # same cell, other q, own q, clipped to the border cell, the sink is never counted
    assert c.of(probe, np.array([0, 0, 1, 0, 0])).tolist() == [2, 0, 1, 1, 0]
    assert int(c.counts.sum()) == 4
    with pytest.raises(ValueError, match="finite"):
        VisitCounts.grid(np.zeros(2), np.array([np.inf, 1.0]), 1.0, num_q=1)


@given(seed=st.integers(0, 2**32 - 1))
def test_count_guided_actions_head_to_the_least_visited_cell(seed: int) -> None:
    rng = np.random.default_rng(seed)
    c = VisitCounts.grid(np.zeros(1), np.array([10.0]), 1.0, num_q=2)
    # q0 has seen cells 4, 5, 6 three, two, one times; q1 cells 5 and 6 five times each
    s_seen = [4.5] * 3 + [5.5] * 2 + [6.5] + [5.5] * 5 + [6.5] * 5
    c.add(np.array(s_seen)[:, None], np.array([0] * 6 + [1] * 10))
    reach = np.array([[-1.0], [1.0], [0.0]])  # left, right, stay
    mask = np.ones((2, 4), dtype=bool)
    mask[1, 3] = False  # the one jump (q0 -> q1) is offered at q0 only
    jump_targets = np.array([[1], [-1]])
    s = np.full((6, 1), 5.5)
    q = np.array([0, 0, 0, 1, 1, 1])
    a = count_guided_actions(c, mask, s, q, reach, jump_targets, rng)
    # q0: left 3, right 1, stay 2, jump n(cell 5, q1) = 5; q1: left 0, right 5, stay 5
    assert a.tolist() == [1, 1, 1, 0, 0, 0]
    # ties are broken at random: with no counts at all every valid action is drawn
    empty = VisitCounts.grid(np.zeros(1), np.array([10.0]), 1.0, num_q=2)
    many = count_guided_actions(
        empty, mask, np.full((400, 1), 5.5), np.zeros(400, dtype=np.int64), reach, jump_targets, rng
    )
    assert set(many.tolist()) == {0, 1, 2, 3}
    assert mask[q, a].all()


def test_count_exploration_is_deterministic_and_off_by_default() -> None:
    assert LcnfqConfig().explore_counts is None
    with pytest.raises(LtlsynthError, match="explore_counts"):
        LcnfqConfig(explore_counts=0.0)
    p = bridge_product()
    runs = []
    for _ in range(2):
        e = ExperienceSet(2)
        c = VisitCounts.grid(*Bridge().bounds(), 1.0, p.num_q)
        collect_episodes(
            p, e, episodes=4, length=6, epsilon=1.0, values=None,
            rng=np.random.default_rng(1), counts=c, hold=2.0,
        )  # fmt: skip
        runs.append((e.a.copy(), c.counts.copy()))
        assert int(c.counts.sum()) == len(e)
    assert (runs[0][0] == runs[1][0]).all() and (runs[0][1] == runs[1][1]).all()


# ---------------------------------------------------------------------- the algorithm
def _weights(tr: Trainer) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in tr.best_nets.state_dict().items()}


def test_same_seed_same_weights() -> None:
    cfg = LcnfqConfig(**{**FAST.to_dict(), "cycles": 4})
    a = Trainer(bridge_product(), cfg)
    a.run()
    b = Trainer(bridge_product(), cfg)
    b.run()
    wa, wb = _weights(a), _weights(b)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert [r.value_s0 for r in a.history] == [r.value_s0 for r in b.history]
    c = Trainer(bridge_product(), LcnfqConfig(**{**cfg.to_dict(), "seed": cfg.seed + 1}))
    c.run()
    assert not all(torch.equal(wa[k], c.best_nets.state_dict()[k]) for k in wa)


def test_resume_from_snapshot_gives_the_same_result() -> None:
    cfg = LcnfqConfig(**{**FAST.to_dict(), "cycles": 5})
    full = Trainer(bridge_product(), cfg)
    full.run()
    part = Trainer(bridge_product(), cfg)
    part.step()
    part.step()
    snap = part.state_dict()
    resumed = Trainer(bridge_product(), cfg)
    resumed.load_state_dict(snap)
    resumed.run()
    wa, wb = _weights(full), _weights(resumed)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert [r.success_rate for r in full.history] == [r.success_rate for r in resumed.history]


def test_history_records_every_cycle() -> None:
    res = train(bridge_product(), LcnfqConfig(**{**FAST.to_dict(), "cycles": 3}))
    assert [r.cycle for r in res.history] == [0, 1, 2]
    samples = [r.samples for r in res.history]
    assert samples == sorted(samples) and samples[0] > 0
    assert all(0.0 <= r.success_rate <= 1.0 for r in res.history)
    assert res.stop_reason.startswith("cycle budget")


def test_bridge_reaches_the_optimal_probability() -> None:
    """Optimum 0.729 (walk); dashing gives 0.5.  Monte Carlo over 4000 runs, tolerance 0.04."""
    p = bridge_product()
    res = train(p, FAST)
    from ltlsynth.synth.lcnfq import make_greedy

    out = rollout(p, make_greedy(res.nets, mask_table(p)), 4000, 12, np.random.default_rng(99))
    assert out.success_rate == pytest.approx(0.729, abs=0.04)


def test_fg_policy_learns_to_jump() -> None:
    """F G (t & !u): walk to t, then jump; optimum 0.729 again."""
    p = bridge_product(fg_t())
    res = train(p, FAST)
    from ltlsynth.synth.lcnfq import make_greedy

    out = rollout(p, make_greedy(res.nets, mask_table(p)), 4000, 12, np.random.default_rng(5))
    assert out.success_rate == pytest.approx(0.729, abs=0.04)


def test_bad_options_are_refused() -> None:
    with pytest.raises(LtlsynthError, match="gamma"):
        LcnfqConfig(gamma=1.0)
    with pytest.raises(LtlsynthError, match="hidden"):
        LcnfqConfig(hidden=0)


# ---------------------------------------------------------------------- the exact tasks
def test_corridor_reaches_its_optimum() -> None:
    """Gambler's ruin: the bounded optimum (H = 40) within 0.05, 4000 Monte Carlo runs."""
    from ltlsynth.envs.registry import load_env
    from ltlsynth.synth.lcnfq import make_greedy

    env = load_env("corridor")
    horizon = 40
    optimum = env.bounded_value("F goal & G !hole", horizon)  # type: ignore[attr-defined]
    p = Product(env, reach_avoid(), {"t": "goal", "u": "hole"})
    config = LcnfqConfig(
        hidden=16,
        gamma=0.95,
        epochs=40,
        patience=6,
        test_horizon=horizon,
        episodes=16,
        episode_length=30,
        cycles=10,
        explore_hold=4.0,
        seed=0,
        value_map="identity",
        explore_uniform=0.0,
        rprop_carry=False,
        sweeps=1,
        stop_after_perfect=None,
    )
    res = train(p, config)
    out = rollout(p, make_greedy(res.nets, mask_table(p)), 4000, horizon, np.random.default_rng(7))
    assert out.success_rate == pytest.approx(optimum, abs=0.05)


@given(seed=st.integers(0, 2**32 - 1))
def test_ties_are_broken_at_random_among_the_best(seed: int) -> None:
    from ltlsynth.synth.experience import argmax_random_ties

    rng = np.random.default_rng(seed)
    vals = rng.integers(0, 3, size=(40, 5)).astype(float)
    vals[:, 4] = -np.inf
    a = argmax_random_ties(vals, rng)
    assert (vals[np.arange(40), a] == vals.max(axis=1)).all()
    flat = np.zeros((2000, 4))
    assert set(np.unique(argmax_random_ties(flat, rng))) == {0, 1, 2, 3}


# ---------------------------------------------------------------------- counterfactual experience
def _collected(aut: Automaton, seed: int) -> tuple[Product, ExperienceSet]:
    p = bridge_product(aut)
    e = ExperienceSet(2)
    collect_episodes(
        p, e, episodes=6, length=8, epsilon=1.0, values=None, rng=np.random.default_rng(seed)
    )
    return p, e


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), jumps=st.booleans())
def test_counterfactual_rows_contain_the_real_ones(seed: int, jumps: bool) -> None:
    """Each real env transition reappears, unchanged, as the row of its own automaton state."""
    from ltlsynth.synth.experience import counterfactual

    p, e = _collected(fg_t() if jumps else reach_avoid(), seed)
    order = p.backward_order()
    cf = counterfactual(p, e, order)
    env_rows = np.flatnonzero(e.a < p.num_env_actions)
    assert cf.s.shape[0] == env_rows.size
    slot = {q: k for k, q in enumerate(order)}
    for j, i in enumerate(env_rows.tolist()):
        k = slot[int(e.q[i])]
        assert cf.q2[k, j] == e.q2[i] and cf.done[k, j] == e.done[i] and cf.r[k, j] == e.r[i]
        assert cf.weight[k, j] == 1.0  # a real product state is consistent
    # every counterfactual move follows the automaton's own table on L(s')
    v2 = p.labels_to_valuation(p.env.labels_batch(cf.s2))
    for k, q in enumerate(order):
        d = p.delta[q, v2]
        want = np.where((d >= 0) & ~p.dead[np.maximum(d, 0)], d, -1)
        assert (cf.q2[k] == want).all()
        assert ((cf.r[k] > 0) == ((p.marks[q, v2] != 0) & (want >= 0))).all()
    # the ε-jumps hold at every visited state, reward r_n = 0
    if jumps:
        assert cf.jump_q.tolist() == [0] and cf.jump_q2.tolist() == [1]
        assert cf.jump_r.shape == (1, cf.visited.shape[0]) and (cf.jump_r == 0).all()
    else:
        assert cf.jump_q.size == 0


def test_consistent_states_follow_the_letters() -> None:
    """F t & G !u: after t the run is in q1 (never q0); after !t & !u in either; u: none."""
    from ltlsynth.synth.experience import consistent_states

    ok = consistent_states(bridge_product())
    assert ok[:, 0b00].tolist() == [True, True]  # q0 waits, q1 stays while !u
    assert ok[:, 0b01].tolist() == [False, True]  # t & !u: q0 moves to q1, q1 stays
    assert not ok[:, 0b10].any()  # u: the sink


def test_counterfactual_and_projection_both_learn_the_bridge() -> None:
    """The paper's plain projection (counterfactual off) stays available and still works."""
    from ltlsynth.synth.lcnfq import make_greedy

    p = bridge_product()
    res = train(p, LcnfqConfig(**{**FAST.to_dict(), "fit": "projection"}))
    out = rollout(p, make_greedy(res.nets, mask_table(p)), 4000, 12, np.random.default_rng(99))
    assert out.success_rate == pytest.approx(0.729, abs=0.04)


# ---------------------------------------------------------------------- the packed fit
@settings(max_examples=40, deadline=None)
@given(sizes=st.lists(st.integers(0, 60), max_size=12), slack=st.floats(1.0, 3.0))
def test_pad_buckets_hold_every_nonempty_net_once_within_the_slack(
    sizes: list[int], slack: float
) -> None:
    from ltlsynth.synth.packing import pad_buckets

    groups = pad_buckets(sizes, slack)
    held = [i for g in groups for i in g]
    assert sorted(held) == [i for i, n in enumerate(sizes) if n > 0]
    for g in groups:
        width = sizes[g[0]]  # the first member is the widest
        assert all(sizes[i] <= width for i in g)
        assert width * len(g) <= slack * sum(sizes[i] for i in g) + 1e-9


def test_pad_buckets_refuse_a_slack_below_one() -> None:
    from ltlsynth.synth.packing import pad_buckets

    with pytest.raises(ValueError, match="slack"):
        pad_buckets([3, 2], 0.5)


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    jumps=st.booleans(),
    value_map=st.sampled_from(["identity", "log"]),
)
def test_packed_losses_equal_the_dense_per_net_losses(
    seed: int, jumps: bool, value_map: str
) -> None:
    """The padded batches give each net exactly its consistent rows: same loss, same gradient.

    The reference evaluates every net on every row and masks with the consistency weights
    (the backward order is not sorted, so a slot/state mix-up would show here).
    """
    p, e = _collected(fg_t() if jumps else reach_avoid(), seed)
    cfg = {**FAST.to_dict(), "value_map": value_map, "zero_init": False, "seed": seed % 997}
    cfg["fit_clip"] = 0.5  # the Huber part too
    tr = Trainer(p, LcnfqConfig(**cfg))
    tr.experience = e
    cf = tr.counterfactual_set()
    pats = packing.pack(cf, tr.nets, tr.device)
    flat = tr.targets(cf)
    packed = packing.losses(tr.nets, pats.batches, [flat[b.target_index] for b in pats.batches])
    n, k = cf.s.shape[0], cf.states.shape[0]
    u = cf.jump_w.shape[1]
    s = torch.as_tensor(cf.s, dtype=torch.float32)
    vis = torch.as_tensor(cf.visited, dtype=torch.float32)
    acts = torch.as_tensor(cf.a)[:, None]
    ref = []
    for j, q in enumerate(cf.states.tolist()):
        w = torch.as_tensor(cf.weight[j], dtype=torch.float32)
        pred = tr.nets.forward_all(s, torch.tensor([q]))[0].gather(1, acts).squeeze(1)
        num = (w * tr.nets.fit_loss(pred, flat[j * n : (j + 1) * n])).sum()
        den = float(w.sum())
        for mm in np.flatnonzero(cf.jump_q == q).tolist():
            jp = tr.nets.forward_all(vis, torch.tensor([q]))[0][:, int(cf.jump_a[mm])]
            jw = torch.as_tensor(cf.jump_w[mm], dtype=torch.float32)
            off = k * n + mm * u
            num = num + (jw * tr.nets.fit_loss(jp, flat[off : off + u])).sum()
            den += float(jw.sum())
        if den > 0:
            ref.append(num / den)
    assert len(packed) == len(ref)
    params = list(tr.nets.parameters())
    g_packed = torch.autograd.grad(packed.sum(), params, allow_unused=True)
    g_ref = torch.autograd.grad(torch.stack(ref).sum(), params, allow_unused=True)
    torch.testing.assert_close(packed.sum(), torch.stack(ref).sum(), rtol=1e-5, atol=1e-6)
    for a, b in zip(g_packed, g_ref, strict=True):
        if a is None or b is None:
            assert a is None and b is None
        else:
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def test_log_values_need_non_negative_rewards() -> None:
    p = Product(Bridge(), reach_avoid(), reward=RewardConfig(M=-1.0))
    with pytest.raises(LtlsynthError, match="value_map log"):
        Trainer(p, LcnfqConfig(**{**FAST.to_dict(), "value_map": "log"}))
    for bad in ({"value_map": "sqrt"}, {"log_offset": 0.0}, {"explore_uniform": 1.5}):
        with pytest.raises(LtlsynthError, match="bad LCNFQ option"):
            LcnfqConfig(**bad)


def test_log_values_learn_the_bridge() -> None:
    """The log value map (with its mean-seeking fit) reaches the optimum 0.729 too."""
    from ltlsynth.synth.lcnfq import make_greedy

    p = bridge_product()
    res = train(p, LcnfqConfig(**{**FAST.to_dict(), "value_map": "log"}))
    out = rollout(p, make_greedy(res.nets, mask_table(p)), 4000, 12, np.random.default_rng(99))
    assert out.success_rate == pytest.approx(0.729, abs=0.04)
    assert res.nets.value_map == "log"


def test_uniform_share_lets_count_exploration_stay() -> None:
    """Held count-guided exploration almost never stays; the uniform share restores it.

    A held move looks ``hold`` mean displacements ahead, into unvisited cells, while "stay"
    looks at the current cell, which is always visited.
    """
    from ltlsynth.spec import load_spec

    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    p = load_spec(root / "specs" / "mars_exp1.ltl").product()
    stay = list(p.env.actions).index("stay")
    shares = {}
    for share in (0.0, 1.0):
        e = ExperienceSet(2)
        lo, hi = p.env.bounds()  # type: ignore[attr-defined]
        counts = VisitCounts.grid(lo, hi, 4.0, p.num_q)
        rng = np.random.default_rng(3)
        for _ in range(3):
            collect_episodes(
                p, e, episodes=8, length=100, epsilon=1.0, values=None,
                rng=rng, counts=counts, hold=16.0, uniform_share=share,
            )  # fmt: skip
        shares[share] = float(np.mean(e.a == stay))
    assert shares[0.0] < 0.03
    assert 0.12 < shares[1.0] < 0.3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stop_after_perfect_stops_at_the_kth_perfect_cycle(seed: int) -> None:
    cfg = LcnfqConfig(**{**FAST.to_dict(), "test_runs": 1, "stop_after_perfect": 2, "seed": seed})
    tr = Trainer(bridge_product(), cfg)
    res = tr.run()
    perfect = [r.cycle for r in res.history if r.success_rate >= 1.0]
    if res.stop_reason.startswith("every test run succeeded"):
        assert len(perfect) == 2 and perfect[-1] == res.history[-1].cycle
    else:
        assert len(perfect) < 2
    assert tr.state_dict()["perfect_cycles"] == len(perfect)
    with pytest.raises(LtlsynthError, match="stop_after_perfect"):
        LcnfqConfig(stop_after_perfect=0)


# ---------------------------------------------------------------------- issue 11's fixes
def test_count_guidance_tries_the_least_tried_action_of_the_cell_first() -> None:
    """With action counts, "stay" (whose lookahead cell is the visited current one) is tried.

    Breaks if the lookahead count alone decides: "stay" would never be drawn here.
    """
    c = VisitCounts.grid(np.zeros(1), np.array([10.0]), 1.0, num_q=1, num_actions=3)
    c.add(np.array([[5.5]] * 4), np.zeros(4, dtype=np.int64), np.array([0, 0, 1, 1]))
    reach = np.array([[-1.0], [1.0], [0.0]])
    mask = np.ones((1, 3), dtype=bool)
    a = count_guided_actions(
        c, mask, np.full((50, 1), 5.5), np.zeros(50, dtype=np.int64), reach,
        np.zeros((1, 0), dtype=np.int64), np.random.default_rng(0),
    )  # fmt: skip
    assert set(a.tolist()) == {2}


@settings(max_examples=40, deadline=None)
@given(
    z=st.floats(-8, 3),
    y=st.floats(0, 10),
    clip=st.floats(0.1, 3),
    value_map=st.sampled_from(["identity", "log"]),
)
def test_fit_loss_pulls_with_bounded_force(z: float, y: float, clip: float, value_map: str) -> None:
    """Huber beyond the clip: the loss's gradient in the score is at most 2 * clip.

    Breaks if an underestimated row of the log map (relative error -> -inf as Q -> 0) can
    outweigh the rest of the fit, the cause of start states valued like the goal.
    """
    from ltlsynth.synth.qnets import QNets

    nets = QNets(1, 1, 1, 2, value_map=value_map, value_offset=0.01)
    zt = torch.tensor([z], requires_grad=True)
    tgt = torch.tensor([y])
    nets.clip = None
    plain = nets.fit_loss(zt, tgt)
    assert torch.allclose(plain, nets.fit_error(zt, tgt) ** 2)
    nets.clip = clip
    loss = nets.fit_loss(zt, tgt)
    (g,) = torch.autograd.grad(loss.sum(), zt)
    err = float(nets.fit_error(zt, tgt).detach())
    assert abs(float(g)) <= 2 * clip * (1 + 1e-5) + 1e-6  # d err / dz = 1 for both maps
    if abs(err) <= clip:
        assert float(loss.detach()) == pytest.approx(err**2, rel=1e-5, abs=1e-6)


def test_support_constrained_targets_ignore_untried_actions() -> None:
    """The bootstrap max runs over the actions E holds from the next state's cell only.

    An untried action whose net output is huge must not lift any target (it would with the
    plain max); the jump actions stay supported everywhere.
    """
    p = bridge_product(fg_t())
    cfg = LcnfqConfig(**{**FAST.to_dict(), "explore_counts": 1.0, "support_max": True})
    tr = Trainer(p, cfg)
    e = ExperienceSet(2)
    collect_episodes(p, e, episodes=6, length=8, epsilon=1.0, values=None,
                     rng=np.random.default_rng(0))  # fmt: skip
    keep = e.a != 1  # action 1 ("dash") is never in E
    for name in ("s", "q", "a", "s2", "q2", "r", "done"):
        setattr(e, name, getattr(e, name)[keep])
    tr.experience = e
    with torch.no_grad():
        tr.nets.b2[:, 1] = 5.0  # every net says "dash" is worth 5
    support = tr._support(e.s2)
    assert support is not None and not bool(support[:, 1].any())
    assert bool(support[:, p.num_env_actions :].all())
    cf = tr.counterfactual_set()
    constrained = tr.targets(cf)
    tr.config = tr.config.replace(support_max=False)
    plain = tr.targets(cf)
    assert float(constrained.max()) < 5.0 * cfg.gamma <= float(plain.max()) + 1e-6
