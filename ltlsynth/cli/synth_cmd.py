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
import os
import shlex
import sys
import tempfile
from pathlib import Path
from typing import Any

import click

from ltlsynth.cli import limit_options, trust_env_option
from ltlsynth.cli.check_cmd import exit_code, parse_sound_budget, print_certificate, sound_options
from ltlsynth.config import progress_epilog
from ltlsynth.errors import PolicyError, SpecError
from ltlsynth.pipeline import ALGORITHMS, Evaluation, SynthOutcome, failure, train_and_evaluate
from ltlsynth.policyfile import read_torch_dict
from ltlsynth.progress import ProgressBar
from ltlsynth.report.render import write_report
from ltlsynth.spec import Spec, find_spec_file, load_spec

__all__ = ["run", "synth"]

#: The most hidden units per net the command line accepts (more does not fit in memory for
#: the nets of a real automaton, and a huge value must be an error, not an allocator crash).
MAX_HIDDEN = 4096


def _progress_line(rec: Any, cfg: Any) -> str:
    return (
        f"cycle {rec.cycle + 1:>3}/{cfg.cycles}  samples {rec.samples:>6}  "
        f"env steps {rec.env_steps:>7}  U(s0) {rec.value_s0:8.4f}  "
        f"greedy success {rec.success_rate:6.1%}  {rec.seconds:7.2f} s"
        + ("  (corrected choice)" if getattr(rec, "corrected", False) else "")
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
            "--seed",
            type=click.IntRange(min=0, max=2**63 - 1),
            default=None,
            help="Override the spec's seed.",
        ),
        click.option(
            "--cycles",
            type=click.IntRange(min=1, max=10**9),
            default=None,
            help="Most LCNFQ cycles.",
        ),
        click.option(
            "--episodes",
            type=click.IntRange(min=1, max=10**9),
            default=None,
            help="Episodes per cycle.",
        ),
        click.option(
            "--samples",
            type=click.IntRange(min=1, max=10**9),
            default=None,
            help="Most experience samples.",
        ),
        click.option(
            "--hidden",
            type=click.IntRange(min=1, max=MAX_HIDDEN),
            default=None,
            help="Hidden units per net.",
        ),
        click.option(
            "--epochs",
            type=click.IntRange(min=0),
            default=None,
            help="Rprop epochs per fitting sweep.",
        ),
        click.option(
            "--device", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True
        ),
        click.option(
            "--resume",
            type=click.Path(dir_okay=False),
            default=None,
            help="Go on from a checkpoint (the policy goes to the name it was started with).",
        ),
        click.option(
            "--json",
            "as_json",
            is_flag=True,
            help="Print the summary as one JSON object on stdout.",
        ),
        click.option(
            "--algo",
            type=click.Choice(list(ALGORITHMS)),
            default="lcnfq",
            show_default=True,
            help="LCNFQ, or a baseline of the paper's Table 1 (Voronoi quantiser, FVI).",
        ),
        click.option(
            "--allow-fail",
            is_flag=True,
            help="Exit 0 even when the policy misses the spec's threshold (still warns).",
        ),
        click.option("-q", "--quiet", is_flag=True, help="No progress lines."),
    ]
    for opt in reversed(options):
        f = opt(f)
    return limit_options(trust_env_option(f))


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
    algo: str = "lcnfq",
    check: bool = False,
    runs: int | None = None,
    check_options: dict[str, Any] | None = None,
) -> tuple[Spec, Evaluation]:
    """Parse SPEC once, train on it and (with ``check``) check the policy in memory."""
    spec_file = find_spec_file(spec)  # a file, or the name of a bundled spec (ltlsynth specs)
    if output is None and resume is not None:
        output = _checkpoint_output(resume)  # the name the interrupted run was writing
    out = Path(output) if output else Path(Path(spec_file).stem + ".policy.pt")
    check_writable(out)  # before any work: a bad -o must not cost a training run
    parsed = load_spec(spec_file)
    common: dict[str, Any] = {"seed": seed, "check": check, "check_runs": runs, "check_seed": seed}
    if check_options:
        common["check_options"] = dict(check_options)
    if algo != "lcnfq":
        lcnfq_only = {"--cycles": cycles, "--episodes": episodes, "--hidden": hidden}
        lcnfq_only.update({"--epochs": epochs})
        given = [k for k, v in lcnfq_only.items() if v is not None]
        if algo == "fvi" and samples is not None:
            given.append("--samples")
        if given:
            raise SpecError(f"{', '.join(given)}: LCNFQ options, not for --algo {algo}")
        extra = {"max_samples": samples} if algo == "vq" else {}
        return parsed, train_and_evaluate(parsed, out, algo=algo, **common, **extra)

    bar = ProgressBar("synth", unit="cycles", enabled=not quiet)

    def progress(trainer: Any, rec: Any) -> None:
        bar.update(rec.cycle + 1, trainer.config.cycles)
        bar.line(_progress_line(rec, trainer.config))

    def check_progress(done: int, total: int | None) -> None:
        if bar.label != "check":
            bar.stage("check", "runs", total)
        bar.update(done, total)

    try:
        with bar:
            return parsed, train_and_evaluate(
                parsed,
                out,
                resume=resume,
                on_cycle=None if quiet else progress,
                progress=check_progress,
                checkpoint=True,
                cycles=cycles,
                episodes=episodes,
                max_samples=samples,
                hidden=hidden,
                epochs=epochs,
                device=device,
                **common,
            )
    except KeyboardInterrupt:
        _interrupted(spec_file, Path(resume) if resume else Path(str(out) + ".ckpt"))
        raise  # not reached: _interrupted exits


#: The exit status after Ctrl-C (128 + SIGINT, as shells report it).
EXIT_INTERRUPTED = 130


