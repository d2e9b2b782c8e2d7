"""The LCNFQ Q-function: one one-hidden-layer MLP B_q per automaton state, batched.

Hasanbeig, Abate, Kroening, *Logically-Constrained Neural Fitted Q-iteration* (arXiv
1809.07823), Section 3: n = |Q| separate perceptrons with one hidden layer, B_q standing for
the local Q-function at automaton state q.  They are held here as ONE module whose weights have
a leading automaton-state axis (``w1: [Q, in, H]``, ``w2: [Q, H, A]``), so a batch of product
states with mixed automaton states is evaluated by a single gathered batched matmul.

Design choice: NFQ (Riedmiller 2005) fits a net ``(s, a) -> R``; here each B_q maps ``s`` to
the vector of the values of *all* actions at once (a vector head).  Both represent the same
function family up to how the action enters the first layer; the vector head needs one forward
pass per state instead of one per (state, action) pair, which makes the ``max_a'`` of the
targets and the greedy policy cheap.

Inputs are scaled to about [-1, 1] by an affine map fixed at construction (from the env's
bounds or from data): Rprop's sign-based steps assume inputs of unit order.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

__all__ = ["ACTIVATIONS", "QNets"]

ACTIVATIONS = ("tanh", "relu")
#: Up to this many automaton states :meth:`QNets.forward` evaluates every net on every row.
DENSE_MAX_Q = 16


class QNets(nn.Module):
    """``num_q`` one-hidden-layer MLPs ``R^state_dim -> R^num_actions``, one per automaton state.

    ``low``/``high`` give the box the inputs are scaled from (to [-1, 1]); dimensions with
    ``high == low`` are only shifted.  Weights are drawn from ``generator`` (a seeded
    ``torch.Generator``) with the usual fan-in uniform initialisation, so construction is
    deterministic; with ``zero_output`` the output layer starts at zero (all values 0).
    """

    def __init__(
        self,
        num_q: int,
        state_dim: int,
        num_actions: int,
        hidden: int = 32,
        *,
        activation: str = "tanh",
        low: np.ndarray | None = None,
        high: np.ndarray | None = None,
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float32,
        zero_output: bool = False,
    ) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, not {activation!r}")
        if min(num_q, state_dim, num_actions, hidden) < 1:
            raise ValueError("num_q, state_dim, num_actions and hidden must be positive")
        self.num_q, self.state_dim, self.num_actions, self.hidden = (
            num_q,
            state_dim,
            num_actions,
            hidden,
        )
        self.activation = activation
        lo = np.zeros(state_dim) if low is None else np.asarray(low, dtype=np.float64)
        hi = np.ones(state_dim) if high is None else np.asarray(high, dtype=np.float64)
        if lo.shape != (state_dim,) or hi.shape != (state_dim,):
            raise ValueError("low/high must have shape (state_dim,)")
        centre = (lo + hi) / 2.0
        half = (hi - lo) / 2.0
        half = np.where(half > 0, half, 1.0)
        self.centre: torch.Tensor
        self.inv_half: torch.Tensor
        self.register_buffer("centre", torch.as_tensor(centre, dtype=dtype))
        self.register_buffer("inv_half", torch.as_tensor(1.0 / half, dtype=dtype))

        def uniform(shape: tuple[int, ...], fan_in: int) -> nn.Parameter:
            bound = 1.0 / math.sqrt(fan_in)
            t = torch.empty(shape, dtype=dtype).uniform_(-bound, bound, generator=generator)
            return nn.Parameter(t)

        self.w1 = uniform((num_q, state_dim, hidden), state_dim)
        self.b1 = uniform((num_q, hidden), state_dim)
        if zero_output:
            # Every B_q starts at exactly 0, the lower end of the value range (rewards are
            # >= 0).  With the vector head an action's output column is only moved by the
            # targets of that action, so an action never tried in a region does not inherit
            # optimistic values there: no extrapolated max feeds on itself in fitted Q-iteration.
            self.w2 = nn.Parameter(torch.zeros((num_q, hidden, num_actions), dtype=dtype))
            self.b2 = nn.Parameter(torch.zeros((num_q, num_actions), dtype=dtype))
        else:
            self.w2 = uniform((num_q, hidden, num_actions), hidden)
            self.b2 = uniform((num_q, num_actions), hidden)

    def _act(self, h: torch.Tensor) -> torch.Tensor:
        return torch.tanh(h) if self.activation == "tanh" else torch.relu(h)

    def normalise(self, s: torch.Tensor) -> torch.Tensor:
        """Scale raw env states to about [-1, 1]."""
        return (s - self.centre) * self.inv_half

    def forward(self, s: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """Return ``B_{q[i]}(s[i])`` for each row: shape ``[N, num_actions]``.

        ``s`` is ``[N, state_dim]`` (raw env states), ``q`` is ``[N]`` (long).  With few
        automaton states every net is evaluated on every row (dense batched matmuls) and the
        wanted rows are gathered; with many, the weights are gathered per row.  Both give
        the same values; the first is several times faster for small batches.
        """
        if self.num_q <= DENSE_MAX_Q:
            out = self.forward_all(s)  # [Q, N, A]
            idx = q.long().view(1, -1, 1).expand(1, -1, self.num_actions)
            return out.gather(0, idx).squeeze(0)
        x = self.normalise(s)
        h = self._act(torch.einsum("ni,nih->nh", x, self.w1[q]) + self.b1[q])
        return torch.einsum("nh,nha->na", h, self.w2[q]) + self.b2[q]

    def forward_all(self, s: torch.Tensor, states: torch.Tensor | None = None) -> torch.Tensor:
        """Return ``B_q(s)`` for every automaton state q and every row: ``[num_q, N, A]``.

        With ``states`` (long ``[K]``) only those nets, in that order: ``[K, N, A]``.  The
        counterfactual fit of :mod:`ltlsynth.synth.lcnfq` trains every net on the same env
        states, so this one batched pass is its whole forward computation.
        """
        x = self.normalise(s)
        w1: torch.Tensor
        b1: torch.Tensor
        w2: torch.Tensor
        b2: torch.Tensor
        if states is None:
            w1, b1, w2, b2 = self.w1, self.b1, self.w2, self.b2
        else:
            w1, b1, w2, b2 = self.w1[states], self.b1[states], self.w2[states], self.b2[states]
        h = self._act(torch.matmul(x, w1) + b1[:, None, :])
        return torch.matmul(h, w2) + b2[:, None, :]

    def forward_one(self, s: torch.Tensor, q: int) -> torch.Tensor:
        """Return ``B_q(s)`` for a batch of states all at automaton state ``q`` (plain matmul)."""
        x = self.normalise(s)
        h = self._act(x @ self.w1[q] + self.b1[q])
        return h @ self.w2[q] + self.b2[q]

    def config(self) -> dict[str, int | str]:
        """The constructor arguments that fix the architecture (for the policy file)."""
        return {
            "num_q": self.num_q,
            "state_dim": self.state_dim,
            "num_actions": self.num_actions,
            "hidden": self.hidden,
            "activation": self.activation,
        }

    def set_input_box(self, low: np.ndarray, high: np.ndarray) -> None:
        """Replace the box the inputs are scaled from."""
        lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        half = np.where(hi > lo, (hi - lo) / 2.0, 1.0)
        with torch.no_grad():
            self.centre.copy_(torch.as_tensor((lo + hi) / 2.0, dtype=self.centre.dtype))
            self.inv_half.copy_(torch.as_tensor(1.0 / half, dtype=self.inv_half.dtype))

    def input_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The ``(low, high)`` box the inputs are scaled from."""
        centre = self.centre.detach().cpu().double().numpy()
        half = 1.0 / self.inv_half.detach().cpu().double().numpy()
        return centre - half, centre + half
