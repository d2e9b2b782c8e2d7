"""Parse LTL formulas written in Spot's syntax.

The grammar, precedences and lexical rules follow Spot's own LTL scanner and parser
(``spot/parsetl/scantl.ll`` and ``parsetl.yy``, Spot 2.x, and Spot's "LtlSyntax" notes):

* Operators, loosest first: ``->`` ``<->`` (same level, right-associative); ``|``; ``xor``;
  ``&``; ``U R W M`` (same level, right-associative); the prefix operators ``! X F G``, which
  bind tighter than every binary operator (``F a U b`` is ``(F a) U b``).  ``|``, ``xor`` and
  ``&`` are left-associative; ``&``/``|`` chains become one n-ary node.
* Spellings: ``! ~ ¬``; ``& && /\\ ∧ ∩ *``; ``| || \\/ + ∨ ∪``; ``xor ^ ⊕``; ``-> --> => →
  ⟶ ⇒ ⟹``; ``<-> <--> <=> ↔ ⇔``; ``F <> ◇ ⋄ ♢``; ``G [] □ ⬜ ◻``; ``X () ○ ◯``; ``R V``.
  Constants ``true false 1 0`` (the words case-insensitively).  Wring's postfix ``p=0``
  (``!p``) and ``p=1`` (``p``) after an atomic proposition.  ``/* ... */`` comments (nested).
* Bounded sugar: ``X[n] f`` is ``X`` n times; ``F[n..m] f`` is ``X^n (f | X (f | ... X f))``
  with m - n nested ``X``; ``G[n..m]`` the same with ``&``; ``F[n..] f`` is ``X^n F f`` and
  ``G[n..] f`` is ``X^n G f`` (separators ``..``, ``:``, ``,``, ``to``; ``$`` or ``inf`` for
  no upper bound).  ``X[] f`` is ``X G f``.
* Atomic propositions: an identifier ``[a-zA-Z_.][a-zA-Z0-9_.]*`` that does not start with
  ``F``, ``G`` or ``X`` — except that ``F``, ``G``, ``X`` followed by a digit (``X0``, ``F1a``)
  is a name — or any double-quoted string (a backslash escapes the next character).  So
  ``GFa`` reads as ``G F a`` and ``GF"GFa"`` names the proposition ``GFa``.  Identifiers are
  matched longest first, so ``aUb`` is one proposition and ``trueb`` is not ``true``.  Right
  after a proposition or ``)`` (where no proposition can follow), a word starting with ``U R
  V W M`` is read as that operator and the rest: ``a Ub`` is ``a U b``, as in Spot.

SERE/PSL operators (``{``, ``;``, ``[*``, ``|->``, ...), strong next and SVA delays are not
supported and raise :class:`ParseError` naming them.  Columns count characters (1-based).

The parser is hand-written: a longest-match scanner emulating Spot's flex rules and an
iterative operator-precedence (shunting-yard) parser, so arbitrarily deep nesting never
recurses.  Every malformed input raises :class:`~ltlsynth.errors.ParseError` with source,
line, column and the offending line.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from ltlsynth.errors import ParseError, ResourceLimitError
from ltlsynth.limits import MAX_FORMULA_SIZE
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Equiv,
    F,
    Formula,
    G,
    Implies,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
    Xor,
)

__all__ = ["MAX_BOUND", "iter_lines", "parse", "parse_file", "parse_lines"]

#: The largest bound accepted in ``X[n]``, ``F[n..m]``, ``G[n..m]``.
MAX_BOUND = 4096

# --------------------------------------------------------------------------------------------
# Scanner

_BOX = ("[]", "□", "⬜", "◻")
_DIAMOND = ("<>", "◇", "⋄", "♢")
_ARROWL = ("->", "-->", "→", "⟶")
_DARROWL = ("=>", "⇒", "⟹")

# literal -> (kind, value).  Kinds: "bin" (value: operator name), "not", "unary" (value: the
# node class), "const", "lpar", "rpar", "post" (value: negate?), "psl" (unsupported).
_LITERALS: dict[str, tuple[str, object]] = {}


def _lit(kind: str, value: object, *spellings: str) -> None:
    for s in spellings:
        _LITERALS[s] = (kind, value)


_lit("bin", "<->", "<->", "<-->", "<=>", "↔", "⇔")
_lit("bin", "->", *_ARROWL, *_DARROWL)
_lit("bin", "|", "||", "|", "+", "\\/", "∨", "∪")
_lit("bin", "&", "&&", "&", "/\\", "∧", "∩", "*")
_lit("bin", "xor", "^", "xor", "⊕")
_lit("bin", "U", "U")
_lit("bin", "R", "R", "V")
_lit("bin", "W", "W")
_lit("bin", "M", "M")
_lit("not", None, "!", "~", "¬")
_lit("unary", F, "F", *_DIAMOND)
_lit("unary", G, "G", *_BOX)
_lit("unary", X, "X", "()", "○", "◯")
_lit("const", TRUE, "1")
_lit("const", FALSE, "0")
_lit("lpar", None, "(")
_lit("rpar", None, ")")
_lit("post", True, "=0", "\u0305", "\u0304")
_lit("post", False, "=1")
_lit("psl", "strong next", "Ⓧ")
_lit("psl", "SERE", "{", "}", ";", ":", "[*", "[+]", "[:*", "[:+]", "[=")
_lit("psl", "SERE", *("[" + a for a in _ARROWL))
_lit("psl", "PSL", "first_match", "↦", "⤇")
_lit("psl", "SVA", "##")
for _b in (*_BOX, "|"):
    _lit("psl", "PSL", *(_b + a for a in _ARROWL + _DARROWL))
for _d in _DIAMOND:
    _lit("psl", "PSL", *(_d + a for a in _ARROWL + _DARROWL))
del _b, _d

# first character -> the literals starting with it, longest first
_BY_FIRST: dict[str, list[str]] = {}
for _s in sorted(_LITERALS, key=len, reverse=True):
    _BY_FIRST.setdefault(_s[0], []).append(_s)
del _s

_CONST_WORD = re.compile(r"[tT][rR][uU][eE]|[fF][aA][lL][sS][eE]")
# Spot's <INITIAL> identifier rules.
_IDENT = re.compile(r"[a-zA-EH-WYZ_.][a-zA-Z0-9_.]*|[FGX][0-9][a-zA-Z0-9_.]*")
# Spot's <not_prop> identifier rules (after a proposition or ')'), longest of the two.
_IDENT_NP1 = re.compile(r"[a-zA-EH-LN-QSTYZ_.][a-zA-EH-WYZ0-9_.]*")
_IDENT_NP2 = re.compile(r"[a-zA-EH-LN-QSTYZ_.][a-zA-EH-WYZ0-9_.][a-zA-Z0-9_.]*")
_WS = " \t\n\r"
_REP = re.compile(r"([XFG])[ \t\n\r]*\[")
_REP_EMPTY = re.compile(r"[XFG][ \t\n\r]*\[\]")
_NUM = re.compile(r"[0-9]+")


@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str  # atom, bin, not, unary, rep, lpar, rpar, post, eof
    value: object
    pos: int
    end: int
    is_ap: bool = False


class _Source:
    """The text being parsed and how to turn an offset into an error."""

    def __init__(self, text: str, source: str, first_line: int) -> None:
        self.text = text
        self.source = source
        self.first_line = first_line
        #: Syntax-tree sizes of the operands built so far (bounded operators are sized
        #: before they are expanded; see :func:`_bounded_size`).
        self.sizes: dict[Formula, int] = {}

    def tree_size(self, f: Formula) -> int:
        """The number of nodes of ``f``'s syntax tree (shared subformulas counted each time)."""
        sizes = self.sizes
        if f not in sizes:
            for node in f.subformulas():
                if node not in sizes:
                    sizes[node] = 1 + sum(sizes[c] for c in node.children)
        return sizes[f]

    def error(self, message: str, pos: int) -> ParseError:
        pos = max(0, min(pos, len(self.text)))
        start = self.text.rfind("\n", 0, pos) + 1
        stop = self.text.find("\n", pos)
        line_text = self.text[start : stop if stop >= 0 else len(self.text)]
        line = self.first_line + self.text.count("\n", 0, pos)
        return ParseError(
            message,
            text=line_text.rstrip("\r"),
            source=self.source,
            line=line,
            column=pos - start + 1,
        )

    def show(self, tok: _Tok) -> str:
        if tok.kind == "eof":
            return "end of formula"
        snippet = self.text[tok.pos : tok.end]
        if len(snippet) > 30:
            snippet = snippet[:27] + "..."
        return repr(snippet)


