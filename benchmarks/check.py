"""Print the checker's speed on the Melas map and the runs each method needs for ±0.01 at 99 %.

Usage::

    python benchmarks/check.py [--policy melas.pt] [--policy2 coprates.pt] [--n 10000]
                               [--horizons 300 1000] [--quick]

Policies.  Without ``--policy`` / ``--policy2`` the script trains them first with the real
command (``ltlsynth synth specs/mars_exp1.ltl`` and ``specs/mars_exp2.ltl``, about 15–20 s
each), so the figures are those of the policies a user gets.  A third policy is the same
architecture with its initial (untrained) weights, whose success probability is near 0.

Table 1 — speed.  For each horizon H: ``check_policy`` end to end on N runs (simulation with
the nets choosing every action, the finite-trace evaluation, the three-valued verdicts, the
value calibration, the certificate), its runs/s and product steps/s (N·H environment steps,
dead runs included, since the word goes on after the automaton dies), the share of the
simulation alone, and as the baseline in the same run the learner's old
``rollout`` (the proxy, which stops stepping dead runs) on the same N and H.

Table 2 — runs for ±0.01 at 99 %.  Okamoto's a-priori size (26 492) is what the fixed
methods need to *promise* ±0.01 before seeing any data.  For Clopper–Pearson, Wilson and
Jeffreys the table also gives the size that makes their interval ±0.01 wide for every
outcome (the worst case, p = 1/2) and, post hoc, at the observed p (not a valid stopping
rule: choosing N after looking is what the confidence sequence is for).  The sequential
methods are run: the betting confidence sequence until it is ±0.01 wide (anytime-valid), and
Wald's SPRT of p ≥ 0.95 with indifference 0.01 and α = β = 0.01 until it decides.

Timings are wall-clock on whatever machine runs this; on a shared machine they vary by tens
of per cent between runs, so compare the ratios within one run.
"""

from __future__ import annotations

import argparse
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

from ltlsynth.check import bounds as B  # noqa: E402
from ltlsynth.check.run import check_policy, policy_setup  # noqa: E402
from ltlsynth.check.traces import TraceSampler  # noqa: E402
from ltlsynth.policyfile import load_policy  # noqa: E402
from ltlsynth.synth.lcnfq import rollout  # noqa: E402
from ltlsynth.synth.policy import Policy  # noqa: E402


