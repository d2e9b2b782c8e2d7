"""The task suite: LCNFQ with the command line's defaults on specs nobody tuned it for.

Usage::

    python benchmarks/tasks.py [--seeds 2] [--first-seed 0 | --seed-list 0,3] [--runs 100]
        [--jobs N] [--tasks NAME,NAME...] [--spec PATH ...] [--json FILE]
        [--config KEY=VALUE ...] [--cpu-limit S] [--ceilings] [--list]
    python benchmarks/tasks.py --compare FIRST.json SECOND.json

Each task is a spec file of ``benchmarks/tasks/`` (its maps in ``benchmarks/tasks/maps/``),
listed with what it covers and its *ceiling* in ``benchmarks/tasks/suite.toml``.  No spec
sets a learner option: each is trained exactly as ``ltlsynth run SPEC --seed S`` trains it,
through :func:`ltlsynth.pipeline.train_and_evaluate`, and its greedy policy is then run on
``--runs`` fresh runs (their own random stream).  Per task and seed the table gives:

- *success*: the fraction of the fresh runs that satisfy the spec within its horizon (at
  least one accepting-frontier hit, alive at the horizon);
- *samples*: the experience set; *env steps*: every environment step of the training, the
  learner's own test, confirmation and exam runs included;
- *CPU*: CPU seconds of the training (one torch thread);
- *ceiling*: the best success any policy can have, where it is known: the exact optimum of
  the grid tasks (:mod:`ltlsynth.envs.tasks`), or the maximal probability on a grid
  abstraction of the map (``ltlsynth check --abstraction``; a figure of the abstraction
  over an unbounded horizon, not of the continuous system within H) -- recorded in
  ``suite.toml``, recomputed with ``--ceilings``;
- *why*: for a run below 95 %, the trainer's stop reason and
  :func:`ltlsynth.pipeline.failure`'s line (which automaton states exploration never
  reached, or how the test runs ended).

``--tasks`` keeps the tasks whose name contains one of the comma-separated words;
``--spec PATH`` (repeatable) adds other spec files (``specs/mars_exp1.ltl``) to the run;
``--config KEY=VALUE`` overrides an :class:`~ltlsynth.synth.lcnfq.LcnfqConfig` field for
an ablation (the default run has none); ``--jobs N`` trains N runs at a time (one torch
thread each; the results do not depend on N); ``--json FILE`` writes every row
(``-``: standard output, the table then goes to standard error).  A task whose environment
cannot be loaded here (gymnasium missing) is skipped with a line saying so.
``--compare FIRST SECOND`` prints the ablation table of two ``--json`` files (success and
env steps per task side by side).  ``--cpu-limit S`` stops a run after the cycle that
passes S CPU seconds, and its row says how far it got (a budget for hopeless runs, so that
a table costs minutes, not hours; it is the benchmark's, not a learner setting).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "benchmarks" / "tasks"
MANIFEST = TASKS / "suite.toml"
#: A run counts as solved at this fraction of its task's ceiling (of 1 where none is known).
GOAL = 0.95


@dataclass(frozen=True)
class Task:
    """One suite entry: the spec file, what it covers, and how its ceiling is known."""

    name: str
    path: Path
    covers: str
    ceiling: float | None
    #: "abstraction <cell>", "exact", "known", or "" (none)
    ceiling_from: str
    cell: float | None = None
    #: for "exact": an equivalent formula on this env whose optimum the env knows
    exact_as: str | None = None


def load_manifest(path: Path = MANIFEST) -> list[Task]:
    """The tasks of ``suite.toml``, in its order (every spec of the folder must be listed)."""
    doc = tomllib.loads(path.read_text(encoding="utf-8"))
    out = []
    for name, entry in doc["task"].items():
        cell = entry.get("cell")
        out.append(
            Task(
                name=name,
                path=path.parent / f"{name}.ltl",
                covers=str(entry["covers"]),
                ceiling=entry.get("ceiling"),
                ceiling_from=str(entry.get("ceiling_from", "")),
                cell=None if cell is None else float(cell),
                exact_as=entry.get("exact_as"),
            )
        )
    return out


def ceiling(task: Task) -> float | None:
    """Compute ``task``'s ceiling afresh: the exact optimum, or the abstraction's (None).

    The abstraction: ``task.cell``-sided cells, 64 samples per cell and action (seed 0),
    the maximal probability of reaching an accepting end component of its product with the
    spec's automaton, by value iteration (:mod:`ltlsynth.check.mdp`), as
    ``ltlsynth check --abstraction`` computes it.
    """
    from ltlsynth.check.abstraction import abstract
    from ltlsynth.check.mdp import accepting_states, max_reachability
    from ltlsynth.check.mdp import product as mdp_product
    from ltlsynth.envs.tasks import optimal_probability
    from ltlsynth.errors import EnvError
    from ltlsynth.spec import load_spec

    spec = load_spec(task.path)
    if task.ceiling_from == "exact":
        env = spec.load_env()
        formula = task.exact_as or spec.formula
        try:
            hook = getattr(env, "bounded_value", None)
            value = hook(formula, spec.options.horizon) if callable(hook) else None
            return float(value) if value is not None else optimal_probability(env, formula)
        except EnvError:
            return None
    if task.cell is None:
        return None
    product = spec.product()
    ab = abstract(product.env, cell=task.cell, seed=0)
    pm = mdp_product(ab.mdp, product, max_states=2_000_000)
    return float(max_reachability(pm.mdp, accepting_states(pm), "vi")[pm.initial])


class _OverBudget(Exception):
    """Raised after a cycle once a run has spent its CPU limit (the benchmark's, not LCNFQ's)."""

    def __init__(self, trainer: Any) -> None:
        super().__init__("over the CPU limit")
        self.trainer = trainer


def _gave_up(name: str, seed: int, goal: float, trainer: Any, cpu: float) -> dict[str, Any]:
    """The row of a run stopped at the benchmark's CPU limit: how far it had got."""
    import numpy as np

    rec = trainer.history[-1]
    visits = np.bincount(trainer.experience.q, minlength=trainer.product.num_q)
    unreached = [q for q in range(trainer.product.num_q) if visits[q] == 0]
    return {
        "task": name,
        "seed": seed,
        "goal": goal,
        "success": 0.0,
        "samples": int(rec.samples),
        "env_steps": int(rec.env_steps),
        "cycles": len(trainer.history),
        "cpu": cpu,
        "seconds": float(trainer.seconds),
        "stop": "benchmark CPU limit",
        "why": (
            f"stopped by the benchmark's CPU limit after cycle {len(trainer.history)} "
            f"(best test success so far {max(r.success_rate for r in trainer.history):.0%}; "
            f"automaton states never visited: {unreached or 'none'}); not judged on fresh runs"
        ),
        "gave_up": True,
    }


