"""The task suite (benchmarks/tasks/): every spec parses, its map loads, it sets no learner
option, the manifest lists exactly the folder's specs, and the runner works on one tiny task."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from ltlsynth.config import Options
from ltlsynth.errors import LtlsynthError
from ltlsynth.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "benchmarks" / "tasks"
#: The spec options that describe the task, not how LCNFQ learns it.
TASK_OPTIONS = {"horizon"}


def _bench() -> ModuleType:
    path = ROOT / "benchmarks" / "tasks.py"
    spec = importlib.util.spec_from_file_location("tasks_bench", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["tasks_bench"] = mod
    spec.loader.exec_module(mod)
    return mod


def _specs() -> list[Path]:
    return sorted(TASKS.glob("*.ltl"))


def test_the_manifest_lists_exactly_the_specs_of_the_folder() -> None:
    """A spec added without a manifest entry (or an entry without its file) would silently
    drop out of the table; breaks if the two drift apart."""
    bench = _bench()
    names = [t.name for t in bench.load_manifest()]
    assert len(names) == len(set(names))
    assert sorted(names) == sorted(p.stem for p in _specs())
    assert len(names) >= 16


def test_the_suite_covers_what_it_is_for() -> None:
    """The kinds of task the suite promises (each named in some task's ``covers``)."""
    covers = " ".join(t.covers for t in _bench().load_manifest())
    for kind in (
        "t1 then t2",
        "t2 then t1",
        "until",
        "reach-avoid",
        "reach-stay",
        "recurrence",
        "persistence",
        "safety with a bounded goal",
        "three targets",
        "new map",
        "grid env",
        "FromGym",
    ):
        assert kind in covers, kind


@pytest.mark.parametrize("path", _specs(), ids=lambda p: p.stem)
def test_every_suite_spec_parses_loads_its_env_and_sets_no_learner_option(path: Path) -> None:
    """Every task is trained with the command line's defaults: a spec that set a learner
    option (a discount, a budget, a fit switch) would be tuned, not a task a user wrote."""
    try:
        spec = load_spec(path)
    except LtlsynthError as exc:
        if "gymnasium" in str(exc):
            pytest.skip(f"gymnasium is not installed: {exc}")
        raise
    set_options = set(spec.options.non_default())
    assert set_options <= TASK_OPTIONS, set_options - TASK_OPTIONS
    assert spec.options.seed == Options().seed
    env = spec.load_env()
    s0 = env.reset_batch(4, np.random.default_rng(0))
    assert s0.shape == (4, env.state_dim)
    product = spec.product()
    assert product.num_q >= 1 and len(product.accepting_states) >= 1


def test_the_new_maps_load_and_their_starts_are_safe() -> None:
    """The suite's own maps: each loads, and the start carries no trap label."""
    from ltlsynth.envs.maps import load_map

    maps = sorted((TASKS / "maps").glob("*.toml"))
    assert len(maps) >= 2
    for path in maps:
        env = load_map(path)
        lab = env.labels_batch(env.reset_batch(1, np.random.default_rng(0)))[0]
        held = {n for n, v in zip(env.label_names, lab, strict=True) if v}
        assert not held & {"wall", "forbidden", "hazard", "unsafe"}, (path.name, held)


def test_the_recorded_exact_ceilings_are_the_envs_optima() -> None:
    """The grid tasks' ceilings are computed, not typed: breaks if suite.toml records a
    number the environment's exact optimum does not give."""
    bench = _bench()
    for task in bench.load_manifest():
        if task.ceiling_from == "exact":
            assert task.ceiling == pytest.approx(bench.ceiling(task), abs=1e-4), task.name


def test_the_mountain_car_ceiling_policy_reaches_the_flag() -> None:
    """The MountainCar ceiling of 1 (suite.toml): pushing along the velocity reaches the
    flag within the spec's 200 steps from every start drawn, and the goal is absorbing."""
    pytest.importorskip("gymnasium")
    from ltlsynth.envs.gym import mountain_car

    env = mountain_car()
    n = 32
    s = env.reset_batch(n, np.random.default_rng(1))
    reached = np.zeros(n, dtype=bool)
    for _ in range(200):
        a = np.where(s[:, 1] >= 0, 2, 0)
        s = env.step_batch(s, a, np.random.default_rng(0))
        reached |= env.labels_batch(s)[:, 0]
    assert reached.all()
    assert env.labels_batch(s)[:, 0].all()  # still past the flag: absorbing


def test_the_runner_trains_one_tiny_task_and_writes_its_row(tmp_path: Path) -> None:
    """The suite's one command end to end on the room with two cycles: the table names the
    task with its ceiling, the JSON row carries samples, env steps and CPU, and a run below
    the goal says why."""
    bench = _bench()
    out = tmp_path / "rows.json"
    code = bench.main(
        ["--tasks", "room", "--seeds", "1", "--runs", "10", "--config", "cycles=2",
         "--json", str(out)]
    )  # fmt: skip
    assert code == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["task"] for r in rows] == ["room_reach_avoid"]
    r = rows[0]
    assert r["env_steps"] >= r["samples"] > 0 and r["cpu"] > 0
    assert r["goal"] == pytest.approx(0.95 * 0.8)
    if r["success"] < r["goal"]:
        assert r["why"]


def test_the_cpu_limit_stops_a_run_and_says_how_far_it_got() -> None:
    """A run stopped by the benchmark's CPU limit is reported as such (not as a trained
    policy's success), with the cycles it ran."""
    bench = _bench()
    row = bench.run_one(str(TASKS / "room_reach_avoid.ltl"), 0, 10, {"cycles": 3}, 0.76, 0.0)
    assert row["gave_up"] and row["cycles"] == 1
    assert "CPU limit" in row["why"]
