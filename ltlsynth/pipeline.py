"""Spec -> configuration -> trainer -> policy: the one path the CLI, benchmarks and API call.

``ltlsynth synth``/``run``, ``benchmarks/lcnfq_mars.py``, ``ltlsynth bench table1`` and a
Python user all go through :func:`lcnfq_config` (the one mapping from a spec to the engine's
settings) and :func:`synthesise` (train, checkpoint, write the policy file).  The engine's
defaults live in one place, :class:`ltlsynth.synth.lcnfq.LcnfqConfig`; a spec sets only
what its task needs (seed, discount, episode length, horizon, budgets), visibly, in the spec
file; the command's flags override both.  Nothing on this path depends on the wall clock,
so the same seed gives the same policy on a busy machine as on an idle one.

*Evaluate* is, until the statistical checker replaces it in ``ltlsynth run``, a Monte Carlo
estimate of the greedy policy's H-bounded success with a Clopper-Pearson interval.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from ltlsynth.check.certificate import Certificate
from ltlsynth.check.run import Progress, check_policy
from ltlsynth.config import ENGINE_BUDGETS
from ltlsynth.envs.maps import MapEnv
from ltlsynth.errors import PolicyError, SpecError
from ltlsynth.policyfile import read_torch_dict, save_policy, write_torch_atomic
from ltlsynth.policyfile.integrity import validate_checkpoint
from ltlsynth.product import Product
from ltlsynth.spec import Spec, load_spec
from ltlsynth.synth.baselines.fvi import FviConfig, train_fvi
from ltlsynth.synth.baselines.vq import VqConfig, train_vq
from ltlsynth.synth.lcnfq import CycleRecord, LcnfqConfig, Trainer
from ltlsynth.synth.lcnfq.rollouts import RolloutResult, rollout, stream
from ltlsynth.synth.policy import CHECKPOINT_FORMAT, FORMAT_VERSION, Policy, policy_from_nets

__all__ = [
    "ALGORITHMS",
    "Evaluation",
    "SynthOutcome",
    "count_cell",
    "evaluate",
    "failure",
    "fvi_config",
    "lcnfq_config",
    "summary",
    "synthesise",
    "synthesise_baseline",
    "train_and_evaluate",
    "vq_config",
]

#: Called after every cycle with the trainer and the cycle's record (progress lines, bars).
OnCycle = Callable[["Trainer", "CycleRecord"], None]


def count_cell(spec: Spec, moves: float | None) -> float | None:
    """The visit-count cell side for ``spec``'s environment: ``moves`` longest moves, or None.

    On a TOML map the longest move is known from its step law (2 km on the Mars maps, so the
    default of two moves gives 4 km cells), so that a held exploratory action crosses a
    cell; other environments have no notion of a move length here, so they explore without
    counts.  ``moves`` None: no counts.
    """
    if moves is None:
        return None
    longest = _longest_move(spec)
    return moves * longest if longest is not None and longest > 0 else None


def lcnfq_config(spec: Spec, **overrides: Any) -> LcnfqConfig:
    """The LCNFQ configuration of ``spec``: engine defaults < options of the spec < overrides.

    The spec always fixes the seed, the discount, the episode length, the test horizon,
    ``clipped_double_q`` (``twin``) and ``idle_rows``; the budgets ``episodes``, ``cycles``
    and ``samples`` only where the spec sets them.  ``overrides`` are :class:`LcnfqConfig`
    fields (None: not overridden).
    """
    o = spec.options
    if o.discount >= 1.0:
        raise SpecError(
            "LCNFQ needs a discount < 1 (option discount = 1 makes the values unbounded)",
            source=spec.source,
        )
    kw: dict[str, Any] = {
        "seed": o.seed,
        "gamma": o.discount,
        "episode_length": o.episode_length,
        "test_horizon": o.horizon,
        "twin": o.clipped_double_q,
        "idle_rows": o.idle_rows,
    }
    for option, name in ENGINE_BUDGETS.items():
        value = getattr(o, option)
        if value is not None:
            kw[name] = value
    kw.update({k: v for k, v in overrides.items() if v is not None})
    cfg = LcnfqConfig(**kw)
    if cfg.explore_counts is None and "explore_counts" not in kw:
        cfg = cfg.replace(explore_counts=count_cell(spec, cfg.count_cell_moves))
    if cfg.correct_cell is None and "correct_cell" not in kw:
        cfg = cfg.replace(correct_cell=count_cell(spec, cfg.correct_cell_moves))
    return cfg


#: The algorithms of ``ltlsynth synth --algo``.
ALGORITHMS = ("lcnfq", "vq", "fvi")

#: FVI's support box reaches this many longest moves around the start states on a map.
FVI_RADIUS_MOVES = 25.0


def _longest_move(spec: Spec) -> float | None:
    env = spec.load_env()
    env = getattr(env, "env", env)
    if not isinstance(env, MapEnv):
        return None
    dy = env.spec.dynamics
    return float(
        {"uniform": dy.step_max, "fixed": dy.step_length}.get(
            dy.step, dy.step_length + 3.0 * dy.step_sigma
        )
    )


def vq_config(spec: Spec, **overrides: Any) -> VqConfig:
    """The VQ baseline's configuration of ``spec`` (its defaults < the spec < overrides).

    The spec fixes the seed, discount, episode length and test horizon; LCNFQ's sample
    budget is not VQ's (the paper's VQ needs several times more samples).
    """
    o = spec.options
    kw: dict[str, Any] = {
        "seed": o.seed,
        "gamma": min(o.discount, 0.999999),
        "episode_length": o.episode_length,
        "test_horizon": o.horizon,
        "explore_counts": count_cell(spec, LcnfqConfig().count_cell_moves),
    }
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return VqConfig(**kw)


def fvi_config(spec: Spec, **overrides: Any) -> FviConfig:
    """The FVI baseline's configuration of ``spec``: on a map, support within 25 moves of s0."""
    o = spec.options
    move = _longest_move(spec)
    kw: dict[str, Any] = {
        "seed": o.seed,
        "gamma": min(o.discount, 0.999999),
        "test_horizon": o.horizon,
        "radius": None if move is None else FVI_RADIUS_MOVES * move,
    }
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return FviConfig(**kw)


