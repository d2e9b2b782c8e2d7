"""Monte Carlo traces of a policy on the product (ltlsynth.check.traces)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.translate import translate
from ltlsynth.check.traces import (
    TraceSampler,
    concat,
    letter_dtype,
    simulate_chunk,
)
from ltlsynth.envs.tasks import Corridor
from ltlsynth.errors import SpecError
from ltlsynth.ltl.parser import parse
from ltlsynth.product import Product


def _product(formula: str, env: Corridor | None = None) -> Product:
    return Product(env or Corridor(length=6, slip=0.3), translate(parse(formula), kind="ldba"))


def _columns(p: Product, aps: tuple[str, ...]) -> np.ndarray:
    return p.env.label_index(list(aps))


def _random_policy(p: Product):
    """A policy that depends on the state only (so it is the same whatever the batch)."""

    def act(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        return (np.floor(s[:, 0] * 7.0).astype(np.int64) % 2).astype(np.int64)

    return act


def _sampler(p: Product, aps: tuple[str, ...], act, horizon=30, seed=3, chunk=16, keep=0):
    return TraceSampler(
        p,
        act,
        horizon,
        seed,
        aps=aps,
        label_columns=_columns(p, aps),
        gamma=0.9,
        keep_states=keep,
        chunk=chunk,
    )


@settings(max_examples=15, deadline=None)
@given(st.lists(st.integers(1, 40), min_size=1, max_size=5))
def test_a_run_does_not_depend_on_how_runs_were_requested(sizes: list[int]) -> None:
    """Catches seeding by request size: run j must be the same however the runs are drawn."""
    p = _product("F goal & G !hole")
    aps = ("goal", "hole")
    act = _random_policy(p)
    total = sum(sizes)
    whole = _sampler(p, aps, act, keep=total).draw(total)
    s = _sampler(p, aps, act, keep=total)
    parts = concat([s.draw(m) for m in sizes])
    np.testing.assert_array_equal(parts.letters, whole.letters)
    np.testing.assert_array_equal(parts.returns, whole.returns)
    np.testing.assert_array_equal(parts.states, whole.states)
    np.testing.assert_array_equal(parts.index, np.arange(total))


def test_seeds_separate_streams_and_chunks() -> None:
    """Catches a shared stream: other seeds and other chunks must give other runs."""
    p = _product("F goal & G !hole")
    aps = ("goal", "hole")
    act = _random_policy(p)
    a = _sampler(p, aps, act, seed=3, keep=32).draw(32)
    b = _sampler(p, aps, act, seed=4, keep=32).draw(32)
    assert not np.array_equal(a.states, b.states)
    # chunk 0 and chunk 1 of the same seed differ too (children of one SeedSequence)
    assert not np.array_equal(a.states[:16], a.states[16:])


def test_letters_are_the_labels_of_the_states_and_the_automaton_reads_them() -> None:
    """Catches an off-by-one between letters, states and the automaton run."""
    p = _product("F goal & G !hole")
    aps = ("goal", "hole")
    tr = _sampler(p, aps, _random_policy(p), horizon=25, keep=16).draw(16)
    assert tr.letters.shape == (16, 26)  # H steps read H + 1 letters
    for i in range(16):
        lab = p.env.labels_batch(tr.states[i])
        expect = lab[:, 0].astype(int) | (lab[:, 1].astype(int) << 1)
        np.testing.assert_array_equal(tr.letters[i], expect)
        qs, _ = p.run_word(p.labels_to_valuation(lab))
        np.testing.assert_array_equal(tr.qs[i], qs)


def test_the_environment_goes_on_after_the_automaton_dies() -> None:
    """Catches freezing the word at the sink: the letters after death are the env's."""
    # G !goal dies on reaching the goal; with slip the rover keeps moving until absorbed
    env = Corridor(length=3, slip=0.0, start_cell=1)
    p = _product("G (goal -> X !goal)", env)
    aps = ("goal",)

    def right(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.ones(len(s), dtype=np.int64)

    tr = _sampler(p, aps, right, horizon=6, keep=4, chunk=4).draw(4)
    assert (tr.died_at >= 0).all()  # goal twice in a row kills the automaton
    assert not tr.alive.any()
    # the goal end is absorbing, so the letters stay 'goal' to the end — read, not frozen
    assert (tr.letters[:, -1] == 1).all()
    assert (tr.qs[np.arange(4), tr.died_at] == -1).all()


def test_dead_runs_keep_moving_with_the_sink_action() -> None:
    """Catches a dead run whose state stops changing (the product leaves it in place)."""
    env = Corridor(length=8, slip=0.0, start_cell=5)
    p = _product("G goal", env)  # the start is not the goal: dead after the first letter
    right = lambda s, q: np.ones(len(s), dtype=np.int64)  # noqa: E731
    tr = _sampler(p, ("goal",), right, horizon=5, keep=3).draw(3)
    assert (tr.died_at == 0).all()
    # The sink action is 0 = 'left' (Policy.act at q = -1): the rover walks left, not right.
    np.testing.assert_allclose(np.diff(tr.states[:, :, 0], axis=1), -1.0)


def test_returns_are_discounted_hits_without_jumps() -> None:
    """Catches a wrong discount exponent: return = sum over hits of gamma^(t-1)."""
    p = _product("G F goal", Corridor(length=2, slip=0.1, start_cell=1))
    tr = _sampler(p, ("goal",), _random_policy(p), horizon=20).draw(40)
    t = np.arange(21)
    expect = (tr.hits * np.where(t > 0, 0.9 ** (t - 1.0), 0.0)).sum(axis=1)
    np.testing.assert_allclose(tr.returns, expect, rtol=1e-12)
    assert not tr.hits[:, 0].any()
    first = np.where(tr.hits.any(1), tr.hits.argmax(1), -1)
    np.testing.assert_array_equal(tr.first_hit, first)


def test_jumps_are_not_time_steps() -> None:
    """Catches a jump that eats a time step: the word is the same with or without the jump."""
    p = _product("F G goal", Corridor(length=4, slip=0.2, start_cell=2))
    n_env = p.num_env_actions
    assert p.num_jumps == 1

    def mover(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.ones(len(s), dtype=np.int64)

    def jumper(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        a = np.ones(len(s), dtype=np.int64)
        can = (p.jump_targets[q, 0] >= 0) & (s[:, 0] >= 4)
        a[can] = n_env
        return a

    plain = _sampler(p, ("goal",), mover, horizon=15, keep=8).draw(8)
    jumped = _sampler(p, ("goal",), jumper, horizon=15, keep=8).draw(8)
    np.testing.assert_array_equal(plain.letters, jumped.letters)
    assert (jumped.jumped_at >= 0).any()
    j = int(np.flatnonzero(jumped.jumped_at >= 0)[0])
    t = int(jumped.jumped_at[j])
    # after the jump the run is in the accepting part, where goal is read forever
    assert jumped.qs[j, t] == 1
    assert (plain.jumped_at == -1).all()


def test_letter_types_fit_the_aps() -> None:
    """Catches letters in a type too narrow for their APs."""
    assert letter_dtype(8) == np.uint8
    assert letter_dtype(9) == np.uint16
    assert letter_dtype(33) == np.uint64
    with pytest.raises(SpecError):
        letter_dtype(65)


def test_a_chunk_with_no_steps_reads_the_first_letter() -> None:
    """Catches horizon 0 losing the initial letter or the first automaton state."""
    p = _product("F goal & G !hole")
    tr = simulate_chunk(
        p,
        _random_policy(p),
        5,
        0,
        np.random.default_rng(0),
        aps=("goal", "hole"),
        label_columns=_columns(p, ("goal", "hole")),
        gamma=0.9,
    )
    assert tr.letters.shape == (5, 1)
    assert (tr.qs[:, 0] == p.run_word(np.zeros(1, dtype=np.int64))[0][0]).all()
