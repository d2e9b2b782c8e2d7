"""The laws of the exploration module (ltlsynth.synth.explore): distance to acceptance on the
automaton, the Go-Explore archive over (cell, automaton state), its picks and the restarts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order

from ltlsynth.product import ProductBatch
from ltlsynth.synth.explore import (
    UNREACHABLE,
    Archive,
    can_restart,
    distance_to_acceptance,
    grid_sides,
    product_distance,
    progress,
    restart_batch,
)

ROOT = Path(__file__).resolve().parents[1]


@st.composite
def tables(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random automaton tables: letter successors, jumps, accepting and dead flags, and the
    letters whose edges count."""
    n = draw(st.integers(1, 7))
    nv = draw(st.sampled_from([1, 2, 4]))
    nj = draw(st.integers(0, 2))
    delta = np.array(
        draw(st.lists(st.integers(-1, n - 1), min_size=n * nv, max_size=n * nv))
    ).reshape(n, nv)
    jt = np.array(draw(st.lists(st.integers(-1, n - 1), min_size=n * nj, max_size=n * nj)))
    jt = jt.reshape(n, nj).astype(np.int64)
    acc = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    dead = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    letters = np.array(draw(st.lists(st.booleans(), min_size=nv, max_size=nv)))
    delta = np.where(letters[None, :], delta, -1)  # what the laws see: the allowed edges
    return delta.astype(np.int64), jt, acc, dead, letters


def _live_edges(delta: np.ndarray, jt: np.ndarray, dead: np.ndarray) -> list[tuple[int, int]]:
    out = []
    for q in range(delta.shape[0]):
        for d in np.concatenate([delta[q], jt[q]]):
            if d >= 0 and not dead[q] and not dead[d]:
                out.append((q, int(d)))
    return out


@given(tables())
def test_distance_is_zero_exactly_at_live_accepting_states(t) -> None:  # type: ignore[no-untyped-def]
    """Breaks if a non-accepting state is called accepting, or a dead one reachable."""
    delta, jt, acc, dead, letters = t
    d = distance_to_acceptance(delta, jt, acc, dead, letters)
    assert np.array_equal(d == 0, acc & ~dead)
    assert (d[dead] == UNREACHABLE).all()


@given(tables())
def test_distance_drops_by_at_most_one_along_every_edge_and_by_one_along_some(t) -> None:  # type: ignore[no-untyped-def]
    """The BFS laws: d(q) <= d(q') + 1 on every live edge, and every state at a finite d > 0
    has a successor at d - 1 (so following it reaches acceptance in d moves)."""
    delta, jt, acc, dead, letters = t
    d = distance_to_acceptance(delta, jt, acc, dead, letters)
    edges = _live_edges(delta, jt, dead)
    for q, r in edges:
        if d[r] != UNREACHABLE:
            assert d[q] <= d[r] + 1
    for q in range(len(d)):
        if 0 < d[q] < UNREACHABLE:
            assert any(d[r] == d[q] - 1 for a, r in edges if a == q)


@given(tables())
def test_distance_is_finite_exactly_where_acceptance_is_reachable(t) -> None:  # type: ignore[no-untyped-def]
    """Against scipy's breadth-first search on the forward graph: a state gets a finite
    distance iff a live accepting state is reachable from it through live states."""
    delta, jt, acc, dead, letters = t
    n = len(acc)
    d = distance_to_acceptance(delta, jt, acc, dead, letters)
    edges = _live_edges(delta, jt, dead)
    rows = [a for a, _ in edges]
    cols = [b for _, b in edges]
    g = csr_matrix((np.ones(len(edges)), (rows, cols)), shape=(n, n))
    for q in range(n):
        if dead[q]:
            continue
        seen = breadth_first_order(g, q, return_predecessors=False)
        assert (d[q] < UNREACHABLE) == bool((acc[seen] & ~dead[seen]).any())


def test_distance_on_experiment_1_counts_the_targets_left() -> None:
    """Exp 1: the start state is two targets from acceptance, 't1 seen' one, the last 0."""
    from ltlsynth.spec import load_spec

    p = load_spec(ROOT / "specs" / "mars_exp1.ltl").product()
    d = product_distance(p)
    assert d[p.q0] == 2
    assert {int(x) for x in d if x != UNREACHABLE} == {0, 1, 2}
    # the letter t1 & t2 (both sites at once) would be a shortcut, once a run has read it
    seen = np.zeros(p.num_letters, dtype=bool)
    seen[p.labels_to_valuation(np.array([[True, True, False]]))[0]] = True
    assert product_distance(p, seen)[p.q0] == 1


