"""Grid abstractions: the kernel, labels, the optimum on tasks with known optima, the policy."""

from __future__ import annotations

import numpy as np
import pytest

from ltlsynth.automata.translate import translate
from ltlsynth.check.abstraction import (
    AbstractionResult,
    abstract,
    check_abstraction,
)
from ltlsynth.envs.maps import Dynamics, MapEnv, MapSpec, NamedRegion
from ltlsynth.envs.regions import Box
from ltlsynth.envs.tasks import REACH_AVOID, Corridor, Room, optimal_probability, patrol
from ltlsynth.errors import CheckError
from ltlsynth.product import Product


def _strip(goal_from: float = 3.0) -> MapEnv:
    """A 4 x 1 strip: hole [0, 1], goal [goal_from, 4]; moves go U(0, 2] left or right.

    With unit cells the kernel is easy by hand: from a uniform point of cell [1, 2), a
    right move ends in [1, 2) w.p. P(L < 2 - x) = 1/4, in [3, 4) w.p. 1/4, else in [2, 3);
    from cell [2, 3) a left move ends in [2, 3) w.p. 1/4, in the hole (with the clip at 0)
    w.p. 1/4, else in [1, 2).
    """
    return MapEnv(
        MapSpec(
            width=4.0,
            height=1.0,
            regions=(
                NamedRegion("goal", Box((goal_from, 0.0), (4.0, 1.0)), ("goal",)),
                NamedRegion("hole", Box((0.0, 0.0), (1.0, 1.0)), ("hole",)),
            ),
            dynamics=Dynamics(
                actions=(("left", (-1.0, 0.0)), ("right", (1.0, 0.0))),
                step="uniform",
                step_max=2.0,
                boundary="clip",
            ),
            start_point=(1.5, 0.5),
            name="strip",
        )
    )


def _right_but_left_in_2(states: np.ndarray, qs: np.ndarray) -> np.ndarray:
    return np.where(np.floor(states[:, 0]) == 2, 0, 1).astype(np.int64)


def test_strip_kernel_matches_the_hand_computation() -> None:
    """Catches: successor cells counted for the wrong row, or probabilities not normalised."""
    ab = abstract(_strip(), cell=1.0, samples=8000, seed=3)
    P = ab.mdp.matrix.toarray()  # rows: cell * 2 + action (left 0, right 1)
    np.testing.assert_allclose(P[1 * 2 + 1], [0, 0.25, 0.5, 0.25], atol=0.02)
    np.testing.assert_allclose(P[2 * 2 + 0], [0.25, 0.5, 0.25, 0], atol=0.02)
    assert ab.mdp.num_states == 4 and ab.mdp.initial == 1
    assert ab.mdp.labels.tolist() == [2, 0, 0, 1]  # bit 0 goal, bit 1 hole
    assert not ab.mixed.any()


def test_strip_figures_by_hand() -> None:
    """Catches: the policy's chain or the optimum computed on the wrong product.

    Optimum of ``F goal & G !hole``: move right forever (never the hole), 1.  The policy
    that moves left in cell 2: v1 = v1/4 + v2/2 + 1/4, v2 = v2/4 + v1/2, so v1 = 3/5.
    """
    env = _strip()
    res = check_abstraction(
        Product(env, translate(REACH_AVOID)),
        _right_but_left_in_2,
        cell=1.0,
        samples=8000,
        seed=5,
        storm=False,
    )
    assert res.optimum == pytest.approx(1.0, abs=1e-9)
    assert res.optimum_vi == pytest.approx(res.optimum, abs=1e-6)
    assert res.policy_value == pytest.approx(0.6, abs=0.03)
    assert res.gap == pytest.approx(0.4, abs=0.03)
    assert res.cells == 4 and res.mixed_cells == 0.0 and res.samples == 8000
    assert res.storm_optimum is None and res.storm_policy is None
    assert "not guarantees for the continuous system" in res.sentence