@dataclass
class SynthOutcome:
    """What :func:`synthesise` returns: the policy, the product it is for, the summary."""

    policy: Policy
    product: Product
    summary: dict[str, Any]


def synthesise(
    spec_path: Spec | str | Path,
    output: Path | None,
    *,
    resume: str | None = None,
    on_cycle: OnCycle | None = None,
    checkpoint: bool = True,
    algo: str = "lcnfq",
    **overrides: Any,
) -> SynthOutcome:
    """Train on a spec (a :class:`Spec` or its file); write ``output`` (and checkpoints).

    ``algo``: "lcnfq" (the default), or a Table 1 baseline, "vq" or "fvi"
    (:func:`synthesise_baseline`; ``overrides`` are then its config's fields).  With
    ``checkpoint`` (and an ``output``) LCNFQ writes a snapshot ``OUTPUT.ckpt`` atomically
    after every cycle and removes it at the end; ``resume`` goes on from one, computing
    exactly what the uninterrupted run would have.  ``output`` None: write nothing.  A
    :class:`Spec` is used as it is: its automaton and product are built once, on it, and
    the outcome's product is that one.
    """
    if algo != "lcnfq":
        if resume is not None:
            raise SpecError(f"--resume works with LCNFQ only, not with {algo}")
        return synthesise_baseline(spec_path, output, algo, **overrides)
    spec = _spec(spec_path)
    product = spec.product()
    ckpt_path = None if output is None or not checkpoint else Path(str(output) + ".ckpt")
    if resume is not None:
        ck = read_torch_dict(resume)
        if ck.get("format") != CHECKPOINT_FORMAT or ck.get("format_version") != FORMAT_VERSION:
            raise PolicyError(f"{resume}: not an ltlsynth checkpoint")
        validate_checkpoint(ck, str(resume))  # every field, before anything uses it
        if ck.get("spec_sha256") != spec.sha256:
            raise PolicyError(
                f"{resume}: the checkpoint was made from another spec (SHA-256 differs from "
                f"{spec.source})"
            )
        try:
            cfg = LcnfqConfig.from_dict(ck["trainer"]["config"])
            trainer = Trainer(product, cfg)
            trainer.load_state_dict(ck["trainer"])
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as exc:
            why = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
            raise PolicyError(f"{resume}: malformed checkpoint ({why})") from None
        ckpt_path = Path(resume)
    else:
        cfg = lcnfq_config(spec, **overrides)
        trainer = Trainer(product, cfg)

    def make_policy(summ: dict[str, Any]) -> Policy:
        res = trainer.result()
        return policy_from_nets(
            res.nets,
            product,
            config=cfg.to_dict(),
            history=[r.to_dict() for r in res.history],
            summary=summ,
            spec_text=spec.text,
            spec_sha256=spec.sha256,
            spec_path=spec.source,
            env_ref=spec.env_ref,
            seed=cfg.seed,
            idle_rule=trainer.idle_rule is not None,
            stay_margin=None if trainer.idle_rule is None else trainer.idle_rule.stay_margin,
            inward=trainer.idle_rule is not None and trainer.idle_rule.inward,
            correction=res.correction,
        )

    while not trainer.finished:
        rec = trainer.step()
        if on_cycle is not None:
            on_cycle(trainer, rec)
        if ckpt_path is not None:
            snapshot = {
                "format": CHECKPOINT_FORMAT,
                "format_version": FORMAT_VERSION,
                "spec_sha256": spec.sha256,
                # where the policy goes, so that --resume without -o writes the same file
                "output": "" if output is None else str(output),
                "trainer": trainer.state_dict(),
                "policy": make_policy(summary(trainer)).to_dict(),
            }
            write_torch_atomic(snapshot, ckpt_path)
    summ = summary(trainer)
    policy = make_policy(summ)
    if output is not None:
        save_policy(policy, output)
        summ["policy"] = str(output)
    if ckpt_path is not None:
        ckpt_path.unlink(missing_ok=True)
    return SynthOutcome(policy, product, summ)


