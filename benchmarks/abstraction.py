"""Print the cost and the figures of grid abstractions: cells, product size, VI vs LP vs Storm.

Usage::

    python benchmarks/abstraction.py [--samples 32] [--seed 0] [--policy POLICY.pt]
                                     [--tasks room,patrol,melas,melas-noisy,coprates-noisy]
                                     [--cells 8,4,2] [--no-storm]

For each task and cell size: the grid (cells, how many are mixed), the product with the
LDBA (states, transitions), and the seconds of each stage — sampling the kernel, building
the product, the accepting end components, value iteration, the LP (cvxpy with scipy's
HiGHS; VI and LP: best of two runs, so that imports and first-call set-up are not
counted), Storm's ``Pmax=? [φ]`` on the abstract MDP (its own automaton; the time includes
writing and parsing the explicit files), the policy's chain — with the optimum from each
method and their largest disagreement.  ``LP/VI`` and ``Storm/VI`` are time ratios measured
in the same run.  The ``-noisy`` variants give the Mars maps angular noise (σ = 0.6 rad):
more successors per choice (the optimum stays 1: the rover can still keep clear of the
unsafe terrain).  ``room-big`` (80 x 80 unit cells, a river of holes with four bridges,
slip 0.3) is the one with optimum < 1 everywhere, so that the LP solves for every state.  The policy
is ``--policy`` when given (its environment must be the task's), else the environment's
optimal actions where it knows them, else "stay" (value 0: the column then only times the
chain).  The machine is shared: compare ratios, not absolute seconds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ltlsynth.automata.translate import translate  # noqa: E402
from ltlsynth.check.abstraction import abstract, policy_choices  # noqa: E402
from ltlsynth.check.mdp import (  # noqa: E402
    FiniteMDP,
    accepting_states,
    max_reachability,
    policy_probability,
    product,
)
from ltlsynth.envs.base import LabelledEnv  # noqa: E402
from ltlsynth.envs.maps import MapEnv  # noqa: E402
from ltlsynth.envs.mars import PAPER, task_map  # noqa: E402
from ltlsynth.envs.tasks import REACH_AVOID, Room, patrol  # noqa: E402
from ltlsynth.product import Product  # noqa: E402

MELAS = "F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)"
COPRATES = "F t & G (t -> G t) & G (u -> G u)"


def _noisy(name: str) -> MapEnv:
    env = task_map(name)
    dyn = replace(env.spec.dynamics, noise="angular", noise_sigma=0.6)
    return MapEnv(replace(env.spec, dynamics=dyn), ref=name)


def tasks() -> dict[str, tuple[LabelledEnv, str, dict[str, str]]]:
    """name -> (environment, formula, binding)."""
    mb = {"t1": "target1", "t2": "target2", "u": "unsafe"}
    cb = {"t": "target", "u": "unsafe"}
    return {
        "room": (
            Room(
                width=20,
                height=20,
                holes=[(i, 10) for i in range(20) if i != 7],
                goals=[(19, 19)],
                slip=0.2,
            ),
            REACH_AVOID,
            {},
        ),
        "room-big": (
            Room(
                width=80,
                height=80,
                holes=[(i, 40) for i in range(80) if i % 20 != 7],
                goals=[(79, 79)],
                slip=0.3,
            ),
            REACH_AVOID,
            {},
        ),
        "patrol": (patrol(), "G F a & G F b & G !h", {}),
        "melas": (task_map("mars-melas"), MELAS, mb),
        "melas-noisy": (_noisy("mars-melas"), MELAS, mb),
        "coprates-noisy": (_noisy("mars-coprates"), COPRATES, cb),
    }


def clock(fn: Any, *args: Any, repeat: int = 1, **kw: Any) -> tuple[Any, float]:
    """Run ``fn`` ``repeat`` times; return its result and the best time."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args, **kw)
        best = min(best, time.perf_counter() - t)
    return out, best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", default=None)
    ap.add_argument("--tasks", default="room,room-big,patrol,melas,melas-noisy,coprates-noisy")
    ap.add_argument("--cells", default="8,4,2", help="cell sides for the Mars maps")
    ap.add_argument("--no-storm", action="store_true")
    args = ap.parse_args()
    try:
        import stormpy
    except ImportError:
        stormpy = None
    if args.no_storm:
        stormpy = None
    pol = None
    if args.policy:
        from ltlsynth.policyfile import load_policy

        pol = load_policy(args.policy)
    table = tasks()
    # Warm up: the first LP pays cvxpy's import and the first Storm call stormpy's set-up.
    warm = FiniteMDP.from_choices(
        [[{1: 0.5, 2: 0.5}], [{1: 1.0}], [{0: 0.5, 2: 0.5}]], [0, 1, 0], ("a",)
    )
    max_reachability(warm, np.array([False, True, False]), "lp")  # one unknown: the LP runs
    if stormpy is not None:
        from ltlsynth.check.prism import storm_value

        storm_value(warm, "F a", stormpy=stormpy)
    head = (
        f"{'task':15} {'cell':>5} {'cells':>7} {'mixed':>6} {'prod':>8} {'trans':>9} "
        f"{'sample':>7} {'prod_s':>7} {'ec_s':>6} {'vi_s':>7} {'lp_s':>7} {'storm_s':>8} "
        f"{'LP/VI':>6} {'St/VI':>6} {'optimum':>8} {'|lp-vi|':>8} {'|st-lp|':>8} "
        f"{'pol_s':>6} {'policy':>7}"
    )
    print(head)
    print("-" * len(head))
    for name in args.tasks.split(","):
        env, formula, binding = table[name]
        aut = translate(formula)
        prod = Product(env, aut, binding)
        sizes = (
            [1.0]
            if name.startswith("room")
            else ([0.5, 0.25] if name == "patrol" else [float(c) for c in args.cells.split(",")])
        )
        for cell in sizes:
            rng = np.random.default_rng(args.seed)
            ab, t_ab = clock(abstract, env, cell=cell, samples=args.samples, seed=rng, exact=False)
            pm, t_pm = clock(product, ab.mdp, prod)
            acc, t_ec = clock(accepting_states, pm)
            vi, t_vi = clock(max_reachability, pm.mdp, acc, "vi", repeat=2)
            lp, t_lp = clock(max_reachability, pm.mdp, acc, "lp", repeat=2)
            st, t_st = None, float("nan")
            if stormpy is not None:
                from ltlsynth.check.prism import storm_value

                st, t_st = clock(storm_value, ab.mdp, formula, binding=binding, stormpy=stormpy)
            if pol is not None and pol.env_ref == env.ref:
                act = pol.act
            elif hasattr(env, "optimal_actions") and pm.num_states <= 1000:
                # (Room solves its own optimum densely: fine for small rooms only)
                act = lambda s, q, env=env: env.optimal_actions(s)  # noqa: E731
            else:
                stay = env.actions.index("stay") if "stay" in env.actions else 0
                act = lambda s, q, a=stay: np.full(len(q), a, dtype=np.int64)  # noqa: E731
            t0 = time.perf_counter()
            choice = policy_choices(ab, pm, act)
            pv = float(policy_probability(pm, choice)[pm.initial])
            t_pol = time.perf_counter() - t0
            v_vi, v_lp = float(vi[pm.initial]), float(lp[pm.initial])
            print(
                f"{name:15} {cell:5g} {ab.grid.num_cells:7d} {ab.mixed.mean():6.1%} "
                f"{pm.num_states:8d} {pm.mdp.num_transitions:9d} {t_ab:7.2f} {t_pm:7.2f} "
                f"{t_ec:6.2f} {t_vi:7.2f} {t_lp:7.2f} {t_st:8.2f} {t_lp / t_vi:6.1f} "
                f"{t_st / t_vi:6.1f} {v_lp:8.5f} {abs(v_lp - v_vi):8.1e} "
                f"{abs(st - v_lp) if st is not None else float('nan'):8.1e} "
                f"{t_pol:6.2f} {pv:7.4f}",
                flush=True,
            )
    print(
        f"\nsamples per (cell, action) = {args.samples}, seed = {args.seed}; "
        f"Storm {'off' if stormpy is None else 'on'}; paper figures: "
        f"{', '.join(f'{k} {v.width_km} x {v.height_km} km' for k, v in PAPER.items())}"
    )


if __name__ == "__main__":
    main()
