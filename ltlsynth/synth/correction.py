"""A local correction of fitted action values from their residuals on the experience.

The nets of LCNFQ are smooth over the whole input box.  Where the true value has a step (a
wall of unsafe terrain two kilometres thick beside a route), the fit draws its surface
through the step, and the greedy choice beside the wall reads the wrong side of it: on
Mars Experiment 1 the rows that end in the unsafe trap (target 0) are fitted at 0.42-0.49,
and "right" into the ridge's tip wins a near-tie against "up" (traced in ``docs/lcnfq.md``).

The correction reads that error off the data.  For each automaton state ``q``, env action
``a`` and cell ``c`` of a grid over the state box, it keeps the shrunk mean residual of the
fitted values on the counterfactual rows ``(s_i, q, a)`` with ``s_i`` in ``c``:

    corr(q, a, c) = Σ_i w_i (y_i - B_q(s_i, a)) / (Σ_i w_i + λ),

where ``y_i`` is the row's fitted Q-iteration target (from the same nets) and ``w_i`` its
consistency weight.  The corrected value is ``B_q(s, a) + corr(q, a, cell(s))``: a
piecewise-constant second stage fitted to what the first stage left over, the residual
step of boosting (Friedman, "Greedy function approximation", Ann. Statist. 2001), with a
ridge-like prior ``λ`` that keeps cells with few rows near the nets' own value.  Cells and
actions without rows are not corrected.

Only the greedy *choice* reads the corrected values; the fit and its bootstrap do not.
The trainer judges the corrected choice as a second candidate on the same test runs as the
plain one (``LcnfqConfig.correct_cell``), so a correction that does not help is not kept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ltlsynth.errors import PolicyError

__all__ = ["MAX_CELLS", "MAX_ROWS", "CellCorrection", "fit_correction"]

#: Most cells a correction grid may have (the product of its sides in cells, times |Q|).
MAX_CELLS = 2**52
#: Most (automaton state, cell) rows a correction may hold (a policy file's limit too).
MAX_ROWS = 5_000_000


@dataclass
class CellCorrection:
    """``corr(q, a, cell)`` as sorted keys ``q * cells + cell`` and rows of env-action values."""

    cell: float
    low: np.ndarray  # float64[n], the grid's corner
    dims: np.ndarray  # int64[n], cells per dimension
    num_q: int
    keys: np.ndarray  # int64[M], strictly increasing
    values: np.ndarray  # float32[M, A_env]

    @property
    def cells(self) -> int:
        """Cells of the grid (per automaton state)."""
        return int(np.prod(self.dims))

    def cell_index(self, s: np.ndarray) -> np.ndarray:
        """The flat cell of each state ``[N, n]`` (states outside the box: the nearest cell)."""
        idx = np.floor((np.asarray(s, dtype=np.float64) - self.low) / self.cell)
        idx = np.clip(idx, 0, self.dims - 1).astype(np.int64)
        return np.ravel_multi_index(tuple(idx.T), tuple(int(d) for d in self.dims))

    def lookup(self, s: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``corr`` for each row ``(s, q)``: ``float64[N, A_env]`` (0 where no row was seen)."""
        q = np.asarray(q, dtype=np.int64)
        out = np.zeros((q.shape[0], self.values.shape[1]))
        if not self.keys.size or not q.size:
            return out
        key = q * self.cells + self.cell_index(s)
        pos = np.minimum(np.searchsorted(self.keys, key), self.keys.size - 1)
        hit = self.keys[pos] == key
        out[hit] = self.values[pos[hit]]
        return out

    def apply(self, vals: torch.Tensor, s: np.ndarray, q: np.ndarray) -> torch.Tensor:
        """``vals`` ``[N, A]`` plus the correction on its first ``A_env`` (env) columns."""
        corr = torch.as_tensor(self.lookup(s, q), dtype=vals.dtype, device=vals.device)
        if not bool(corr.any()):
            return vals
        out = vals.clone()
        out[:, : corr.shape[1]] += corr
        return out

    def to_plain(self) -> dict[str, Any]:
        """The policy file's ``correction`` entry (tensors, numbers and lists only)."""
        return {
            "cell": float(self.cell),
            "low": [float(x) for x in self.low],
            "dims": [int(d) for d in self.dims],
            "num_q": int(self.num_q),
            "keys": torch.as_tensor(self.keys.copy()),
            "values": torch.as_tensor(self.values.copy()),
        }

    @classmethod
    def from_plain(
        cls, d: Mapping[str, Any], *, state_dim: int, num_q: int, num_env_actions: int, source: str
    ) -> CellCorrection:
        """Rebuild and check a ``correction`` entry; :class:`PolicyError` if anything is off."""

        def bad(why: str) -> PolicyError:
            return PolicyError(f"{source}: malformed correction ({why})")

        if not isinstance(d, Mapping):
            raise bad("not a dict")
        cell, low, dims = d.get("cell"), d.get("low"), d.get("dims")
        if isinstance(cell, bool) or not isinstance(cell, int | float):
            raise bad("cell must be a number")
        if not (math.isfinite(cell) and cell > 0):
            raise bad("cell must be a positive finite number")
        if not isinstance(low, list) or len(low) != state_dim:
            raise bad(f"low must list {state_dim} numbers")
        if any(isinstance(x, bool) or not isinstance(x, int | float) for x in low):
            raise bad("low must list numbers")
        if not all(math.isfinite(x) for x in low):
            raise bad("low must be finite")
        if not isinstance(dims, list) or len(dims) != state_dim:
            raise bad(f"dims must list {state_dim} integers")
        if any(isinstance(x, bool) or not isinstance(x, int) or x < 1 for x in dims):
            raise bad("dims must be positive integers")
        total = num_q
        for x in dims:
            total *= x
            if total > MAX_CELLS:
                raise bad("the grid is too large")
        if d.get("num_q") != num_q:
            raise bad(f"num_q must be the automaton's {num_q} states")
        keys, values = d.get("keys"), d.get("values")
        if not isinstance(keys, torch.Tensor) or keys.dtype != torch.int64 or keys.dim() != 1:
            raise bad("keys must be a 1-d int64 tensor")
        if keys.numel() > MAX_ROWS:
            raise bad(f"more than {MAX_ROWS} rows")
        if not isinstance(values, torch.Tensor) or values.dtype != torch.float32:
            raise bad("values must be a float32 tensor")
        if tuple(values.shape) != (keys.numel(), num_env_actions):
            raise bad(f"values must have shape ({keys.numel()}, {num_env_actions})")
        k = keys.numpy()
        if k.size and (k[0] < 0 or k[-1] >= total or bool((np.diff(k) <= 0).any())):
            raise bad("keys must increase strictly within the grid")
        v = values.numpy()
        if not bool(np.isfinite(v).all()):
            raise bad("values must be finite")
        return cls(
            cell=float(cell),
            low=np.asarray(low, dtype=np.float64),
            dims=np.asarray(dims, dtype=np.int64),
            num_q=num_q,
            keys=k.copy(),
            values=v.copy(),
        )


