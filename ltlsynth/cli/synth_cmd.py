"""``ltlsynth synth`` and ``ltlsynth run``: LCNFQ on a spec, with checkpoints, then evaluation.

``synth`` trains, showing one progress line per cycle on stderr, and writes a checkpoint
(``OUTPUT.ckpt``: the policy so far, the experience set, the RNG state, the cycle) atomically
after every cycle, so that a run killed at any moment leaves either no file or a whole one.
``--resume CKPT`` goes on from a checkpoint; with the same spec the resumed run computes
exactly what the uninterrupted one would have (the snapshot holds every bit of state the
next cycle reads), so the final weights are identical.  The policy file is written once, at
the end, atomically; then the checkpoint is removed.

``run`` is the pipeline: synthesise, then check (:func:`ltlsynth.check.run.check_policy`,
the spec's runs, horizon, confidence and threshold), then report.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from ltlsynth.errors import PolicyError, SpecError

__all__ = ["run", "synth"]

#: The engine settings of the command line (those of ``benchmarks/lcnfq_mars.py``); a spec's
#: options and the command's flags override them.
ENGINE_DEFAULTS: dict[str, Any] = {
    "hidden": 32,
    "epochs": 40,
    "episodes": 4,
    "explore_hold": 16.0,
    "sweeps": 3,
    "patience": 10,
    "stop_after_perfect": 3,
    "test_runs": 20,
    "input_scaling": "data",
}

#: Count-based exploration on a map uses cells this many longest moves wide.
COUNT_CELL_MOVES = 2.0


def _count_cell(spec: Any) -> float | None:
    """The visit-count cell side for ``spec``'s environment, or None to explore without counts.

    On a TOML map the cells are two longest moves wide (4 km on the Mars maps, the setting of
    ``benchmarks/lcnfq_mars.py``), so that a held exploratory action crosses a cell; other
    environments have no notion of a move length here, so they explore without counts.
    """
    from ltlsynth.envs.maps import MapEnv

    env = spec.load_env()
    env = getattr(env, "env", env)  # a spec with inline regions wraps its environment
    if not isinstance(env, MapEnv):
        return None
    dy = env.spec.dynamics
    longest = {"uniform": dy.step_max, "fixed": dy.step_length}.get(
        dy.step, dy.step_length + 3.0 * dy.step_sigma
    )
    return COUNT_CELL_MOVES * longest if longest > 0 else None


@dataclass
class SynthOutcome:
    """What :func:`synthesise` returns to the commands."""

    policy: Any
    product: Any
    summary: dict[str, Any]


def lcnfq_config(spec: Any, **overrides: Any) -> Any:
    """The LCNFQ configuration of ``spec``: engine defaults < options set in the spec < flags."""
    from ltlsynth.synth.lcnfq import LcnfqConfig

    o = spec.options
    set_in_spec = o.non_default()
    if o.discount >= 1.0:
        raise SpecError(
            "LCNFQ needs a discount < 1 (option discount = 1 makes the values unbounded)",
            source=spec.source,
        )
    kw: dict[str, Any] = dict(ENGINE_DEFAULTS)
    kw.update(
        seed=o.seed,
        gamma=o.discount,
        episode_length=o.episode_length,
        cycles=o.cycles,
        max_samples=o.samples,
        test_horizon=o.horizon,
    )
    if "episodes" in set_in_spec:
        kw["episodes"] = o.episodes
    if overrides.get("explore_counts") is None:
        kw["explore_counts"] = _count_cell(spec)
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return LcnfqConfig(**kw)


def _progress_line(rec: Any, cfg: Any) -> str:
    return (
        f"cycle {rec.cycle + 1:>3}/{cfg.cycles}  samples {rec.samples:>6}  "
        f"U(s0) {rec.value_s0:8.4f}  greedy success {rec.success_rate:6.1%}  "
        f"{rec.seconds:7.2f} s"
    )


def synthesise(
    spec_path: str,
    output: Path,
    *,
    resume: str | None = None,
    quiet: bool = False,
    **overrides: Any,
) -> SynthOutcome:
    """Train on the spec at ``spec_path``; write ``output`` (and checkpoints) atomically."""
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
    ckpt_path = Path(str(output) + ".ckpt")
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

    def make_policy(summary: dict[str, Any]) -> Any:
        res = trainer.result()
        return policy_from_nets(
            res.nets,
            product,
            config=cfg.to_dict(),
            history=[r.to_dict() for r in res.history],
            summary=summary,
            spec_text=spec.text,
            spec_sha256=spec.sha256,
            spec_path=str(spec_path),
            env_ref=spec.env_ref,
            seed=cfg.seed,
        )

    while not trainer.finished:
        rec = trainer.step()
        if not quiet:
            click.echo(_progress_line(rec, cfg), err=True)
        snapshot = {
            "format": CHECKPOINT_FORMAT,
            "format_version": FORMAT_VERSION,
            "spec_sha256": spec.sha256,
            "trainer": trainer.state_dict(),
            "policy": make_policy(_summary(trainer)).to_dict(),
        }
        write_torch_atomic(snapshot, ckpt_path)
    summary = _summary(trainer)
    policy = make_policy(summary)
    save_policy(policy, output)
    ckpt_path.unlink(missing_ok=True)
    summary["policy"] = str(output)
    return SynthOutcome(policy, product, summary)


def _summary(trainer: Any) -> dict[str, Any]:
    res = trainer.result()
    best = res.best if res.history else None
    return {
        "samples": res.samples,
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
    policy: Any, product: Any, runs: int, horizon: int, seed: int, confidence: float
) -> dict[str, Any]:
    """Monte Carlo estimate of the greedy policy's H-bounded success, with a Clopper-Pearson CI.

    The runs use their own seed stream (``[seed, 2]``), disjoint from training and testing.
    """
    import numpy as np
    from scipy.stats import binomtest

    from ltlsynth.synth.lcnfq import rollout

    out = rollout(product, policy.act, runs, horizon, np.random.default_rng([seed, 2]))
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
    }


def _common_options(f: Any) -> Any:
    options = [
        click.argument("spec", type=click.Path(dir_okay=False)),
        click.option(
            "-o",
            "--output",
            type=click.Path(dir_okay=False),
            default=None,
            help="Policy file to write (default: SPEC's name with .policy.pt).",
        ),
        click.option(
            "--seed", type=click.IntRange(min=0), default=None, help="Override the spec's seed."
        ),
        click.option(
            "--cycles", type=click.IntRange(min=1), default=None, help="Most LCNFQ cycles."
        ),
        click.option(
            "--episodes", type=click.IntRange(min=1), default=None, help="Episodes per cycle."
        ),
        click.option("--samples", type=click.IntRange(min=1), default=None, help="Most samples."),
        click.option(
            "--hidden", type=click.IntRange(min=1), default=None, help="Hidden units per net."
        ),
        click.option(
            "--epochs",
            type=click.IntRange(min=0),
            default=None,
            help="Rprop epochs per net and cycle.",
        ),
        click.option(
            "--device", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True
        ),
        click.option(
            "--resume",
            type=click.Path(dir_okay=False),
            default=None,
            help="Go on from a checkpoint.",
        ),
        click.option(
            "--json",
            "as_json",
            is_flag=True,
            help="Print the summary as one JSON object on stdout.",
        ),
        click.option("-q", "--quiet", is_flag=True, help="No progress lines."),
    ]
    for opt in reversed(options):
        f = opt(f)
    return f


def _run_synth(
    spec: str,
    output: str | None,
    seed: int | None,
    cycles: int | None,
    episodes: int | None,
    samples: int | None,
    hidden: int | None,
    epochs: int | None,
    device: str,
    resume: str | None,
    quiet: bool,
) -> SynthOutcome:
    out = Path(output) if output else Path(Path(spec).stem + ".policy.pt")
    if not Path(spec).is_file():
        raise SpecError(f"{spec}: no such spec file")
    return synthesise(
        spec,
        out,
        resume=resume,
        quiet=quiet,
        seed=seed,
        cycles=cycles,
        episodes=episodes,
        max_samples=samples,
        hidden=hidden,
        epochs=epochs,
        device=device,
    )


def _print_summary(summary: dict[str, Any], as_json: bool) -> None:
    if as_json:
        click.echo(json.dumps(summary, sort_keys=True))
        return
    click.echo(
        f"LCNFQ: {summary['cycles']} cycles, {summary['samples']} samples, "
        f"{summary['seconds']:.2f} s ({summary['stop_reason']})"
    )
    v = summary.get("value_s0")
    s = summary.get("success_rate")
    click.echo(
        f"best policy (cycle {summary['best_cycle'] + 1}): U(s0) = "
        f"{'n/a' if v is None else format(v, '.4f')}, greedy success "
        f"{'n/a' if s is None else format(s, '.1%')} on {summary['test_runs']} test runs of "
        f"{summary['horizon']} steps"
    )
    if "policy" in summary:
        click.echo(f"wrote {summary['policy']}")


@click.command()
@_common_options
def synth(as_json: bool, **kw: Any) -> None:
    """Synthesise a policy for SPEC with LCNFQ and write it to a policy file."""
    outcome = _run_synth(**kw)
    _print_summary(outcome.summary, as_json)


@click.command()
@_common_options
@click.option(
    "--runs",
    type=click.IntRange(min=1),
    default=None,
    help="Monte Carlo runs (default: the spec's).",
)
def run(as_json: bool, runs: int | None, **kw: Any) -> None:
    """Synthesise a policy for SPEC, certify it with the statistical checker, and report.

    The report (certificate.json, report.html, report.md, pictures) goes to the folder
    ``SPEC's name.report`` beside the policy file; the exit status is ``ltlsynth check``'s.
    """
    import sys

    from ltlsynth.check.run import check_policy
    from ltlsynth.cli.check_cmd import exit_code, print_certificate
    from ltlsynth.report.render import write_report

    if not Path(kw["spec"]).is_file():
        raise SpecError(f"{kw['spec']}: no such spec file")
    outcome = _run_synth(**kw)
    policy_path = Path(outcome.summary["policy"])
    cert = check_policy(policy_path, runs=runs, seed=kw["seed"])
    out_dir = policy_path.parent / (Path(kw["spec"]).stem + ".report")
    write_report(cert, out_dir)
    if as_json:
        report = {**outcome.summary, "check": cert.summary(), "report": str(out_dir)}
        click.echo(json.dumps(report, sort_keys=True))
    else:
        _print_summary(outcome.summary, False)
        print_certificate(cert, out_dir)
    sys.exit(exit_code(cert.judgement))
