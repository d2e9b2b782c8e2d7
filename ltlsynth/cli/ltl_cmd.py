"""``ltlsynth ltl``: parse, rewrite, classify and print LTL formulas."""

from __future__ import annotations

import sys
from collections.abc import Callable

import click

from ltlsynth.ltl import printer
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.parser import iter_lines, parse, read_formula_file
from ltlsynth.ltl.rewrite import classify as classify_formula
from ltlsynth.ltl.rewrite import nnf as nnf_formula
from ltlsynth.ltl.rewrite import simplify as simplify_formula

_PRINTERS = ("spot", "spin", "latex", "unicode", "lbt")


def _printer(name: str) -> Callable[[Formula], str]:
    return {
        "spot": printer.to_spot,
        "spin": printer.to_spin,
        "latex": printer.to_latex,
        "unicode": printer.to_unicode,
        "lbt": printer.to_lbt,
    }[name]


@click.command("ltl", context_settings={"show_default": True})
@click.argument("formulas", nargs=-1)
@click.option(
    "-F",
    "--file",
    "files",
    multiple=True,
    metavar="FILE",
    help="Read formulas from FILE, one per line ('#' comments, blank lines skipped; '-' is stdin).",
)
@click.option("--nnf", is_flag=True, help="Push negations to the atoms (negation normal form).")
@click.option("--simplify", is_flag=True, help="Apply the language-preserving simplifier.")
@click.option(
    "--to",
    "syntax",
    type=click.Choice(_PRINTERS),
    default="spot",
    show_default=True,
    help="Output syntax.",
)
@click.option(
    "--classify",
    is_flag=True,
    help="Append 'class: ' the hierarchy class and 'properties: ' the syntactic fragments "
    "(tab-separated, each named).",
)
def ltl(
    formulas: tuple[str, ...],
    files: tuple[str, ...],
    nnf: bool,
    simplify: bool,
    syntax: str,
    classify: bool,
) -> None:
    """Parse LTL FORMULAS (Spot syntax) and print them, one output line per formula.

    With --simplify and --nnf both, the formula is simplified first, then put in NNF.
    Every input is parsed before anything is printed, so a syntax error prints nothing but
    the error (file:line:column and a caret) and exits with status 2.
    """
    if not formulas and not files:
        raise click.UsageError("give at least one FORMULA or -F FILE")
    parsed: list[Formula] = [parse(text) for text in formulas]
    for path in files:
        if path == "-":
            text, source = sys.stdin.read(), "<stdin>"
        else:
            text, source = read_formula_file(path), path
        parsed.extend(f for _, f in iter_lines(text, source=source))

    show = _printer(syntax)
    lines = []
    for f in parsed:
        if simplify:
            f = simplify_formula(f)
        if nnf:
            f = nnf_formula(f)
        line = show(f)
        if classify:
            c = classify_formula(f)
            line = f"{line}\tclass: {c.hierarchy}\tproperties: {str(c) or '-'}"
        lines.append(line)
    for line in lines:
        click.echo(line)
