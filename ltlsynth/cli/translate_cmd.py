"""``ltlsynth translate``: LTL to LDBA / TGBA / NBA, printed as HOA, DOT, JSON or statistics."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from ltlsynth.automata import guards as G
from ltlsynth.automata.dot import picture, to_dot, write_atomic
from ltlsynth.automata.hoa import write_hoa_many
from ltlsynth.automata.translate import translate as translate_formula
from ltlsynth.cli import limit_options
from ltlsynth.errors import ParseError
from ltlsynth.ltl.parser import iter_lines, parse, read_formula_file

if TYPE_CHECKING:
    from ltlsynth.automata.automaton import Automaton
    from ltlsynth.ltl.formula import Formula

_FORMATS = ("hoa", "dot", "svg", "png", "json", "stats")
_STATS_HEADER = "states\tedges\tjumps\tsets\tdeterministic\tlimit_deterministic\ttime_ms\tformula"


def automaton_json(a: Automaton, formula: Formula | None = None) -> dict[str, Any]:
    """A JSON-ready description of ``a``: states, edges (guards in Spot syntax), marks, jumps."""
    return {
        "formula": None if formula is None else str(formula),
        "name": a.name,
        "aps": list(a.aps),
        "states": a.num_states,
        "initial": list(a.initial),
        "acceptance_sets": a.num_sets,
        "state_based": a.state_based,
        "edges": [
            {
                "src": e.src,
                "dst": e.dst,
                "guard": G.guard_to_str(e.guard, a.aps, "spot"),
                "marks": sorted(e.marks),
            }
            for e in a.edges
        ],
        "jumps": [list(j) for j in a.jumps],
        "accepting_part": None if a.accepting_part is None else sorted(a.accepting_part),
        "state_names": None if a.state_names is None else list(a.state_names),
        "deterministic": a.is_deterministic(),
        "limit_deterministic": a.is_limit_deterministic(),
    }


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


@click.command("translate", context_settings={"show_default": True})
@click.argument("formula", required=False)
@click.option(
    "-F",
    "--file",
    "file_",
    metavar="FILE",
    help="Translate every formula of FILE (one per line, '#' comments; '-' is stdin), in order.",
)
@click.option(
    "--type",
    "kind",
    type=click.Choice(["ldba", "tgba", "nba"]),
    default="ldba",
    show_default=True,
    help="ldba: product-ready limit-deterministic; tgba: generalised Büchi; nba: one set.",
)
@click.option(
    "--acc",
    "acceptance",
    type=click.Choice(["transition", "state"]),
    default="transition",
    show_default=True,
    help="Transition-based or state-based acceptance marks.",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(_FORMATS),
    default="hoa",
    show_default=True,
    help="Output: HOA v1 (one stream with -F), DOT, SVG/PNG pictures (need -o), JSON, stats.",
)
@click.option("--no-simplify", is_flag=True, help="Translate the formula as written.")
@click.option("--no-minimise", is_flag=True, help="Skip the minimisation of the automaton.")
@click.option(
    "--max-states",
    type=click.IntRange(min=1),
    default=10_000,
    show_default=True,
    help="Stop with an error past this many states instead of using up memory.",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, writable=True),
    help="Write to this file (atomically) instead of standard output ('-': standard output).",
)
@limit_options(states=False)
def translate(
    formula: str | None,
    file_: str | None,
    kind: str,
    acceptance: str,
    fmt: str,
    no_simplify: bool,
    no_minimise: bool,
    max_states: int,
    output: str | None,
) -> None:
    """Translate the LTL FORMULA (Spot syntax), or every formula of -F FILE, to an automaton.

    Everything is translated before anything is written, so an error (a syntax error with
    file:line:column, or a formula past --max-states) prints one line, exits with status 2,
    and leaves no partial output file.
    """
    if (formula is None) == (file_ is None):
        raise click.UsageError("give either a FORMULA or -F FILE (exactly one)")
    if fmt in ("svg", "png") and output is None:
        raise click.UsageError(
            f"--format {fmt} writes a picture: give -o FILE (or -o - for stdout)"
        )
    if formula is not None:
        formulas = [parse(formula)]
    else:
        assert file_ is not None
        if file_ == "-":
            text, source = sys.stdin.read(), "<stdin>"
        else:
            text, source = read_formula_file(file_), file_
        if text.lstrip().startswith("HOA:"):
            hint = "ltlsynth autfilt" + ("" if file_ == "-" else f" {file_}")
            raise ParseError(
                f"this is an automaton in HOA format, not a formula file: use '{hint}'",
                source=source,
            )
        formulas = [f for _, f in iter_lines(text, source=source)]
    if fmt in ("svg", "png") and len(formulas) != 1:
        raise click.UsageError(f"--format {fmt} draws one automaton, the file has {len(formulas)}")

    results: list[tuple[Formula, Automaton, float]] = []
    for f in formulas:
        start = time.perf_counter()
        aut = translate_formula(
            f,
            kind=kind,  # type: ignore[arg-type]
            acceptance=acceptance,  # type: ignore[arg-type]
            simplify=not no_simplify,
            minimise=not no_minimise,
            max_states=max_states,
        )
        ms = (time.perf_counter() - start) * 1000
        if not aut.name:
            aut = aut.with_(name=str(f))
        results.append((f, aut, ms))

    to_stdout = output is None or output == "-"
    if fmt in ("svg", "png"):
        f, aut, _ = results[0]
        data = picture(
            aut,
            fmt,
            formula=str(f),
            translated=aut.name,
            translated_as="as translated" if no_simplify else "simplified",
        )
    else:
        data = _text(results, fmt, many=file_ is not None, simplified=not no_simplify).encode()
    if to_stdout:
        stream = click.get_binary_stream("stdout")
        stream.write(data)
        stream.flush()
        return

    assert output is not None
    write_atomic(Path(output), data)
    click.echo(f"wrote {output}")


def _text(
    results: list[tuple[Formula, Automaton, float]], fmt: str, many: bool, simplified: bool = True
) -> str:
    if fmt == "hoa":
        return write_hoa_many(a for _, a, _ in results)
    if fmt == "dot":
        how = "simplified" if simplified else "as translated"
        return "".join(
            to_dot(a, formula=str(f), translated=a.name, translated_as=how) for f, a, _ in results
        )
    if fmt == "json":
        objs = [automaton_json(a, f) for f, a, _ in results]
        if many:
            return "".join(json.dumps(o, ensure_ascii=False) + "\n" for o in objs)
        return json.dumps(objs[0], indent=2, ensure_ascii=False) + "\n"
    lines = [_STATS_HEADER]
    for f, a, ms in results:
        lines.append(
            "\t".join(
                [
                    str(a.num_states),
                    str(a.num_edges),
                    str(len(set(a.jumps))),
                    str(a.num_sets),
                    _yes(a.is_deterministic()),
                    _yes(a.is_limit_deterministic()),
                    f"{ms:.2f}",
                    str(f),
                ]
            )
        )
    return "\n".join(lines) + "\n"
