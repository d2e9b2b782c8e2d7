"""Model selection of LCNFQ: which cycle's greedy policy is kept, and when training stops.

Each cycle's candidate is ranked by the Wilson lower bound of its success over the runs it
was judged on (:func:`wilson_lower`; the later cycle on ties), so that more evidence of the
same success ranks higher.  The :data:`EXAM_POOL` best candidates keep their nets
(``Trainer.pool``), and when training stops the candidate about to be kept takes an exam on
fresh runs (:func:`exam`), which may demote it.  The stopping rules
(:func:`apply_stopping_rules`): enough perfect cycles, no improvement for ``patience``
cycles (counted once the sample budget is spent), or the cycle budget.  No rule reads the
wall clock.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from typing import TYPE_CHECKING

from ltlsynth.synth.lcnfq.records import CycleRecord
from ltlsynth.synth.lcnfq.rollouts import rollout, stream

if TYPE_CHECKING:
    from ltlsynth.synth.lcnfq.loop import Trainer

__all__ = [
    "EXAM_POOL",
    "apply_stopping_rules",
    "budget_spent",
    "exam",
    "keep_best",
    "wilson_lower",
]

#: How many of the best cycles' nets the trainer keeps for the exam at the stop.
EXAM_POOL = 4


def wilson_lower(successes: int, runs: int, z: float) -> float:
    """The Wilson score interval's lower end for ``successes`` of ``runs`` (0 for no runs).

    Wilson, "Probable inference, the law of succession, and statistical inference", JASA
    1927.  Unlike the raw rate it grows with the number of runs at the same rate, so more
    evidence of the same success ranks higher.
    """
    if runs <= 0:
        return 0.0
    p, z2 = successes / runs, z * z
    centre = p + z2 / (2 * runs)
    spread = z * math.sqrt(p * (1 - p) / runs + z2 / (4 * runs * runs))
    return max(0.0, (centre - spread) / (1 + z2 / runs))


def keep_best(tr: Trainer, rec: CycleRecord) -> None:
    """Keep the nets of the best test evidence so far (the later on ties).

    Policies are ranked by the Wilson lower bound of their success (``rec.score``), not
    by the raw rate: 20 of 20 is weaker evidence than 119 of 120.  A cycle counts as
    perfect when every one of its runs, the confirmation runs included, succeeded.
    With ``patience_after_budget`` only cycles with the sample budget spent count as
    cycles without improvement.
    """
    if rec.success_rate >= 1.0:
        tr.perfect_cycles += 1
    if rec.score > tr.best_success:
        tr.since_improvement = 0
    elif budget_spent(tr):
        tr.since_improvement += 1
    if rec.score >= tr.best_success:
        tr.best_success = rec.score
        tr.best_cycle = rec.cycle
        tr.best_nets.load_state_dict(tr.nets.state_dict())
        tr.best_correction = tr.correction
    if tr.config.exam_runs is not None:
        tr.pool[rec.cycle] = (
            {k: v.detach().clone() for k, v in tr.nets.state_dict().items()},
            tr.correction,
        )
        by_cycle = {r.cycle: r for r in tr.history}
        while len(tr.pool) > EXAM_POOL:
            del tr.pool[min(tr.pool, key=lambda c: (by_cycle[c].score, c))]


def budget_spent(tr: Trainer) -> bool:
    """Whether the no-improvement rule may count this cycle (``patience_after_budget``)."""
    cfg = tr.config
    return (
        not cfg.patience_after_budget
        or cfg.max_samples is None
        or len(tr.experience) >= cfg.max_samples
    )


def apply_stopping_rules(tr: Trainer) -> None:
    """Stop on confirmed success, on no improvement, at the cycle budget, or when
    exploration stalls before any run met the accepting frontier (``explore_patience``).

    With ``patience_after_budget`` the no-improvement rule counts only the cycles after
    the sample budget is spent: a policy that has not been confirmed while experience can
    still be collected is not given up on, and a partial success before the budget is
    spent does not start the count (the budget caps the samples of a hard seed; it is
    the mean over seeds that the paper's figure compares with).
    """
    cfg = tr.config
    tr.cycle += 1
    done_after = cfg.stop_after_perfect
    spent = budget_spent(tr)
    by_perfect = done_after is not None and tr.perfect_cycles >= done_after
    if by_perfect:
        tr.stop_reason = f"every test run succeeded in {done_after} cycles"
    else:
        tr.stop_reason = _other_stop(tr, spent)
    if tr.stop_reason:
        exam(tr)
        # with the sequential selection one perfect cycle stops training, so a candidate
        # that fails its exam leaves no confirmed one: go on, unless another rule stops
        # (the failed exam took its cycle off the perfect count)
        if (
            cfg.sequential
            and by_perfect
            and done_after is not None
            and tr.perfect_cycles < done_after
        ):
            tr.stop_reason = _other_stop(tr, spent)


def _other_stop(tr: Trainer, spent: bool) -> str:
    """The reason of the no-improvement rule, the cycle budget or a stalled exploration
    (``explore_patience``; "" when none fires)."""
    cfg = tr.config
    if spent and tr.best_success > 0 and tr.since_improvement >= cfg.patience:
        return f"no improvement for {cfg.patience} cycles"
    if tr.cycle >= cfg.cycles:
        return f"cycle budget ({cfg.cycles})"
    return tr.explorer.stalled(tr.experience) or ""  # explore.py: fail early


def exam(tr: Trainer) -> None:
    """Judge the candidate about to be kept on ``exam_runs`` more fresh runs.

    Only a candidate that succeeded in every run it was judged on takes the exam: its
    record counts the exam's runs (``CycleRecord.exam_runs``), and when one fails, the
    best candidate is chosen again, from the pool, and examined in turn.  At most
    ``len(pool) - 1`` demotions, so the best cycle by score is always in the pool (a
    cycle left out of it ranked below every cycle in it, and only examined cycles lose
    score).  Training stops all the same: an exam changes which candidate is kept, not
    when training ends.
    """
    cfg = tr.config
    if cfg.exam_runs is None or not tr.pool:
        return
    t0 = time.perf_counter()
    index = {r.cycle: i for i, r in enumerate(tr.history)}
    exams = len(tr.pool) - (1 if len(tr.history) > len(tr.pool) else 0)

    def best() -> int:
        return max(tr.pool, key=lambda c: (tr.history[index[c]].score, c))

    nets = copy.deepcopy(tr.best_nets)
    steps = 0
    for _ in range(exams):
        rec = tr.history[index[best()]]
        if rec.success_rate < 1.0 or rec.exam_runs:
            break
        state, corr = tr.pool[rec.cycle]
        nets.load_state_dict(state)
        res = rollout(
            tr.product,
            tr.greedy(nets, corr),
            cfg.exam_runs,
            cfg.horizon,
            stream(cfg.seed, "exam", rec.cycle),
            stop_at_failure=cfg.confirm_stop,
        )
        ok = round(rec.success_rate * rec.test_count) + int(res.success.sum())
        runs = rec.test_count + int(res.success.size)
        tr.history[index[rec.cycle]] = dataclasses.replace(
            rec,
            exam_runs=int(res.success.size),
            test_count=runs,
            success_rate=ok / runs,
            score=wilson_lower(ok, runs, cfg.confidence_z),
        )
        steps += res.steps
        tr.eval_parts["exam"] += res.steps
        if not bool(res.success.all()):
            tr.perfect_cycles -= 1
    kept = best()
    state, corr = tr.pool[kept]
    tr.best_cycle, tr.best_success = kept, tr.history[index[kept]].score
    tr.best_nets.load_state_dict(state)
    tr.best_correction = corr
    tr.seconds += time.perf_counter() - t0
    last = tr.history[-1]
    tr.history[-1] = dataclasses.replace(
        last,
        eval_steps=last.eval_steps + steps,
        env_steps=last.env_steps + steps,
        seconds=tr.seconds,
    )
