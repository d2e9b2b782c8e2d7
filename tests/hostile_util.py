"""Run ltlsynth on hostile inputs under a memory and time limit (helpers for the tests).

Each command runs in a subprocess whose address space is capped with
``resource.setrlimit(RLIMIT_AS)``: an input that blows up memory then fails inside the child
(a MemoryError traceback, or a kill) instead of taking the machine down, and the test sees
it as a failure.  The result says whether the command refused cleanly: exit status 2, one
line on stderr, no traceback.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The issue's aim: no input makes a command use more than 2 GB ...
MEMORY_LIMIT = 2 * 1024**3
#: ... or run more than 10 s before it finishes or refuses (plus the interpreter's start,
#: and torch's import for the learning commands, on a loaded machine).
TIME_LIMIT = 10.0


@dataclass
class Outcome:
    """What a command did: exit status, output, and wall time."""

    returncode: int
    stdout: str
    stderr: str
    seconds: float

    def refused_cleanly(self) -> bool:
        """Exit status 2, exactly one line on stderr, no traceback."""
        lines = self.stderr.strip().splitlines()
        return (
            self.returncode == 2
            and len(lines) == 1
            and lines[0].startswith("ltlsynth: error: ")
            and "Traceback" not in self.stderr
        )

    def explain(self) -> str:
        return f"rc={self.returncode} {self.seconds:.1f}s stderr={self.stderr[-600:]!r}"


def _limit_memory() -> None:  # runs in the child before exec
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run_cli(
    args: list[str],
    cwd: Path,
    *,
    stdin: str | None = None,
    time_limit: float = TIME_LIMIT,
    startup: float = 15.0,
) -> Outcome:
    """Run ``python -m ltlsynth ARGS`` under the memory limit; fail past the time limit."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO)
    env["OMP_NUM_THREADS"] = "1"
    start = time.monotonic()
    try:
        r = subprocess.run(
            [sys.executable, "-m", "ltlsynth", *args],
            cwd=cwd,
            env=env,
            input=stdin,
            capture_output=True,
            text=True,
            timeout=time_limit + startup,
            preexec_fn=_limit_memory,
        )
    except subprocess.TimeoutExpired as exc:
        return Outcome(-9, str(exc.stdout or ""), "timed out", time.monotonic() - start)
    return Outcome(r.returncode, r.stdout, r.stderr, time.monotonic() - start)


def run_python(code: str, *, time_limit: float = 60.0) -> subprocess.CompletedProcess[str]:
    """Run Python ``code`` in a child under the memory limit (for batches of API calls)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO)
    env["OMP_NUM_THREADS"] = "1"
    return subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=time_limit,
        preexec_fn=_limit_memory,
    )
