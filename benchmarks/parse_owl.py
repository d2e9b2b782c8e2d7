"""Parse every formula of the first column of a TSV table (e.g. Owl's owl-sizes.tsv).

Usage: python benchmarks/parse_owl.py PATH [--print-failures]

Prints how many formulas were read, parsed and failed, the total and per-formula parse time,
and checks that each parsed formula prints back to text that reparses to the same formula.
Exits with status 1 if any formula fails.  The header line is skipped.
"""

from __future__ import annotations

import argparse
import sys
import time

from ltlsynth.errors import ParseError
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.printer import to_spot


def main(argv: list[str] | None = None) -> int:
    """Parse the table named on the command line and print a summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("path", help="TSV file; formulas in the first column, one header line")
    ap.add_argument("--print-failures", action="store_true", help="list every failure")
    args = ap.parse_args(argv)
    try:
        with open(args.path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        print(f"parse_owl: cannot read {args.path}: {exc}", file=sys.stderr)
        return 2
    rows = [(n, line.split("\t")[0]) for n, line in enumerate(lines[1:], start=2) if line]
    failures: list[str] = []
    parsed = []
    start = time.perf_counter()
    for n, text in rows:
        try:
            parsed.append(parse(text, source=args.path, line=n))
        except ParseError as exc:
            failures.append(exc.one_line())
    elapsed = time.perf_counter() - start
    roundtrip_bad = sum(1 for f in parsed if parse(to_spot(f)) != f)
    sizes = [f.size() for f in parsed]
    print(f"file            {args.path}")
    print(f"formulas        {len(rows)}")
    print(f"parsed          {len(parsed)}")
    print(f"failed          {len(failures)}")
    print(f"round-trip bad  {roundtrip_bad}")
    if sizes:
        print(f"syntax nodes    max {max(sizes)}, mean {sum(sizes) / len(sizes):.1f}")
    per = elapsed / max(len(rows), 1) * 1e6
    print(f"parse time      {elapsed * 1e3:.1f} ms total, {per:.0f} µs/formula")
    for msg in failures if args.print_failures else failures[:10]:
        print(f"  FAIL {msg}")
    return 1 if failures or roundtrip_bad else 0


if __name__ == "__main__":
    sys.exit(main())
