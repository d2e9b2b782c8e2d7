"""Does stopping the confirmation at its first failed run change which policy LCNFQ keeps?

Usage::

    python benchmarks/lcnfq_confirm_stop.py [--only exp1|exp2] [--seeds 20] [--first-seed 0]
        [--seed-list 2,5,16]

For each Mars spec and seed it trains LCNFQ once with the default but ``confirm_stop`` off
(a candidate's 100 confirmation runs all go to the horizon) and the fixed-block selection
(``sequential=False``, three perfect cycles), recording every cycle's test and
confirmation runs with the step at which each run entered the sink.  Collection and fitting
do not depend on the evaluation (its runs draw from their own streams), so the cycles of a
training with ``confirm_stop`` are the same up to its stop.  The script replays the trainer's
keep and stop rules (the Wilson lower bound, later on ties; three perfect cycles; patience
once the budget is spent; the cycle budget) on both kinds of evidence:

- *full*: all test and confirmation runs (what the trainer did; checked against it);
- *stopped*: the test runs plus the confirmation runs that failed at the first step at
  which any did (``rollout(..., stop_at_failure=True)``), the steps after it not taken.

It prints per seed the kept cycle, the stopping cycle and all env steps under each, and
whether the kept policy is the same.  A "would run on" stop means the stopped evidence would
train past the default's last cycle, which this replay cannot show.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def cycle_evidence(trainer: Any, evals: list[Any]) -> list[dict[str, Any]]:
    """Per cycle: (successes, runs) and env steps of the evaluation, full and stopped."""
    cfg = trainer.config
    horizon, screen = cfg.horizon, cfg.test_runs
    out = []
    for rec, res in zip(trainer.history, evals, strict=True):
        succ = res.success
        full = (int(succ.sum()), int(succ.size))
        c = {"samples": rec.samples, "full": full, "stopped": full}
        c["steps_full"] = c["steps_stopped"] = res.steps
        if succ.size > screen:
            died = res.died_at[screen:]
            if (died >= 0).any():
                last = np.where(died >= 0, died, horizon - 1)  # the step each run ended on
                k = int(died[died >= 0].min())
                c["stopped"] = (int(succ[:screen].sum()), screen + int((died == k).sum()))
                cut = int((np.minimum(last, k) + 1).sum())
                c["steps_stopped"] = res.steps - int((last + 1).sum()) + cut
        out.append(c)
    return out


def replay(cfg: Any, cycles: list[dict[str, Any]], key: str) -> dict[str, Any]:
    """The trainer's keep and stop rules on the evidence ``key`` ("full" or "stopped")."""
    from ltlsynth.synth.lcnfq import wilson_lower

    best, kept, since, perfect, steps = -1.0, -1, 0, 0, 0
    for i, c in enumerate(cycles):
        wins, runs = c[key]
        score = wilson_lower(wins, runs, cfg.confidence_z)
        steps += c["steps_" + key]
        perfect += wins == runs
        since = 0 if score > best else since + 1
        if score >= best:
            best, kept = score, i
        spent = cfg.max_samples is None or c["samples"] >= cfg.max_samples
        stop = ""
        if cfg.stop_after_perfect is not None and perfect >= cfg.stop_after_perfect:
            stop = "perfect"
        elif spent and best > 0 and since >= cfg.patience:
            stop = "patience"
        elif i + 1 >= cfg.cycles:
            stop = "cycle budget"
        if stop:
            return {"kept": kept, "stop": i, "why": stop, "env_steps": c["samples"] + steps}
    last = cycles[-1]["samples"] + steps
    return {"kept": kept, "stop": len(cycles) - 1, "why": "would run on", "env_steps": last}


def run_seed(name: str, seed: int) -> dict[str, Any]:
    """Train one seed with the default and replay both rules."""
    import torch

    from ltlsynth.pipeline import lcnfq_config
    from ltlsynth.spec import load_spec
    from ltlsynth.synth.lcnfq import Trainer

    torch.set_num_threads(1)
    spec = load_spec(ROOT / "specs" / f"mars_{name}.ltl")
    # the full confirmation, whatever the default: the stopped one is replayed from it; the
    # replay is of the fixed blocks and three perfect cycles (the sequential selection's
    # costs: benchmarks/lcnfq_selection_cost.py)
    cfg = lcnfq_config(spec, seed=seed, confirm_stop=False, sequential=False, stop_after_perfect=3)
    trainer = Trainer(spec.product(), cfg)
    evals: list[Any] = []
    evaluate = trainer._evaluate

    def recording() -> Any:
        res = evaluate()
        evals.append(res)
        return res

    trainer._evaluate = recording  # type: ignore[method-assign]
    while not trainer.finished:
        trainer.step()
    cycles = cycle_evidence(trainer, evals)
    full = replay(trainer.config, cycles, "full")
    stopped = replay(trainer.config, cycles, "stopped")
    if (full["kept"], full["env_steps"]) != (trainer.best_cycle, trainer.result().env_steps):
        raise SystemExit(f"{name} seed {seed}: the replay does not reproduce the trainer")
    return {"name": name, "seed": seed, "full": full, "stopped": stopped}


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--seed-list", default=None, help="comma-separated seeds (instead of --seeds)")
    ap.add_argument("--only", choices=["exp1", "exp2"], default=None)
    args = ap.parse_args(argv)
    seeds = (
        [int(x) for x in args.seed_list.split(",")]
        if args.seed_list
        else list(range(args.first_seed, args.first_seed + args.seeds))
    )
    for name in [args.only] if args.only else ["exp1", "exp2"]:
        rows = []
        for seed in seeds:
            rows.append(run_seed(name, seed))
            print(f"{name} seed {seed} done", file=sys.stderr, flush=True)
        print(f"### {name}\n")
        print("| seed | kept (full) | kept (stopped) | stop cycle | env steps full | stopped |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            f, s = r["full"], r["stopped"]
            same = "" if f["kept"] == s["kept"] else " **differs**"
            print(
                f"| {r['seed']} | {f['kept']} | {s['kept']}{same} | {f['stop']} / {s['stop']}"
                f" ({s['why']}) | {f['env_steps']} | {s['env_steps']} |"
            )
        same = sum(r["full"]["kept"] == r["stopped"]["kept"] for r in rows)
        mf = statistics.fmean(r["full"]["env_steps"] for r in rows)
        ms = statistics.fmean(r["stopped"]["env_steps"] for r in rows)
        print(
            f"\nsame kept policy on {same} of {len(rows)} seeds; mean env steps {mf:.0f} -> "
            f"{ms:.0f} ({100 * (ms / mf - 1):+.1f} %)\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
