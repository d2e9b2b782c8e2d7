"""The registry, the small exact tasks (against Monte Carlo), and the Mars rover maps."""

from __future__ import annotations

import itertools
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.maps import MapEnv
from ltlsynth.envs.regions import Disc
from ltlsynth.envs.registry import list_envs, load_env
from ltlsynth.envs.tasks import (
    REACH_AVOID,
    Corridor,
    Room,
    formula_key,
    optimal_probability,
    patrol,
)
from ltlsynth.errors import EnvError, MapError
from ltlsynth.ltl.parser import parse

REPO = Path(__file__).resolve().parents[1]


def reach_avoid_rate(env: LabelledEnv, policy, n: int, horizon: int, seed: int) -> int:
    """Count the runs that reach ``goal`` within ``horizon`` steps with no ``hole`` before."""
    rng = np.random.default_rng(seed)
    goal, hole = env.label_index(["goal", "hole"])
    s = env.reset_batch(n, rng)
    lab = env.labels_batch(s)
    bad = lab[:, hole].copy()
    good = lab[:, goal] & ~bad
    for _ in range(horizon):
        s = env.step_batch(s, policy(s), rng)
        lab = env.labels_batch(s)
        bad |= lab[:, hole] & ~good
        good |= lab[:, goal] & ~bad
    return int(good.sum())


def assert_in_ci(successes: int, n: int, p: float, level: float = 0.999) -> None:
    ci = binomtest(successes, n).proportion_ci(confidence_level=level, method="exact")
    assert ci.low <= p <= ci.high, (successes / n, p, ci)


# ------------------------------------------------------------------ registry
def test_registry_names() -> None:
    names = [e.name for e in list_envs()]
    assert {"mars-melas", "mars-coprates", "corridor", "room", "patrol"} <= set(names)
    for info in list_envs():
        env = load_env(info.name)
        assert isinstance(env, LabelledEnv)
        assert env.ref == info.name
        assert info.description


def test_load_env_map_path_relative_to_base_dir() -> None:
    env = load_env("maps/mars-coprates.toml", base_dir=REPO / "specs")
    assert isinstance(env, MapEnv)
    assert env.ref == "maps/mars-coprates.toml"
    assert env.label_names == ("target", "unsafe")


def test_load_env_errors(tmp_path: Path) -> None:
    with pytest.raises(EnvError, match="unknown environment 'mars'"):
        load_env("mars")
    with pytest.raises(EnvError, match="not found"):
        load_env("nope.toml", base_dir=tmp_path)
    with pytest.raises(EnvError, match="cannot import"):
        load_env("no_such_module_xyz:make", trust=["no_such_module_xyz"])
    with pytest.raises(EnvError, match="has no attribute"):
        load_env("math:no_such_factory", trust=["math"])
    with pytest.raises(EnvError, match="not a LabelledEnv"):
        load_env("builtins:dict", trust=["builtins"])
    with pytest.raises(EnvError, match="empty"):
        load_env("  ")
    bad = tmp_path / "bad.toml"
    bad.write_text("[area]\nwidth = 'wide'\nheight = 1\n")
    with pytest.raises(MapError, match=r"area\.width"):
        load_env("bad.toml", base_dir=tmp_path)


