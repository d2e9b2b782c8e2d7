"""The ``ltlsynth`` command line: a thin click group over the public API.

Subcommands live in their own modules and are imported only when invoked, so that e.g.
``ltlsynth translate`` never pays for importing torch.  Every :class:`LtlsynthError` becomes
one line on stderr and exit code 2 (``--debug`` re-raises it with its traceback).
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

import click

from ltlsynth.errors import LtlsynthError

#: command name -> "module:function" (a click.Command), imported on first use.
COMMANDS: dict[str, str] = {
    "ltl": "ltlsynth.cli.ltl_cmd:ltl",
    "translate": "ltlsynth.cli.translate_cmd:translate",
    "env": "ltlsynth.cli.env_cmd:env",
    "synth": "ltlsynth.cli.synth_cmd:synth",
    "run": "ltlsynth.cli.synth_cmd:run",
    "crosscheck": "ltlsynth.cli.crosscheck_cmd:crosscheck",
    "plot": "ltlsynth.cli.plot_cmd:plot",
    "check": "ltlsynth.cli.check_cmd:check",
    "report": "ltlsynth.cli.check_cmd:report",
    "sweep": "ltlsynth.cli.sweep_cmd:sweep",
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on demand."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(name for name in COMMANDS if self._load(name) is not None)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        return self._load(cmd_name)

    @staticmethod
    def _load(name: str) -> click.Command | None:
        target = COMMANDS.get(name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:  # not written yet
                return None
            raise
        cmd = getattr(module, attr)
        assert isinstance(cmd, click.Command)
        return cmd


class LtlsynthGroup(LazyGroup):
    """Turns :class:`LtlsynthError` into one line on stderr and exit status 2."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except LtlsynthError as exc:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            fail(exc)


def fail(exc: LtlsynthError) -> None:
    """Print ``exc`` as one line on stderr (with a caret line for parse errors) and exit 2."""
    click.echo(f"ltlsynth: error: {exc.one_line()}", err=True)
    caret = getattr(exc, "caret", None)
    if callable(caret) and caret():
        click.echo(caret(), err=True)
    sys.exit(2)


@click.group(cls=LtlsynthGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show tracebacks of ltlsynth's own errors.")
@click.version_option(package_name="ltlsynth")
@click.pass_context
def main(ctx: click.Context, debug: bool) -> None:
    """Synthesise and certify policies whose traces satisfy an LTL property."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
