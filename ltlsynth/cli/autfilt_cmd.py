"""``ltlsynth autfilt``: read HOA automata, transform, filter and print them (after Spot's autfilt).

Input: HOA files (each may hold several automata, one after the other), ``-`` or nothing for
standard input.  Each automaton goes through the transformations in a fixed order —
``--type``, ``--acc``, ``--complete``, ``--minimise`` — then through the filters
(``--is-empty``, ``--equivalent-to``, ``--included-in``; all must hold), and the automata
that pass are printed.  As with Spot's autfilt (and grep), the exit status is 0 when some
automaton was printed and 1 when every automaton was filtered out; a bad input is one line on
stderr and status 2.

Language comparisons are ltlsynth's own (:mod:`ltlsynth.automata.language`); where those
can only sample (a nondeterministic automaton on the right-hand side), Spot's exact
complementation decides instead when its Python bindings are installed, and a note on stderr
says when a result rests on sampling.
"""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import click

from ltlsynth import crosscheck as cc
from ltlsynth.automata import compare as Cmp
from ltlsynth.automata import language as La
from ltlsynth.automata import ldba as L
from ltlsynth.automata import minimise as Mn
from ltlsynth.automata import transform as T
from ltlsynth.automata.automaton import Automaton as _Automaton
from ltlsynth.automata.dot import render, to_dot, write_atomic
from ltlsynth.automata.hoa import MAX_HOA_CHARS, read_hoa_many, write_hoa_many
from ltlsynth.automata.language import is_empty
from ltlsynth.automata.ldba import empty_ldba
from ltlsynth.cli.translate_cmd import automaton_json
from ltlsynth.errors import AutomatonError, ParseError, ToolError
from ltlsynth.ltl.parser import parse

if TYPE_CHECKING:
    from ltlsynth.automata.automaton import Automaton
    from ltlsynth.automata.language import LanguageCheck
    from ltlsynth.ltl.formula import Formula

_FORMATS = ("hoa", "dot", "svg", "png", "json")

#: ``--stats`` sequences and what they print.
STATS_HELP = {
    "%s": "states",
    "%e": "letter edges",
    "%j": "jumps",
    "%a": "acceptance sets",
    "%p": "atomic propositions",
    "%d": "deterministic (1/0)",
    "%l": "limit-deterministic by its partition (1/0)",
    "%r": "product-ready LDBA (1/0)",
    "%c": "complete (1/0)",
    "%E": "empty language (1/0)",
    "%n": "name",
    "%%": "a percent sign",
}
_STATS = re.compile(r"%.")


def _stats_line(fmt: str, a: Automaton) -> str:
    def one(m: re.Match[str]) -> str:
        code = m.group(0)
        values = {
            "%s": lambda: a.num_states,
            "%e": lambda: a.num_edges,
            "%j": lambda: len(set(a.jumps)),
            "%a": lambda: a.num_sets,
            "%p": lambda: a.num_aps,
            "%d": lambda: int(a.is_deterministic()),
            "%l": lambda: int(a.accepting_part is not None and a.is_limit_deterministic()),
            "%r": lambda: int(a.accepting_part is not None and a.is_product_ready()),
            "%c": lambda: int(a.is_complete()),
            "%E": lambda: int(is_empty(a)),
            "%n": lambda: a.name,
            "%%": lambda: "%",
        }
        if code not in values:
            raise AutomatonError(
                f"--stats: unknown sequence {code!r} (known: {' '.join(STATS_HELP)})"
            )
        return str(values[code]())

    return _STATS.sub(one, fmt)


def _read_inputs(files: tuple[str, ...]) -> list[Automaton]:
    out: list[Automaton] = []
    for name in files or ("-",):
        if name == "-":
            text, source = sys.stdin.read(MAX_HOA_CHARS + 1), "<stdin>"
        else:
            try:
                if Path(name).stat().st_size > 4 * MAX_HOA_CHARS:  # refused unread
                    raise ParseError(
                        f"file larger than the {MAX_HOA_CHARS} characters a HOA text may have",
                        source=name,
                    )
                text = Path(name).read_text(encoding="utf-8")
            except OSError as exc:
                raise ParseError(f"cannot read file: {exc.strerror or exc}", source=name) from None
            except UnicodeDecodeError:
                raise ParseError("file is not valid UTF-8", source=name) from None
            source = name
        out.extend(read_hoa_many(text, source=source))
    return out


