"""The checker's fast simulation gives the runs, and so the certificate, of the plain one.

The reference below is the simulator as it was written first: the policy is asked for the
live rows, :meth:`Product.step` steps every run, the dead runs' words are stepped again,
and every letter is labelled afresh.  The fast path (:func:`ltlsynth.check.traces.
simulate_chunk`) labels once per step, passes the letters to the choice rules, evaluates
each net on its own rows and carries the idle rule's clearance between steps; none of that
may change a draw, an action or a bit of any record.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from ltlsynth.check import traces as T
from ltlsynth.check.run import check_policy, policy_setup
from ltlsynth.product import Product, ProductBatch
from ltlsynth.spec import load_spec
from ltlsynth.synth.idle import ClearanceMemo, stay_margin
from ltlsynth.synth.policy import Policy, policy_from_nets
from ltlsynth.synth.qnets import QNets

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _one_thread():
    """Torch on one thread, as a check's batches run (tiny ops on a busy machine crawl)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def reference_chunk(
    product: Product,
    act,
    n: int,
    horizon: int,
    rng: np.random.Generator,
    *,
    aps,
    label_columns,
    gamma: float,
    keep_states: int = 0,
    first_index: int = 0,
) -> T.Traces:
    """The first simulator, step for step (see the module docstring)."""
    env = product.env
    dt = T.letter_dtype(len(aps))
    n_env = product.num_env_actions
    h1 = horizon + 1
    letters = np.zeros((n, h1), dtype=dt)
    qs = np.zeros((n, h1), dtype=np.int16)
    hits = np.zeros((n, h1), dtype=bool)
    jumped_at = np.full(n, -1, dtype=np.int32)
    returns = np.zeros(n)
    discount = np.ones(n)
    k = min(keep_states, n)
    states = np.zeros((k, h1, int(env.state_dim)))

    def rows(b: ProductBatch, r: np.ndarray) -> ProductBatch:
        return ProductBatch(b.s[r], b.q[r], b.frontier[r], b.alive[r], b.t[r])

    def put(b: ProductBatch, r: np.ndarray, sub: ProductBatch) -> ProductBatch:
        s, q, f, a, t = (x.copy() for x in (b.s, b.q, b.frontier, b.alive, b.t))
        s[r], q[r], f[r], a[r], t[r] = sub.s, sub.q, sub.frontier, sub.alive, sub.t
        return ProductBatch(s, q, f, a, t)

    batch = product.reset(n, rng)
    start, q_start = batch.s.copy(), batch.q.copy()
    s_env = batch.s.copy()
    letters[:, 0] = T._letters(env, s_env, label_columns, dt)
    if k:
        states[:, 0] = s_env[:k]
    for t in range(horizon):
        actions = np.full(n, T.SINK_ACTION, dtype=np.int64)
        live = np.flatnonzero(batch.alive)
        if live.size:
            actions[live] = act(batch.s[live], batch.q[live])
        for _ in range(product.num_q + 1):
            jumping = np.flatnonzero(batch.alive & (actions >= n_env))
            if not jumping.size:
                break
            res = product.step(rows(batch, jumping), actions[jumping], rng)
            batch = put(batch, jumping, res.batch)
            returns[jumping] += discount[jumping] * res.reward
            discount[jumping] *= gamma
            jumped_at[jumping] = np.where(jumped_at[jumping] < 0, t, jumped_at[jumping])
            actions[jumping] = T.SINK_ACTION
            still = jumping[res.batch.alive]
            if still.size:
                actions[still] = act(batch.s[still], batch.q[still])
        qs[:, t] = batch.q
        was_alive = batch.alive.copy()
        res = product.step(batch, actions, rng)
        batch = res.batch
        dead = np.flatnonzero(~was_alive)
        if dead.size:
            s_env[dead] = env.step_batch(s_env[dead], actions[dead], rng)
        livers = np.flatnonzero(was_alive)
        s_env[livers] = batch.s[livers]
        letters[:, t + 1] = T._letters(env, s_env, label_columns, dt)
        hits[:, t + 1] = res.hit & was_alive
        returns += discount * np.where(was_alive, res.reward, 0.0)
        discount *= gamma
        qs[:, t + 1] = batch.q
        if k:
            states[:, t + 1] = s_env[:k]
    qs[:, horizon] = batch.q
    dead_q = qs < 0
    died_at = np.where(dead_q.any(axis=1), dead_q.argmax(axis=1), -1).astype(np.int32)
    any_hit = hits.any(axis=1)
    first_hit = np.where(any_hit, hits.argmax(axis=1), -1).astype(np.int32)
    return T.Traces(
        tuple(aps),
        horizon,
        letters,
        qs,
        hits,
        first_hit,
        died_at,
        np.asarray(batch.alive, dtype=bool),
        returns,
        jumped_at,
        np.arange(first_index, first_index + n, dtype=np.int64),
        start,
        q_start,
        states,
    )


