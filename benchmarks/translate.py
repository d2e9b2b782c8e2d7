"""Benchmark the LTL → LDBA translation against Owl's state counts.

An automaton whose language is empty is counted as 0 states, as Owl's asymmetric
construction outputs it (ours keeps one dead initial state: HOA readers and the product need
a start state); the summary says how many formulas that concerns.  The time per formula
includes that emptiness check.

Usage::

    python benchmarks/translate.py --owl PATH/owl-sizes.tsv [--formulas DIR] [--jobs N]
        [--slowest N] [--sizes-out SIZES.tsv] [--sizes-check SIZES.tsv]

The TSV has a header line and one formula per line with Owl's state counts per construction;
we compare our product-ready LDBA (``translate(f, kind="ldba")``) with the columns
``ldba.asymmetric`` and ``ldba.asymmetric.portfolio``.  Formulas are grouped by the
``*.ltl`` file of ``--formulas`` (default: ``formulas/`` next to the TSV) whose line parses to
the same formula, else by their top operator.  Prints totals, a per-family table, the formulas
where we are larger than Owl's portfolio, and our time per formula; when Spot's Python
bindings are installed (and ``--no-spot`` is not given), also Spot's ``ltl2tgba`` state count
and time per formula, measured in the same run (a size reference: Spot builds a
nondeterministic TGBA, not an LDBA).  ``--slowest N`` lists the N slowest formulas with the
CPU time of each stage of the portfolio (:mod:`ltlsynth.automata.profiling`: tableau, af's
asymmetric construction, subsets, semi-determinisation, products, minimisation, ...), so one
sees which construction is slow.  The time ratio is against Spot's deterministic parity
automata (``spot.translate(f, "deterministic", "parity")``, i.e. ``ltl2tgba -D -P``), CPU
seconds of both in the same run.  ``--sizes-out`` writes every automaton's states, letter
edges and jumps to a TSV (keep it outside the repository); ``--sizes-check`` compares a later
run with it and exits 1 if any automaton grew.  Exits 1 if any translation fails.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from multiprocessing import Pool
from pathlib import Path


def _spot(text: str) -> tuple[int | None, float]:
    """Spot's ``ltl2tgba`` (default options: small TGBA) states and time, or (None, 0)."""
    try:
        import spot
    except ImportError:
        return None, 0.0
    t0 = time.perf_counter()
    a = spot.translate(spot.formula(text))
    return a.num_states(), time.perf_counter() - t0


def _spot_parity(text: str) -> float:
    """CPU seconds of Spot's deterministic parity automaton (``ltl2tgba -D -P``), the
    baseline of the time ratio; 0 without Spot."""
    try:
        import spot
    except ImportError:
        return 0.0
    c0 = time.process_time()
    spot.translate(spot.formula(text), "deterministic", "parity")
    return time.process_time() - c0


#: Per formula: text, our states, seconds, error, Spot's states and seconds, stage seconds.
Result = tuple[str, int | None, float, str, int | None, float, dict[str, float]]


def _one(args: tuple[str, bool, bool]) -> Result:
    from ltlsynth.automata.language import is_empty
    from ltlsynth.automata.profiling import timed_stages
    from ltlsynth.automata.translate import translate
    from ltlsynth.ltl.parser import parse

    text, with_spot, staged = args
    stages: dict[str, float] = {}
    c0 = time.process_time()
    t0 = time.perf_counter()
    try:
        if staged:  # the portfolio's stages timed (ltlsynth.automata.profiling)
            with timed_stages() as tst:
                a = translate(parse(text), kind="ldba")
            stages = tst.seconds
        else:
            a = translate(parse(text), kind="ldba")
        ok = a.is_product_ready()
        err = "" if ok else "not product-ready"
        # Counted as Owl counts: an empty language has no state (ours keeps one dead
        # initial state, which HOA readers and the product need as a start).
        n: int | None = 0 if is_empty(a) else a.num_states
    except Exception as exc:
        n, err = None, f"{type(exc).__name__}: {exc}"
    dt = time.perf_counter() - t0
    cpu = time.process_time() - c0  # what one core spent: the figure a loaded machine keeps
    if staged:  # stage times are CPU seconds; so is this total (the list's "cpu")
        stages["other"] = max(0.0, cpu - sum(stages.values()))
    stages["cpu"] = cpu
    sn, st = _spot(text) if with_spot else (None, 0.0)
    if with_spot:
        stages["spot_parity_cpu"] = _spot_parity(text)
    if n is not None and not err:
        stages["edges"] = float(len(a.edges))
        stages["jumps"] = float(sum(len(j) for j in a.jumps_from))
        stages["states"] = float(a.num_states)
    return text, n, dt, err, sn, st, stages