def _tokens(src: _Source) -> Iterator[_Tok]:
    """Yield the tokens of ``src.text``, emulating Spot's longest-match flex scanner."""
    text = src.text
    n = len(text)
    i = 0
    after_prop = False  # Spot's <not_prop> start condition
    while True:
        # whitespace and (nested) comments keep the start condition
        while i < n:
            c = text[i]
            if c in _WS:
                i += 1
            elif text.startswith("/*", i):
                i = _skip_comment(src, i)
            else:
                break
        if i >= n:
            yield _Tok("eof", None, n, n)
            return
        c = text[i]
        if c == '"':
            name, end = _quoted(src, i)
            yield _Tok("atom", Ap(name), i, end, is_ap=True)
            i, after_prop = end, True
            continue
        # longest literal, constant word or bounded-operator opening
        lit_len, lit = 0, None
        for s in _BY_FIRST.get(c, ()):
            if text.startswith(s, i):
                lit_len, lit = len(s), _LITERALS[s]
                break
        m = _CONST_WORD.match(text, i) if c in "tTfF" else None
        if m and len(m.group()) > lit_len:
            lit_len = len(m.group())
            lit = ("const", TRUE if m.group().lower() == "true" else FALSE)
        rep = None
        if c in "XFG" and not _REP_EMPTY.match(text, i):
            rep = _REP.match(text, i)
            if rep and rep.end() - i > lit_len:
                lit_len, lit = rep.end() - i, ("rep", rep.group(1))
        # identifier of the current start condition
        if after_prop:
            np1, np2 = _IDENT_NP1.match(text, i), _IDENT_NP2.match(text, i)
            ident_len = max((mm.end() - i for mm in (np1, np2) if mm), default=0)
        else:
            mm = _IDENT.match(text, i)
            ident_len = mm.end() - i if mm else 0
        if ident_len > lit_len:  # on a tie, the operator rule comes first in Spot's scanner
            end = i + ident_len
            yield _Tok("atom", Ap(text[i:end]), i, end, is_ap=True)
            i, after_prop = end, True
            continue
        if lit is None:
            if c == "\0":
                raise src.error("NUL character in formula", i)
            if c == "[":
                raise src.error("unexpected '['; did you mean '[]' (always)?", i)
            raise src.error(f"unexpected character {c!r}", i)
        kind, value = lit
        end = i + lit_len
        if kind == "psl":
            raise src.error(f"{value} operator {text[i:end]!r} is not supported (LTL only)", i)
        if kind == "rep":
            lo, hi, end = _bracket(src, end, i)
            yield _Tok("rep", (value, lo, hi), i, end)
            i, after_prop = end, False
            continue
        if kind == "post":
            yield _Tok("post", value, i, end)
            i = end  # Spot keeps the start condition
            continue
        yield _Tok(kind, value, i, end)
        i = end
        after_prop = kind == "rpar"


