"""Translators under test: tool specifications, ltlcross's ``%`` sequences, running them.

A tool is a shell command with ltlcross's ``%`` sequences (see :func:`expand_command`) or an
in-process callable; a tool that times out, crashes or prints something unreadable is a
per-tool failure (:class:`ToolRun`), never an exception.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass, field

from ltlsynth.automata import hoa
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.lbt import looks_like_lbtt, read_lbtt
from ltlsynth.automata.neverclaim import looks_like_never_claim, read_never_claim
from ltlsynth.automata.translate import translate
from ltlsynth.crosscheck.spot import SPOT_KINDS, _import_spot, spot_translate
from ltlsynth.errors import LtlsynthError, ParseError, ToolError
from ltlsynth.ltl import printer
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Binary,
    Equiv,
    F,
    Formula,
    Implies,
    M,
    Not,
    Or,
    R,
    U,
    Unary,
    W,
    Xor,
    _NAry,
)
from ltlsynth.ltl.formula import G as Glob


# ===================================================================== automaton input
def read_automaton(text: str, source: str = "<output>") -> Automaton:
    """Read an automaton printed as HOA, a Spin never claim or in LBTT's format.

    The format is recognised from the first token: ``HOA:``, ``never``, or LBTT's two-number
    header.  Raises :class:`ParseError` for anything else.
    """
    body = text.lstrip()
    if body.startswith("HOA:"):
        return hoa.read_hoa(text, source=source)
    if looks_like_never_claim(body):
        return read_never_claim(text, source)
    if looks_like_lbtt(body):
        return read_lbtt(text, source)
    first = body.splitlines()[0][:40] if body else "empty output"
    raise ParseError(
        f"not an automaton in HOA, never-claim or LBTT format: {first!r}", source=source
    )


# ===================================================================== formula rewriting
def remove_operators(f: Formula, ops: str) -> Formula:
    """Rewrite away the operators named in ``ops`` (ltlcross's ``%[...]`` letters).

    Letters: ``W`` ``M`` ``R`` (release), ``e`` (<->), ``i`` (->), ``^`` (xor), ``F``, ``G``.
    The rewrites are the textbook equivalences, e.g. ``a W b = (a U b) | G a`` and
    ``a M b = b U (a & b)``; a rewritten ``G`` uses ``R`` unless ``R`` is removed too.
    """
    bad = set(ops) - set("WMReiFG^")
    if bad:
        raise ToolError(f"cannot rewrite away operators {''.join(sorted(bad))!r}")
    memo: dict[Formula, Formula] = {}

    def g_of(x: Formula) -> Formula:
        if "G" not in ops:
            return Glob(x)
        if "R" not in ops:
            return R(FALSE, x)
        return Not(U(TRUE, Not(x)))

    def f_of(x: Formula) -> Formula:
        return U(TRUE, x) if "F" in ops else F(x)

    def rw(x: Formula) -> Formula:
        if x in memo:
            return memo[x]
        kids = [rw(c) for c in x.children]
        out: Formula
        if isinstance(x, W) and "W" in ops:
            a, b = kids
            out = Or(U(a, b), g_of(a))
        elif isinstance(x, M) and "M" in ops:
            a, b = kids
            out = U(b, And(a, b))
        elif isinstance(x, R) and "R" in ops:
            a, b = kids
            out = Not(U(Not(a), Not(b)))
        elif isinstance(x, Equiv) and "e" in ops:
            a, b = kids
            out = Or(And(a, b), And(Not(a), Not(b)))
        elif isinstance(x, Implies) and "i" in ops:
            a, b = kids
            out = Or(Not(a), b)
        elif isinstance(x, Xor) and "^" in ops:
            a, b = kids
            out = Or(And(a, Not(b)), And(Not(a), b))
        elif isinstance(x, F):
            out = f_of(kids[0])
        elif isinstance(x, Glob):
            out = g_of(kids[0])
        elif isinstance(x, Unary):
            out = type(x)(kids[0])
        elif isinstance(x, Binary):
            out = type(x)(kids[0], kids[1])
        elif isinstance(x, _NAry):
            out = type(x)(*kids)
        else:
            out = x
        memo[x] = out
        return out

    return rw(f)


def _relabel_map(f: Formula) -> dict[str, str]:
    """APs -> p0..pk-1 unless they all are already named ``p<digits>`` (lbt needs that)."""
    names = sorted(f.aps())
    if all(re.fullmatch(r"p\d+", n) for n in names):
        return {}
    return {n: f"p{i}" for i, n in enumerate(names)}


def _rename(f: Formula, mapping: dict[str, str]) -> Formula:
    if not mapping:
        return f
    memo: dict[Formula, Formula] = {}

    def rw(x: Formula) -> Formula:
        if x in memo:
            return memo[x]
        if isinstance(x, Ap):
            out: Formula = Ap(mapping.get(x.name, x.name))
        elif isinstance(x, Unary):
            out = type(x)(rw(x.arg))
        elif isinstance(x, Binary):
            out = type(x)(rw(x.left), rw(x.right))
        elif isinstance(x, _NAry):
            out = type(x)(*(rw(c) for c in x.args))
        else:
            out = x
        memo[x] = out
        return out

    return rw(f)


# ===================================================================== tools
_SEQ = re.compile(r"%(?:\[([^\]]*)\])?([fslFSLO%])")

#: ltlcross's shorthands: a command that is just one of these words gets the suffix.
SHORTHANDS: dict[str, str] = {"spin": " -f %[WM]s >%O", "lbt": " <%[WM]L >%O"}


@dataclass(frozen=True)
class Tool:
    """A translator: a shell ``command`` with ``%`` sequences, or an in-process ``function``.

    ``function`` maps a formula to an :class:`Automaton`.  :meth:`parse` reads the forms
    ``NAME=COMMAND``, ``{NAME}COMMAND``, a bare command (named by itself), and the built-in
    ``ltlsynth:KIND`` (ltlsynth's own translation, ``KIND`` in ``ldba``, ``tgba``, ``nba``).
    """

    name: str
    command: str = ""
    function: Callable[[Formula], Automaton] | None = field(default=None, compare=False)

    @staticmethod
    def parse(spec: str) -> Tool:
        """Parse a ``--tool`` argument (see the class docstring)."""
        spec = spec.strip()
        if not spec:
            raise ToolError("empty tool specification")
        name, command = "", spec
        m = re.match(r"\{([^}]*)\}\s*(.*)\Z", spec, re.DOTALL)
        if m:
            name, command = m.group(1).strip(), m.group(2).strip()
        else:
            m = re.match(r"([A-Za-z0-9_.:+-]+)=(.*)\Z", spec, re.DOTALL)
            if m:
                name, command = m.group(1), m.group(2).strip()
        if not command:
            raise ToolError(f"tool {spec!r} has no command")
        if command.startswith("ltlsynth:"):
            return Tool.builtin(command.split(":", 1)[1], name=name or command)
        own = _own_translate(command)
        if own is not None:  # ``ltlsynth translate %f``: the same translation, in-process
            return Tool.builtin(*own, name=name or spec)
        if command == "spot" or command.startswith("spot:"):
            kind = command.split(":", 1)[1] if ":" in command else "tgba"
            return Tool.spot(kind, name or command)
        words = command.split()
        if not _SEQ.search(command) and words and os.path.basename(words[0]) in SHORTHANDS:
            command += SHORTHANDS[os.path.basename(words[0])]
        return Tool(name or spec, command)

    @staticmethod
    def builtin(kind: str, acceptance: str = "transition", name: str | None = None) -> Tool:
        """ltlsynth's own translation of ``kind`` (``ldba``, ``tgba``, ``nba``), in-process."""
        if kind not in ("ldba", "tgba", "nba"):
            raise ToolError(f"unknown built-in tool ltlsynth:{kind} (use ldba, tgba or nba)")

        def run(f: Formula) -> Automaton:
            return translate(f, kind=kind, acceptance=acceptance)  # type: ignore[arg-type]

        suffix = "" if acceptance == "transition" else f" --acc {acceptance}"
        return Tool(name or f"ltlsynth:{kind}", f"ltlsynth:{kind}{suffix}", run)

    @staticmethod
    def spot(kind: str = "tgba", name: str | None = None) -> Tool:
        """Spot's ``translate`` (its Python bindings, in-process): ``tgba`` or ``ba``.

        ``tgba`` is ``ltl2tgba``'s default (transition-based generalised Büchi, small), ``ba``
        is ``ltl2tgba -B`` (state-based Büchi).  The automaton crosses over as HOA text, so
        it goes through the same reader as any external tool's.  Raises :class:`ToolError`
        when the bindings are not installed (``pip install spottl``).
        """
        if kind not in SPOT_KINDS:
            raise ToolError(f"unknown built-in tool spot:{kind} (use {' or '.join(SPOT_KINDS)})")
        _import_spot()

        def run(f: Formula) -> Automaton:
            return spot_translate(f, kind)

        return Tool(name or ("spot" if kind == "tgba" else f"spot:{kind}"), f"spot:{kind}", run)

    @staticmethod
    def from_function(name: str, function: Callable[[Formula], Automaton]) -> Tool:
        """An in-process tool (e.g. a translator under test written in Python)."""
        return Tool(name, "", function)


#: ``ltlsynth translate`` options a tool command may carry and still run in-process.
_OWN_OPTIONS = {"--type": ("ldba", "tgba", "nba"), "--acc": ("transition", "state")}


def _own_translate(command: str) -> tuple[str, str] | None:
    """``(kind, acceptance)`` when ``command`` is ``ltlsynth translate %f [--type K]
    [--acc A] [--format hoa] [>%O]``, which prints the automaton that ``translate`` returns
    (HOA round-trips it exactly), so it runs in-process instead of as a process per formula
    (ltlcross users call translators thousands of times); else None."""
    try:
        words = shlex.split(command)
    except ValueError:
        return None
    if words[:2] != ["ltlsynth", "translate"] or "%f" not in words[2:]:
        return None
    rest = [w for w in words[2:] if w not in ("%f", ">%O")]
    got = {"--type": "ldba", "--acc": "transition", "--format": "hoa"}
    while rest:
        opt, *val = rest[0].split("=", 1)
        if opt not in got:
            return None
        if val:
            value, rest = val[0], rest[1:]
        elif len(rest) >= 2:
            value, rest = rest[1], rest[2:]
        else:
            return None
        got[opt] = value
    if got["--format"] != "hoa" or any(got[o] not in v for o, v in _OWN_OPTIONS.items()):
        return None
    return got["--type"], got["--acc"]


def expand_command(command: str, f: Formula, tmpdir: str) -> tuple[str, str | None, dict]:
    """Expand ltlcross's ``%`` sequences; return (shell command, output path or None, renaming).

    ``%f %s %l`` are φ in Spot, Spin and LBT syntax (shell-quoted); ``%F %S %L`` name files
    holding them; ``%O`` is a file the tool writes its automaton to (else stdout is read);
    ``%%`` is ``%``.  ``%[WM]s`` first rewrites the listed operators away
    (:func:`remove_operators`).  LBT syntax needs atoms ``p0, p1, ...``: for ``%l``/``%L``
    other names are renamed and the returned mapping (tool name -> ours) undoes it.
    """
    out_path: str | None = None
    back: dict[str, str] = {}
    counter = [0]

    def text_for(kind: str, ops: str) -> str:
        g = remove_operators(f, ops) if ops else f
        k = kind.lower()
        if k == "f":
            return printer.to_spot(g)
        if k == "s":
            return printer.to_spin(g)
        mapping = _relabel_map(g)
        back.update({v: k2 for k2, v in mapping.items()})
        return printer.to_lbt(_rename(g, mapping))

    def sub(m: re.Match[str]) -> str:
        nonlocal out_path
        ops, kind = m.group(1) or "", m.group(2)
        if kind == "%":
            return "%"
        if kind == "O":
            if out_path is None:
                out_path = os.path.join(tmpdir, "automaton.out")
            return shlex.quote(out_path)
        text = text_for(kind, ops)
        if kind.islower():
            return shlex.quote(text)
        counter[0] += 1
        path = os.path.join(tmpdir, f"formula{counter[0]}.{kind.lower()}tl")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
        return shlex.quote(path)

    return _SEQ.sub(sub, command), out_path, back


@dataclass(frozen=True)
class ToolRun:
    """The outcome of one translation: ``status`` is ``ok``, ``timeout``, ``exit``,
    ``crash`` (an in-process exception) or ``unreadable``."""

    automaton: Automaton | None
    status: str
    time: float
    message: str = ""
    exit_code: int = 0


def _rename_aps(a: Automaton, back: dict[str, str]) -> Automaton:
    if not back:
        return a
    new = tuple(back.get(p, p) for p in a.aps)
    if len(set(new)) != len(new):
        raise ParseError("the tool's automaton names an atom twice after renaming")
    return a.with_(aps=new)


def run_tool(
    tool: Tool, f: Formula, timeout: float | None = None, cwd: str | None = None
) -> ToolRun:
    """Translate ``f`` with ``tool``; failures are returned as a status, never raised.

    The command runs in ``cwd`` (default: the caller's working folder, as ltlcross does, so
    ``./my-ltl2ba %s >%O`` finds the tool); only the ``%F``/``%O`` files live in a temporary
    folder, named by absolute paths.
    """
    start = time.perf_counter()
    if tool.function is not None:
        try:
            a = tool.function(f)
        except Exception as exc:  # a tool under test may fail any way it likes
            return ToolRun(
                None, "crash", time.perf_counter() - start, f"{type(exc).__name__}: {exc}"
            )
        if not isinstance(a, Automaton):
            return ToolRun(None, "unreadable", time.perf_counter() - start, "not an Automaton")
        return ToolRun(a, "ok", time.perf_counter() - start)
    with tempfile.TemporaryDirectory(prefix="ltlsynth-cross-") as tmp:
        try:
            cmd, out_path, back = expand_command(tool.command, f, tmp)
        except LtlsynthError as exc:
            return ToolRun(None, "crash", 0.0, f"cannot print the formula: {exc.one_line()}")
        start = time.perf_counter()
        proc = subprocess.Popen(
            cmd,
            shell=True,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
            cwd=cwd,
        )
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            with suppress(OSError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return ToolRun(None, "timeout", time.perf_counter() - start, f"after {timeout}s", -1)
        elapsed = time.perf_counter() - start
        if proc.returncode != 0:
            tail = err.decode(errors="replace").strip().splitlines()[-1:] or [""]
            return ToolRun(
                None, "exit", elapsed, f"exit code {proc.returncode}: {tail[0]}", proc.returncode
            )
        if out_path is not None:
            try:
                with open(out_path, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
            except OSError:
                return ToolRun(None, "unreadable", elapsed, "the tool wrote no output file")
        else:
            text = out.decode(errors="replace")
        try:
            a = _rename_aps(read_automaton(text, source=tool.name), back)
        except LtlsynthError as exc:
            return ToolRun(None, "unreadable", elapsed, exc.one_line())
        return ToolRun(a, "ok", elapsed)
