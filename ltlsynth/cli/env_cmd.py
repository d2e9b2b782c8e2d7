"""``ltlsynth env``: show and list the environments."""

from __future__ import annotations

from pathlib import Path

import click

from ltlsynth.cli import trust_env_option
from ltlsynth.envs.plot import draw_env, summary
from ltlsynth.envs.registry import list_envs, load_env

__all__ = ["env"]


@click.group("env", context_settings={"show_default": True})
def env() -> None:
    """Show or list labelled environments (maps, small tasks)."""


@env.command("show")
@click.argument("ref")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Draw the map to this file (.svg, .png or .pdf) instead of printing a summary.",
)
@click.option("--title", help="Title of the drawing (default: the map's description).")
@trust_env_option
def show(ref: str, output: Path | None, title: str | None) -> None:
    """Describe environment REF (a registry name or a MAP.toml file), or draw it with -o."""
    environment = load_env(ref)
    if output is None:
        click.echo(summary(environment))
        return
    draw_env(environment, output, title=title)
    click.echo(f"wrote {output}")


@env.command("list")
def list_() -> None:
    """List the environments: bundled, and those installed packages declare (entry points)."""
    infos = list_envs()
    width = max(len(i.name) for i in infos)
    for info in infos:
        click.echo(f"{info.name:<{width}}  {info.description}")