def test_mixed_cells_are_counted() -> None:
    """Catches: a cell whose samples straddle a region edge not reported as mixed."""
    ab = abstract(_strip(goal_from=2.7), cell=1.0, samples=200, seed=0)
    assert ab.mixed.tolist() == [False, False, True, False]
    assert ab.mdp.labels[2] == 0  # the centre 2.5 lies outside the goal


def test_same_seed_same_figures() -> None:
    """Catches: sampling that ignores the seed (certificates must be reproducible)."""
    prod = Product(_strip(), translate(REACH_AVOID))
    a = check_abstraction(prod, _right_but_left_in_2, cell=1.0, samples=50, seed=9, storm=False)
    b = check_abstraction(prod, _right_but_left_in_2, cell=1.0, samples=50, seed=9, storm=False)
    assert (a.optimum, a.policy_value) == (b.optimum, b.policy_value)


def test_corridor_optimum_approaches_the_gamblers_ruin() -> None:
    """Catches: an abstraction whose optimum is off the exactly known one."""
    env = Corridor()
    prod = Product(env, translate(REACH_AVOID))
    exact = optimal_probability(env, REACH_AVOID)
    res = check_abstraction(
        prod, lambda s, q: env.optimal_actions(s), cell=1.0, samples=4000, seed=1, storm=False
    )
    assert res.optimum == pytest.approx(exact, abs=0.01)
    # The env's optimal policy (always right) is optimal on the abstraction too.
    assert res.policy_value == pytest.approx(res.optimum, abs=1e-9)
    stay = check_abstraction(
        prod, lambda s, q: np.full(len(q), 2), cell=1.0, samples=200, seed=1, storm=False
    )
    assert stay.policy_value == 0.0


def test_room_optimum_approaches_the_known_value() -> None:
    """Catches: 2-D cells numbered or labelled wrongly (the room's optimum is 1 - slip)."""
    env = Room()
    prod = Product(env, translate(REACH_AVOID))
    res = check_abstraction(
        prod,
        lambda s, q: env.optimal_actions(s),
        cell=1.0,
        samples=3000,
        seed=2,
        storm=False,
        exact=False,
    )
    assert res.kernel == "sampled"
    assert res.optimum == pytest.approx(optimal_probability(env, REACH_AVOID), abs=0.03)
    assert res.optimum - 0.03 <= res.policy_value <= res.optimum + 1e-9


def test_room_with_its_exact_kernel_gives_the_exact_optimum() -> None:
    """Catches: the environment's kernel P[a, i, j] read with rows and columns mixed up."""
    env = Room()
    prod = Product(env, translate(REACH_AVOID))
    res = check_abstraction(
        prod, lambda s, q: env.optimal_actions(s), cell=1.0, samples=8, seed=2, storm=False
    )
    assert res.kernel == "exact"
    assert res.optimum == pytest.approx(optimal_probability(env, REACH_AVOID), abs=1e-7)
    assert res.policy_value == pytest.approx(res.optimum, abs=1e-7)
    # Half-unit cells are not the room's grid: the kernel is sampled then.
    half = abstract(env, cell=0.5, samples=4, seed=0)
    assert half.kernel == "sampled"


def test_patrol_recurrence_optimum_is_one() -> None:
    """Catches: accepting end components missed for a two-set generalised Büchi property."""
    env = patrol()
    f = "G F a & G F b & G !h"
    prod = Product(env, translate(f))
    res = check_abstraction(
        prod, lambda s, q: np.zeros(len(q), np.int64), cell=0.5, samples=32, seed=0, storm=False
    )
    assert res.optimum == pytest.approx(optimal_probability(env, f), abs=1e-6)
    assert res.policy_value == 0.0  # always left never visits b