def _skip_comment(src: _Source, i: int) -> int:
    text, depth, start = src.text, 0, i
    n = len(text)
    while i < n:
        if text.startswith("/*", i):
            depth += 1
            i += 2
        elif text.startswith("*/", i):
            depth -= 1
            i += 2
            if depth == 0:
                return i
        else:
            i += 1
    raise src.error("unclosed comment", start)


def _quoted(src: _Source, i: int) -> tuple[str, int]:
    text = src.text
    j = i + 1
    out: list[str] = []
    n = len(text)
    while j < n:
        c = text[j]
        if c == '"':
            if not out:
                raise src.error('empty atomic proposition name ""', i)
            return "".join(out), j + 1
        if c == "\\" and j + 1 < n:
            out.append(text[j + 1])
            j += 2
        else:
            out.append(c)
            j += 1
    raise src.error("unclosed string: missing '\"'", i)


def _bracket(src: _Source, i: int, op_pos: int) -> tuple[int, int | None, int]:
    """Read the inside of ``X[...]``/``F[...]``/``G[...]`` from ``i`` up to ``]``."""
    text = src.text
    op = text[op_pos]

    def skip(k: int) -> int:
        while k < len(text) and text[k] in _WS:
            k += 1
        return k

    def number(k: int) -> tuple[int, int] | None:
        m = _NUM.match(text, k)
        if not m:
            return None
        value = int(m.group())
        if value > MAX_BOUND:
            raise src.error(f"bound {value} is larger than the maximum {MAX_BOUND}", k)
        return value, m.end()

    k = skip(i)
    first = number(k)
    if first is None:
        raise src.error(f"expected a number after '{op}['", k)
    lo, k = first
    k = skip(k)
    hi: int | None
    sep = next((s for s in ("..", ",", ":", "to") if text.startswith(s, k)), None)
    if sep is None:
        hi = lo
        two = False
    else:
        two = True
        k = skip(k + len(sep))
        second = number(k)
        if second is not None:
            hi, k = second
        else:
            hi = None
            for s in ("$", "inf"):
                if text.startswith(s, k):
                    k += len(s)
                    break
        k = skip(k)
    if text.startswith("!]", k):
        raise src.error(f"strong {op}[...!] is not supported", k)
    if not text.startswith("]", k):
        raise src.error(f"expected ']' to close '{op}['", k)
    end = k + 1
    if op == "X" and two:
        raise src.error("X[n] takes a single bound", op_pos)
    if op != "X" and not two:
        raise src.error(f"{op}[n..m] expects two bounds", op_pos)
    if hi is not None and hi < lo:
        raise src.error(f"reversed range {op}[{lo}..{hi}]", op_pos)
    return lo, hi, end


