"""Print the checker's pace against the product's, and (with --before) against an older checkout.

Usage::

    python benchmarks/check_pace.py --policy P.pt [--policy Q.pt] [--runs 10240] [--workers 2]
                                    [--before /path/to/reference/checkout] [--million]

For each policy the table gives, measured in the same run:

* ``product``: :mod:`benchmarks.product`'s batched figure (``N = 10^4`` runs, uniformly
  random actions, the policy's own automaton and environment; steps per CPU second), the
  ceiling a simulation of that product could reach;
* ``sim``: the checker's policy-in-the-loop simulation alone (:func:`ltlsynth.check.traces.
  simulate_chunks`, one job of eight 512-run chunks on one thread), steps per CPU second;
* ``check``: ``check_policy`` end to end with ``--runs`` runs on ``--workers`` processes
  (wall clock), and the time a 10^6-run certificate takes at that pace;
* with ``--before REF``: the same ``check_policy`` run by the checkout at ``REF`` (in a
  subprocess, on the same workers), its time, the speed-up,
  the simulation's pace there (``sim before``, in a fresh process) and the ratio of the
  two paces (``sim x``), and whether the two certificates are identical (every field but
  the date, the versions, every ``seconds`` field and the digest that covers them).  ``--no-sound``
  checks without the sound bound, whose refinement runs for a seconds budget (so its
  depth differs from run to run on a busy machine).  ``--million`` runs the 10^6-run
  certificate itself.  ``--runs 0`` prints the paces only, the 10^6-run column then
  being the simulation's CPU time on ``--workers`` cores (a projection, not a
  measurement).

Steps count ``N·H`` environment steps (dead runs included: the word goes on).  On a shared
machine compare the ratios within one run; CPU seconds are steadier than wall seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OMP_NUM_THREADS", "1")

_CERT = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
from ltlsynth.check.run import check_policy
from ltlsynth.scale.executor import make_executor
workers = int(sys.argv[4])
t0 = time.perf_counter()
kw = {"sound": False} if sys.argv[6] == "no-sound" else {}
with make_executor(workers if workers > 1 else None) as ex:
    c = check_policy(sys.argv[2], runs=int(sys.argv[3]), executor=ex, **kw)
wall = time.perf_counter() - t0
TIMES = ("created", "seconds", "sound_seconds", "versions", "content_sha256")
def strip(x):
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in TIMES}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x
json.dump({"wall": wall, "cert": strip(c.to_dict())}, open(sys.argv[5], "w"), sort_keys=True)
"""


def certificate(
    root: Path, policy: Path, runs: int, workers: int, sound: bool = True
) -> tuple[float, dict]:
    """``check_policy`` of the checkout at ``root`` in a fresh process: (wall s, certificate
    without its times: the date, every ``seconds`` field, the versions and the digest)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "c.json"
        env = dict(os.environ, PYTHONPATH=str(root))
        subprocess.run(
            [
                sys.executable,
                "-c",
                _CERT,
                str(root),
                str(policy),
                str(runs),
                str(workers),
                str(out),
                "sound" if sound else "no-sound",
            ],
            check=True,
            env=env,
            cwd=tmp,
        )
        got = json.loads(out.read_text())
    return float(got["wall"]), got["cert"]


_SIM = r"""
import sys
sys.path.insert(0, sys.argv[2])
import check_pace  # puts its own checkout first on the path: the reference goes before it
sys.path.insert(0, sys.argv[1])
import ltlsynth
assert ltlsynth.__file__.startswith(sys.argv[1]), ltlsynth.__file__
print(check_pace.sim_rate(check_pace.Path(sys.argv[3])))
"""


def sim_rate_at(root: Path, policy: Path) -> float:
    """:func:`sim_rate` of the checkout at ``root``, in a fresh process."""
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run(
        [sys.executable, "-c", _SIM, str(root), str(Path(__file__).parent), str(policy)],
        check=True,
        env=env,
        capture_output=True,
        text=True,
    ).stdout
    return float(out.strip().splitlines()[-1])


def sim_rate(policy: Path) -> float:
    """Steps per CPU second of one eight-chunk job of the checker's simulation."""
    import torch

    from ltlsynth.check.run import policy_setup
    from ltlsynth.check.traces import CHUNK, chunk_rng, simulate_chunks
    from ltlsynth.policyfile import load_policy

    torch.set_num_threads(1)
    pol = load_policy(policy)
    setup = policy_setup(pol)
    h = setup.spec.options.horizon
    chunks = [(CHUNK, chunk_rng(0, c), 0, c * CHUNK) for c in range(8)]
    kw = dict(aps=setup.aps, label_columns=setup.label_columns, gamma=0.9)
    simulate_chunks(setup.product, pol.act, chunks[:1], 5, **kw)  # warm-up
    t0 = time.process_time()
    simulate_chunks(setup.product, pol.act, chunks, h, **kw)
    return 8 * CHUNK * h / (time.process_time() - t0)


