"""Print the speed and the tightness of the policy's possible actions on grid boxes.

Usage::

    python benchmarks/sound_actions.py POLICY.pt [--cells 2,1,0.5,0.25] [--splits 0,2]

For a trained policy (e.g. ``ltlsynth synth specs/mars_exp1.ltl --seed 0 -o /tmp/exp1.pt``)
``--boxes`` square boxes of each side (km) are placed uniformly on the map, each paired
with every automaton state that is not dead, and
:func:`ltlsynth.check.sound.actions.possible_actions` is run on all of them: boxes per
second, the share of boxes with one possible action, the mean number of possible actions,
and the ratio of its time to the baseline measured in the same run, ``policy.act`` at the
boxes' centres (one point per box; the sampled choice a box check replaces).  The machine
is shared: compare ratios, not absolute seconds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy")
    ap.add_argument("--cells", default="2,1,0.5,0.25")
    ap.add_argument("--splits", default="0,2")
    ap.add_argument("--boxes", type=int, default=10000, help="box positions per cell size")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from ltlsynth.check.run import policy_setup
    from ltlsynth.check.sound.actions import possible_actions
    from ltlsynth.policyfile import load_policy

    policy = load_policy(args.policy)
    setup = policy_setup(policy)
    product = setup.product
    env = product.env
    lo_env, hi_env = env.bounds()
    live = np.flatnonzero(~product.dead)
    labels = "box_labels" if hasattr(env, "box_labels") else "label_clearance at the centre"
    print(
        f"policy {args.policy}: {product.num_q} automaton states ({live.size} live), "
        f"{policy.num_actions} actions, idle rule {policy.idle_action is not None}, "
        f"correction {policy.correction is not None}; letters from {labels}"
    )
    head = f"{'cell':>6} {'splits':>6} {'boxes':>8} {'boxes/s':>10} {'one action':>10} "
    head += f"{'mean':>5} {'x act':>7}"
    print(head)
    for cell in [float(c) for c in args.cells.split(",")]:
        rng = np.random.default_rng(args.seed)
        g = rng.uniform(lo_env, np.maximum(hi_env - cell, lo_env), size=(args.boxes, 2))
        lo = np.repeat(g, live.size, axis=0)
        hi = np.minimum(lo + cell, hi_env)
        qs = np.tile(live, len(g))
        centre = (lo + hi) / 2
        t0 = time.perf_counter()
        policy.act(centre, qs)
        base = time.perf_counter() - t0
        for splits in [int(s) for s in args.splits.split(",")]:
            t0 = time.perf_counter()
            res = possible_actions(policy, product, lo, hi, qs, splits=splits)
            dt = time.perf_counter() - t0
            print(
                f"{cell:>6g} {splits:>6d} {len(qs):>8d} {len(qs) / dt:>10.0f} "
                f"{res.exact.mean():>10.3f} {res.mask.sum(axis=1).mean():>5.2f} "
                f"{dt / base:>7.1f}"
            )


if __name__ == "__main__":
    main()
