"""Read automata in LBTT's format (the output of ``lbt`` and ``ltl2tgba --lbtt``).

The format (Tauriainen, LBTT documentation, "Format for automata") is a token stream::

    <states> <sets>[t|s]
    <id> <initial> <set ids> -1        state-based: a state, then its acceptance sets
    <dst> <guard>                      ... its transitions
    -1                                 end of the state's transitions

With the ``t`` flag (Spot's transition-based variant) a state line is ``<id> <initial>`` and a
transition is ``<dst> <set ids> -1 <guard>``.  Guards are propositional formulas in prefix
notation: ``t``, ``f``, an atom (``p0`` or a ``"quoted name"``), ``! g``, ``& g h``,
``| g h``, ``i g h`` (implies), ``e g h`` (equivalent), ``^ g h`` (xor).  State and set ids
are arbitrary non-negative integers, renumbered here in order of appearance.  Zero sets means
every infinite run accepts (this is how ``lbt`` prints safety automata).

State-based sets become marks on every edge leaving the state, which preserves the language.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.errors import ParseError

__all__ = ["looks_like_lbtt", "read_lbtt"]

_TOKEN = re.compile(r'\s+|"(?:[^"\\]|\\.)*"|[^\s"]+')


@dataclass(frozen=True, slots=True)
class _Tok:
    text: str
    line: int
    column: int


def looks_like_lbtt(text: str) -> bool:
    """Whether ``text`` starts with LBTT's header: two numbers, the second maybe ``t``/``s``."""
    return re.match(r"\s*\d+\s+\d+[ts]?\s", text + "\n") is not None


class _Reader:
    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source
        self.lines = text.splitlines()
        self.toks: list[_Tok] = []
        for ln, line in enumerate(self.lines, 1):
            for m in _TOKEN.finditer(line):
                if not m.group().isspace():
                    self.toks.append(_Tok(m.group(), ln, m.start() + 1))
        self.i = 0
        self.atoms: list[str] = []

    def error(self, msg: str, tok: _Tok | None = None) -> ParseError:
        if tok is None:
            tok = self.toks[self.i] if self.i < len(self.toks) else None
        if tok is None:
            line = len(self.lines) or 1
            return ParseError(
                f"{msg} (found end of input)", source=self.source, line=line, column=None
            )
        return ParseError(
            f"{msg} (found {tok.text!r})",
            text=self.lines[tok.line - 1],
            source=self.source,
            line=tok.line,
            column=tok.column,
        )

    def next(self) -> _Tok:
        if self.i >= len(self.toks):
            raise self.error("unexpected end of input")
        t = self.toks[self.i]
        self.i += 1
        return t

    def peek(self) -> _Tok | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def integer(self, what: str, allow_minus_one: bool = False) -> int:
        t = self.next()
        if t.text == "-1" and allow_minus_one:
            return -1
        if not t.text.isdigit():
            raise self.error(f"expected {what}", t)
        return int(t.text)

    def guard(self) -> tuple:
        """Read a prefix guard; its nesting is bounded (the parser and _eval recurse)."""
        self.depth = getattr(self, "depth", 0) + 1
        try:
            if self.depth > MAX_GUARD_DEPTH:
                raise self.error(
                    f"guard nested more than {MAX_GUARD_DEPTH} levels deep", self.peek()
                )
            return self._guard()
        finally:
            self.depth -= 1

    def _guard(self) -> tuple:
        t = self.next()
        s = t.text
        if s == "t":
            return ("const", True)
        if s == "f":
            return ("const", False)
        if s == "!":
            return ("not", self.guard())
        if s in ("&", "|", "i", "e", "^"):
            return (s, self.guard(), self.guard())
        if s.startswith('"'):
            return self._atom(re.sub(r"\\(.)", r"\1", s[1:-1]))
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", s):
            return self._atom(s)
        raise self.error("expected a guard in prefix notation", t)

    def _atom(self, name: str) -> tuple:
        if name not in self.atoms:
            self.atoms.append(name)
        return ("ap", name)


#: How deeply operators may nest in one guard.
MAX_GUARD_DEPTH = 100