@st.composite
def experience(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random successor rows of E (2-D states, automaton states with the sink) and distances."""
    n_rows = draw(st.integers(0, 40))
    num_q = draw(st.integers(1, 4))
    s2 = np.array(
        draw(st.lists(st.floats(-1.0, 11.0), min_size=2 * n_rows, max_size=2 * n_rows))
    ).reshape(n_rows, 2)
    q2 = np.array(draw(st.lists(st.integers(-1, num_q - 1), min_size=n_rows, max_size=n_rows)))
    keep = np.array(draw(st.lists(st.booleans(), min_size=n_rows, max_size=n_rows)), dtype=bool)
    dist = np.array(
        draw(st.lists(st.sampled_from([0, 1, 2, int(UNREACHABLE)]), min_size=num_q, max_size=num_q))
    )
    return s2, q2.astype(np.int64), keep, dist.astype(np.int64)


def _archive(e: tuple[np.ndarray, ...]) -> Archive:
    s2, q2, keep, dist = e
    return Archive.of(s2, q2, keep, dist, np.zeros(2), np.full(2, 10.0), np.full(2, 2.5))


@given(experience())
def test_the_archive_holds_each_pair_once_with_its_first_row_and_all_visits(e) -> None:  # type: ignore[no-untyped-def]
    """Every kept, live, reachable row is counted in exactly one (cell, q) entry, whose state
    is that of the first such row; entries come in order of discovery."""
    s2, q2, keep, dist = e
    a = _archive(e)
    ok = keep & (q2 >= 0)
    ok[ok] = dist[q2[ok]] != UNREACHABLE
    assert int(a.visits.sum()) == int(ok.sum())
    keys = list(zip(a.cell.tolist(), a.q.tolist(), strict=True))
    assert len(keys) == len(set(keys))
    assert np.all(np.diff(a.first) > 0)
    for k in range(len(a)):
        r = a.first[k]
        assert ok[r] and q2[r] == a.q[k] and np.array_equal(a.s[k], s2[r])
        assert a.level[k] == dist[a.q[k]]
    # no earlier kept row falls in the same pair
    idx = np.clip(np.floor(s2 / 2.5).astype(np.int64), 0, 3)
    for k in range(len(a)):
        same = ok & (q2 == a.q[k]) & (idx[:, 0] * 4 + idx[:, 1] == a.cell[k])
        assert int(np.flatnonzero(same)[0]) == a.first[k]
        assert int(same.sum()) == a.visits[k]


@given(experience(), st.integers(0, 2**32 - 1))
def test_picks_come_from_the_most_advanced_level_only(e, seed) -> None:  # type: ignore[no-untyped-def]
    """Go-Explore's restarts go to the frontier of the task: never to a pair farther from
    acceptance than the closest one reached."""
    a = _archive(e)
    picks = a.pick(8, np.random.default_rng(seed))
    if len(a) == 0:
        assert picks.size == 0
        return
    assert picks.size == 8
    assert (a.level[picks] == a.level.min()).all()


def test_picks_favour_the_less_visited_cells() -> None:
    """The novelty weight 1 / sqrt(1 + visits): a cell seen 99 times is drawn about a tenth
    as often as one seen 0... here once (weights 1/sqrt(2) against 1/10)."""
    s2 = np.array([[1.0, 1.0]] * 99 + [[6.0, 6.0]])
    q2 = np.zeros(100, dtype=np.int64)
    a = Archive.of(s2, q2, np.ones(100, bool), np.array([1]), np.zeros(2), np.full(2, 10.0),
                   np.full(2, 2.5))  # fmt: skip
    picks = a.pick(20000, np.random.default_rng(0))
    share = float(np.mean(a.visits[picks] == 1))
    expect = (1 / np.sqrt(2)) / (1 / np.sqrt(2) + 1 / 10)
    assert share == pytest.approx(expect, abs=0.02)


def test_progress_reports_the_level_and_how_long_since_it_was_reached() -> None:
    """A run that first reached q1 (one move from acceptance) at row 3 and nothing closer
    since has made no progress for rows - 4 samples, however many new q1 cells it found."""
    s2 = np.array([[1.0, 1.0], [4.0, 1.0], [7.0, 1.0], [1.0, 1.0], [1.0, 1.5], [4.0, 4.0],
                   [1.2, 1.0], [4.2, 4.0]])  # fmt: skip
    q2 = np.array([0, 0, 0, 1, 1, 1, 1, 1])
    a = Archive.of(s2, q2, np.ones(8, bool), np.array([2, 1, 0]), np.zeros(2), np.full(2, 10.0),
                   np.full(2, 2.5))  # fmt: skip
    pr = progress(a, 10, hit=False)
    assert pr.level == 1 and pr.reached == (0, 1) and pr.since == 4 and pr.stalled_for == 6


def test_grid_sides() -> None:
    """A given cell on every axis; otherwise a sixteenth of each axis's span."""
    assert grid_sides(np.zeros(2), np.ones(2), 4.0).tolist() == [4.0, 4.0]
    assert grid_sides(np.array([0.0, -1.0]), np.array([16.0, 1.0]), None).tolist() == [1.0, 0.125]


def test_restart_batch_replaces_only_the_chosen_runs() -> None:
    """The restarted runs start alive, at step 0 with a full frontier; the others are as
    they were."""
    b = ProductBatch(
        np.zeros((3, 2)), np.array([0, 0, -1]), np.array([1, 1, 0]), np.array([True, True, False]),
        np.array([0, 0, 0]),
    )  # fmt: skip
    out = restart_batch(b, np.array([2]), np.array([[5.0, 6.0]]), np.array([1]), 3)
    assert out.s.tolist() == [[0, 0], [0, 0], [5, 6]]
    assert out.q.tolist() == [0, 0, 1] and out.alive.tolist() == [True, True, True]
    assert out.frontier.tolist() == [1, 1, 3]
    assert b.q.tolist() == [0, 0, -1]  # the input is not modified


def test_can_restart_maps_but_not_gym_envs_without_set_state() -> None:
    """A map is stateless; a FromGym env keeps its own runs unless it can be set."""
    gym = pytest.importorskip("gymnasium")
    from ltlsynth.envs.gym import FromGym, mountain_car
    from ltlsynth.envs.registry import load_env

    assert can_restart(load_env("mars-melas"))
    assert can_restart(mountain_car())
    assert not can_restart(FromGym(gym.make("CartPole-v1"), lambda o: [], []))


def test_the_trainer_stops_early_with_the_reason_when_exploration_stalls() -> None:
    """Episodes of 5 steps can never reach the room's goal 8 moves away: with a patience
    of 20 samples the training stops after 4 cycles, not at the cycle budget, and says
    which automaton state was never reached.  Breaks if the stall rule is not consulted,
    or counts cycles instead of samples."""
    from ltlsynth.pipeline import lcnfq_config
    from ltlsynth.spec import load_spec
    from ltlsynth.synth.lcnfq import Trainer

    spec = load_spec(ROOT / "benchmarks" / "tasks" / "room_reach_avoid.ltl")
    product = spec.product()
    cfg = lcnfq_config(
        spec, episodes=1, episode_length=5, explore_patience=20, cycles=40, hidden=8, epochs=1
    )
    res = Trainer(product, cfg).run()
    assert res.stop_reason.startswith("exploration stalled: no run met the accepting frontier")
    assert "never reached: " in res.stop_reason and len(res.history) < 10
    assert 20 <= res.samples < 40


def test_restarted_episodes_start_where_the_archive_was() -> None:
    """With go_explore, the second cycle's restarted episodes begin at archived states
    (their first rows' states are states E had reached), the others at the start."""
    from ltlsynth.pipeline import lcnfq_config
    from ltlsynth.spec import load_spec
    from ltlsynth.synth.lcnfq import Trainer

    spec = load_spec(ROOT / "benchmarks" / "tasks" / "room_reach_avoid.ltl")
    product = spec.product()
    cfg = lcnfq_config(spec, episodes=4, episode_length=3, go_explore=0.5, hidden=8, epochs=1)
    tr = Trainer(product, cfg)
    tr.step()
    before = tr.experience.s2.copy()
    n0 = len(tr.experience)
    tr.step()
    e = tr.experience
    assert not tr.explorer.hit(e)
    starts = e.s[n0 : n0 + 4]  # the first step of each of the 4 episodes of cycle 2
    from_archive = [bool((np.abs(before - s).sum(axis=1) == 0).any()) for s in starts]
    assert from_archive[2] and from_archive[3]  # the last two runs were restarted
    assert not from_archive[0] and not from_archive[1]  # fresh starts in the start cell