def _families(formulas_dir: Path) -> dict[object, str]:
    from ltlsynth.ltl.parser import parse

    fam: dict[object, str] = {}
    if not formulas_dir.is_dir():
        return fam
    for path in sorted(formulas_dir.glob("*.ltl")):
        for line in path.read_text().splitlines():
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            try:
                fam.setdefault(parse(line), path.stem)
            except Exception:
                continue
    return fam


#: Entries of a result's stage dict that are not stage times.
_NOT_STAGES = ("cpu", "spot_parity_cpu", "edges", "jumps", "states")


def _sizes(results: list[Result]) -> dict[str, tuple[int, int, int]]:
    """Per formula: the automaton's states, letter edges and jumps (not Owl's count)."""
    out = {}
    for text, n, _, err, _, _, st in results:
        if n is not None and not err:
            out[text] = (int(st["states"]), int(st["edges"]), int(st["jumps"]))
    return out


def _write_sizes(path: Path, sizes: dict[str, tuple[int, int, int]]) -> None:
    lines = ["formula\tstates\tedges\tjumps"]
    lines += [f"{t}\t{a}\t{b}\t{c}" for t, (a, b, c) in sizes.items()]
    path.write_text("\n".join(lines) + "\n")


def _compare_sizes(path: Path, sizes: dict[str, tuple[int, int, int]]) -> int:
    """Print how the sizes compare with those recorded in ``path``; the number larger."""
    with path.open(newline="") as fh:
        before = {
            r["formula"]: (int(r["states"]), int(r["edges"]), int(r["jumps"]))
            for r in csv.DictReader(fh, delimiter="\t")
        }
    larger = [(t, before[t], now) for t, now in sizes.items() if t in before and now > before[t]]
    smaller = sum(1 for t, now in sizes.items() if t in before and now < before[t])
    same = sum(1 for t, now in sizes.items() if t in before and now == before[t])
    missing = sum(1 for t in before if t not in sizes)
    print(
        f"\nsizes against {path}: {same} the same, {smaller} smaller, {len(larger)} larger "
        f"(states, then edges, then jumps), {missing} recorded but not translated now"
    )
    for t, b, a in larger[:20]:
        print(f"  larger: {b} -> {a}  {t}")
    return len(larger)


