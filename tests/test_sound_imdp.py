"""The robust algorithms of ``check/sound/imdp.py`` against Storm and an independent reference.

* Reachability on random graph-preserving interval MDPs (every lower bound positive, the
  semantics Storm 2.0's interval models support) equals Storm's cooperative ``Pmax``.
* On random interval MDPs with zero lower bounds (where a resolution may cut an edge) and
  with acceptance marks, the bounds equal those of the *vertex MDP*: every row replaced by
  the vertices of its interval polytope (an ordinary MDP; randomising over vertices never
  helps a single player), solved by ``check/mdp.py`` (reachability, accepting end
  components) and by Storm's LTL engine (``Pmin``/``Pmax`` of ``GF m0 & GF m1``).
* Stopping the iteration early keeps the bounds on the right side of the value.
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ltlsynth.check.mdp import FiniteMDP, ProductMDP, accepting_states, max_reachability
from ltlsynth.check.sound.imdp import (
    IntervalMDP,
    accepting_region,
    end_components,
    max_reach,
    rejecting_region,
    robust_step,
)

TOL = 1e-6


# ----------------------------------------------------------------------------- generators
def random_imdp(seed: int, *, n_max: int = 6, positive: bool = False, sets: int = 0) -> IntervalMDP:
    """A random interval MDP: 2..n_max states, 1..3 rows each, 1..4 entries a row.

    Intervals come from a random distribution widened by random amounts (so the polytope is
    never empty); with ``positive`` every lower bound is at least 0.05.  With ``sets`` each
    state carries random marks, copied onto every entry that enters it (state-based marks,
    which Storm's LTL engine can read as labels).
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, n_max + 1))
    state_marks = rng.integers(0, 1 << sets, size=n) if sets else np.zeros(n, dtype=np.int64)
    rows = []
    for _ in range(n):
        rs = []
        for _ in range(int(rng.integers(1, 4))):
            k = int(rng.integers(1, min(4, n) + 1))
            succ = rng.choice(n, size=k, replace=False)
            p = rng.dirichlet(np.ones(k))
            if positive:
                p = 0.05 + (1 - 0.05 * k) * p
                lo = np.maximum(0.05, p - rng.uniform(0, 0.2, k) * (rng.random(k) < 0.6))
            else:
                lo = np.maximum(0.0, p - rng.uniform(0, 0.5, k))
                lo[rng.random(k) < 0.3] = 0.0
            up = np.minimum(1.0, p + rng.uniform(0, 0.4, k) * (rng.random(k) < 0.7))
            rs.append(
                {
                    int(t): (float(a), float(b), int(state_marks[t]))
                    for t, a, b in zip(succ, lo, up, strict=True)
                }
            )
        rows.append(rs)
    return IntervalMDP.from_rows(rows)


def vertices(lo: np.ndarray, up: np.ndarray) -> list[np.ndarray]:
    """Every vertex of ``{p : lo <= p <= up, sum p = 1}``: sort-and-fill in every order."""
    out: list[np.ndarray] = []
    k = len(lo)
    for perm in itertools.permutations(range(k)):
        p = lo.copy()
        free = 1.0 - lo.sum()
        for i in perm:
            add = min(up[i] - lo[i], max(free, 0.0))
            p[i] += add
            free -= add
        if not any(np.allclose(p, v, atol=1e-12) for v in out):
            out.append(p)
    return out


