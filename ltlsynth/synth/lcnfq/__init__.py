"""LCNFQ, the learner of Hasanbeig, Abate & Kroening (arXiv 1809.07823), as a package.

Read it in this order:

- :mod:`~ltlsynth.synth.lcnfq.loop` -- the :class:`Trainer` and its cycle, collect -> fit
  -> evaluate -> keep the best -> stop, top to bottom (the algorithm's description);
- :mod:`~ltlsynth.synth.lcnfq.config` -- :class:`LcnfqConfig`, its fields in groups (nets,
  exploration, fit, choice, selection, budget, execution);
- :mod:`~ltlsynth.synth.lcnfq.fit` -- the fit strategies (:class:`CounterfactualFit`,
  :class:`ProjectionFit`), the targets, their per-cycle plan and the dead flags;
- :mod:`~ltlsynth.synth.lcnfq.selection` -- keeping the best candidate, the exam, the
  stopping rules, :func:`wilson_lower`;
- :mod:`~ltlsynth.synth.lcnfq.choice` -- the greedy choice (:func:`make_greedy`) and the
  fit of its local correction;
- :mod:`~ltlsynth.synth.lcnfq.rollouts` -- :func:`rollout` and the named random streams
  (:func:`stream`), shared with the baselines and the pipeline;
- :mod:`~ltlsynth.synth.lcnfq.records` and :mod:`~ltlsynth.synth.lcnfq.snapshot` -- what a
  cycle records, the result, and the trainer's snapshots for ``--resume``.
"""

from ltlsynth.synth.lcnfq.choice import make_greedy
from ltlsynth.synth.lcnfq.config import FITS, GROUPS, LcnfqConfig
from ltlsynth.synth.lcnfq.fit import FIT_STRATEGIES, CounterfactualFit, FitStrategy, ProjectionFit
from ltlsynth.synth.lcnfq.loop import Trainer, train
from ltlsynth.synth.lcnfq.records import CycleRecord, LcnfqResult
from ltlsynth.synth.lcnfq.rollouts import STREAMS, RolloutResult, rollout, stream
from ltlsynth.synth.lcnfq.selection import EXAM_POOL, wilson_lower

__all__ = [
    "EXAM_POOL",
    "FITS",
    "FIT_STRATEGIES",
    "GROUPS",
    "STREAMS",
    "CounterfactualFit",
    "CycleRecord",
    "FitStrategy",
    "LcnfqConfig",
    "LcnfqResult",
    "ProjectionFit",
    "RolloutResult",
    "Trainer",
    "make_greedy",
    "rollout",
    "stream",
    "train",
    "wilson_lower",
]
