"""The CLI group: lazy subcommands, one-line errors with exit status 2, --debug."""

import sys
import types

import click
import pytest
from click.testing import CliRunner

from ltlsynth import cli
from ltlsynth.errors import ParseError, SpecError


@pytest.fixture
def failing_command(monkeypatch: pytest.MonkeyPatch) -> None:
    module = types.ModuleType("ltlsynth_test_fake_cmd")

    @click.command()
    @click.option("--parse", is_flag=True)
    def boom(parse: bool) -> None:
        if parse:
            raise ParseError("expected ')'", text="F (a", source="<formula>", line=1, column=5)
        raise SpecError("unknown environment 'mars'", source="x.ltl", line=3, column=7)

    module.boom = boom  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "ltlsynth_test_fake_cmd", module)
    monkeypatch.setitem(cli.COMMANDS, "boom", "ltlsynth_test_fake_cmd:boom")


def test_error_is_one_line_and_exit_2(failing_command: None) -> None:
    result = CliRunner().invoke(cli.main, ["boom"])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert lines == ["ltlsynth: error: x.ltl:3:7: unknown environment 'mars'"]
    assert "Traceback" not in result.output


def test_parse_error_has_caret(failing_command: None) -> None:
    result = CliRunner().invoke(cli.main, ["boom", "--parse"])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert lines[0] == "ltlsynth: error: <formula>:1:5: expected ')'"
    assert lines[1:] == ["F (a", "    ^"]


def test_debug_reraises(failing_command: None) -> None:
    result = CliRunner().invoke(cli.main, ["--debug", "boom"])
    assert isinstance(result.exception, SpecError)


def test_unknown_command_is_usage_error() -> None:
    result = CliRunner().invoke(cli.main, ["no-such-command"])
    assert result.exit_code == 2
    assert "No such command" in result.output


def test_version() -> None:
    result = CliRunner().invoke(cli.main, ["--version"])
    assert result.exit_code == 0 and "0.1.0" in result.output
