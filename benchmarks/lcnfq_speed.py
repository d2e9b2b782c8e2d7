"""LCNFQ's training time per phase, before vs after, and a bit-identity check of the weights.

Usage::

    python benchmarks/lcnfq_speed.py [--seeds 4] [--only exp1|exp2] [--before /work/main]
                                     [--check-only] [--config twin=True ...] [--repeat R]

For each of ``specs/mars_exp1.ltl`` and ``specs/mars_exp2.ltl`` and seeds ``0 .. seeds-1``
it trains LCNFQ exactly as ``ltlsynth synth SPEC --seed S`` does, twice, each in a fresh
interpreter with one torch/OpenMP thread: once with the code at ``--before`` on
``PYTHONPATH`` (the reference, e.g. a checkout of main), once with this checkout.  The two
runs of a seed are interleaved, so a change in the machine's load hits both alike.

It prints, per spec, the mean *CPU* seconds (of the one-threaded process, so that the
ratio means something on a machine that others load too) of each phase of a cycle --
*collect* (exploration episodes), *fit* (the fit without its targets: the counterfactual
set, the packing, the Rprop epochs, and where the version has one the per-cycle plan of the
targets), *targets* (the fitted Q-iteration targets of each sweep), *test* (the greedy test
runs) and *other* (U(s0), bookkeeping) -- and of the whole training (the trainer's
cycles), then *wall*, the trainer's own wall-clock seconds (what ``ltlsynth synth``
reports; it depends on the load), before, after and the ratio.  The phases are timed by
wrapping the trainer's methods, so both versions are timed alike and the wrappers' own cost
is in both.  The first cycle's one-off costs (imports torch makes on first use) are inside
the training, as a user of ``ltlsynth synth`` pays them.

``--repeat R`` runs each version R times per seed, interleaved, and keeps the run of least
total CPU time (the computation is the same each time; on a shared machine the minimum is
the least disturbed measurement).

``--config KEY=VALUE`` (repeatable) overrides an :class:`~ltlsynth.synth.lcnfq.LcnfqConfig`
field in both versions, as ``synthesise(..., KEY=VALUE)`` does (the value is read as a Python
literal, else taken as a string), e.g. ``--config twin=True`` to time and check the clipped
double-Q path.

The check: every tensor of the trained and of the kept nets (the policy file's weights) must
be ``torch.equal`` *and* byte-identical between the two versions, and so must the history
(samples, env steps, success, U(s0), loss of every cycle; not the seconds; floats compared
by their bits, so a NaN loss in both versions counts as the same).  Any difference
is printed and the exit status is 1.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PHASES = ("collect", "fit", "targets", "test", "other", "total")
#: The table's rows: the phases in CPU seconds, then the trainer's own wall-clock seconds.
ROWS = (*PHASES, "wall")


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["KEY=VALUE", ...]`` to keyword overrides (values as Python literals, else strings)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.isidentifier():
            raise SystemExit(f"--config wants KEY=VALUE, not {item!r}")
        try:
            out[key] = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            out[key] = raw
    return out


def worker(spec: str, seed: int, out: str, overrides: dict[str, Any] | None = None) -> None:
    """Train one seed with whatever ``ltlsynth`` is importable; save weights, print timings."""
    import torch

    from ltlsynth.pipeline import synthesise
    from ltlsynth.synth import lcnfq

    spent = dict.fromkeys(PHASES, 0.0)  # CPU seconds of this process (one thread)

    def timed(name: str, fn: Any) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += time.process_time() - t0

        wrapper.__wrapped__ = fn  # type: ignore[attr-defined]
        return wrapper

    lcnfq.Trainer._collect = timed("collect", lcnfq.Trainer._collect)  # type: ignore[method-assign]
    lcnfq.Trainer.targets = timed("targets", lcnfq.Trainer.targets)  # type: ignore[method-assign]
    lcnfq.CounterfactualFit.fit = timed("fit", lcnfq.CounterfactualFit.fit)  # type: ignore[method-assign]
    # the test runs: ``rollout`` wherever the learner's modules call it (one module before
    # the package, loop and selection after)
    test_runs = timed("test", lcnfq.rollout)
    for name, module in list(sys.modules.items()):
        if name.startswith("ltlsynth.synth.lcnfq") and getattr(module, "rollout", None) is (
            test_runs.__wrapped__
        ):
            module.rollout = test_runs  # type: ignore[attr-defined]
    lcnfq.Trainer.step = timed("total", lcnfq.Trainer.step)  # type: ignore[method-assign]

    captured: dict[str, Any] = {}
    orig_result = lcnfq.Trainer.result

    def result(self: Any) -> Any:
        captured["trainer"] = self
        return orig_result(self)

    lcnfq.Trainer.result = result  # type: ignore[method-assign]
    outcome = synthesise(spec, None, checkpoint=False, seed=seed, **(overrides or {}))
    tr = captured["trainer"]
    hist = [{k: v for k, v in r.to_dict().items() if k != "seconds"} for r in tr.history]
    torch.save(
        {
            "nets": {k: v.detach().clone() for k, v in tr.nets.state_dict().items()},
            "best_nets": {k: v.detach().clone() for k, v in tr.best_nets.state_dict().items()},
            "history": hist,
            "summary": {k: v for k, v in outcome.summary.items() if k != "seconds"},
        },
        out,
    )
    total = spent["total"]
    phases = {
        "collect": spent["collect"],
        "fit": spent["fit"] - spent["targets"],
        "targets": spent["targets"],
        "test": spent["test"],
        "other": total - spent["collect"] - spent["fit"] - spent["test"],
        "total": total,
        "wall": float(tr.seconds),
    }
    print(json.dumps({"phases": phases, "cycles": len(hist)}))


def run_worker(
    pythonpath: Path, spec: Path, seed: int, out: Path, config: list[str]
) -> dict[str, Any]:
    """Run :func:`worker` in a fresh interpreter with ``pythonpath`` first on the path."""
    env = dict(os.environ, PYTHONPATH=str(pythonpath), OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        str(spec),
        str(seed),
        str(out),
        *config,
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"worker failed ({pythonpath}, {spec.name}, seed {seed}):\n{proc.stderr}")
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def compare(before: Path, after: Path) -> list[str]:
    """Every difference between two saved runs (weights bit for bit, history exactly)."""
    import torch

    a, b = torch.load(before, weights_only=True), torch.load(after, weights_only=True)
    diffs = []
    for part in ("nets", "best_nets"):
        if a[part].keys() != b[part].keys():
            diffs.append(f"{part}: different tensors")
            continue
        for k, va in a[part].items():
            vb = b[part][k]
            same = (
                va.dtype == vb.dtype
                and va.shape == vb.shape
                and torch.equal(va, vb)
                and va.contiguous().view(torch.uint8).tolist()
                == vb.contiguous().view(torch.uint8).tolist()
            )
            if not same:
                diffs.append(f"{part}.{k} differs")
    if not _same_plain(a["history"], b["history"]):
        diffs.append("history differs")
    if not _same_plain(a["summary"], b["summary"]):
        diffs.append("summary differs")
    return diffs


def _same_plain(a: Any, b: Any) -> bool:
    """Equal plain data, floats compared by their bits (so NaN equals the same NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_plain(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same_plain(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def main(argv: list[str] | None = None) -> int:
    """Run both versions on every seed; print the phase table and the identity check."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--only", choices=["exp1", "exp2"])
    ap.add_argument("--before", type=Path, default=Path("/work/main"))
    ap.add_argument("--check-only", action="store_true", help="print only the identity check")
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="run each version this many times per seed (interleaved) and keep the run of "
        "least total CPU time: on a shared machine the minimum is the least disturbed one",
    )
    ap.add_argument(
        "--cache",
        type=Path,
        help="keep the reference runs here and reuse them (their timings too) on a rerun",
    )
    ap.add_argument(
        "--config",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an LcnfqConfig override for both versions (repeatable), e.g. twin=True",
    )
    args = ap.parse_args(argv)
    parse_overrides(args.config)  # refuse a malformed one before any run
    if args.repeat < 1:
        raise SystemExit("--repeat must be >= 1")
    names = [args.only] if args.only else ["exp1", "exp2"]
    bad = 0
    rows: dict[str, dict[str, list[dict[str, float]]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            spec = ROOT / "specs" / f"mars_{name}.ltl"
            rows[name] = {"before": [], "after": []}
            for seed in range(args.seeds):
                paths = {}
                runs: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
                for _ in range(args.repeat):
                    for which, pp in (("before", args.before), ("after", ROOT)):
                        paths[which] = Path(tmp) / f"{name}-{seed}-{which}.pt"
                        cached = None
                        if which == "before" and args.cache is not None:
                            args.cache.mkdir(parents=True, exist_ok=True)
                            tag = "".join(f"-{c}" for c in args.config)
                            paths[which] = args.cache / f"{name}-{seed}{tag}.pt"
                            cached = args.cache / f"{name}-{seed}{tag}.json"
                            if cached.exists() and paths[which].exists():
                                runs[which].append(json.loads(cached.read_text())["phases"])
                                continue
                        res = run_worker(pp, spec, seed, paths[which], args.config)
                        runs[which].append(res["phases"])
                        if cached is not None:
                            cached.write_text(json.dumps(res))
                for which in ("before", "after"):
                    # the least disturbed of the repeats (the same computation each time)
                    rows[name][which].append(min(runs[which], key=lambda r: r["total"]))
                diffs = compare(paths["before"], paths["after"])
                status = "identical" if not diffs else "DIFFERENT: " + "; ".join(diffs)
                bad += bool(diffs)
                t_b, t_a = rows[name]["before"][-1]["total"], rows[name]["after"][-1]["total"]
                print(
                    f"{name} seed {seed}: {status} (total {t_b:.2f} -> {t_a:.2f} CPU s)",
                    flush=True,
                )
    if not args.check_only:
        load = os.getloadavg()
        print()
        print(
            f"Mean CPU seconds per training run over seeds 0..{args.seeds - 1} (wall: the "
            f"trainer's own wall-clock seconds; per seed the least of {args.repeat} run(s)); "
            "one torch thread; "
            f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores"
        )
        print(f"before: {args.before}   after: {ROOT}   config: {' '.join(args.config) or '-'}")
        print()
        print("| spec | phase   | before s | after s | before/after |")
        print("|------|---------|---------:|--------:|-------------:|")
        for name, r in rows.items():
            for ph in ROWS:
                b = statistics.fmean(x[ph] for x in r["before"])
                a = statistics.fmean(x[ph] for x in r["after"])
                ratio = f"{b / a:.2f}x" if a > 0 else "-"
                print(f"| {name} | {ph:7s} | {b:8.2f} | {a:7.2f} | {ratio:>12s} |")
    print()
    print("bit-identity: " + ("all identical" if not bad else f"{bad} run(s) DIFFERENT"))
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) >= 5 and sys.argv[1] == "--worker":
        worker(sys.argv[2], int(sys.argv[3]), sys.argv[4], parse_overrides(sys.argv[5:]))
    else:
        sys.exit(main())