@dataclass
class Evaluation:
    """What :func:`train_and_evaluate` returns: the synthesis, then what judged its policy.

    ``certificate`` is the checker's (:func:`ltlsynth.check.run.check_policy`) when asked;
    ``fresh`` the greedy policy's success on fresh runs (stream "fresh") when asked;
    ``seconds``/``cpu`` the wall and CPU time of the training alone.
    """

    outcome: SynthOutcome
    certificate: Certificate | None
    fresh: RolloutResult | None
    seconds: float
    cpu: float


def train_and_evaluate(
    spec: Spec | str | Path,
    output: Path | None = None,
    *,
    algo: str = "lcnfq",
    seed: int | None = None,
    check: bool = False,
    check_runs: int | None = None,
    check_seed: int | None = None,
    fresh_runs: int | None = None,
    check_options: Mapping[str, Any] | None = None,
    on_cycle: OnCycle | None = None,
    progress: Progress | None = None,
    checkpoint: bool = False,
    **overrides: Any,
) -> Evaluation:
    """Train on ``spec``, then evaluate the policy in memory: the one path of run, sweep, bench.

    The spec is parsed once (a :class:`Spec` is used as it is); its automaton is translated
    and its product built once, and the check runs on that product with the policy object
    (the policy file, when ``output`` is given, is written once, for the user, and only
    hashed for the certificate).  ``check``: the statistical checker with ``check_runs``
    (None: the spec's) and ``check_seed`` (None: the spec's), and ``check_options``, more
    keywords of :func:`~ltlsynth.check.run.check_policy` (the sound bound's);
    ``fresh_runs``: that many fresh greedy runs of the training's horizon.  ``overrides``
    are the engine's fields (:func:`synthesise`).
    """
    spec = _spec(spec)
    t0, c0 = time.perf_counter(), time.process_time()
    out = synthesise(
        spec, output, algo=algo, seed=seed, on_cycle=on_cycle, checkpoint=checkpoint, **overrides
    )
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    cert = None
    if check:
        cert = check_policy(
            out.policy,
            runs=check_runs,
            seed=check_seed,
            spec=spec,
            product=out.product,
            source=output,
            progress=progress,
            **dict(check_options or {}),
        )
    fresh = None
    if fresh_runs:
        horizon = int(out.summary["horizon"])
        run_seed = int(out.summary["seed"])
        fresh = rollout(out.product, out.policy.act, fresh_runs, horizon, stream(run_seed, "fresh"))
    return Evaluation(out, cert, fresh, seconds, cpu)