def _checkpoint_output(resume: str) -> str | None:
    """The policy file name stored in the checkpoint ``resume`` (None when it has none)."""
    name = read_torch_dict(resume).get("output")
    return name if isinstance(name, str) and name else None


def _interrupted(spec: str, ckpt: Path) -> None:
    """Say where the checkpoint is and the exact command that resumes it; exit 130."""
    cmd = click.get_current_context().info_name or "synth"
    if ckpt.is_file():
        click.echo(
            f"ltlsynth: interrupted; the last finished cycle is saved in {ckpt}. Resume with:\n"
            f"  ltlsynth {cmd} {shlex.quote(spec)} --resume {shlex.quote(str(ckpt))}",
            err=True,
        )
    else:
        click.echo("ltlsynth: interrupted before the first cycle finished; nothing saved", err=True)
    sys.exit(EXIT_INTERRUPTED)


def check_writable(path: Path) -> None:
    """Refuse (PolicyError) an output path that cannot be written, before any work is done.

    A temporary file is created and removed in the folder (its nearest existing ancestor,
    since the writer creates missing folders), which is what the atomic writer will do.
    """
    if path.is_dir():
        raise PolicyError(f"{path}: is a folder; give a file name with -o")
    folder = path.parent if str(path.parent) else Path(".")
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        fd, tmp = tempfile.mkstemp(prefix=".ltlsynth-check-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise PolicyError(
            f"{path}: cannot write the output there ({exc.strerror or type(exc).__name__})"
        ) from None


#: The exit status of a synthesis whose policy misses the spec's threshold (or, without
#: one, succeeds in no test run): distinct from 2, a bad input.
EXIT_FAILED = 3


def _print_summary(summary: dict[str, Any], as_json: bool) -> None:
    if as_json:
        click.echo(json.dumps(summary, sort_keys=True))
        return
    click.echo(
        f"{summary['algorithm'].upper()}: {summary['cycles']} iterations, "
        f"{summary['samples']} experience samples, {summary['env_steps']} env steps "
        f"(test runs included), {summary['seconds']:.2f} s ({summary['stop_reason']})"
    )
    v = summary.get("value_s0")
    s = summary.get("success_rate")
    click.echo(
        f"best policy (iteration {summary['best_cycle']}"
        f"{', corrected choice' if summary.get('choice') == 'corrected' else ''}): U(s0) = "
        f"{'n/a' if v is None else format(v, '.4f')}, greedy success "
        f"{'n/a' if s is None else format(s, '.1%')} on {summary['test_runs']} test runs of "
        f"{summary['horizon']} steps"
    )
    if "policy" in summary:
        click.echo(f"wrote {summary['policy']}")


def _judge(outcome: SynthOutcome, threshold: float | None, allow_fail: bool) -> None:
    """Warn on stderr and exit :data:`EXIT_FAILED` when the synthesis failed (issue 13)."""
    why = failure(outcome, threshold)
    if why is None:
        return
    click.echo(f"ltlsynth: warning: synthesis failed: {why}", err=True)
    if not allow_fail:
        sys.exit(EXIT_FAILED)


#: What the progress lines and the summary say (docs/reading-the-output.md), for --help.
PROGRESS_EPILOG = progress_epilog()


@click.command(context_settings={"show_default": True}, epilog=PROGRESS_EPILOG)
@_common_options
def synth(as_json: bool, allow_fail: bool, **kw: Any) -> None:
    """Synthesise a policy for SPEC (LCNFQ, or --algo vq|fvi) and write it to a policy file.

    Exit status 3 (after a warning line naming what failed) when the policy's test success
    misses the spec's threshold, or without one, when no test run succeeded; --allow-fail
    exits 0 then.
    """
    spec, ev = _run_synth(**kw)
    _print_summary(ev.outcome.summary, as_json)
    _judge(ev.outcome, spec.options.threshold, allow_fail)


@click.command(context_settings={"show_default": True}, epilog=PROGRESS_EPILOG)
@_common_options
@click.option(
    "--runs",
    type=click.IntRange(min=1),
    default=None,
    help="Monte Carlo runs (default: the spec's).",
)
@sound_options
def run(
    as_json: bool,
    allow_fail: bool,
    runs: int | None,
    sound: bool,
    sound_budget: str | None,
    sound_gap: float | None,
    **kw: Any,
) -> None:
    """Synthesise a policy for SPEC, certify it with the statistical checker, and report.

    The report (certificate.json, report.html, report.md, pictures) goes to the folder
    ``SPEC's name.report`` beside the policy file.  Exit status: 3 when the synthesis
    failed (a warning names why; ``--allow-fail`` goes on) or the check FAILs against the
    spec's threshold, 4 when the check is INCONCLUSIVE, 2 for bad input, else 0.
    """
    sound_cells, sound_seconds = parse_sound_budget(sound_budget)
    sound_kw = {
        "sound": sound,
        "sound_cells": sound_cells,
        "sound_seconds": sound_seconds,
        "sound_gap": sound_gap,
    }
    spec, ev = _run_synth(**kw, check=True, runs=runs, check_options=sound_kw)
    outcome, cert = ev.outcome, ev.certificate
    assert cert is not None
    policy_path = Path(outcome.summary["policy"])
    out_dir = policy_path.parent / (Path(find_spec_file(kw["spec"])).stem + ".report")
    write_report(cert, out_dir, env=outcome.product.env)
    if as_json:
        report = {**outcome.summary, "check": cert.summary(), "report": str(out_dir)}
        click.echo(json.dumps(report, sort_keys=True))
    else:
        _print_summary(outcome.summary, False)
        print_certificate(cert, out_dir)
    _judge(outcome, spec.options.threshold, allow_fail)
    sys.exit(exit_code(cert.judgement))