def _eval(e: tuple, index: dict[str, int], k: int) -> int:
    full = G.full(k)
    tag = e[0]
    if tag == "const":
        return full if e[1] else 0
    if tag == "ap":
        return G.literal(index[e[1]], k)
    if tag == "not":
        return full & ~_eval(e[1], index, k)
    a, b = _eval(e[1], index, k), _eval(e[2], index, k)
    if tag == "&":
        return a & b
    if tag == "|":
        return a | b
    if tag == "i":
        return (full & ~a) | b
    if tag == "e":
        return full & ~(a ^ b)
    return a ^ b


def read_lbtt(text: str, source: str = "<lbtt>") -> Automaton:
    """Parse one automaton in LBTT's format (state- or transition-based) into an Automaton.

    Raises :class:`~ltlsynth.errors.ParseError` with line and column on malformed input,
    a count that does not match, or a transition to an undeclared state.
    """
    r = _Reader(text, source)
    head = r.next()
    if not head.text.isdigit():
        raise r.error("expected the number of states", head)
    n_declared = int(head.text)
    sets_tok = r.next()
    m = re.fullmatch(r"(\d+)([ts]?)", sets_tok.text)
    if m is None:
        raise r.error("expected the number of acceptance sets (optionally with t or s)", sets_tok)
    n_sets_declared = int(m.group(1))
    transition_based = m.group(2) == "t"

    state_ids: dict[int, int] = {}
    set_ids: dict[int, int] = {}
    initial: list[int] = []
    # (src index, dst id, dst token, guard expr, set ids)
    raw: list[tuple[int, int, _Tok, tuple, tuple[int, ...]]] = []
    state_sets: list[tuple[int, ...]] = []

    def set_index(sid: int, tok: _Tok) -> int:
        if sid not in set_ids:
            if len(set_ids) >= n_sets_declared:
                raise r.error(f"more than the declared {n_sets_declared} acceptance sets", tok)
            set_ids[sid] = len(set_ids)
        return set_ids[sid]

    def read_sets() -> tuple[int, ...]:
        """Read acceptance set ids up to the closing ``-1``."""
        sets: list[int] = []
        while True:
            t = r.peek()
            v = r.integer("an acceptance set id or -1", allow_minus_one=True)
            if v == -1:
                return tuple(sets)
            assert t is not None
            sets.append(set_index(v, t))

    for _ in range(n_declared):
        id_tok = r.peek()
        sid = r.integer("a state id")
        assert id_tok is not None
        if sid in state_ids:
            raise r.error(f"state {sid} declared twice", id_tok)
        q = state_ids[sid] = len(state_ids)
        init_tok = r.next()
        if init_tok.text not in ("0", "1"):
            raise r.error("expected the initial flag 0 or 1", init_tok)
        if init_tok.text == "1":
            initial.append(q)
        state_sets.append(() if transition_based else read_sets())
        while True:
            dst_tok = r.peek()
            dst = r.integer("a destination state or -1", allow_minus_one=True)
            if dst == -1:
                break
            assert dst_tok is not None
            esets = read_sets() if transition_based else ()
            raw.append((q, dst, dst_tok, r.guard(), esets))
    if r.peek() is not None:
        raise r.error(f"text after the {n_declared} declared states")

    aps = tuple(r.atoms)
    G.check_ap_count(len(aps))
    k = len(aps)
    index = {a: i for i, a in enumerate(aps)}
    edges: list[Edge] = []
    for q, dst, dst_tok, expr, tsets in raw:
        if dst not in state_ids:
            raise r.error(f"transition to undeclared state {dst}", dst_tok)
        guard = _eval(expr, index, k)
        marks = frozenset(tsets) | frozenset(state_sets[q])
        if guard:
            edges.append(Edge(q, guard, state_ids[dst], marks))
    return Automaton(
        aps=aps,
        num_states=n_declared,
        initial=tuple(initial),
        edges=tuple(edges),
        num_sets=n_sets_declared,
        state_based=not transition_based,
        state_names=tuple(str(s) for s in state_ids),
    )