def _spec(spec: Spec | str | Path) -> Spec:
    return spec if isinstance(spec, Spec) else load_spec(spec)


def summary(trainer: Trainer) -> dict[str, Any]:
    """The figures of a training run: samples and env steps side by side, the kept cycle.

    ``samples`` is the experience set (environment transitions kept for fitting);
    ``env_steps`` is every environment step the learner took, its greedy test runs
    included (they choose the kept policy and stop the training).
    """
    res = trainer.result()
    best = res.best if res.history else None
    visits = np.bincount(trainer.experience.q, minlength=trainer.product.num_q)
    return {
        "algorithm": "lcnfq",
        "visits": [int(v) for v in visits],
        "samples": res.samples,
        "env_steps": res.env_steps,
        "cycles": len(res.history),
        "seconds": round(res.seconds, 3),
        "value_s0": None if best is None else best.value_s0,
        "success_rate": None if best is None else best.success_rate,
        # counted from 1, as the progress lines, the summary text and the plots count cycles
        "best_cycle": res.best_cycle + 1,
        # "corrected": the kept candidate chooses by the nets plus their local correction
        "choice": "plain" if res.correction is None else "corrected",
        # the runs the kept policy's success is over (its test runs, its confirmation runs
        # when every test run succeeded, and its exam when every one of those did)
        "test_runs": (best.test_count if best is not None else 0) or trainer.config.test_runs,
        # of which the exam at the stop (LcnfqConfig.exam_runs): 0 when it took none
        "exam_runs": 0 if best is None else best.exam_runs,
        "horizon": trainer.config.horizon,
        "stop_reason": res.stop_reason,
        "seed": trainer.config.seed,
    }


def evaluate(
    policy: Policy, product: Product, runs: int, horizon: int, seed: int, confidence: float
) -> dict[str, Any]:
    """Monte Carlo estimate of the greedy policy's H-bounded success, with a Clopper-Pearson CI.

    The runs use their own seed stream (:data:`ltlsynth.synth.lcnfq.rollouts.STREAMS`'s
    ``evaluate``), disjoint from training and testing.
    """
    out = rollout(product, policy.act, runs, horizon, stream(seed, "evaluate"))
    k = int(out.success.sum())
    ci = binomtest(k, runs).proportion_ci(confidence_level=confidence, method="exact")
    return {
        "runs": runs,
        "horizon": horizon,
        "successes": k,
        "estimate": k / runs,
        "interval": [float(ci.low), float(ci.high)],
        "confidence": confidence,
        "method": "Clopper-Pearson",
        "what": "P(at least one accepting-frontier hit within H and alive at H)",
        "env_steps": int(out.steps),
    }


