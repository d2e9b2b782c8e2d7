"""Cross-check ltlsynth's translations against ``spin -f`` on the X-free formulas of a corpus.

Usage::

    python benchmarks/crosscheck_spin.py PATH [PATH ...] [--kinds ldba,tgba,nba] [--lassos K]

Each PATH is a formula file (one formula per line) or a directory whose ``*.ltl`` files are
read.  The files are read in place, never copied.  Formulas with ``X`` are skipped (spin's
default build has no next operator), as are formulas whose atoms spin cannot name.  Prints the
crosscheck summary table, the failures if any, and the wall-clock time; exits 1 on a failure.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ltlsynth import crosscheck as cc
from ltlsynth.errors import LtlsynthError
from ltlsynth.ltl.parser import parse_file
from ltlsynth.ltl.printer import to_spin


def _files(paths: list[str]) -> list[Path]:
    out: list[Path] = []
    for p in map(Path, paths):
        out.extend(sorted(p.glob("*.ltl")) if p.is_dir() else [p])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--kinds", default="ldba,tgba,nba")
    ap.add_argument("--lassos", type=int, default=20)
    ap.add_argument("--states", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--csv")
    ap.add_argument("-v", "--verbose", action="store_true", help="print each formula on stderr")
    args = ap.parse_args(argv)

    formulas, skipped_x, skipped_names = [], 0, 0
    for path in _files(args.paths):
        for f in parse_file(path):
            if any(n.kind == "X" for n in f.subformulas()):
                skipped_x += 1
                continue
            try:
                to_spin(f)
            except LtlsynthError:
                skipped_names += 1
                continue
            formulas.append(f)
    unique = list(dict.fromkeys(formulas))
    print(
        f"{len(unique)} distinct X-free formulas ({len(formulas)} lines; skipped {skipped_x} "
        f"with X, {skipped_names} with names spin cannot read)"
    )
    tools = [cc.Tool.builtin(k) for k in args.kinds.split(",") if k]
    tools.append(cc.Tool.parse("spin"))
    start = time.perf_counter()
    res = cc.crosscheck(
        unique,
        tools,
        lassos=args.lassos,
        state_space_size=args.states,
        seed=args.seed,
        timeout=args.timeout,
        progress=(lambda t: print(f"[{time.perf_counter() - start:7.1f}s] {t}", file=sys.stderr))
        if args.verbose
        else None,
    )
    elapsed = time.perf_counter() - start
    for x in res.failures:
        print(x.describe())
    print(cc.summary_table(res))
    print(f"wall-clock: {elapsed:.1f} s")
    if args.csv:
        cc.write_csv(res, args.csv)
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
