"""The spec file's lexical layer: a header line with a cursor, and the inline region syntax.

:class:`HeaderLine` reads one ``env``/``ap``/``option`` line (names, quoted strings, numbers)
with errors that name the file, line and column; :class:`RegionParser` reads an inline
region (``disc``, ``box``, ``polygon`` combined with ``|``, ``&``, ``!`` and parentheses,
nesting bounded by :data:`MAX_REGION_DEPTH`) into :mod:`ltlsynth.envs.regions` objects, and
:func:`region_text` writes one back.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ltlsynth.envs.regions import Box, Complement, Disc, Intersection, Polygon, Region, Union
from ltlsynth.errors import LtlsynthError, SpecError
from ltlsynth.ltl.parser import comment_start

__all__ = [
    "ENV_RE",
    "LABEL_RE",
    "MAX_REGION_DEPTH",
    "NAME_RE",
    "NUMBER_RE",
    "WORD_RE",
    "HeaderLine",
    "RegionParser",
    "Tok",
    "region_text",
    "strip_comment",
]


# ------------------------------------------------------------------------------ lexing
NAME_RE = re.compile(r"[A-Za-z_.][A-Za-z0-9_.]*")
LABEL_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")
ENV_RE = re.compile(r"[^\s\"#]+")
NUMBER_RE = re.compile(
    r"[-+]?(?:\d[\d_]*\.?[\d_]*|\.\d[\d_]*)(?:[eE][-+]?\d+)?", re.ASCII
)  # ASCII digits only: Python's float() would read '١٢' as 12
WORD_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class Tok:
    kind: str  # "num", "name", "str", or the punctuation itself
    value: str
    column: int  # 1-based


def strip_comment(line: str) -> str:
    """Blank out a ``#`` comment (outside double quotes), keeping every column in place."""
    i = comment_start(line)
    return line[:i] + " " * (len(line) - i)


class HeaderLine:
    """One header line with a cursor; errors name the file, the line and the column."""

    def __init__(self, text: str, raw: str, number: int, source: str) -> None:
        self.text = text
        self.raw = raw
        self.number = number
        self.source = source
        self.pos = 0

    def error(self, message: str, column: int | None = None) -> SpecError:
        col = column if column is not None else self.pos + 1
        return SpecError(message, source=self.source, line=self.number, column=col)

    def skip_blanks(self) -> None:
        while self.pos < len(self.text) and self.text[self.pos] in " \t":
            self.pos += 1

    def at_end(self) -> bool:
        self.skip_blanks()
        return self.pos >= len(self.text)

    def column(self) -> int:
        self.skip_blanks()
        return self.pos + 1

    def quoted(self) -> str:
        """Read a double-quoted string at the cursor (a backslash escapes the next char)."""
        start = self.pos
        i = start + 1
        out = []
        while i < len(self.text):
            c = self.text[i]
            if c == "\\" and i + 1 < len(self.text):
                out.append(self.text[i + 1])
                i += 2
                continue
            if c == '"':
                self.pos = i + 1
                return "".join(out)
            out.append(c)
            i += 1
        raise self.error("unterminated string (a '\"' is missing)", start + 1)

    def match(self, pattern: re.Pattern[str]) -> str | None:
        self.skip_blanks()
        m = pattern.match(self.text, self.pos)
        if not m:
            return None
        self.pos = m.end()
        return m.group(0)

    def expect(self, char: str, what: str) -> None:
        self.skip_blanks()
        if self.text.startswith(char, self.pos):
            self.pos += len(char)
            return
        found = self.text[self.pos] if self.pos < len(self.text) else "end of line"
        raise self.error(f"expected {what}, found {found!r}")

    def name(self, pattern: re.Pattern[str], what: str) -> tuple[str, int]:
        col = self.column()
        if self.pos < len(self.text) and self.text[self.pos] == '"':
            value = self.quoted()
            if not value:
                raise self.error(f"empty {what}", col)
            return value, col
        word = self.match(pattern)
        if word is None:
            found = self.text[self.pos] if self.pos < len(self.text) else "end of line"
            raise self.error(f"expected {what}, found {found!r}", col)
        return word, col

    def end(self) -> None:
        if not self.at_end():
            raise self.error(f"unexpected text {self.text[self.pos :].strip()!r}")

    def tokens(self) -> list[Tok]:
        """Tokenise the rest of the line for a binding value."""
        out: list[Tok] = []
        while not self.at_end():
            col = self.pos + 1
            c = self.text[self.pos]
            if c in "(),|&!":
                out.append(Tok(c, c, col))
                self.pos += 1
            elif c == '"':
                out.append(Tok("str", self.quoted(), col))
            elif (m := NUMBER_RE.match(self.text, self.pos)) and (
                c.isdigit() or (c in "-+." and m.end() > self.pos + 1)
            ):
                out.append(Tok("num", m.group(0), col))
                self.pos = m.end()
            elif m := LABEL_RE.match(self.text, self.pos):
                out.append(Tok("name", m.group(0), col))
                self.pos = m.end()
            else:
                raise self.error(f"unexpected character {c!r}", col)
        return out


# ------------------------------------------------------------------------------ regions
#: How deeply '!' and parentheses may nest in an inline region.
MAX_REGION_DEPTH = 100


