"""Where LCNFQ's environment steps go: experience against model selection, per seed.

Usage::

    python benchmarks/lcnfq_selection_cost.py [--only exp1|exp2] [--seed-list 0,1,2]
        [--check-runs 1000] [--config KEY=VALUE ...] [--baseline]

For each Mars spec of the paper (``specs/mars_exp1.ltl``, ``specs/mars_exp2.ltl``) and each
seed it trains LCNFQ as ``ltlsynth synth SPEC --seed S`` does, then checks the kept policy
as ``ltlsynth check POLICY --runs 1000 --no-sound`` does (the H-bounded estimate, the
checker's own random stream).  It prints one row per seed: the experience samples, every
environment step, how the model-selection steps split (the cycles' test runs, the corrected
choice on the same draws, the confirmation runs, the exam at the stop), CPU seconds of the
training, and the checked success; then the mean per spec, and the ratio of the mean env
steps to the paper's LCNFQ sample count (Table 1 of Hasanbeig, Abate, Kroening,
arXiv 1809.07823: 7168 and 2680; the aim is at most 2).

``--baseline`` also trains every seed as the learner did before the sequential tests
(:data:`BASELINE`: the fixed blocks, three perfect cycles, and Exp 2's spec options of then),
in the same run, and prints both rows, so that before and after are figures of one machine
under one load.  ``--config KEY=VALUE`` (repeatable)
overrides a field of :class:`ltlsynth.synth.lcnfq.LcnfqConfig` (Python literals).
"""

from __future__ import annotations

import argparse
import ast
import statistics
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: The paper's LCNFQ sample counts (Table 1).
PAPER_SAMPLES = {"exp1": 7168, "exp2": 2680}

#: The learner before the sequential tests, per spec: fixed blocks of 20 + 100 runs each
#: cycle, three perfect cycles to stop, and Exp 2's two fit options that its spec set then.
BASELINE: dict[str, dict[str, Any]] = {
    "exp1": {"sequential": False, "stop_after_perfect": 3},
    "exp2": {"sequential": False, "stop_after_perfect": 3, "twin": True, "idle_rows": True},
}

PARTS = ("test", "corrected", "confirm", "exam")


def run_one(name: str, seed: int, check_runs: int, overrides: dict[str, Any]) -> dict[str, Any]:
    """Train on one Mars spec with one seed and check the kept policy (no sound bound)."""
    import torch

    from ltlsynth.pipeline import train_and_evaluate

    torch.set_num_threads(1)
    parts: dict[str, int] = {}

    def on_cycle(tr: Any, rec: Any) -> None:
        parts.update(tr.eval_parts)

    ev = train_and_evaluate(
        ROOT / "specs" / f"mars_{name}.ltl",
        seed=seed,
        check=True,
        check_runs=check_runs,
        check_options={"sound": False},
        on_cycle=on_cycle,
        **overrides,
    )
    s = ev.outcome.summary
    assert ev.certificate is not None
    return {
        "name": name,
        "seed": seed,
        "samples": int(s["samples"]),
        "env_steps": int(s["env_steps"]),
        **{p: parts.get(p, 0) for p in PARTS},
        "cpu": ev.cpu,
        "success": float(ev.certificate.estimate),
        "cycles": int(s["cycles"]),
    }


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` items as LcnfqConfig overrides (values as Python literals)."""
    from ltlsynth.synth.lcnfq import LcnfqConfig

    names = {f.name for f in fields(LcnfqConfig)}
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in names:
            raise SystemExit(f"--config {item!r}: need KEY=VALUE with KEY a LcnfqConfig field")
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
    return out


def table(rows: list[dict[str, Any]]) -> str:
    """The per-seed rows and the per-spec means, as a Markdown table."""
    head = (
        "| spec | config | seed | samples | env steps | test | corrected | confirm | exam "
        "| CPU s | success | cycles |"
    )
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['label']} | {r['seed']} | {r['samples']} | {r['env_steps']} | "
            + " | ".join(str(r[p]) for p in PARTS)
            + f" | {r['cpu']:.1f} | {100 * r['success']:.1f} % | {r['cycles']} |"
        )
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["name"], r["label"]), []).append(r)
    lines += [
        "",
        "| spec | config | seeds | mean samples | mean env steps | ÷ paper's samples "
        "| mean CPU s | mean success | seeds ≥ 99 % (exp1) / ≥ 98 % (exp2) |",
        "|" + "---|" * 9,
    ]
    for (name, label), rs in groups.items():
        steps = statistics.mean(r["env_steps"] for r in rs)
        bar = 0.99 if name == "exp1" else 0.98
        lines.append(
            f"| {name} | {label} | {len(rs)} | {statistics.mean(r['samples'] for r in rs):.0f} | "
            f"{steps:.0f} | {steps / PAPER_SAMPLES[name]:.2f} | "
            f"{statistics.mean(r['cpu'] for r in rs):.1f} | "
            f"{100 * statistics.mean(r['success'] for r in rs):.1f} % | "
            f"{sum(r['success'] >= bar for r in rs)} of {len(rs)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the seeds and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["exp1", "exp2"], default=None)
    ap.add_argument("--seed-list", default="0,1,2,3,4")
    ap.add_argument("--check-runs", type=int, default=1000)
    ap.add_argument("--baseline", action="store_true", help="also the fixed-block selection")
    ap.add_argument("--config", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    overrides = parse_overrides(args.config)
    seeds = [int(x) for x in args.seed_list.split(",") if x.strip()]
    names = [args.only] if args.only else ["exp1", "exp2"]
    rows = []
    for name in names:
        configs = [("default" if not overrides else "with --config", overrides)]
        if args.baseline:
            configs.insert(0, ("before", {**overrides, **BASELINE[name]}))
        for seed in seeds:
            for label, ov in configs:
                r = run_one(name, seed, args.check_runs, ov)
                r["label"] = label
                rows.append(r)
                print(
                    f"{name} {label} seed {seed}: {r['samples']} samples, "
                    f"{r['env_steps']} env steps, {r['cpu']:.1f} s, "
                    f"{100 * r['success']:.1f} %",
                    file=sys.stderr,
                    flush=True,
                )
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
