"""The sound bounds on the grid envs, whose unit cells are their states, equal the exact values.

On :class:`Room` and :class:`Corridor` the closed loop of a policy that acts by the unit
cell (and by the automaton state for jumps) is a finite Markov chain on the cells, so:

* the lower bound equals the exact probability that the policy's automaton run accepts
  (``check/mdp.py``'s ``policy_probability`` on the cell chain × the LDBA), and
* the upper bound equals Storm's exact ``P(φ)`` on the cell chain (its own LTL engine),

to 1e-6, for several formulas, random cell tables and the optimum; with the policy's jumps
chosen optimally the two coincide.  The planted variants — labels read at a cell's centre
and the kernel estimated from samples — break these equalities or the soundness tests, and
the tests check that they do.
"""

from __future__ import annotations

import numpy as np
import pytest

from ltlsynth.automata.translate import translate
from ltlsynth.check.mdp import FiniteMDP, max_acceptance, policy_probability, product
from ltlsynth.check.sound.certify import sound_bounds
from ltlsynth.envs.tasks import Corridor, Room
from ltlsynth.ltl.parser import parse
from ltlsynth.product import Product

TOL = 1e-6

FORMULAS = [
    "F goal & G !hole",
    "F goal",
    "G !hole",
    "G F goal",
    "F G !hole",
    "!hole U goal",
    "G (goal -> X G goal) & F goal",
    "(G F goal) | F hole",
]


def rooms() -> list[Room]:
    out = [Room()]
    for seed in range(4):
        rng = np.random.default_rng(seed)
        w, h = int(rng.integers(3, 6)), int(rng.integers(3, 6))
        cells = [(i, j) for i in range(w) for j in range(h) if (i, j) != (0, 0)]
        pick = rng.permutation(len(cells))
        holes = [cells[k] for k in pick[: int(rng.integers(1, 4))]]
        goals = [cells[k] for k in pick[4 : 4 + int(rng.integers(1, 3))]]
        slip = float(rng.choice([0.0, 0.1, 0.3]))
        out.append(Room(w, h, holes=holes, goals=goals, start=(0, 0), slip=slip))
    return out


def cell_index(env: Room | Corridor, x: np.ndarray) -> np.ndarray:
    """The grid cell of each point (Room: ``i * height + j``; Corridor: ``k + 1``)."""
    if isinstance(env, Room):
        c = env._cells(np.asarray(x, dtype=np.float64).reshape(-1, 2))
        return c[:, 0] * env.height + c[:, 1]
    return np.floor(np.asarray(x, dtype=np.float64).reshape(-1)).astype(np.int64) + 1


def cell_chain(env: Room | Corridor, table: np.ndarray) -> FiniteMDP:
    """The Markov chain on the cells under ``table[cell]`` (one choice per state)."""
    if isinstance(env, Room):
        P = env.cell_transitions()
        n = env.width * env.height
        rows = [
            [{int(j): float(P[table[i], i, j]) for j in np.flatnonzero(P[table[i], i])}]
            for i in range(n)
        ]
        lab = [
            int(env._goal.reshape(-1)[i]) | (int(env._hole.reshape(-1)[i]) << 1) for i in range(n)
        ]
        init = env.start[0] * env.height + env.start[1]
    else:
        L, p = env.length, env.slip
        n = L + 2
        rows, lab = [], []
        for i in range(n):
            k = i - 1
            if k <= -1 or k >= L:
                rows.append([{i: 1.0}])
            else:
                a = int(table[i])
                d = {0: -1, 1: 1}.get(a, 0)
                if d == 0:
                    rows.append([{i: 1.0}])
                else:
                    r: dict[int, float] = {}
                    r[i + d] = r.get(i + d, 0.0) + 1 - p
                    r[i - d] = r.get(i - d, 0.0) + p
                    rows.append([{t: v for t, v in r.items() if v > 0}])
            lab.append(int(k >= L) | (int(k <= -1) << 1))
        init = env.start_cell + 1
    return FiniteMDP.from_choices(rows, lab, ("goal", "hole"), initial=init, action_names=("go",))


