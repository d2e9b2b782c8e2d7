"""Exploration alone: experience samples until the first accepting-frontier hit, with and without
Go-Explore restarts (:mod:`ltlsynth.synth.explore`), on the task suite's specs.

Usage::

    python benchmarks/explore.py [--tasks NAME,...] [--spec PATH ...] [--seeds 5] [--cycles 40]
        [--share 0.5]

No learning: each cycle collects the learner's ``episodes x episode_length`` exploration
steps with its own settings (held, count-guided exploratory actions, ε = 1: what LCNFQ's
first cycle does, before any value is known), from the trainer's random stream, and the
count is the experience samples until some row of E first meets the accepting frontier
(the first reward: the learner learns nothing before it).  "restarts" adds the learner's
``--share`` of episodes (``go_explore``) started from the archive until then.  A dash: no hit
within ``--cycles`` cycles.  It isolates whether exploration *finds* the accepting
states from whether the learner then *learns* the way; ``benchmarks/tasks.py`` measures
both together.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def first_hit(path: Path, seed: int, share: float, cycles: int) -> int | None:
    """Samples until the first frontier hit of exploration alone (None: none in ``cycles``).

    ``share``: the share of episodes restarted from the archive (0: none).
    """
    from ltlsynth.pipeline import lcnfq_config
    from ltlsynth.spec import load_spec
    from ltlsynth.synth.experience import collect_episodes
    from ltlsynth.synth.lcnfq import Trainer

    spec = load_spec(path)
    product = spec.product()
    cfg = lcnfq_config(spec, seed=seed, go_explore=share)
    tr = Trainer(product, cfg)
    e = tr.experience
    for _ in range(cycles):
        collect_episodes(
            product,
            e,
            episodes=cfg.episodes,
            length=cfg.episode_length,
            epsilon=1.0,
            values=None,
            rng=tr.rng,
            hold=cfg.explore_hold,
            counts=tr._visit_counts(),
            uniform_share=cfg.explore_uniform,
            start=tr.explorer.starts(e, cfg.episodes, tr.rng),
        )
        hits = np.flatnonzero(e.r >= 0.5 * float(product.reward.M))
        if hits.size:
            return int(hits[0]) + 1
    return None


def main(argv: list[str] | None = None) -> int:
    """Print one row per task: samples to the first hit per seed, plain and with restarts."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from tasks import load_manifest

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default=None, help="comma-separated words of task names")
    ap.add_argument("--spec", action="append", default=[], help="another spec file")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=40)
    ap.add_argument("--share", type=float, default=0.5, help="restarted share of episodes")
    args = ap.parse_args(argv)
    tasks = [(t.name, t.path) for t in load_manifest()]
    if args.tasks:
        words = [w.strip() for w in args.tasks.split(",") if w.strip()]
        tasks = [t for t in tasks if any(w in t[0] for w in words)]
    tasks += [(Path(p).stem, Path(p)) for p in args.spec]
    seeds = list(range(args.seeds))
    print(
        f"Samples to the first accepting-frontier hit, exploration alone (seeds "
        f"{seeds[0]}..{seeds[-1]}, at most {args.cycles} cycles; -: none)"
    )
    print(
        "| task | plain | with restarts | found (plain / restarts) | median ratio, "
        "restarts / plain (seeds both found) |"
    )
    print("|---|---|---|---|---|")
    t0 = time.process_time()
    for name, path in tasks:
        try:
            plain = [first_hit(path, s, 0.0, args.cycles) for s in seeds]
            go = [first_hit(path, s, args.share, args.cycles) for s in seeds]
        except Exception as exc:  # a task whose env cannot load here (gymnasium missing)
            print(f"| {name} | skipped: {type(exc).__name__}: {exc} | | | |")
            continue
        def show(xs: list[int | None]) -> str:
            return " ".join("-" if x is None else str(x) for x in xs)

        both = [g / p for p, g in zip(plain, go, strict=True) if p is not None and g is not None]
        ratio = f"{statistics.median(both):.2f}" if both else "-"
        found = f"{sum(x is not None for x in plain)} / {sum(x is not None for x in go)}"
        print(f"| {name} | {show(plain)} | {show(go)} | {found} of {len(seeds)} | {ratio} |")
    print(f"\n{time.process_time() - t0:.0f} s CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
