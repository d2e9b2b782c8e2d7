"""Progress a person can read: a bar on stderr with a count, a rate and the time left.

:class:`ProgressBar` draws with rich (loaded only when a bar is shown) and only when stderr
is a terminal and the command was not given ``-q``; otherwise it draws nothing, and
:meth:`ProgressBar.line` still prints its lines (so a log shows one line per cycle or job).
The estimate of the time left is rich's: the mean rate so far times what is left, shown only
once the total is known and a first step is done -- no estimate is printed that the work
has not measured.
"""

from __future__ import annotations

import sys
from typing import Any

import click

__all__ = ["ProgressBar"]


class ProgressBar:
    """A context manager: ``with ProgressBar("synth", total=40, unit="cycles") as bar: ...``."""

    def __init__(
        self, label: str, total: int | None = None, *, unit: str = "runs", enabled: bool = True
    ) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.enabled = enabled and sys.stderr.isatty()
        self._bar: Any = None
        self._task: Any = None
        self.done = 0

    def __enter__(self) -> ProgressBar:
        if self.enabled:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                ProgressColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.text import Text

            owner = self

            class Rate(ProgressColumn):
                def render(self, task: Any) -> Text:
                    unit = owner.unit
                    speed = task.finished_speed or task.speed
                    if speed is None:
                        return Text(f"– {unit}/s")
                    if speed >= 1:
                        return Text(f"{speed:,.1f} {unit}/s")
                    return Text(f"{1 / speed:,.1f} s per {unit.rstrip('s')}")

            self._bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                Rate(),
                TimeElapsedColumn(),
                TextColumn("left"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self._bar.__enter__()
            self._task = self._bar.add_task(self.label, total=self.total)
        return self

    def update(self, done: int, total: int | None = None) -> None:
        """Set the count done (and the total, when it becomes known)."""
        self.done = done
        if total is not None:
            self.total = total
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=self.total)

    def __call__(self, done: int, total: int | None = None) -> None:
        self.update(done, total)

    def advance(self, n: int = 1) -> None:
        """Count ``n`` more done."""
        self.update(self.done + n)

    def stage(self, label: str, unit: str, total: int | None = None) -> None:
        """Start the next stage of the work on the same bar (``run``: synth, then check)."""
        self.label, self.unit, self.total, self.done = label, unit, total, 0
        if self._bar is not None:
            self._bar.reset(self._task, total=total, description=label)

    def line(self, text: str) -> None:
        """Print a line on stderr (above the bar when one is drawn)."""
        if self._bar is not None:
            self._bar.console.print(text, markup=False, highlight=False)
        else:
            click.echo(text, err=True)

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None
