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
   (Riedmiller & Braun 1993; ``torch.optim.Rprop``) on the squared error of the taken action.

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
3. **Evaluate.**  Run the greedy policy on a fixed, seeded set of ``test_runs`` runs of
   ``test_horizon`` steps and record its *success* (see :func:`rollout`), the value
   ``U(s0) = max_a B_q0(s0, a)`` (mean over the test runs' start states), the samples used and
   the time.
4. **Stop** when the greedy success has not improved for ``patience`` cycles, when
   ``stop_after_perfect`` cycles have succeeded in every test run, or at a budget (cycles,
   samples, seconds).  The result is the best greedy policy seen (highest test
   success; the later one on ties).

Success, exactly: a run *succeeds* when, within the horizon, it hit the accepting frontier at
least once (the product reported ``hit``) and at the horizon it is still alive (it never
entered the rejecting sink).  For reach-and-stay properties (``F t & G (t -> G t)``) this is
"reached t and has stayed there"; for the rover tasks it is the paper's success rate.  It is a
finite-horizon proxy of the H-bounded property, not of the infinite-trace one.

Everything random is drawn from one ``numpy.random.Generator`` seeded with ``config.seed``
(exploration, env noise) and one seeded ``torch.Generator`` (initial weights), so the same seed
on the same machine gives the same weights.  A :class:`Trainer` can be snapshot between
cycles (:meth:`Trainer.state_dict`) and resumed to the same result.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
import torch

from ltlsynth.errors import LtlsynthError
from ltlsynth.synth.experience import (
    CounterfactualSet,
    ExperienceSet,
    VisitCounts,
    collect_episodes,
    counterfactual,
    mask_table,
)
from ltlsynth.synth.qnets import ACTIVATIONS, VALUE_MAPS, QNets

__all__ = [
    "CycleRecord",
    "LcnfqConfig",
    "LcnfqResult",
    "RolloutResult",
    "Trainer",
    "pad_buckets",
    "rollout",
    "train",
]


#: The named random streams of a run: ``stream(seed, name)`` seeds a
#: ``numpy.random.Generator`` with ``[seed, STREAMS[name], ...]``.  Each use of randomness has
#: its own, so that e.g. more exploration never changes which test runs a policy is judged on.
#: "train" is the one sequential stream of collection (exploration and env noise).
STREAMS: dict[str, int] = {
    "train": 0,
    "test": 1,  # the trainer's greedy test runs after each cycle (the same every cycle)
    "evaluate": 2,  # pipeline.evaluate's Monte Carlo runs
    "reward_noise": 5,  # the random reward term of counterfactual rows (per cycle)
    "probe": 7,  # start states that scale the inputs of an env without declared bounds
    "fresh": 12345,  # the benchmarks' fresh test runs of a finished policy
}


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
    hidden: int = 64
    #: Hidden activation, "tanh" or "relu".
    activation: str = "tanh"
    #: How the nets represent values: "identity" (the paper's) or "log", fitting
    #: ``log(Q + c)`` with ``c = log_offset * r_max / (1 - gamma)`` (van Seijen et al. 2019).
    value_map: str = "log"
    #: The offset c of the log value map, as a fraction of the largest value.
    log_offset: float = 1e-3
    #: Start every net's output layer at zero (every value 0, the lower end of the range).
    zero_init: bool = True

    # -- the objective ------------------------------------------------------------------
    #: Discount gamma (a spec's ``discount``).
    gamma: float = 0.95

    # -- collection (Section 3: the experience set E) -----------------------------------
    #: Exploration episodes per cycle.
    episodes: int = 4
    #: Of the ``episodes``, how many run greedily (epsilon = 0) on the current nets: on-policy
    #: samples along the path the greedy policy really takes, where its errors are.
    greedy_episodes: int = 0
    #: Steps of one exploration episode (a spec's ``episode_length``).
    episode_length: int = 100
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

    # -- evaluation and stopping -------------------------------------------------------
    #: Greedy test runs after each cycle (their env steps are counted in ``env_steps``).
    test_runs: int = 20
    #: Steps H of a test run (a spec's ``horizon``); None: the episode length.
    test_horizon: int | None = None
    #: Most cycles (a spec's ``cycles``).
    cycles: int = 40
    #: Most experience samples (a spec's ``samples``); None: no limit.
    max_samples: int | None = None
    #: Stop when the test success has not improved for this many cycles (once it is > 0).
    patience: int = 10
    #: Stop once this many cycles' greedy policies succeeded in every test run; None: off.
    stop_after_perfect: int | None = 3

    # -- execution ---------------------------------------------------------------------
    seed: int = 0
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
            (0.0 <= self.gamma < 1.0, "gamma (the discount) must be in [0, 1)"),
            (self.episodes >= 1, "episodes must be >= 1"),
            (
                0 <= self.greedy_episodes <= self.episodes,
                "greedy_episodes must be in [0, episodes]",
            ),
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
            (self.sweeps >= 1, "sweeps must be >= 1"),
            (self.epochs >= 0, "epochs must be >= 0"),
            (self.rprop_lr > 0, "rprop_lr must be > 0"),
            (self.test_runs >= 1, "test_runs must be >= 1"),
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

    @property
    def success_rate(self) -> float:
        """The fraction of successful runs."""
        return float(self.success.mean()) if self.success.size else 0.0


def rollout(
    product: Any,
    chooser: Callable[[np.ndarray, np.ndarray], np.ndarray],
    runs: int,
    horizon: int,
    rng: np.random.Generator,
) -> RolloutResult:
    """Run ``chooser`` for ``horizon`` steps on ``runs`` product runs; judge each one.

    Success = at least one accepting-frontier hit within the horizon and alive at the horizon
    (see the module docstring).
    """
    batch = product.reset(runs, rng)
    hits = np.zeros(runs, dtype=np.int64)
    steps = 0
    for _ in range(horizon):
        alive = np.asarray(batch.alive, dtype=bool)
        if not alive.any():
            break
        steps += int(alive.sum())
        actions = np.zeros(runs, dtype=np.int64)
        actions[alive] = chooser(batch.s[alive], batch.q[alive])
        res = product.step(batch, actions, rng)
        hits += np.asarray(res.hit, dtype=bool) & alive
        batch = res.batch
    alive = np.asarray(batch.alive, dtype=bool)
    return RolloutResult(success=(hits > 0) & alive, hits=hits, alive=alive, steps=steps)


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

    @property
    def best(self) -> CycleRecord:
        """The record of the cycle whose nets were kept."""
        return next(r for r in self.history if r.cycle == self.best_cycle)


def _reward_range(product: Any) -> tuple[float, float]:
    """Bounds on one step's reward, from the product's RewardConfig (if it has one)."""
    rc = getattr(product, "reward", None)
    if rc is None:
        return -math.inf, math.inf
    noise = rc.y * rc.m if getattr(rc, "random", False) else 0.0
    return min(0.0, rc.M), max(0.0, rc.M) + noise


def _input_box(env: Any) -> tuple[np.ndarray, np.ndarray] | None:
    for name in ("bounds", "state_bounds", "box"):
        b = getattr(env, name, None)
        if callable(b):
            b = b()
        if b is not None:
            lo, hi = (np.asarray(x, dtype=np.float64).reshape(-1) for x in b)
            if lo.shape == hi.shape == (env.state_dim,):
                return lo, hi
    return None


@dataclass(frozen=True)
class _Batch:
    """One padded batch of pattern rows: ``G`` nets, ``W`` rows each (padding has weight 0)."""

    x: torch.Tensor  # float[G, W, n], normalised inputs
    states: torch.Tensor  # long[G], the nets
    actions: torch.Tensor  # long[G, W, 1]
    target_index: torch.Tensor  # long[G, W], into the flat targets of Trainer._targets
    w: torch.Tensor  # float[G, W]
    count: torch.Tensor  # float[G], the weight of each net's rows


@dataclass(frozen=True)
class _Patterns:
    """The counterfactual set of a cycle and its packed pattern batches."""

    cf: CounterfactualSet
    batches: list[_Batch]


@dataclass
class Trainer:
    """LCNFQ on one product, one cycle at a time (so the CLI can show progress and checkpoint).

    ``product`` follows :class:`ltlsynth.product.Product`'s interface.  Call :meth:`run` for the
    whole algorithm, or :meth:`step` repeatedly until :attr:`finished`.
    """

    product: Any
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

    def __post_init__(self) -> None:
        p, cfg = self.product, self.config
        self.device = torch.device(cfg.device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise LtlsynthError("--device cuda: CUDA is not available on this machine")
        self.rng = stream(cfg.seed, "train")
        gen = torch.Generator().manual_seed(cfg.seed)
        env = p.env
        box = _input_box(env)
        if box is None:
            # no declared bounds: scale from a seeded sample of start states and one random step
            probe_rng = stream(cfg.seed, "probe")
            s0 = np.asarray(env.reset_batch(256, probe_rng), dtype=np.float64)
            lo, hi = s0.min(axis=0), s0.max(axis=0)
            span = np.maximum(hi - lo, 1.0)
            box = (lo - span, hi + span)
        r_lo, r_hi = _reward_range(p)
        self._v_lo, self._v_hi = r_lo / (1.0 - cfg.gamma), r_hi / (1.0 - cfg.gamma)
        offset = 1.0
        if cfg.value_map == "log":
            if not (r_lo >= 0.0 and 0.0 < r_hi < math.inf):
                raise LtlsynthError(
                    "value_map log needs rewards in [0, r_max] with a finite r_max > 0 "
                    f"(this product's are in [{r_lo:g}, {r_hi:g}])"
                )
            offset = cfg.log_offset * self._v_hi
        self.nets = QNets(
            p.num_q,
            env.state_dim,
            p.num_actions,
            cfg.hidden,
            activation=cfg.activation,
            low=box[0],
            high=box[1],
            generator=gen,
            zero_output=cfg.zero_init,
            value_map=cfg.value_map,
            value_offset=offset,
        ).to(self.device)
        self.best_nets = copy.deepcopy(self.nets)
        self.experience = ExperienceSet(env.state_dim)
        self._count_box = box
        self.mask = mask_table(p)
        self._mask_t = torch.as_tensor(self.mask, device=self.device)
        dead = np.asarray(getattr(p, "dead", np.zeros(p.num_q, dtype=bool)), dtype=bool)
        self._dead_t = torch.as_tensor(dead, device=self.device)
        self.order = [int(q) for q in p.backward_order()]

    # ------------------------------------------------------------------ acting
    def greedy(self, nets: QNets | None = None) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """The greedy chooser ``(s, q) -> argmax_{a valid at q} B_q(s, a)`` of ``nets``."""
        n = self.nets if nets is None else nets
        return make_greedy(n, self.mask, self.device)

    def values_fn(self) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """``(s, q) -> B_q(s, ·)`` as float64 numpy, -inf at invalid actions (for exploration)."""
        nets, mask_t, dev = self.nets, self._mask_t, self.device

        def values(s: np.ndarray, q: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                st = torch.as_tensor(s, dtype=torch.float32, device=dev)
                qt = torch.as_tensor(q, device=dev).long()
                v = nets(st, qt)
                v = torch.where(mask_t[qt], v, torch.full_like(v, -math.inf))
            return v.cpu().double().numpy()

        return values

    def value_s0(self, nets: QNets | None = None) -> float:
        """``U(s0) = max_a B_q0(s0, a)``, averaged over the fixed test runs' start states."""
        n = self.nets if nets is None else nets
        batch = self.product.reset(self.config.test_runs, self._test_rng())
        with torch.no_grad():
            v = _max_valid(n, batch.s, batch.q, self._mask_t, self.device)
        return float(v.mean())

    def _visit_counts(self) -> VisitCounts | None:
        """The visit counts of the experience so far (None unless ``explore_counts`` is set)."""
        cell = self.config.explore_counts
        if cell is None:
            return None
        lo, hi = self._count_box
        try:
            counts = VisitCounts.grid(lo, hi, cell, self.product.num_q)
        except ValueError as exc:
            raise LtlsynthError(f"bad LCNFQ option: explore_counts: {exc}") from exc
        counts.add(self.experience.s, self.experience.q)
        return counts

    def _test_rng(self) -> np.random.Generator:
        return stream(self.config.seed, "test")

    # ------------------------------------------------------------------ one cycle
    @property
    def finished(self) -> bool:
        """Whether a stopping rule has fired."""
        return bool(self.stop_reason)

    def step(self) -> CycleRecord:
        """Run one cycle (collect, fit backwards, evaluate) and apply the stopping rules.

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
        cfg, p = self.config, self.product
        t0 = time.perf_counter()
        eps = cfg.epsilon(self.cycle)
        budget = None if cfg.max_samples is None else cfg.max_samples - len(self.experience)
        if budget is None or budget > 0:
            collect_episodes(
                p,
                self.experience,
                episodes=cfg.episodes,
                length=cfg.episode_length,
                epsilon=np.where(np.arange(cfg.episodes) < cfg.greedy_episodes, 0.0, eps),
                values=None if self.cycle == 0 else self.values_fn(),
                rng=self.rng,
                max_new=budget,
                hold=cfg.explore_hold,
                counts=self._visit_counts(),
                uniform_share=cfg.explore_uniform,
            )
        if self.cycle == 0 and len(self.experience):
            self._scale_from_data()
        loss = math.nan
        if cfg.fit == "counterfactual":
            pats = self._patterns(self._counterfactual_set())
            carried = None
            if cfg.rprop_carry:
                carried = torch.optim.Rprop(self.nets.parameters(), lr=cfg.rprop_lr)
            for _ in range(cfg.sweeps):
                loss = self._fit_counterfactual(pats, carried)
        else:
            for _ in range(cfg.sweeps):
                loss = self._fit_backwards()
        res = rollout(p, self.greedy(), cfg.test_runs, cfg.horizon, self._test_rng())
        rec = CycleRecord(
            cycle=self.cycle,
            samples=len(self.experience),
            epsilon=eps,
            value_s0=self.value_s0(),
            success_rate=res.success_rate,
            loss=loss,
            seconds=self.seconds + (time.perf_counter() - t0),
            eval_steps=(self.history[-1].eval_steps if self.history else 0) + res.steps,
            env_steps=len(self.experience)
            + (self.history[-1].eval_steps if self.history else 0)
            + res.steps,
        )
        self.seconds = rec.seconds
        self.history.append(rec)
        if rec.success_rate >= 1.0:
            self.perfect_cycles += 1
        if rec.success_rate > self.best_success:
            self.since_improvement = 0
        else:
            self.since_improvement += 1
        if rec.success_rate >= self.best_success:
            self.best_success = rec.success_rate
            self.best_cycle = rec.cycle
            self.best_nets.load_state_dict(self.nets.state_dict())
        self.cycle += 1
        done_after = cfg.stop_after_perfect
        if done_after is not None and self.perfect_cycles >= done_after:
            self.stop_reason = f"every test run succeeded in {done_after} cycles"
        elif self.best_success > 0 and self.since_improvement >= cfg.patience:
            self.stop_reason = f"no improvement for {cfg.patience} cycles"
        elif self.cycle >= cfg.cycles:
            self.stop_reason = f"cycle budget ({cfg.cycles})"
        return rec

    def _scale_from_data(self) -> None:
        """Fix the input box to the states seen in the first collection round (+25% margin)."""
        e = self.experience
        seen = np.concatenate([e.s, e.s2])
        lo, hi = seen.min(axis=0), seen.max(axis=0)
        margin = np.maximum(0.25 * (hi - lo), 1e-3)
        self.nets.set_input_box(lo - margin, hi + margin)
        self.best_nets.set_input_box(lo - margin, hi + margin)

    def _fit_backwards(self) -> float:
        """Fit every B_q on E_q, accepting states first (Section 3); return the mean loss."""
        cfg, e = self.config, self.experience
        if len(e) == 0:
            return math.nan
        dev = self.device
        s = torch.as_tensor(e.s, dtype=torch.float32, device=dev)
        s2 = torch.as_tensor(e.s2, dtype=torch.float32, device=dev)
        q2 = torch.as_tensor(e.q2, device=dev)
        a = torch.as_tensor(e.a, device=dev)
        r = torch.as_tensor(e.r, dtype=torch.float32, device=dev)
        done = torch.as_tensor(e.done, device=dev)
        losses: list[float] = []
        for q in self.order:
            idx_np = e.projection(q)
            if idx_np.size == 0:
                continue
            idx = torch.as_tensor(idx_np, device=dev)
            with torch.no_grad():
                q2i = q2[idx]
                # q' = -1 is the rejecting sink (the product folds dead states into it)
                stop = done[idx] | (q2i < 0) | self._dead_t[q2i.clamp(min=0)]
                nxt = _max_valid(self.nets, s2[idx], q2i.clamp(min=0), self._mask_t, dev)
                target = r[idx] + cfg.gamma * torch.where(stop, torch.zeros_like(nxt), nxt)
                # Q lies in [r_min, r_max] / (1 - γ); clipping the targets to that box keeps
                # the fitted iteration a contraction where the nets extrapolate wildly.
                target = target.clamp(self._v_lo, self._v_hi)
            xs, acts = s[idx], a[idx]
            opt = torch.optim.Rprop(self.nets.parameters(), lr=cfg.rprop_lr)
            loss = torch.zeros(())
            for _ in range(cfg.epochs):
                opt.zero_grad(set_to_none=False)
                pred = self.nets.forward_one(xs, q).gather(1, acts[:, None]).squeeze(1)
                loss = torch.mean(self.nets.fit_error(pred, target) ** 2)
                loss.backward()
                opt.step()
            losses.append(float(loss.detach()))
        return float(np.mean(losses)) if losses else math.nan

    def _counterfactual_set(self) -> CounterfactualSet:
        """E expanded to every live automaton state (:func:`counterfactual`).

        The random reward term of the counterfactual rows (if the product has one) is drawn
        from a generator seeded by ``(seed, cycle)``, so a resumed run redraws the same.
        """
        noise = stream(self.config.seed, "reward_noise", self.cycle)
        return counterfactual(self.product, self.experience, self.order, noise)

    def _fit_counterfactual(
        self, pats: _Patterns, opt: torch.optim.Optimizer | None = None
    ) -> float:
        """Fit every live B_q on all of the counterfactual experience; return the mean loss.

        Each net's pattern set is every env transition of E read from its automaton state
        (and its jumps at every visited state), restricted to the consistent rows
        (``cf.weight``, ``cf.jump_w``).  The nets are fitted together: Rprop adapts each
        weight's step from the sign of its own gradient only, and no weight of B_q enters
        another net's loss, so one optimiser over the sum of the per-net losses takes exactly
        the steps that one optimiser per net would.  The pattern sets are packed into a few
        padded batches (:class:`_Patterns`), so a net pays only for its own patterns and an
        Rprop epoch is a handful of batched matmuls whatever the number of nets.  The targets
        are read from the nets as they are at the start of the sweep (every sweep moves
        values one automaton step further backwards, where the paper's schedule moves them
        through the whole order at once; ``sweeps`` sets how many per cycle).  ``opt``, when
        given, carries Rprop's step sizes over from an earlier sweep of the same cycle.
        """
        cfg = self.config
        if not pats.batches:
            return math.nan
        flat_target = self._targets(pats)
        if opt is None:
            opt = torch.optim.Rprop(self.nets.parameters(), lr=cfg.rprop_lr)
        targets = [flat_target[b.target_index] for b in pats.batches]
        per = torch.full((1,), math.nan)
        for _ in range(cfg.epochs):
            opt.zero_grad(set_to_none=False)
            per = self._batch_losses(pats.batches, targets)
            per.sum().backward()
            opt.step()
        return float(per.detach().mean())

    def _batch_losses(
        self, batches: Sequence[_Batch], targets: Sequence[torch.Tensor]
    ) -> torch.Tensor:
        """The loss of each net of the packed batches (weighted mean squared fit error)."""
        losses = []
        for b, tgt in zip(batches, targets, strict=True):
            pred = self.nets.head(b.x, b.states).gather(2, b.actions).squeeze(2)  # [G, W]
            err = self.nets.fit_error(pred, tgt)
            losses.append((b.w * err**2).sum(dim=1) / b.count)
        return torch.cat(losses)

    def _patterns(self, cf: CounterfactualSet) -> _Patterns:
        """Pack the consistent rows of ``cf`` into padded per-net batches (once per cycle)."""
        dev, f32 = self.device, torch.float32
        n, k = cf.s.shape[0], cf.states.shape[0]
        m, u = cf.jump_w.shape
        x_all = torch.as_tensor(cf.s, dtype=f32, device=dev)
        if m:
            x_all = torch.cat([x_all, torch.as_tensor(cf.visited, dtype=f32, device=dev)])
        # the pattern rows of each net slot: (input row, action, flat target index, weight)
        rows: list[tuple[np.ndarray, ...]] = []
        slot = {int(q): j for j, q in enumerate(cf.states.tolist())}
        slot_of_jump = np.asarray([slot[int(q)] for q in cf.jump_q.tolist()], dtype=np.int64)
        for j in range(k):
            i = np.flatnonzero(cf.weight[j])
            parts = [(i, cf.a[i], j * n + i, cf.weight[j, i])]
            for mm in np.flatnonzero(slot_of_jump == j).tolist():
                v = np.flatnonzero(cf.jump_w[mm])
                act = np.full(v.size, cf.jump_a[mm], dtype=np.int64)
                parts.append((n + v, act, k * n + mm * u + v, cf.jump_w[mm, v]))
            rows.append(tuple(np.concatenate(c) for c in zip(*parts, strict=True)))
        batches = []
        for group in pad_buckets([r_[0].size for r_ in rows]):
            width = max(rows[j][0].size for j in group)
            xi = np.zeros((len(group), width), dtype=np.int64)
            ai = np.zeros((len(group), width), dtype=np.int64)
            ti = np.zeros((len(group), width), dtype=np.int64)
            wi = np.zeros((len(group), width), dtype=np.float64)
            for g, j in enumerate(group):
                size = rows[j][0].size
                xi[g, :size], ai[g, :size], ti[g, :size], wi[g, :size] = rows[j]
            w = torch.as_tensor(wi, dtype=f32, device=dev)
            with torch.no_grad():
                x = self.nets.normalise(x_all[torch.as_tensor(xi, device=dev)])  # [G, W, n]
            batches.append(
                _Batch(
                    x=x,
                    states=torch.as_tensor(cf.states[group], device=dev),
                    actions=torch.as_tensor(ai, device=dev)[:, :, None],
                    target_index=torch.as_tensor(ti, device=dev),
                    w=w,
                    count=w.sum(dim=1).clamp(min=1e-12),
                )
            )
        return _Patterns(cf=cf, batches=batches)

    def _targets(self, pats: _Patterns) -> torch.Tensor:
        """The fitted Q-iteration targets of every counterfactual row, flat (env, then jumps).

        ``r + γ max_{a' valid at q'} B_q'(s', a')`` from the nets as they are now, ``r``
        where the row ends in the sink; clipped to the value range.
        """
        cf, cfg, dev, f32 = pats.cf, self.config, self.device, torch.float32
        n = cf.s.shape[0]
        with torch.no_grad():
            v2 = self._max_valid_all(torch.as_tensor(cf.s2, dtype=f32, device=dev))  # [Q, N]
            q2 = torch.as_tensor(cf.q2, device=dev)
            nxt = v2[q2.clamp(min=0), torch.arange(n, device=dev)[None, :]]
            done = torch.as_tensor(cf.done, device=dev)
            r = torch.as_tensor(cf.r, dtype=f32, device=dev)
            target = r + cfg.gamma * torch.where(done, torch.zeros_like(nxt), nxt)
            targets = [target.clamp(self._v_lo, self._v_hi).reshape(-1)]
            if cf.jump_q.shape[0]:
                vis = torch.as_tensor(cf.visited, dtype=f32, device=dev)
                vv = self._max_valid_all(vis)  # [Q, U]
                jq2 = torch.as_tensor(cf.jump_q2, device=dev)
                jn = vv[jq2.clamp(min=0)]
                jn = torch.where((jq2 >= 0)[:, None], jn, torch.zeros_like(jn))
                jt = torch.as_tensor(cf.jump_r, dtype=f32, device=dev) + cfg.gamma * jn
                targets.append(jt.clamp(self._v_lo, self._v_hi).reshape(-1))
            return torch.cat(targets)

    def _max_valid_all(self, s: torch.Tensor) -> torch.Tensor:
        """``max_{a valid at q} B_q(s, a)`` for every automaton state q: ``[Q, N]``."""
        vals = self.nets.forward_all(s)
        vals = torch.where(self._mask_t[:, None, :], vals, torch.full_like(vals, -math.inf))
        return self.nets.to_value(vals.max(dim=2).values)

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
        )

    # ------------------------------------------------------------------ snapshots
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: nets, best nets, experience, RNG state, counters.

        Only tensors, numbers, strings, lists and dicts (``torch.load(weights_only=True)``).
        """
        return {
            "config": self.config.to_dict(),
            "nets": {k: v.detach().cpu() for k, v in self.nets.state_dict().items()},
            "best_nets": {k: v.detach().cpu() for k, v in self.best_nets.state_dict().items()},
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
        }

    def load_state_dict(self, d: dict[str, Any]) -> None:
        """Restore a snapshot taken by :meth:`state_dict` (same product and architecture)."""
        self.nets.load_state_dict({k: v.to(self.device) for k, v in d["nets"].items()})
        self.best_nets.load_state_dict({k: v.to(self.device) for k, v in d["best_nets"].items()})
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


def pad_buckets(sizes: list[int], slack: float = 1.5) -> list[list[int]]:
    """Group the indices of ``sizes`` (pattern-set sizes) into batches padded to their largest.

    Indices with size 0 are left out.  The rest, largest first (ties by index), join the
    current batch while padding it to its first (largest) member's size keeps it within
    ``slack`` times the patterns it really holds; otherwise they open a new batch.  So the
    padded work is at most ``slack`` times the real work, in as few batches as that allows
    for a greedy pass.
    """
    if slack < 1.0:
        raise ValueError("slack must be >= 1")
    order = sorted((i for i, n in enumerate(sizes) if n > 0), key=lambda i: (-sizes[i], i))
    out: list[list[int]] = []
    width = held = 0
    for i in order:
        if out and width * (len(out[-1]) + 1) <= slack * (held + sizes[i]):
            out[-1].append(i)
            held += sizes[i]
        else:
            out.append([i])
            width = held = sizes[i]
    return out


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


def _max_valid(
    nets: QNets, s: Any, q: Any, mask_t: torch.Tensor, device: torch.device
) -> torch.Tensor:
    st = torch.as_tensor(s, dtype=torch.float32, device=device)
    qt = torch.as_tensor(q, device=device).long()
    vals = nets(st, qt)
    m = mask_t[qt]
    vals = torch.where(m, vals, torch.full_like(vals, -math.inf))
    best = vals.max(dim=1).values
    return torch.where(torch.isfinite(best), best, torch.zeros_like(best))


def make_greedy(
    nets: QNets, mask: np.ndarray, device: torch.device | str = "cpu"
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A chooser ``(s, q) -> argmax_{a: mask[q, a]} B_q(s, a)`` (ties: the lowest action)."""
    dev = torch.device(device)
    mask_t = torch.as_tensor(mask, device=dev)

    def choose(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            st = torch.as_tensor(s, dtype=torch.float32, device=dev)
            qt = torch.as_tensor(q, device=dev).long()
            vals = nets(st, qt)
            vals = torch.where(mask_t[qt], vals, torch.full_like(vals, -math.inf))
            return vals.argmax(dim=1).cpu().numpy().astype(np.int64)

    return choose


def train(
    product: Any,
    config: LcnfqConfig | None = None,
    on_cycle: Callable[[Trainer, CycleRecord], None] | None = None,
) -> LcnfqResult:
    """Synthesise a policy for ``product`` with LCNFQ (see the module docstring)."""
    return Trainer(product, config or LcnfqConfig()).run(on_cycle)