def _plain_act(policy: Policy):
    """The policy's choice without letters or memo (what the first simulator called)."""

    def act(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        return policy.act(s, q)

    return act


def _policy(spec_name: str, seed: int, *, random_reward: bool = False) -> Policy:
    """Untrained nets on a Mars spec, with the idle rule and its stay margin: many runs die
    (the dead-run path), some idle near and far from a region's rim (the memo's path)."""
    spec_path = ROOT / "specs" / spec_name
    spec = load_spec(spec_path)
    product = spec.product()
    g = torch.Generator().manual_seed(seed)
    lo, hi = product.env.bounds()
    nets = QNets(
        product.num_q,
        2,
        product.num_actions,
        16,
        low=np.asarray(lo),
        high=np.asarray(hi),
        generator=g,
    )
    with torch.no_grad():
        nets.w2.mul_(4.0)
    margin = stay_margin(float(product.env.idle_jitter), 300)
    return policy_from_nets(
        nets,
        product,
        spec_text=spec_path.read_text(),
        spec_path=str(spec_path),
        idle_rule=True,
        stay_margin=margin,
    )


def _same(a: T.Traces, b: T.Traces) -> None:
    for name in (
        "letters",
        "qs",
        "hits",
        "first_hit",
        "died_at",
        "alive",
        "returns",
        "jumped_at",
        "index",
        "start",
        "q_start",
        "states",
    ):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize(
    "spec_name,seed", [("mars_exp1.ltl", 1), ("mars_exp2.ltl", 2), ("mars_exp2.ltl", 3)]
)
def test_the_fast_chunk_is_the_plain_chunk_bit_for_bit(spec_name: str, seed: int) -> None:
    """Every record of a chunk (letters, automaton run, hits, returns, states) is the first
    simulator's.  Breaks if a draw moves (the dead runs' second step, the reward's noise),
    if the letters passed to the choice are stale, or if the memo skips a rim it should see."""
    pol = _policy(spec_name, seed)
    setup = policy_setup(pol)
    kw = dict(aps=setup.aps, label_columns=setup.label_columns, gamma=0.9, keep_states=7)
    for c in range(2):
        fast = T.simulate_chunk(setup.product, pol.act, 96, 120, T.chunk_rng(4, c), **kw)
        ref = reference_chunk(setup.product, _plain_act(pol), 96, 120, T.chunk_rng(4, c), **kw)
        assert (~fast.alive).any() and fast.alive.any()  # both paths are exercised
        _same(fast, ref)


def test_the_certificate_of_the_fast_path_is_the_plain_ones(monkeypatch) -> None:
    """The certificate (every count, bound, trajectory) of a check is unchanged by the fast
    path; only its time and date differ."""
    pol = _policy("mars_exp2.ltl", 3)
    fast = check_policy(pol, runs=2600, horizon=60, sound=False).to_dict()

    def plain(product, act, chunks, horizon, **kw):
        owner = getattr(act, "__self__", None)
        a = _plain_act(owner) if owner else act
        return [
            reference_chunk(product, a, n, horizon, g, keep_states=k, first_index=i, **kw)
            for n, g, k, i in chunks
        ]

    monkeypatch.setattr(T, "simulate_chunks", plain)
    slow = check_policy(pol, runs=2600, horizon=60, sound=False).to_dict()
    for d in (fast, slow):
        for key in ("created", "seconds", "content_sha256"):  # the digest covers the time
            d.pop(key)
    assert fast == slow
    assert 0 < fast["bounded_satisfied"] < fast["runs"] or fast["violated"] > 0


def test_the_clearance_memo_answers_as_measuring_does() -> None:
    """Carried bounds decide only where they are certain: the memo's answers over a random
    walk equal measuring at every step, and it measures far fewer times.  A memo that
    forgot to subtract the distance moved would call a run clear after it crossed the rim."""
    env = load_spec(ROOT / "specs" / "mars_exp1.ltl").product().env
    rng = np.random.default_rng(0)
    n = 300
    s = np.column_stack([rng.uniform(0, 120, n), rng.uniform(0, 60, n)])
    memo = ClearanceMemo(n, 2)
    calls = [0]

    def counted(x: np.ndarray) -> np.ndarray:
        calls[0] += len(x)
        return env.label_clearance(x)

    runs = np.arange(n)
    for _ in range(60):
        s = s + rng.normal(0, 0.3, size=s.shape)
        pick = np.flatnonzero(rng.random(n) < 0.7)
        got = memo.near(counted, s[pick], runs[pick], 0.69)
        np.testing.assert_array_equal(got, env.label_clearance(s[pick]) <= 0.69)
    assert calls[0] < 0.6 * 60 * 0.7 * n


def _jumpy_product() -> Product:
    from ltlsynth.automata.translate import translate
    from ltlsynth.envs.tasks import Corridor
    from ltlsynth.ltl.parser import parse
    from ltlsynth.product import RewardConfig

    env = Corridor(length=5, slip=0.3, start_cell=2)
    return Product(env, translate(parse("F G goal"), kind="ldba"), reward=RewardConfig(random=True))


def test_chunks_simulated_together_are_the_chunks_one_by_one() -> None:
    """Several chunks in one simulation (one policy call per step) give each chunk's traces
    alone: jumps, the reward's noise, dead runs and kept states included.  Breaks if a
    chunk draws from another's generator or its rows are mixed up when the traces are cut."""
    p = _jumpy_product()
    n_env = p.num_env_actions
    assert p.num_jumps >= 1

    def act(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        a = (np.floor(s[:, 0] * 3.7).astype(np.int64) % 2).astype(np.int64)
        can = (p.jump_targets[q, 0] >= 0) & (s[:, 0] >= 3)
        a[can] = n_env
        return a

    kw = dict(aps=("goal",), label_columns=p.env.label_index(["goal"]), gamma=0.9)
    spec = [(5, 3, 0), (16, 0, 5), (9, 20, 21)]
    together = T.simulate_chunks(
        p,
        act,
        [(n, T.chunk_rng(2, i), keep, first) for i, (n, keep, first) in enumerate(spec)],
        40,
        **kw,
    )
    for i, (n, keep, first) in enumerate(spec):
        alone = T.simulate_chunk(
            p, act, n, 40, T.chunk_rng(2, i), keep_states=keep, first_index=first, **kw
        )
        _same(together[i], alone)
    assert any((tr.jumped_at >= 0).any() for tr in together)


def test_mars_chunks_together_match_alone() -> None:
    """The same for a Mars policy with the idle rule (the memo spans all chunks' runs)."""
    pol = _policy("mars_exp2.ltl", 3)
    setup = policy_setup(pol)
    kw = dict(aps=setup.aps, label_columns=setup.label_columns, gamma=0.9)
    chunks = [(40, T.chunk_rng(9, c), 2, 40 * c) for c in range(3)]
    together = T.simulate_chunks(setup.product, pol.act, chunks, 100, **kw)
    for c in range(3):
        alone = T.simulate_chunk(
            setup.product,
            pol.act,
            40,
            100,
            T.chunk_rng(9, c),
            keep_states=2,
            first_index=40 * c,
            **kw,
        )
        _same(together[c], alone)