class RegionParser:
    """``expr := term ('|' term)*``, ``term := factor ('&' factor)*``,
    ``factor := '!' factor | '(' expr ')' | shape '(' args ')'``."""

    SHAPES = ("disc", "box", "polygon")

    def __init__(self, toks: list[Tok], line: HeaderLine) -> None:
        self.toks = toks
        self.i = 0
        self.line = line
        self.depth = 0  # open '!' and '(' (the parser recurses on them)

    def peek(self) -> Tok | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self, kind: str, what: str) -> Tok:
        t = self.peek()
        if t is None or t.kind != kind:
            found = "end of line" if t is None else repr(t.value)
            col = t.column if t is not None else len(self.line.text.rstrip()) + 1
            raise self.line.error(f"expected {what}, found {found}", col)
        self.i += 1
        return t

    def parse(self) -> Region:
        r = self.expr()
        t = self.peek()
        if t is not None:
            raise self.line.error(f"unexpected {t.value!r} after the region", t.column)
        return r

    def expr(self) -> Region:
        parts = [self.term()]
        while (t := self.peek()) is not None and t.kind == "|":
            self.i += 1
            parts.append(self.term())
        return parts[0] if len(parts) == 1 else self.build(Union, tuple(parts))

    def term(self) -> Region:
        parts = [self.factor()]
        while (t := self.peek()) is not None and t.kind == "&":
            self.i += 1
            parts.append(self.factor())
        return parts[0] if len(parts) == 1 else self.build(Intersection, tuple(parts))

    def factor(self) -> Region:
        t = self.peek()
        if t is None:
            raise self.line.error(
                "expected a region (disc, box, polygon), found end of line",
                len(self.line.text.rstrip()) + 1,
            )
        if t.kind in "!(":
            # The parser (and every use of the region) recurses on '!' and '(': bound the
            # nesting, since a spec may be hostile.
            self.depth += 1
            if self.depth > MAX_REGION_DEPTH:
                raise self.line.error(
                    f"region nested more than {MAX_REGION_DEPTH} levels deep ('!', '(')",
                    t.column,
                )
            self.i += 1
            if t.kind == "!":
                r: Region = Complement(self.factor())
            else:
                r = self.expr()
                self.take(")", "')'")
            self.depth -= 1
            return r
        if t.kind == "name" and t.value in self.SHAPES:
            self.i += 1
            return self.shape(t)
        raise self.line.error(
            f"expected a region (disc, box, polygon), found {t.value!r}", t.column
        )

    def number(self) -> float:
        t = self.take("num", "a number")
        try:
            v = float(t.value.replace("_", ""))
        except ValueError:
            raise self.line.error(f"bad number {t.value!r}", t.column) from None
        if not math.isfinite(v):
            raise self.line.error(f"number {t.value!r} is not finite", t.column)
        return v

    def args(self, allow_pairs: bool) -> list[float | tuple[float, float]]:
        self.take("(", "'('")
        out: list[float | tuple[float, float]] = []
        t = self.peek()
        if t is not None and t.kind == ")":
            self.i += 1
            return out
        while True:
            t = self.peek()
            if allow_pairs and t is not None and t.kind == "(":
                self.i += 1
                x = self.number()
                self.take(",", "','")
                y = self.number()
                self.take(")", "')'")
                out.append((x, y))
            else:
                out.append(self.number())
            t = self.take(",", "',' or ')'") if self.peek_is(",") else self.take(")", "')'")
            if t.kind == ")":
                return out

    def peek_is(self, kind: str) -> bool:
        t = self.peek()
        return t is not None and t.kind == kind

    def shape(self, name: Tok) -> Region:
        args = self.args(allow_pairs=name.value == "polygon")
        col = name.column
        try:
            if name.value == "disc":
                nums = [float(a) for a in args if not isinstance(a, tuple)]
                if len(nums) < 2:
                    raise ValueError("disc(x, y, r) needs a centre and a radius")
                return Disc(tuple(nums[:-1]), nums[-1])
            if name.value == "box":
                nums = [float(a) for a in args if not isinstance(a, tuple)]
                if len(nums) < 2 or len(nums) % 2:
                    raise ValueError(
                        "box(xmin, ymin, xmax, ymax) needs the lower then the upper corner"
                    )
                half = len(nums) // 2
                return Box(tuple(nums[:half]), tuple(nums[half:]))
            pairs = [a for a in args if isinstance(a, tuple)]
            flat = [a for a in args if not isinstance(a, tuple)]
            if pairs and flat:
                raise ValueError("polygon vertices: write all as (x, y) or all as x, y, ...")
            if flat:
                if len(flat) % 2:
                    raise ValueError("polygon needs an even count of coordinates")
                pairs = list(zip(flat[0::2], flat[1::2], strict=True))
            return Polygon(tuple(pairs))
        except (ValueError, TypeError, LtlsynthError) as exc:
            msg = exc.message if isinstance(exc, LtlsynthError) else str(exc)
            raise self.line.error(f"bad {name.value}: {msg}", col) from None

    def build(self, cls: type, parts: tuple[Region, ...]) -> Region:
        try:
            return cls(parts)
        except (ValueError, TypeError) as exc:
            raise self.line.error(f"bad region: {exc}", self.toks[0].column) from None


def region_text(r: Region) -> str:
    if isinstance(r, Disc):
        return f"disc({', '.join(map(repr, (*r.center, r.radius)))})"
    if isinstance(r, Box):
        return f"box({', '.join(map(repr, (*r.lo, *r.hi)))})"
    if isinstance(r, Polygon):
        return "polygon(" + ", ".join(f"({x!r}, {y!r})" for x, y in r.vertices) + ")"
    if isinstance(r, Union):
        return " | ".join(
            f"({region_text(p)})" if isinstance(p, Union) else region_text(p) for p in r.parts
        )
    if isinstance(r, Intersection):
        return " & ".join(
            f"({region_text(p)})" if isinstance(p, Union | Intersection) else region_text(p)
            for p in r.parts
        )
    if isinstance(r, Complement):
        inner = region_text(r.region)
        simple = isinstance(r.region, Disc | Box | Polygon | Complement)
        return "!" + (inner if simple else f"({inner})")
    raise SpecError(f"a {type(r).__name__} region cannot be written inline")
