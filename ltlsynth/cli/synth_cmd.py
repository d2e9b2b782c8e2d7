"""``ltlsynth synth`` and ``ltlsynth run``: the pipeline (:mod:`ltlsynth.pipeline`) on a spec.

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
from pathlib import Path
from typing import Any

import click

from ltlsynth.errors import SpecError
from ltlsynth.pipeline import SynthOutcome, synthesise

__all__ = ["run", "synth"]


def _progress_line(rec: Any, cfg: Any) -> str:
    return (
        f"cycle {rec.cycle + 1:>3}/{cfg.cycles}  samples {rec.samples:>6}  "
        f"env steps {rec.env_steps:>7}  U(s0) {rec.value_s0:8.4f}  "
        f"greedy success {rec.success_rate:6.1%}  {rec.seconds:7.2f} s"
    )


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

    def progress(trainer: Any, rec: Any) -> None:
        click.echo(_progress_line(rec, trainer.config), err=True)

    return synthesise(
        spec,
        out,
        resume=resume,
        on_cycle=None if quiet else progress,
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
        f"LCNFQ: {summary['cycles']} cycles, {summary['samples']} experience samples, "
        f"{summary['env_steps']} env steps (test runs included), {summary['seconds']:.2f} s "
        f"({summary['stop_reason']})"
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
