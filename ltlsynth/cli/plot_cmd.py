"""``ltlsynth plot``: draw a policy's training curve and, optionally, greedy runs on its map."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from ltlsynth import plotting
from ltlsynth.check.run import policy_env_loader
from ltlsynth.envs.plot import figure_path, save_figure
from ltlsynth.errors import LtlsynthError, PolicyError
from ltlsynth.policyfile import load_policy
from ltlsynth.product import Product
from ltlsynth.spec import parse_spec

__all__ = ["plot"]


def _product_of(policy: Any) -> Any:
    """Rebuild the policy's product: its spec's environment (regions included), its automaton."""
    # the policy's own map, never a file looked up on disk (docs/security.md)
    loader = policy_env_loader(policy)
    if policy.spec_text:
        spec = parse_spec(policy.spec_text, source=policy.spec_path or "<policy>", loader=loader)
        env = spec.load_env()
    elif policy.env_ref:
        env = loader(policy.env_ref, None)
    else:
        raise PolicyError("the policy names no environment to draw its runs in")
    product = Product(env, policy.automaton, policy.binding)
    policy.bind(product)
    return product


def _horizon(policy: Any) -> int:
    cfg = policy.config
    h = cfg.get("test_horizon") or cfg.get("episode_length") or 200
    return int(h)


@click.command("plot", context_settings={"show_default": True})
@click.argument("policy_file", metavar="POLICY", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Picture of the training curve (.png, .svg or .pdf; default: POLICY's name with "
    ".training.png).",
)
@click.option(
    "--trajectories",
    type=click.IntRange(min=0),
    default=0,
    help="Also draw this many greedy runs on the map, coloured by outcome (to OUTPUT's "
    "name with .trajectories in place of .training, or before its suffix).",
)
@click.option(
    "--horizon",
    type=click.IntRange(min=1),
    default=None,
    help="Steps of each drawn run (default: the policy's test horizon).",
)
@click.option("--seed", type=click.IntRange(min=0), default=0, help="Seed of the drawn runs.")
def plot(
    policy_file: Path, output: Path | None, trajectories: int, horizon: int | None, seed: int
) -> None:
    """Draw the training curve of POLICY (greedy success, U(s0), samples per cycle).

    See docs/reading-the-output.md for what the curves mean.
    """
    policy = load_policy(policy_file)
    if output is None:
        stem = policy_file.name.removesuffix(".pt").removesuffix(".policy")
        output = policy_file.with_name(stem + ".training.png")
    out, _ = figure_path(output)
    base = out.stem.removesuffix(".training")
    runs_out = out.with_name(f"{base}.trajectories{out.suffix}")
    gamma = policy.config.get("gamma")
    title = _formula_line(policy)
    fig = plotting.training_figure(
        policy.history, title=title, gamma=float(gamma) if gamma is not None else None
    )
    save_figure(fig, out)
    click.echo(f"wrote {out}")
    if trajectories:
        product = _product_of(policy)
        runs = plotting.greedy_runs(
            product,
            policy.act,
            trajectories,
            horizon or _horizon(policy),
            np.random.default_rng([seed, 3]),
        )
        fig = plotting.trajectories_figure(
            product.env, runs, title=f"{trajectories} greedy runs of {title}"
        )
        save_figure(fig, runs_out)
        click.echo(f"wrote {runs_out}")


def _formula_line(policy: Any) -> str:
    """The spec's formula as one line, else the automaton's name."""
    if policy.spec_text:
        try:
            return str(parse_spec(policy.spec_text, source="<policy>", resolve=False).formula)
        except LtlsynthError:
            pass
    return str(policy.automaton.name or policy.env_ref)
