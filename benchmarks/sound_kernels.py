"""Print the throughput of the sound interval kernels on the Melas map.

Usage::

    python benchmarks/sound_kernels.py [--pairs 100000] [--cell 0.5] [--naive 2000]

The workload is the interval abstraction's: ``--pairs`` (box, action) pairs on a grid of
``--cell``-km boxes around the mission area of ``mars-melas`` (the five actions in turn),
each with its candidate cells, the grid cells that meet its successor box (about 6-12 for
a move, 1-4 for "stay").  For each semantics (closed boxes, half-open boxes) the table gives
the vectorised ``MapEnv.interval_kernel`` over all pairs at once (pairs/s and entries/s),
and as the baseline in the same run a naive loop that calls it once per (box, action) pair
on the first ``--naive`` pairs, with the ratio.  ``box_labels`` on all the boxes is timed
too.  Timings are wall-clock: on a shared machine compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ltlsynth.envs.mars import melas


def workload(env, n_pairs: int, cell: float):
    """Source boxes, actions and candidate cells (grid cells meeting the successor box)."""
    area = np.array([env.spec.width, env.spec.height])
    side = math.ceil(math.sqrt(n_pairs / env.num_actions))
    x0, y0 = 180.0, 130.0
    xs = x0 + cell * np.arange(side)
    ys = y0 + cell * np.arange(side)
    lo = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    per_action = []
    for a in range(env.num_actions):
        m = min(len(lo), n_pairs // env.num_actions)
        blo, bhi = lo[:m], lo[:m] + cell
        slo, shi = env.successor_box(blo, bhi, a)
        ilo = np.floor(slo / cell).astype(np.int64)
        ihi = np.maximum(np.ceil(shi / cell).astype(np.int64), ilo + 1)
        counts = np.prod(ihi - ilo, axis=1)
        ptr = np.concatenate([[0], np.cumsum(counts)])
        cl = np.empty((ptr[-1], 2))
        for k in range(m):  # the grid cells of each successor box
            gx = np.arange(ilo[k, 0], ihi[k, 0])
            gy = np.arange(ilo[k, 1], ihi[k, 1])
            cl[ptr[k] : ptr[k + 1]] = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2) * cell
        ch = np.minimum(cl + cell, area)
        per_action.append((blo, bhi, ptr, cl, ch))
    return per_action


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=100_000)
    ap.add_argument("--cell", type=float, default=0.5)
    ap.add_argument("--naive", type=int, default=2000)
    args = ap.parse_args()
    env = melas()
    work = workload(env, args.pairs, args.cell)
    pairs = sum(len(w[0]) for w in work)
    entries = sum(len(w[3]) for w in work)
    print(
        f"mars-melas, {pairs} (box, action) pairs of {args.cell} km, {entries} entries "
        f"({entries / pairs:.1f} candidate cells per pair)\n"
    )
    print(
        f"{'semantics':<10} {'vectorised s':>13} {'pairs/s':>10} {'entries/s':>11} "
        f"{'naive pairs/s':>14} {'ratio':>7}"
    )
    for half_open in (False, True):
        t0 = time.perf_counter()
        for a, (blo, bhi, ptr, cl, ch) in enumerate(work):
            env.interval_kernel(blo, bhi, a, ptr, cl, ch, half_open=half_open)
        vec = time.perf_counter() - t0
        per = max(1, args.naive // len(work))
        t0 = time.perf_counter()
        done = 0
        for a, (blo, bhi, ptr, cl, ch) in enumerate(work):
            for k in range(min(per, len(blo))):
                sl = slice(ptr[k], ptr[k + 1])
                env.interval_kernel(
                    blo[k : k + 1],
                    bhi[k : k + 1],
                    a,
                    np.array([0, ptr[k + 1] - ptr[k]]),
                    cl[sl],
                    ch[sl],
                    half_open=half_open,
                )
                done += 1
        naive = done / (time.perf_counter() - t0)
        name = "half-open" if half_open else "closed"
        print(
            f"{name:<10} {vec:>13.2f} {pairs / vec:>10.0f} {entries / vec:>11.0f} "
            f"{naive:>14.0f} {pairs / vec / naive:>6.0f}x"
        )
    blo = np.concatenate([w[0] for w in work])
    t0 = time.perf_counter()
    env.box_labels(blo, blo + args.cell)
    lab = time.perf_counter() - t0
    print(f"\nbox_labels: {len(blo)} boxes in {lab:.2f} s ({len(blo) / lab:.0f} boxes/s)")


if __name__ == "__main__":
    main()