def synthesise_baseline(
    spec_path: Spec | str | Path, output: Path | None, algo: str, **overrides: Any
) -> SynthOutcome:
    """Run the VQ or FVI baseline on the spec; the same Policy type and file as LCNFQ's."""
    if algo not in ALGORITHMS:
        raise SpecError(f"unknown algorithm {algo!r} (expected one of {', '.join(ALGORITHMS)})")
    spec = _spec(spec_path)
    product = spec.product()
    model: Any
    if algo == "vq":
        vcfg = vq_config(spec, **overrides)
        vres = train_vq(product, vcfg)
        model, cfg_dict, history = vres.model, vcfg.to_dict(), vres.history
        summ: dict[str, Any] = {
            "samples": vres.samples,
            "env_steps": vres.env_steps,
            "cycles": vres.episodes,
            "seconds": round(vres.seconds, 3),
            "value_s0": vres.value_s0,
            "success_rate": vres.success_rate,
            "best_cycle": vres.episodes,
            "test_runs": vcfg.test_runs,
            "horizon": vcfg.horizon,
            "stop_reason": vres.stop_reason,
            "seed": vcfg.seed,
            "centroids": vres.centroids,
            "visits": vres.centroids,
        }
    else:
        fcfg = fvi_config(spec, **overrides)
        fres = train_fvi(product, fcfg)
        model, cfg_dict, history = fres.model, fcfg.to_dict(), fres.history
        summ = {
            "samples": fres.samples,
            "env_steps": fres.env_steps,
            "cycles": fres.iterations,
            "seconds": round(fres.seconds, 3),
            "value_s0": fres.value_s0,
            "success_rate": fres.success_rate,
            "best_cycle": fres.iterations,
            "test_runs": fcfg.test_runs,
            "horizon": fcfg.test_horizon,
            "stop_reason": fres.stop_reason,
            "seed": fcfg.seed,
        }
    summ = {"algorithm": algo, **summ}
    policy = policy_from_nets(
        model,
        product,
        config=cfg_dict,
        history=history,
        summary=summ,
        spec_text=spec.text,
        spec_sha256=spec.sha256,
        spec_path=spec.source,
        env_ref=spec.env_ref,
        seed=int(summ["seed"]),
        algorithm=algo,
    )
    if output is not None:
        save_policy(policy, output)
        summ["policy"] = str(output)
    return SynthOutcome(policy, product, summ)


def failure(outcome: SynthOutcome, threshold: float | None) -> str | None:
    """Why the synthesis failed, in one line, or None when it did not.

    It failed when the kept policy's test success is below ``threshold`` (the spec's), or,
    without one, when no test run succeeded.  The line names what failed: accepting
    automaton states that exploration never reached, else how the greedy test runs ended.
    """
    summ = outcome.summary
    rate = summ.get("success_rate") or 0.0
    if (rate >= threshold) if threshold is not None else rate > 0:
        return None
    need = f"the threshold {threshold:g}" if threshold is not None else "any success"
    head = f"greedy success {rate:.0%} on {summ['test_runs']} test runs misses {need}"
    product = outcome.product
    acc = [int(q) for q in product.accepting_states]
    visits = summ.get("visits")
    if visits is not None and acc and not any(visits[q] for q in acc):
        names = ", ".join(str(q) for q in acc)
        return (
            f"{head}: no test run reached the accepting frontier: the accepting automaton "
            f"state(s) {names} were never reached during exploration ({summ['samples']} "
            "samples); try more samples or episodes"
        )
    out = rollout(
        product,
        outcome.policy.act,
        int(summ["test_runs"]),
        int(summ["horizon"]),
        stream(int(summ["seed"]), "test"),
    )
    died = int((~np.asarray(out.alive)).sum())
    never = int((np.asarray(out.alive) & (np.asarray(out.hits) == 0)).sum())
    return (
        f"{head}: of its test runs, {died} entered the rejecting sink (violated the "
        f"property) and {never} stayed alive without reaching the accepting frontier "
        f"within {summ['horizon']} steps"
    )
