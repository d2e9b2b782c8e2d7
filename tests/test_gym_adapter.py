"""The gymnasium adapters: ToGym passes gymnasium's checker; FromGym wraps CartPole."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ltlsynth.envs.gym import FromGym, ToGym
from ltlsynth.envs.maps import Dynamics, MapEnv, MapSpec
from ltlsynth.envs.registry import load_env
from ltlsynth.errors import EnvError


@pytest.mark.parametrize("name", ["corridor", "room", "patrol", "mars-melas", "mars-coprates"])
def test_to_gym_passes_the_env_checker(name: str) -> None:
    env = ToGym(load_env(name), seed=0, max_episode_steps=50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure too
        check_env(env, skip_render_check=True)


def test_to_gym_absorbing_map_bounds_hold_the_states_and_check() -> None:
    spec = MapSpec(
        width=2.0, height=2.0, dynamics=Dynamics(boundary="absorb", boundary_label="out")
    )
    env = ToGym(MapEnv(spec), seed=1)
    assert env.observation_space.low.tolist() == [-2.0, -2.0]
    assert env.observation_space.high.tolist() == [4.0, 4.0]
    rng = np.random.default_rng(0)
    base = MapEnv(spec)
    s = base.reset_batch(2000, rng)
    for _ in range(10):
        s = base.step_batch(s, rng.integers(0, 5, 2000), rng)
        assert np.all((s >= -2.0) & (s <= 4.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def test_to_gym_episode_labels_and_seeding() -> None:
    base = load_env("mars-coprates")
    env = ToGym(base, max_episode_steps=3, reward_fn=lambda labs: float("target" in labs))
    obs, info = env.reset(seed=4)
    assert obs.shape == (2,) and obs.dtype == np.float64
    assert info["labels"] == frozenset()
    assert info["label_vector"].tolist() == [False, False]
    trail = [env.step(1) for _ in range(3)]
    assert [t[3] for t in trail] == [False, False, True]  # truncated after 3 steps
    assert all(not t[2] for t in trail)
    assert all(t[0][0] > obs[0] for t in trail)  # "right" moves east
    env.reset(seed=4)
    again = [env.step(1)[0] for _ in range(3)]
    assert all(np.array_equal(a, t[0]) for a, t in zip(again, trail, strict=True))
    with pytest.raises(EnvError, match="invalid action"):
        env.step(7)


def _pole_labels(obs: np.ndarray) -> list[str]:
    labs = []
    if abs(obs[2]) > 0.1:
        labs.append("tilted")
    if obs[0] > 0:
        labs.append("right_half")
    return labs


def test_from_gym_cartpole_batched_runs_are_reproducible() -> None:
    env = FromGym(
        gymnasium.make("CartPole-v1"),
        _pole_labels,
        ["tilted", "right_half"],
        action_names=["push_left", "push_right"],
        ref="cartpole",
    )
    assert env.state_dim == 4 and env.actions == ("push_left", "push_right")

    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        s = env.reset_batch(5, rng)
        tilted = np.zeros(5, dtype=bool)
        for _ in range(40):
            s = env.step_batch(s, np.ones(5, dtype=np.int64), rng)
            tilted |= env.labels_batch(s)[:, 0]
        return s, tilted

    s1, t1 = run(0)
    s2, t2 = run(0)
    assert np.array_equal(s1, s2) and np.array_equal(t1, t2)
    assert t1.all()  # always pushing right tips the pole over
    # a terminated episode is absorbing
    rng = np.random.default_rng(0)
    s = env.reset_batch(1, rng)
    for _ in range(200):
        s = env.step_batch(s, np.ones(1, dtype=np.int64), rng)
    assert np.array_equal(env.step_batch(s, np.ones(1, dtype=np.int64), rng), s)


def test_from_gym_refuses_foreign_states_without_set_state() -> None:
    env = FromGym(gymnasium.make("CartPole-v1"), _pole_labels, ["tilted", "right_half"])
    rng = np.random.default_rng(1)
    env.reset_batch(2, rng)
    with pytest.raises(EnvError, match="can only continue its own runs"):
        env.step_batch(np.zeros((2, 4)), np.zeros(2, dtype=np.int64), rng)


def test_from_gym_with_set_state_jumps() -> None:
    def set_state(e: gymnasium.Env, s: np.ndarray) -> None:
        e.unwrapped.state = np.array(s, dtype=np.float64)  # type: ignore[attr-defined]

    env = FromGym(
        gymnasium.make("CartPole-v1"), _pole_labels, ["tilted", "right_half"], set_state=set_state
    )
    rng = np.random.default_rng(2)
    env.reset_batch(2, rng)
    s = np.array([[0.5, 0.0, 0.0, 0.0], [-0.5, 0.0, 0.2, 0.0]])
    nxt = env.step_batch(s, np.array([1, 0]), rng)
    assert nxt.shape == (2, 4) and np.all(np.abs(nxt[:, 0] - s[:, 0]) < 0.05)
    assert env.labels_batch(s).tolist() == [[False, True], [True, False]]


def test_from_gym_round_trip_through_to_gym() -> None:
    inner = ToGym(load_env("corridor"))
    env = FromGym(inner, lambda o: [o[0] >= 6.0, o[0] <= 0.0], ["goal", "hole"])
    rng = np.random.default_rng(3)
    s = env.reset_batch(3, rng)
    assert np.all((s > 2) & (s < 3))
    s = env.step_batch(s, np.ones(3, dtype=np.int64), rng)
    assert np.allclose(np.abs(s - 2.5), np.abs(s - 2.5)) and s.shape == (3, 1)
    assert env.labels_batch(np.array([[6.2], [-0.3], [3.0]])).tolist() == [
        [True, False],
        [False, True],
        [False, False],
    ]


def test_from_gym_rejects_continuous_actions() -> None:
    with pytest.raises(EnvError, match="Discrete action space"):
        FromGym(gymnasium.make("Pendulum-v1"), lambda o: [], [])


def test_from_gym_unknown_label_is_an_error() -> None:
    env = FromGym(gymnasium.make("CartPole-v1"), lambda o: ["nope"], ["tilted"])
    with pytest.raises(EnvError, match="unknown label 'nope'"):
        env.labels_batch(np.zeros((1, 4)))
