"""Run the README's tour line by line, as a new user would, and fail on any surprise.

Usage: ``python .ci/readme_tour.py README.md BIN_DIR`` -- BIN_DIR holds the ``ltlsynth``
of a fresh virtual environment made by the README's main install.  Each ``$`` line of the
first ``console`` block after "## A short tour" runs with bash in a scratch folder that has
the checkout's ``specs/`` beside it.  A line must exit 0 unless its comment names its
documented statuses (``# exit 2: …``, ``# …; exit 0 or 3``, ``exit 0, 3 or 4``); where the
README shows output under a line, the output must be exactly that.  Prints one line per
command with its status and time; exits 1 at the first surprise.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXIT_RE = re.compile(r"#.*?\bexit\s+((?:\d+(?:\s*,\s*|\s+or\s+)?)+)")


def tour(readme: str) -> list[tuple[str, list[str]]]:
    """The tour's commands, each with the output lines the README shows under it."""
    text = readme[readme.index("## A short tour") :]
    block = text[text.index("```console\n") + len("```console\n") :]
    block = block[: block.index("```")]
    out: list[tuple[str, list[str]]] = []
    for line in block.splitlines():
        if line.startswith("$ "):
            out.append((line[2:], []))
        elif out:
            out[-1][1].append(line)
    return out


def allowed(command: str) -> set[int]:
    """The exit statuses the command's comment documents (0 when it names none)."""
    m = EXIT_RE.search(command)
    return {int(x) for x in re.findall(r"\d+", m.group(1))} if m else {0}


def main() -> int:
    readme, bin_dir = Path(sys.argv[1]), Path(sys.argv[2]).resolve()
    root = readme.resolve().parent
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.setdefault("OMP_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory(prefix="ltlsynth-tour-") as tmp:
        os.symlink(root / "specs", Path(tmp) / "specs")
        for command, shown in tour(readme.read_text(encoding="utf-8")):
            t0 = time.perf_counter()
            r = subprocess.run(
                ["bash", "-c", command], cwd=tmp, env=env, capture_output=True, text=True
            )
            seconds = time.perf_counter() - t0
            ok = allowed(command)
            print(f"[{r.returncode}] {seconds:7.1f} s  $ {command}", flush=True)
            if r.returncode not in ok:
                print(f"tour: exit status {r.returncode}, documented {sorted(ok)}", file=sys.stderr)
                print(r.stdout[-4000:], r.stderr[-4000:], sep="\n", file=sys.stderr)
                return 1
            if shown and (r.stdout + r.stderr).splitlines() != shown:
                print("tour: the output differs from the README's:", file=sys.stderr)
                print(r.stdout + r.stderr, file=sys.stderr)
                return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