def _print_slowest(results: list[Result], count: int) -> None:
    """The ``count`` slowest formulas: states, total and exclusive seconds per stage."""
    top = sorted(results, key=lambda r: -r[2])[:count]
    labels = sorted(
        {k for r in top for k in r[6] if k not in _NOT_STAGES},
        key=lambda k: -sum(r[6].get(k, 0) for r in top),
    )
    print(
        f"\nslowest {len(top)} formulas (wall seconds; then CPU seconds in all and per stage,"
        " exclusive; 'other' = the rest):"
    )
    head = " ".join(f"{k[:9]:>9}" for k in labels)
    print(f"{'wall':>6} {'states':>6} {'cpu':>6} {head}  formula")
    for text, n, dt, _, _, _, stages in top:
        cells = " ".join(f"{stages.get(k, 0.0):>9.3f}" for k in labels)
        cpu = stages.get("cpu", 0.0)
        print(f"{dt:>6.3f} {n if n is not None else '-':>6} {cpu:>6.3f} {cells}  {text}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--owl", required=True, type=Path, help="owl-sizes.tsv")
    ap.add_argument("--formulas", type=Path, default=None, help="directory of *.ltl files")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--larger", type=int, default=60, help="list at most this many formulas")
    ap.add_argument(
        "--no-spot",
        action="store_true",
        help="skip Spot's column (otherwise used when its Python bindings are installed)",
    )
    ap.add_argument(
        "--slowest",
        type=int,
        default=0,
        metavar="N",
        help="list the N slowest formulas with the time in each stage of the portfolio",
    )
    ap.add_argument(
        "--sizes-out", type=Path, help="write each automaton's states, edges, jumps (TSV)"
    )
    ap.add_argument(
        "--sizes-check",
        type=Path,
        help="compare with a --sizes-out file; exit 1 if any automaton is larger",
    )
    args = ap.parse_args(argv)

    from ltlsynth.ltl.parser import parse

    with args.owl.open(newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    texts = [r["formula"] for r in rows]
    fam_of = _families(args.formulas or args.owl.parent / "formulas")
    t_all = time.perf_counter()
    with_spot = not args.no_spot and _spot("a")[0] is not None
    work = [(t, with_spot, args.slowest > 0) for t in texts]
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            results = pool.map(_one, work, chunksize=4)
    else:
        results = [_one(w) for w in work]
    wall = time.perf_counter() - t_all

    fams: dict[str, list[int]] = {}
    totals = [0, 0, 0, 0]
    larger: list[tuple[str, int, int, int]] = []
    failures = []
    times = []
    spot_times = []
    for r, (text, n, dt, err, sn, st, _) in zip(rows, results, strict=True):
        times.append(dt)
        if n is None or err:
            failures.append((text, err))
            continue
        spot_times.append(st)
        asym, port = int(r["ldba.asymmetric"]), int(r["ldba.asymmetric.portfolio"])
        try:
            f = parse(text)
            fam = fam_of.get(f) or f"other:{type(f).__name__}"
        except Exception:
            fam = "other"
        acc = fams.setdefault(fam, [0, 0, 0, 0, 0, 0])
        acc[0] += 1
        acc[1] += n
        acc[2] += asym
        acc[3] += port
        acc[4] += n > port
        acc[5] += sn or 0
        totals[0] += n
        totals[1] += asym
        totals[2] += port
        totals[3] += sn or 0
        if n > port:
            larger.append((text, n, asym, port))

    n_empty = sum(1 for (_, n, _, err, *_) in results if n == 0 and not err)
    print(
        f"{len(rows)} formulas, {len(failures)} failed; {n_empty} with an empty language "
        "(counted 0 states: ours has one dead initial state there)"
    )
    sp = "spot.tgba" if with_spot else "(no spot)"
    print(
        f"{'family':<24} {'count':>5} {'ours':>7} {'owl.asym':>9} {'owl.port':>9} {'>port':>6}"
        f" {sp:>10}"
    )
    for fam in sorted(fams):
        c, o, a, p, g, s_ = fams[fam]
        print(f"{fam:<24} {c:>5} {o:>7} {a:>9} {p:>9} {g:>6} {s_ if with_spot else '-':>10}")
    n_larger = len(larger)
    print(
        f"{'TOTAL':<24} {len(rows) - len(failures):>5} {totals[0]:>7} {totals[1]:>9} {totals[2]:>9}"
        f" {n_larger:>6} {totals[3] if with_spot else '-':>10}"
    )
    print(
        "(spot.tgba: Spot's ltl2tgba default, a nondeterministic TGBA — not an LDBA, a "
        "reference for size only)"
    )
    print(f"\nformulas where we are larger than Owl's portfolio ({len(larger)}):")
    larger.sort(key=lambda x: x[2] - x[1] if False else x[3] - x[1])
    for text, n, a, p in larger[: args.larger]:
        print(f"  ours {n:>4}  asym {a:>4}  port {p:>4}  {text}")
    ts = sorted(times)
    cs = sorted(r[6]["cpu"] for r in results)
    print(
        f"\ntime per formula: median {statistics.median(ts) * 1000:.1f} ms, "
        f"max {ts[-1]:.2f} s, sum {sum(ts):.1f} s, wall {wall:.1f} s ({args.jobs} jobs)"
    )
    print(
        f"CPU time per formula (one core; the load does not inflate it): median "
        f"{statistics.median(cs) * 1000:.1f} ms, max {cs[-1]:.2f} s, "
        f"{sum(c > 0.5 for c in cs)} over 0.5 s"
    )
    if with_spot:
        ss = sorted(spot_times)
        print(
            f"Spot's time per formula: median {statistics.median(ss) * 1000:.1f} ms, "
            f"max {ss[-1]:.2f} s, sum {sum(ss):.1f} s"
        )
        par = sum(r[6].get("spot_parity_cpu", 0.0) for r in results)
        print(
            f"CPU for the whole table: ours {sum(cs):.1f} s, Spot's deterministic parity "
            f"automata (ltl2tgba -D -P) {par:.1f} s: ratio {sum(cs) / max(par, 1e-9):.2f}"
        )
    slow = [(dt, t) for (t, _, dt, _, _, _, _) in results if dt > 1.0]
    for dt, t in sorted(slow, reverse=True)[:10]:
        print(f"  {dt:.2f} s  {t}")
    if args.slowest:
        _print_slowest(results, args.slowest)
    sizes = _sizes(results)
    if args.sizes_out:
        _write_sizes(args.sizes_out, sizes)
        print(f"\nwrote the sizes of {len(sizes)} automata to {args.sizes_out}")
    grew = _compare_sizes(args.sizes_check, sizes) if args.sizes_check else 0
    if failures:
        print("\nfailures:")
        for text, err in failures:
            print(f"  {text}: {err}")
        return 1
    return 1 if grew else 0


if __name__ == "__main__":
    sys.exit(main())
