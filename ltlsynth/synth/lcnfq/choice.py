"""The greedy choice of LCNFQ's nets: ``argmax_{a valid at q} B_q(s, a)``, and its rules.

:func:`make_greedy` builds the chooser that the test runs, the exam and the kept policy use
(:class:`~ltlsynth.synth.policy.Policy` acts the same way): the nets' values, masked to the
actions valid at q, then optionally the local correction
(:mod:`ltlsynth.synth.correction`, fitted by :func:`fit_correction` from the nets'
residuals on E) and the idle rule (:mod:`ltlsynth.synth.idle`).  Neither rule touches
collection or the fit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import torch

from ltlsynth.synth.correction import CellCorrection
from ltlsynth.synth.correction import fit_correction as _fit_cells
from ltlsynth.synth.idle import ClearanceMemo, FiniteGrid, IdleRule
from ltlsynth.synth.qnets import QNets, masked_argmax, masked_values

if TYPE_CHECKING:
    from ltlsynth.synth.lcnfq.loop import Trainer

__all__ = ["fit_correction", "make_greedy"]


def make_greedy(
    nets: QNets,
    mask: np.ndarray,
    device: torch.device | str = "cpu",
    idle: IdleRule | None = None,
    correction: CellCorrection | None = None,
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A chooser ``(s, q) -> argmax_{a: mask[q, a]} B_q(s, a)`` (ties: the lowest action).

    With ``correction`` the values are corrected first
    (:class:`~ltlsynth.synth.correction.CellCorrection`), then with ``idle`` the idle column
    is ruled (:class:`~ltlsynth.synth.idle.IdleRule`).
    """
    dev = torch.device(device)
    mask_t = torch.as_tensor(mask, device=dev)
    grid: list[FiniteGrid | None] = []  # the nets' bound, built on first need

    def finite(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        if not grid:
            grid.append(FiniteGrid.of(nets, None if idle is None else idle.best_q))
        g = grid[0]
        return np.zeros(len(q), dtype=bool) if g is None else g.finite(s, q)

    def choose(
        s: np.ndarray,
        q: np.ndarray,
        runs: np.ndarray | None = None,
        memo: ClearanceMemo | None = None,
        letters: np.ndarray | None = None,
    ) -> np.ndarray:
        if idle is not None and idle.stay_margin and letters is not None and len(q):
            # rows the idle rule settles need no nets (IdleRule.settle: the same actions)
            stays, known = idle.settle(s, np.asarray(q), letters, runs, memo, mask, finite)
            if stays.any():
                out = np.full(len(q), idle.idle, dtype=np.int64)
                rest = np.flatnonzero(~stays)
                if rest.size:
                    out[rest] = _choose(
                        s[rest],
                        np.asarray(q)[rest],
                        None if runs is None else runs[rest],
                        memo,
                        letters[rest],
                        known[rest],
                    )
                return out
            return _choose(s, q, runs, memo, letters, known)
        return _choose(s, q, runs, memo, letters, None)

    def _choose(
        s: np.ndarray,
        q: np.ndarray,
        runs: np.ndarray | None,
        memo: ClearanceMemo | None,
        letters: np.ndarray | None,
        known: np.ndarray | None,
    ) -> np.ndarray:
        # inference_mode and the plain forward: the same values, fewer Python-level steps
        with torch.inference_mode():
            st = torch.as_tensor(s, dtype=torch.float32, device=dev)
            qt = torch.as_tensor(np.asarray(q, dtype=np.int64), device=dev)
            vals = nets.forward_grouped(st, qt)
            if idle is None and correction is None:
                return masked_argmax(vals, mask_t[qt]).cpu().numpy()
            vals = masked_values(vals, mask_t[qt])
            if correction is not None:
                vals = correction.apply(vals, s, np.asarray(q))
            if idle is not None:
                vals = idle.apply(
                    vals, s, np.asarray(q), letters=letters, runs=runs, memo=memo, known=known
                )
            return vals.argmax(dim=-1).cpu().numpy()

    def memo_for(n: int) -> ClearanceMemo | None:
        """A :class:`ClearanceMemo` for ``n`` runs of a rollout (None: none needed)."""
        if idle is None or not idle.stay_margin or idle._clearance is None:
            return None
        return ClearanceMemo(n, int(idle._probes.shape[1]))

    choose.memo_for = memo_for  # type: ignore[attr-defined]
    return choose


def fit_correction(tr: Trainer) -> CellCorrection | None:
    """The local correction of the nets as they are, from their residuals on E.

    The residual of a counterfactual env row is its fitted Q-iteration target
    (:func:`~ltlsynth.synth.lcnfq.fit.targets`) minus the nets' value of its action
    (:mod:`ltlsynth.synth.correction`).
    """
    cfg, p = tr.config, tr.product
    if cfg.correct_cell is None or not len(tr.experience):
        return None
    cf = tr.counterfactual_set()
    k, n = cf.q2.shape
    if not k or not n:
        return None
    y = tr.targets(cf)[: k * n].reshape(k, n)
    with torch.inference_mode():
        st = torch.as_tensor(cf.s, dtype=torch.float32, device=tr.device)
        at = torch.as_tensor(cf.a, device=tr.device)[:, None]
        every = tr.nets.to_value(tr.nets.forward_all(st))  # [Q, N, A]
        states = torch.as_tensor(np.asarray(cf.states, dtype=np.int64), device=tr.device)
        pred = every[states].gather(2, at[None].expand(k, -1, -1))[:, :, 0]
    residual = (y - pred).double().cpu().numpy()
    return _fit_cells(
        low=tr.count_box[0],
        high=tr.count_box[1],
        cell=cfg.correct_cell,
        num_q=p.num_q,
        num_env_actions=p.num_env_actions,
        states=cf.states,
        s=cf.s,
        a=cf.a,
        residual=residual,
        weight=cf.weight,
        prior=cfg.correct_prior,
    )
