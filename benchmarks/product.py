"""Print product steps per second on the Melas map: batched (N = 10^4) against N = 1 in a loop.

Usage::

    python benchmarks/product.py [--n 10000] [--steps 200] [--single-steps 5000] [--seed 0]

The environment is ``mars-melas`` from the registry (else ``specs/maps/mars-melas.toml``);
the automaton is the LDBA of ``specs/mars_exp1.ltl`` from the translator when it
works, else a hand-built DBA of the same mission ("reach t1, then reach t2 and stay
there, never u").  Actions are uniformly random and drawn before the clock starts; runs that
die are restarted only between timed blocks, so the batched figure counts every row of every
step (dead rows are cheap: they still go through the tables).  The table also shows the
environment's own step + labelling alone, to separate the product's overhead.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ltlsynth.automata import guards as G  # noqa: E402
from ltlsynth.automata.automaton import Automaton, Edge  # noqa: E402
from ltlsynth.envs.base import LabelledEnv  # noqa: E402
from ltlsynth.product import Product, RewardConfig  # noqa: E402


def load_melas() -> tuple[LabelledEnv, str]:
    """The Melas environment, from the registry or the map file."""
    try:
        from ltlsynth.envs.registry import load_env  # type: ignore[import-not-found]

        return load_env("mars-melas"), "registry mars-melas"
    except ImportError:
        from ltlsynth.envs.maps import load_map

        path = ROOT / "specs" / "maps" / "mars-melas.toml"
        return load_map(path), str(path.relative_to(ROOT))


def mission_dba() -> Automaton:
    """A hand-built DBA over (t1, t2, u): reach t1, then t2, then stay in t2; never u."""
    k = 3
    t1, t2 = G.literal(0, k), G.literal(1, k)
    nt1, nt2, nu = (G.literal(i, k, False) for i in range(k))
    edges = (
        Edge(0, nu & nt1, 0),
        Edge(0, nu & t1, 1),
        Edge(1, nu & nt2, 1),
        Edge(1, nu & t2, 2, frozenset({0})),
        Edge(2, nu & t2, 2, frozenset({0})),
    )
    return Automaton(("t1", "t2", "u"), 3, (0,), edges, 1, accepting_part=frozenset({0, 1, 2}))


def load_automaton() -> tuple[Automaton, str]:
    """The exp1 LDBA from the translator, or the hand-built DBA if translation fails."""
    formula = "F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)"
    try:
        from ltlsynth.automata.translate import translate
        from ltlsynth.ltl.parser import parse

        aut = translate(parse(formula), kind="ldba")
        return aut, f"translate({formula!r})"
    except Exception as exc:  # a benchmark should still time the product
        return mission_dba(), f"hand-built mission DBA (translation failed: {exc!r})"


class CachedEnv(LabelledEnv):
    """The Melas env's labels of one batch, replayed at no cost: isolates the product layer."""

    def __init__(self, env: LabelledEnv, n: int, seed: int) -> None:
        self.state_dim, self.actions, self.label_names = env.state_dim, env.actions, env.label_names
        rng = np.random.default_rng(seed)
        s = env.reset_batch(n, rng)
        for _ in range(20):
            s = env.step_batch(s, rng.integers(0, env.num_actions, size=n), rng)
        self._s, self._labels = s, env.labels_batch(s)

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self._s[:n]

    def step_batch(self, states, actions, rng):  # type: ignore[no-untyped-def]
        return states

    def labels_batch(self, states):  # type: ignore[no-untyped-def]
        return self._labels[: len(states)]


def time_batched(prod: Product, n: int, steps: int, seed: int) -> float:
    """Product steps per second with ``n`` runs stepped together."""
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, prod.num_env_actions, size=(steps, n))
    b = prod.reset(n, rng)
    prod.step(b, acts[0], rng)  # warm-up
    t0 = time.perf_counter()
    for i in range(steps):
        b = prod.step(b, acts[i], rng).batch
    return n * steps / (time.perf_counter() - t0)


def time_env_only(env: LabelledEnv, n: int, steps: int, seed: int) -> float:
    """Environment steps (step + labels) per second, no automaton."""
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, env.num_actions, size=(steps, n))
    s = env.reset_batch(n, rng)
    t0 = time.perf_counter()
    for i in range(steps):
        s = env.step_batch(s, acts[i], rng)
        env.labels_batch(s)
    return n * steps / (time.perf_counter() - t0)


def time_single(prod: Product, steps: int, seed: int) -> float:
    """Product steps per second with one run stepped at a time (restarted when it dies)."""
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, prod.num_env_actions, size=steps)
    b = prod.reset(1, rng)
    t0 = time.perf_counter()
    for i in range(steps):
        b, _, _, died = prod.step_one(b, int(acts[i]), rng)
        if died:
            b = prod.reset(1, rng)
    return steps / (time.perf_counter() - t0)


def best(timing: Callable[..., float], repeat: int) -> float:
    """The best of ``repeat`` rates (the machine may be shared)."""
    return max(timing() for _ in range(max(1, repeat)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=10_000)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--single-steps", type=int, default=5_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeat", type=int, default=3, help="best of this many timings")
    args = p.parse_args()

    env, env_name = load_melas()
    aut, aut_name = load_automaton()
    binding = {"t1": "target1", "t2": "target2", "u": "unsafe"}
    rows = []
    for random in (False, True):
        prod = Product(env, aut, binding, RewardConfig(random=random))
        batched = best(lambda p=prod: time_batched(p, args.n, args.steps, args.seed), args.repeat)
        single = best(lambda p=prod: time_single(p, args.single_steps, args.seed), args.repeat)
        rows.append((f"product (random reward={random})", batched, single))
    env_rate = best(lambda: time_env_only(env, args.n, args.steps, args.seed), args.repeat)
    cached = Product(CachedEnv(env, args.n, args.seed), aut, binding)
    layer = best(lambda: time_batched(cached, args.n, args.steps, args.seed), args.repeat)

    print(f"env: {env_name}; automaton: {aut_name} ({aut.num_states} states)")
    print(
        f"cpus: {os.cpu_count()}; numpy {np.__version__}; "
        f"N = {args.n}, {args.steps} steps, best of {args.repeat}"
    )
    print(f"{'what':<34} {'batched steps/s':>16} {'N=1 steps/s':>13} {'ratio':>8}")
    for name, batched, single in rows:
        print(f"{name:<34} {batched:>16.3e} {single:>13.3e} {batched / single:>8.0f}")
    print(f"{'env step + labels alone':<34} {env_rate:>16.3e}")
    print(f"{'product layer alone (env cached)':<34} {layer:>16.3e}")


if __name__ == "__main__":
    main()
