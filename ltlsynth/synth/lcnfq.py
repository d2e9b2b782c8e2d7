"""Logically-Constrained Neural Fitted Q-iteration (Hasanbeig, Abate, Kroening, arXiv 1809.07823).

The algorithm of Section 3, as this module runs it, one *cycle* at a time:

1. **Collect.**  Run ``episodes`` episodes of at most ``episode_length`` steps on the on-the-fly
   product, ε-greedy on the current nets (the first round uniformly random), and add every
   transition ``(s, q, a, s', q', r, done)`` to the experience set E
   (:mod:`ltlsynth.synth.experience`), within the sample budget.
2. **Fit, backwards.**  For each automaton state q in ``product.backward_order()`` (accepting
   states first, the initial state last) build the pattern set of E_q with targets
   ``r + γ · max_{a' valid at q'} B_q'(s', a')`` read from the nets as they are at that moment
   (so values flow backwards through the automaton within one cycle); a transition into the
   rejecting sink has target ``r``.  Fit B_q on it, full batch, with ``epochs`` epochs of Rprop
   (Riedmiller & Braun 1993; torch's ``Rprop`` update, bit for bit, by
   :class:`ltlsynth.synth.rprop.FlatRprop`) on the squared error of the taken action.

   With ``counterfactual`` (the default) the pattern set of B_q is not the projection E_q
   but the *counterfactual product experience* of :mod:`ltlsynth.synth.experience`: every
   env transition of E, read as a product move from every automaton state q at which a run
   can be at that env state (Toro Icarte et al.'s counterfactual reasoning for reward
   machines, ICML 2018 / JAIR 2022, applied to the LDBA product), plus every ε-jump at every
   visited env state.  The automaton is the learner's own, so this stays model-free with
   respect to the MDP, and a net whose automaton state the runs reach late (the second
   target of the rover) is trained on all the samples from the first cycle on.  All nets are
   then fitted together (:meth:`Trainer._fit_counterfactual`); ``fit="projection"`` is
   the paper's plain projection with its backward schedule.
3. **Evaluate.**  Run the greedy policy on ``test_runs`` fresh runs of ``test_horizon``
   steps (new draws every cycle) and, when all of them succeed, on ``confirm_runs`` more
   (:meth:`Trainer._evaluate`, a two-stage sequential test; the confirmation stops at its
   first run that enters the sink, ``confirm_stop``); record its *success* over all of
   them (see :func:`rollout`), its Wilson lower bound (:func:`wilson_lower`), the value
   ``U(s0) = max_a B_q0(s0, a)`` (mean over a fixed set of start states), the samples used,
   every env step so far (the test runs' included: they are environment interaction too)
   and the time.
4. **Stop** when the ranking score has not improved for ``patience`` cycles, when
   ``stop_after_perfect`` cycles have succeeded in every test and confirmation run, or at the
   cycle budget (the sample budget stops collection, not training).  No rule reads the wall
   clock.  The result is the greedy policy with the best evidence seen (the highest Wilson
   lower bound of its success; the later one on ties).

How the defaults differ from the paper, and the measurements behind them: ``docs/lcnfq.md``.

Success, exactly: a run *succeeds* when, within the horizon, it hit the accepting frontier at
least once (the product reported ``hit``) and at the horizon it is still alive (it never
entered the rejecting sink).  For reach-and-stay properties (``F t & G (t -> G t)``) this is
"reached t and has stayed there"; for the rover tasks it is the paper's success rate.  It is a
finite-horizon proxy of the H-bounded property, not of the infinite-trace one.

Everything random is drawn from named streams of ``config.seed`` (:data:`STREAMS`: "train"
for exploration and env noise, "test" for the test runs, ...) and one seeded
``torch.Generator`` (initial weights), so the same seed on the same machine gives the same
weights.  A :class:`Trainer` can be snapshot between
cycles (:meth:`Trainer.state_dict`) and resumed to the same result.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Protocol

import numpy as np
import torch

from ltlsynth import config as C
from ltlsynth.errors import LtlsynthError
from ltlsynth.synth import packing
from ltlsynth.synth.correction import CellCorrection, fit_correction
from ltlsynth.synth.experience import (
    CounterfactualSet,
    ExperienceSet,
    VisitCounts,
    collect_episodes,
    counterfactual,
    hopeless_letters,
    mask_table,
    with_idle_rows,
)
from ltlsynth.synth.idle import ClearanceMemo, IdleRule
from ltlsynth.synth.protocol import BoundedEnv, EnvLike, ProductLike
from ltlsynth.synth.qnets import (
    ACTIVATIONS,
    VALUE_MAPS,
    QNets,
    masked_argmax,
    masked_max,
    masked_values,
)
from ltlsynth.synth.rprop import FlatRprop

__all__ = [
    "STREAMS",
    "CounterfactualFit",
    "CycleRecord",
    "FitStrategy",
    "LcnfqConfig",
    "LcnfqResult",
    "ProjectionFit",
    "RolloutResult",
    "Trainer",
    "rollout",
    "stream",
    "train",
    "wilson_lower",
]


#: The named random streams of a run: ``stream(seed, name)`` seeds a
#: ``numpy.random.Generator`` with ``[seed, STREAMS[name], ...]``.  Each use of randomness has
#: its own, so that e.g. more exploration never changes which test runs a policy is judged on.
#: "train" is the one sequential stream of collection (exploration and env noise).
STREAMS: dict[str, int] = {
    "train": 0,
    "test": 1,  # the trainer's greedy test runs after each cycle (fresh each cycle)
    "confirm": 3,  # the confirmation runs of a cycle whose test runs all succeeded
    "exam": 6,  # the kept candidate's exam when training stops (``exam_runs``)
    "twin": 4,  # the initial weights of the twin nets (``twin``)
    "evaluate": 2,  # pipeline.evaluate's Monte Carlo runs
    "reward_noise": 5,  # the random reward term of counterfactual rows (per cycle)
    "probe": 7,  # start states that scale the inputs of an env without declared bounds
    "fresh": 12345,  # the benchmarks' fresh test runs of a finished policy
}


#: How many of the best cycles' nets the trainer keeps for the exam at the stop.
EXAM_POOL = 4


def stream(seed: int, name: str, *more: int) -> np.random.Generator:
    """The generator of the named random stream ``name`` of ``seed`` (see :data:`STREAMS`)."""
    if name == "train" and not more:
        return np.random.default_rng(seed)
    return np.random.default_rng([seed, STREAMS[name], *more])


FITS = ("counterfactual", "projection")


@dataclass(frozen=True)
class LcnfqConfig:
    """Every setting of LCNFQ, with the engine's defaults (the one place they live).

    The defaults are what ``ltlsynth synth`` runs; a spec sets its task's seed, discount,
    episode length, horizon and budgets (:func:`ltlsynth.pipeline.lcnfq_config`).  How the
    defaults differ from the paper, and the measurements behind them: ``docs/lcnfq.md``.
    """

    # -- the nets B_q (ltlsynth.synth.qnets) -------------------------------------------
    #: Hidden units of each one-hidden-layer net B_q.
    hidden: int = C.HIDDEN
    #: Hidden activation, "tanh" or "relu".
    activation: str = "tanh"
    #: How the nets represent values: "identity" (the paper's) or "log", fitting
    #: ``log(Q + c)`` with ``c = log_offset * r_max / (1 - gamma)`` (van Seijen et al. 2019).
    value_map: str = "log"
    #: The offset c of the log value map, as a fraction of the largest value.
    log_offset: float = 1e-3
    #: The residual the log map's fit squares: "relative" ``(Q - y) / (Q + c)``, "log"
    #: ``log(Q + c) - log(y + c)``, or "floor": log where the target is at most c (no
    #: reward ahead: the sink, the unsafe trap), relative elsewhere (:meth:`QNets.fit_error`).
    fit_space: str = "relative"
    #: Huber threshold of the fit's residual (:meth:`QNets.fit_loss`); None: plain squares.
    fit_clip: float | None = None
    #: Clipped double Q (Fujimoto, van Hoof, Meger, ICML 2018): a second set of nets with
    #: its own initial weights is fitted on the same targets, and a target bootstraps from
    #: ``min`` of the two nets at the first set's greedy action.  A spec's
    #: ``clipped_double_q``.
    twin: bool = False
    #: Start every net's output layer at zero (every value 0, the lower end of the range).
    zero_init: bool = True
    #: Survival factorisation (:meth:`~ltlsynth.synth.qnets.QNets.combine`): each net also
    #: outputs, per action, the logit of the move ending in the sink or a dead automaton
    #: state; ``Q = P(alive) * Q_alive``, the value output fitted on the rows that stay
    #: alive.  Counterfactual fit only.
    survival: bool = False

    # -- the objective ------------------------------------------------------------------
    #: Discount gamma (a spec's ``discount``).
    gamma: float = C.DISCOUNT

    # -- collection (Section 3: the experience set E) -----------------------------------
    #: Exploration episodes per cycle.
    episodes: int = C.EPISODES
    #: Steps of one exploration episode (a spec's ``episode_length``).
    episode_length: int = C.EPISODE_LENGTH
    #: Exploration rate: linear decay from ``epsilon_start`` to ``epsilon_end`` over the first
    #: ``epsilon_decay`` cycles.
    epsilon_start: float = 1.0
    epsilon_end: float = 0.1
    epsilon_decay: int = 10
    #: Mean number of steps an exploratory action is held (geometric; 1 = plain epsilon-greedy).
    explore_hold: float = 16.0
    #: Count-based exploration: the cell side of the visit-count grid in env units; None:
    #: :func:`ltlsynth.pipeline.lcnfq_config` derives it from ``count_cell_moves``.
    explore_counts: float | None = None
    #: The count grid's cell side in longest moves of the env, where the env declares its move
    #: length (a TOML map); None: no count-based exploration.
    count_cell_moves: float | None = 2.0
    #: Share of exploratory actions drawn uniformly instead of by the counts (count guidance
    #: alone almost never tries "stay", the action a "stay there" property needs).
    explore_uniform: float = 0.5
    #: End an exploration run that died or can no longer earn any reward on the letters seen
    #: so far (:func:`~ltlsynth.synth.experience.hopeless_letters`: the unsafe trap) and
    #: start a fresh one in its place.
    restart_hopeless: bool = False
    #: Count-guided exploration tries first the action least tried from the current cell at
    #: q (then the least-visited lookahead cell).
    count_actions: bool = False

    # -- the fit (fitted Q-iteration with Rprop) -----------------------------------------
    #: "counterfactual" (every net on all of E read from its automaton state, fitted
    #: together) or "projection" (the paper's: B_q on E_q, backwards through the automaton).
    fit: str = "counterfactual"
    #: Fitted Q-iteration sweeps per cycle (targets recomputed before each).
    sweeps: int = 8
    #: Rprop epochs per sweep.
    epochs: int = 10
    #: Rprop's initial step size.
    rprop_lr: float = 0.01
    #: Keep Rprop's per-weight step sizes across the sweeps of a cycle.
    rprop_carry: bool = True
    #: Idle rows: where the env declares an idle action (``env.idle_action``, the rover's
    #: "stay"), the counterfactual set also reads it from the state of every env transition
    #: of E (:func:`~ltlsynth.synth.experience.with_idle_rows`); they are not environment
    #: samples.  A spec's ``idle_rows``.
    idle_rows: bool = False
    #: Batch-constrained bootstrap: the max of a target runs only over the env actions that
    #: E holds from the next state's count cell (needs ``explore_counts``).
    support_max: bool = False

    # -- evaluation and stopping -------------------------------------------------------
    #: The idle rule of the greedy choice: where the env declares an idle action and idling
    #: re-reads a letter that loops with no acceptance mark (or ends the run), idling is
    #: never better than the best other action, and the choice takes that one, whatever
    #: the fitted idle column says (:mod:`ltlsynth.synth.idle`).  It changes the choice only
    #: (test runs and the kept policy), not collection or the fit.
    idle_choice: bool = True
    #: With ``idle_choice``: also take the idle action on a loop that marks every
    #: acceptance set (staying there is optimal by the Bellman equation), except within the
    #: stay margin of a label change (:func:`ltlsynth.synth.idle.stay_margin`: the idle
    #: jitter's drift over ``horizon`` steps), where the fitted values choose.
    idle_stay: bool = True
    #: The local correction of the greedy choice (:mod:`ltlsynth.synth.correction`): the
    #: cell side of its grid in env units; None: off.  When a cycle's plain greedy policy
    #: fails one of its test runs, the corrected choice is judged on the same test runs,
    #: and the better of the two (the plain one on ties) is the cycle's candidate.  Both
    #: candidates' env steps are counted.  :func:`ltlsynth.pipeline.lcnfq_config` derives
    #: it from ``correct_cell_moves``.
    correct_cell: float | None = None
    #: The correction grid's cell side in longest moves of the env, where the env declares
    #: its move length (a TOML map); None: no correction.
    correct_cell_moves: float | None = 1.0
    #: The correction's prior weight λ: a cell's mean residual is shrunk by ``n / (n + λ)``.
    correct_prior: float = 5.0
    #: Greedy test runs after each cycle, fresh draws every cycle (their env steps are
    #: counted in ``env_steps``).
    test_runs: int = C.TEST_RUNS
    #: When every test run of a cycle succeeded, this many more fresh runs confirm it (a
    #: sequential test: the extra runs are spent only on policies that look perfect); None:
    #: no confirmation.
    confirm_runs: int | None = C.CONFIRM_RUNS
    #: Stop the confirmation runs at the first one that enters the rejecting sink (the
    #: candidate is then not perfect); the cycle's evidence is the test runs plus the runs
    #: that failed at that step (:func:`rollout`'s ``stop_at_failure``).  On every Mars seed
    #: 0-39 it keeps the same policy as the full confirmation, for 3-5 % fewer env steps
    #: (``benchmarks/lcnfq_confirm_stop.py``, ``docs/lcnfq.md``).
    confirm_stop: bool = True
    #: When training stops, the candidate about to be kept, if every run it was judged on
    #: succeeded, is judged on this many more fresh runs (stopped at the first that enters
    #: the sink, with ``confirm_stop``).  If one fails, its evidence counts the failure and
    #: the next best candidate is examined, up to three times.  Kept by the most evidence
    #: among several perfect-looking cycles, a candidate is biased towards lucky runs (the
    #: winner's curse): on Exp 1 seed 87 the kept cycle had passed 120 of 120 and succeeds
    #: in 97 % of fresh runs (``docs/lcnfq.md``).  None: no exam.
    exam_runs: int | None = C.EXAM_RUNS
    #: The one-sided normal quantile of the Wilson lower bound that ranks the cycles'
    #: policies by their test evidence (1.645: 95 %).
    confidence_z: float = 1.645
    #: Steps H of a test run (a spec's ``horizon``); None: the episode length.
    test_horizon: int | None = C.HORIZON
    #: Most cycles (a spec's ``cycles``).
    cycles: int = C.CYCLES
    #: Most experience samples (a spec's ``samples``); None: no limit.
    max_samples: int | None = None
    #: Stop when the ranking score (the Wilson lower bound of the test success) has not
    #: improved for this many cycles (once it is > 0).
    patience: int = 10
    #: Count for ``patience`` only the cycles with the sample budget (``max_samples``) spent.
    patience_after_budget: bool = True
    #: Stop once this many cycles' greedy policies succeeded in every test run and every
    #: confirmation run; None: off.
    stop_after_perfect: int | None = 3

    # -- execution ---------------------------------------------------------------------
    seed: int = C.SEED
    #: "cpu" or "cuda[:i]".
    device: str = "cpu"
    #: Torch intra-op threads during a cycle (fixed, so float reductions are reproducible).
    threads: int = 1

    def __post_init__(self) -> None:
        checks: list[tuple[bool, str]] = [
            (self.hidden >= 1, "hidden must be >= 1"),
            (self.activation in ACTIVATIONS, f"activation must be one of {ACTIVATIONS}"),
            (self.value_map in VALUE_MAPS, f"value_map must be one of {VALUE_MAPS}"),
            (0.0 < self.log_offset < 1.0, "log_offset must be in (0, 1)"),
            (self.fit_clip is None or self.fit_clip > 0, "fit_clip must be > 0"),
            (
                self.fit_space in ("relative", "log", "floor"),
                "fit_space must be relative, log or floor",
            ),
            (0.0 <= self.gamma < 1.0, "gamma (the discount) must be in [0, 1)"),
            (self.episodes >= 1, "episodes must be >= 1"),
            (self.episode_length >= 1, "episode_length must be >= 1"),
            (
                0.0 <= self.epsilon_end <= self.epsilon_start <= 1.0,
                "need 0 <= eps_end <= eps_start <= 1",
            ),
            (self.epsilon_decay >= 1, "epsilon_decay must be >= 1"),
            (self.explore_hold >= 1.0, "explore_hold must be >= 1"),
            (
                self.explore_counts is None or self.explore_counts > 0,
                "explore_counts (the count grid's cell side) must be > 0",
            ),
            (
                self.count_cell_moves is None or self.count_cell_moves > 0,
                "count_cell_moves must be > 0",
            ),
            (0.0 <= self.explore_uniform <= 1.0, "explore_uniform must be in [0, 1]"),
            (self.fit in FITS, f"fit must be one of {FITS}"),
            (
                not (self.survival and self.fit == "projection"),
                "survival works with the counterfactual fit only",
            ),
            (self.sweeps >= 1, "sweeps must be >= 1"),
            (self.epochs >= 0, "epochs must be >= 0"),
            (self.rprop_lr > 0, "rprop_lr must be > 0"),
            (self.test_runs >= 1, "test_runs must be >= 1"),
            (self.confirm_runs is None or self.confirm_runs >= 1, "confirm_runs must be >= 1"),
            (self.exam_runs is None or self.exam_runs >= 1, "exam_runs must be >= 1"),
            (self.confidence_z >= 0, "confidence_z must be >= 0"),
            (self.test_horizon is None or self.test_horizon >= 1, "test_horizon must be >= 1"),
            (self.cycles >= 1, "cycles must be >= 1"),
            (self.max_samples is None or self.max_samples >= 1, "max_samples must be >= 1"),
            (self.patience >= 1, "patience must be >= 1"),
            (
                self.stop_after_perfect is None or self.stop_after_perfect >= 1,
                "stop_after_perfect must be >= 1",
            ),
            (self.threads >= 1, "threads must be >= 1"),
            (
                self.device in ("cpu", "cuda") or self.device.startswith("cuda:"),
                "device must be cpu or cuda",
            ),
        ]
        for ok, msg in checks:
            if not ok:
                raise LtlsynthError(f"bad LCNFQ option: {msg}")

    @property
    def horizon(self) -> int:
        """The test horizon H (defaults to the episode length)."""
        return self.test_horizon if self.test_horizon is not None else self.episode_length

    def epsilon(self, cycle: int) -> float:
        """The exploration rate of the collection round in ``cycle`` (linear decay)."""
        if cycle <= 0:
            return self.epsilon_start
        frac = min(1.0, cycle / self.epsilon_decay)
        return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)

    def replace(self, **changes: Any) -> LcnfqConfig:
        """A copy with ``changes`` (validated like a new one)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """A plain dict (numbers, strings, None) for the policy file."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LcnfqConfig:
        """Rebuild from :meth:`to_dict`, ignoring unknown keys."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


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