def vertex_mdp(m: IntervalMDP) -> tuple[FiniteMDP, np.ndarray]:
    """The vertex MDP of ``m`` and the marks of its entries."""
    choices: list[list[dict[int, float]]] = []
    marks: list[int] = []
    for s in range(m.num_states):
        cs = []
        for r in range(m.row_groups[s], m.row_groups[s + 1]):
            a, b = m.row_ptr[r], m.row_ptr[r + 1]
            for v in vertices(m.low[a:b], m.up[a:b]):
                d: dict[int, float] = {}
                for e, pv in zip(range(a, b), v, strict=True):
                    if pv > 0:
                        d[int(m.succ[e])] = d.get(int(m.succ[e]), 0.0) + float(pv)
                tot = sum(d.values())
                cs.append({t: pv / tot for t, pv in d.items()})
        choices.append(cs)
    fm = FiniteMDP.from_choices(choices, [0] * m.num_states, ())
    # marks per entry of the vertex MDP: state-based marks of the target
    tm = np.zeros(m.num_states, dtype=np.int64)
    tm[m.succ] = m.marks
    marks = tm[fm.succ]
    return fm, marks


def _dummy_product(fm: FiniteMDP, marks: np.ndarray, sets: int) -> ProductMDP:
    n = fm.num_states
    return ProductMDP(
        fm,
        marks,
        sets,
        np.arange(n),
        np.zeros(n, np.int64),
        -1,
        -1,
        np.zeros(fm.num_choices, np.int64),
        1,
        0,
    )


# ----------------------------------------------------------------------------- Storm side
def _drn_interval(m: IntervalMDP, target: np.ndarray) -> str:
    lines = [
        "@type: MDP",
        "@parameters",
        "",
        "@reward_models",
        "",
        "@nr_states",
        str(m.num_states),
        "@nr_choices",
        str(m.num_rows),
        "@model",
    ]
    for s in range(m.num_states):
        lab = (" init" if s == 0 else "") + (" goal" if target[s] else "")
        lines.append(f"state {s}{lab}")
        for i, r in enumerate(range(m.row_groups[s], m.row_groups[s + 1])):
            lines.append(f"\taction {i}")
            agg: dict[int, list[float]] = {}
            for e in range(m.row_ptr[r], m.row_ptr[r + 1]):
                t = int(m.succ[e])
                agg.setdefault(t, [0.0, 0.0])
                agg[t][0] += m.low[e]
                agg[t][1] += m.up[e]
            for t, (a, b) in sorted(agg.items()):
                lines.append(f"\t\t{t} : [{float(a)!r}, {float(min(b, 1.0))!r}]")
    return "\n".join(lines) + "\n"


def _drn_plain(fm: FiniteMDP, labels: dict[str, np.ndarray], init: int) -> str:
    lines = [
        "@type: MDP",
        "@parameters",
        "",
        "@reward_models",
        "",
        "@nr_states",
        str(fm.num_states),
        "@nr_choices",
        str(fm.num_choices),
        "@model",
    ]
    for s in range(fm.num_states):
        lab = (" init" if s == init else "") + "".join(f" {k}" for k, v in labels.items() if v[s])
        lines.append(f"state {s}{lab}")
        for i, c in enumerate(fm.choices(s)):
            lines.append(f"\taction {i}")
            for t, p in sorted(c.items()):
                lines.append(f"\t\t{t} : {float(p)!r}")
    return "\n".join(lines) + "\n"


def _storm_env(stormpy):  # type: ignore[no-untyped-def]
    env = stormpy.Environment()
    mm = env.solver().min_max
    mm = mm() if callable(mm) else mm
    try:
        mm.precision = stormpy.Rational("1/10000000000000")
        mm.relative_termination_criterion = False
    except Exception:  # pragma: no cover - setter names differ between versions
        pass
    return env


def storm_interval_pmax(m: IntervalMDP, target: np.ndarray) -> float:
    stormpy = pytest.importorskip("stormpy")
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "m.drn"
        p.write_text(_drn_interval(m, target))
        model = stormpy.build_model_from_drn[stormpy.Interval](str(p))
    prop = stormpy.parse_properties('Pmax=? [F "goal"]')[0]
    res = stormpy.model_checking(
        model,
        prop,
        only_initial_states=False,
        environment=_storm_env(stormpy),
        uncertainty_resolution_mode=stormpy.UncertaintyResolutionMode.COOPERATIVE,
    )
    return float(res.get_value(0))


