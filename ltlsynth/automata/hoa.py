"""Read and write automata in the Hanoi Omega-Automata format, version 1 (HOA v1).

The format is that of Babiak et al., "The Hanoi Omega-Automata Format" (CAV 2015), as
specified at https://adl.github.io/hoaf/.

Writing.  :func:`write_hoa` prints explicit labels (``[0&!1]``, a short DNF over AP indices
from :func:`ltlsynth.automata.guards.guard_to_str`), one ``Start:`` line per initial state,
``acc-name:`` ``all`` / ``Buchi`` / ``generalized-Buchi k`` with the matching ``Acceptance:``
(``0 t``, ``1 Inf(0)``, ``k Inf(0)&...&Inf(k-1)``), marks on the ``State:`` lines for
state-based automata (``state-acc``) and on the edges otherwise (``trans-acc``), and only the
``properties:`` that hold of the automaton as written (``deterministic`` and ``complete`` are
checked, never assumed).

LDBA jumps.  HOA has no ε-edges, so a jump ``q ⇒ d`` is written in two ways at once:

* for the plain reader, every state ``q`` additionally gets a copy of each letter edge of
  each state ``d`` reachable from ``q`` by jumps (its ε-closure): ``q --g--> d'`` for
  ``d --g / M--> d'``.  A run that jumps and then reads a letter is exactly a run that takes
  the copied edge, so any HOA reader (Spot, Owl, ...) sees an ordinary nondeterministic
  automaton with the same language.  The copies carry no marks when the automaton is
  limit-deterministic by its own partition (header ``ltlsynth-jump-copies: unmarked``): a
  copy enters the accepting part, which never returns, so a run takes at most one and the
  language is unchanged, while the automaton as written is an LDBA for any reader (every
  marked edge in the deterministic part).  Otherwise they keep ``d``'s marks.
* for ltlsynth, lower-case headers, which the HOA specification lets other tools ignore
  (only headers that start with an upper-case letter must be understood):
  ``ltlsynth-jumps: 0 3 0 4`` (pairs ``src dst``), ``ltlsynth-accepting-part: 3 4 5`` and,
  when the automaton was built state-based but had to be written with edge marks,
  ``ltlsynth-state-based: true``.  :func:`read_hoa` then removes the copied edges (one copy
  of each, as a multiset, marked or not as ``ltlsynth-jump-copies:`` says) and restores
  the jumps, the partition and the flag exactly.

Reading.  :func:`read_hoa` accepts what Spot and Owl print for (generalised) Büchi automata:
state- and transition-based marks (mixed: the union), explicit edge labels with ``t``, ``f``,
``!``, ``&``, ``|``, parentheses, AP indices and ``@aliases``, state labels (copied to the
outgoing edges), several ``Start:`` lines, ``acc-name:`` of any value, ``Acceptance:`` a
conjunction of ``Inf(i)`` (or ``t``; ``f`` is the empty language), nested ``/* */`` comments,
any ``properties:`` and any lower-case header.  Implicit labels, universal branching
(``Start: 0&1``, ``1&2`` as a destination), ``Fin``, ``|`` and negated sets in
``Acceptance:`` (Rabin, Streett, parity, co-Büchi, ...) and unknown upper-case headers are
refused with a :class:`~ltlsynth.errors.ParseError` naming line and column.
:func:`read_hoa_many` reads a stream of automata (each ending in ``--END--``; one ending in
``--ABORT--`` is skipped, as the specification says).
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.transform import jump_closure, jump_copies
from ltlsynth.errors import ParseError

__all__ = ["read_hoa", "read_hoa_many", "write_hoa", "write_hoa_many"]


# ===================================================================== writing
#: Limits of the reader (HOA files may come from strangers and from other tools): states,
#: nesting of a label (the label parser recurses), the bits all guards may hold, and the
#: work of restoring the jumps.
MAX_HOA_STATES = 100_000
#: A HOA text (a file, or one tool's output) is at most this many characters: the reader
#: tokenises the whole text first, at roughly a few microseconds per token.
MAX_HOA_CHARS = 2_000_000
#: Edges of one automaton.
MAX_HOA_EDGES = 200_000
MAX_LABEL_DEPTH = 100
MAX_GUARD_BITS = 1 << 31
#: Entries of all jump closures that restoring an LDBA's jumps may visit.
MAX_JUMP_CLOSURE = 1_000_000


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _copies_unmarked(a: Automaton) -> bool:
    """Whether the jump copies are written without marks (see :func:`transform.jump_copies`)."""
    return bool(a.jumps) and a.is_limit_deterministic()


def _marks(ms: Iterable[int]) -> str:
    return "{" + " ".join(str(m) for m in sorted(ms)) + "}"


def write_hoa(a: Automaton, name: str | None = None) -> str:
    """Return ``a`` in HOA v1 (one automaton, ending in ``--END--`` and a newline)."""
    copies = jump_copies(a)
    view = a.with_(edges=a.edges + tuple(copies), jumps=())
    k = a.num_sets
    state_acc = a.state_based and all(
        len({e.marks for e in view.out[q]}) <= 1 for q in range(a.num_states)
    )
    lines = ["HOA: v1"]
    title = a.name if name is None else name
    if title:
        lines.append(f"name: {_quote(title)}")
    lines.append(f"States: {a.num_states}")
    lines.extend(f"Start: {q}" for q in dict.fromkeys(a.initial))
    lines.append(" ".join([f"AP: {a.num_aps}", *(_quote(p) for p in a.aps)]))
    if k == 0:
        lines += ["acc-name: all", "Acceptance: 0 t"]
    elif k == 1:
        lines += ["acc-name: Buchi", "Acceptance: 1 Inf(0)"]
    else:
        cond = "&".join(f"Inf({i})" for i in range(k))
        lines += [f"acc-name: generalized-Buchi {k}", f"Acceptance: {k} {cond}"]
    props = ["trans-labels", "explicit-labels", "state-acc" if state_acc else "trans-acc"]
    if view.is_deterministic():
        props.append("deterministic")
    if view.is_complete():
        props.append("complete")
    lines.append("properties: " + " ".join(props))
    if a.jumps:
        pairs = " ".join(f"{s} {d}" for s, d in dict.fromkeys(a.jumps))
        lines.append(f"ltlsynth-jumps: {pairs}")
        if _copies_unmarked(a):
            lines.append("ltlsynth-jump-copies: unmarked")
    if a.accepting_part is not None:
        lines.append(
            " ".join(["ltlsynth-accepting-part:", *(str(q) for q in sorted(a.accepting_part))])
        )
    if a.state_based and not state_acc:
        lines.append("ltlsynth-state-based: true")
    lines.append("--BODY--")
    for q in range(a.num_states):
        head = f"State: {q}"
        if a.state_names is not None:
            head += f" {_quote(a.state_names[q])}"
        if state_acc and k and view.out[q] and view.out[q][0].marks:
            head += f" {_marks(view.out[q][0].marks)}"
        lines.append(head)
        for e in view.out[q]:
            label = G.guard_to_str(e.guard, a.aps, "hoa")
            line = f"[{label}] {e.dst}"
            if e.marks and not state_acc:
                line += f" {_marks(e.marks)}"
            lines.append(line)
    lines.append("--END--")
    return "\n".join(lines) + "\n"


def write_hoa_many(automata: Iterable[Automaton]) -> str:
    """Return a stream of automata in HOA v1, one after the other."""
    return "".join(write_hoa(a) for a in automata)


# ===================================================================== reading: tokens
@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str  # header, ident, int, string, alias, punct, body, end, abort
    text: str
    line: int
    col: int


_TOKEN = re.compile(
    r"""(?P<ws>[ \t\r\f\v]+)
      | (?P<nl>\n)
      | (?P<string>"(?:\\.|[^"\\\n])*")
      | (?P<sep>--BODY--|--END--|--ABORT--)
      | (?P<header>[A-Za-z_][A-Za-z0-9_.-]*:)
      | (?P<ident>[A-Za-z_][A-Za-z0-9_-]*)
      | (?P<alias>@[A-Za-z0-9_-]+)
      | (?P<int>[0-9]+)
      | (?P<punct>[\[\]{}()!&|])
    """,
    re.VERBOSE,
)


class _Lexer:
    def __init__(self, text: str, source: str) -> None:
        self.text, self.source = text, source
        self.lines = text.split("\n")

    def error(self, msg: str, line: int, col: int) -> ParseError:
        text = self.lines[line - 1] if 0 < line <= len(self.lines) else ""
        return ParseError(msg, text=text, source=self.source, line=line, column=col)

    def tokens(self) -> list[_Tok]:
        text, pos, line, line_start = self.text, 0, 1, 0
        out: list[_Tok] = []
        n = len(text)
        while pos < n:
            if text.startswith("/*", pos):
                depth, start_line, start_col = 0, line, pos - line_start + 1
                while True:
                    if pos >= n:
                        raise self.error("unterminated comment", start_line, start_col)
                    if text.startswith("/*", pos):
                        depth += 1
                        pos += 2
                    elif text.startswith("*/", pos):
                        depth -= 1
                        pos += 2
                        if depth == 0:
                            break
                    else:
                        if text[pos] == "\n":
                            line += 1
                            line_start = pos + 1
                        pos += 1
                continue
            m = _TOKEN.match(text, pos)
            col = pos - line_start + 1
            if m is None:
                raise self.error(f"unexpected character {text[pos]!r}", line, col)
            kind = m.lastgroup
            assert kind is not None
            if kind == "nl":
                line += 1
                line_start = m.end()
            elif kind != "ws":
                tok = m.group()
                if kind == "sep":
                    kind = {"--BODY--": "body", "--END--": "end", "--ABORT--": "abort"}[tok]
                out.append(_Tok(kind, tok, line, col))
            pos = m.end()
        return out


# ===================================================================== reading: parser
_KNOWN_UPPER = {"HOA:", "States:", "Start:", "AP:", "Alias:", "Acceptance:"}


class _Parser:
    def __init__(self, lexer: _Lexer, toks: list[_Tok], pos: int) -> None:
        self.lx, self.toks, self.pos = lexer, toks, pos

    # -- helpers
    def peek(self) -> _Tok | None:
        return self.toks[self.pos] if self.pos < len(self.toks) else None

    def next(self, what: str) -> _Tok:
        tok = self.peek()
        if tok is None:
            last = self.toks[-1] if self.toks else _Tok("", "", 1, 1)
            raise self.lx.error(f"unexpected end of input, expected {what}", last.line, last.col)
        self.pos += 1
        return tok

    def fail(self, tok: _Tok, msg: str) -> ParseError:
        return self.lx.error(msg, tok.line, tok.col)

    def expect(self, kind: str, text: str | None, what: str) -> _Tok:
        tok = self.next(what)
        if tok.kind != kind or (text is not None and tok.text != text):
            raise self.fail(tok, f"expected {what}, found {tok.text!r}")
        return tok

    def integer(self, what: str) -> tuple[int, _Tok]:
        tok = self.expect("int", None, what)
        return int(tok.text), tok

    # -- one automaton; returns None when it ends in --ABORT--
    def automaton(self) -> Automaton | None:
        first = self.expect("header", "HOA:", "'HOA:'")
        version = self.next("a format version")
        if version.kind != "ident" or not version.text.startswith("v1"):
            raise self.fail(version, f"unsupported HOA version {version.text!r} (v1 is read)")
        del first
        num_states: int | None = None
        starts: list[tuple[int, _Tok]] = []
        aps: list[str] | None = None
        aliases: dict[str, list[_Tok]] = {}
        acceptance: list[_Tok] | None = None
        acc_tok: _Tok | None = None
        name = ""
        props: set[str] = set()
        custom: dict[str, list[_Tok]] = {}
        while True:
            tok = self.next("a header or '--BODY--'")
            if tok.kind == "abort":
                return None
            if tok.kind == "body":
                break
            if tok.kind != "header":
                raise self.fail(tok, f"expected a header name, found {tok.text!r}")
            args: list[_Tok] = []
            while (nxt := self.peek()) is not None and nxt.kind not in (
                "header",
                "body",
                "abort",
                "end",
            ):
                args.append(self.next("a header value"))
            h = tok.text
            if h == "States:":
                num_states = self._single_int(tok, args)
                if num_states > MAX_HOA_STATES:
                    raise self.fail(
                        tok, f"'States: {num_states}' is more than the {MAX_HOA_STATES} supported"
                    )
            elif h == "Start:":
                if len(args) != 1 or args[0].kind != "int":
                    where = args[1] if len(args) > 1 else tok
                    raise self.fail(
                        where,
                        "universal initial states (conjunctions in 'Start:') are not supported",
                    )
                if int(args[0].text) >= MAX_HOA_STATES:
                    raise self.fail(args[0], f"at most {MAX_HOA_STATES} states are supported")
                starts.append((int(args[0].text), args[0]))
            elif h == "AP:":
                count = self._int_arg(tok, args, 0)
                names = args[1:]
                for t in names:
                    if t.kind != "string":
                        raise self.fail(t, "AP names must be double-quoted strings")
                if len(names) != count:
                    raise self.fail(tok, f"'AP:' announces {count} names but lists {len(names)}")
                aps = [_unquote(t.text) for t in names]
                if len(set(aps)) != len(aps):
                    raise self.fail(tok, "duplicate atomic proposition in 'AP:'")
            elif h == "Alias:":
                if not args or args[0].kind != "alias":
                    raise self.fail(tok, "'Alias:' needs an @name and a label expression")
                aliases[args[0].text] = args[1:]
            elif h == "Acceptance:":
                acceptance, acc_tok = args, tok
            elif h == "name:":
                if args and args[0].kind == "string":
                    name = _unquote(args[0].text)
            elif h == "properties:":
                props.update(t.text for t in args)
            elif h[0].isupper() and h not in _KNOWN_UPPER:
                raise self.fail(tok, f"unsupported header {h!r}")
            elif h == "HOA:":
                raise self.fail(tok, "'HOA:' repeated inside a header (missing '--END--'?)")
            elif h.startswith("ltlsynth-"):
                custom[h] = args
            # other lower-case headers (acc-name, tool, controllable-AP, ...) are ignored
        if aps is None:
            aps = []
        G.check_ap_count(len(aps))
        if acceptance is None or acc_tok is None:
            raise self.fail(self.toks[self.pos - 1], "missing 'Acceptance:' header")
        sets, empty_language = self._acceptance(acc_tok, acceptance)
        labels = _LabelParser(self, aps, aliases)
        # -- body
        edges: list[tuple[int, int, int, frozenset[int], bool]] = []  # src guard dst marks edge?
        state_marks: dict[int, frozenset[int]] = {}
        state_names: dict[int, str] = {}
        declared: set[int] = set()
        max_ref = -1
        edge_marks_seen = False
        while True:
            tok = self.next("'State:' or '--END--'")
            if tok.kind == "end":
                break
            if tok.kind == "abort":
                return None
            if tok.kind != "header" or tok.text != "State:":
                raise self.fail(tok, f"expected 'State:' or '--END--', found {tok.text!r}")
            state_label: int | None = None
            if self._at("punct", "["):
                state_label = labels.bracketed()
            q, qtok = self.integer("a state number")
            if q >= MAX_HOA_STATES:
                raise self.fail(qtok, f"state {q}: at most {MAX_HOA_STATES} states are supported")
            if q in declared:
                raise self.fail(qtok, f"state {q} is declared twice")
            declared.add(q)
            max_ref = max(max_ref, q)
            if (nt := self.peek()) is not None and nt.kind == "string":
                self.pos += 1
                state_names[q] = _unquote(nt.text)
            if self._at("punct", "{"):
                state_marks[q] = self._mark_set(sets)
            while (et := self.peek()) is not None and (
                et.kind == "int" or (et.kind == "punct" and et.text == "[")
            ):
                guard: int | None = None
                if et.kind == "punct":
                    if state_label is not None:
                        raise self.fail(et, f"state {q} has a state label and an edge label")
                    guard = labels.bracketed()
                elif state_label is not None:
                    guard = state_label
                dst, dtok = self.integer("a destination state")
                if dst >= MAX_HOA_STATES:
                    raise self.fail(
                        dtok, f"state {dst}: at most {MAX_HOA_STATES} states are supported"
                    )
                if self._at("punct", "&"):
                    raise self.fail(
                        self.peek() or dtok, "universal branching (alternation) is not supported"
                    )
                if guard is None:
                    raise self.fail(
                        dtok,
                        "implicit labels are not supported: write every edge label explicitly",
                    )
                marks: frozenset[int] = frozenset()
                if self._at("punct", "{"):
                    marks = self._mark_set(sets)
                    edge_marks_seen = edge_marks_seen or bool(marks)
                max_ref = max(max_ref, dst)
                edges.append((q, guard, dst, marks, True))
                if len(edges) > MAX_HOA_EDGES:
                    raise self.fail(dtok, f"more than {MAX_HOA_EDGES} edges are not supported")
                if len(edges) << len(aps) > MAX_GUARD_BITS:  # each guard holds 2^|AP| bits
                    raise self.fail(
                        dtok,
                        f"more than {MAX_GUARD_BITS >> len(aps)} edges over {len(aps)} "
                        "atomic propositions: the guards would not fit in memory",
                    )
        n = num_states if num_states is not None else max_ref + 1
        for q, tq in starts:
            max_ref = max(max_ref, q)
            if q >= n:
                raise self.fail(tq, f"initial state {q} out of range 0..{n - 1}")
        if max_ref >= n:
            raise self.fail(tok, f"state {max_ref} out of range: 'States:' says {n}")
        remap = {s: i for i, s in enumerate(sets)}
        built: list[Edge] = []
        for src, guard, dst, marks, _ in edges:
            ms = marks | state_marks.get(src, frozenset())
            built.append(Edge(src, guard, dst, frozenset(remap[m] for m in ms if m in remap)))
        if empty_language:
            built = []
        jumps = self._pairs(custom.get("ltlsynth-jumps:", []), n)
        part_toks = custom.get("ltlsynth-accepting-part:")
        part = None if part_toks is None else frozenset(self._ints(part_toks, n))
        initial = tuple(dict.fromkeys(q for q, _ in starts))
        aut = Automaton(
            aps=tuple(aps),
            num_states=n,
            initial=initial,
            edges=tuple(built),
            num_sets=len(sets),
            jumps=tuple(dict.fromkeys(jumps)),
            accepting_part=part,
            state_based=("ltlsynth-state-based:" in custom)
            or (not edge_marks_seen and (bool(state_marks) or "state-acc" in props)),
            state_names=(tuple(state_names.get(q, "") for q in range(n)) if state_names else None),
            name=name,
        )
        if jumps:
            mode = custom.get("ltlsynth-jump-copies:")
            if mode is not None and [t.text for t in mode] not in (["unmarked"], ["marked"]):
                raise self.fail(
                    mode[0] if mode else tok,
                    "'ltlsynth-jump-copies:' must be 'unmarked' or 'marked'",
                )
            unmarked = mode is not None and mode[0].text == "unmarked"
            aut = _remove_jump_copies(aut, tok, self.lx, unmarked=unmarked)
        return aut

    def _at(self, kind: str, text: str) -> bool:
        t = self.peek()
        return t is not None and t.kind == kind and t.text == text

    def _single_int(self, tok: _Tok, args: list[_Tok]) -> int:
        if len(args) != 1 or args[0].kind != "int":
            raise self.fail(tok, f"{tok.text} takes one integer")
        return int(args[0].text)

    def _int_arg(self, tok: _Tok, args: list[_Tok], i: int) -> int:
        if len(args) <= i or args[i].kind != "int":
            raise self.fail(tok, f"{tok.text} needs an integer first")
        return int(args[i].text)

    def _ints(self, toks: list[_Tok], n: int) -> list[int]:
        out = []
        for t in toks:
            if t.kind != "int" or int(t.text) >= n:
                raise self.fail(t, f"expected a state number below {n}, found {t.text!r}")
            out.append(int(t.text))
        return out

    def _pairs(self, toks: list[_Tok], n: int) -> list[tuple[int, int]]:
        xs = self._ints(toks, n)
        if len(xs) % 2:
            raise self.fail(toks[-1], "'ltlsynth-jumps:' needs pairs of states")
        return list(zip(xs[::2], xs[1::2], strict=True))

    def _mark_set(self, sets: Sequence[int]) -> frozenset[int]:
        self.expect("punct", "{", "'{'")
        out: list[int] = []
        while True:
            t = self.next("an acceptance set or '}'")
            if t.kind == "punct" and t.text == "}":
                return frozenset(out)
            if t.kind != "int":
                raise self.fail(t, f"expected an acceptance set number, found {t.text!r}")
            out.append(int(t.text))
            if self.declared_sets is not None and int(t.text) >= self.declared_sets:
                raise self.fail(
                    t, f"acceptance set {t.text} out of range 0..{self.declared_sets - 1}"
                )

    declared_sets: int | None = None

    def _acceptance(self, head: _Tok, args: list[_Tok]) -> tuple[list[int], bool]:
        """Parse ``Acceptance:``; return the Inf sets (in order) and whether it is ``f``."""
        count = self._int_arg(head, args, 0)
        self.declared_sets = count
        toks = args[1:]
        if not toks:
            raise self.fail(head, "'Acceptance:' needs a condition after the set count")
        if len(toks) == 1 and toks[0].kind == "ident" and toks[0].text in ("t", "f"):
            return [], toks[0].text == "f"
        sets: list[int] = []
        expect_atom = True
        for i, t in enumerate(toks):
            if t.kind == "punct" and t.text in "()":
                continue
            if expect_atom:
                if t.kind == "ident" and t.text == "Inf":
                    nxt = toks[i + 1 : i + 4]
                    if (
                        len(nxt) == 3
                        and nxt[0].text == "("
                        and nxt[1].kind == "int"
                        and nxt[2].text == ")"
                    ):
                        s = int(nxt[1].text)
                        if s >= count:
                            raise self.fail(nxt[1], f"acceptance set {s} out of range")
                        if s not in sets:
                            sets.append(s)
                        expect_atom = False
                        continue
                    raise self.fail(t, "only Inf(n) of a plain set number is supported")
                if t.kind == "ident" and t.text == "t":
                    expect_atom = False
                    continue
                raise self.fail(
                    t,
                    f"unsupported acceptance condition near {t.text!r}: only generalised Büchi "
                    "(a conjunction of Inf(n)) is read",
                )
            if t.kind == "int" and i >= 2 and toks[i - 1].text == "(":
                continue
            if t.kind == "punct" and t.text == "&":
                expect_atom = True
                continue
            raise self.fail(
                t,
                f"unsupported acceptance condition near {t.text!r}: only generalised Büchi "
                "(a conjunction of Inf(n)) is read",
            )
        if expect_atom:
            raise self.fail(toks[-1], "incomplete acceptance condition")
        return sorted(sets), False


def _remove_jump_copies(
    a: Automaton, tok: _Tok, lx: _Lexer, *, unmarked: bool = False
) -> Automaton:
    """Remove the edges written for the jumps (one copy of each) from an automaton just read.

    The copies of ``q`` mirror the original edges of the states in its jump closure, so the
    states are settled in an order where every state of a closure is settled first (jumps
    from ltlsynth's LDBAs go into the accepting part, which has none, so one round does).
    With ``unmarked`` (the header ``ltlsynth-jump-copies: unmarked``) a copy was written
    without the marks of the edge it mirrors.
    """
    closures: list[list[int]] = []
    total = 0
    for q in range(a.num_states):
        closures.append(list(jump_closure(a, q)))
        total += len(closures[-1])
        if total > MAX_JUMP_CLOSURE:  # long jump chains would cost quadratic time
            raise lx.error(
                f"'ltlsynth-jumps:' chains are too long to restore (over {MAX_JUMP_CLOSURE} "
                "closure entries)",
                tok.line,
                tok.col,
            )
    if any(q in closures[q] for q in range(a.num_states)):
        raise lx.error("cyclic 'ltlsynth-jumps:' cannot be restored", tok.line, tok.col)
    by_src: list[Counter[tuple[int, int, frozenset[int]]]] = [
        Counter() for _ in range(a.num_states)
    ]
    for e in a.edges:
        by_src[e.src][(e.guard, e.dst, e.marks)] += 1
    originals: dict[int, Counter[tuple[int, int, frozenset[int]]]] = {}
    # Jumps are acyclic, so a state's closure strictly contains the closures of its members:
    # settling states by increasing closure size settles every member first (one pass).
    for q in sorted(range(a.num_states), key=lambda q: len(closures[q])):
        own = Counter(by_src[q])
        for d in closures[q]:
            for key0, c in originals[d].items():
                key = (key0[0], key0[1], frozenset()) if unmarked else key0
                if own[key] < c:
                    raise lx.error(
                        f"state {q}: the edges written for 'ltlsynth-jumps:' are missing",
                        tok.line,
                        tok.col,
                    )
                own[key] -= c
        originals[q] = +own
    keep = [Counter(originals[q]) for q in range(a.num_states)]
    edges = []
    for e in a.edges:  # the originals come first in the file: keep first occurrences
        key = (e.guard, e.dst, e.marks)
        if keep[e.src][key] > 0:
            keep[e.src][key] -= 1
            edges.append(e)
    return a.with_(edges=tuple(edges))


class _LabelParser:
    """Label expressions ``[...]``: ``t f ! & | ( )``, AP indices and ``@aliases``."""

    def __init__(self, p: _Parser, aps: Sequence[str], aliases: dict[str, list[_Tok]]) -> None:
        self.p, self.k, self.aliases = p, len(aps), aliases
        self.full = G.full(self.k)
        self.alias_cache: dict[str, int] = {}
        self.active: set[str] = set()
        self.depth = 0  # parentheses and aliases being expanded (the parser recurses)

    def bracketed(self) -> int:
        self.p.expect("punct", "[", "'['")
        toks = []
        while True:
            t = self.p.next("']'")
            if t.kind == "punct" and t.text == "]":
                break
            toks.append(t)
        if not toks:
            raise self.p.fail(t, "empty label")
        return self.expr(toks, t)

    def expr(self, toks: list[_Tok], end: _Tok) -> int:
        self.toks, self.i, self.end = toks, 0, end
        g = self._or()
        if self.i < len(self.toks):
            raise self.p.fail(self.toks[self.i], f"unexpected {self.toks[self.i].text!r} in label")
        return g

    def _peek(self) -> _Tok | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def _or(self) -> int:
        g = self._and()
        while (t := self._peek()) is not None and t.text == "|":
            self.i += 1
            g |= self._and()
        return g

    def _and(self) -> int:
        g = self._not()
        while (t := self._peek()) is not None and t.text == "&":
            self.i += 1
            g &= self._not()
        return g

    def _not(self) -> int:
        negations = 0  # a run of '!' is read in a loop, not by recursion
        while (t := self._peek()) is not None and t.text == "!":
            self.i += 1
            negations += 1
        g = self._atom()
        return self.full & ~g if negations % 2 else g

    def _enter(self, t: _Tok) -> None:
        self.depth += 1
        if self.depth > MAX_LABEL_DEPTH:
            raise self.p.fail(
                t, f"label nested more than {MAX_LABEL_DEPTH} levels deep (parentheses, aliases)"
            )

    def _atom(self) -> int:
        t = self._peek()
        if t is None:
            raise self.p.fail(self.end, "incomplete label")
        self.i += 1
        if t.kind == "ident" and t.text in ("t", "f"):
            return self.full if t.text == "t" else 0
        if t.kind == "int":
            v = int(t.text)
            if v >= self.k:
                raise self.p.fail(t, f"AP index {v} out of range ({self.k} APs)")
            return G._literal_cached(v, self.k)
        if t.kind == "alias":
            return self._alias(t)
        if t.text == "(":
            self._enter(t)
            g = self._or()
            self.depth -= 1
            close = self._peek()
            if close is None or close.text != ")":
                raise self.p.fail(close or self.end, "missing ')' in label")
            self.i += 1
            return g
        raise self.p.fail(t, f"unexpected {t.text!r} in label")

    def _alias(self, t: _Tok) -> int:
        if t.text in self.alias_cache:
            return self.alias_cache[t.text]
        body = self.aliases.get(t.text)
        if body is None:
            raise self.p.fail(t, f"undefined alias {t.text}")
        if t.text in self.active:
            raise self.p.fail(t, f"alias {t.text} is defined in terms of itself")
        self.active.add(t.text)
        self._enter(t)
        saved = (self.toks, self.i, self.end)
        g = self.expr(body, t)
        self.toks, self.i, self.end = saved
        self.depth -= 1
        self.active.discard(t.text)
        self.alias_cache[t.text] = g
        return g


def _unquote(s: str) -> str:
    return re.sub(r"\\(.)", r"\1", s[1:-1])


# ===================================================================== public readers
def read_hoa_many(text: str, source: str = "<hoa>") -> list[Automaton]:
    """Read a stream of HOA v1 automata; those ending in ``--ABORT--`` are skipped."""
    if len(text) > MAX_HOA_CHARS:
        raise ParseError(
            f"HOA text of {len(text)} characters, more than the {MAX_HOA_CHARS} supported",
            source=source,
        )
    lx = _Lexer(text, source)
    toks = lx.tokens()
    out: list[Automaton] = []
    pos = 0
    while pos < len(toks):
        p = _Parser(lx, toks, pos)
        try:
            aut = p.automaton()
        except ParseError:
            raise
        if aut is None:
            # skip to the token after --ABORT--
            while p.pos < len(toks) and toks[p.pos - 1].kind != "abort":
                p.pos += 1
        else:
            out.append(aut)
        pos = p.pos
    return out


def read_hoa(text: str, source: str = "<hoa>") -> Automaton:
    """Read exactly one HOA v1 automaton (see the module docstring for what is accepted)."""
    auts = read_hoa_many(text, source)
    if len(auts) != 1:
        lx = _Lexer(text, source)
        raise lx.error(
            f"expected one automaton, found {len(auts)}"
            + (" (aborted ones skipped)" if not auts else ""),
            1,
            1,
        )
    return auts[0]
