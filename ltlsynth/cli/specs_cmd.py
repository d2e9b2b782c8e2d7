"""``ltlsynth specs``: list the example specs bundled with the package, or print one."""

from __future__ import annotations

import click

from ltlsynth.data import bundled_spec, spec_names
from ltlsynth.spec import parse_spec

__all__ = ["specs"]


@click.command("specs")
@click.argument("name", required=False)
def specs(name: str | None) -> None:
    """List the bundled example specs, or print the text of spec NAME.

    A bundled spec runs by its name from any folder (``ltlsynth run mars_exp1``); to change
    one, save its text (``ltlsynth specs mars_exp1 > my.ltl``) and run the copy.
    """
    if name is not None:
        click.echo(bundled_spec(name).read_text(encoding="utf-8"), nl=False)
        return
    names = spec_names()
    width = max((len(n) for n in names), default=0)
    for n in names:
        spec = parse_spec(bundled_spec(n).read_text(encoding="utf-8"), n + ".ltl", resolve=False)
        click.echo(f"{n:<{width}}  env {spec.env_ref:<14} {spec.formula}")