def test_jumps_are_read_from_the_policy() -> None:
    """Catches: product actions past the environment's (ε-jumps) mapped to the wrong row.

    ``F G goal`` on the corridor: the LDBA must jump to its accepting part.  A policy that
    jumps once it is in the goal reaches the optimum; one that never jumps gets 0.
    """
    env = Corridor()
    prod = Product(env, translate("F G goal"))
    assert prod.num_jumps == 1

    def jump_in_goal(states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        can = prod.jump_targets[qs, 0] >= 0
        return np.where(can & (states[:, 0] >= env.length), env.num_actions, 1)

    res = check_abstraction(prod, jump_in_goal, cell=1.0, samples=500, seed=0, storm=False)
    assert res.policy_value == pytest.approx(res.optimum, abs=1e-9)
    assert res.optimum == pytest.approx(optimal_probability(env, REACH_AVOID), abs=0.03)
    never = check_abstraction(
        prod, lambda s, q: np.ones(len(q), np.int64), cell=1.0, samples=500, seed=0, storm=False
    )
    assert never.policy_value == 0.0


def test_policy_reading_by_majority() -> None:
    """Catches: the majority vote picking a minority action."""
    prod = Product(_strip(), translate(REACH_AVOID))

    # Right in 3/4 of each cell, left in its first quarter: the majority is right everywhere.
    def mostly_right(states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        return np.where(states[:, 0] % 1.0 < 0.25, 0, 1).astype(np.int64)

    res = check_abstraction(
        prod, mostly_right, cell=1.0, samples=500, seed=0, storm=False, policy_reading="majority"
    )
    assert res.policy_value == pytest.approx(1.0, abs=1e-9)


def test_bad_policy_action_is_refused() -> None:
    """Catches: a jump the automaton state lacks silently treated as an env action."""
    prod = Product(_strip(), translate(REACH_AVOID))
    with pytest.raises(CheckError, match="no such action"):
        check_abstraction(
            prod, lambda s, q: np.full(len(q), 7), cell=1.0, samples=10, seed=0, storm=False
        )


def test_limits_and_bad_options_are_refused() -> None:
    """Catches: huge abstractions started anyway, or nonsense options accepted."""
    prod = Product(patrol(), translate("G F a & G F b"))
    act = lambda s, q: np.zeros(len(q), np.int64)  # noqa: E731
    # Refused before sampling: the grid alone has more cells than the product may have states.
    with pytest.raises(CheckError, match="raise max_states"):
        check_abstraction(prod, act, cell=0.01, samples=4, seed=0, storm=False)
    # Refused while building the product: 4 cells, but more (cell, q) pairs.
    strip = Product(_strip(), translate(REACH_AVOID))
    with pytest.raises(CheckError, match="raise max_states"):
        check_abstraction(strip, act, cell=1.0, samples=50, seed=0, storm=False, max_states=4)
    with pytest.raises(CheckError, match="raise max_cells"):
        abstract(patrol(), cell=0.01, samples=4, seed=0, max_cells=1000)
    with pytest.raises(CheckError, match="positive number"):
        check_abstraction(prod, act, cell=0.0, seed=0, storm=False)
    with pytest.raises(CheckError, match="positive integer"):
        check_abstraction(prod, act, cell=1.0, samples=0, seed=0, storm=False)
    spec = MapSpec(
        width=2.0,
        height=2.0,
        dynamics=Dynamics(noise="gaussian", noise_sigma=0.1, boundary="absorb"),
        start_point=(1.0, 1.0),
    )
    with pytest.raises(CheckError, match="unbounded"):
        abstract(MapEnv(spec), cell=0.5)


def test_result_dict_has_every_figure() -> None:
    """Catches: a figure missing from what the certificate stores."""
    prod = Product(_strip(), translate(REACH_AVOID))
    res = check_abstraction(prod, _right_but_left_in_2, cell=1.0, samples=20, seed=0, storm=False)
    d = res.to_dict()
    assert set(d) == {f for f in AbstractionResult.__dataclass_fields__} | {"gap"}
    assert d["gap"] == pytest.approx(res.optimum - res.policy_value)


# ------------------------------------------------------------------ Storm


def test_storm_cross_check_agrees() -> None:
    """Catches: the abstraction's figures disagreeing with Storm's on the same model."""
    pytest.importorskip("stormpy")
    env = Room()
    prod = Product(env, translate(REACH_AVOID))
    res = check_abstraction(
        prod, lambda s, q: env.optimal_actions(s), cell=1.0, samples=300, seed=4
    )
    assert res.storm_optimum == pytest.approx(res.optimum, abs=1e-5)
    assert res.storm_policy == pytest.approx(res.policy_value, abs=1e-5)
    assert "Storm gives" in res.sentence


def test_storm_cross_check_with_jumps_and_start_region() -> None:
    """Catches: Storm's φ on the abstract MDP (start distribution, binding) disagreeing."""
    pytest.importorskip("stormpy")
    env = Corridor()  # the start is a distribution inside the start cell
    prod = Product(env, translate("F G goal"))
    res = check_abstraction(
        prod, lambda s, q: np.ones(len(q), np.int64), cell=1.0, samples=300, seed=0
    )
    assert res.storm_optimum == pytest.approx(res.optimum, abs=1e-5)
    assert res.storm_policy == pytest.approx(res.policy_value, abs=1e-5)


def test_storm_failure_and_disagreement_are_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    """Catches: a failed or disagreeing cross-check passed off as a confirmation."""
    pytest.importorskip("stormpy")
    import ltlsynth.check.prism as prism

    prod = Product(_strip(), translate(REACH_AVOID))

    def broken(*args: object, **kw: object) -> float:
        raise CheckError("Storm failed on purpose")

    monkeypatch.setattr(prism, "storm_value", broken)
    res = check_abstraction(prod, _right_but_left_in_2, cell=1.0, samples=50, seed=0)
    assert res.storm_optimum is None and res.storm_error == "Storm failed on purpose"
    assert "cross-check failed" in res.sentence
    monkeypatch.setattr(prism, "storm_value", lambda *a, **k: 0.5)
    res = check_abstraction(prod, _right_but_left_in_2, cell=1.0, samples=50, seed=0)
    assert res.storm_optimum == 0.5 and "disagreement" in res.sentence


@pytest.mark.slow
def test_large_abstractions_lp_vi_and_storm_agree() -> None:
    """Catches: the LP, VI or the Storm export breaking down on abstractions of real size."""
    from ltlsynth.check.mdp import accepting_states, max_reachability, product
    from ltlsynth.check.prism import storm_value
    from ltlsynth.envs.mars import melas

    stormpy = pytest.importorskip("stormpy")
    room = Room(
        width=40, height=40, holes=[(i, 20) for i in range(40) if i % 10 != 3], goals=[(39, 39)]
    )
    env = melas()
    f = "F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)"
    binding = {"t1": "target1", "t2": "target2", "u": "unsafe"}
    for e, formula, b, cell in [(room, REACH_AVOID, {}, 1.0), (env, f, binding, 4.0)]:
        ab = abstract(e, cell=cell, samples=32, seed=0, exact=False)
        pm = product(ab.mdp, Product(e, translate(formula), b))
        acc = accepting_states(pm)
        vi = max_reachability(pm.mdp, acc, "vi")[pm.initial]
        lp = max_reachability(pm.mdp, acc, "lp")[pm.initial]
        st = storm_value(ab.mdp, formula, binding=b, stormpy=stormpy)
        assert lp == pytest.approx(vi, abs=1e-6)
        assert st == pytest.approx(lp, abs=1e-5)


def test_cells_cut_by_the_box_are_sampled_inside_it() -> None:
    """Catches: the last, shorter cells of an axis sampled (and labelled) outside the map."""
    from ltlsynth.check.abstraction import Grid

    g = Grid(np.zeros(2), np.array([2.5, 1.0]), 1.0)
    assert g.shape == (3, 1)
    np.testing.assert_allclose(g.centres(), [[0.5, 0.5], [1.5, 0.5], [2.25, 0.5]])
    pts = g.uniform(np.full(2000, 2), np.random.default_rng(0))
    assert pts[:, 0].min() >= 2.0 and pts[:, 0].max() <= 2.5
    assert pts[:, 0].mean() == pytest.approx(2.25, abs=0.02)  # uniform, no mass on the wall
    np.testing.assert_array_equal(g.index(np.array([[2.5, 1.0], [-1.0, 0.2]])), [2, 0])