def storm_ltl(fm: FiniteMDP, labels: dict[str, np.ndarray], formula: str, init: int) -> float:
    stormpy = pytest.importorskip("stormpy")
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "m.drn"
        p.write_text(_drn_plain(fm, labels, init))
        model = stormpy.build_model_from_drn(str(p))
    prop = stormpy.parse_properties(formula)[0]
    res = stormpy.model_checking(
        model, prop, only_initial_states=True, environment=_storm_env(stormpy)
    )
    return float(res.get_value(model.initial_states[0]))


# ----------------------------------------------------------------------------- tests
def test_sort_and_fill_is_the_polytope_maximum():
    """The robust step equals the best vertex on a hand-made row (a wrong fill order breaks it)."""
    m = IntervalMDP.from_rows(
        [[{0: (0.1, 0.6), 1: (0.2, 0.5), 2: (0.0, 0.4)}], [{1: (1, 1)}], [{2: (1, 1)}]]
    )
    x = np.array([0.3, 1.0, 0.0])
    best = max(float(v @ x) for v in vertices(m.low[:3], m.up[:3]))
    worst = min(float(v @ x) for v in vertices(m.low[:3], m.up[:3]))
    assert robust_step(m, x)[0] == pytest.approx(best, abs=1e-15)
    assert robust_step(m, x, maximise=False)[0] == pytest.approx(worst, abs=1e-15)


def test_support_condition_admits_end_component_only_when_capacity_suffices():
    """A row stays in {0} iff its upper bound into {0} reaches 1 (the support condition)."""
    stay = IntervalMDP.from_rows([[{0: (0.0, 1.0), 1: (0.0, 1.0)}], [{1: (1, 1)}]])
    comp, _ = end_components(stay, np.array([True, False]))
    assert comp[0] >= 0
    leak = IntervalMDP.from_rows([[{0: (0.0, 0.9), 1: (0.1, 1.0)}], [{1: (1, 1)}]])
    comp, _ = end_components(leak, np.array([True, False]))
    assert comp[0] < 0


@pytest.mark.parametrize("seed", range(40))
def test_max_reach_equals_storm_on_graph_preserving_imdps(seed):
    """Our interval iteration equals Storm's cooperative robust VI to 1e-6 (reachability)."""
    m = random_imdp(seed, positive=True)
    rng = np.random.default_rng(1000 + seed)
    target = rng.random(m.num_states) < 0.3
    target[0] = False
    if not target.any():
        target[-1] = True
    ours = max_reach(m, target, tol=1e-12)
    ref = storm_interval_pmax(m, target)
    assert ours.upper[0] >= ref - TOL and ours.lower[0] <= ref + TOL
    assert ours.upper[0] == pytest.approx(ref, abs=TOL)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6))
def test_max_reach_equals_vertex_mdp(seed):
    """With zero lower bounds (edges that a resolution may cut, end components that exist
    only for some resolutions) the bounds equal the vertex MDP's Pmax (check/mdp.py)."""
    m = random_imdp(seed)
    rng = np.random.default_rng(seed)
    target = rng.random(m.num_states) < 0.3
    if not target.any():
        target[-1] = True
    fm, _ = vertex_mdp(m)
    ref = max_reachability(fm, target)
    ours = max_reach(m, target, tol=1e-12)
    assert np.all(ours.upper >= ref - TOL) and np.all(ours.lower <= ref + TOL)
    np.testing.assert_allclose(ours.upper, ref, atol=TOL)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6))