def _target(arg: str) -> Automaton | Formula:
    """An existing file is read as HOA (exactly one automaton); anything else as a formula."""
    if os.path.isfile(arg):
        autos = _read_inputs((arg,))
        if len(autos) != 1:
            raise ParseError(f"holds {len(autos)} automata, the comparison needs one", source=arg)
        return autos[0]
    if arg.lstrip().startswith("HOA:"):
        return read_hoa_many(arg, source="<argument>")[0]
    return parse(arg, source="<argument>")


def _to_ldba(a: Automaton) -> Automaton:
    """A product-ready LDBA of ``a``'s language (``a`` itself when it already is one)."""
    if a.accepting_part is not None and a.is_product_ready():
        return a
    if a.is_deterministic():
        return a.with_(accepting_part=frozenset(range(a.num_states)))
    t = Mn.trim(T.eliminate_jumps(a))
    if t.num_states == 0:
        return L.empty_ldba(a.aps)
    if t.num_sets == 0:
        return L.subset_automaton(t, what=a.name or "the automaton")
    return L.semi_determinise(t, what=a.name or "the automaton")


def _transform(
    a: Automaton, kind: str | None, acc: str | None, complete: bool, minimise: bool
) -> Automaton:
    if kind == "ldba":
        a = _to_ldba(a)
    elif kind == "tgba":
        a = T.eliminate_jumps(a)
    elif kind == "nba":
        a = T.degeneralise(T.at_least_one_set(T.eliminate_jumps(a)))
    if acc == "state" and not a.state_based:
        a = T.to_state_based(T.at_least_one_set(a))
    elif acc == "transition" and a.state_based:
        a = a.with_(state_based=False)
    if complete:
        a = La.complete(a)
    if minimise:
        state_based = a.state_based
        a = Mn.minimise(a)
        if state_based and not a.state_based:  # keep what --acc state asked for
            a = T.to_state_based(a)
    if a.num_states == 0 and a.accepting_part is not None:
        a = empty_ldba(a.aps).with_(state_based=a.state_based, name=a.name)
    return a


def _exact_with_spot(a: Automaton, target: Automaton | Formula, both: bool) -> str | None:
    """Decide what a sampled check left open with Spot, if its bindings are installed.

    Returns ``None`` when the languages agree (equal with ``both``, else ``L(a) ⊆ L(target)``),
    a message with a separating lasso when they do not, or ``"unknown"`` without Spot.
    """
    try:
        if isinstance(target, _Automaton):
            w = cc.spot_difference(a, target)
            if w is not None:
                return f"the automaton accepts {cc.format_word(w)}, the other one rejects it"
            if both and (w := cc.spot_difference(target, a)) is not None:
                return f"the automaton rejects {cc.format_word(w)}, the other one accepts it"
            return None
        res = cc.compare_with_spot(a, target)
    except ToolError:
        return "unknown"
    if res.too_big is not None:
        return f"the automaton accepts {cc.format_word(res.too_big)}, which violates {target}"
    if both and res.too_small is not None:
        return f"{cc.format_word(res.too_small)} satisfies {target}, the automaton rejects it"
    return None


def _describe(check: LanguageCheck) -> str:
    cex = check.counterexample
    assert cex is not None
    note = "" if cex.exact else " (found by sampling)"
    return cex.message + note


def _picture(a: Automaton, fmt: str) -> bytes:
    with tempfile.TemporaryDirectory(prefix="ltlsynth-autfilt-") as tmp:
        path = Path(tmp) / f"automaton.{fmt}"
        render(a, path, fmt)
        return path.read_bytes()


def _output(data: bytes, output: str | None) -> None:
    if output is None or output == "-":
        sys.stdout.flush()
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return

    write_atomic(Path(output), data)