def test_load_env_factory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "my_envs_mod.py").write_text(
        textwrap.dedent(
            """
            from ltlsynth.envs.tasks import Corridor

            def make():
                return Corridor(length=3, start_cell=1)

            def broken():
                raise RuntimeError("boom")
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    env = load_env("my_envs_mod:make", trust=["my_envs_mod"])
    assert isinstance(env, Corridor) and env.length == 3
    with pytest.raises(EnvError, match="the factory failed: RuntimeError: boom"):
        load_env("my_envs_mod:broken", trust=["my_envs_mod"])
    sys.modules.pop("my_envs_mod", None)


# ------------------------------------------------------------------ protocol basics
@pytest.mark.parametrize("name", ["corridor", "room", "patrol", "mars-melas", "mars-coprates"])
def test_protocol_shapes_and_per_step_forms(name: str) -> None:
    env = load_env(name)
    rng = np.random.default_rng(0)
    s = env.reset_batch(7, rng)
    assert s.shape == (7, env.state_dim) and s.dtype == np.float64
    nxt = env.step_batch(s, rng.integers(0, env.num_actions, 7), rng)
    assert nxt.shape == s.shape
    lab = env.labels_batch(nxt)
    assert lab.shape == (7, len(env.label_names)) and lab.dtype == bool
    one = env.reset(seed=5)
    assert np.array_equal(one, env.reset(seed=5))
    assert env.step(one, 0, np.random.default_rng(1)).shape == (env.state_dim,)
    assert env.labels(one) <= set(env.label_names)
    lo, hi = env.bounds()  # type: ignore[attr-defined]
    assert lo.shape == hi.shape == (env.state_dim,)


# ------------------------------------------------------------------ small exact tasks
def test_formula_key_normalises_conjunction_order() -> None:
    assert formula_key("F goal & G !hole") == formula_key("(G !hole) & (F goal)")
    assert formula_key("F goal") != formula_key("G !hole")


@pytest.mark.parametrize(
    ("one", "other"),
    [("G (a | b)", "G a | b"), ("F (a & F b)", "F a & F b"), ("a U (b U c)", "(a U b) U c")],
)
def test_formula_key_keeps_apart_texts_that_differ_in_parentheses(one: str, other: str) -> None:
    # Broken by a key that strips parentheses from the text: both texts got one key.
    assert formula_key(one) != formula_key(other)
    assert formula_key(parse(one)) == formula_key(one)


def test_known_optima_answer_for_the_formula_not_its_letters() -> None:
    # Broken by a text key: "F (goal & G !hole)" stripped and split on "&" gave the key of
    # "F goal & G !hole", so the table answered for a formula it does not hold.
    env = Corridor(6, 0.2, 2)
    assert env.exact_value("(G (!hole)) & F goal") == env.exact_value(REACH_AVOID)
    assert env.exact_value("F (goal & G !hole)") is None
    with pytest.raises(EnvError):
        optimal_probability(env, "F (goal & G !hole)")


@pytest.mark.parametrize(
    ("length", "slip", "cell", "expect"),
    [
        (6, 0.2, 2, (1 - 0.25**3) / (1 - 0.25**7)),
        (4, 0.5, 1, 2 / 5),  # fair coin: a / N
        (5, 0.0, 0, 1.0),
        (5, 0.7, 0, (1 - (0.3 / 0.7) ** 1) / (1 - (0.3 / 0.7) ** 6)),  # "left" is the best move
    ],
)
def test_corridor_gamblers_ruin(length: int, slip: float, cell: int, expect: float) -> None:
    env = Corridor(length=length, slip=slip, start_cell=cell)
    assert env.exact_value(REACH_AVOID) == pytest.approx(expect, abs=1e-12)
    assert env.exact_value("F goal") == pytest.approx(expect, abs=1e-12)
    assert env.exact_value("G !hole") == 1.0
    assert env.exact_value("G F goal") is None
    assert env.bounded_value(REACH_AVOID, 2000) == pytest.approx(expect, abs=1e-9)


@given(
    st.integers(1, 8),
    st.floats(0.0, 0.95),
    st.data(),
)
@settings(max_examples=50)
def test_corridor_value_solves_the_bellman_equation(length: int, slip: float, data) -> None:
    """V(k) = q V(k+1) + (1-q) V(k-1) on the interior, V(-1) = 0, V(L) = 1."""
    q = max(slip, 1 - slip)
    v = [0.0] + [Corridor(length, slip, c).exact_value(REACH_AVOID) for c in range(length)] + [1.0]
    for k in range(1, length + 1):
        assert v[k] == pytest.approx(q * v[k + 1] + (1 - q) * v[k - 1], abs=1e-9)
    assert all(a <= b + 1e-12 for a, b in itertools.pairwise(v))  # increasing


def test_corridor_monte_carlo_matches_exact() -> None:
    env = Corridor()
    n = 20000
    hits = reach_avoid_rate(env, env.optimal_actions, n, horizon=200, seed=11)
    assert_in_ci(hits, n, env.bounded_value(REACH_AVOID, 200))
    assert env.bounded_value(REACH_AVOID, 200) == pytest.approx(env.exact_value(REACH_AVOID))
    # a worse policy (stay) never reaches the goal
    assert reach_avoid_rate(env, lambda s: np.full(len(s), 2), 500, 50, seed=1) == 0


def test_corridor_states_are_continuous_but_offsets_invariant() -> None:
    env = Corridor()
    rng = np.random.default_rng(3)
    s = env.reset_batch(1000, rng)
    frac = s - np.floor(s)
    assert len(np.unique(s)) == 1000 and np.all((frac > 0) & (frac < 1))
    for _ in range(30):
        s = env.step_batch(s, rng.integers(0, 3, 1000), rng)
    assert np.allclose(s - np.floor(s), frac)


def test_room_value_is_one_minus_slip() -> None:
    for p in (0.0, 0.1, 0.2, 0.35):
        env = Room(slip=p)
        assert env.exact_value(REACH_AVOID) == pytest.approx(1 - p, abs=1e-9)
    env = Room()
    assert env.bounded_value(REACH_AVOID, 50) == pytest.approx(0.8, abs=1e-5)
    assert env.bounded_value(REACH_AVOID, 3) == 0.0  # the goal is 8 moves away
    v = env.cell_values()
    assert v[2, 2] == pytest.approx(0.8)  # on the bridge: the one risky move is ahead
    assert v[2, 3] == pytest.approx(1.0)  # past the river: safe
    assert v[0, 2] == 0.0  # a hole


def test_room_value_iteration_fixed_point() -> None:
    env = Room(slip=0.3, holes=((1, 1), (2, 1), (3, 1), (2, 3)), goals=((4, 4),))
    v = env.cell_values().reshape(-1)
    P = env.cell_transitions()
    absorbing = (env._goal | env._hole).reshape(-1)
    best = (P @ v).max(axis=0)
    assert np.allclose(np.where(absorbing, v, best), v, atol=1e-9)


def test_room_monte_carlo_matches_exact() -> None:
    env = Room()
    n = 20000
    hits = reach_avoid_rate(env, env.optimal_actions, n, horizon=60, seed=12)
    assert_in_ci(hits, n, env.exact_value(REACH_AVOID))


def test_room_walls_and_absorbing_cells() -> None:
    env = Room()
    rng = np.random.default_rng(0)
    s = np.array([[0.5, 0.5]] * 2000)
    nxt = env.step_batch(s, np.zeros(2000, dtype=np.int64), rng)  # left, into the wall
    assert set(map(tuple, np.floor(nxt).astype(int))) <= {(0, 0), (0, 1)}
    hole = np.array([[1.5, 2.5]] * 10)
    assert np.array_equal(env.step_batch(hole, np.ones(10, dtype=np.int64), rng), hole)
    with pytest.raises(EnvError):
        Room(holes=((9, 9),))


def test_optimal_probability_table() -> None:
    assert optimal_probability("room", "F goal & G !hole") == pytest.approx(0.8)
    assert optimal_probability("corridor", "G !hole") == 1.0
    assert optimal_probability("patrol", "G F a & G F b") == 1.0
    with pytest.raises(EnvError, match="no known optimal probability"):
        optimal_probability("patrol", "G F h")


def test_patrol_shuttle_policy_visits_both_regions_and_avoids_the_hazard() -> None:
    """The documented optimum 1: a two-phase shuttle through the pass never fails."""
    env = patrol()
    n, horizon = 500, 400
    rng = np.random.default_rng(4)
    s = env.reset_batch(n, rng)
    ia, ib, ih = env.label_index(["a", "b", "h"])
    left, right, up, down = (env.actions.index(a) for a in ("left", "right", "up", "down"))
    phase = np.zeros(n, dtype=bool)  # False: heading to b
    visits = np.zeros(n, dtype=np.int64)
    hazard = np.zeros(n, dtype=bool)
    for _ in range(horizon):
        lab = env.labels_batch(s)
        arrived = np.where(phase, lab[:, ia], lab[:, ib])
        visits += arrived
        phase ^= arrived
        tx = np.where(phase, 1.25, 8.75)
        x, y = s[:, 0], s[:, 1]
        in_pass = y > 3.0
        need_pass = (np.minimum(x, tx) < 5.6) & (np.maximum(x, tx) > 4.4)
        act = np.where(x < tx, right, left)
        act = np.where(need_pass & ~in_pass, up, act)
        act = np.where(~need_pass & (y > 2.5), down, act)
        s = env.step_batch(s, act, rng)
        hazard |= env.labels_batch(s)[:, ih]
    assert not hazard.any()
    assert visits.min() >= 6  # each run keeps shuttling


# ------------------------------------------------------------------ the Mars maps
def _centre(env: MapEnv, name: str) -> np.ndarray:
    reg = env.spec.region(name).region
    assert isinstance(reg, Disc)
    return np.asarray(reg.center)


def _distance_to_label(env: MapEnv, point: np.ndarray, label: str, radius: float) -> float:
    """Approximate distance from ``point`` to the nearest ``label`` state (grid search)."""
    g = np.linspace(-radius, radius, 801)
    xx, yy = np.meshgrid(g, g)
    pts = point + np.stack([xx.ravel(), yy.ravel()], axis=1)
    hit = env.labels_batch(pts)[:, env.label_names.index(label)]
    return float(np.linalg.norm(pts[hit] - point, axis=1).min()) if hit.any() else math.inf


def test_melas_geometry_as_documented() -> None:
    env = load_env("mars-melas")
    assert isinstance(env, MapEnv)
    spec = env.spec
    assert (spec.width, spec.height, spec.unit) == (456.98, 322.58, "km")
    assert env.label_names == ("target1", "target2", "unsafe")
    assert env.actions == ("left", "right", "up", "down", "stay")
    assert spec.dynamics.step == "uniform" and spec.dynamics.step_max == 2.0
    assert spec.dynamics.stay_radius == 0.02
    t1, t2 = _centre(env, "rsl-site-1"), _centre(env, "rsl-site-2")
    for name in ("rsl-site-1", "rsl-site-2"):
        assert spec.region(name).region.radius * 2 == pytest.approx(19.12)  # type: ignore[attr-defined]
    start = env.start_state
    assert start is not None and env.labels(start) == frozenset()
    assert 15 <= np.linalg.norm(start - t1) <= 25
    assert 15 <= np.linalg.norm(t2 - t1) <= 31
    # target 2 is the risky one: unsafe terrain much closer to its rim than to target 1's
    d1 = _distance_to_label(env, t1, "unsafe", 25.0) - 9.56
    d2 = _distance_to_label(env, t2, "unsafe", 25.0) - 9.56
    assert d2 < 2.0 < d1


def test_coprates_geometry_as_documented() -> None:
    env = load_env("mars-coprates")
    assert isinstance(env, MapEnv)
    assert (env.spec.width, env.spec.height) == (323.47, 215.05)
    assert env.label_names == ("target", "unsafe")
    t = _centre(env, "rsl-site")
    start = env.start_state
    assert start is not None and env.labels(start) == frozenset()
    assert 15 <= np.linalg.norm(start - t) <= 30


@pytest.mark.parametrize("name", ["mars-melas", "mars-coprates"])
def test_targets_and_unsafe_terrain_are_disjoint(name: str) -> None:
    env = load_env(name)
    assert isinstance(env, MapEnv)
    rng = np.random.default_rng(0)
    pts = rng.uniform([0, 0], [env.spec.width, env.spec.height], size=(400_000, 2))
    lab = env.labels_batch(pts)
    u = env.label_names.index("unsafe")
    for j, n in enumerate(env.label_names):
        if n != "unsafe":
            assert lab[:, j].any() and not (lab[:, j] & lab[:, u]).any()


def _waypoint_policy(env: MapEnv, waypoints: list[tuple[float, float]]):
    """Follow waypoints with axis moves (x first when far off in x), one waypoint a phase."""
    wp = np.asarray(waypoints)
    right, left, up, down = (env.actions.index(a) for a in ("right", "left", "up", "down"))

    def act(s: np.ndarray, k: np.ndarray) -> np.ndarray:
        d = wp[np.minimum(k, len(wp) - 1)] - s
        horiz = np.abs(d[:, 0]) >= np.abs(d[:, 1])
        return np.where(horiz, np.where(d[:, 0] > 0, right, left), np.where(d[:, 1] > 0, up, down))

    return act


@pytest.mark.parametrize(
    ("name", "waypoints", "labels_seq"),
    [
        ("mars-melas", [(214.0, 160.0), (226.0, 160.0), (236.0, 160.0)], ["target1", "target2"]),
        ("mars-coprates", [(162.0, 100.0), (170.0, 100.0), (176.0, 106.0)], ["target"]),
    ],
)
def test_mars_missions_are_feasible_by_a_simple_controller(
    name: str, waypoints: list, labels_seq: list
) -> None:
    """A waypoint follower completes the mission safely in most runs: the task is solvable."""
    env = load_env(name)
    assert isinstance(env, MapEnv)
    n, rng = 400, np.random.default_rng(7)
    act = _waypoint_policy(env, waypoints)
    s = env.reset_batch(n, rng)
    k = np.zeros(n, dtype=np.int64)
    stage = np.zeros(n, dtype=np.int64)
    unsafe = np.zeros(n, dtype=bool)
    idx = env.label_index(labels_seq)
    u = env.label_names.index("unsafe")
    for _ in range(150):
        a = act(s, k)
        at = np.linalg.norm(s - np.asarray(waypoints)[np.minimum(k, len(waypoints) - 1)], axis=1)
        a = np.where((k == len(waypoints) - 1) & (at < 3.0), env.actions.index("stay"), a)
        s = env.step_batch(s, a, rng)
        k = np.where(at < 1.5, np.minimum(k + 1, len(waypoints) - 1), k)
        lab = env.labels_batch(s)
        unsafe |= lab[:, u]
        hit = lab[np.arange(n), idx[np.minimum(stage, len(idx) - 1)]] & (stage < len(idx))
        stage += hit
    success = (stage == len(idx)) & ~unsafe
    assert success.mean() >= 0.95


@pytest.mark.parametrize("name", ["mars-melas", "mars-coprates"])
def test_mars_maps_match_the_papers_figures(name: str) -> None:
    from ltlsynth.envs.mars import PAPER, STAY_RADIUS_KM, STEP_MAX_KM, task_map

    task = PAPER[name]
    env = task_map(name)
    assert env.ref == name
    assert (env.spec.width, env.spec.height) == (task.width_km, task.height_km)
    assert env.label_names == task.labels
    assert env.spec.dynamics.step_max == STEP_MAX_KM
    assert env.spec.dynamics.stay_radius == STAY_RADIUS_KM
    targets = [r for r in env.spec.regions if r.labels[0] != "unsafe"]
    assert targets and all(
        isinstance(r.region, Disc) and r.region.radius * 2 == pytest.approx(task.target_diameter_km)
        for r in targets
    )
    with pytest.raises(EnvError, match="unknown Mars task"):
        task_map("mars-olympus")