def product_rate(policy: Path, n: int = 10_000, steps: int = 200) -> float:
    """:mod:`benchmarks.product`'s batched figure on the policy's own product, per CPU second.

    ``time_batched`` of ``benchmarks/product.py`` with the CPU clock (the simulation's
    figure is CPU seconds too, so the ratio holds on a loaded machine).
    """
    from ltlsynth.check.run import policy_setup
    from ltlsynth.policyfile import load_policy

    prod = policy_setup(load_policy(policy)).product
    best = 0.0
    for _ in range(2):
        rng = np.random.default_rng(0)
        acts = rng.integers(0, prod.num_env_actions, size=(steps, n))
        b = prod.reset(n, rng)
        prod.step(b, acts[0], rng)  # warm-up
        t0 = time.process_time()
        for i in range(steps):
            b = prod.step(b, acts[i], rng).batch
        best = max(best, n * steps / (time.process_time() - t0))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, action="append", required=True)
    ap.add_argument("--runs", type=int, default=10_240)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--before", type=Path, help="a reference checkout to compare with")
    ap.add_argument("--million", action="store_true", help="also time 10^6 runs")
    ap.add_argument(
        "--no-sound",
        action="store_true",
        help="check without the sound bound (its refinement runs for a seconds budget, "
        "the same at every pace)",
    )
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}; runs {args.runs} on {args.workers} workers")
    head = (
        f"{'policy':<16} {'H':>4} {'product/s':>10} {'sim/s cpu':>10} {'sim/prod':>9} "
        f"{'check s':>8} {'check/s':>9} {'10^6 runs':>10}"
    )
    if args.before:
        head += f" {'before s':>9} {'speed-up':>9} {'same cert':>9} {'sim before':>10} {'sim x':>6}"
    print(head)
    for pol in args.policy:
        from ltlsynth.check.run import policy_setup
        from ltlsynth.policyfile import load_policy

        h = policy_setup(load_policy(pol)).spec.options.horizon
        prod = product_rate(pol)
        sim = sim_rate(pol)
        line = f"{pol.name:<16} {h:>4} {prod:>10.3g} {sim:>10.3g} {sim / prod:>9.3f} "
        if args.runs < 1:  # the simulation's pace only
            line += f"{'-':>8} {'-':>9} {1e6 * h / (sim * args.workers) / 60:>8.1f}m"
            print(line, flush=True)
            continue
        sound = not args.no_sound
        wall, cert = certificate(ROOT, pol, args.runs, args.workers, sound)
        rate = args.runs * h / wall
        line += f"{wall:>8.1f} {rate:>9.3g} {1e6 * h / rate / 60:>8.1f}m"
        if args.before:
            wall0, cert0 = certificate(args.before, pol, args.runs, args.workers, sound)
            sim0 = sim_rate_at(args.before, pol)
            line += f" {wall0:>9.1f} {wall0 / wall:>9.2f} {cert0 == cert!s:>9}"
            line += f" {sim0:>10.3g} {sim / sim0:>6.2f}"
        print(line, flush=True)
        if args.million:
            w6, c6 = certificate(ROOT, pol, 1_000_000, args.workers, sound)
            print(
                f"  10^6 runs: {w6:.0f} s wall on {args.workers} workers "
                f"({1e6 * h / w6:.3g} steps/s), estimate {c6['estimate']:.6f}",
                flush=True,
            )
    print("(product/s: random actions, N = 10^4; sim/s: steps per CPU second, one thread)")


if __name__ == "__main__":
    main()