@dataclass(frozen=True)
class RolloutResult:
    """Per-run outcomes of a batch of greedy runs."""

    success: np.ndarray  # bool[N]
    hits: np.ndarray  # int[N]
    alive: np.ndarray  # bool[N]
    steps: int = 0  # product steps taken by runs that were alive
    #: The step at which each run entered the rejecting sink (its failure became certain);
    #: -1 for a run that never did.
    died_at: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def success_rate(self) -> float:
        """The fraction of successful runs."""
        return float(self.success.mean()) if self.success.size else 0.0


def rollout(
    product: ProductLike,
    chooser: Callable[[np.ndarray, np.ndarray], np.ndarray],
    runs: int,
    horizon: int,
    rng: np.random.Generator,
    *,
    stop_at_failure: bool = False,
) -> RolloutResult:
    """Run ``chooser`` for ``horizon`` steps on ``runs`` product runs; judge each one.

    Success = at least one accepting-frontier hit within the horizon and alive at the horizon
    (see the module docstring).  With ``stop_at_failure`` the batch stops at the first step
    at which a run enters the rejecting sink (the first failure that is certain before the
    horizon), and the result holds only the runs that failed at that step: the others'
    outcomes are unknown.  Up to that step the draws are those of the full rollout.
    """
    batch = product.reset(runs, rng)
    hits = np.zeros(runs, dtype=np.int64)
    died_at = np.full(runs, -1, dtype=np.int64)
    steps = 0
    # a chooser of make_greedy carries the idle rule's clearance from step to step
    # (ClearanceMemo: the same choices, fewer distance computations)
    memo_for = getattr(chooser, "memo_for", None)
    if memo_for is None:  # a Policy's act
        memo_for = getattr(getattr(chooser, "__self__", None), "choice_memo", None)
    memo = memo_for(runs) if callable(memo_for) else None
    # ... and reads the letters the product step computed (None: it labels them itself)
    letters: np.ndarray | None = None
    for t in range(horizon):
        alive = np.asarray(batch.alive, dtype=bool)
        if not alive.any():
            break
        steps += int(alive.sum())
        actions = np.zeros(runs, dtype=np.int64)
        if callable(memo_for):
            rows = np.flatnonzero(alive)
            actions[rows] = chooser(  # type: ignore[call-arg]
                batch.s[rows],
                batch.q[rows],
                runs=rows,
                memo=memo,
                letters=None if letters is None else letters[rows],
            )
        else:
            actions[alive] = chooser(batch.s[alive], batch.q[alive])
        res = product.step(batch, actions, rng)
        letters = res.letters
        hits += np.asarray(res.hit, dtype=bool) & alive
        died = alive & ~np.asarray(res.batch.alive, dtype=bool)
        died_at[died] = t
        batch = res.batch
        if stop_at_failure and died.any():
            n = int(died.sum())
            return RolloutResult(
                success=np.zeros(n, dtype=bool),
                hits=hits[died],
                alive=np.zeros(n, dtype=bool),
                steps=steps,
                died_at=died_at[died],
            )
    alive = np.asarray(batch.alive, dtype=bool)
    return RolloutResult(
        success=(hits > 0) & alive, hits=hits, alive=alive, steps=steps, died_at=died_at
    )


