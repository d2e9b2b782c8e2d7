"""Tests of ``ltlsynth crosscheck`` through click's runner."""

from __future__ import annotations

import json
import shutil
import sys
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner

from ltlsynth.cli import main

needs_spin = pytest.mark.skipif(shutil.which("spin") is None, reason="spin is not installed")


def run(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(main, ["crosscheck", "-q", *args])


@needs_spin
def test_agreeing_tools_exit_0_and_print_the_table(tmp_path: Path) -> None:
    formulas = tmp_path / "f.ltl"
    formulas.write_text("# two formulas\nG(a -> F b)\na U b\n")
    csv_path, json_path = tmp_path / "out.csv", tmp_path / "out.json"
    r = run(
        "-F", str(formulas), "-f", "F G a",
        "--tool", "spin", "--tool", "ours=ltlsynth:nba",
        "--lassos", "5", "--csv", str(csv_path), "--json", str(json_path),
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "No problem detected." in r.output and "3 formula(s) checked" in r.output
    assert "ours" in r.output and "spin" in r.output
    assert len(csv_path.read_text().splitlines()) == 1 + 3 * 2 * 2
    assert json.loads(json_path.read_text())["ok"] is True


@needs_spin
def test_planted_bug_exits_1_with_a_counterexample(tmp_path: Path) -> None:
    script = tmp_path / "bad.py"
    script.write_text(
        textwrap.dedent(
            """
            import subprocess, sys
            f = sys.argv[1]
            out = subprocess.run(["spin", "-f", f], capture_output=True, text=True).stdout
            sys.stdout.write(out.replace("accept_", "plain_") if f.startswith("!") else out)
            """
        )
    )
    r = run("-f", "G(a -> F b)", "--tool", "spin", "--tool", f"bad={sys.executable} {script} %s")
    assert r.exit_code == 1, r.output
    assert "word: " in r.output and "formula: G (a -> F b)" in r.output
    assert "N(bad)" in r.output
    assert "problem(s) detected" in r.output


def test_grind_prints_the_smallest_failing_formula(tmp_path: Path) -> None:
    # a "translator" that ignores its input: right for G a, wrong for anything bigger
    r = run(
        "-f", "G(a & (b | c))", "--tool", "ltlsynth:tgba",
        "--tool", "const=echo 'never { accept_init: if :: (a) -> goto accept_init fi; }'",
        "--lassos", "5", "--grind",
    )  # fmt: skip
    assert r.exit_code == 1
    assert "grind: smallest failing mutation of G (a & (b | c)) is" in r.output


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["-f", "a U", "--tool", "ltlsynth:nba"], "-f:1:"),
        (["--tool", "ltlsynth:nba"], "give formulas"),
        (["-f", "a"], "at least one --tool"),
        (["-f", "a", "--tool", "ltlsynth:dra"], "unknown built-in"),
        (["-F", "/nonexistent/f.ltl", "--tool", "ltlsynth:nba"], "cannot read"),
        (["-f", "a", "--tool", "x=true", "--tool", "x=false"], "same name"),
        (["-f", "a", "--tool", "ltlsynth:nba", "--lassos", "-1"], "lassos"),
    ],
)
def test_usage_and_input_errors_exit_2(args: list[str], fragment: str) -> None:
    r = run(*args)
    assert r.exit_code == 2, r.output
    assert fragment in r.output


def test_broken_tool_is_reported_not_raised() -> None:
    r = run("-f", "F a", "--tool", "ltlsynth:tgba", "--tool", "broken=exit 7", "--lassos", "2")
    assert r.exit_code == 1
    assert "P(broken): exit: exit code 7" in r.output
    assert "Traceback" not in r.output


_G_A = """HOA: v1
States: 1
Start: 0
AP: 1 "a"
acc-name: Buchi
Acceptance: 1 Inf(0)
--BODY--
State: 0 {0}
[0] 0
--END--
"""

_F_NOT_A = """HOA: v1
States: 2
Start: 0
AP: 1 "a"
acc-name: Buchi
Acceptance: 1 Inf(0)
--BODY--
State: 0
[0] 0
[!0] 1
State: 1 {0}
[t] 1
--END--
"""


def test_a_tool_named_by_a_relative_path_runs_in_the_callers_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Broken when tools run in a temporary folder: "./my-ltl2ba: not found", exit 1.
    script = tmp_path / "my-ltl2ba"
    script.write_text(
        "#!/bin/sh\n"
        f"case \"$1\" in\n  'G a') cat <<'E'\n{_G_A}E\n;;\n  *) cat <<'E'\n{_F_NOT_A}E\n;;\nesac\n"
    )
    script.chmod(0o755)
    (tmp_path / "formulas.ltl").write_text("G a\n")
    monkeypatch.chdir(tmp_path)
    r = run("-F", "formulas.ltl", "--tool", "ltlsynth:ldba", "--tool", "mine=./my-ltl2ba %f >%O")
    assert r.exit_code == 0, r.output
    assert "No problem detected." in r.output
    assert "mine" in r.output