def run_one(
    path: str,
    seed: int,
    runs: int,
    overrides: dict[str, Any],
    goal: float = GOAL,
    cpu_limit: float | None = None,
) -> dict[str, Any]:
    """Train on one spec with one seed as ``ltlsynth run SPEC --seed S`` does; its figures.

    ``goal``: the fresh success below which the row says why (``GOAL`` times the ceiling).
    ``cpu_limit``: stop the training after the first cycle that ends past this many CPU
    seconds and report how far it got (a row with ``gave_up``): the suite's budget for
    hopeless runs, not a learner setting.
    """
    import torch

    from ltlsynth.errors import LtlsynthError
    from ltlsynth.pipeline import failure, train_and_evaluate

    torch.set_num_threads(1)
    name = Path(path).stem
    c0 = time.process_time()

    def on_cycle(trainer: Any, rec: Any) -> None:
        if cpu_limit is not None and time.process_time() - c0 > cpu_limit and not trainer.finished:
            raise _OverBudget(trainer)

    try:
        ev = train_and_evaluate(path, seed=seed, fresh_runs=runs, on_cycle=on_cycle, **overrides)
    except _OverBudget as over:
        return _gave_up(name, seed, goal, over.trainer, time.process_time() - c0)
    except LtlsynthError as exc:
        return {
            "task": name,
            "seed": seed,
            "goal": goal,
            "error": exc.one_line() if hasattr(exc, "one_line") else str(exc),
            "cpu": time.process_time() - c0,
        }
    s, fresh = ev.outcome.summary, ev.fresh
    assert fresh is not None
    success = float(fresh.success_rate)
    why = ""
    if success < goal - 1e-9:
        why = str(s.get("stop_reason", ""))
        line = failure(ev.outcome, goal)
        if line:
            why += f"; {line}"
    return {
        "task": name,
        "seed": seed,
        "success": success,
        "goal": goal,
        "samples": int(s["samples"]),
        "env_steps": int(s["env_steps"]),
        "cycles": int(s["cycles"]),
        "cpu": ev.cpu,
        "seconds": ev.seconds,
        "stop": str(s.get("stop_reason", "")),
        "why": why,
    }