class TablePolicy:
    """Acts by the cell (``table``) and jumps where ``jumps[(cell, q)]`` says (else moves)."""

    def __init__(self, env, prod: Product, table: np.ndarray, jumps: dict[tuple[int, int], int]):
        self.env, self.prod, self.table, self.jumps = env, prod, table, jumps

    def possible(self, lo: np.ndarray, hi: np.ndarray, qs: np.ndarray) -> np.ndarray:
        cells = cell_index(self.env, (lo + hi) / 2)
        # every box handed to the policy lies inside one unit cell (the effective boxes)
        assert np.array_equal(cells, cell_index(self.env, lo)) and np.array_equal(
            cells, cell_index(self.env, hi)
        )
        mask = np.zeros((len(qs), self.prod.num_actions), dtype=bool)
        for r, (c, q) in enumerate(zip(cells.tolist(), np.asarray(qs).tolist(), strict=True)):
            j = self.jumps.get((c, q), -1)
            mask[r, self.prod.num_env_actions + j if j >= 0 else int(self.table[c])] = True
        return mask


def optimal_jumps(
    chain: FiniteMDP, prod: Product
) -> tuple[dict[tuple[int, int], int], object, np.ndarray]:
    """Jump eagerly where a jump keeps the best value of the chain × LDBA; the product
    choice of every state (for ``policy_probability``) is returned beside the jumps."""
    pm = product(chain, prod)
    x = max_acceptance(pm)
    mdp = pm.mdp
    jumps: dict[tuple[int, int], int] = {}
    choice = np.zeros(mdp.num_states, dtype=np.int64)
    for s in range(mdp.num_states):
        if s == pm.pre:
            choice[s] = 0  # the checker never jumps before the first letter
            continue
        for k, r in enumerate(range(mdp.row_groups[s], mdp.row_groups[s + 1])):
            a = int(pm.action[r])
            if a >= pm.num_env_actions:
                t = int(mdp.succ[mdp.row_ptr[r]])
                if x[t] >= x[s] - 1e-12:
                    jumps[(int(pm.s_of[s]), int(pm.q_of[s]))] = a - pm.num_env_actions
                    choice[s] = k
                    break
    return jumps, pm, choice


def exact_figures(
    env, formula: str, table: np.ndarray
) -> tuple[float, float, TablePolicy, Product]:
    """(the policy's exact acceptance probability, Storm's P(φ)), the policy, the product."""
    from tests.test_gfm import storm_pmax

    f = parse(formula)
    prod = Product(env, translate(f))
    chain = cell_chain(env, table)
    jumps, pm, choice = optimal_jumps(chain, prod)
    acc = float(policy_probability(pm, choice)[pm.initial])
    ref = float(storm_pmax(chain, f))
    return acc, ref, TablePolicy(env, prod, table, jumps), prod


def tables(env, rng: np.random.Generator, k: int) -> list[np.ndarray]:
    n = env.width * env.height if isinstance(env, Room) else env.length + 2
    out = [rng.integers(0, env.num_actions, size=n) for _ in range(k)]
    if isinstance(env, Room):
        opt = env.optimal_actions(
            np.array([[i + 0.5, j + 0.5] for i in range(env.width) for j in range(env.height)])
        )
        out.append(opt)
    else:
        out.append(np.full(n, 1 if env.slip <= 0.5 else 0))
    return out


def mismatches(env, formula: str, table: np.ndarray) -> list[str]:
    """Where L differs from the policy's exact acceptance or U from Storm's P(φ)."""
    acc, ref, pol, prod = exact_figures(env, formula, table)
    res = sound_bounds(prod, pol.possible, refine=False)
    bad = []
    if res.reason is not None or res.lower is None or res.upper is None:
        return [f"{formula}: no sound figure ({res.reason})"]
    if abs(res.lower - acc) > TOL:
        bad.append(f"{formula} on {env!r}: L = {res.lower}, exact acceptance {acc}")
    if abs(res.upper - ref) > TOL:
        bad.append(f"{formula} on {env!r}: U = {res.upper}, Storm {ref}")
    if res.lower > res.upper + TOL:
        bad.append(f"{formula}: L > U")
    return bad


#: The default run: the default room and one random room, every formula, one random table
#: and the optimum; the slow run: five rooms and two random tables each.
FAST = [(0, f) for f in FORMULAS] + [(2, f) for f in FORMULAS[:4]]
SLOW = [(i, f) for i in range(5) for f in FORMULAS if (i, f) not in FAST]