@dataclass
class LcnfqResult:
    """The outcome of :func:`train`: the best nets and the history."""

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


def _reward_range(product: ProductLike) -> tuple[float, float]:
    """Bounds on one step's reward, from the product's RewardConfig."""
    rc = product.reward
    noise = rc.y * rc.m if rc.random else 0.0
    return min(0.0, rc.M), max(0.0, rc.M) + noise


def _input_box(env: EnvLike, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The box the nets' inputs are scaled from until the first data arrive.

    The env's declared bounds, else a seeded sample of start states widened by its span.
    """
    if isinstance(env, BoundedEnv):
        lo, hi = (np.asarray(x, dtype=np.float64).reshape(-1) for x in env.bounds())
        if lo.shape == hi.shape == (env.state_dim,):
            return lo, hi
    s0 = np.asarray(env.reset_batch(256, stream(seed, "probe")), dtype=np.float64)
    lo, hi = s0.min(axis=0), s0.max(axis=0)
    span = np.maximum(hi - lo, 1.0)
    return lo - span, hi + span


@dataclass
class _TargetPlan:
    """The per-cycle constants of :meth:`Trainer.targets` (see :meth:`Trainer.target_plan`)."""

    cf: CounterfactualSet
    rows_s2: _RowPlan
    q2: torch.Tensor  # long[K, N], the sink clamped to 0 (masked by ``done``)
    cols: torch.Tensor
    done: torch.Tensor
    r: torch.Tensor
    rows_vis: _RowPlan | None = None
    jq2: torch.Tensor | None = None
    jr: torch.Tensor | None = None


@dataclass(frozen=True)
class _RowPlan:
    """Where :meth:`Trainer._max_valid_rows` evaluates the nets: per net its rows, or densely.

    ``groups`` per automaton state (None: no row reads it); ``groups`` None: every net on
    every row of ``s`` (``support``: its support mask), for the small sets where the dense
    batched matmul does not use BLAS (see :meth:`Trainer.target_plan`).
    """

    n: int
    groups: list[_RowGroup | None] | None
    s: torch.Tensor | None = None
    support: torch.Tensor | None = None


@dataclass(frozen=True)
class _RowGroup:
    """The rows one net is evaluated on in the targets: indices, inputs, support, a buffer."""

    idx: torch.Tensor  # long[R], into the rows of s' (or of the visited states)
    x: torch.Tensor  # float[R, n], those rows normalised
    support: torch.Tensor | None  # bool[R, A]
    h: torch.Tensor  # float[R, H], the hidden layer's buffer


class FitStrategy(Protocol):
    """How one cycle fits the nets on the experience (chosen once, from ``config.fit``)."""

    def fit(self, trainer: Trainer) -> float:
        """Run the cycle's ``sweeps`` of fitted Q-iteration; return the last mean loss."""
        ...


class CounterfactualFit:
    """Every live B_q on all of the counterfactual experience, all nets fitted together.

    Each net's pattern set is every env transition of E read from its automaton state (and
    its jumps at every visited state), restricted to the consistent rows (``cf.weight``,
    ``cf.jump_w``).  Rprop adapts each weight's step from the sign of its own gradient only,
    and no weight of B_q enters another net's loss, so one optimiser over the sum of the
    per-net losses takes exactly the steps that one optimiser per net would.  The pattern
    sets are packed once per cycle (:mod:`ltlsynth.synth.packing`).  The targets are read
    from the nets as they are at the start of each sweep (every sweep moves values one step
    further backwards, where the paper's schedule moves them through the whole automaton
    order at once); with ``rprop_carry`` the sweeps of a cycle share Rprop's step sizes.
    """

    def fit(self, trainer: Trainer) -> float:
        cfg = trainer.config
        pats = packing.pack(trainer.counterfactual_set(), trainer.nets, trainer.device)
        if not pats.batches:
            return math.nan
        if trainer.nets.survival:
            return self.fit_autograd(trainer, pats)

        twin = trainer.twin
        sets = [trainer.nets] if twin is None else [trainer.nets, twin]
        # The nets' weights are fitted packed per batch (packing.PackedFit), the twin nets'
        # too (they fit the same targets): the same floats as one optimiser per set over
        # the nets' own weights, sweep after sweep.
        kernel = packing.PackedFit(pats, sets)
        plan = trainer.target_plan(pats.cf)

        def rprop() -> FlatRprop:
            return FlatRprop([kernel.param], lr=cfg.rprop_lr)

        carried = rprop() if cfg.rprop_carry else None
        loss = math.nan
        for i in range(cfg.sweeps):
            if i:
                kernel.store()  # the targets read the nets
            loss = self.sweep(trainer, pats, carried or rprop(), kernel, plan)
        kernel.store()
        return loss

    @staticmethod
    def sweep(
        trainer: Trainer,
        pats: packing.PackedPatterns,
        opt: FlatRprop,
        kernel: packing.PackedFit,
        plan: _TargetPlan | None = None,
    ) -> float:
        """One sweep: fresh targets, then ``epochs`` Rprop epochs; return the mean loss.

        :class:`FlatRprop` is ``torch.optim.Rprop``'s update bit for bit, in fewer calls;
        :class:`~ltlsynth.synth.packing.PackedFit` is the gradient of
        ``packing.losses(...).sum()`` bit for bit on its packed weights (``opt`` steps
        them; the nets must hold them, :meth:`~ltlsynth.synth.packing.PackedFit.store`).
        The loss is the first set's.  ``plan``: the cycle's :meth:`Trainer.target_plan`.
        """
        flat = trainer.targets(pats.cf, plan)
        targets = [flat[b.target_index] for b in pats.batches]
        per = torch.full((1,), math.nan)
        for _ in range(trainer.config.epochs):
            opt.zero_grad()
            per = kernel.epoch(targets)
            opt.step()
        return float(per.detach().mean())

    @staticmethod
    def fit_autograd(trainer: Trainer, pats: packing.PackedPatterns) -> float:
        """The fit by autograd on the nets' own weights, for the survival factorisation.

        :class:`~ltlsynth.synth.packing.PackedFit`'s hand-written backward covers the plain
        value loss; the survival nets' second output and logistic loss
        (:func:`ltlsynth.synth.packing.losses`) go through autograd instead.
        """
        cfg = trainer.config
        sets = [trainer.nets] if trainer.twin is None else [trainer.nets, trainer.twin]
        carried = [FlatRprop(n.parameters(), lr=cfg.rprop_lr) for n in sets]
        flags = trainer.dead_flags(pats.cf)
        dead = [flags[b.target_index] for b in pats.batches]
        loss = math.nan
        for _ in range(cfg.sweeps):
            flat = trainer.targets(pats.cf)
            targets = [flat[b.target_index] for b in pats.batches]
            for k, nets in enumerate(sets):
                opt = (
                    carried[k] if cfg.rprop_carry else FlatRprop(nets.parameters(), lr=cfg.rprop_lr)
                )
                per = torch.full((1,), math.nan)
                for _ in range(cfg.epochs):
                    opt.zero_grad()
                    per = packing.losses(nets, pats.batches, targets, dead)
                    per.sum().backward()
                    opt.step()
                if k == 0:
                    loss = float(per.detach().mean())
        return loss


class ProjectionFit:
    """The paper's fit (Section 3): B_q on its projection E_q, accepting states first.

    Targets ``r + γ max_{a' valid at q'} B_q'(s', a')`` are read from the nets as they are at
    that moment, so values flow backwards through the automaton within one sweep; a
    transition into the rejecting sink has target ``r``.  A fresh Rprop per net and sweep.
    """

    def fit(self, trainer: Trainer) -> float:
        loss = math.nan
        for _ in range(trainer.config.sweeps):
            loss = self.sweep(trainer)
        return loss

    @staticmethod
    def sweep(trainer: Trainer) -> float:
        """One backward pass over the automaton states; return the mean loss."""
        cfg, e, dev, nets = trainer.config, trainer.experience, trainer.device, trainer.nets
        if len(e) == 0:
            return math.nan
        f32 = torch.float32
        s = torch.as_tensor(e.s, dtype=f32, device=dev)
        s2 = torch.as_tensor(e.s2, dtype=f32, device=dev)
        q2 = torch.as_tensor(e.q2, device=dev)
        a = torch.as_tensor(e.a, device=dev)
        r = torch.as_tensor(e.r, dtype=f32, device=dev)
        done = torch.as_tensor(e.done, device=dev)
        losses: list[float] = []
        for q in trainer.order:
            idx = torch.as_tensor(e.projection(q), device=dev)
            if idx.numel() == 0:
                continue
            with torch.no_grad():
                q2i = q2[idx]
                # q' = -1 is the rejecting sink (the product folds dead states into it)
                stop = done[idx] | (q2i < 0) | trainer.dead_t[q2i.clamp(min=0)]
                qi = q2i.clamp(min=0)
                nxt = masked_max(nets(s2[idx], qi), trainer.mask_t[qi])
                target = r[idx] + cfg.gamma * torch.where(stop, torch.zeros_like(nxt), nxt)
                target = target.clamp(trainer.v_lo, trainer.v_hi)
            xs, acts = s[idx], a[idx]
            opt = FlatRprop(nets.parameters(), lr=cfg.rprop_lr)
            loss = torch.zeros(())
            for _ in range(cfg.epochs):
                opt.zero_grad()
                pred = nets.forward_one(xs, q).gather(1, acts[:, None]).squeeze(1)
                loss = torch.mean(nets.fit_loss(pred, target))
                loss.backward()
                opt.step()
            losses.append(float(loss.detach()))
        return float(np.mean(losses)) if losses else math.nan


FIT_STRATEGIES: dict[str, type[FitStrategy]] = {
    "counterfactual": CounterfactualFit,
    "projection": ProjectionFit,
}


@dataclass
class Trainer:
    """LCNFQ on one product, one cycle at a time (so the CLI can show progress and checkpoint).

    Call :meth:`run` for the whole algorithm, or :meth:`step` repeatedly until
    :attr:`finished`.  One cycle (:meth:`_step`) reads collect -> fit -> evaluate -> stop.
    """

    product: ProductLike
    config: LcnfqConfig
    nets: QNets = field(init=False)
    best_nets: QNets = field(init=False)
    experience: ExperienceSet = field(init=False)
    history: list[CycleRecord] = field(default_factory=list)
    cycle: int = 0
    best_cycle: int = -1
    best_success: float = -1.0
    since_improvement: int = 0
    perfect_cycles: int = 0
    seconds: float = 0.0
    stop_reason: str = ""
    #: The nets and correction of the :data:`EXAM_POOL` best cycles by score (the later on
    #: ties), the candidates that the exam at the stop may keep.
    pool: dict[int, tuple[dict[str, torch.Tensor], CellCorrection | None]] = field(
        default_factory=dict
    )

    def __post_init__(self) -> None:
        p, cfg = self.product, self.config
        self.device = torch.device(cfg.device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise LtlsynthError("--device cuda: CUDA is not available on this machine")
        self.rng = stream(cfg.seed, "train")
        box = _input_box(p.env, cfg.seed)
        r_lo, r_hi = _reward_range(p)
        # Q lies in [r_min, r_max] / (1 - γ); clipping the targets to that box keeps the
        # fitted iteration a contraction where the nets extrapolate wildly.
        self.v_lo, self.v_hi = r_lo / (1.0 - cfg.gamma), r_hi / (1.0 - cfg.gamma)
        offset = 1.0
        if cfg.value_map == "log":
            if not (r_lo >= 0.0 and 0.0 < r_hi < math.inf):
                raise LtlsynthError(
                    "value_map log needs rewards in [0, r_max] with a finite r_max > 0 "
                    f"(this product's are in [{r_lo:g}, {r_hi:g}])"
                )
            offset = cfg.log_offset * self.v_hi

        def make_nets(seed: int) -> QNets:
            nets = QNets(
                p.num_q,
                p.env.state_dim,
                p.num_actions,
                cfg.hidden,
                activation=cfg.activation,
                low=box[0],
                high=box[1],
                generator=torch.Generator().manual_seed(seed),
                zero_output=cfg.zero_init,
                value_map=cfg.value_map,
                value_offset=offset,
                survival=cfg.survival,
            ).to(self.device)
            nets.clip = cfg.fit_clip
            nets.log_fit = cfg.fit_space == "log"
            nets.floor_fit = cfg.fit_space == "floor"
            return nets

        self.nets = make_nets(cfg.seed)
        self.best_nets = copy.deepcopy(self.nets)
        self.twin: QNets | None = None
        if cfg.twin:
            self.twin = make_nets(int(stream(cfg.seed, "twin").integers(2**62)))
        self.experience = ExperienceSet(p.env.state_dim)
        self.count_box = box
        self.mask = mask_table(p)
        self.mask_t = torch.as_tensor(self.mask, device=self.device)
        self.dead_t = torch.as_tensor(np.asarray(p.dead, dtype=bool), device=self.device)
        self.order = [int(q) for q in p.backward_order()]
        self.fitter: FitStrategy = FIT_STRATEGIES[cfg.fit]()
        self.idle_rule = (
            IdleRule.of(p, cfg.horizon if cfg.idle_stay else None) if cfg.idle_choice else None
        )
        #: This cycle's candidate correction, and the kept candidate's.
        self.correction: CellCorrection | None = None
        self.best_correction: CellCorrection | None = None
        self._cf_cache: tuple[int, int, CounterfactualSet] | None = None

    # ------------------------------------------------------------------ one cycle
    @property
    def finished(self) -> bool:
        """Whether a stopping rule has fired."""
        return bool(self.stop_reason)

    def step(self) -> CycleRecord:
        """Run one cycle (collect, fit, evaluate) and apply the stopping rules.

        Torch runs with ``config.threads`` intra-op threads during the cycle (restored after):
        the nets are small, so one thread is fastest, and a fixed count keeps float
        reductions, hence the weights, reproducible.
        """
        before = torch.get_num_threads()
        torch.set_num_threads(self.config.threads)
        try:
            return self._step()
        finally:
            torch.set_num_threads(before)

    def _step(self) -> CycleRecord:
        t0 = time.perf_counter()
        eps = self._collect()
        loss = self.fitter.fit(self)
        res = self._evaluate()
        rec = self._record(eps, loss, res, time.perf_counter() - t0)
        self._keep_best(rec)
        self._apply_stopping_rules()
        return self.history[-1]  # the exam at the stop may have added env steps

    def _evaluate(self) -> RolloutResult:
        """Judge the greedy policy on fresh test runs, confirming a perfect-looking one.

        Every cycle draws its own test runs (``stream(seed, "test", cycle)``): judged on the
        same runs every cycle, a policy that fails 3-4 % of fresh runs passes them by
        chance in some cycle, and the stopping rule and the choice of the kept policy
        overfit those runs.  When all ``test_runs`` succeed, ``confirm_runs`` more are drawn
        (a two-stage sequential test, so the extra environment steps go only to candidates);
        the cycle's evidence is all of them together.  With ``confirm_stop`` the confirmation
        ends at its first run that enters the sink, and only the runs that failed then are
        added to the evidence (measured in ``docs/lcnfq.md``, "Stopping the confirmation").
        With ``correct_cell``, a plain choice that fails a test run has a rival, the
        corrected choice on the same runs (:meth:`fit_correction`); the better one goes on.
        """
        cfg = self.config
        res = rollout(
            self.product,
            self.greedy(),
            cfg.test_runs,
            cfg.horizon,
            stream(cfg.seed, "test", self.cycle),
        )
        self.correction = None
        if cfg.correct_cell is not None and not bool(res.success.all()):
            corr = self.fit_correction()
            if corr is not None:
                # the corrected choice on the same test runs (common random numbers)
                alt = rollout(
                    self.product,
                    self.greedy(correction=corr),
                    cfg.test_runs,
                    cfg.horizon,
                    stream(cfg.seed, "test", self.cycle),
                )
                both = res.steps + alt.steps
                if int(alt.success.sum()) > int(res.success.sum()):
                    res, self.correction = alt, corr
                res = dataclasses.replace(res, steps=both)
        choose = self.greedy(correction=self.correction)
        if cfg.confirm_runs is not None and bool(res.success.all()):
            more = rollout(
                self.product,
                choose,
                cfg.confirm_runs,
                cfg.horizon,
                stream(cfg.seed, "confirm", self.cycle),
                stop_at_failure=cfg.confirm_stop,
            )
            res = RolloutResult(
                success=np.concatenate([res.success, more.success]),
                hits=np.concatenate([res.hits, more.hits]),
                alive=np.concatenate([res.alive, more.alive]),
                steps=res.steps + more.steps,
                died_at=np.concatenate([res.died_at, more.died_at]),
            )
        return res

    def _collect(self) -> float:
        """Add this cycle's exploration episodes to E (within the budget); return ε."""
        cfg = self.config
        eps = cfg.epsilon(self.cycle)
        budget = None if cfg.max_samples is None else cfg.max_samples - len(self.experience)
        if budget is None or budget > 0:
            collect_episodes(
                self.product,
                self.experience,
                episodes=cfg.episodes,
                length=cfg.episode_length,
                epsilon=eps,
                values=None if self.cycle == 0 else self.values_fn(),
                rng=self.rng,
                max_new=budget,
                hold=cfg.explore_hold,
                counts=self._visit_counts(),
                uniform_share=cfg.explore_uniform,
                restart=self._hopeless() if cfg.restart_hopeless else None,
            )
        if self.cycle == 0 and len(self.experience):
            self._scale_from_data()
        return eps

    def _record(self, eps: float, loss: float, res: RolloutResult, seconds: float) -> CycleRecord:
        eval_steps = (self.history[-1].eval_steps if self.history else 0) + res.steps
        rec = CycleRecord(
            cycle=self.cycle,
            samples=len(self.experience),
            epsilon=eps,
            value_s0=self.value_s0(),
            success_rate=res.success_rate,
            loss=loss,
            seconds=self.seconds + seconds,
            eval_steps=eval_steps,
            env_steps=len(self.experience) + eval_steps,
            test_count=int(res.success.size),
            score=wilson_lower(
                int(res.success.sum()), int(res.success.size), self.config.confidence_z
            ),
            corrected=self.correction is not None,
        )
        self.seconds = rec.seconds
        self.history.append(rec)
        return rec

    def _keep_best(self, rec: CycleRecord) -> None:
        """Keep the nets of the best test evidence so far (the later on ties).

        Policies are ranked by the Wilson lower bound of their success (``rec.score``), not
        by the raw rate: 20 of 20 is weaker evidence than 119 of 120.  A cycle counts as
        perfect when every one of its runs, the confirmation runs included, succeeded.
        With ``patience_after_budget`` only cycles with the sample budget spent count as
        cycles without improvement.
        """
        if rec.success_rate >= 1.0:
            self.perfect_cycles += 1
        if rec.score > self.best_success:
            self.since_improvement = 0
        elif self._budget_spent():
            self.since_improvement += 1
        if rec.score >= self.best_success:
            self.best_success = rec.score
            self.best_cycle = rec.cycle
            self.best_nets.load_state_dict(self.nets.state_dict())
            self.best_correction = self.correction
        if self.config.exam_runs is not None:
            self.pool[rec.cycle] = (
                {k: v.detach().clone() for k, v in self.nets.state_dict().items()},
                self.correction,
            )
            by_cycle = {r.cycle: r for r in self.history}
            while len(self.pool) > EXAM_POOL:
                del self.pool[min(self.pool, key=lambda c: (by_cycle[c].score, c))]

    def _budget_spent(self) -> bool:
        """Whether the no-improvement rule may count this cycle (``patience_after_budget``)."""
        cfg = self.config
        return (
            not cfg.patience_after_budget
            or cfg.max_samples is None
            or len(self.experience) >= cfg.max_samples
        )

    def _apply_stopping_rules(self) -> None:
        """Stop on confirmed success, on no improvement, or at the cycle budget.

        With ``patience_after_budget`` the no-improvement rule counts only the cycles after
        the sample budget is spent: a policy that has not been confirmed while experience can
        still be collected is not given up on, and a partial success before the budget is
        spent does not start the count (the budget caps the samples of a hard seed; it is
        the mean over seeds that the paper's figure compares with).
        """
        cfg = self.config
        self.cycle += 1
        done_after = cfg.stop_after_perfect
        spent = self._budget_spent()
        if done_after is not None and self.perfect_cycles >= done_after:
            self.stop_reason = f"every test run succeeded in {done_after} cycles"
        elif spent and self.best_success > 0 and self.since_improvement >= cfg.patience:
            self.stop_reason = f"no improvement for {cfg.patience} cycles"
        elif self.cycle >= cfg.cycles:
            self.stop_reason = f"cycle budget ({cfg.cycles})"
        if self.stop_reason:
            self._exam()

    def _exam(self) -> None:
        """Judge the candidate about to be kept on ``exam_runs`` more fresh runs.

        Only a candidate that succeeded in every run it was judged on takes the exam: its
        record counts the exam's runs (``CycleRecord.exam_runs``), and when one fails, the
        best candidate is chosen again, from the pool, and examined in turn.  At most
        ``len(pool) - 1`` demotions, so the best cycle by score is always in the pool (a
        cycle left out of it ranked below every cycle in it, and only examined cycles lose
        score).  Training stops all the same: an exam changes which candidate is kept, not
        when training ends.
        """
        cfg = self.config
        if cfg.exam_runs is None or not self.pool:
            return
        t0 = time.perf_counter()
        index = {r.cycle: i for i, r in enumerate(self.history)}
        exams = len(self.pool) - (1 if len(self.history) > len(self.pool) else 0)

        def best() -> int:
            return max(self.pool, key=lambda c: (self.history[index[c]].score, c))

        nets = copy.deepcopy(self.best_nets)
        steps = 0
        for _ in range(exams):
            rec = self.history[index[best()]]
            if rec.success_rate < 1.0 or rec.exam_runs:
                break
            state, corr = self.pool[rec.cycle]
            nets.load_state_dict(state)
            res = rollout(
                self.product,
                self.greedy(nets, corr),
                cfg.exam_runs,
                cfg.horizon,
                stream(cfg.seed, "exam", rec.cycle),
                stop_at_failure=cfg.confirm_stop,
            )
            ok = round(rec.success_rate * rec.test_count) + int(res.success.sum())
            runs = rec.test_count + int(res.success.size)
            self.history[index[rec.cycle]] = dataclasses.replace(
                rec,
                exam_runs=int(res.success.size),
                test_count=runs,
                success_rate=ok / runs,
                score=wilson_lower(ok, runs, cfg.confidence_z),
            )
            steps += res.steps
            if not bool(res.success.all()):
                self.perfect_cycles -= 1
        kept = best()
        state, corr = self.pool[kept]
        self.best_cycle, self.best_success = kept, self.history[index[kept]].score
        self.best_nets.load_state_dict(state)
        self.best_correction = corr
        self.seconds += time.perf_counter() - t0
        last = self.history[-1]
        self.history[-1] = dataclasses.replace(
            last,
            eval_steps=last.eval_steps + steps,
            env_steps=last.env_steps + steps,
            seconds=self.seconds,
        )

    # ------------------------------------------------------------------ acting
    def greedy(
        self, nets: QNets | None = None, correction: CellCorrection | None = None
    ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """The greedy chooser ``(s, q) -> argmax_{a valid at q} B_q(s, a)`` of ``nets``.

        With ``correction`` the values are corrected first; with ``idle_choice`` the idle
        rule applies (:func:`make_greedy`).
        """
        return make_greedy(
            self.nets if nets is None else nets, self.mask, self.device, self.idle_rule, correction
        )

    def fit_correction(self) -> CellCorrection | None:
        """The local correction of the nets as they are, from their residuals on E.

        The residual of a counterfactual env row is its fitted Q-iteration target
        (:meth:`targets`) minus the nets' value of its action (:mod:`ltlsynth.synth.correction`).
        """
        cfg, p = self.config, self.product
        if cfg.correct_cell is None or not len(self.experience):
            return None
        cf = self.counterfactual_set()
        k, n = cf.q2.shape
        if not k or not n:
            return None
        y = self.targets(cf)[: k * n].reshape(k, n)
        with torch.inference_mode():
            st = torch.as_tensor(cf.s, dtype=torch.float32, device=self.device)
            at = torch.as_tensor(cf.a, device=self.device)[:, None]
            every = self.nets.to_value(self.nets.forward_all(st))  # [Q, N, A]
            states = torch.as_tensor(np.asarray(cf.states, dtype=np.int64), device=self.device)
            pred = every[states].gather(2, at[None].expand(k, -1, -1))[:, :, 0]
        residual = (y - pred).double().cpu().numpy()
        return fit_correction(
            low=self.count_box[0],
            high=self.count_box[1],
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

    def values_fn(self) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """``(s, q) -> B_q(s, ·)`` as float64 numpy, -inf at invalid actions (for exploration)."""
        nets, mask_t, dev = self.nets, self.mask_t, self.device

        def values(s: np.ndarray, q: np.ndarray) -> np.ndarray:
            with torch.inference_mode():
                st = torch.as_tensor(s, dtype=torch.float32, device=dev)
                qt = torch.as_tensor(np.asarray(q, dtype=np.int64), device=dev)
                v = masked_values(nets.forward(st, qt), mask_t[qt])
                return v.cpu().double().numpy()

        return values

    def value_s0(self, nets: QNets | None = None) -> float:
        """``U(s0) = max_a B_q0(s0, a)``, averaged over a fixed set of start states."""
        n = self.nets if nets is None else nets
        batch = self.product.reset(self.config.test_runs, stream(self.config.seed, "test"))
        with torch.no_grad():
            st = torch.as_tensor(batch.s, dtype=torch.float32, device=self.device)
            qt = torch.as_tensor(batch.q, device=self.device).long()
            v = masked_max(n(st, qt), self.mask_t[qt])
        return float(v.mean())

    def _hopeless(self) -> np.ndarray:
        """The letters at which an exploration run is restarted (from the letters in E)."""
        p, e = self.product, self.experience
        nv = np.asarray(p.delta).shape[1]
        seen = np.zeros(nv, dtype=bool)
        if len(e):
            states = np.concatenate([e.s, e.s2])
            letters = p.labels_to_valuation(p.env.labels_batch(states))
            seen[np.asarray(letters, dtype=np.int64)] = True
        return hopeless_letters(p, seen)

    def _visit_counts(self) -> VisitCounts | None:
        """The visit counts of the experience so far (None unless ``explore_counts`` is set)."""
        cell = self.config.explore_counts
        if cell is None:
            return None
        lo, hi = self.count_box
        actions = self.mask.shape[1] if self.config.count_actions else 0
        try:
            counts = VisitCounts.grid(lo, hi, cell, self.product.num_q, actions)
        except ValueError as exc:
            raise LtlsynthError(f"bad LCNFQ option: explore_counts: {exc}") from exc
        counts.add(self.experience.s, self.experience.q, self.experience.a)
        return counts

    def _scale_from_data(self) -> None:
        """Fix the input box to the states seen in the first collection round (+25% margin)."""
        e = self.experience
        seen = np.concatenate([e.s, e.s2])
        lo, hi = seen.min(axis=0), seen.max(axis=0)
        margin = np.maximum(0.25 * (hi - lo), 1e-3)
        self.nets.set_input_box(lo - margin, hi + margin)
        self.best_nets.set_input_box(lo - margin, hi + margin)
        if self.twin is not None:
            self.twin.set_input_box(lo - margin, hi + margin)

    # ------------------------------------------------------------------ fitting helpers
    def counterfactual_set(self) -> CounterfactualSet:
        """E expanded to every live automaton state (:func:`counterfactual`).

        The random reward term of the counterfactual rows (if the product has one) is drawn
        from the cycle's own "reward_noise" stream, so a resumed run redraws the same.
        """
        key = (self.cycle, len(self.experience))
        if self._cf_cache is not None and self._cf_cache[:2] == key:
            return self._cf_cache[2]
        noise = stream(self.config.seed, "reward_noise", self.cycle)
        e = self.experience
        idle = self.product.env.idle_action
        if idle is not None and self.config.idle_rows:
            e = with_idle_rows(e, int(idle), self.product.num_env_actions)
        cf = counterfactual(self.product, e, self.order, noise)
        self._cf_cache = (*key, cf)
        return cf

    def targets(self, cf: CounterfactualSet, plan: _TargetPlan | None = None) -> torch.Tensor:
        """The fitted Q-iteration targets of every counterfactual row, flat (env, then jumps).

        ``r + γ max_{a' valid at q'} B_q'(s', a')`` from the nets as they are now, ``r``
        where the row ends in the sink; clipped to the value range.  Only the pairs
        ``(q', s')`` that some row bootstraps from are evaluated (:meth:`target_plan`, about
        a quarter of all ``|Q| x N`` on the Mars tasks); the others are never read.  ``plan``:
        :meth:`target_plan` of ``cf``, made once for the sweeps of a cycle (default: anew).
        """
        cfg = self.config
        if plan is None or plan.cf is not cf:
            plan = self.target_plan(cf)
        with torch.no_grad():
            v2 = self._max_valid_rows(plan.rows_s2)  # [Q, N]
            nxt = v2[plan.q2, plan.cols]
            target = plan.r + cfg.gamma * torch.where(plan.done, torch.zeros_like(nxt), nxt)
            out = [target.clamp(self.v_lo, self.v_hi).reshape(-1)]
            if cf.jump_q.shape[0]:
                assert plan.rows_vis is not None and plan.jq2 is not None and plan.jr is not None
                vv = self._max_valid_rows(plan.rows_vis)
                jn = vv[plan.jq2.clamp(min=0)]
                jn = torch.where((plan.jq2 >= 0)[:, None], jn, torch.zeros_like(jn))
                jt = plan.jr + cfg.gamma * jn
                out.append(jt.clamp(self.v_lo, self.v_hi).reshape(-1))
            return torch.cat(out)

    def dead_flags(self, cf: CounterfactualSet) -> torch.Tensor:
        """Which flat targets (layout of :meth:`targets`) end in the sink or a dead state."""
        env = torch.as_tensor(cf.done, device=self.device).reshape(-1)
        if not cf.jump_q.shape[0]:
            return env
        jq2 = torch.as_tensor(cf.jump_q2, device=self.device)
        jumps = (jq2 < 0)[:, None].expand(-1, cf.visited.shape[0]).reshape(-1)
        return torch.cat([env, jumps])

    def target_plan(self, cf: CounterfactualSet) -> _TargetPlan:
        """What :meth:`targets` reads of ``cf``, as tensors: which rows each net is evaluated on.

        Within a cycle's fit the targets are recomputed every sweep from the same ``cf``,
        experience, configuration and input box, so the counterfactual fit makes this once
        per cycle: the tensors of ``cf``, the rows per net, their normalised inputs and
        support masks, and the hidden-layer buffers.  The inputs are normalised by the
        first nets' box, which the twin nets share (:meth:`_scale_from_data`).
        """
        dev, f32 = self.device, torch.float32
        num_q, n = self.nets.num_q, cf.s.shape[0]
        hidden, state_dim, acts = self.nets.hidden, self.nets.state_dim, self.nets.num_actions

        def groups(states: np.ndarray, need: np.ndarray) -> _RowPlan:
            st = torch.as_tensor(states, dtype=f32, device=dev)
            sup = self._support(states)
            rows = states.shape[0]
            # torch's batched matmul multiplies a pair with rows * inner * columns < 400 by
            # a plain loop of its own instead of BLAS (torch.mm always uses BLAS; measured:
            # the floats differ), so the row-wise evaluation gives the dense floats only
            # where the dense one uses BLAS in both layers; smaller sets stay dense.
            if rows * state_dim * hidden < 400 or rows * hidden * acts < 400:
                return _RowPlan(rows, None, st, sup)
            out: list[_RowGroup | None] = []
            with torch.no_grad():
                for q in range(num_q):
                    if not need[q].any():
                        out.append(None)
                        continue
                    picked = np.flatnonzero(need[q])
                    # BLAS multiplies a single row by another kernel (a matrix-vector
                    # product): evaluate it twice, as a matrix of two rows
                    padded = np.repeat(picked, 2) if picked.size == 1 else picked
                    idx = torch.as_tensor(picked, device=dev)
                    x = self.nets.normalise(st[torch.as_tensor(padded, device=dev)])
                    h = torch.empty((x.shape[0], hidden), dtype=x.dtype, device=dev)
                    sub = None if sup is None else sup[torch.as_tensor(padded, device=dev)]
                    out.append(_RowGroup(idx, x, sub, h))
            return _RowPlan(rows, out)

        need = np.zeros((num_q, n), dtype=bool)
        for j in range(cf.q2.shape[0]):
            live = np.flatnonzero(cf.q2[j] >= 0)
            need[cf.q2[j, live], live] = True
        plan = _TargetPlan(
            cf=cf,
            rows_s2=groups(cf.s2, need),
            q2=torch.as_tensor(cf.q2, device=dev).clamp(min=0),
            cols=torch.arange(n, device=dev)[None, :],
            done=torch.as_tensor(cf.done, device=dev),
            r=torch.as_tensor(cf.r, dtype=f32, device=dev),
        )
        if cf.jump_q.shape[0]:
            jneed = np.zeros((num_q, cf.visited.shape[0]), dtype=bool)
            jneed[cf.jump_q2[cf.jump_q2 >= 0]] = True
            plan.rows_vis = groups(cf.visited, jneed)
            plan.jq2 = torch.as_tensor(cf.jump_q2, device=dev)
            plan.jr = torch.as_tensor(cf.jump_r, dtype=f32, device=dev)
        return plan

    def _max_valid_rows(self, plan: _RowPlan) -> torch.Tensor:
        """:meth:`_max_valid_all` on the rows of ``plan`` only (per q); 0 elsewhere: ``[Q, n]``.

        Every entry is the same float as in the dense evaluation: a net's output on a row
        does not depend on the other rows of the BLAS matmul (``tests/test_packing.py``).
        """
        if plan.groups is None:
            assert plan.s is not None
            return self._max_valid_all(plan.s, plan.support)
        out = torch.zeros((self.nets.num_q, plan.n), dtype=self.nets.w1.dtype, device=self.device)
        for q, g in enumerate(plan.groups):
            if g is None:
                continue
            mask = self.mask_t[q][None, :]
            if g.support is not None:
                mask = mask & g.support
            first = self.nets.head_one(g.x, q, out=g.h)
            if self.twin is not None:
                # clipped double Q, as in _max_valid_all
                best = masked_argmax(first, mask)[:, None]
                second = self.twin.head_one(g.x, q, out=g.h)
                pair = torch.minimum(first.gather(1, best), second.gather(1, best))
                values = self.nets.to_value(pair.squeeze(1))
                none = ~mask.expand_as(first).any(dim=1)
                values = torch.where(none, torch.zeros_like(values), values)
            else:
                values = self.nets.to_value(masked_max(first, mask, empty=math.nan))
                values = torch.where(torch.isnan(values), torch.zeros_like(values), values)
            out[q, g.idx] = values[: g.idx.shape[0]]
        return out

    def _max_valid_all(self, s: torch.Tensor, support: torch.Tensor | None = None) -> torch.Tensor:
        """``max_{a valid at q} B_q(s, a)`` for every automaton state q, as values: ``[Q, N]``.

        With ``support`` (bool ``[N, A]``) only over the supported actions; 0 where none is.
        """
        mask = self.mask_t[:, None, :]
        if support is not None:
            mask = mask & support[None, :, :]
        if self.twin is not None:
            # clipped double Q: the first nets choose, the smaller of the two values counts
            first = self.nets.forward_all(s)
            best = masked_argmax(first, mask)[..., None]  # [Q, N, 1]
            pair = torch.minimum(first.gather(2, best), self.twin.forward_all(s).gather(2, best))
            values = self.nets.to_value(pair.squeeze(2))
            none = ~mask.expand_as(first).any(dim=2)
            return torch.where(none, torch.zeros_like(values), values)
        scores = masked_max(self.nets.forward_all(s), mask, empty=math.nan)
        values = self.nets.to_value(scores)
        return torch.where(torch.isnan(values), torch.zeros_like(values), values)

    def _support(self, s: np.ndarray) -> torch.Tensor | None:
        """Which actions E holds from the count cell of each state (``support_max``).

        Batch-constrained fitted Q-iteration (Fujimoto, Meger, Precup, "Off-Policy Deep
        Reinforcement Learning without Exploration", ICML 2019): a bootstrapped max over
        actions never taken near s' reads the nets where they only extrapolate, and fitted
        Q-iteration feeds such overestimates back into themselves (a greedy policy that
        "stays" at the start valued like the goal).  Env transitions count from any
        automaton state (they are product moves from every consistent one); ε-jumps are
        always supported (they are counterfactual rows at every visited state).
        """
        cell = self.config.explore_counts
        if not self.config.support_max or cell is None:
            return None
        e, n_env = self.experience, self.product.num_env_actions
        lo, hi = self.count_box
        grid = VisitCounts.grid(lo, hi, cell, 1, self.mask.shape[1])
        env_rows = e.a < n_env
        grid.add(e.s[env_rows], np.zeros(int(env_rows.sum()), dtype=np.int64), e.a[env_rows])
        tried = grid.tried[0, grid.cells(s)] > 0  # [N, A]
        tried[:, n_env:] = True
        return torch.as_tensor(tried, device=self.device)

    # ------------------------------------------------------------------ results, snapshots
    def run(self, on_cycle: Callable[[Trainer, CycleRecord], None] | None = None) -> LcnfqResult:
        """Run cycles until a stopping rule fires; call ``on_cycle`` after each."""
        while not self.finished:
            rec = self.step()
            if on_cycle is not None:
                on_cycle(self, rec)
        return self.result()

    def result(self) -> LcnfqResult:
        """The best nets and the history so far."""
        return LcnfqResult(
            nets=self.best_nets,
            history=list(self.history),
            best_cycle=self.best_cycle,
            samples=len(self.experience),
            seconds=self.seconds,
            stop_reason=self.stop_reason,
            env_steps=len(self.experience) + (self.history[-1].eval_steps if self.history else 0),
            correction=self.best_correction,
        )

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: nets, best nets, experience, RNG state, counters.

        Only tensors, numbers, strings, lists and dicts (``torch.load(weights_only=True)``).
        """
        return {
            "config": self.config.to_dict(),
            "nets": {k: v.detach().cpu() for k, v in self.nets.state_dict().items()},
            "best_nets": {k: v.detach().cpu() for k, v in self.best_nets.state_dict().items()},
            **(
                {}
                if self.twin is None
                else {"twin": {k: v.detach().cpu() for k, v in self.twin.state_dict().items()}}
            ),
            "experience": {
                k: (torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else v)
                for k, v in self.experience.to_dict().items()
            },
            "rng": _rng_state_to_plain(dict(self.rng.bit_generator.state)),
            "history": [r.to_dict() for r in self.history],
            "cycle": self.cycle,
            "best_cycle": self.best_cycle,
            "best_success": self.best_success,
            "since_improvement": self.since_improvement,
            "perfect_cycles": self.perfect_cycles,
            "seconds": self.seconds,
            "stop_reason": self.stop_reason,
            **(
                {}
                if self.best_correction is None
                else {"best_correction": self.best_correction.to_plain()}
            ),
            "pool": [
                {
                    "cycle": c,
                    "nets": {k: v.detach().cpu() for k, v in state.items()},
                    **({} if corr is None else {"correction": corr.to_plain()}),
                }
                for c, (state, corr) in self.pool.items()
            ],
        }

    def load_state_dict(self, d: dict[str, Any]) -> None:
        """Restore a snapshot taken by :meth:`state_dict` (same product and architecture)."""
        self.nets.load_state_dict({k: v.to(self.device) for k, v in d["nets"].items()})
        self.best_nets.load_state_dict({k: v.to(self.device) for k, v in d["best_nets"].items()})
        if self.twin is not None:
            self.twin.load_state_dict({k: v.to(self.device) for k, v in d["twin"].items()})
        ex = {
            k: (v.numpy() if isinstance(v, torch.Tensor) else v) for k, v in d["experience"].items()
        }
        self.experience = ExperienceSet.from_dict(ex)
        self.rng.bit_generator.state = _rng_state_from_plain(d["rng"])
        self.history = [CycleRecord(**r) for r in d["history"]]
        self.cycle = int(d["cycle"])
        self.best_cycle = int(d["best_cycle"])
        self.best_success = float(d["best_success"])
        self.since_improvement = int(d["since_improvement"])
        self.perfect_cycles = int(d.get("perfect_cycles", 0))
        self.seconds = float(d["seconds"])
        self.stop_reason = str(d["stop_reason"])
        p = self.product

        def correction(plain: Any) -> CellCorrection:
            return CellCorrection.from_plain(
                plain,
                state_dim=p.env.state_dim,
                num_q=p.num_q,
                num_env_actions=p.num_env_actions,
                source="checkpoint",
            )

        self.best_correction = correction(d["best_correction"]) if "best_correction" in d else None
        self.pool = {
            int(e["cycle"]): (
                {k: v.to(self.device) for k, v in e["nets"].items()},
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

    def choose(
        s: np.ndarray,
        q: np.ndarray,
        runs: np.ndarray | None = None,
        memo: ClearanceMemo | None = None,
        letters: np.ndarray | None = None,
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
                vals = idle.apply(vals, s, np.asarray(q), letters=letters, runs=runs, memo=memo)
            return vals.argmax(dim=-1).cpu().numpy()

    def memo_for(n: int) -> ClearanceMemo | None:
        """A :class:`ClearanceMemo` for ``n`` runs of :func:`rollout` (None: none needed)."""
        if idle is None or not idle.stay_margin or idle._clearance is None:
            return None
        return ClearanceMemo(n, int(idle._probes.shape[1]))

    choose.memo_for = memo_for  # type: ignore[attr-defined]
    return choose


def train(
    product: ProductLike,
    config: LcnfqConfig | None = None,
    on_cycle: Callable[[Trainer, CycleRecord], None] | None = None,
) -> LcnfqResult:
    """Synthesise a policy for ``product`` with LCNFQ (see the module docstring)."""
    return Trainer(product, config or LcnfqConfig()).run(on_cycle)
