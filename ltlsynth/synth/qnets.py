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

Value map.  The nets output *scores* z, which are what is fitted; the value is ``Q = m(z)``.
With ``value_map="identity"`` (the paper's) ``Q = z``.  With ``value_map="log"`` the nets fit
``z = log(Q + c)``, ``Q = exp(z) - c`` (``c = value_offset > 0``): the logarithmic mapping of
van Seijen, Fatemi, Tavakoli, "Using a Logarithmic Mapping to Enable Lower Discount Factors
in Reinforcement Learning" (NeurIPS 2019), for non-negative values.  A discounted value
shrinks by the factor γ per step away from the reward, so in value space the action gaps far
from the goal are tiny next to the fitting error near it; in log space every step is the
same gap ``log γ``, and a squared-error fit spends its precision evenly along the way.  The
map is monotone, so the greedy action of the scores is the greedy action of the values.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from ltlsynth import config as C

__all__ = ["ACTIVATIONS", "VALUE_MAPS", "QNets", "masked_argmax", "masked_max", "masked_values"]

ACTIVATIONS = ("tanh", "relu")
VALUE_MAPS = ("identity", "log")
#: Up to this many automaton states :meth:`QNets.forward` evaluates every net on every row.
DENSE_MAX_Q = 16


class QNets(nn.Module):
    """``num_q`` one-hidden-layer MLPs ``R^state_dim -> R^num_actions``, one per automaton state.

    ``low``/``high`` give the box the inputs are scaled from (to [-1, 1]); dimensions with
    ``high == low`` are only shifted.  Weights are drawn from ``generator`` (a seeded
    ``torch.Generator``) with the usual fan-in uniform initialisation, so construction is
    deterministic; with ``zero_output`` the output layer starts at zero weights and every
    value at 0.  ``value_map``/``value_offset``: see the module docstring.
    """

    def __init__(
        self,
        num_q: int,
        state_dim: int,
        num_actions: int,
        hidden: int = C.HIDDEN,
        *,
        activation: str = "tanh",
        low: np.ndarray | None = None,
        high: np.ndarray | None = None,
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float32,
        zero_output: bool = False,
        value_map: str = "identity",
        value_offset: float = 1.0,
        survival: bool = False,
    ) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, not {activation!r}")
        if value_map not in VALUE_MAPS:
            raise ValueError(f"value_map must be one of {VALUE_MAPS}, not {value_map!r}")
        if not (math.isfinite(value_offset) and value_offset > 0):
            raise ValueError("value_offset must be a finite number > 0")
        self.value_map = value_map
        self.value_offset = float(value_offset)
        #: The Huber threshold of :meth:`fit_loss` (None: plain squares); not part of the
        #: architecture (only the fit reads it).
        self.clip: float | None = None
        #: With the log map, fit the squared error in log space (:meth:`fit_error`) instead
        #: of the relative error; set by the trainer, not part of the architecture.
        self.log_fit: bool = False
        #: With the log map, fit targets worth at most the offset c (a run that dies or is
        #: trapped: no reward ahead) by the squared error in log space, the others by the
        #: relative error; set by the trainer, not part of the architecture.
        self.floor_fit: bool = False

        if min(num_q, state_dim, num_actions, hidden) < 1:
            raise ValueError("num_q, state_dim, num_actions and hidden must be positive")
        self.num_q, self.state_dim, self.num_actions, self.hidden = (
            num_q,
            state_dim,
            num_actions,
            hidden,
        )
        self.activation = activation
        #: Survival factorisation (:meth:`combine`): each net has a second output per action,
        #: the logit of "this move ends in the rejecting sink or a dead automaton state".
        self.survival = bool(survival)
        outputs = num_actions * (2 if self.survival else 1)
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
            self.w2 = nn.Parameter(torch.zeros((num_q, hidden, outputs), dtype=dtype))
            zero = float(self.to_score(torch.zeros((), dtype=dtype)))
            b2 = torch.full((num_q, outputs), zero, dtype=dtype)
            b2[:, num_actions:] = 0.0  # death logits: even odds until the data speak
            self.b2 = nn.Parameter(b2)
        else:
            self.w2 = uniform((num_q, hidden, outputs), hidden)
            self.b2 = uniform((num_q, outputs), hidden)

    def to_value(self, z: torch.Tensor) -> torch.Tensor:
        """Scores (what the nets output) to values: the value map (module docstring)."""
        if self.value_map == "log":
            return torch.exp(z) - self.value_offset
        return z

    def to_score(self, v: torch.Tensor) -> torch.Tensor:
        """Values to scores, the inverse of :meth:`to_value` (values below ``-c`` are clipped)."""
        if self.value_map == "log":
            return torch.log((v + self.value_offset).clamp(min=1e-30))
        return v

    def fit_error(self, z: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """The residual whose square the fit minimises, for scores ``z`` and value targets.

        Identity map: ``z - target``.  Log map: the *relative* error
        ``(Q - target) / (Q + c)`` with the denominator held fixed (no gradient through it),
        so the gradient with respect to the score is ``2 (Q - target) / (Q + c)``: a fit
        with precision relative to the value's own scale whose stationary point is the mean
        target, not the geometric mean that a squared error on ``log(target + c)`` would
        give (that one shrinks every backup of a stochastic transition).
        """
        if self.value_map == "log":
            if self.log_fit:
                return z - torch.log((target + self.value_offset).clamp(min=1e-30))
            scale = torch.exp(z)
            rel = (scale - self.value_offset - target) / scale.detach()
            if self.floor_fit:
                # The relative error of an overestimated zero target is at most 1 however
                # wrong the value is, so a few rows into a trap cannot pull down a smooth
                # net that its neighbours' positive targets hold up (docs/lcnfq.md,
                # "Why Exp 1 seeds fail").  In log space they pull by log(Q / c).
                low = target <= self.value_offset
                logerr = z - torch.log((target + self.value_offset).clamp(min=1e-30))
                return torch.where(low, logerr, rel)
            return rel
        return z - target

    def fit_loss(self, z: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """The per-row loss of the fit: the squared :meth:`fit_error`, Huber beyond ``clip``.

        With ``clip`` (set by the trainer) the loss is quadratic for residuals within
        ``clip`` and linear beyond (Huber 1964), so no row pulls on the shared weights with
        more than ``clip`` times the force of a row fitted within a factor of two.  For the
        log map this matters: the relative error of an underestimate ``(Q - y) / (Q + c)``
        is unbounded as Q -> 0 while that of an overestimate is at most 1, so without a
        clip the rows near the goal that are still underestimated dominate Rprop's gradient
        signs and lift every value of the net, far from the goal too (a start state valued
        like the goal, a greedy policy that stays put).
        """
        err = self.fit_error(z, target)
        if self.clip is None:
            return err**2
        return (
            torch.nn.functional.huber_loss(
                err, torch.zeros_like(err), reduction="none", delta=self.clip
            )
            * 2.0
        )

    def _act(self, h: torch.Tensor) -> torch.Tensor:
        return torch.tanh(h) if self.activation == "tanh" else torch.relu(h)

    def normalise(self, s: torch.Tensor) -> torch.Tensor:
        """Scale raw env states to about [-1, 1]."""
        return (s - self.centre) * self.inv_half

    def head(self, x: torch.Tensor, states: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`forward_all` on states already :meth:`normalise`-d (the fit reuses them)."""
        raw = self.raw_head(x, states)
        if not self.survival:
            return raw
        a = self.num_actions
        return self.combine(raw[..., :a], raw[..., a:])

    def combine(self, z: torch.Tensor, logit: torch.Tensor) -> torch.Tensor:
        """The score of ``Q = P(alive) * Q_alive`` from a value score and a death logit.

        Survival factorisation: a move either ends in the rejecting sink or in a dead
        automaton state (value 0, known from the automaton) or it does not, so
        ``E[target] = (1 - p_dead) * E[target | alive]``.  The value output is fitted on the
        rows that stay alive only, and the death logit by logistic regression on all rows
        (:func:`ltlsynth.synth.packing.losses`).  A smooth net fitted on mixed zero and
        positive targets draws a wall of the unsafe trap as a gentle dip; the two outputs
        keep the wall out of the value regression, and the classifier's log loss marks it.
        This is the safety critic of constrained RL (Srinivasan et al., "Learning to be
        Safe", 2020; Thananjeyan et al., "Recovery RL", RA-L 2021), for the value 0 that
        the automaton fixes.
        """
        alive = torch.sigmoid(-logit)
        if self.value_map == "log":
            c = self.value_offset
            v = (torch.exp(z) - c).clamp(min=0.0) * alive
            return torch.log(v + c)
        return z * alive

    def raw_head(self, x: torch.Tensor, states: torch.Tensor | None = None) -> torch.Tensor:
        """The nets' raw outputs on normalised states (with ``survival``: scores, then logits)."""
        w1: torch.Tensor
        b1: torch.Tensor
        w2: torch.Tensor
        b2: torch.Tensor
        if states is None:
            w1, b1, w2, b2 = self.w1, self.b1, self.w2, self.b2
        else:
            w1, b1, w2, b2 = self.w1[states], self.b1[states], self.w2[states], self.b2[states]
        # In place on the fresh products (nothing autograd saved is overwritten: a matmul
        # keeps its inputs, tanh/relu their own result): the same values, fewer big buffers.
        h = torch.matmul(x, w1).add_(b1[:, None, :])
        h = h.tanh_() if self.activation == "tanh" else h.relu_()
        return torch.matmul(h, w2).add_(b2[:, None, :])

    def forward(self, s: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """Return the values ``B_{q[i]}(s[i])`` for each row: shape ``[N, num_actions]``.

        ``s`` is ``[N, state_dim]`` (raw env states), ``q`` is ``[N]`` (long).  With few
        automaton states every net is evaluated on every row (dense batched matmuls) and the
        wanted rows are gathered; with many, the weights are gathered per row.  Both give
        the same values; the first is several times faster for small batches.
        """
        if self.num_q <= DENSE_MAX_Q:
            out = self.forward_all(s)  # [Q, N, A]
            idx = q.long().view(1, -1, 1).expand(1, -1, self.num_actions)
            return self.to_value(out.gather(0, idx).squeeze(0))
        x = self.normalise(s)
        h = self._act(torch.einsum("ni,nih->nh", x, self.w1[q]) + self.b1[q])
        out = torch.einsum("nh,nha->na", h, self.w2[q]) + self.b2[q]
        if self.survival:
            out = self.combine(out[:, : self.num_actions], out[:, self.num_actions :])
        return self.to_value(out)

    def forward_grouped(self, s: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """:meth:`forward`, the same floats, evaluating only the nets of the states in ``q``.

        :meth:`forward` evaluates every net on every row (``num_q`` times the work when the
        runs are in one automaton state, as greedy test runs mostly are).  Here each net
        present in ``q`` runs on its own rows.  That gives :meth:`forward`'s floats because
        BLAS computes each row of a matrix product alike whatever the other rows are
        (``tests/test_packing.py`` checks it), with two exceptions, both avoided: torch's
        batched matmul, which :meth:`forward` uses, multiplies small pairs (rows x inner x
        columns < 400) by a loop of its own instead of BLAS, so small batches go to
        :meth:`forward`; and BLAS multiplies a single row by its matrix-vector kernel, so
        a net with one row evaluates it twice.
        """
        n = s.shape[0]
        if (
            self.num_q > DENSE_MAX_Q
            or n < 2
            or n * self.state_dim * self.hidden < 400
            or n * self.hidden * self.num_actions < 400
        ):
            return self.forward(s, q)
        x = self.normalise(s)
        present = torch.unique(q)
        if present.numel() == 1:
            return self.to_value(self.head_one(x, int(present[0])))
        out = torch.empty((n, self.num_actions), dtype=x.dtype, device=x.device)
        for qq in present.tolist():
            idx = (q == qq).nonzero().squeeze(1)
            rows = idx if idx.numel() > 1 else idx.repeat(2)
            out[idx] = self.to_value(self.head_one(x[rows], qq))[: idx.numel()]
        return out

    def forward_all(self, s: torch.Tensor, states: torch.Tensor | None = None) -> torch.Tensor:
        """Return the scores of every automaton state's net on every row: ``[num_q, N, A]``.

        With ``states`` (long ``[K]``) only those nets, in that order: ``[K, N, A]``.  ``s`` is
        ``[N, n]`` (the same rows for every net) or ``[K, N, n]`` (rows of their own per net,
        as the packed pattern batches of :mod:`ltlsynth.synth.lcnfq` have).  These are scores,
        the fitted outputs; :meth:`to_value` maps them to values.
        """
        return self.head(self.normalise(s), states)

    def forward_one(self, s: torch.Tensor, q: int) -> torch.Tensor:
        """The scores of net ``q`` on a batch of states (plain matmul; :meth:`to_value` maps)."""
        x = self.normalise(s)
        h = self._act(x @ self.w1[q] + self.b1[q])
        out = h @ self.w2[q] + self.b2[q]
        if self.survival:
            out = self.combine(out[:, : self.num_actions], out[:, self.num_actions :])
        return out

    def head_one(self, x: torch.Tensor, q: int, out: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`forward_one` on rows already :meth:`normalise`-d; ``out``: the hidden buffer.

        The same ops as :meth:`forward_one` (the hidden layer in place in ``out``, shape
        ``[N, hidden]``), so the same floats, without allocating the hidden layer.
        """
        h = torch.mm(x, self.w1[q], out=out) if out is not None else x @ self.w1[q]
        h.add_(self.b1[q])
        h = h.tanh_() if self.activation == "tanh" else h.relu_()
        z = h @ self.w2[q] + self.b2[q]
        if self.survival:
            return self.combine(z[:, : self.num_actions], z[:, self.num_actions :])
        return z

    def config(self) -> dict[str, int | str | float]:
        """The constructor arguments that fix the architecture (for the policy file)."""
        return {
            "num_q": self.num_q,
            "state_dim": self.state_dim,
            "num_actions": self.num_actions,
            "hidden": self.hidden,
            "activation": self.activation,
            "value_map": self.value_map,
            "value_offset": self.value_offset,
            "survival": self.survival,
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


def masked_values(vals: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``vals`` with the actions that ``mask`` (same shape, or broadcastable) forbids at -inf."""
    return torch.where(mask, vals, -math.inf)


def masked_max(vals: torch.Tensor, mask: torch.Tensor, empty: float = 0.0) -> torch.Tensor:
    """``max`` over the last axis of the valid actions; ``empty`` where none is valid."""
    best = masked_values(vals, mask).max(dim=-1).values
    return torch.where(torch.isfinite(best), best, torch.full_like(best, empty))


def masked_argmax(vals: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The first valid action of largest value along the last axis (ties: the lowest)."""
    return masked_values(vals, mask).argmax(dim=-1)
