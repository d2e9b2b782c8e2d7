"""Snapshots of a :class:`~ltlsynth.synth.lcnfq.loop.Trainer` between cycles (``--resume``).

A snapshot holds only tensors, numbers, strings, lists and dicts, so it is read back with
``torch.load(weights_only=True)``; resuming from it gives the same weights as not stopping.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ltlsynth.synth.correction import CellCorrection
from ltlsynth.synth.experience import ExperienceSet
from ltlsynth.synth.lcnfq.records import CycleRecord

if TYPE_CHECKING:
    from ltlsynth.synth.lcnfq.loop import Trainer

__all__ = ["load_state_dict", "state_dict"]


def state_dict(tr: Trainer) -> dict[str, Any]:
    """Everything needed to resume: nets, best nets, experience, RNG state, counters.

    Only tensors, numbers, strings, lists and dicts (``torch.load(weights_only=True)``).
    """
    return {
        "config": tr.config.to_dict(),
        "nets": {k: v.detach().cpu() for k, v in tr.nets.state_dict().items()},
        "best_nets": {k: v.detach().cpu() for k, v in tr.best_nets.state_dict().items()},
        **(
            {}
            if tr.twin is None
            else {"twin": {k: v.detach().cpu() for k, v in tr.twin.state_dict().items()}}
        ),
        "experience": {
            k: (torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else v)
            for k, v in tr.experience.to_dict().items()
        },
        "rng": _rng_state_to_plain(dict(tr.rng.bit_generator.state)),
        "history": [r.to_dict() for r in tr.history],
        "cycle": tr.cycle,
        "best_cycle": tr.best_cycle,
        "best_success": tr.best_success,
        "since_improvement": tr.since_improvement,
        "perfect_cycles": tr.perfect_cycles,
        "seconds": tr.seconds,
        "stop_reason": tr.stop_reason,
        "eval_parts": dict(tr.eval_parts),
        **(
            {} if tr.best_correction is None else {"best_correction": tr.best_correction.to_plain()}
        ),
        "pool": [
            {
                "cycle": c,
                "nets": {k: v.detach().cpu() for k, v in state.items()},
                **({} if corr is None else {"correction": corr.to_plain()}),
            }
            for c, (state, corr) in tr.pool.items()
        ],
    }


def load_state_dict(tr: Trainer, d: dict[str, Any]) -> None:
    """Restore a snapshot taken by :func:`state_dict` (same product and architecture)."""
    tr.nets.load_state_dict({k: v.to(tr.device) for k, v in d["nets"].items()})
    tr.best_nets.load_state_dict({k: v.to(tr.device) for k, v in d["best_nets"].items()})
    if tr.twin is not None:
        tr.twin.load_state_dict({k: v.to(tr.device) for k, v in d["twin"].items()})
    ex = {k: (v.numpy() if isinstance(v, torch.Tensor) else v) for k, v in d["experience"].items()}
    tr.experience = ExperienceSet.from_dict(ex)
    tr.rng.bit_generator.state = _rng_state_from_plain(d["rng"])
    tr.history = [CycleRecord(**r) for r in d["history"]]
    tr.cycle = int(d["cycle"])
    tr.best_cycle = int(d["best_cycle"])
    tr.best_success = float(d["best_success"])
    tr.since_improvement = int(d["since_improvement"])
    tr.perfect_cycles = int(d.get("perfect_cycles", 0))
    tr.seconds = float(d["seconds"])
    tr.stop_reason = str(d["stop_reason"])
    tr.eval_parts.update({str(k): int(v) for k, v in d.get("eval_parts", {}).items()})
    p = tr.product

    def correction(plain: Any) -> CellCorrection:
        return CellCorrection.from_plain(
            plain,
            state_dim=p.env.state_dim,
            num_q=p.num_q,
            num_env_actions=p.num_env_actions,
            source="checkpoint",
        )

    tr.best_correction = correction(d["best_correction"]) if "best_correction" in d else None
    tr.pool = {
        int(e["cycle"]): (
            {k: v.to(tr.device) for k, v in e["nets"].items()},
            correction(e["correction"]) if "correction" in e else None,
        )
        for e in d.get("pool", [])
    }


def _rng_state_to_plain(state: dict[str, Any]) -> dict[str, Any]:
    # 128-bit PCG64 words do not survive every serialiser as ints; keep them as decimal strings.
    def conv(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        if isinstance(x, int) and not isinstance(x, bool):
            return {"int": str(x)}
        return x

    return dict(conv(state))


def _rng_state_from_plain(state: dict[str, Any]) -> dict[str, Any]:
    def conv(x: Any) -> Any:
        if isinstance(x, dict):
            if set(x) == {"int"}:
                return int(x["int"])
            return {k: conv(v) for k, v in x.items()}
        return x

    return dict(conv(state))
