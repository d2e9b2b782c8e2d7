"""Every option of these commands with a default shows it in ``--help``."""

from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from ltlsynth.cli import LazyGroup, main

#: click >= 8.3 marks an option without a default by a sentinel (older versions by None).
_UNSET = getattr(click.core, "UNSET", None)

#: The commands whose options must show their defaults (the others' owners add theirs).
COMMANDS = [
    ("ltl",),
    ("translate",),
    ("env", "show"),
    ("env", "list"),
    ("crosscheck",),
    ("plot",),
    ("synth",),
    ("run",),
    ("check",),
    ("sweep",),
    ("autfilt",),
    ("bench", "table1"),
]


def _command(path: tuple[str, ...]) -> click.Command:
    cmd: click.Command = main
    for name in path:
        assert isinstance(cmd, click.Group)
        found = LazyGroup._load(name) if cmd is main else cmd.get_command(click.Context(cmd), name)
        assert found is not None, f"no command {' '.join(path)}"
        cmd = found
    return cmd


@pytest.mark.parametrize("path", COMMANDS, ids=" ".join)
def test_help_shows_every_default(path: tuple[str, ...]) -> None:
    # Fails when an option with a default is added without show_default (the docs and the
    # command line once disagreed on a default nobody could see).
    cmd = _command(path)
    r = CliRunner().invoke(main, [*path, "--help"], terminal_width=10_000, max_content_width=10_000)
    assert r.exit_code == 0, r.output
    lines = [x.strip() for x in r.output.splitlines()]
    for p in cmd.params:
        if not isinstance(p, click.Option) or p.hidden or p.multiple:
            continue
        default = p.get_default(click.Context(cmd), call=False)
        if default is None or default is _UNSET or (p.is_flag and default is False):
            continue
        i = next(i for i, x in enumerate(lines) if x.startswith(", ".join(p.opts)))
        # a long option column puts the help text on the next line
        line = " ".join(lines[i : i + 2]) if not lines[i + 1].startswith("-") else lines[i]
        assert "[default:" in line, f"{' '.join(path)} {p.opts[-1]} hides its default: {line}"
