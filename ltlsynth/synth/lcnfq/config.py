"""The settings of LCNFQ (:class:`LcnfqConfig`), grouped as the learner uses them.

One flat frozen dataclass, so that a policy file's ``config`` and a spec's options stay
flat keys (``clipped_double_q`` is ``twin``, ``idle_rows`` is ``idle_rows``): its fields are
declared in the groups of :data:`GROUPS` -- the nets, exploration, the fit, the greedy
choice, selection, the budget and the stopping rules, execution -- and
:meth:`LcnfqConfig.group` reads one group.  The defaults that a spec option stands for
(:data:`ltlsynth.config.ENGINE_DEFAULTS`) are read from :mod:`ltlsynth.config`, never
written here again (``tests/test_config.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, fields
from typing import Any

from ltlsynth import config as C
from ltlsynth.errors import LtlsynthError
from ltlsynth.synth.qnets import ACTIVATIONS, VALUE_MAPS

__all__ = ["FITS", "GROUPS", "LcnfqConfig"]

FITS = ("counterfactual", "projection")

#: The fields of :class:`LcnfqConfig` by group, in declaration order (:meth:`LcnfqConfig.group`).
GROUPS: dict[str, tuple[str, ...]] = {
    "nets": ("hidden", "activation", "value_map", "log_offset", "zero_init", "survival"),
    "objective": ("gamma",),
    "exploration": (
        "episodes",
        "episode_length",
        "epsilon_start",
        "epsilon_end",
        "epsilon_decay",
        "explore_hold",
        "explore_counts",
        "count_cell_moves",
        "explore_uniform",
        "restart_hopeless",
        "count_actions",
        "go_explore",
        "explore_patience",
    ),
    "fit": (
        "fit",
        "sweeps",
        "epochs",
        "rprop_lr",
        "rprop_carry",
        "fit_space",
        "fit_clip",
        "twin",
        "idle_rows",
        "support_max",
    ),
    "choice": ("idle_choice", "idle_stay", "correct_cell", "correct_cell_moves", "correct_prior"),
    "selection": (
        "sequential",
        "screen_runs",
        "value_gate",
        "test_runs",
        "test_horizon",
        "confirm_runs",
        "confirm_stop",
        "exam_runs",
        "confidence_z",
    ),
    "budget": ("cycles", "max_samples", "patience", "patience_after_budget", "stop_after_perfect"),
    "execution": ("seed", "device", "threads"),
}


@dataclass(frozen=True)
class LcnfqConfig:
    """Every setting of LCNFQ, with the engine's defaults.

    The defaults are what ``ltlsynth synth`` runs; a spec sets its task's seed, discount,
    episode length, horizon and budgets (:func:`ltlsynth.pipeline.lcnfq_config`).  The
    fields come in the groups of :data:`GROUPS`.  How the defaults differ from the paper,
    and the measurements behind them: ``docs/lcnfq.md``.
    """

    # -- nets: the nets B_q (ltlsynth.synth.qnets) -----------------------------------------
    #: Hidden units of each one-hidden-layer net B_q.
    hidden: int = C.HIDDEN
    #: Hidden activation, "tanh" or "relu".
    activation: str = "tanh"
    #: How the nets represent values: "identity" (the paper's) or "log", fitting
    #: ``log(Q + c)`` with ``c = log_offset * r_max / (1 - gamma)`` (van Seijen et al. 2019).
    value_map: str = "log"
    #: The offset c of the log value map, as a fraction of the largest value.
    log_offset: float = 1e-3
    #: Start every net's output layer at zero (every value 0, the lower end of the range).
    zero_init: bool = True
    #: Survival factorisation (:meth:`~ltlsynth.synth.qnets.QNets.combine`): each net also
    #: outputs, per action, the logit of the move ending in the sink or a dead automaton
    #: state; ``Q = P(alive) * Q_alive``, the value output fitted on the rows that stay
    #: alive.  Counterfactual fit only.
    survival: bool = False

    # -- objective ----------------------------------------------------------
    #: Discount gamma (a spec's ``discount``).
    gamma: float = C.DISCOUNT

    # -- exploration: collecting the experience set E (Section 3, experience.py) ---------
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
    #: Go-Explore restarts (:mod:`ltlsynth.synth.explore`): until E holds a frontier hit,
    #: this share of each cycle's episodes starts from the most advanced (cell, automaton
    #: state) pairs E has reached, the less visited ones first; 0: off (the default: on the
    #: task suite it found the frontier more often but did not win on success,
    #: docs/lcnfq.md).
    go_explore: float = 0.0
    #: Stop early, with the reason, when no run has met the accepting frontier and the
    #: most advanced automaton state reached was first reached this many samples ago;
    #: None: never.
    explore_patience: int | None = 8000

    # -- fit: the fit: fitted Q-iteration with Rprop (fit.py) ------------------------------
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
    #: Idle rows: where the env declares an idle action (``env.idle_action``, the rover's
    #: "stay"), the counterfactual set also reads it from the state of every env transition
    #: of E (:func:`~ltlsynth.synth.experience.with_idle_rows`); they are not environment
    #: samples.  A spec's ``idle_rows``.
    idle_rows: bool = False
    #: Batch-constrained bootstrap: the max of a target runs only over the env actions that
    #: E holds from the next state's count cell (needs ``explore_counts``).
    support_max: bool = False

    # -- choice: the greedy choice (choice.py; ltlsynth.synth.idle, ltlsynth.synth.correction)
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

    # -- selection: selection: judging and keeping candidates (selection.py) ---------------
    #: Sequential model selection (:meth:`~ltlsynth.synth.lcnfq.loop.Trainer._evaluate`):
    #: a cycle's candidate is first screened on ``screen_runs`` fresh runs, which stop as
    #: soon as their certain failures (runs in the sink) leave it no chance to beat the kept
    #: candidate's score; only a candidate that passes every screen run goes on to the
    #: ``confirm_runs`` confirmation.  Off: the fixed block of ``test_runs`` runs every
    #: cycle.  Measured in ``docs/lcnfq.md`` ("What model selection costs").
    sequential: bool = True
    #: Runs of the screen of a cycle's candidate (with ``sequential``).
    screen_runs: int = C.SCREEN_RUNS
    #: Judge no candidate whose value at the start, ``U(s0)``, is below the value of one
    #: accepting hit at the horizon (``r_p·γ^H``): by its own nets' estimate the greedy
    #: policy reaches nothing within the horizon (the first cycles' nets, before any reward
    #: reached them), so its runs would stall for the whole horizon (with ``sequential``).
    value_gate: bool = True
    #: Greedy test runs after each cycle, fresh draws every cycle (their env steps are
    #: counted in ``env_steps``).
    test_runs: int = C.TEST_RUNS
    #: Steps H of a test run (a spec's ``horizon``); None: the episode length.
    test_horizon: int | None = C.HORIZON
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

    # -- budget: the budget and the stopping rules (selection.py) --------------------------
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
    #: confirmation run; None: off.  With ``sequential`` a candidate that then fails its
    #: exam takes its cycle off the count, and training goes on.  (3 before the sequential
    #: selection: each perfect cycle costs ``confirm_runs`` runs of the whole horizon.)
    stop_after_perfect: int | None = 1

    # -- execution --------------------------------------------------------------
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
            (0.0 <= self.go_explore <= 1.0, "go_explore must be in [0, 1]"),
            (
                self.explore_patience is None or self.explore_patience >= 1,
                "explore_patience must be >= 1",
            ),
            (self.fit in FITS, f"fit must be one of {FITS}"),
            (
                not (self.survival and self.fit == "projection"),
                "survival works with the counterfactual fit only",
            ),
            (self.sweeps >= 1, "sweeps must be >= 1"),
            (self.epochs >= 0, "epochs must be >= 0"),
            (self.rprop_lr > 0, "rprop_lr must be > 0"),
            (self.test_runs >= 1, "test_runs must be >= 1"),
            (self.screen_runs >= 1, "screen_runs must be >= 1"),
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

    def group(self, name: str) -> dict[str, Any]:
        """The fields of group ``name`` of :data:`GROUPS` and their values."""
        return {k: getattr(self, k) for k in GROUPS[name]}
