"""How long an ``ltlsynth`` command takes before and while it does a small job.

Prints the wall time (best and median of ``--repeat`` runs, hyperfine-style: one warm-up run
first) of ``python -c pass`` — the baseline, measured in the same run — and of
``ltlsynth translate 'a U b'`` and ``ltlsynth ltl 'a U b'``, with each command's ratio to
the baseline and its time above it.  Issue 25's aim: both commands under 0.15 s wall.
``python -c 'import numpy'`` is printed beside them for scale (the translation's small
automata need no numpy).  The package's bytecode is compiled first, as an installed
package's is: with ``PYTHONDONTWRITEBYTECODE`` set and stale ``__pycache__`` files every
run would otherwise recompile the changed modules and measure that.

    python benchmarks/startup.py [--repeat 20] [--before /path/to/reference/checkout]

With ``--importtime`` it also prints the ten slowest imports of ``ltlsynth translate``
(``python -X importtime``, cumulative microseconds).
"""

from __future__ import annotations

import argparse
import compileall
import os
import shutil
import statistics
import subprocess
import sys
import time


def _command() -> list[str]:
    exe = shutil.which("ltlsynth", path=os.path.dirname(sys.executable)) or shutil.which("ltlsynth")
    return [exe] if exe else [sys.executable, "-m", "ltlsynth"]


def _time(argv: list[str], repeat: int, env: dict[str, str] | None = None) -> list[float]:
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=env)  # warm-up (disk cache)
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=env)
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--importtime", action="store_true")
    ap.add_argument(
        "--before",
        metavar="REF",
        help="also time the two commands of the checkout at REF (python -m ltlsynth with "
        "PYTHONPATH=REF, its bytecode compiled too) and print this checkout's speed-up",
    )
    args = ap.parse_args()
    cmd = _command()
    import ltlsynth

    compileall.compile_dir(os.path.dirname(ltlsynth.__file__), quiet=1)
    rows = [
        ("python -c pass (baseline)", [sys.executable, "-c", "pass"]),
        ("python -c 'import numpy' (for scale)", [sys.executable, "-c", "import numpy"]),
        ("ltlsynth translate 'a U b'", [*cmd, "translate", "a U b"]),
        ("ltlsynth ltl 'a U b'", [*cmd, "ltl", "a U b"]),
    ]
    print("| command | best (s) | median (s) | × baseline (median) | above baseline (s) |")
    print("|---|---|---|---|---|")
    base = None
    for name, argv in rows:
        ts = _time(argv, args.repeat)
        best, med = min(ts), statistics.median(ts)
        base = med if base is None else base
        print(f"| {name} | {best:.3f} | {med:.3f} | {med / base:.1f} | {med - base:.3f} |")
    if args.before:
        compileall.compile_dir(os.path.join(args.before, "ltlsynth"), quiet=1)
        ref = {**os.environ, "PYTHONPATH": args.before}
        here = {**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(ltlsynth.__file__))}
        mod = [sys.executable, "-m", "ltlsynth"]
        print(f"\n| python -m ltlsynth … | {args.before} (median s) | this checkout | speed-up |")
        print("|---|---|---|---|")
        for sub in (["translate", "a U b"], ["ltl", "a U b"]):
            # alternating runs, so that a change in the machine's load hits both alike
            pairs = [
                (_time([*mod, *sub], 1, ref)[0], _time([*mod, *sub], 1, here)[0])
                for _ in range(args.repeat)
            ]
            t0 = statistics.median(p[0] for p in pairs)
            t1 = statistics.median(p[1] for p in pairs)
            print(f"| {' '.join(sub[:1])} '{sub[1]}' | {t0:.3f} | {t1:.3f} | {t0 / t1:.2f} |")
    if args.importtime:
        env = {**os.environ, "PYTHONPROFILEIMPORTTIME": "1"}
        r = subprocess.run(
            [*cmd, "translate", "a U b"], env=env, capture_output=True, text=True, check=True
        )
        lines = [ln for ln in r.stderr.splitlines() if ln.startswith("import time:")][1:]
        cum = sorted(lines, key=lambda ln: int(ln.split("|")[1]), reverse=True)[:10]
        print("\nslowest imports of ltlsynth translate (cumulative µs):")
        for ln in cum:
            print("  " + ln.split(":", 1)[1].strip())


if __name__ == "__main__":
    main()
