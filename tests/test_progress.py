"""Progress a person can read (issue 24, item 3): a bar with a rate and the time left.

The bar is drawn only on a terminal (stderr a TTY) and never with ``-q``; its lines (one per
cycle or job) still reach a log.
"""

from __future__ import annotations

import io
import sys
import time

from click.testing import CliRunner

from ltlsynth.cli import main
from ltlsynth.data import bundled_spec
from ltlsynth.progress import ProgressBar


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_no_bar_off_a_terminal_but_the_lines_still_print(capsys):
    """Catches a bar drawn into a log (or lines lost without one)."""
    with ProgressBar("synth", total=3, unit="cycles") as bar:
        assert bar._bar is None
        bar.update(1)
        bar.line("cycle 1/3")
    assert capsys.readouterr().err == "cycle 1/3\n"


def test_on_a_terminal_the_bar_shows_count_rate_and_time_left(monkeypatch):
    """Catches a bar without a rate or an estimate of the time left."""
    fake = _Tty()
    monkeypatch.setattr(sys, "stderr", fake)
    with ProgressBar("check", total=10, unit="runs") as bar:
        assert bar._bar is not None
        for i in range(1, 6):
            time.sleep(0.01)
            bar.update(i)
        task = bar._bar.tasks[0]
        cells = [str(col.render(task)) for col in bar._bar.columns if hasattr(col, "render")]
    joined = " ".join(cells)
    assert "5/10" in joined
    assert "runs/s" in joined  # the rate
    assert any(":" in c for c in cells)  # elapsed and remaining as h:mm:ss
    assert task.time_remaining is not None  # an estimate once a step is measured


def test_disabled_with_quiet_even_on_a_terminal(monkeypatch):
    """Catches ``-q`` still drawing a bar."""
    monkeypatch.setattr(sys, "stderr", _Tty())
    with ProgressBar("sweep", total=2, unit="jobs", enabled=False) as bar:
        assert bar._bar is None


def test_synth_prints_a_line_per_cycle_and_none_with_quiet(tmp_path):
    """Catches synth's progress lines disappearing from logs, or ``-q`` not silencing them."""
    spec = str(bundled_spec("corridor_avoid_until"))
    args = ["synth", spec, "--cycles", "2", "--episodes", "1", "--hidden", "4", "--epochs", "1"]
    loud = CliRunner().invoke(main, [*args, "--allow-fail", "-o", str(tmp_path / "a.pt")])
    quiet = CliRunner().invoke(main, [*args, "--allow-fail", "-q", "-o", str(tmp_path / "b.pt")])
    assert loud.stderr.count("cycle ") >= 1 and "cycle " not in quiet.stderr