@click.command(
    "autfilt",
    context_settings={"show_default": True},
    epilog="--stats sequences: " + ", ".join(f"{k} {v}" for k, v in STATS_HELP.items()) + ".",
)
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False, allow_dash=True))
@click.option(
    "--type",
    "kind",
    type=click.Choice(["ldba", "nba", "tgba"]),
    default=None,
    help="Convert: ldba (product-ready, by semi-determinisation when needed), tgba "
    "(jumps replaced by edges), nba (also one acceptance set).  Default: keep.",
)
@click.option(
    "--acc",
    type=click.Choice(["state", "transition"]),
    default=None,
    help="Make the acceptance state-based, or mark it transition-based.  Default: keep.",
)
@click.option("--complete", is_flag=True, help="Add a rejecting sink where letters are missing.")
@click.option("--minimise", is_flag=True, help="Trim and merge bisimilar states.")
@click.option("--is-empty", is_flag=True, help="Keep only automata with an empty language.")
@click.option(
    "--equivalent-to",
    metavar="FILE|FORMULA",
    help="Keep only automata with the language of this HOA file or LTL formula.",
)
@click.option(
    "--included-in",
    metavar="FILE|FORMULA",
    help="Keep only automata whose language is included in this one; for the others print "
    "a counterexample lasso on stderr.",
)
@click.option(
    "--stats",
    "stats",
    metavar="FORMAT",
    help="Print one line per automaton kept, with %-sequences (see below), instead of it.",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(_FORMATS),
    default="hoa",
    help="Output: HOA v1 (a stream), DOT, SVG/PNG (one automaton; -o FILE or -o -), JSON "
    "(one object per line).",
)
@click.option(
    "-o",
    "--output",
    metavar="FILE",
    default=None,
    help="Write to FILE (atomically); '-' is standard output.  [default: standard output]",
)
def autfilt(
    files: tuple[str, ...],
    kind: str | None,
    acc: str | None,
    complete: bool,
    minimise: bool,
    is_empty: bool,
    equivalent_to: str | None,
    included_in: str | None,
    stats: str | None,
    fmt: str,
    output: str | None,
) -> None:
    """Read HOA automata from FILES (or standard input), transform and filter them, print them.

    Everything is read and checked before anything is written: an error prints one line,
    exits with status 2 and leaves no partial output.
    """
    if fmt in ("svg", "png") and output is None:
        raise click.UsageError(
            f"--format {fmt} writes a picture: give -o FILE (or -o - for stdout)"
        )
    autos = _read_inputs(files)
    eq_target = None if equivalent_to is None else _target(equivalent_to)
    inc_target = None if included_in is None else _target(included_in)

    kept: list[Automaton] = []
    notes: list[str] = []
    for i, a in enumerate(autos, start=1):
        a = _transform(a, kind, acc, complete, minimise)
        label = f"automaton {i}" + (f" ({a.name})" if a.name else "")
        if is_empty and not La.is_empty(a):
            continue
        if eq_target is not None:
            res = Cmp.check_language(a, eq_target)
            if res.counterexample is not None:
                notes.append(f"{label}: not equivalent: {_describe(res)}")
                continue
            if not res.exact:
                why = _exact_with_spot(a, eq_target, both=True)
                if why == "unknown":
                    notes.append(f"{label}: equivalence only sampled ({res.method})")
                elif why is not None:
                    notes.append(f"{label}: not equivalent (decided by Spot): {why}")
                    continue
        if inc_target is not None:
            res = Cmp.check_inclusion(a, inc_target)
            if res.counterexample is not None:
                notes.append(f"{label}: not included: {_describe(res)}")
                continue
            if not res.exact:
                why = _exact_with_spot(a, inc_target, both=False)
                if why == "unknown":
                    notes.append(f"{label}: inclusion only sampled ({res.method})")
                elif why is not None:
                    notes.append(f"{label}: not included (decided by Spot): {why}")
                    continue
        kept.append(a)

    if stats is not None:
        data = "".join(_stats_line(stats, a) + "\n" for a in kept).encode()
    elif fmt in ("svg", "png"):
        if len(kept) > 1:
            raise click.UsageError(f"--format {fmt} draws one automaton, {len(kept)} are left")
        data = _picture(kept[0], fmt) if kept else b""
    elif fmt == "hoa":
        data = write_hoa_many(kept).encode()
    elif fmt == "dot":
        data = "".join(to_dot(a) for a in kept).encode()
    else:
        lines = (json.dumps(automaton_json(a), ensure_ascii=False) + "\n" for a in kept)
        data = "".join(lines).encode()
    for line in notes:
        click.echo(f"ltlsynth autfilt: {line}", err=True)
    if not kept:
        sys.exit(1)
    _output(data, output)
