"""``ltlsynth crosscheck``: cross-check LTL translators, ltlcross-style.

Exit status: 0 when no problem was found, 1 when some check failed (including a tool that
crashed or printed something unreadable, and, with ``--fail-on-timeout``, one that timed out),
2 for usage or input errors.
"""

from __future__ import annotations

import sys

import click

from ltlsynth import crosscheck as cc
from ltlsynth.cli import limit_options
from ltlsynth.errors import ToolError
from ltlsynth.ltl.parser import parse, parse_file


@click.command("crosscheck", context_settings={"show_default": True})
@click.option(
    "-F",
    "--formulas",
    "files",
    multiple=True,
    type=click.Path(dir_okay=False),
    help="A file of formulas, one per line (# comments).  Repeatable.",
)
@click.option("-f", "--formula", "texts", multiple=True, help="One formula.  Repeatable.")
@click.option(
    "-t",
    "--tool",
    "tools",
    multiple=True,
    metavar="NAME=COMMAND",
    help="A translator: NAME=COMMAND with ltlcross's %f %s %l %F %S %L %O (%[WM]s rewrites "
    "W and M away), the shorthands 'spin' and 'lbt', or the built-ins ltlsynth:ldba|tgba|nba "
    "and spot, spot:ba (Spot's Python bindings, in-process).  "
    "Repeatable.",
)
@click.option(
    "--lassos",
    default=20,
    show_default=True,
    type=click.IntRange(0),
    help="Random lasso words per formula.",
)
@click.option(
    "--state-spaces",
    default=1,
    show_default=True,
    type=click.IntRange(0),
    help="Random state spaces per formula.",
)
@click.option(
    "--states",
    default=50,
    show_default=True,
    type=click.IntRange(1),
    help="States of each random state space.",
)
@click.option(
    "--density",
    default=0.1,
    show_default=True,
    type=click.FloatRange(0.0, 1.0),
    help="Edge probability in the state spaces.",
)
@click.option(
    "--grind", is_flag=True, help="Shrink each failing formula to a smallest failing mutation."
)
@click.option(
    "--csv", "csv_path", type=click.Path(dir_okay=False), help="Write per-translation rows as CSV."
)
@click.option(
    "--json", "json_path", type=click.Path(dir_okay=False), help="Write rows and failures as JSON."
)
@click.option(
    "--timeout",
    default=30.0,
    show_default=True,
    type=click.FloatRange(min=0.0, min_open=True),
    help="Seconds allowed per tool run.",
)
@click.option(
    "--fail-on-timeout",
    is_flag=True,
    help="Count a tool's timeout as a failure (by default, as in ltlcross, it is reported "
    "and the translation left out of the checks).",
)
@click.option(
    "--seed",
    default=0,
    show_default=True,
    type=int,
    help="Seed of the random words and state spaces.",
)
@click.option("-q", "--quiet", is_flag=True, help="Do not print each formula as it is checked.")
@limit_options(timeout=False)  # --timeout above is the tools'; translations keep theirs
def crosscheck(
    files: tuple[str, ...],
    texts: tuple[str, ...],
    tools: tuple[str, ...],
    lassos: int,
    state_spaces: int,
    states: int,
    density: float,
    grind: bool,
    csv_path: str | None,
    json_path: str | None,
    timeout: float,
    fail_on_timeout: bool,
    seed: int,
    quiet: bool,
) -> None:
    """Translate each formula and its negation with every tool and cross-check the automata.

    Checks: P_i*N_j empty for all tools i, j; agreement with ltlsynth's semantics on random
    lasso words; ltlcross's cross-comparison and consistency checks on random state spaces.
    """
    if not tools:
        raise click.UsageError("give at least one --tool")
    if not files and not texts:
        raise click.UsageError("give formulas with -f FORMULA or -F FILE")
    formulas = [parse(t, source="-f") for t in texts]
    for path in files:
        formulas.extend(parse_file(path))
    tool_list = [cc.Tool.parse(s) for s in tools]
    names = [t.name for t in tool_list]
    if len(set(names)) != len(names):
        raise ToolError("two tools have the same name; name them with NAME=COMMAND")

    def progress(text: str) -> None:
        if not quiet:
            click.echo(f"checking {text}", err=True)

    result = cc.crosscheck(
        formulas,
        tool_list,
        lassos=lassos,
        state_spaces=state_spaces,
        state_space_size=states,
        density=density,
        timeout=timeout,
        seed=seed,
        do_grind=grind,
        fail_on_timeout=fail_on_timeout,
        progress=progress,
    )
    for failure in result.failures:
        click.echo(failure.describe())
    if result.failures:
        click.echo()
    for original, small in result.ground:
        click.echo(f"grind: smallest failing mutation of {original} is {small}")
    if result.ground:
        click.echo()
    click.echo(cc.summary_table(result))
    try:
        if csv_path:
            cc.write_csv(result, csv_path)
        if json_path:
            cc.write_json(result, json_path)
    except OSError as exc:
        raise ToolError(f"cannot write results: {exc}") from None
    sys.exit(0 if result.ok else 1)


__all__ = ["crosscheck"]