# --------------------------------------------------------------------------------------------
# Parser

_BINARY: dict[str, Callable[[Formula, Formula], Formula]] = {
    "->": Implies,
    "<->": Equiv,
    "xor": Xor,
    "U": U,
    "R": R,
    "W": W,
    "M": M,
}
_PREC = {"->": 1, "<->": 1, "|": 2, "xor": 3, "&": 4, "U": 5, "R": 5, "W": 5, "M": 5}
_RIGHT = {1, 5}
_PREFIX = 6


def _bounded(op: str, lo: int, hi: int | None, f: Formula) -> Formula:
    """Spot's ``nested_unop_range``: the meaning of ``X[n]``, ``F[n..m]``, ``G[n..m]``."""
    if op == "X":
        res = f
    elif hi is None:
        res = F(f) if op == "F" else G(f)
    else:
        join = Or if op == "F" else And
        res = f
        for _ in range(hi - lo):
            res = join(f, X(res))
    for _ in range(lo):
        res = X(res)
    return res


@dataclass(slots=True)
class _Op:
    kind: str  # prefix, bin, nary, lpar
    op: object
    prec: int
    tok: _Tok
    arity: int = 2


def _bounded_size(op: str, lo: int, hi: int | None, arg_size: int) -> int:
    """The tree size of :func:`_bounded`'s result, from the operand's size."""
    if op == "X":
        return lo + arg_size
    if hi is None:
        return lo + 1 + arg_size
    return lo + (hi - lo) * (arg_size + 2) + arg_size


def _reduce(out: list[Formula], entry: _Op, src: _Source) -> None:
    if entry.kind == "prefix":
        arg = out.pop()
        tok = entry.tok
        if tok.kind == "not":
            out.append(Not(arg))
        elif tok.kind == "unary":
            out.append(tok.value(arg))  # type: ignore[operator]
        else:
            op, lo, hi = cast(tuple[str, int, int | None], tok.value)
            size = _bounded_size(op, lo, hi, src.tree_size(arg))
            if size > MAX_FORMULA_SIZE:
                where = src.error("", tok.pos)
                raise ResourceLimitError(
                    f"{src.text[tok.pos : tok.end]} expands its operand to a formula of "
                    f"{size} nodes, more than the limit of {MAX_FORMULA_SIZE} "
                    "(write the property with fewer or smaller bounded operators)",
                    source=where.source,
                    line=where.line,
                    column=where.column,
                )
            out.append(_bounded(op, lo, hi, arg))
    elif entry.kind == "nary":
        args = out[-entry.arity :]
        del out[-entry.arity :]
        out.append(And(*args) if entry.op == "&" else Or(*args))
    else:
        right = out.pop()
        left = out.pop()
        out.append(_BINARY[entry.op](left, right))  # type: ignore[index]


def _describe(src: _Source, entry: _Op) -> str:
    return repr(src.text[entry.tok.pos : entry.tok.end])


