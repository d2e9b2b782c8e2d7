"""``ltlsynth ltl``: printing, rewriting flags, classification, files, and errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from ltlsynth.cli import main
from ltlsynth.ltl.parser import parse


def run(*args: str, input: str | None = None):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(main, ["ltl", *args], input=input)


def test_prints_spot_by_default() -> None:
    result = run("GFa -> F(b & Xc)")
    assert result.exit_code == 0, result.output
    assert result.stdout == "G F a -> F (b & X c)\n"


def test_several_formulas_one_line_each() -> None:
    result = run("a U b", "[]<>a", "p=0")
    assert result.stdout.splitlines() == ["a U b", "G F a", "!p"]


@pytest.mark.parametrize(
    ("syntax", "expected"),
    [
        ("spot", "G F a -> F (b & X c)"),
        ("spin", "[] <> a -> <> (b && X c)"),
        ("unicode", "□◇a → ◇(b ∧ ○c)"),
        ("lbt", 'i G F "a" F & "b" X "c"'),
        (
            "latex",
            r"\mathsf{G} \mathsf{F} a \rightarrow \mathsf{F} \left(b \land \mathsf{X} c\right)",
        ),
    ],
)
def test_to(syntax: str, expected: str) -> None:
    result = run("G F a -> F (b & X c)", "--to", syntax)
    assert result.exit_code == 0, result.output
    assert result.stdout == expected + "\n"


def test_unknown_syntax_is_usage_error() -> None:
    result = run("a", "--to", "wring")
    assert result.exit_code == 2


def test_syntax_error_one_line_with_caret_exit_2() -> None:
    result = run("G F a -> F (b & X c")
    assert result.exit_code == 2
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert lines[0] == (
        "ltlsynth: error: <formula>:1:20: expected ')' to close the '(' at column 12, "
        "found end of formula"
    )
    assert lines[1:] == ["G F a -> F (b & X c", " " * 19 + "^"]
    assert "Traceback" not in result.output


def test_error_prints_nothing_else() -> None:
    result = run("a", "b &")
    assert result.exit_code == 2
    assert result.stdout == ""


def test_needs_input() -> None:
    result = run()
    assert result.exit_code == 2
    assert "FORMULA" in result.output


def test_file(tmp_path: Path) -> None:
    path = tmp_path / "f.ltl"
    path.write_text('# formulas\nGFa\n\n"x#y" U b  # trailing\nF c\n', encoding="utf-8")
    result = run("-F", str(path))
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == ["G F a", '"x#y" U b', "F c"]


def test_file_error_names_file_line_column(tmp_path: Path) -> None:
    path = tmp_path / "f.ltl"
    path.write_text("GFa\n\nG (b\n", encoding="utf-8")
    result = run("-F", str(path))
    assert result.exit_code == 2
    assert result.stderr.splitlines()[0].startswith(f"ltlsynth: error: {path}:3:5: expected ')'")
    assert result.stderr.splitlines()[1:] == ["G (b", "    ^"]


def test_missing_file(tmp_path: Path) -> None:
    result = run("-F", str(tmp_path / "nope.ltl"))
    assert result.exit_code == 2
    assert "cannot read file" in result.stderr


def test_stdin() -> None:
    result = run("-F", "-", input="a U b\nXa\n")
    assert result.stdout.splitlines() == ["a U b", "X a"]


def test_spin_bad_name_is_one_line_error() -> None:
    result = run('"A b" U c', "--to", "spin")
    assert result.exit_code == 2
    assert result.stderr.startswith("ltlsynth: error: atomic proposition 'A b'")


@pytest.fixture
def rewrite():  # type: ignore[no-untyped-def]
    return pytest.importorskip("ltlsynth.ltl.rewrite")


def test_nnf(rewrite) -> None:  # type: ignore[no-untyped-def]
    result = run("!(a U b)", "--nnf")
    assert result.exit_code == 0, result.output
    out = parse(result.stdout.strip())
    assert out == rewrite.nnf(parse("!(a U b)"))
    assert rewrite.is_nnf(out)


def test_simplify(rewrite) -> None:  # type: ignore[no-untyped-def]
    result = run("F F a", "G G b", "--simplify")
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == ["F a", "G b"]


def test_simplify_then_nnf(rewrite) -> None:  # type: ignore[no-untyped-def]
    text = "!(F F a)"
    result = run(text, "--simplify", "--nnf")
    assert parse(result.stdout.strip()) == rewrite.nnf(rewrite.simplify(parse(text)))


def test_classify(rewrite) -> None:  # type: ignore[no-untyped-def]
    """Catches --classify's columns losing their names (issue 24, item 8) or their values."""
    result = run("G a", "F a", "G F a", "--classify")
    assert result.exit_code == 0, result.output
    rows = [line.split("\t") for line in result.stdout.splitlines()]
    assert all(r[1].startswith("class: ") and r[2].startswith("properties: ") for r in rows)
    rows = [[r[0], r[1].removeprefix("class: "), r[2].removeprefix("properties: ")] for r in rows]
    assert [r[0] for r in rows] == ["G a", "F a", "G F a"]
    for row, text in zip(rows, ["G a", "F a", "G F a"], strict=True):
        c = rewrite.classify(parse(text))
        assert row[1] == c.hierarchy
        assert row[2] == (str(c) or "-")
    assert "safety" in rows[0][2].split(", ")
    assert "co-safety" in rows[1][2].split(", ")
    assert "GF(co-safety)" in rows[2][2]
