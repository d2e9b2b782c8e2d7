"""LCNFQ on the two Mars rover tasks of the paper, over several seeds, next to its figures.

Usage::

    python benchmarks/lcnfq_mars.py [--seeds 10] [--first-seed 0] [--runs 100] [--only exp1|exp2]
        [--jobs N] [--table] [--config KEY=VALUE ...]

For each of ``specs/mars_exp1.ltl`` and ``specs/mars_exp2.ltl`` and each seed
``first-seed .. first-seed + seeds - 1`` it runs
LCNFQ exactly as ``ltlsynth synth SPEC --seed S`` does (the pipeline's settings: the
engine's defaults and the spec's options, nothing of its own), then runs the greedy policy
on ``--runs`` fresh test runs (their own seed stream, not the ones the trainer used to pick
its policy) and counts successes: at least
one accepting-frontier hit within the spec's horizon and alive at the horizon (see
:mod:`ltlsynth.synth.lcnfq`).  It prints samples, cycles, training time, U(s0) and the
success rate as mean ± sd over the seeds, next to Table 1 of Hasanbeig, Abate, Kroening,
*Logically-Constrained Neural Fitted Q-iteration* (arXiv 1809.07823).

Two sample counts are printed: *samples*, the experience set (environment transitions
collected; the counterfactual product rows derived from them cost no environment step), and
*env steps*, every environment step the learner took, including its greedy test runs after
each cycle (they choose the kept policy and drive the stopping rule).  The paper's U(s0) is
on its own reward scale and discount, so it is printed for reference only.  Training time
here is wall-clock of the trainer on one torch thread (it includes the trainer's own greedy
test runs after each cycle).

``--jobs N`` trains N seeds at a time in a process pool (each worker with one torch thread
and ``OMP_NUM_THREADS=1``; the results do not depend on N).  ``--table`` also prints one row
per seed: fresh success, experience samples, env steps, cycles, time and the stop reason.
``--config KEY=VALUE`` (repeatable) overrides a field of
:class:`ltlsynth.synth.lcnfq.LcnfqConfig` for experiments (values are parsed as Python
literals: ``--config fit_clip=1.0 --config support_max=True``); without it the benchmark runs
exactly the product's defaults.
"""

from __future__ import annotations

import argparse
import ast
import os
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: Table 1 of the paper: samples, iterations, seconds, success.
PAPER = {
    "exp1": {"samples": 7168, "cycles": 40, "seconds": 95.64, "success": 0.99, "value": 0.0203},
    "exp2": {"samples": 2680, "cycles": 40, "seconds": 166.13, "success": 0.98, "value": 0.1094},
}


