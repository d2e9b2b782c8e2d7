"""The command-line options that choose an executor: ``--workers K``, ``--ray``, ``--ray-address``.

Shared by ``ltlsynth check`` and ``ltlsynth sweep`` so that both spell them the same way.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import click

from ltlsynth.scale.executor import Executor, ScaleError, make_executor

__all__ = ["executor_from", "executor_options"]

F = TypeVar("F", bound=Callable[..., Any])


def executor_options(f: F) -> F:
    """Add ``--workers``, ``--ray`` and ``--ray-address`` to a click command."""
    f = click.option(
        "--ray-address",
        "ray_address",
        default=None,
        metavar="ADDR",
        help="Run the jobs on the Ray cluster at ADDR (host:port of `ray start --head`, "
        "or 'auto').",
    )(f)
    f = click.option(
        "--ray",
        "use_ray",
        is_flag=True,
        help="Run the jobs on a local Ray started here (--workers CPUs; needs ltlsynth[ray]).",
    )(f)
    f = click.option(
        "--workers",
        type=click.IntRange(min=1),
        default=None,
        help="Parallel workers: a process pool of K, or K CPUs of a local Ray with --ray "
        "[default: 1, in this process].",
    )(f)
    return f


def executor_from(workers: int | None, use_ray: bool, ray_address: str | None) -> Executor:
    """The executor of the options (close it when done; it is a context manager)."""
    if ray_address is not None and workers is not None:
        raise ScaleError("--workers sets a local Ray's CPUs; a cluster (--ray-address) has its own")
    return make_executor(workers, ray=use_ray, address=ray_address)