def test_acceptance_bounds_equal_vertex_mdp_and_storm_ltl(seed):
    """Upper bound = Pmax(GF m0 & GF m1) and lower bound = Pmin of it on the vertex MDP,
    by Storm's LTL engine (and the upper one by check/mdp.py's accepting end components)."""
    m = random_imdp(seed, sets=2)
    fm, marks = vertex_mdp(m)
    # accepting side
    acc = accepting_region(m, 2)
    upper = max_reach(m, acc, tol=1e-12).upper
    ref_acc = max_reachability(fm, accepting_states(_dummy_product(fm, marks, 2)))
    np.testing.assert_allclose(upper, ref_acc, atol=TOL)
    # rejecting side, against Storm (state labels = marks of the state)
    tm = np.zeros(m.num_states, dtype=np.int64)
    tm[m.succ] = m.marks
    labels = {"m0": (tm & 1) > 0, "m1": (tm & 2) > 0}
    rej = rejecting_region(m, 2)
    lower = 1.0 - max_reach(m, rej, tol=1e-12).upper
    # every start state is entered by no edge: its own marks do not count, as in the product
    # where the first letter's marks are on the edge into the start; test from state 0 only
    # when 0 carries no marks of its own (otherwise the two readings differ at step 0 only,
    # which acceptance ignores anyway).
    lit = {
        k: (f'"{k}"' if v.any() else "false") for k, v in labels.items()
    }  # DRN drops unused labels
    phi = f"G F {lit['m0']} & G F {lit['m1']}"
    pmin = storm_ltl(fm, labels, f"Pmin=? [ {phi} ]", 0)
    pmax = storm_ltl(fm, labels, f"Pmax=? [ {phi} ]", 0)
    assert lower[0] == pytest.approx(pmin, abs=TOL)
    assert upper[0] == pytest.approx(pmax, abs=TOL)


@pytest.mark.parametrize("seed", range(10))
def test_stopping_early_stays_sound(seed):
    """After one sweep (or a past deadline) upper >= value >= lower on every state."""
    m = random_imdp(seed)
    target = np.zeros(m.num_states, dtype=bool)
    target[-1] = True
    exact = max_reach(m, target, tol=1e-13)
    for sweeps in (1, 2, 5):
        early = max_reach(m, target, max_sweeps=sweeps)
        assert np.all(early.upper >= exact.upper - 1e-12)
        assert np.all(early.lower <= exact.lower + 1e-12)
    late = max_reach(m, target, deadline=0.0)
    assert np.all(late.upper >= exact.upper - 1e-12)


def test_planted_collapse_bug_is_caught():
    """Iterating from above without collapsing end components stalls at 1 on a loop the
    maximiser may stay in forever; the reference comparison catches that planted variant,
    and the real iteration (with the collapse) matches the reference."""
    # states 0 <-> 1 may loop forever; 1 may also exit to goal (2) or bad (3) half-half.
    m = IntervalMDP.from_rows(
        [
            [{1: (1.0, 1.0)}],
            [{0: (0.0, 1.0), 2: (0.0, 0.4)}, {2: (0.5, 0.5), 3: (0.5, 0.5)}],
            [{2: (1, 1)}],
            [{3: (1, 1)}],
        ]
    )
    target = np.array([False, False, True, False])
    ref = max_reachability(vertex_mdp(m)[0], target)
    assert ref[0] == pytest.approx(1.0)  # looping and leaking 0.4 each time reaches goal a.s.
    m = IntervalMDP.from_rows(
        [
            [{1: (1.0, 1.0)}],
            [{0: (1.0, 1.0)}, {2: (0.5, 0.5), 3: (0.5, 0.5)}],
            [{2: (1, 1)}],
            [{3: (1, 1)}],
        ]
    )
    ref = max_reachability(vertex_mdp(m)[0], target)
    assert ref[0] == pytest.approx(0.5)
    x = np.array([1.0, 1.0, 1.0, 0.0])
    for _ in range(500):  # the planted variant: plain robust steps from above
        v = robust_step(m, x)
        x[0], x[1] = v[0], max(v[1], v[2])
    assert abs(x[0] - ref[0]) > 0.4
    got = max_reach(m, target)
    assert got.upper[0] == pytest.approx(0.5, abs=TOL) and got.converged
