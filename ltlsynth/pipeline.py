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

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ltlsynth.errors import PolicyError, SpecError

if TYPE_CHECKING:
    from ltlsynth.product import Product
    from ltlsynth.spec import Spec
    from ltlsynth.synth.lcnfq import CycleRecord, LcnfqConfig, Trainer
    from ltlsynth.synth.policy import Policy

__all__ = [
    "SynthOutcome",
    "count_cell",
    "evaluate",
    "lcnfq_config",
    "summary",
    "synthesise",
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
    from ltlsynth.envs.maps import MapEnv

    if moves is None:
        return None
    env = spec.load_env()
    env = getattr(env, "env", env)  # a spec with inline regions wraps its environment
    if not isinstance(env, MapEnv):
        return None
    dy = env.spec.dynamics
    longest = {"uniform": dy.step_max, "fixed": dy.step_length}.get(
        dy.step, dy.step_length + 3.0 * dy.step_sigma
    )
    return moves * longest if longest > 0 else None


def lcnfq_config(spec: Spec, **overrides: Any) -> LcnfqConfig:
    """The LCNFQ configuration of ``spec``: engine defaults < options of the spec < overrides.

    The spec always fixes the seed, the discount, the episode length and the test horizon;
    the budgets ``episodes``, ``cycles`` and ``samples`` only where the spec sets them.
    ``overrides`` are :class:`LcnfqConfig` fields (None: not overridden).
    """
    from ltlsynth.synth.lcnfq import LcnfqConfig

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
    }
    for option, name in (
        ("episodes", "episodes"),
        ("cycles", "cycles"),
        ("samples", "max_samples"),
    ):
        value = getattr(o, option)
        if value is not None:
            kw[name] = value
    kw.update({k: v for k, v in overrides.items() if v is not None})
    cfg = LcnfqConfig(**kw)
    if cfg.explore_counts is None and "explore_counts" not in kw:
        cfg = cfg.replace(explore_counts=count_cell(spec, cfg.count_cell_moves))
    return cfg


@dataclass
class SynthOutcome:
    """What :func:`synthesise` returns: the policy, the product it is for, the summary."""

    policy: Policy
    product: Product
    summary: dict[str, Any]


def synthesise(
    spec_path: str | Path,
    output: Path | None,
    *,
    resume: str | None = None,
    on_cycle: OnCycle | None = None,
    checkpoint: bool = True,
    **overrides: Any,
) -> SynthOutcome:
    """Train LCNFQ on the spec at ``spec_path``; write ``output`` (and checkpoints) atomically.

    With ``checkpoint`` (and an ``output``) a snapshot ``OUTPUT.ckpt`` is written atomically
    after every cycle and removed at the end; ``resume`` goes on from one, computing exactly
    what the uninterrupted run would have.  ``output`` None: write nothing (benchmarks).
    """
    from ltlsynth.spec import load_spec
    from ltlsynth.synth.lcnfq import LcnfqConfig, Trainer
    from ltlsynth.synth.policy import (
        CHECKPOINT_FORMAT,
        FORMAT_VERSION,
        policy_from_nets,
        read_torch_dict,
        save_policy,
        write_torch_atomic,
    )

    spec = load_spec(spec_path)
    product = spec.product()
    ckpt_path = None if output is None or not checkpoint else Path(str(output) + ".ckpt")
    if resume is not None:
        ck = read_torch_dict(resume)
        if ck.get("format") != CHECKPOINT_FORMAT or ck.get("format_version") != FORMAT_VERSION:
            raise PolicyError(f"{resume}: not an ltlsynth checkpoint")
        if ck.get("spec_sha256") != spec.sha256:
            raise PolicyError(
                f"{resume}: the checkpoint was made from another spec (SHA-256 differs from "
                f"{spec_path})"
            )
        try:
            cfg = LcnfqConfig.from_dict(ck["trainer"]["config"])
            trainer = Trainer(product, cfg)
            trainer.load_state_dict(ck["trainer"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise PolicyError(f"{resume}: malformed checkpoint ({exc})") from None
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
            spec_path=str(spec_path),
            env_ref=spec.env_ref,
            seed=cfg.seed,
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


def summary(trainer: Trainer) -> dict[str, Any]:
    """The figures of a training run: samples and env steps side by side, the kept cycle.

    ``samples`` is the experience set (environment transitions kept for fitting);
    ``env_steps`` is every environment step the learner took, its greedy test runs
    included (they choose the kept policy and stop the training).
    """
    res = trainer.result()
    best = res.best if res.history else None
    return {
        "algorithm": "lcnfq",
        "samples": res.samples,
        "env_steps": res.env_steps,
        "cycles": len(res.history),
        "seconds": round(res.seconds, 3),
        "value_s0": None if best is None else best.value_s0,
        "success_rate": None if best is None else best.success_rate,
        "best_cycle": res.best_cycle,
        "test_runs": trainer.config.test_runs,
        "horizon": trainer.config.horizon,
        "stop_reason": res.stop_reason,
        "seed": trainer.config.seed,
    }


def evaluate(
    policy: Policy, product: Product, runs: int, horizon: int, seed: int, confidence: float
) -> dict[str, Any]:
    """Monte Carlo estimate of the greedy policy's H-bounded success, with a Clopper-Pearson CI.

    The runs use their own seed stream (:data:`ltlsynth.synth.lcnfq.STREAMS`'s
    ``evaluate``), disjoint from training and testing.
    """
    from scipy.stats import binomtest

    from ltlsynth.synth.lcnfq import rollout, stream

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
