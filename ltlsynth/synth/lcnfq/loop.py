"""Logically-Constrained Neural Fitted Q-iteration (Hasanbeig, Abate, Kroening, arXiv 1809.07823).

The algorithm of Section 3, as :class:`Trainer` runs it, one *cycle* at a time
(:meth:`Trainer._step` reads exactly this):

1. **Collect** (:meth:`Trainer._collect`).  Run ``episodes`` episodes of at most
   ``episode_length`` steps on the on-the-fly product, ε-greedy on the current nets (the
   first round uniformly random), and add every transition ``(s, q, a, s', q', r, done)`` to
   the experience set E (:mod:`ltlsynth.synth.experience`), within the sample budget.
2. **Fit** (:mod:`~ltlsynth.synth.lcnfq.fit`).  Fitted Q-iteration: targets
   ``r + γ · max_{a' valid at q'} B_q'(s', a')`` read from the nets (``r`` for a transition
   into the rejecting sink), ``epochs`` epochs of Rprop per sweep on the squared error of
   the taken action.  By default every net is fitted on the *counterfactual product
   experience* (every env transition of E read from every automaton state a run can be in
   there, Toro Icarte et al., ICML 2018), all nets together; ``fit="projection"`` is the
   paper's projection E_q with its backward schedule.
3. **Evaluate** (:meth:`Trainer._evaluate`).  Judge the greedy policy
   (:mod:`~ltlsynth.synth.lcnfq.choice`) sequentially (``sequential``): not at all while
   ``U(s0)`` expects no hit within the horizon (``value_gate``); else on ``screen_runs``
   fresh runs of ``test_horizon`` steps (new draws every cycle), stopped once their certain
   failures decide that it cannot beat the kept candidate; and, when all of them succeed,
   on ``confirm_runs`` more (stopped at the first run that enters the sink,
   ``confirm_stop``).  Without ``sequential``: a fixed block of ``test_runs`` runs, then
   the confirmation.  Record its success over all of them
   (:func:`~ltlsynth.synth.lcnfq.rollouts.rollout`), its Wilson lower bound, the value
   ``U(s0) = max_a B_q0(s0, a)`` (mean over a fixed set of start states), the samples used,
   every env step so far (the test runs' included: they are environment interaction too)
   and the time (:class:`~ltlsynth.synth.lcnfq.records.CycleRecord`).
4. **Keep the best** (:mod:`~ltlsynth.synth.lcnfq.selection`): the greedy policy with the
   best evidence seen (the highest Wilson lower bound of its success; the later on ties).
5. **Stop** when ``stop_after_perfect`` cycles have succeeded in every test and
   confirmation run (with ``sequential``, a failed exam trains on), when the ranking
   score has not improved for ``patience`` cycles, or at the cycle budget (the sample
   budget stops collection, not training); the candidate about to be kept then takes an
   exam on fresh runs.  No rule reads the wall clock.

How the defaults differ from the paper, and the measurements behind them: ``docs/lcnfq.md``.

Everything random is drawn from named streams of ``config.seed``
(:data:`~ltlsynth.synth.lcnfq.rollouts.STREAMS`: "train" for exploration and env noise,
"test" for the test runs, ...) and one seeded ``torch.Generator`` (initial weights), so the
same seed on the same machine gives the same weights.  A :class:`Trainer` can be snapshot
between cycles (:meth:`Trainer.state_dict`, :mod:`~ltlsynth.synth.lcnfq.snapshot`) and
resumed to the same result.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ltlsynth.errors import LtlsynthError
from ltlsynth.synth.correction import CellCorrection
from ltlsynth.synth.experience import (
    CounterfactualSet,
    ExperienceSet,
    VisitCounts,
    collect_episodes,
    hopeless_letters,
    mask_table,
)
from ltlsynth.synth.explore import Explorer
from ltlsynth.synth.idle import IdleRule
from ltlsynth.synth.lcnfq import choice, fit, selection, snapshot
from ltlsynth.synth.lcnfq.config import LcnfqConfig
from ltlsynth.synth.lcnfq.fit import FIT_STRATEGIES, FitStrategy, RowPlan, TargetPlan
from ltlsynth.synth.lcnfq.records import CycleRecord, LcnfqResult
from ltlsynth.synth.lcnfq.rollouts import RolloutResult, rollout, stream
from ltlsynth.synth.lcnfq.selection import wilson_lower
from ltlsynth.synth.protocol import BoundedEnv, EnvLike, ProductLike
from ltlsynth.synth.qnets import QNets, masked_max, masked_values

__all__ = ["Trainer", "train"]


@dataclass
class Trainer:
    """LCNFQ on one product, one cycle at a time (so the CLI can show progress and checkpoint).

    Call :meth:`run` for the whole algorithm, or :meth:`step` repeatedly until
    :attr:`finished`.  One cycle (:meth:`_step`) reads collect -> fit -> evaluate -> keep the
    best -> stop.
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
    #: The nets and correction of the :data:`~.selection.EXAM_POOL` best cycles by score (the
    #: later on ties), the candidates that the exam at the stop may keep.
    pool: dict[int, tuple[dict[str, torch.Tensor], CellCorrection | None]] = field(
        default_factory=dict
    )
    #: Env steps of model selection so far, by kind: "test" (the test runs), "corrected"
    #: (the corrected choice on the same draws), "confirm" and "exam".  Their sum is the
    #: last record's ``eval_steps``.
    eval_parts: dict[str, int] = field(
        default_factory=lambda: {"test": 0, "corrected": 0, "confirm": 0, "exam": 0}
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
        self.explorer = Explorer.of(
            p, box, cfg.explore_counts, cfg.go_explore, cfg.explore_patience
        )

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
        eps = self._collect()  # 1. exploration episodes into E
        loss = self.fitter.fit(self)  # 2. fitted Q-iteration (fit.py)
        res = self._evaluate()  # 3. the greedy policy on fresh runs
        rec = self._record(eps, loss, res, time.perf_counter() - t0)
        selection.keep_best(self, rec)  # 4. keep the best evidence (selection.py)
        selection.apply_stopping_rules(self)  # 5. stop, with the exam at the stop
        return self.history[-1]  # the exam at the stop may have added env steps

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
                start=self.explorer.starts(self.experience, cfg.episodes, self.rng),
            )
        if self.cycle == 0 and len(self.experience):
            self._scale_from_data()
        return eps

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
        if cfg.sequential:
            return self._evaluate_sequential()
        res = rollout(
            self.product,
            self.greedy(),
            cfg.test_runs,
            cfg.horizon,
            stream(cfg.seed, "test", self.cycle),
        )
        self.eval_parts["test"] += res.steps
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
                self.eval_parts["corrected"] += alt.steps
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
            self.eval_parts["confirm"] += more.steps
            res = RolloutResult(
                success=np.concatenate([res.success, more.success]),
                hits=np.concatenate([res.hits, more.hits]),
                alive=np.concatenate([res.alive, more.alive]),
                steps=res.steps + more.steps,
                died_at=np.concatenate([res.died_at, more.died_at]),
            )
        return res

    def _evaluate_sequential(self) -> RolloutResult:
        """Judge the greedy policy in stages, each stopped once its verdict is decided.

        1. **Gate** (``value_gate``): a candidate whose ``U(s0)`` is below ``r_p·γ^H``, the
           value of a single accepting hit at the horizon, expects by its own nets no hit
           within the horizon; it is not judged (no runs, score 0).
        2. **Screen**: ``screen_runs`` fresh runs (``stream(seed, "test", cycle)``).  After
           every step at which a run enters the sink, the screen stops when even the other
           runs all succeeding would leave its Wilson lower bound below the kept
           candidate's score: its verdict, "not better", is then certain.  With
           ``correct_cell``, a screen that is not perfect gives the corrected choice the
           same draws, judged by the same rule; the better of the two goes on.
        3. **Confirmation**: only a candidate that succeeded in every screen run gets
           ``confirm_runs`` more (``stream(seed, "confirm", cycle)``), stopped at its first
           run that enters the sink with ``confirm_stop`` (it can no longer be perfect).

        Only certain failures stop a stage: a success is certain only at the horizon.
        """
        cfg = self.config
        self.correction = None
        if cfg.value_gate and self.value_s0() < self._hit_at_horizon():
            none = np.zeros(0, dtype=bool)
            return RolloutResult(none, np.zeros(0, np.int64), none, 0, np.zeros(0, np.int64))
        n, z, best = cfg.screen_runs, cfg.confidence_z, self.best_success

        def decided(failures: int) -> bool:
            return wilson_lower(n - failures, n, z) < best

        def screen(correction: CellCorrection | None) -> RolloutResult:
            return rollout(
                self.product,
                self.greedy(correction=correction),
                n,
                cfg.horizon,
                stream(cfg.seed, "test", self.cycle),
                stop_when=decided,
            )

        res = screen(None)
        self.eval_parts["test"] += res.steps
        if cfg.correct_cell is not None and not _perfect(res, n):
            corr = self.fit_correction()
            if corr is not None:
                alt = screen(corr)  # the same draws (common random numbers)
                self.eval_parts["corrected"] += alt.steps
                both = res.steps + alt.steps
                if _better(alt, res):
                    res, self.correction = alt, corr
                res = dataclasses.replace(res, steps=both)
        if cfg.confirm_runs is not None and _perfect(res, n):
            more = rollout(
                self.product,
                self.greedy(correction=self.correction),
                cfg.confirm_runs,
                cfg.horizon,
                stream(cfg.seed, "confirm", self.cycle),
                stop_at_failure=cfg.confirm_stop,
            )
            self.eval_parts["confirm"] += more.steps
            res = RolloutResult(
                success=np.concatenate([res.success, more.success]),
                hits=np.concatenate([res.hits, more.hits]),
                alive=np.concatenate([res.alive, more.alive]),
                steps=res.steps + more.steps,
                died_at=np.concatenate([res.died_at, more.died_at]),
            )
        return res

    def _hit_at_horizon(self) -> float:
        """``r_p·γ^H``: the discounted value of one accepting hit at the test horizon."""
        return float(self.product.reward.M) * self.config.gamma**self.config.horizon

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

    # ------------------------------------------------------------------ selection.py
    def _exam(self) -> None:
        """Judge the candidate about to be kept on more fresh runs (:func:`selection.exam`)."""
        selection.exam(self)

    # ------------------------------------------------------------------ acting (choice.py)
    def greedy(
        self, nets: QNets | None = None, correction: CellCorrection | None = None
    ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """The greedy chooser ``(s, q) -> argmax_{a valid at q} B_q(s, a)`` of ``nets``.

        With ``correction`` the values are corrected first; with ``idle_choice`` the idle
        rule applies (:func:`choice.make_greedy`).
        """
        return choice.make_greedy(
            self.nets if nets is None else nets, self.mask, self.device, self.idle_rule, correction
        )

    def fit_correction(self) -> CellCorrection | None:
        """The local correction of the nets as they are (:func:`choice.fit_correction`)."""
        return choice.fit_correction(self)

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

    # ------------------------------------------------------------------ collection helpers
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

    # ------------------------------------------------------------------ fitting (fit.py)
    def counterfactual_set(self) -> CounterfactualSet:
        """E expanded to every live automaton state (:func:`fit.counterfactual_set`)."""
        return fit.counterfactual_set(self)

    def targets(self, cf: CounterfactualSet, plan: TargetPlan | None = None) -> torch.Tensor:
        """The fitted Q-iteration targets of every counterfactual row (:func:`fit.targets`)."""
        return fit.targets(self, cf, plan)

    def dead_flags(self, cf: CounterfactualSet) -> torch.Tensor:
        """Which flat targets end in the sink or a dead state (:func:`fit.dead_flags`)."""
        return fit.dead_flags(self, cf)

    def target_plan(self, cf: CounterfactualSet) -> TargetPlan:
        """What :meth:`targets` reads of ``cf``, as tensors (:func:`fit.target_plan`)."""
        return fit.target_plan(self, cf)

    def _max_valid_rows(self, plan: RowPlan) -> torch.Tensor:
        """:meth:`_max_valid_all` on the rows of ``plan`` only (:func:`fit.max_valid_rows`)."""
        return fit.max_valid_rows(self, plan)

    def _max_valid_all(self, s: torch.Tensor, support: torch.Tensor | None = None) -> torch.Tensor:
        """``max_{a valid at q} B_q(s, a)`` for every q, as values (:func:`fit.max_valid_all`)."""
        return fit.max_valid_all(self, s, support)

    def _support(self, s: np.ndarray) -> torch.Tensor | None:
        """Which actions E holds near each state (:func:`fit.supported_actions`)."""
        return fit.supported_actions(self, s)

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
        """Everything needed to resume (:func:`snapshot.state_dict`)."""
        return snapshot.state_dict(self)

    def load_state_dict(self, d: dict[str, Any]) -> None:
        """Restore a snapshot taken by :meth:`state_dict` (same product and architecture)."""
        snapshot.load_state_dict(self, d)


def _perfect(res: RolloutResult, runs: int) -> bool:
    """Whether every one of ``runs`` runs was judged and succeeded (none stopped early)."""
    return int(res.success.size) == runs and bool(res.success.all())


def _better(a: RolloutResult, b: RolloutResult) -> bool:
    """Whether ``a`` succeeded in more runs than ``b`` (``b``, the plain choice, on ties)."""
    return int(a.success.sum()) > int(b.success.sum())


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


def train(
    product: ProductLike,
    config: LcnfqConfig | None = None,
    on_cycle: Callable[[Trainer, CycleRecord], None] | None = None,
) -> LcnfqResult:
    """Synthesise a policy for ``product`` with LCNFQ (see the module docstring)."""
    return Trainer(product, config or LcnfqConfig()).run(on_cycle)
