"""Fuzzing the parser: any text gives a Formula or a ParseError, never another exception.

The default run is a moderate hypothesis search; ``pytest -m slow`` adds a seeded run over
10^5 random and mutated inputs.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.errors import ParseError, ResourceLimitError
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.parser import parse, parse_lines
from ltlsynth.ltl.printer import to_spot, to_unicode
from ltlsynth.testing.strategies import formulas

# Pieces of the syntax, so random concatenations get past the first token often.
_PIECES = [
    *"()!~&|^*+\"\\ \t\n#=[]{};:,.0123456789$",
    *"abcpqxyzFGXURVWMtf_",
    "&&", "||", "->", "=>", "<->", "<=>", "<>", "[]", "xor", "true", "false", "TRUE",
    "/*", "*/", "=0", "=1", "X[", "F[", "G[", "..", "|->", "[*", "##", "\0", "é", "□", "◇",
    "○", "¬", "∧", "∨", "→", "↔", "⊕", "GF", "FG", "aUb", "p0",
]  # fmt: skip
_CHARSET = "".join(sorted({ch for p in _PIECES for ch in p}))


def _check(text: str) -> None:
    try:
        f = parse(text)
    except ParseError as err:
        assert err.line is not None and err.line >= 1
        assert err.column is not None and err.column >= 1
        assert err.message
        assert "\n" not in err.one_line()
        err.caret()  # must not raise
        return
    assert isinstance(f, Formula)
    # whatever parses prints back to the same formula
    assert parse(to_spot(f)) == f


@given(st.text(max_size=40))
def test_random_text(text: str) -> None:
    _check(text)


@given(st.lists(st.sampled_from(_PIECES), max_size=25).map("".join))
def test_random_token_soup(text: str) -> None:
    _check(text)


_EDIT = st.tuples(
    st.sampled_from(["insert", "delete", "replace"]),
    st.integers(0, 10_000),
    st.sampled_from(_PIECES),
)


@given(formulas(max_depth=4), st.lists(_EDIT, min_size=1, max_size=4), st.booleans())
def test_mutated_formulas(f: Formula, edits: list[tuple[str, int, str]], uni: bool) -> None:
    text = to_unicode(f) if uni else to_spot(f)
    for op, where, piece in edits:
        text = _mutate(text, op, where, piece)
    _check(text)


@given(st.text(max_size=60))
def test_random_lines(text: str) -> None:
    try:
        result = parse_lines(text, source="fuzz.ltl")
    except ParseError as err:
        assert err.source == "fuzz.ltl" and err.line is not None
        return
    assert all(isinstance(f, Formula) for f in result)


def _mutate(text: str, op: str, where: int, piece: str) -> str:
    i = where % (len(text) + 1)
    if op == "insert":
        return text[:i] + piece + text[i:]
    if op == "delete":
        return text[:i] + text[i + 1 :]
    return text[:i] + piece + text[i + 1 :]


def _random_formula(rng: random.Random, depth: int) -> str:
    if depth == 0 or rng.random() < 0.2:
        return rng.choice(["a", "b", "c", "true", "false", '"x y"'])
    if rng.random() < 0.4:
        return rng.choice(["!", "X ", "F ", "G "]) + "(" + _random_formula(rng, depth - 1) + ")"
    op = rng.choice(["&", "|", "->", "<->", "xor", "U", "R", "W", "M"])
    return f"({_random_formula(rng, depth - 1)}) {op} ({_random_formula(rng, depth - 1)})"


@pytest.mark.slow
def test_fuzz_100k() -> None:
    """10^5 seeded inputs: half random strings, half mutated printed formulas."""
    rng = random.Random(20240611)
    seeds = [_random_formula(rng, 5) for _ in range(200)]
    parsed = 0
    for k in range(100_000):
        if k % 2:
            length = rng.randint(0, 40)
            text = "".join(rng.choice(_PIECES) for _ in range(length))
            if rng.random() < 0.3:
                text = "".join(rng.choice(_CHARSET) for _ in range(length))
        else:
            text = rng.choice(seeds)
            for _ in range(rng.randint(1, 4)):
                text = _mutate(
                    text,
                    rng.choice(["insert", "delete", "replace"]),
                    rng.randrange(10_000),
                    rng.choice(_PIECES),
                )
        try:
            parse(text)
            parsed += 1
        except ParseError:
            pass
    assert 0 < parsed < 100_000


@settings(max_examples=20)
@given(st.integers(1, 3000), st.sampled_from(["(", "!", "X ", "G", "a U ", "F[1..2] "]))
def test_deep_prefixes(n: int, piece: str) -> None:
    text = piece * n + "a" + (")" * n if piece == "(" else "")
    if piece == "F[1..2] " and n >= 16:
        # The tree (what str() prints) doubles with every F[1..2]: refused before expanding.
        with pytest.raises(ResourceLimitError, match="expands its operand"):
            parse(text)
    else:
        assert isinstance(parse(text), Formula)
    with pytest.raises(ParseError):
        parse(piece * n)
