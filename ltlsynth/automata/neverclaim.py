"""Read Spin never claims as state-based Büchi automata.

A never claim (Holzmann, *The Spin Model Checker*, ch. 6) is a Promela process whose labelled
statements are the automaton's states.  We read the fragment that LTL translators print
(``spin -f``, ltl2ba, ltl3ba, ``ltl2tgba --spin``):

* ``never { ... }`` holding labelled states; a state may carry several labels
  (``accept_init: T0_init: ...``), and a label starting with ``accept`` makes it accepting;
* a state's body is ``if :: g -> goto L ... fi;`` or ``do :: g -> goto L ... od;`` (Spin 6),
  ``skip`` (the end of the claim: every continuation matches, so a ``true`` self-loop that
  accepts), or ``false`` (no successor);
* an option ``atomic { g -> assert(!(g)) }`` means "on ``g`` the claim is matched", i.e. an
  edge to an accepting ``true`` sink (Spin's encoding of a terminal accepting state);
* in a ``do`` loop an option without ``goto`` loops back to the same state;
* guards use ``&& || ! ( ) true false 1 0``, atom names, and ``/* comments */``.

The first state is initial (execution starts at the top of the claim).  The result has one
acceptance set, marks on every edge leaving an accepting state, and ``state_based=True``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.errors import ParseError

__all__ = ["looks_like_never_claim", "read_never_claim"]

_TOKEN = re.compile(
    r"""
    (?P<ws>\s+|/\*.*?\*/|//[^\n]*)
  | (?P<op>::|->|&&|\|\||[{}();:!])
  | (?P<str>"(?:[^"\\]|\\.)*")
  | (?P<num>\d+)
  | (?P<id>[A-Za-z_][A-Za-z0-9_.]*)
    """,
    re.VERBOSE | re.DOTALL,
)

_KEYWORDS = {"never", "if", "fi", "do", "od", "goto", "skip", "atomic", "assert", "break"}


@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str  # "op", "id", "num", "str", "kw", "eof"
    text: str
    line: int
    column: int


def looks_like_never_claim(text: str) -> bool:
    """Whether ``text`` starts (after blanks and comments) with the keyword ``never``."""
    stripped = re.sub(r"/\*.*?\*/", "", text, flags=re.DOTALL).lstrip()
    return re.match(r"never\b", stripped) is not None


def _tokenize(text: str, source: str) -> list[_Tok]:
    toks: list[_Tok] = []
    pos, line, line_start = 0, 1, 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            col = pos - line_start + 1
            raise ParseError(
                f"unexpected character {text[pos]!r} in never claim",
                text=_line_text(text, line_start),
                source=source,
                line=line,
                column=col,
            )
        kind = m.lastgroup or ""
        value = m.group()
        if kind != "ws":
            if kind == "id" and value in _KEYWORDS:
                kind = "kw"
            toks.append(_Tok(kind, value, line, pos - line_start + 1))
        newlines = value.count("\n")
        if newlines:
            line += newlines
            line_start = pos + value.rfind("\n") + 1
        pos = m.end()
    toks.append(_Tok("eof", "", line, pos - line_start + 1))
    return toks


def _line_text(text: str, line_start: int) -> str:
    end = text.find("\n", line_start)
    return text[line_start : end if end >= 0 else len(text)]


# Guard expressions are parsed to a small tuple AST, evaluated once all atoms are known.
_Expr = tuple


@dataclass
class _State:
    labels: list[str]
    accepting: bool
    # (guard expression, target label or None for "this state", or "<match>" for assert)
    options: list[tuple[_Expr, str | None, _Tok]] = field(default_factory=list)
    universal: bool = False  # skip: true self-loop


class _Parser:
    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source
        self.toks = _tokenize(text, source)
        self.i = 0
        self.atoms: set[str] = set()

    # ------------------------------------------------------------------ helpers
    def peek(self, k: int = 0) -> _Tok:
        return self.toks[min(self.i + k, len(self.toks) - 1)]

    def next(self) -> _Tok:
        t = self.toks[self.i]
        if t.kind != "eof":
            self.i += 1
        return t

    def error(self, msg: str, tok: _Tok | None = None) -> ParseError:
        tok = tok or self.peek()
        lines = self.text.splitlines()
        line_text = lines[tok.line - 1] if 0 < tok.line <= len(lines) else ""
        found = "end of input" if tok.kind == "eof" else repr(tok.text)
        return ParseError(
            f"{msg} (found {found})",
            text=line_text,
            source=self.source,
            line=tok.line,
            column=tok.column,
        )

    def expect(self, text: str) -> _Tok:
        t = self.peek()
        if t.text != text or t.kind == "str":
            raise self.error(f"expected {text!r}")
        return self.next()

    def accept(self, text: str) -> bool:
        t = self.peek()
        if t.text == text and t.kind != "str":
            self.next()
            return True
        return False

    # ------------------------------------------------------------------ grammar
    def claim(self) -> list[_State]:
        self.expect("never")
        self.expect("{")
        states: list[_State] = []
        while self.peek().text != "}" or self.peek().kind == "str":
            if self.peek().kind == "eof":
                raise self.error("unterminated never claim: expected '}'")
            states.append(self.state())
        self.expect("}")
        if self.peek().kind != "eof":
            raise self.error("unexpected text after the never claim")
        if not states:
            raise self.error("a never claim needs at least one labelled state")
        return states

    def state(self) -> _State:
        labels: list[str] = []
        while self.peek().kind == "id" and self.peek(1).text == ":":
            labels.append(self.next().text)
            self.next()
        if not labels:
            raise self.error("expected a state label")
        st = _State(labels, any(lb.startswith("accept") for lb in labels))
        t = self.peek()
        if t.text in ("if", "do") and t.kind == "kw":
            self.next()
            closer = "fi" if t.text == "if" else "od"
            if self.peek().text != "::":
                raise self.error(f"expected '::' after {t.text!r}")
            while self.accept("::"):
                st.options.append(self.option(in_do=t.text == "do"))
            self.expect(closer)
        elif t.text == "skip" and t.kind == "kw":
            self.next()
            st.universal = True
            st.accepting = True
        elif (t.kind, t.text) in (("id", "false"), ("num", "0")):
            self.next()
        else:
            raise self.error("expected 'if', 'do', 'skip' or 'false' as a state body")
        self.accept(";")
        return st

    def option(self, in_do: bool) -> tuple[_Expr, str | None, _Tok]:
        start = self.peek()
        if self.accept("atomic"):
            self.expect("{")
            matched = self.expr()
            self.expect("->")
            self.expect("assert")
            self.expect("(")
            self.expr()
            self.expect(")")
            self.accept(";")
            self.expect("}")
            return matched, "<match>", start
        if self.peek().text == "goto" and self.peek().kind == "kw":
            g: _Expr = ("const", True)
        else:
            g = self.expr()
            if not self.accept("->"):
                if self.accept(";"):
                    pass
                if in_do:
                    return g, None, start
                raise self.error("expected '->' and a goto in an 'if' option")
        t = self.peek()
        if t.text == "goto" and t.kind == "kw":
            self.next()
            target = self.peek()
            if target.kind != "id":
                raise self.error("expected a state label after 'goto'")
            self.next()
            self.accept(";")
            return g, target.text, target
        if t.text == "skip" and t.kind == "kw" and in_do:
            self.next()
            self.accept(";")
            return g, None, start
        raise self.error("expected 'goto LABEL'")

    def expr(self) -> _Expr:
        left = self.conj()
        while self.accept("||"):
            left = ("or", left, self.conj())
        return left

    def conj(self) -> _Expr:
        left = self.unary()
        while self.accept("&&"):
            left = ("and", left, self.unary())
        return left

    def unary(self) -> _Expr:
        t = self.peek()
        if t.text in ("!", "(") and t.kind != "str":
            # The parser recurses on '!' and '(': bound the depth (a file may be hostile).
            self.depth = getattr(self, "depth", 0) + 1
            if self.depth > MAX_GUARD_DEPTH:
                raise self.error(f"guard nested more than {MAX_GUARD_DEPTH} levels deep", t)
            try:
                if self.accept("!"):
                    return ("not", self.unary())
                self.accept("(")
                e = self.expr()
                self.expect(")")
                return e
            finally:
                self.depth -= 1
        if t.kind == "num":
            self.next()
            if t.text not in ("0", "1"):
                raise self.error("only the numbers 0 and 1 may appear in a guard", t)
            return ("const", t.text == "1")
        if t.kind == "id":
            self.next()
            if t.text in ("true", "false"):
                return ("const", t.text == "true")
            self.atoms.add(t.text)
            return ("ap", t.text)
        if t.kind == "str":
            self.next()
            name = re.sub(r"\\(.)", r"\1", t.text[1:-1])
            self.atoms.add(name)
            return ("ap", name)
        raise self.error("expected a guard (an atom, true, false, '!' or '(')")


#: How deeply '!' and '(' may nest in one guard.
MAX_GUARD_DEPTH = 100


def _eval(e: _Expr, index: dict[str, int], k: int) -> int:
    """Evaluate a guard tree to a bitset, iteratively (``a && a && …`` is a deep tree)."""
    full = G.full(k)
    values: list[int] = []
    stack: list[tuple[_Expr, bool]] = [(e, False)]
    while stack:
        node, done = stack.pop()
        tag = node[0]
        if tag == "const":
            values.append(full if node[1] else 0)
        elif tag == "ap":
            values.append(G.literal(index[node[1]], k))
        elif not done:
            stack.append((node, True))
            stack.extend((c, False) for c in reversed(node[1:]))
        elif tag == "not":
            values.append(full & ~values.pop())
        else:
            b, a = values.pop(), values.pop()
            values.append(a & b if tag == "and" else a | b)
    return values[0]


def read_never_claim(text: str, source: str = "<never claim>") -> Automaton:
    """Parse a Spin never claim into a state-based Büchi :class:`Automaton`.

    Raises :class:`~ltlsynth.errors.ParseError` (with line and column) on anything outside
    the fragment described in the module docstring, and on a ``goto`` to an unknown label.
    """
    p = _Parser(text, source)
    states = p.claim()
    aps = tuple(sorted(p.atoms))
    G.check_ap_count(len(aps))
    k = len(aps)
    index = {a: i for i, a in enumerate(aps)}
    by_label: dict[str, int] = {}
    for q, st in enumerate(states):
        for lb in st.labels:
            if lb in by_label:
                raise ParseError(f"label {lb!r} defined twice", source=source)
            by_label[lb] = q
    names = ["/".join(st.labels) for st in states]
    sink: int | None = None
    if any(dst == "<match>" for st in states for _, dst, _ in st.options):
        # Reuse a universal accepting state if the claim has one (spin's ``accept_all``).
        sink = next((q for q, st in enumerate(states) if st.universal), None)
        if sink is None:
            sink = len(states)
            names.append("accept_all")
    n = len(names)
    accepting = [st.accepting for st in states] + [True] * (n - len(states))
    edges: list[Edge] = []
    for q, st in enumerate(states):
        marks = frozenset({0}) if accepting[q] else frozenset()
        if st.universal:
            edges.append(Edge(q, G.full(k), q, marks))
        for expr, dst, tok in st.options:
            guard = _eval(expr, index, k)
            if dst is None:
                d = q
            elif dst == "<match>":
                assert sink is not None
                d = sink
            elif dst in by_label:
                d = by_label[dst]
            else:
                raise p.error(f"goto to undefined label {dst!r}", tok)
            if guard:
                edges.append(Edge(q, guard, d, marks))
    if sink is not None and sink >= len(states):
        edges.append(Edge(sink, G.full(k), sink, frozenset({0})))
    return Automaton(
        aps=aps,
        num_states=n,
        initial=(0,),
        edges=tuple(edges),
        num_sets=1,
        state_based=True,
        state_names=tuple(names),
    )