def _parse(src: _Source) -> Formula:
    out: list[Formula] = []
    ops: list[_Op] = []
    expect_operand = True
    last_ap = False
    for tok in _tokens(src):
        k = tok.kind
        if expect_operand:
            if k == "atom" or k == "const":
                out.append(tok.value)  # type: ignore[arg-type]
                expect_operand, last_ap = False, tok.is_ap
            elif k in ("not", "unary", "rep"):
                ops.append(_Op("prefix", None, _PREFIX, tok))
            elif k == "lpar":
                ops.append(_Op("lpar", None, 0, tok))
            elif k == "eof" and not ops:
                raise src.error("empty formula", tok.pos)
            elif k == "rpar" and ops and ops[-1].kind == "lpar":
                raise src.error("empty parentheses: expected a formula before ')'", tok.pos)
            elif k == "post":
                raise src.error(f"{src.show(tok)} can only follow an atomic proposition", tok.pos)
            elif ops and ops[-1].kind != "lpar":
                raise src.error(
                    f"expected a formula after {_describe(src, ops[-1])}, found {src.show(tok)}",
                    tok.pos,
                )
            else:
                raise src.error(f"expected a formula, found {src.show(tok)}", tok.pos)
            continue
        # expecting an operator, ')' or the end
        if k == "bin":
            name = tok.value
            prec = _PREC[name]  # type: ignore[index]
            nary = name in ("&", "|")
            while ops and ops[-1].kind != "lpar":
                top = ops[-1]
                if top.prec > prec or (
                    top.prec == prec
                    and prec not in _RIGHT
                    and not (nary and top.kind == "nary" and top.op == name)
                ):
                    _reduce(out, ops.pop(), src)
                else:
                    break
            if nary and ops and ops[-1].kind == "nary" and ops[-1].op == name:
                ops[-1].arity += 1
            else:
                ops.append(_Op("nary" if nary else "bin", name, prec, tok))
            expect_operand, last_ap = True, False
        elif k == "rpar":
            while ops and ops[-1].kind != "lpar":
                _reduce(out, ops.pop(), src)
            if not ops:
                raise src.error("unmatched ')'", tok.pos)
            ops.pop()
            last_ap = False
        elif k == "post":
            if not last_ap:
                raise src.error(f"{src.show(tok)} can only follow an atomic proposition", tok.pos)
            if tok.value:
                out[-1] = Not(out[-1])
            last_ap = False
        elif k == "eof":
            while ops:
                entry = ops.pop()
                if entry.kind == "lpar":
                    opened = src.error("", entry.tok.pos)
                    where = (
                        f"column {opened.column}"
                        if opened.line == src.error("", tok.pos).line
                        else f"line {opened.line}, column {opened.column}"
                    )
                    raise src.error(
                        f"expected ')' to close the '(' at {where}, found end of formula",
                        tok.pos,
                    )
                _reduce(out, entry, src)
            assert len(out) == 1
            return out[0]
        else:
            inside = any(e.kind == "lpar" for e in ops)
            expected = "an operator or ')'" if inside else "an operator or the end of formula"
            raise src.error(f"expected {expected}, found {src.show(tok)}", tok.pos)
    raise AssertionError("unreachable: the scanner always ends with eof")  # pragma: no cover


def parse(text: str, *, source: str = "<formula>", line: int = 1) -> Formula:
    """Parse one LTL formula in Spot syntax.

    ``source`` and ``line`` (the line number of the text's first line) only label errors.
    Raises :class:`~ltlsynth.errors.ParseError` for every malformed input.
    """
    if not isinstance(text, str):
        raise ParseError(f"a formula must be a string, not {type(text).__name__}", source=source)
    return _parse(_Source(text, source, line))


def comment_start(line: str) -> int:
    """Return where a ``#`` comment starts in ``line`` (``len(line)`` when there is none).

    A ``#`` inside a double-quoted name (where ``\\`` escapes the next character) is not a
    comment.  Formula files and spec files share this rule.
    """
    in_quotes = False
    i = 0
    while i < len(line):
        c = line[i]
        if in_quotes:
            if c == "\\":
                i += 1
            elif c == '"':
                in_quotes = False
        elif c == '"':
            in_quotes = True
        elif c == "#":
            return i
        i += 1
    return len(line)


def iter_lines(text: str, *, source: str = "<input>") -> Iterator[tuple[int, Formula]]:
    """Yield ``(line number, formula)`` for each formula line of ``text``.

    One formula per line; blank lines and ``#`` comments (whole-line or trailing, a ``#``
    inside a quoted proposition does not count) are skipped.
    """
    for number, raw in enumerate(text.split("\n"), start=1):
        line = raw.removesuffix("\r")  # CRLF files
        body = line[: comment_start(line)]
        if body.strip():
            yield number, parse(body, source=source, line=number)


def parse_lines(text: str, *, source: str = "<input>") -> list[Formula]:
    """Parse a text holding one formula per line (see :func:`iter_lines`)."""
    return [f for _, f in iter_lines(text, source=source)]


def read_formula_file(path: str | os.PathLike[str]) -> str:
    """Return the text of a formula file, turning I/O and decoding problems into ParseError."""
    name = os.fspath(path)
    try:
        data = Path(name).read_bytes()
    except OSError as exc:
        raise ParseError(f"cannot read file: {exc.strerror or exc}", source=name) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ParseError("file is not valid UTF-8", source=name, line=line, column=column) from None


def parse_file(path: str | os.PathLike[str]) -> list[Formula]:
    """Parse a file holding one formula per line; errors name ``file:line:column``."""
    return parse_lines(read_formula_file(path), source=os.fspath(path))
