"""``ltlsynth check POLICY`` and ``ltlsynth report CERTIFICATE``: certify a policy, render it.

``check`` simulates the policy on the product its file describes, judges every run by the
formula (the H-bounded property, and the infinite-trace property three-valued), bounds the
probabilities with the chosen method and prints the verdict sentence; ``-o DIR`` writes
``certificate.json``, ``report.html``, ``report.md`` and the pictures, ``--json`` prints the
certificate.  Unset options come from the spec inside the policy file.

Exit status: **0** PASS, or no threshold θ (the figures stand alone); **3** FAIL (the upper
bound is below θ, or the SPRT rejected); **4** INCONCLUSIVE (θ lies inside the interval);
**2** bad input (a policy file that is not ours, truncated or holding a pickled object, a bad
option, an environment that would import code) — one line on stderr and nothing written.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import click

from ltlsynth.check.certificate import (
    Certificate,
    choose_headline,
    headline_sentence,
    reading_leads,
)
from ltlsynth.check.run import check_policy
from ltlsynth.cli import trust_env_option
from ltlsynth.errors import CheckError
from ltlsynth.progress import ProgressBar
from ltlsynth.report.render import check_report_folder, write_report
from ltlsynth.scale.options import executor_from, executor_options

__all__ = ["EXIT_FAIL", "EXIT_INCONCLUSIVE", "check", "exit_code", "report"]

EXIT_FAIL = 3
EXIT_INCONCLUSIVE = 4

_FROM_SPEC = "the spec's"


def exit_code(judgement: str | None) -> int:
    """The exit status of a judgement (module docstring)."""
    return {"FAIL": EXIT_FAIL, "INCONCLUSIVE": EXIT_INCONCLUSIVE}.get(judgement or "", 0)


def parse_sound_budget(text: str | None) -> tuple[int | None, float | None]:
    """``--sound-budget CELLS[,SECONDS]`` (e.g. ``20000,60``) as ``(cells, seconds)``."""
    if text is None:
        return None, None
    parts = [p.strip() for p in str(text).split(",")]
    try:
        if len(parts) > 2 or not parts[0]:
            raise ValueError
        cells = int(parts[0])
        seconds = float(parts[1].rstrip("s")) if len(parts) == 2 and parts[1] else None
    except ValueError:
        raise CheckError(
            f"--sound-budget must be CELLS or CELLS,SECONDS (e.g. 20000,60), not {text!r}"
        ) from None
    if cells < 1 or cells > 2_000_000 or (seconds is not None and not 0 < seconds <= 86_400):
        raise CheckError("--sound-budget: cells in 1..2000000 and seconds in (0, 86400]")
    return cells, seconds


def sound_options(f: Any) -> Any:
    """``--sound/--no-sound``, ``--sound-budget``, ``--sound-gap`` (check and run)."""
    f = click.option(
        "--sound-gap",
        type=click.FloatRange(min=0, max=1),
        default=None,
        show_default="0.01",
        help="Refine the sound abstraction until its bounds on P(φ) are this close.",
    )(f)
    f = click.option(
        "--sound-budget",
        default=None,
        show_default="20000,60",
        help="Budget of the sound abstraction: CELLS[,SECONDS].",
    )(f)
    return click.option(
        "--sound/--no-sound",
        default=True,
        show_default=True,
        help="Compute the sound bound on P(φ) (interval abstraction) where the env supports it.",
    )(f)


def print_certificate(cert: Any, out_dir: Path | None) -> None:
    """The human summary of a certificate on stdout.

    The headline leads (:func:`~ltlsynth.check.certificate.choose_headline`): the sound
    figure on P(φ) where it says something (L > 0 or U < 1), then the Monte Carlo bound from
    bad prefixes, then the H-bounded figure, each named for what it is; where the sound
    figure is [0, 1] or missing, the H-bounded figure leads (or the reading, where the
    H-bounded figure is constant by construction) and the sound line follows it.
    """
    reading = None
    if cert.reading is not None:
        reading = (
            f"reading {cert.reading}: {cert.reading_satisfied}/{cert.runs} runs "
            f"[{cert.reading_lower:.4f}, {cert.reading_upper:.4f}]. {cert.reading_note}"
        )
    bad_prefix = (
        f"Monte Carlo, bad prefixes: P(φ) ≤ {cert.infinite_upper:.4f} with confidence "
        f"{cert.confidence:g} ({cert.violated} of {cert.runs} runs show a bad prefix within "
        f"{cert.horizon} steps)"
    )
    lead = choose_headline(cert)["headline"]
    if lead == "reading":
        click.echo(cert.sentence)
        click.echo(reading)
        click.echo(headline_sentence(cert))
        click.echo(bad_prefix)
    elif lead == "bounded":  # the sound figure says nothing here ([0, 1], or none): after
        click.echo(f"H-bounded (the first {cert.horizon} steps only): {cert.sentence}")
        click.echo(headline_sentence(cert))
        click.echo(bad_prefix)
    else:
        click.echo(headline_sentence(cert))
        click.echo(bad_prefix)
        if reading_leads(cert):
            click.echo(f"Reading (the H-bounded figure is constant): {cert.sentence}")
        else:
            click.echo(f"H-bounded (the first {cert.horizon} steps only): {cert.sentence}")
        if reading is not None:
            click.echo(reading)
    click.echo(
        f"H-bounded: {cert.bounded_satisfied}/{cert.runs} runs satisfy φ within "
        f"{cert.horizon} steps (estimate {cert.estimate:.4f}, {cert.confidence:g} "
        f"{cert.method_name} [{cert.lower:.4f}, {cert.upper:.4f}], stopped by {cert.stopped})"
        + (
            "  (the same on every word the map allows: not the headline)"
            if cert.bounded_constant
            else ""
        )
    )
    click.echo(
        f"infinite-trace: {cert.satisfied} satisfied, {cert.violated} violated, "
        f"{cert.undetermined} undetermined -> P(φ) in [{cert.infinite_lower:.4f}, "
        f"{cert.infinite_upper:.4f}]"
        + ("  (no finite run can show φ satisfied)" if cert.no_good_prefix else "")
    )
    if cert.value:
        v = cert.value
        click.echo(
            f"value: U^Pol(s0) = {v['estimate']:.4f} [{v['lower']:.4f}, {v['upper']:.4f}], "
            f"nets predict {v['predicted_mean']:.4f}"
        )
    if cert.abstraction and cert.abstraction.get("sentence"):
        click.echo(f"abstraction: {cert.abstraction['sentence']}")
    if cert.judgement is not None:
        click.echo(f"judgement: {cert.judgement} (θ = {cert.threshold:g})")
    if out_dir is not None:
        click.echo(f"report: {out_dir / 'report.html'}")


@click.command()
@click.argument("policy", type=click.Path(dir_okay=False))
@click.option(
    "--runs",
    type=click.IntRange(min=1, max=10**9),
    default=None,
    show_default=_FROM_SPEC,
    help="Monte Carlo runs (a fixed number, at most 10^9; excludes --epsilon).",
)
@click.option(
    "--epsilon",
    type=click.FloatRange(min=0, max=0.5, min_open=True),
    default=None,
    help="Half-width ±E instead of a number of runs: Okamoto's size for the fixed methods, "
    "stop at ±E for the confidence sequence.",
)
@click.option(
    "--confidence",
    type=click.FloatRange(min=0, max=1, min_open=True, max_open=True),
    default=None,
    show_default=_FROM_SPEC,
    help="Confidence 1-δ of the bounds.",
)
@click.option(
    "--method",
    type=click.Choice(["cp", "wilson", "hoeffding", "bayes", "sprt", "cs"]),
    default="cp",
    show_default=True,
    help="Clopper-Pearson, Wilson, Okamoto-Hoeffding, Jeffreys (Bayesian), Wald's SPRT, "
    "or the betting confidence sequence.",
)
@click.option(
    "--threshold",
    type=click.FloatRange(min=0, max=1),
    default=None,
    show_default=_FROM_SPEC,
    help="θ for the judgement P(φ within H) ≥ θ.",
)
@click.option(
    "--horizon",
    type=click.IntRange(min=1),
    default=None,
    show_default=_FROM_SPEC,
    help="Steps H of a run.",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0, max=2**63 - 1),
    default=None,
    show_default=_FROM_SPEC,
    help="Seed of the checker's own stream.",
)
@click.option(
    "--abstraction",
    "cell",
    type=click.FloatRange(min=0, min_open=True),
    default=None,
    help="Also check a grid abstraction with cells of this side (exact LP figures).",
)
@click.option(
    "--abstraction-samples",
    "cell_samples",
    type=click.IntRange(min=1, max=100_000),
    default=None,
    show_default="64",
    help="With --abstraction: points drawn per cell and action to estimate its transitions.",
)
@click.option(
    "--indifference",
    type=click.FloatRange(min=0, max=0.5, min_open=True, max_open=True),
    default=0.01,
    show_default=True,
    help="The SPRT's indifference δ around θ.",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False),
    default=None,
    help="Write certificate.json, report.html, report.md and pictures into this folder.",
)
@click.option("--force", is_flag=True, help="Replace a report already in the -o folder.")
@click.option("--json", "as_json", is_flag=True, help="Print the certificate as JSON on stdout.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
@sound_options
@executor_options
@trust_env_option
def check(
    policy: str,
    runs: int | None,
    epsilon: float | None,
    confidence: float | None,
    method: str,
    threshold: float | None,
    horizon: int | None,
    seed: int | None,
    cell: float | None,
    cell_samples: int | None,
    indifference: float,
    output: str | None,
    force: bool,
    as_json: bool,
    quiet: bool,
    sound: bool,
    sound_budget: str | None,
    sound_gap: float | None,
    workers: int | None,
    use_ray: bool,
    ray_address: str | None,
) -> None:
    """Certify POLICY: the probability that its runs satisfy the spec's formula.

    Exit status: 0 PASS or no threshold, 3 FAIL, 4 INCONCLUSIVE, 2 bad input.
    """
    if runs is not None and epsilon is not None:
        raise CheckError("--runs and --epsilon are alternatives: give one of them")
    if method == "sprt" and epsilon is not None:
        raise CheckError("--epsilon has no meaning for the SPRT (it stops when it decides)")
    if cell_samples is not None and cell is None:
        raise CheckError("--abstraction-samples needs --abstraction (the cell side)")
    extra: dict[str, Any] = {} if cell_samples is None else {"abstraction_samples": cell_samples}
    sound_cells, sound_seconds = parse_sound_budget(sound_budget)
    if output is not None:  # before any work: a bad -o must not cost the simulation
        check_report_folder(output, force=force)
    with (
        executor_from(workers, use_ray, ray_address) as executor,
        ProgressBar("check", unit="runs", enabled=not quiet and not as_json) as progress,
    ):
        cert = check_policy(
            policy,
            runs=runs,
            epsilon=epsilon,
            confidence=confidence,
            method=method,
            threshold=threshold,
            horizon=horizon,
            seed=seed,
            abstraction=cell,
            progress=progress,
            indifference=indifference,
            executor=executor,
            sound=sound,
            sound_cells=sound_cells,
            sound_seconds=sound_seconds,
            sound_gap=sound_gap,
            on_warning=lambda m: click.echo(f"ltlsynth: warning: {m}", err=True),
            **extra,
        )
    out_dir = None
    if output is not None:
        out_dir = Path(output)
        write_report(cert, out_dir)
    if as_json:
        click.echo(cert.to_json(indent=None), nl=False)
    else:
        print_certificate(cert, out_dir)
    sys.exit(exit_code(cert.judgement))


@click.command()
@click.argument("certificate", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False),
    required=True,
    help="Folder for report.html, report.md, the pictures and a copy of the certificate.",
)
@click.option("--force", is_flag=True, help="Replace a report already in the -o folder.")
@click.option("--json", "as_json", is_flag=True, help="Print the certificate's headline as JSON.")
def report(certificate: str, output: str, force: bool, as_json: bool) -> None:
    """Render CERTIFICATE (the certificate.json of ltlsynth check) into a report again.

    The certificate is verified first: its digest, and every figure it shows recomputed from
    its counts (docs/checking.md, "Trusting a certificate").
    """
    check_report_folder(output, force=force)
    cert = Certificate.load(certificate)
    write_report(cert, output)
    if as_json:
        click.echo(json.dumps(cert.summary(), sort_keys=True))
    else:
        click.echo(f"report: {Path(output) / 'report.html'}")
