"""The ``ltlsynth`` command line: a thin click group over the public API.

Subcommands live in their own modules and are imported only when invoked, so that e.g.
``ltlsynth translate`` never pays for importing torch.  Every :class:`LtlsynthError` becomes
one line on stderr and exit code 2 (``--debug`` re-raises it with its traceback).
"""

from __future__ import annotations

import contextlib
import importlib
import signal
import sys
from typing import Any

import click

from ltlsynth import limits
from ltlsynth.errors import LtlsynthError
from ltlsynth.trust import reset_trust, trust_env_module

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
    "autfilt": "ltlsynth.cli.autfilt_cmd:autfilt",
    "bench": "ltlsynth.cli.bench_cmd:bench",
    "specs": "ltlsynth.cli.specs_cmd:specs",
    "sweep": "ltlsynth.cli.sweep_cmd:sweep",
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on demand."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        return self._load(cmd_name)

    @staticmethod
    def _load(name: str) -> click.Command | None:
        target = COMMANDS.get(name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        module = importlib.import_module(module_name)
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
        except click.UsageError as exc:  # a bad option: one line too, with where to look
            where = exc.ctx.command_path if exc.ctx is not None else "ltlsynth"
            message = " ".join(exc.format_message().split())
            click.echo(f"ltlsynth: error: {where}: {message} (see --help)", err=True)
            sys.exit(2)
        finally:
            _reset_process_state()


def _reset_process_state() -> None:
    """Forget what options set process-wide (trusted modules, limits) after a command.

    One process may run several commands (tests, notebooks with CliRunner); an option of
    one must not carry over to the next.
    """
    reset_trust()
    limits = sys.modules.get("ltlsynth.limits")
    if limits is not None:
        limits.reset_defaults()


def _trust(ctx: click.Context, param: click.Parameter, values: tuple[str, ...]) -> None:
    try:
        for name in values:
            trust_env_module(name)
    except LtlsynthError as exc:
        raise click.BadParameter(exc.message) from None


def trust_env_option(f: Any) -> Any:
    """Add ``--trust-env-module MODULE`` (repeatable) to a command that loads specs or envs.

    Only the command line (or a Python caller) can trust a module; a spec or policy file
    naming ``module:factory`` is refused otherwise (``docs/security.md``).
    """
    return click.option(
        "--trust-env-module",
        "trust_env_modules",
        multiple=True,
        metavar="MODULE",
        expose_value=False,
        is_eager=True,
        callback=_trust,
        help="Allow specs and policies to use environments 'MODULE:factory' (repeatable); "
        "without it only registered environments and .toml maps load.",
    )(f)


def _set_limit(ctx: click.Context, param: click.Parameter, value: Any) -> None:
    if param.name == "limit_max_states":
        limits.set_defaults(max_states=value)
    elif param.name == "limit_max_edges":
        limits.set_defaults(max_edges=value)
    elif value == 0:
        limits.set_defaults(no_timeout=True)
    else:
        limits.set_defaults(timeout=value)


def limit_options(f: Any = None, *, states: bool = True, timeout: bool = True) -> Any:
    """Add ``--max-states``, ``--max-edges`` and ``--timeout`` to a command that translates.

    They set the defaults of every translation the command makes (:mod:`ltlsynth.limits`),
    also those deep inside the pipeline; ``states=False``/``timeout=False`` leave out an
    option a command already has under that name.
    """

    def deco(g: Any) -> Any:
        opts = []
        if states:
            opts.append(
                click.option(
                    "--max-states",
                    "limit_max_states",
                    type=click.IntRange(min=1),
                    default=limits.DEFAULT_MAX_STATES,
                    show_default=True,
                    expose_value=False,
                    callback=_set_limit,
                    help="Refuse a translation past this many automaton states.",
                )
            )
        opts.append(
            click.option(
                "--max-edges",
                "limit_max_edges",
                type=click.IntRange(min=1),
                default=limits.DEFAULT_MAX_EDGES,
                show_default=True,
                expose_value=False,
                callback=_set_limit,
                help="Refuse a translation past this many automaton edges.",
            )
        )
        if timeout:
            opts.append(
                click.option(
                    "--timeout",
                    "limit_timeout",
                    type=click.FloatRange(min=0, max=1e6),
                    default=limits.DEFAULT_TIMEOUT,
                    show_default=True,
                    expose_value=False,
                    callback=_set_limit,
                    help="CPU seconds one translation may take (0: no limit).",
                )
            )
        for opt in reversed(opts):
            g = opt(g)
        return g

    return deco if f is None else deco(f)


def _exit_on_sigterm() -> None:
    """Turn SIGTERM (``timeout``, ``kill``) into ``SystemExit(143)`` in the main thread.

    Python's default for SIGTERM ends the process at once: no ``finally`` runs, a process
    pool's workers are orphaned, and multiprocessing's resource tracker reports leaked
    semaphores.  As an exception it unwinds like Ctrl-C, so the executors stop their
    workers (:meth:`ltlsynth.scale.executor.Executor.__exit__`) and atomic writes leave no
    partial file.
    """
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        # ValueError: not the main thread (an embedding program's worker thread)
        with contextlib.suppress(ValueError):
            signal.signal(signal.SIGTERM, _sigterm)


def _sigterm(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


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
    _exit_on_sigterm()
