"""Tests of the LBTT-format reader."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.language import accepts
from ltlsynth.automata.lbt import looks_like_lbtt, read_lbtt
from ltlsynth.errors import ParseError
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

needs_lbt = pytest.mark.skipif(shutil.which("lbt") is None, reason="lbt is not installed")

# lbt's output for "U p0 p1" (p0 U p1).
UNTIL = """4 1
0 1 -1
1 p0
2 p1
-1
1 0 -1
1 p0
2 p1
-1
2 0 0 -1
3 t
-1
3 0 0 -1
3 t
-1
"""


def lbt(text: str) -> str:
    return subprocess.run(
        ["lbt"], input=text + "\n", capture_output=True, text=True, check=True, timeout=30
    ).stdout


def test_state_based_until() -> None:
    assert looks_like_lbtt(UNTIL)
    a = read_lbtt(UNTIL)
    assert a.aps == ("p0", "p1") and a.num_states == 4 and a.num_sets == 1
    assert a.initial == (0,) and a.state_based
    # marks of a state sit on every edge leaving it
    assert all((e.src in (2, 3)) == bool(e.marks) for e in a.edges)
    assert accepts(a, [{"p0"}, {"p0"}], [{"p1"}])
    assert not accepts(a, [], [{"p0"}])


def test_transition_based_variant_and_prefix_operators() -> None:
    text = """2 2t
    7 1
    7 0 -1 i p0 "my ap"
    9 1 -1 & ! p0 ^ p0 t
    -1
    9 0
    7 1 -1 e p0 p0
    -1
    """
    a = read_lbtt(text)
    assert a.aps == ("p0", "my ap") and not a.state_based
    assert a.state_names == ("7", "9")
    assert accepts(a, [], [set(), set()])  # 7 -(set 0)-> 9 -(set 1)-> 7 ...
    assert not accepts(a, [], [{"p0"}])  # p0 -> "my ap" fails, no other edge on p0 alone


def test_zero_sets_accepts_every_run_and_empty_automaton() -> None:
    a = read_lbtt("1 0\n0 1 -1\n0 t\n-1\n")
    assert a.num_sets == 0 and accepts(a, [], [set()])
    empty = read_lbtt("0 0\n")
    assert empty.num_states == 0 and not accepts(empty, [], [set()])


@pytest.mark.parametrize(
    ("text", "line", "column", "fragment"),
    [
        ("x 1\n", 1, 1, "number of states"),
        ("1 1q\n", 1, 3, "acceptance sets"),
        ("1 1\n0 2 -1\n", 2, 3, "initial flag"),
        ("1 1\n0 1 -1\n5 t\n-1\n", 3, 1, "undeclared state"),
        ("1 1\n0 1 -1\n0 & t\n-1\n", 4, 1, "guard"),
        ("1 0\n0 1 0 -1\n0 t\n-1\n", 2, 5, "more than the declared"),
        ("1 0\n0 1 -1\n0 t\n-1\n3\n", 5, 1, "text after"),
        ("2 0\n0 1 -1\n-1\n0 0 -1\n-1\n", 4, 1, "declared twice"),
    ],
)
def test_errors_carry_line_and_column(text: str, line: int, column: int, fragment: str) -> None:
    with pytest.raises(ParseError) as info:
        read_lbtt(text, source="a.lbtt")
    assert (info.value.line, info.value.column) == (line, column)
    assert fragment in str(info.value)


def test_truncated_input() -> None:
    with pytest.raises(ParseError, match="end of input"):
        read_lbtt("2 1\n0 1 -1\n")


@needs_lbt
@settings(max_examples=40)
@given(
    f=formulas(("p0", "p1"), max_depth=3, operators=("!", "&", "|", "X", "F", "G", "U", "R")),
    words=st.lists(lasso_words(("p0", "p1"), 2, 3), min_size=5, max_size=5),
)
def test_lbt_automata_agree_with_semantics(f, words) -> None:  # type: ignore[no-untyped-def]
    from ltlsynth.ltl.printer import to_lbt

    a = read_lbtt(lbt(to_lbt(f)))
    for prefix, loop in words:
        assert accepts(a, prefix, loop) == holds(f, prefix, loop), (str(f), prefix, loop)