def fit_correction(
    *,
    low: np.ndarray,
    high: np.ndarray,
    cell: float,
    num_q: int,
    num_env_actions: int,
    states: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    residual: np.ndarray,
    weight: np.ndarray,
    prior: float,
) -> CellCorrection | None:
    """The correction of residuals ``residual[k, i]`` of rows ``(s[i], states[k], a[i])``.

    ``weight[k, i]`` (0 or 1 on LCNFQ's counterfactual rows) weighs each row; ``prior`` is
    λ; the grid has side ``cell`` over the box ``[low, high]``.  None when the grid would
    be too large (:data:`MAX_CELLS`) or no row has weight.
    """
    if not (cell > 0 and math.isfinite(cell)) or prior < 0:
        raise ValueError("the correction needs a positive cell and a non-negative prior")
    low = np.asarray(low, dtype=np.float64)
    span = np.maximum(np.asarray(high, dtype=np.float64) - low, 0.0)
    dims = np.floor(span / cell).astype(np.int64) + 1
    total = float(num_q) * float(np.prod(dims.astype(np.float64)))
    if total > MAX_CELLS:
        return None
    grid = CellCorrection(cell, low, dims, num_q, np.zeros(0, np.int64), np.zeros((0, 0)))
    flat = grid.cell_index(s)  # [N]
    w = np.asarray(weight, dtype=np.float64)
    k_idx, i_idx = np.nonzero(w > 0)
    if not k_idx.size:
        return None
    keys = np.asarray(states, dtype=np.int64)[k_idx] * grid.cells + flat[i_idx]
    uniq, row = np.unique(keys, return_inverse=True)
    if uniq.size > MAX_ROWS:
        return None
    flat_rows = row * num_env_actions + np.asarray(a, dtype=np.int64)[i_idx]
    size = uniq.size * num_env_actions
    wk = w[k_idx, i_idx]
    res = np.asarray(residual, dtype=np.float64)[k_idx, i_idx]
    sums = np.bincount(flat_rows, weights=wk * res, minlength=size).reshape(-1, num_env_actions)
    cnt = np.bincount(flat_rows, weights=wk, minlength=size).reshape(-1, num_env_actions)
    grid.keys = uniq
    with np.errstate(invalid="ignore", divide="ignore"):
        grid.values = np.where(cnt > 0, sums / (cnt + prior), 0.0).astype(np.float32)
    return grid
