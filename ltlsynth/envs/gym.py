"""Adapters between gymnasium environments and :class:`LabelledEnv`.

- :class:`FromGym` turns a ``gymnasium.Env`` with a ``Discrete`` action space and a label
  function into a LabelledEnv.  This is the *slow path*: a gymnasium env is stateful and
  steps one run at a time, so the batched methods keep one copy of the env per run and loop
  over them in Python.
- :class:`ToGym` exposes any LabelledEnv as a ``gymnasium.Env`` (``Box`` observations,
  ``Discrete`` actions, the labels in ``info["labels"]``), e.g. to use other RL libraries.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control.mountain_car import MountainCarEnv

from ltlsynth.envs.base import LabelledEnv
from ltlsynth.errors import EnvError

__all__ = ["MOUNTAIN_CAR_GOAL", "FromGym", "ToGym", "mountain_car"]

LabelFn = Callable[[np.ndarray], Iterable[str] | np.ndarray | Sequence[bool]]


class FromGym(LabelledEnv):
    """Wrap a gymnasium env and a label function ``obs -> names (or bool[L])`` as a LabelledEnv.

    The state is the flattened observation (float64).  A gymnasium env cannot in general be
    put into an arbitrary state, so :meth:`step_batch` only continues runs: row ``i`` of
    ``states`` must be the latest observation of run ``i`` (as :meth:`reset_batch` and
    previous :meth:`step_batch` calls returned it), unless ``set_state(env, state)`` is
    given, which then moves a copy to any state first.  The env's own random generator
    drives its transitions; ``rng`` seeds each copy on reset, so runs are reproducible.  An
    episode that terminates or is truncated becomes absorbing: its state no longer changes.
    """

    def __init__(
        self,
        env: gymnasium.Env,
        label_fn: LabelFn,
        label_names: Sequence[str],
        *,
        action_names: Sequence[str] | None = None,
        set_state: Callable[[gymnasium.Env, np.ndarray], None] | None = None,
        ref: str = "",
    ) -> None:
        if not isinstance(env.action_space, spaces.Discrete):
            raise EnvError(
                f"FromGym needs a Discrete action space, got {type(env.action_space).__name__}"
            )
        shape = env.observation_space.shape
        if shape is None:
            raise EnvError("FromGym needs an observation space with a shape (e.g. Box)")
        self.env = env
        self.label_fn = label_fn
        self.label_names = tuple(label_names)
        n = int(env.action_space.n)
        self.actions = (
            tuple(action_names) if action_names is not None else tuple(map(str, range(n)))
        )
        if len(self.actions) != n:
            raise EnvError(f"FromGym: {len(self.actions)} action names for {n} actions")
        self.state_dim = int(np.prod(shape)) if shape else 1
        self.set_state = set_state
        self.ref = ref
        self._copies: list[gymnasium.Env] = []
        self._last: list[np.ndarray] = []
        self._done: list[bool] = []

    def _obs(self, obs: Any) -> np.ndarray:
        return np.asarray(obs, dtype=np.float64).reshape(self.state_dim)

    def _ensure(self, n: int) -> None:
        while len(self._copies) < n:
            self._copies.append(self.env if not self._copies else copy.deepcopy(self.env))
            self._last.append(np.full(self.state_dim, np.nan))
            self._done.append(False)

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        self._ensure(n)
        out = np.empty((n, self.state_dim))
        seeds = rng.integers(0, 2**31 - 1, size=n)
        for i in range(n):
            obs, _ = self._copies[i].reset(seed=int(seeds[i]))
            self._last[i] = out[i] = self._obs(obs)
            self._done[i] = False
        return out

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        s = np.asarray(states, dtype=np.float64).reshape(-1, self.state_dim)
        self._ensure(len(s))
        out = np.empty_like(s)
        for i, (row, a) in enumerate(zip(s, np.asarray(actions), strict=True)):
            env = self._copies[i]
            if not np.array_equal(row, self._last[i]):
                if self.set_state is None:
                    raise EnvError(
                        f"FromGym: row {i} is not the current state of run {i}; a gymnasium "
                        "env can only continue its own runs (pass set_state= to allow jumps)"
                    )
                self.set_state(env, row)
                self._done[i] = False
            if self._done[i]:
                out[i] = row
                continue
            obs, _, terminated, truncated, _ = env.step(int(a))
            self._last[i] = out[i] = self._obs(obs)
            self._done[i] = bool(terminated or truncated)
        return out

    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        s = np.asarray(states, dtype=np.float64).reshape(-1, self.state_dim)
        out = np.zeros((len(s), len(self.label_names)), dtype=bool)
        index = {n: j for j, n in enumerate(self.label_names)}
        for i, row in enumerate(s):
            lab = self.label_fn(row)
            if isinstance(lab, np.ndarray) and lab.dtype == bool:
                out[i] = lab
                continue
            lab = list(lab)
            if lab and all(isinstance(x, bool | np.bool_) for x in lab):
                out[i] = lab
                continue
            for name in lab:
                if name not in index:
                    raise EnvError(f"FromGym: the label function returned unknown label {name!r}")
                out[i, index[name]] = True
        return out

    def step(
        self, state: np.ndarray, action: int, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """Continue run 0 (the wrapped env itself) by one step."""
        return self.step_batch(
            np.asarray(state).reshape(1, -1), np.array([action]), rng or np.random.default_rng()
        )[0]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The observation space's bounds (flattened), or infinite ones."""
        sp = self.env.observation_space
        if isinstance(sp, spaces.Box):
            return sp.low.astype(np.float64).reshape(-1), sp.high.astype(np.float64).reshape(-1)
        return np.full(self.state_dim, -np.inf), np.full(self.state_dim, np.inf)