def run_one(
    name: str, seed: int, runs: int, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Train on one spec with one seed, exactly as ``ltlsynth synth SPEC --seed S`` does.

    ``overrides`` are :class:`~ltlsynth.synth.lcnfq.LcnfqConfig` fields (experiments only).
    """
    import torch

    from ltlsynth.pipeline import train_and_evaluate

    torch.set_num_threads(1)
    spec_path = ROOT / "specs" / f"mars_{name}.ltl"
    ev = train_and_evaluate(spec_path, seed=seed, fresh_runs=runs, **(overrides or {}))
    summary, out = ev.outcome.summary, ev.fresh
    assert out is not None
    seconds, cpu = ev.seconds, ev.cpu
    return {
        "name": name,
        "seed": seed,
        "samples": summary["samples"],
        "env_steps": summary["env_steps"],
        "cycles": summary["cycles"],
        "seconds": seconds,
        "cpu": cpu,
        "value": summary["value_s0"],
        "success": out.success_rate,
        "stop": summary.get("stop_reason", ""),
    }


def _run_job(job: tuple[str, int, int, dict[str, Any]]) -> dict[str, Any]:
    return run_one(*job)


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings to LcnfqConfig overrides (values as Python literals)."""
    from ltlsynth.synth.lcnfq import LcnfqConfig

    names = {f.name for f in fields(LcnfqConfig)}
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or key not in names:
            raise SystemExit(f"--config {item!r}: need KEY=VALUE with KEY a LcnfqConfig field")
        try:
            out[key] = ast.literal_eval(raw.strip())
        except (ValueError, SyntaxError):
            out[key] = raw.strip()
    return out


def per_seed_table(name: str, per: list[dict[str, Any]], threshold: float) -> str:
    """One markdown row per seed, and how many seeds reach ``threshold``."""
    lines = [
        f"### {name}",
        "",
        "| seed | success | experience samples | env steps | cycles | time (s) | CPU (s) | stop |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in per:
        mark = "" if r["success"] >= threshold - 1e-9 else "**"
        lines.append(
            f"| {r['seed']} | {mark}{100 * r['success']:.0f} %{mark} | {r['samples']} | "
            f"{r['env_steps']} | {r['cycles']} | {r['seconds']:.1f} | {r['cpu']:.1f} | "
            f"{r['stop']} |"
        )
    good = sum(r["success"] >= threshold - 1e-9 for r in per)
    lines.append("")
    lines.append(f"{good} of {len(per)} seeds reach >= {100 * threshold:.0f} %")
    return "\n".join(lines)


def fmt(values: list[float], spec: str) -> str:
    """``mean ± sd`` of ``values``."""
    m = statistics.fmean(values)
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{m:{spec}} ± {sd:{spec}}"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--only", choices=["exp1", "exp2"], default=None)
    ap.add_argument("--seed-list", default=None, help="comma-separated seeds (instead of --seeds)")
    ap.add_argument("--jobs", type=int, default=1, help="seeds trained at a time")
    ap.add_argument("--table", action="store_true", help="print one row per seed")
    ap.add_argument(
        "--config", action="append", default=[], metavar="KEY=VALUE", help="LcnfqConfig override"
    )
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    overrides = parse_overrides(args.config)
    names = [args.only] if args.only else ["exp1", "exp2"]
    seeds: list[int] = (
        [int(x) for x in args.seed_list.split(",")]
        if args.seed_list
        else list(range(args.first_seed, args.first_seed + args.seeds))
    )
    jobs = [(name, seed, args.runs, overrides) for name in names for seed in seeds]
    results: list[dict[str, Any]] = []
    if args.jobs > 1:
        os.environ["OMP_NUM_THREADS"] = "1"
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            for r in pool.map(_run_job, jobs):
                results.append(r)
                if args.verbose:
                    print(f"{r['name']} seed {r['seed']}: {r}", file=sys.stderr, flush=True)
    else:
        for job in jobs:
            r = _run_job(job)
            results.append(r)
            if args.verbose:
                print(f"{r['name']} seed {r['seed']}: {r}", file=sys.stderr, flush=True)
    rows = [(name, [r for r in results if r["name"] == name]) for name in names]
    if overrides:
        print(f"LcnfqConfig overrides: {overrides}")
    if args.table:
        for name, per in rows:
            print(per_seed_table(name, per, PAPER[name]["success"]))
            print()
    print(
        f"LCNFQ on the Mars tasks: seeds {seeds[0]}..{seeds[-1]}, greedy success over "
        f"{args.runs} runs"
    )
    print(
        f"{'':6} {'':6} {'samples':>16} {'env steps':>18} {'cycles':>12} {'time (s)':>14} "
        f"{'U(s0)':>16} {'success':>14}"
    )
    for name, per in rows:
        p = PAPER[name]
        col = {k: [r[k] for r in per] for k in ("samples", "env_steps", "cycles", "seconds", "cpu")}
        col |= {k: [r[k] for r in per] for k in ("value", "success")}
        print(
            f"{name:6} {'ours':6} {fmt(col['samples'], '.0f'):>16} "
            f"{fmt(col['env_steps'], '.0f'):>18} {fmt(col['cycles'], '.1f'):>12} "
            f"{fmt(col['seconds'], '.2f'):>14} {fmt(col['value'], '.4f'):>16} "
            f"{fmt([100 * s for s in col['success']], '.1f'):>12} %"
        )
        print(
            f"{'':6} {'paper':6} {p['samples']:>16} {p['samples']:>18} {p['cycles']:>12} "
            f"{p['seconds']:>14.2f} "
            f"{p['value']:>16.4f} {100 * p['success']:>12.0f} %"
        )
        speed = p["seconds"] / statistics.fmean(col["seconds"])
        worst = min(col["success"])
        slowest = max(col["seconds"])
        print(
            f"{'':6} speed-up {speed:.1f}x (mean time), slowest seed {slowest:.2f} s, "
            f"mean CPU {statistics.fmean(col['cpu']):.2f} s, "
            f"worst seed success {100 * worst:.0f} %"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
