"""A map's step split into its draws and its arithmetic is its step, group by group.

The reference is ``step_batch`` as it was written in one piece (copied below).

``MapEnv.draw_step`` draws what ``step_batch`` draws, in its order, and ``apply_step`` does
the rest elementwise, so the checker's chunks (each with its own generator) can draw one by
one and move at once (``Product.step_word`` with bounds).  Here every dynamics a map may
have (step kinds, noise kinds, boundaries) is stepped both ways and compared bit for bit,
with the generators left in the same state.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.translate import translate
from ltlsynth.envs.maps import MapEnv, StepDraws, _reflect, _uniform_disc
from ltlsynth.ltl.parser import parse
from ltlsynth.product import Product, RewardConfig
from tests.test_maps import map_specs


def reference_step(env: MapEnv, states, actions, rng) -> np.ndarray:
    """``MapEnv.step_batch`` as written before it was split into draws and arithmetic."""
    s = np.asarray(states, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(actions, dtype=np.int64)
    n = len(s)
    dy = env.spec.dynamics
    u = env._unit[a]
    if dy.noise == "angular" and dy.noise_sigma > 0:
        th = rng.normal(0.0, dy.noise_sigma, size=n)
        c, si = np.cos(th), np.sin(th)
        ux, uy = u[:, 0], u[:, 1]
        u = np.stack([c * ux - si * uy, si * ux + c * uy], axis=1)
    if dy.step == "uniform":
        length = rng.random(n)
        np.subtract(1.0, length, out=length)
        length *= dy.step_max
    elif dy.step == "fixed":
        length = np.full(n, dy.step_length)
    else:
        length = np.clip(rng.normal(dy.step_length, dy.step_sigma, size=n), 0.0, dy.step_max)
    out = u * length[:, None]
    out += s
    stay = env._is_stay[a]
    if dy.noise == "gaussian" and dy.noise_sigma > 0:
        moving = ~stay
        noise_x = rng.normal(0.0, dy.noise_sigma, size=n)
        noise_y = rng.normal(0.0, dy.noise_sigma, size=n)
        out += np.stack([noise_x * moving, noise_y * moving], axis=1)
    idx = np.flatnonzero(stay)
    if len(idx):
        out[idx] = s[idx] + _uniform_disc(rng, len(idx), dy.stay_radius)
    if dy.boundary == "clip":
        np.clip(out, 0.0, env._hi, out=out)
    elif dy.boundary == "reflect":
        out = _reflect(out, env._hi)
    else:
        outside = (s < 0).any(axis=1) | (s > env._hi).any(axis=1)
        if outside.any():
            out[outside] = s[outside]
    return out


@settings(max_examples=120, deadline=None)
@given(map_specs(), st.lists(st.integers(0, 7), min_size=1, max_size=5), st.integers(0, 10**6))
def test_draws_joined_and_applied_are_each_groups_step(spec, sizes, seed) -> None:
    """Breaks if a draw moves out of ``step_batch``'s order, or an operation is not
    elementwise (a group's rows would then depend on the others)."""
    # with an idle action too (a zero move: the jitter disc's draws)
    dyn = replace(spec.dynamics, actions=(*spec.dynamics.actions, ("zz", (0.0, 0.0))))
    env = MapEnv(replace(spec, dynamics=dyn))
    assert env._is_stay.any()
    rng = np.random.default_rng(seed)
    n = sum(sizes)
    s = np.column_stack([rng.uniform(-1, spec.width + 1, n), rng.uniform(-1, spec.height + 1, n)])
    a = rng.integers(0, len(env.actions), n)
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    alone, gens = [], []
    for i in range(len(sizes)):
        g = np.random.default_rng([seed, i])
        lo, hi = bounds[i], bounds[i + 1]
        alone.append(reference_step(env, s[lo:hi], a[lo:hi], g))
        gens.append(g.random())
        g = np.random.default_rng([seed, i])
        np.testing.assert_array_equal(env.step_batch(s[lo:hi], a[lo:hi], g), alone[-1])
        assert g.random() == gens[-1]
    draws, gens2 = [], []
    for i in range(len(sizes)):
        g = np.random.default_rng([seed, i])
        lo, hi = bounds[i], bounds[i + 1]
        draws.append(env.draw_step(a[lo:hi], g))
        gens2.append(g.random())
    together = env.apply_step(s, a, StepDraws.join(draws))
    np.testing.assert_array_equal(together, np.concatenate(alone).reshape(-1, 2))
    assert gens == gens2


def test_step_word_in_groups_is_each_groups_step_word() -> None:
    """The product's grouped step (dead runs' words and the reward's noise included) is
    each group's step alone."""
    from ltlsynth.envs.registry import load_env

    env = load_env("mars-melas")
    aut = translate(parse("G !unsafe & F target1"), kind="ldba")
    p = Product(
        env,
        aut,
        binding={"unsafe": "unsafe", "target1": "target1"},
        reward=RewardConfig(random=True),
    )
    rng = np.random.default_rng(3)
    sizes = [6, 0, 9, 5]
    bounds = np.concatenate([[0], np.cumsum(sizes)]).tolist()
    batch = p.reset(sum(sizes), rng)
    alive = rng.random(sum(sizes)) < 0.6
    from ltlsynth.product import ProductBatch

    batch = ProductBatch(batch.s, np.where(alive, batch.q, -1), batch.frontier, alive, batch.t)
    s_word = batch.s + rng.normal(0, 3, batch.s.shape)
    acts = rng.integers(0, p.num_env_actions, sum(sizes))
    res, word, labels = p.step_word(
        batch, s_word, acts, [np.random.default_rng([5, i]) for i in range(4)], bounds
    )
    for i in range(4):
        lo, hi = bounds[i], bounds[i + 1]
        sub = ProductBatch(
            *(getattr(batch, f)[lo:hi] for f in ("s", "q", "frontier", "alive", "t"))
        )
        r1, w1, l1 = p.step_word(sub, s_word[lo:hi], acts[lo:hi], np.random.default_rng([5, i]))
        np.testing.assert_array_equal(word[lo:hi], w1)
        np.testing.assert_array_equal(labels[lo:hi], l1)
        np.testing.assert_array_equal(res.batch.s[lo:hi], r1.batch.s)
        np.testing.assert_array_equal(res.reward[lo:hi], r1.reward)
        np.testing.assert_array_equal(res.batch.q[lo:hi], r1.batch.q)