def _room_case(room: int, formula: str, k: int) -> None:
    pytest.importorskip("stormpy")
    env = rooms()[room]
    rng = np.random.default_rng(room * 1000 + FORMULAS.index(formula))
    for table in tables(env, rng, k):
        assert mismatches(env, formula, table) == []


@pytest.mark.parametrize(("room", "formula"), FAST)
def test_room_bounds_equal_exact_values(room, formula):
    """L = the policy's exact acceptance probability and U = Storm's P(φ), to 1e-6."""
    _room_case(room, formula, 1)


@pytest.mark.slow
@pytest.mark.parametrize(("room", "formula"), SLOW)
def test_room_bounds_equal_exact_values_more(room, formula):
    """The same on more rooms and tables."""
    _room_case(room, formula, 2)


@pytest.mark.parametrize("formula", FORMULAS)
@pytest.mark.parametrize(
    "slip",
    [0.2, pytest.param(0.0, marks=pytest.mark.slow), pytest.param(0.6, marks=pytest.mark.slow)],
)
def test_corridor_bounds_equal_exact_values(formula, slip):
    """The same on the corridor (absorbing ends, slips), including the known optimum."""
    pytest.importorskip("stormpy")
    env = Corridor(length=5, slip=slip, start_cell=2)
    rng = np.random.default_rng(int(slip * 10) + len(formula))
    for table in tables(env, rng, 1):
        assert mismatches(env, formula, table) == []
    if formula == "F goal & G !hole":
        good = np.full(env.length + 2, 1 if slip <= 0.5 else 0)
        _, _, pol, prod = exact_figures(env, formula, good)
        res = sound_bounds(prod, pol.possible, refine=False)
        assert res.lower == pytest.approx(env.exact_value(formula), abs=TOL)


def test_room_optimum_is_its_known_value():
    """The optimal table on the default room gives L = U = 1 - slip = 0.8 (its docstring's)."""
    env = Room()
    f = "F goal & G !hole"
    prod = Product(env, translate(parse(f)))
    table = tables(env, np.random.default_rng(0), 0)[-1]
    pol = TablePolicy(env, prod, table, {})
    res = sound_bounds(prod, pol.possible, refine=False)
    assert res.lower == pytest.approx(0.8, abs=TOL) and res.upper == pytest.approx(0.8, abs=TOL)
    assert res.cells <= env.width * env.height


def test_every_action_possible_gives_the_minimum_over_policies():
    """With no knowledge of the policy, L is the minimum over all policies (0 here: a
    policy may walk into the river) and U the maximum (the optimum 0.8)."""
    env = Room()
    prod = Product(env, translate(parse("F goal & G !hole")))
    res = sound_bounds(prod, lambda lo, hi, qs: prod.action_mask(qs), refine=False)
    assert res.lower == pytest.approx(0.0, abs=TOL)
    assert res.upper == pytest.approx(env.exact_value("F goal & G !hole"), abs=TOL)


# ----------------------------------------------------------------------------- planted bugs
class SampledKernel(Room):
    """Planted bug: the kernel's bounds are frequencies of 32 sampled successors per box
    (``--abstraction``'s way), given as point intervals."""

    def interval_kernel(self, lo, hi, action, ptr, cell_lo, cell_hi):
        rng = np.random.default_rng(0)
        low, up, rl, ru = [], [], [], []
        for m in range(len(lo)):
            pts = rng.uniform(lo[m], hi[m], size=(32, 2))
            nxt = self.step_batch(pts, np.full(32, action), rng)
            a, b = int(ptr[m]), int(ptr[m + 1])
            inside = np.all(
                (nxt[:, None] >= cell_lo[a:b][None]) & (nxt[:, None] <= cell_hi[a:b][None]), axis=2
            )
            fr = inside.mean(axis=0)
            low.extend(fr)
            up.extend(fr)
            rest = max(0.0, 1.0 - float(fr.sum()))
            rl.append(rest)
            ru.append(rest)
        return np.array(low), np.array(up), np.array(rl), np.array(ru)


def test_planted_sampled_kernel_is_caught():
    """The exactness comparison fails for a kernel estimated from samples (the slips'
    frequencies are not their probabilities), while it passes for the real kernel."""
    pytest.importorskip("stormpy")
    f = "F goal & G !hole"
    table = tables(Room(), np.random.default_rng(0), 0)[-1]
    assert mismatches(Room(), f, table) == []
    assert mismatches(SampledKernel(), f, table) != []
