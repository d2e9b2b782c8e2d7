"""The idle action's value where the automaton knows it: a choice rule for greedy policies.

An environment may declare an *idle* action, one whose successor is the state itself up to
a jitter far below a move (:attr:`ltlsynth.envs.base.LabelledEnv.idle_action`, a rover's
"stay").  In the product, idling at ``(s, q)`` reads the letter ``L(s)`` again from ``q``.
Where that letter loops on ``q``, the Bellman equation gives the idle action's value
exactly, whatever a fitted net says:

* **a loop that closes no accepting cycle** (no marks): ``Q(s, idle) = γ·V(s) <= V(s)``, so
  idling is never better than the best other action, and it is strictly worse wherever
  ``V(s) > 0``.  The rule takes the best other action;
* **a loop that marks every acceptance set**: every idle step is an accepting-frontier hit,
  so ``Q(s, idle) = r_p / (1 - γ)``, the largest value any action can have.  Idling is
  optimal, and the rule takes it;
* a letter on which ``q`` has no edge, or an edge into a dead state, ends the run
  (value 0): the rule takes the best other action.

Everywhere else (the letter moves ``q`` elsewhere, or the loop marks only some sets of a
generalised condition) the idle action keeps its fitted value.

Why at the choice and not in the fit: a fitted net extrapolates the idle column where the
data hold no idle row, and greedy runs then stall on an overvalued "stay" (traced on Mars
Experiment 1, ``docs/lcnfq.md``).  Adding idle rows to the fit
(:func:`ltlsynth.synth.experience.with_idle_rows`) fixes the column but changes every
other value too; the rule changes the choice only where the automaton settles the value.
"""

from __future__ import annotations

import numpy as np
import torch

from ltlsynth.synth.protocol import ProductLike

__all__ = ["BEST", "FITTED", "WORST", "IdleRule", "idle_codes"]

#: Codes of :func:`idle_codes`: keep the fitted value, never idle, always idle.
FITTED, WORST, BEST = 0, -1, 1


def idle_codes(delta: np.ndarray, marks: np.ndarray, dead: np.ndarray, full: int) -> np.ndarray:
    """``int8[num_q, num_letters]``: what idling on letter ``v`` in state ``q`` is worth.

    ``delta[q, v]`` is the successor (-1: no edge), ``marks[q, v]`` its acceptance bitmask,
    ``dead[q]`` whether no accepting cycle is reachable from ``q``, ``full`` the bitmask of
    all sets.  See the module docstring for the three codes.
    """
    delta = np.asarray(delta, dtype=np.int64)
    marks = np.asarray(marks, dtype=np.int64)
    dead = np.asarray(dead, dtype=bool)
    nq = delta.shape[0]
    codes = np.full(delta.shape, FITTED, dtype=np.int8)
    loop = delta == np.arange(nq)[:, None]
    ends = (delta < 0) | np.where(delta >= 0, dead[np.clip(delta, 0, None)], False)
    codes[loop & ((marks & full) == full)] = BEST
    codes[loop & (marks == 0)] = WORST
    codes[ends] = WORST  # an edge into the sink or a dead state ends the run, loop or not
    return codes


class IdleRule:
    """The idle rule for one product: adjusts the idle column of a batch of action values."""

    def __init__(
        self, product: ProductLike, idle: int, *, take_accepting_loops: bool = False
    ) -> None:
        """``take_accepting_loops``: also take the idle action on a loop marking every set
        (measured and left off: the stay jitter carries runs at a region's rim out of it,
        ``docs/lcnfq.md``)."""
        if not 0 <= idle < product.num_env_actions:
            raise ValueError(f"idle action {idle} is not an environment action")
        self.idle = int(idle)
        self.use_best = take_accepting_loops
        full = (1 << max(product.automaton.num_sets, 1)) - 1
        self.codes = idle_codes(product.delta, product.marks, product.dead, full)
        self._labels = product.env.labels_batch
        self._letters = product.labels_to_valuation

    @classmethod
    def of(cls, product: ProductLike) -> IdleRule | None:
        """The rule for ``product``'s env, or None when the env declares no idle action."""
        idle = product.env.idle_action
        return None if idle is None else cls(product, int(idle))

    def row_codes(self, states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        """The code of idling at each ``(s, q)`` (``q >= 0``)."""
        letters = np.asarray(self._letters(self._labels(np.asarray(states))), dtype=np.int64)
        return self.codes[np.asarray(qs, dtype=np.int64), letters]

    def apply(self, vals: torch.Tensor, states: np.ndarray, qs: np.ndarray) -> torch.Tensor:
        """``vals`` ``[N, A]`` (masked: -inf at invalid actions) with the idle column ruled.

        WORST puts the idle action below every valid other action (it stays chosen only
        where it is the one valid action).  Only the rows where the idle action would win
        read their letters (the env's labels), so a choice that rarely idles costs little.
        """
        if self.use_best:
            rows = torch.arange(vals.shape[0], device=vals.device)
        else:
            rows = torch.nonzero(vals.argmax(dim=-1) == self.idle).flatten()
        if not rows.numel():
            return vals
        pick = rows.cpu().numpy()
        codes = torch.as_tensor(
            self.row_codes(np.asarray(states)[pick], np.asarray(qs)[pick]), device=vals.device
        )
        if not bool((codes != FITTED).any()):
            return vals
        out = vals.clone()
        sub = out[rows]
        col = sub[:, self.idle]
        valid = torch.isfinite(col)
        others = torch.cat([sub[:, : self.idle], sub[:, self.idle + 1 :]], dim=1)
        has_other = torch.isfinite(others).any(dim=1)
        worst = (codes == WORST) & valid & has_other
        if self.use_best:
            best = (codes == BEST) & valid
            col = torch.where(best, torch.full_like(col, torch.inf), col)
        out[rows, self.idle] = torch.where(worst, torch.full_like(col, -torch.inf), col)
        return out