#: Where MountainCar's goal label holds: the car's position at or past the flag.
MOUNTAIN_CAR_GOAL = 0.5


def _mountain_car_set_state(env: gymnasium.Env, state: np.ndarray) -> None:
    env.unwrapped.state = np.array(state, dtype=np.float64)  # type: ignore[attr-defined]


def mountain_car() -> FromGym:
    """Return gymnasium's MountainCar (Moore 1990) through :class:`FromGym`, label ``goal``.

    The state is (position, velocity); the actions push left, coast, push right; ``goal``
    holds where the position is at least :data:`MOUNTAIN_CAR_GOAL` (the flag).  The env is
    the unwrapped ``MountainCarEnv``, without gymnasium's 200-step time limit: the spec's
    horizon is the limit, and a car past the flag is absorbing (the env terminates there).
    It is the task on which NFQ was first shown (Riedmiller, ECML 2005).  ``set_state`` is
    given (the state is the pair itself), so runs may restart anywhere.
    """
    return FromGym(
        MountainCarEnv(),
        lambda obs: [bool(obs[0] >= MOUNTAIN_CAR_GOAL)],
        ["goal"],
        action_names=["left", "coast", "right"],
        set_state=_mountain_car_set_state,
        ref="mountaincar",
    )


class ToGym(gymnasium.Env):
    """Expose a :class:`LabelledEnv` as a ``gymnasium.Env``.

    Observations are the states (``Box`` of float64 over the env's ``bounds()`` when it has
    them), actions are ``Discrete(len(actions))``, the reward is ``reward_fn(labels)``
    (default 0) and ``info["labels"]`` is the set of label names that hold in the new state
    (``info["label_vector"]`` the same as a bool array).  Episodes never terminate; they are
    truncated after ``max_episode_steps`` when given.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        env: LabelledEnv,
        seed: int | None = None,
        *,
        max_episode_steps: int | None = None,
        reward_fn: Callable[[frozenset[str]], float] | None = None,
    ) -> None:
        super().__init__()
        self.env = env
        bounds = getattr(env, "bounds", None)
        if callable(bounds):
            lo, hi = bounds()
        else:
            lo, hi = np.full(env.state_dim, -np.inf), np.full(env.state_dim, np.inf)
        self.observation_space = spaces.Box(
            low=np.asarray(lo, dtype=np.float64),
            high=np.asarray(hi, dtype=np.float64),
            shape=(env.state_dim,),
            dtype=np.float64,
        )
        self.action_space = spaces.Discrete(env.num_actions)
        self.max_episode_steps = max_episode_steps
        self.reward_fn = reward_fn
        self._state: np.ndarray | None = None
        self._t = 0
        if seed is not None:
            self.reset(seed=seed)

    def _info(self, state: np.ndarray) -> dict[str, Any]:
        vec = self.env.labels_batch(state.reshape(1, -1))[0]
        names = frozenset(n for n, v in zip(self.env.label_names, vec, strict=True) if v)
        return {"labels": names, "label_vector": vec}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._state = self.env.reset_batch(1, self.np_random)[0].astype(np.float64)
        self._t = 0
        return self._state.copy(), self._info(self._state)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise EnvError("ToGym: call reset() before step()")
        if not self.action_space.contains(action):
            raise EnvError(
                f"ToGym: invalid action {action!r} (expected 0..{self.env.num_actions - 1})"
            )
        a = np.array([int(action)], dtype=np.int64)
        self._state = self.env.step_batch(self._state.reshape(1, -1), a, self.np_random)[0]
        self._t += 1
        info = self._info(self._state)
        reward = float(self.reward_fn(info["labels"])) if self.reward_fn else 0.0
        truncated = self.max_episode_steps is not None and self._t >= self.max_episode_steps
        return self._state.copy(), reward, False, truncated, info
