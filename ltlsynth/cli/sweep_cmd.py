"""``ltlsynth sweep SPEC...``: a grid of syntheses (and checks) on one machine or on Ray.

The grid is SPEC × ``--seeds`` × ``--algo`` × every combination of the ``--set`` values
(:mod:`ltlsynth.sweep`); each job trains one policy (and with ``--check`` certifies
it).  Results go to ``-o DIR``: ``jobs/KEY.json`` per finished job (written atomically;
a sweep run again skips them, so a killed sweep resumes), ``policies/``, and the table as
``table.md``, ``table.csv``, ``table.json`` with a plot ``sweep.png``; the Markdown table
is printed.  Exit status: 0 every job finished, 1 some job failed (each is printed with
its inputs; run the sweep again to retry them), 2 bad input.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from ltlsynth._io import probe_folder
from ltlsynth.progress import ProgressBar
from ltlsynth.scale.options import executor_from, executor_options
from ltlsynth.sweep import (
    Grid,
    SweepError,
    markdown_table,
    parse_seeds,
    parse_settings,
    run_sweep,
    write_tables,
)

__all__ = ["sweep"]


@click.command()
@click.argument("specs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "--seeds",
    default=None,
    metavar="A..B",
    help="Seeds: A..B (inclusive), A, or A,B,C (each overrides the spec's seed) [default: 0].",
)
@click.option(
    "--algo",
    "algos",
    default="lcnfq",
    show_default=True,
    metavar="LIST",
    help="Algorithms, comma-separated, of lcnfq, vq, fvi (a job fails clearly when the "
    "installed pipeline lacks one).",
)
@click.option(
    "--set",
    "settings",
    multiple=True,
    metavar="KEY=V1,V2",
    help="A learner setting (a field of LcnfqConfig, or of a baseline's config) and its "
    "values; repeat for a grid.",
)
@click.option(
    "-o",
    "--output",
    default="sweep",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Folder of the results (jobs/, policies/, table.*, sweep.png).",
)
@click.option(
    "--check", "do_check", is_flag=True, help="Also certify each policy (ltlsynth check)."
)
@click.option(
    "--runs",
    type=click.IntRange(min=1),
    default=None,
    help="Runs of each check [default: the spec's].",
)
@click.option("-q", "--quiet", is_flag=True, help="No progress lines.")
@executor_options
def sweep(
    specs: tuple[str, ...],
    seeds: str | None,
    algos: str,
    settings: tuple[str, ...],
    output: str,
    do_check: bool,
    runs: int | None,
    quiet: bool,
    workers: int | None,
    use_ray: bool,
    ray_address: str | None,
) -> None:
    """Train (and check) a grid of policies: SPEC... × seeds × algorithms × settings."""
    if runs is not None and not do_check:
        raise SweepError("--runs is the number of runs of each check: give --check too")
    grid = Grid(
        specs=specs,
        seeds=parse_seeds(seeds) if seeds is not None else (0,),
        algos=tuple(dict.fromkeys(a.strip() for a in algos.split(",") if a.strip())),
        settings=parse_settings(settings),
        check=do_check,
        runs=runs,
    )
    n = len(grid.inputs())  # every bad input is reported before anything starts
    if Path(output).exists() and not Path(output).is_dir():
        raise SweepError(f"{output}: not a folder (-o names the folder of the results)")
    probe_folder(Path(output))

    bar = ProgressBar("sweep", total=n, unit="jobs", enabled=not quiet)

    def progress(done: int, total: int | None, out: Any) -> None:
        bar.update(done, total)
        if quiet:
            return
        what = "done" if out.ok else f"FAILED: {out.error.one_line()}"
        bar.line(f"[{done}/{total}] {out.job.describe()} {what} ({out.seconds:.1f} s)")

    with executor_from(workers, use_ray, ray_address) as executor, bar:
        rep = run_sweep(grid, output, executor, progress=progress)
    write_tables(rep.records, output)
    click.echo(markdown_table(rep.records), nl=False)
    click.echo(
        f"{n} jobs: {rep.cached} already finished, {rep.ran} run now, {len(rep.failed)} "
        f"failed; results in {output}"
    )
    for f in rep.failed:
        i = f["inputs"]
        shown = ", ".join(
            [f"spec={i['spec_name']}", f"algo={i['algo']}", f"seed={i['seed']}"]
            + [f"{k}={v}" for k, v in i["set"].items()]
        )
        click.echo(f"ltlsynth: job failed ({shown}): {f['error']}", err=True)
    sys.exit(1 if rep.failed else 0)