def train(spec: str, out: Path) -> Path:
    """Train a policy with the real command line."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    subprocess.run(
        [sys.executable, "-m", "ltlsynth", "synth", spec, "-o", str(out), "-q"],
        cwd=ROOT,
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return out


def untrained(pol: Policy) -> Policy:
    """The same policy with freshly initialised nets (seeded)."""
    import copy

    import torch

    from ltlsynth.synth.qnets import QNets

    n = pol.nets
    lo, hi = n.input_box()
    fresh = QNets(
        n.num_q,
        n.state_dim,
        n.num_actions,
        n.hidden,
        activation=n.activation,
        low=np.asarray(lo),
        high=np.asarray(hi),
        generator=torch.Generator().manual_seed(0),
    )
    out = copy.copy(pol)
    out.nets = fresh
    out.summary = {}
    out.__post_init__()
    return out


def speed(pol: Policy, n: int, horizons: list[int]) -> None:
    print(f"\nTable 1: checker speed on mars-melas, N = {n} runs, trained exp-1 policy")
    print(
        f"{'H':>5} {'check s':>8} {'runs/s':>9} {'steps/s':>11} {'sim s':>7} "
        f"{'rollout s':>10} {'rollout steps/s':>16} {'check/rollout':>14}"
    )
    setup = policy_setup(pol)
    for h in horizons:
        t0 = time.perf_counter()
        check_policy(pol, runs=n, horizon=h)
        t_check = time.perf_counter() - t0
        ts = TraceSampler(
            setup.product,
            pol.act,
            h,
            0,
            aps=setup.aps,
            label_columns=setup.label_columns,
            gamma=0.9,
        )
        t0 = time.perf_counter()
        ts.draw(n)
        t_sim = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = rollout(setup.product, pol.act, n, h, np.random.default_rng(0))
        t_roll = time.perf_counter() - t0
        steps = n * h
        print(
            f"{h:>5} {t_check:>8.2f} {n / t_check:>9.0f} {steps / t_check:>11.3g} "
            f"{t_sim:>7.2f} {t_roll:>10.2f} {res.steps / t_roll:>16.3g} "
            f"{t_check / t_roll:>14.2f}"
        )
    print(
        "(steps/s counts N·H environment steps of the check; the rollout counts only live "
        "rows' steps, and stops stepping dead runs)"
    )


def fixed_size_for_width(method: str, eps: float, conf: float, k_of_n) -> int:
    """The smallest N whose ``method`` interval is at most ±eps for the outcome k_of_n(N)."""

    def ok(n: int) -> bool:
        iv = B.interval(k_of_n(n), n, conf, method)
        return (iv.upper - iv.lower) / 2 <= eps

    lo, hi = 1, 1
    while not ok(hi):
        hi *= 2
    while lo < hi:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


def runs_needed(name: str, pol: Policy, eps: float, conf: float, theta: float) -> None:
    setup = policy_setup(pol)
    from ltlsynth.check.finite import evaluate_finite

    horizon = setup.spec.options.horizon

    def sampler() -> TraceSampler:
        return TraceSampler(
            setup.product,
            pol.act,
            horizon,
            setup.spec.options.seed,
            aps=setup.aps,
            label_columns=setup.label_columns,
            gamma=0.9,
        )

    def draw_from(ts: TraceSampler):
        def draw(k: int) -> np.ndarray:
            tr = ts.draw(k)
            return evaluate_finite(setup.formula, tr.letters, setup.aps)

        return draw

    # a pilot of 2000 runs for the observed p (post-hoc column)
    pilot = draw_from(sampler())(2000)
    p_hat = float(pilot.mean())
    okamoto = B.hoeffding_runs(eps, conf)
    print(f"\n{name}: H = {horizon}, pilot estimate p = {p_hat:.4f} (2000 runs)")
    print(f"{'method':<28} {'runs':>8}  {'interval':<20} note")
    print(f"{B.NAMES['hoeffding']:<28} {okamoto:>8}  {'':<20} a priori, any p")
    for m in ("cp", "wilson", "bayes"):
        worst = fixed_size_for_width(m, eps, conf, lambda n: n // 2)
        post = fixed_size_for_width(m, eps, conf, lambda n, p=p_hat: round(p * n))
        print(
            f"{B.NAMES[m]:<28} {worst:>8}  {'':<20} ±{eps} for every outcome "
            f"(p = 1/2); {post} at the observed p (post hoc, not a stopping rule)"
        )
    t0 = time.perf_counter()
    cs = B.sequential(draw_from(sampler()), method="cs", confidence=conf, epsilon=eps, batch=64)
    t_cs = time.perf_counter() - t0
    iv = cs.interval
    print(
        f"{B.NAMES['cs']:<28} {cs.runs:>8}  [{iv.lower:.4f}, {iv.upper:.4f}]     "
        f"stopped by {cs.stopped} ({t_cs:.1f} s); {okamoto / cs.runs:.1f}x fewer than Okamoto"
    )
    t0 = time.perf_counter()
    sp = B.sequential(
        draw_from(sampler()),
        method="sprt",
        confidence=conf,
        threshold=theta,
        indifference=eps,
        batch=64,
    )
    t_sp = time.perf_counter() - t0
    iv = sp.interval
    print(
        f"{B.NAMES['sprt']:<28} {sp.runs:>8}  [{iv.lower:.4f}, {iv.upper:.4f}]     "
        f"p >= {theta} ± {eps}: {sp.decision} ({sp.stopped}, {t_sp:.1f} s); "
        f"{okamoto / max(sp.runs, 1):.0f}x fewer than Okamoto"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", type=Path, help="trained exp-1 (Melas) policy")
    ap.add_argument("--policy2", type=Path, help="trained exp-2 (Coprates) policy")
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--horizons", type=int, nargs="+", default=[300, 1000])
    ap.add_argument("--epsilon", type=float, default=0.01)
    ap.add_argument("--confidence", type=float, default=0.99)
    ap.add_argument("--theta", type=float, default=0.95)
    ap.add_argument("--quick", action="store_true", help="N = 2000, H = 300 only")
    args = ap.parse_args()
    if args.quick:
        args.n, args.horizons = 2000, [300]
    tmp = Path(tempfile.mkdtemp(prefix="ltlsynth-bench-"))
    t0 = time.perf_counter()
    p1 = args.policy or train("specs/mars_exp1.ltl", tmp / "exp1.pt")
    p2 = args.policy2 or train("specs/mars_exp2.ltl", tmp / "exp2.pt")
    if not (args.policy and args.policy2):
        print(f"trained the Mars policies with ltlsynth synth in {time.perf_counter() - t0:.1f} s")
    melas, coprates = load_policy(p1), load_policy(p2)
    speed(melas, args.n, args.horizons)
    print(
        f"\nTable 2: runs for ±{args.epsilon} at {args.confidence:.0%} "
        f"(Okamoto: {B.hoeffding_runs(args.epsilon, args.confidence)})"
    )
    runs_needed("mars-melas, trained (exp 1)", melas, args.epsilon, args.confidence, args.theta)
    runs_needed(
        "mars-coprates, trained (exp 2)", coprates, args.epsilon, args.confidence, args.theta
    )
    runs_needed(
        "mars-melas, untrained nets", untrained(melas), args.epsilon, args.confidence, args.theta
    )
    print(f"\ncores: {os.cpu_count()}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}")


if __name__ == "__main__":
    main()
