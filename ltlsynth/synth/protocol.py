"""What the learners read of a product and its environment, typed (no ``Any``, no probing).

:class:`ltlsynth.product.Product` is the one implementation; tests build small products of
their own.  A Protocol rather than the class itself, so that the learners depend on the
interface only (and stay importable without the product's translation machinery).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from ltlsynth.automata.automaton import Automaton
    from ltlsynth.product import ProductBatch, RewardConfig, StepResult

__all__ = ["BoundedEnv", "EnvLike", "ProductLike"]


class EnvLike(Protocol):
    """A labelled environment, batched (:class:`ltlsynth.envs.base.LabelledEnv`)."""

    state_dim: int
    #: An action whose successor is the state itself, or None (``LabelledEnv.idle_action``).
    idle_action: int | None

    @property
    def actions(self) -> Sequence[str]: ...

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray: ...

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray: ...

    def labels_batch(self, states: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class BoundedEnv(Protocol):
    """An environment that declares a box holding every reachable state."""

    def bounds(self) -> tuple[np.ndarray, np.ndarray]: ...


class ProductLike(Protocol):
    """The on-the-fly product ``env ⊗ LDBA`` with the accepting-frontier reward."""

    @property
    def env(self) -> EnvLike: ...

    automaton: Automaton
    binding: Mapping[str, str]
    reward: RewardConfig
    num_q: int
    num_actions: int
    num_env_actions: int
    #: ``delta[q, v]``: the successor on letter v (-1: none); ``marks[q, v]``: its sets.
    delta: np.ndarray
    marks: np.ndarray
    #: ``jump_targets[q, i]``: the target of ε-jump i at q (-1: none).
    jump_targets: np.ndarray
    #: ``dead[q]``: no accepting cycle is reachable from q.
    dead: np.ndarray
    #: The automaton states with an accepting edge.
    accepting_states: tuple[int, ...]

    def backward_order(self) -> list[int]: ...

    def action_mask(self, q: np.ndarray) -> np.ndarray: ...

    def labels_to_valuation(self, labels: np.ndarray) -> np.ndarray: ...

    def reset(self, n: int, rng: np.random.Generator) -> ProductBatch: ...

    def step(
        self, batch: ProductBatch, actions: np.ndarray, rng: np.random.Generator
    ) -> StepResult: ...
