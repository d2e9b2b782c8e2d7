"""What LCNFQ records: one :class:`CycleRecord` per cycle, and the :class:`LcnfqResult`."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ltlsynth.synth.correction import CellCorrection
from ltlsynth.synth.qnets import QNets

__all__ = ["CycleRecord", "LcnfqResult"]


@dataclass(frozen=True)
class CycleRecord:
    """What one cycle of LCNFQ did."""

    cycle: int
    samples: int
    epsilon: float
    value_s0: float
    success_rate: float
    loss: float
    seconds: float
    #: Env steps of the trainer's own greedy test runs so far (all cycles): they choose the
    #: kept policy and drive the stopping rule, so they are environment interaction too.
    eval_steps: int = 0
    #: Every env step so far: the experience samples plus ``eval_steps``.
    env_steps: int = 0
    #: Greedy runs this cycle's policy was judged on (test runs plus confirmation runs);
    #: ``success_rate`` is over all of them.
    test_count: int = 0
    #: The Wilson lower bound of ``success_rate`` over ``test_count`` runs: what ranks the
    #: cycles' policies.
    score: float = 0.0
    #: Whether the cycle's candidate is the corrected choice (``LcnfqConfig.correct_cell``).
    corrected: bool = False
    #: Runs of the exam at the stop (``LcnfqConfig.exam_runs``) that this cycle's candidate
    #: took; they are counted in ``test_count``, ``success_rate`` and ``score``, and their
    #: env steps in the last cycle's ``eval_steps``.
    exam_runs: int = 0

    def to_dict(self) -> dict[str, float | int]:
        """A plain dict for the training history."""
        return asdict(self)


@dataclass
class LcnfqResult:
    """The outcome of :func:`~ltlsynth.synth.lcnfq.loop.train`: the best nets and the history."""

    nets: QNets
    history: list[CycleRecord]
    best_cycle: int
    samples: int
    seconds: float
    stop_reason: str
    #: Every environment step the learner took: ``samples`` plus its greedy test runs.
    env_steps: int = 0
    #: The kept candidate's choice correction (None: the plain greedy choice).
    correction: CellCorrection | None = None

    @property
    def best(self) -> CycleRecord:
        """The record of the cycle whose nets were kept."""
        return next(r for r in self.history if r.cycle == self.best_cycle)