def _job(job: tuple[str, int, int, dict[str, Any], float, float | None]) -> dict[str, Any]:
    return run_one(*job)


def _loadable(path: Path) -> str | None:
    """None when the spec and its environment load here, else why not (one line)."""
    from ltlsynth.errors import LtlsynthError
    from ltlsynth.spec import load_spec

    try:
        load_spec(path)
    except LtlsynthError as exc:
        return exc.one_line() if hasattr(exc, "one_line") else str(exc)
    return None


def table(
    rows: list[dict[str, Any]], order: list[str], ceilings: dict[str, str], runs: int
) -> str:
    """The suite's Markdown table: one line per task, the seeds' figures side by side."""
    out = [
        f"| task | success ({runs} fresh runs per seed) | seeds at the goal | samples (mean) "
        "| env steps (mean) | CPU s (mean) | ceiling | why (runs below the goal) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    solved = 0
    for name in order:
        per = [r for r in rows if r["task"] == name]
        if not per:
            continue
        ok = [r for r in per if "error" not in r]
        errs = [f"seed {r['seed']}: {r['error']}" for r in per if "error" in r]
        succ = " / ".join(
            f"cut at cycle {r['cycles']}" if r.get("gave_up") else f"{100 * r['success']:.0f} %"
            for r in ok
        )
        good = sum(r["success"] >= r["goal"] - 1e-9 for r in ok)
        solved += good == len(per)
        why = "; ".join(
            [f"seed {r['seed']}: {r['why']}" for r in ok if r["why"]] + errs
        ).replace("|", "/")

        def mean(key: str, ok: list[dict[str, Any]] = ok) -> str:
            return f"{statistics.fmean(r[key] for r in ok):.0f}" if ok else "-"

        cpu = f"{statistics.fmean(r['cpu'] for r in ok):.1f}" if ok else "-"
        out.append(
            f"| {name} | {succ or '-'} | {good} of {len(per)} | {mean('samples')} | "
            f"{mean('env_steps')} | {cpu} | {ceilings.get(name, '-')} | {why} |"
        )
    out.append("")
    out.append(
        f"{solved} of {len({r['task'] for r in rows})} tasks at the goal on every seed "
        f"(goal: {GOAL:.0%} of the ceiling, of 1 where none is known)"
    )
    return "\n".join(out)


def compare(before: dict[str, Any], after: dict[str, Any]) -> str:
    """An ablation table of two ``--json`` files: per task, success and env steps side by side."""
    out = [
        "| task | success, first | success, second | at the goal (first / second) | env steps, "
        "first (mean) | env steps, second (mean) |",
        "|---|---|---|---|---|---|",
    ]
    names = list(dict.fromkeys(r["task"] for r in before["rows"] + after["rows"]))
    tot = [0, 0]
    for name in names:
        cols = []
        for doc in (before, after):
            per = [r for r in doc["rows"] if r["task"] == name and "error" not in r]
            succ = " / ".join(
                "cut" if r.get("gave_up") else f"{100 * r['success']:.0f} %" for r in per
            )
            good = sum(r["success"] >= r["goal"] - 1e-9 for r in per)
            steps = f"{statistics.fmean(r['env_steps'] for r in per):.0f}" if per else "-"
            cols.append((succ or "-", good, len(per), steps))
        (s0, g0, n0, e0), (s1, g1, n1, e1) = cols
        tot[0] += g0
        tot[1] += g1
        out.append(f"| {name} | {s0} | {s1} | {g0} of {n0} / {g1} of {n1} | {e0} | {e1} |")
    out.append("")
    out.append(f"runs at the goal: {tot[0]} (first) and {tot[1]} (second)")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Run the suite and print the table."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from lcnfq_mars import parse_overrides

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--seed-list", default=None, help="comma-separated seeds (instead of --seeds)")
    ap.add_argument("--runs", type=int, default=100, help="fresh runs per trained policy")
    ap.add_argument("--jobs", type=int, default=1, help="runs trained at a time")
    ap.add_argument("--tasks", default=None, help="comma-separated words of task names")
    ap.add_argument("--spec", action="append", default=[], help="another spec file to run")
    ap.add_argument("--json", default=None, metavar="FILE", help="write the rows ('-': stdout)")
    ap.add_argument(
        "--config", action="append", default=[], metavar="KEY=VALUE", help="LcnfqConfig override"
    )
    ap.add_argument(
        "--cpu-limit",
        type=float,
        default=None,
        metavar="S",
        help="stop a run after the cycle that passes S CPU seconds (and say how far it got)",
    )
    ap.add_argument("--ceilings", action="store_true", help="recompute the ceilings, then stop")
    ap.add_argument("--list", action="store_true", help="list the tasks and what they cover")
    ap.add_argument(
        "--compare",
        nargs=2,
        metavar=("FIRST", "SECOND"),
        default=None,
        help="print the ablation table of two --json files, then stop",
    )
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    if args.compare:
        first, second = (json.loads(Path(f).read_text(encoding="utf-8")) for f in args.compare)
        print(compare(first, second))
        return 0
    overrides = parse_overrides(args.config)
    tasks = load_manifest()
    if args.tasks:
        words = [w.strip() for w in args.tasks.split(",") if w.strip()]
        tasks = [t for t in tasks if any(w in t.name for w in words)]
    report: TextIO = sys.stderr if args.json == "-" else sys.stdout
    if args.list:
        for t in tasks:
            print(f"{t.name:28} {t.covers}", file=report)
        return 0
    if args.ceilings:
        for t in tasks:
            t0 = time.process_time()
            value = ceiling(t)
            shown = "-" if value is None else f"{value:.4f}"
            print(
                f"{t.name:28} {shown:>8} (recorded {t.ceiling}, {t.ceiling_from}; "
                f"{time.process_time() - t0:.1f} s CPU)",
                file=report,
                flush=True,
            )
        return 0
    seeds = (
        [int(x) for x in args.seed_list.split(",")]
        if args.seed_list
        else list(range(args.first_seed, args.first_seed + args.seeds))
    )
    paths: list[tuple[str, Path, float]] = [
        (t.name, t.path, GOAL * (1.0 if t.ceiling is None else t.ceiling)) for t in tasks
    ]
    paths += [(Path(p).stem, Path(p).resolve(), GOAL) for p in args.spec]
    runnable = []
    for name, path, goal in paths:
        why = _loadable(path)
        if why is not None:
            print(f"skipped {name}: {why}", file=report)
        else:
            runnable.append((name, path, goal))
    jobs = [
        (str(path), seed, args.runs, overrides, goal, args.cpu_limit)
        for _, path, goal in runnable
        for seed in seeds
    ]
    rows: list[dict[str, Any]] = []

    def note(r: dict[str, Any]) -> None:
        rows.append(r)
        if args.verbose:
            print(json.dumps(r), file=sys.stderr, flush=True)

    if args.jobs > 1:
        os.environ["OMP_NUM_THREADS"] = "1"
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            for r in pool.map(_job, jobs):
                note(r)
    else:
        for job in jobs:
            note(_job(job))
    ceilings = {
        t.name: "-" if t.ceiling is None else f"{t.ceiling:.3g} ({t.ceiling_from})" for t in tasks
    }
    if overrides:
        print(f"LcnfqConfig overrides: {overrides}", file=report)
    print(
        f"LCNFQ with the command line's defaults on {len(runnable)} tasks, seeds "
        f"{','.join(map(str, seeds))}",
        file=report,
    )
    print(table(rows, [n for n, _, _ in runnable], ceilings, args.runs), file=report)
    if args.json:
        text = json.dumps({"seeds": seeds, "overrides": overrides, "rows": rows}, indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
