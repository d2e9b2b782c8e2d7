"""Print the checker's runs/s in-process, in a pool of 2 and on Ray with 2 workers (Melas map).

Usage::

    python benchmarks/scale.py [--policy melas.pt] [--runs 8192] [--horizon 300] [--quick]

Without ``--policy`` a policy is trained first with the real command (``ltlsynth synth
specs/mars_exp1.ltl --cycles 2``: the checker's speed depends on the nets' size and the
map, not on how good the policy is).

Table 1 — ``check_policy`` end to end on N runs of H steps, best of ``--repeat`` (3)
(batches of 512 runs, the job unit of :mod:`ltlsynth.check.batches`) for each executor,
its runs/s, the ratio to the in-process baseline measured in the same run, and whether
the certificate equals the baseline's (it must).  Pools and Ray are started and warmed up
(one small check) before the clock starts (so is this process, for the baseline): their
start-up is reported apart.

Table 2 — the cost of one job: a batch's seconds in-process, the round trip of an empty
Ray task and of an empty pool job (mean over many, minus an in-process call), the size of
a batch's result, and a worker's peak memory after a batch.  docs/scale.md projects a
10^8-run certificate and a 1000-job sweep from these.

Timings are wall-clock on whatever machine runs this; on a shared machine they vary by tens
of per cent between runs, so compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT), *([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])]
)

from ltlsynth.check.batches import BatchTask, check_batch  # noqa: E402
from ltlsynth.check.run import check_policy  # noqa: E402
from ltlsynth.scale import InProcess, Job, Pool, RayExecutor  # noqa: E402


def train(spec: str, out: Path) -> Path:
    """Train a small policy with the real command line."""
    subprocess.run(
        [sys.executable, "-m", "ltlsynth", "synth", spec, "-o", str(out), "-q", "--cycles", "2"],
        cwd=ROOT,
        env=dict(os.environ),
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return out


def nothing(x: int) -> int:
    """An empty job (the executor's own overhead)."""
    return x


def peak_rss_mb(task: Any, index: int) -> tuple[float, int]:
    """Run one batch in a worker; its peak RSS (MiB) and the pickled result's size."""
    import resource

    res = check_batch(task, index)
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, len(pickle.dumps(res))


def _cert(c: Any) -> str:
    d = json.loads(c.to_json())
    d.pop("created"), d.pop("seconds")
    return json.dumps(d, sort_keys=True)


def _best(ex: Any, policy: Path, kw: dict[str, Any], repeat: int) -> tuple[Any, float, float]:
    """The certificate, the best and the worst time of ``repeat`` identical checks."""
    times, cert = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        cert = check_policy(policy, executor=ex, **kw)
        times.append(time.perf_counter() - t)
    return cert, min(times), max(times)


def _round_trip(ex: Any, n: int) -> float:
    t = time.perf_counter()
    for o in ex.run([Job(nothing, (i,)) for i in range(n)]):
        assert o.ok
    return (time.perf_counter() - t) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", default=None)
    ap.add_argument("--runs", type=int, default=8192)
    ap.add_argument("--horizon", type=int, default=300)
    ap.add_argument("--quick", action="store_true", help="2048 runs of 100 steps")
    ap.add_argument("--repeat", type=int, default=3, help="checks per executor (best is shown)")
    a = ap.parse_args()
    runs, horizon = (2048, 100) if a.quick else (a.runs, a.horizon)
    tmp = Path(tempfile.mkdtemp(prefix="ltlsynth-scale-"))
    t = time.perf_counter()
    policy = Path(a.policy) if a.policy else train("specs/mars_exp1.ltl", tmp / "melas.pt")
    if not a.policy:
        print(f"trained {policy} in {time.perf_counter() - t:.1f} s")
    kw = {"runs": runs, "horizon": horizon, "seed": 11}

    rows = []
    check_policy(policy, executor=InProcess(), runs=1024, horizon=10, seed=0)  # warm up
    base, t_base, spread = _best(InProcess(), policy, kw, a.repeat)
    rows.append(("in-process", 1, "-", t_base, spread, True))
    for name, make in (
        ("pool", lambda: Pool(2)),
        ("ray", lambda: RayExecutor(2)),
    ):
        t = time.perf_counter()
        ex = make()
        check_policy(policy, executor=ex, runs=1024, horizon=10, seed=0)  # start and warm up
        t_start = time.perf_counter() - t
        cert, t_run, spread = _best(ex, policy, kw, a.repeat)
        rows.append((name, 2, f"{t_start:.1f}", t_run, spread, _cert(cert) == _cert(base)))
        if name == "ray":
            ray_ex = ex
        else:
            ex.close()
    print(f"\nTable 1 — check_policy, {runs} runs of {horizon} steps, Melas map (loaded machine)")
    print(f"best of {a.repeat} checks (slowest in brackets)")
    print(
        "| executor | workers | start-up s | check s | runs/s | vs in-process | same certificate |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, w, start, secs, worst, same in rows:
        print(
            f"| {name} | {w} | {start} | {secs:.2f} ({worst:.2f}) | {runs / secs:,.0f} | "
            f"{t_base / secs:.2f}x | {'yes' if same else 'NO'} |"
        )

    # Table 2: per-job costs.
    from ltlsynth.check.run import policy_setup
    from ltlsynth.policyfile import load_policy

    pol = load_policy(policy)
    setup = policy_setup(pol)
    task = BatchTask(
        token="bench",
        policy=pol.to_dict(),
        trust_env=False,
        horizon=horizon,
        seed=11,
        gamma=float(pol.config.get("gamma", 0.95)),
        keep_states=0,
        chunk=512,
    )
    del setup
    t = time.perf_counter()
    n_b = 4
    for c in range(n_b):
        check_batch(task, c)
    t_batch = (time.perf_counter() - t) / n_b
    n_empty = 200
    t_local = _round_trip(InProcess(), n_empty)
    t_ray = _round_trip(ray_ex, n_empty) - t_local
    with Pool(2) as p:
        _round_trip(p, 8)  # start the workers
        t_pool = _round_trip(p, n_empty) - t_local
        rss_pool, size = next(iter(p.run([Job(peak_rss_mb, (task, 0))]))).value
    rss_ray, _ = next(iter(ray_ex.run([Job(peak_rss_mb, (task, 1))]))).value
    ray_ex.close()
    print(f"\nTable 2 — one job (a batch of 512 runs of {horizon} steps) on this machine")
    print("| cost | value |")
    print("|---|---|")
    print(f"| batch, in-process | {t_batch:.3f} s ({512 / t_batch:,.0f} runs/s) |")
    print(f"| overhead per Ray task (empty job, 2 workers) | {t_ray * 1e3:.2f} ms |")
    print(f"| overhead per pool job (empty job, 2 workers) | {t_pool * 1e3:.2f} ms |")
    print(f"| Ray overhead / batch time | {t_ray / t_batch:.2%} |")
    print(f"| result of a batch (pickled) | {size / 1024:.0f} KiB |")
    print(f"| worker peak RSS after a batch: pool / Ray | {rss_pool:.0f} / {rss_ray:.0f} MiB |")


if __name__ == "__main__":
    main()
