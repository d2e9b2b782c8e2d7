"""Print what the checker's statistics cost: runs per method, and judging runs per second.

Usage::

    python benchmarks/check_stats.py [--epsilon 0.01] [--confidence 0.99] [--theta 0.9]
                                     [--seeds 10] [--runs 10000] [--horizons 300,1000]

Table 1 — runs each method needs, on Bernoulli(p) outcomes (no policy: the p are fixed, so
the table shows the methods, not a task).  ``okamoto`` is the fixed size for ±ε at the
confidence (every fixed-size method — cp, wilson, hoeffding, bayes — uses it for
``--epsilon``); ``cs`` the mean and largest number of runs after which the betting confidence
sequence is ±ε wide (stopping checked every 64 runs), with its ratio to Okamoto; ``sprt``
the mean runs until Wald's test of ``p ≥ θ`` (indifference ε, α = β = 1 − confidence)
decides, and how often it said "accept".  Means over ``--seeds`` seeds.

Table 2 — judging speed on ``--runs`` random words of each horizon (letters over three APs
from a sticky Markov chain, so that verdicts come at different times): runs/s of the
vectorised LTLf evaluator and of the three-valued classifier, against the per-word
references measured in the same run on a subset (``holds_finite`` for the LTLf figure; for
the verdicts, sets of automaton states as Python sets stepped one letter at a time through
the same two automata).  The machine
is shared: compare the ratios, not the absolute figures.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ltlsynth.automata.guards import letter_of, valuation_of  # noqa: E402
from ltlsynth.check import bounds as B  # noqa: E402
from ltlsynth.check.finite import evaluate_finite  # noqa: E402
from ltlsynth.check.verdicts import VerdictChecker  # noqa: E402
from ltlsynth.ltl.parser import parse  # noqa: E402
from ltlsynth.ltl.semantics import holds_finite  # noqa: E402

APS = ("t1", "t2", "u")
FORMULAS = (
    "F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)",  # Melas-like: reach, reach, stay, avoid
    "F t1 & G !u",
    "G (t1 -> F t2)",
)


def _bernoulli(rng: np.random.Generator, p: float) -> Callable[[int], np.ndarray]:
    def draw(k: int) -> np.ndarray:
        return rng.random(k) < p

    return draw


def runs_table(eps: float, conf: float, theta: float, seeds: int) -> None:
    okamoto = B.hoeffding_runs(eps, conf)
    print(f"runs for ±{eps:g} at {conf:g} (Okamoto {okamoto}); SPRT of p ≥ {theta:g} ± {eps:g}")
    print(
        f"{'p':>7} {'okamoto':>8} {'cs mean':>9} {'cs max':>8} {'cs/ok':>7} "
        f"{'sprt mean':>10} {'sprt/ok':>8} {'accept':>7}"
    )
    for p in (0.5, 0.8, 0.9, 0.95, 0.99, 0.999, 1.0):
        cs_runs, sprt_runs, accepts = [], [], 0
        for seed in range(seeds):
            rng = np.random.default_rng([seed, 1])
            r = B.sequential(
                _bernoulli(rng, p),
                method="cs",
                epsilon=eps,
                confidence=conf,
                batch=64,
            )
            cs_runs.append(r.runs)
            rng = np.random.default_rng([seed, 2])
            s = B.sequential(
                _bernoulli(rng, p),
                method="sprt",
                threshold=theta,
                indifference=eps,
                confidence=conf,
                batch=64,
                max_runs=200_000,
            )
            sprt_runs.append(s.runs)
            accepts += s.decision == "accept"
        cm, sm = float(np.mean(cs_runs)), float(np.mean(sprt_runs))
        print(
            f"{p:>7g} {okamoto:>8} {cm:>9.0f} {max(cs_runs):>8} {cm / okamoto:>7.3f} "
            f"{sm:>10.0f} {sm / okamoto:>8.3f} {accepts:>4}/{seeds}"
        )


def _words(n: int, h: int, seed: int) -> np.ndarray:
    """Letters from a sticky chain: each AP flips with probability 0.02 per step."""
    rng = np.random.default_rng(seed)
    flips = rng.random((n, h, len(APS))) < 0.02
    start = rng.random((n, 1, len(APS))) < 0.3
    bits = np.logical_xor.accumulate(np.concatenate([start, flips[:, 1:]], axis=1), axis=1)
    return (bits * (1 << np.arange(len(APS)))).sum(axis=2).astype(np.uint8)


def _naive_verdict(vc: VerdictChecker, word: list[int]) -> int:
    """The per-run baseline: sets of automaton states as Python sets, one letter at a time.

    The translated automata are trimmed (every state has a non-empty language), so an empty
    set is exactly a bad prefix.
    """
    out = 0
    for aut, verdict in ((vc.automaton, -1), (vc.negation, 1)):
        states = set(aut.initial)
        for v in word:
            if not states:
                break
            av = valuation_of(letter_of(v, APS), aut.aps)
            states = {e.dst for q in states for e in aut.out[q] if e.guard >> av & 1}
        if not states:
            out = verdict
    return out


def speed_table(n: int, horizons: list[int]) -> None:
    print(f"\njudging {n} runs (per-word references timed on a subset, scaled)")
    print(
        f"{'H':>5} {'formula':<48} {'LTLf runs/s':>12} {'ref runs/s':>11} {'ratio':>7} "
        f"{'verdict runs/s':>15} {'ref runs/s':>11} {'ratio':>7}"
    )
    for h in horizons:
        words = _words(n, h, seed=h)
        for text in FORMULAS:
            f = parse(text)
            t0 = time.perf_counter()
            evaluate_finite(f, words, APS)
            fin = n / (time.perf_counter() - t0)
            sub = words[: max(20, n // 100)]
            t0 = time.perf_counter()
            for row in sub:
                holds_finite(f, [letter_of(int(v), APS) for v in row])
            fin_ref = len(sub) / (time.perf_counter() - t0)
            vc = VerdictChecker(f, APS)
            t0 = time.perf_counter()
            verdicts = vc.classify(words)
            ver = n / (time.perf_counter() - t0)
            sub = words[: max(10, n // 200)]
            t0 = time.perf_counter()
            naive = [_naive_verdict(vc, row.tolist()) for row in sub]
            ver_ref = len(sub) / (time.perf_counter() - t0)
            if naive != np.asarray(verdicts)[: len(sub)].tolist():
                raise SystemExit(f"{text}: the vectorised verdicts differ from the baseline")
            print(
                f"{h:>5} {text:<48} {fin:>12.0f} {fin_ref:>11.0f} {fin / fin_ref:>7.0f} "
                f"{ver:>15.0f} {ver_ref:>11.0f} {ver / ver_ref:>7.0f}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epsilon", type=float, default=0.01)
    ap.add_argument("--confidence", type=float, default=0.99)
    ap.add_argument("--theta", type=float, default=0.9)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--horizons", default="300,1000")
    a = ap.parse_args()
    runs_table(a.epsilon, a.confidence, a.theta, a.seeds)
    speed_table(a.runs, [int(x) for x in a.horizons.split(",")])


if __name__ == "__main__":
    main()
