"""The labelled continuous-state MDP protocol (LCNFQ, Def. 2.1).

An environment has states in R^n, a finite set of named actions, a start distribution and a
labelling L: S -> 2^AP given as a fixed tuple of label names.  The batched methods are the
primary interface: training and checking simulate thousands of runs at once with numpy.  The
per-step methods (:meth:`reset`, :meth:`step`, :meth:`labels`) are derived from them.

Optional members, looked up with ``getattr`` by their users (so wrappers that forward
unknown attributes keep working): ``bounds() -> (lo, hi)``, a box holding every reachable
state (used for gymnasium observation spaces and plots); ``start_state``, the fixed start
point or None when the start is a distribution; ``label_clearance(states)``, ``float[N]``
or None, a lower bound on each state's distance to the nearest point where its labels may
change (the idle rule's stay margin reads it, and probes the labels around a state where
an env has none); ``exact_value(formula) -> float | None``, the known optimal
satisfaction probability from the start (the small tasks of :mod:`ltlsynth.envs.tasks`),
and ``bounded_value(formula, horizon)``, the same for the H-step bounded property.

An env whose kernel and labels can be bounded over boxes also implements
:class:`IntervalEnv` (the sound certificate's interval abstraction reads it).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["IntervalEnv", "LabelledEnv"]


class LabelledEnv(ABC):
    """A labelled continuous-state MDP with a finite action set."""

    #: Dimension n of the state space R^n.
    state_dim: int
    #: Action names; an action is its index in this tuple.
    actions: tuple[str, ...]
    #: Label names; ``labels_batch`` returns one column per name, in this order.
    label_names: tuple[str, ...]
    #: A short reference that :func:`ltlsynth.envs.registry.load_env` resolves again
    #: (a registry name, a map path, or ``package.module:factory``).
    ref: str = ""
    #: An *idle* action: one whose successor is the state itself, up to a jitter far below
    #: the scale of the labelled regions (a rover's "stay"); None when the env has none.
    #: A learner may read the env's transition for it from any state it has seen without
    #: taking it (LCNFQ's idle rows, :func:`ltlsynth.synth.experience.with_idle_rows`).
    idle_action: int | None = None
    #: The farthest one step of the idle action moves the state (the rover's "stay" disc
    #: radius); 0 when it keeps the state exactly.  The idle rule keeps a margin from
    #: every label change that this jitter could not cross within a run
    #: (:func:`ltlsynth.synth.idle.stay_margin`).
    idle_jitter: float = 0.0

    @property
    def num_actions(self) -> int:
        """The number of actions."""
        return len(self.actions)

    @abstractmethod
    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` start states, shape ``(n, state_dim)``, float64."""

    @abstractmethod
    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Return successor states, shape ``(N, state_dim)``, for ``actions`` (int, shape (N,))."""

    @abstractmethod
    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        """Return the labelling as ``bool[N, len(label_names)]``."""

    # ------------------------------------------------------------------ per-step forms
    def reset(self, seed: int | None = None) -> np.ndarray:
        """Draw one start state."""
        return self.reset_batch(1, np.random.default_rng(seed))[0]

    def step(
        self, state: np.ndarray, action: int, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """Return one successor state of ``state`` under ``action``."""
        rng = rng if rng is not None else np.random.default_rng()
        s = np.asarray(state, dtype=np.float64).reshape(1, self.state_dim)
        return self.step_batch(s, np.array([action], dtype=np.int64), rng)[0]

    def labels(self, state: np.ndarray) -> frozenset[str]:
        """Return L(s) as a set of label names."""
        row = self.labels_batch(np.asarray(state, dtype=np.float64).reshape(1, self.state_dim))[0]
        return frozenset(n for n, v in zip(self.label_names, row, strict=True) if v)

    def label_index(self, names: Sequence[str]) -> np.ndarray:
        """Column indices of ``names`` in :attr:`label_names` (KeyError on an unknown name)."""
        index = {n: i for i, n in enumerate(self.label_names)}
        return np.array([index[n] for n in names], dtype=np.int64)


@runtime_checkable
class IntervalEnv(Protocol):
    """Sound bounds of an env's kernel and labels over boxes (no sampling anywhere).

    Boxes are ``float64`` arrays ``lo``, ``hi`` of shape ``[M, d]``, **closed**:
    ``{x : lo <= x <= hi}``.  Every bound is about the env's own ``step_batch`` and
    ``labels_batch`` in exact arithmetic.  An env that cannot bound its dynamics soundly
    raises :class:`ltlsynth.errors.EnvError` naming the reason.
    """

    label_names: tuple[str, ...]

    def successor_box(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(lo', hi')``, ``[M, d]`` each: box m' holds every successor ``s'`` of every
        ``s`` in box m under ``action``, except for a tail (Gaussian noise) of probability at
        most the one ``interval_kernel`` counts in ``rest``."""
        ...

    def interval_kernel(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        action: int,
        ptr: np.ndarray,
        cell_lo: np.ndarray,
        cell_hi: np.ndarray,
        *,
        half_open: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Bound the transition probabilities from each source box to its candidate cells.

        Source box m's candidate cells are entries ``ptr[m]:ptr[m+1]`` of ``cell_lo`` /
        ``cell_hi`` (``[E, d]``, closed boxes with disjoint interiors).  Returns
        ``(low[E], up[E], rest_low[M], rest_up[M])`` such that for every ``s`` in box m::

            low[e]  <= P(s' in interior(cell e) | s, a)
            up[e]   >= P(s' in cell e | s, a)
            rest_low[m] <= P(s' outside every candidate cell of m)
            rest_up[m]  >= P(s' outside the interiors of every candidate cell of m)

        and ``0 <= low <= up <= 1``.  With ``half_open=True`` every box (source and cell)
        means instead, per coordinate i, the interval ``[lo_i, hi_i)``, closed at ``hi_i``
        where ``hi_i`` is the env's upper edge in that coordinate or ``lo_i == hi_i``, and
        open at ``lo_i`` where ``lo_i`` is that edge and ``hi_i > lo_i``; then a grid whose
        lines include the edges partitions space exactly, and ``low[e] <= P(s' in cell e)
        <= up[e]`` and ``rest_low <= P(s' in no cell) <= rest_up`` hold for every ``s`` of
        the half-open source box.  Without it, a move that keeps a coordinate fixed has
        ``low = 0`` whenever the source box touches the cell's edge, since a source point
        on the edge moves along it.
        """
        ...

    def box_labels(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(must, may)``, ``bool[M, L]`` over :attr:`label_names`: ``must[m, l]``
        implies label l holds at every point of box m; ``not may[m, l]`` implies it holds
        at no point of box m (so ``must`` implies ``may``)."""
        ...
