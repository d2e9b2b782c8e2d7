"""An interrupted parallel command stops its workers and leaves no warnings behind.

``timeout`` and ``kill`` send SIGTERM; Python's default for it ends the driver at once, which
orphaned a process pool's workers and made multiprocessing's resource tracker report leaked
semaphores (seen on ``bench table1 --quick`` killed after minutes).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _children(pid: int) -> set[int]:
    out = set()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(stat[1]) == pid:
            out.add(int(d.name))
    return out


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
def test_sigterm_stops_a_sweeps_pool_without_leaks(tmp_path: Path) -> None:
    """Would catch SIGTERM ending the driver without unwinding (orphaned workers, the
    resource tracker's "leaked semaphore" warning) or the pool waiting for its running jobs."""
    cmd = [sys.executable, "-m", "ltlsynth", "sweep", "mars_exp1", "--seeds", "0..40"]
    cmd += ["--workers", "2", "-o", str(tmp_path / "sweep")]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    err_path = tmp_path / "stderr.txt"
    err_file = err_path.open("wb")
    proc = subprocess.Popen(cmd, stderr=err_file, stdout=subprocess.DEVNULL, env=env)
    workers: set[int] = set()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(workers) < 2 and proc.poll() is None:
        time.sleep(0.5)
        workers = _children(proc.pid)
    assert proc.poll() is None, f"the sweep ended early: {err_path.read_text()[-2000:]}"
    time.sleep(2.0)  # the workers are in their jobs now
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("the sweep did not stop within 30 s of SIGTERM") from None
    finally:
        err_file.close()
    # the workers and the resource tracker end within moments of the driver
    alive = sorted(workers)
    for _ in range(50):
        alive = [w for w in alive if _running(w)]
        if not alive:
            break
        time.sleep(0.2)
    for w in alive:  # never leave a planted failure's orphans running
        with contextlib.suppress(OSError):
            os.kill(w, signal.SIGKILL)
    assert proc.returncode == 128 + signal.SIGTERM
    text = err_path.read_text(errors="replace")
    assert "leaked" not in text and "Traceback" not in text, text
    assert alive == [], "workers outlived the driver"
