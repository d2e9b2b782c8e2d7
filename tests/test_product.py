"""Tests of the on-the-fly product, the accepting frontier and the reward.

The environment here is a *letter env*: its state is a letter (an int whose bit ``i`` is label
``i``), action ``a`` moves to letter ``a`` (or, with ``slip``, to a uniformly random letter), so
an action sequence spells the word the automaton reads.  The reference implementation below is
written from the definitions (Automaton.successors, sets of marks) and shares no code with
:mod:`ltlsynth.product`.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as GD
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.envs.base import LabelledEnv
from ltlsynth.errors import AutomatonError, EnvError, SpecError
from ltlsynth.product import Product, RewardConfig, frontier_update


class LetterEnv(LabelledEnv):
    """State = one letter over ``labels``; action ``a`` goes to letter ``a`` (see module doc)."""

    state_dim = 1

    def __init__(self, labels: tuple[str, ...] = ("a", "b"), start: int = 0, slip: float = 0.0):
        self.label_names = labels
        self.actions = tuple(f"go{v}" for v in range(1 << len(labels)))
        self.start = start
        self.slip = slip

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if self.start < 0:
            return rng.integers(0, len(self.actions), size=(n, 1)).astype(np.float64)
        return np.full((n, 1), float(self.start))

    def step_batch(self, states, actions, rng):
        nxt = np.asarray(actions, dtype=np.int64).copy()
        if self.slip:
            slip = rng.random(len(nxt)) < self.slip
            nxt[slip] = rng.integers(0, len(self.actions), size=int(slip.sum()))
        return nxt.astype(np.float64).reshape(-1, 1)

    def labels_batch(self, states):
        v = np.asarray(states[:, 0], dtype=np.int64)
        return np.stack([(v >> i) & 1 for i in range(len(self.label_names))], axis=1).astype(bool)


def edges_by_letter(src: int, k: int, table: dict[int, tuple[int, frozenset[int]]]) -> list[Edge]:
    """Group a per-letter table ``v -> (dst, marks)`` into edges with bitset guards."""
    groups: dict[tuple[int, frozenset[int]], int] = {}
    for v, key in table.items():
        groups[key] = groups.get(key, 0) | (1 << v)
    return [Edge(src, g, d, m) for (d, m), g in sorted(groups.items(), key=lambda x: x[1])]


A, B = GD.literal(0, 2), GD.literal(1, 2)
NA, NB = GD.literal(0, 2, False), GD.literal(1, 2, False)
TT = GD.full(2)


def gfa_gfb() -> Automaton:
    """One state, two sets: G F a & G F b (set 0 on a, set 1 on b)."""
    edges = [
        Edge(0, A & B, 0, frozenset({0, 1})),
        Edge(0, A & NB, 0, frozenset({0})),
        Edge(0, NA & B, 0, frozenset({1})),
        Edge(0, NA & NB, 0, frozenset()),
    ]
    return Automaton(("a", "b"), 1, (0,), tuple(edges), 2, accepting_part=frozenset({0}))


def fga() -> Automaton:
    """F G a: initial part {0} (true loop), jump 0 -> 1, accepting part {1} (a loop, marked)."""
    edges = [Edge(0, TT, 0), Edge(1, A, 1, frozenset({0}))]
    return Automaton(
        ("a", "b"), 2, (0,), tuple(edges), 1, jumps=((0, 1),), accepting_part=frozenset({1})
    )


def fa_dead() -> Automaton:
    """State 0: a -> 1, !a -> 2; state 1: true loop marked; state 2: true loop unmarked (dead)."""
    edges = [
        Edge(0, A, 1),
        Edge(0, NA, 2),
        Edge(1, TT, 1, frozenset({0})),
        Edge(2, TT, 2),
    ]
    return Automaton(("a", "b"), 3, (0,), tuple(edges), 1, accepting_part=frozenset({0, 1, 2}))


def safety_no_sets() -> Automaton:
    """G !b with no acceptance set (every infinite run accepts); b has no edge."""
    return Automaton(("a", "b"), 1, (0,), (Edge(0, NB, 0),), 0, accepting_part=frozenset({0}))


def letters_of(word: str) -> list[int]:
    """'a', 'b', 'ab', '-' -> letters over (a, b)."""
    out = []
    for w in word.split():
        out.append((1 if "a" in w else 0) | (2 if "b" in w else 0))
    return out


# ---------------------------------------------------------------------- reference
def ref_frontier(frontier: frozenset[int], marks: frozenset[int], k: int):
    """The frontier rule on sets, straight from the definition."""
    hit = bool(frontier & marks)
    new = frontier - marks
    if not new:
        new = frozenset(range(k)) - marks or frozenset(range(k))
    return new, hit


def ref_live(aut: Automaton) -> list[bool]:
    """Live states by transitive closure (no networkx): can reach an SCC holding every set."""
    n = aut.num_states
    k = aut.num_sets
    step = [[False] * n for _ in range(n)]
    for e in aut.edges:
        if e.guard:
            step[e.src][e.dst] = True
    reach = [row[:] for row in step]  # paths of length >= 1
    for m in range(n):
        for i in range(n):
            if reach[i][m]:
                for j in range(n):
                    if reach[m][j]:
                        reach[i][j] = True
    full = set(range(k))
    good = []
    for a in range(n):
        if not reach[a][a]:
            continue
        scc = {x for x in range(n) if (x == a or (reach[a][x] and reach[x][a]))}
        seen: set[int] = set()
        for e in aut.edges:
            if e.guard and e.src in scc and e.dst in scc:
                seen |= e.marks
        if seen >= full:
            good.append(a)
    jstep = [row[:] for row in step]
    for s, d in aut.jumps:
        jstep[s][d] = True
    # reflexive-transitive closure with jumps
    r = [[i == j or jstep[i][j] for j in range(n)] for i in range(n)]
    for m in range(n):
        for i in range(n):
            if r[i][m]:
                for j in range(n):
                    if r[m][j]:
                        r[i][j] = True
    return [any(r[q][g] for g in good) for q in range(n)]


def ref_run(aut: Automaton, word: list[int]):
    """States and frontiers of the automaton's own run on ``word`` (-1 once no edge / dead)."""
    live = ref_live(aut)
    k = max(aut.num_sets, 1)
    q, f = aut.initial[0], frozenset(range(k))
    out = []
    for v in word:
        if q >= 0:
            succ = list(aut.successors(q, v))
            if not succ or not live[succ[0].dst]:
                q = -1
            else:
                marks = succ[0].marks if aut.num_sets else frozenset({0})
                f, hit = ref_frontier(f, marks, k)
                q = succ[0].dst
                out.append((q, f, hit))
                continue
        out.append((-1, f, False))
    return out


def bits_to_set(mask: int) -> frozenset[int]:
    return frozenset(i for i in range(mask.bit_length()) if mask >> i & 1)


def drive(prod: Product, word: list[int], actions: list[int] | None = None, seed: int = 0):
    """Reset with letter word[0] as s0, then take env actions word[1:] (or ``actions``)."""
    prod.env.start = word[0]
    rng = np.random.default_rng(seed)
    b = prod.reset(1, rng)
    rows = [(int(b.q[0]), int(b.frontier[0]), None, None)]
    for a in actions if actions is not None else word[1:]:
        r = prod.step(b, np.array([a]), rng)
        b = r.batch
        rows.append((int(b.q[0]), int(b.frontier[0]), bool(r.hit[0]), float(r.reward[0])))
    return rows


# ---------------------------------------------------------------------- frontier rule
@pytest.mark.parametrize(
    ("frontier", "marks", "full", "new", "hit"),
    [
        (0b11, 0b01, 0b11, 0b10, True),  # set 0 leaves
        (0b10, 0b01, 0b11, 0b10, False),  # already visited: no hit
        (0b10, 0b10, 0b11, 0b01, True),  # last one: reset to all but the one just hit
        (0b10, 0b11, 0b11, 0b11, True),  # all hit at once: all sets again
        (0b01, 0b00, 0b11, 0b01, False),  # unmarked
        (0b1, 0b1, 0b1, 0b1, True),  # one set: always the frontier
        (0b100, 0b110, 0b111, 0b001, True),  # reset minus every set the move carries
        (0b111, 0b000, 0b111, 0b111, False),
    ],
)
def test_frontier_rule_table(frontier, marks, full, new, hit):
    got_new, got_hit = frontier_update(np.array([frontier]), np.array([marks]), full)
    assert int(got_new[0]) == new
    assert bool(got_hit[0]) == hit


@given(st.integers(1, 5), st.data())
def test_frontier_rule_matches_set_definition(k, data):
    full = (1 << k) - 1
    f = data.draw(st.integers(1, full))
    m = data.draw(st.integers(0, full))
    new, hit = frontier_update(np.array([f]), np.array([m]), full)
    ref_new, ref_hit = ref_frontier(bits_to_set(f), bits_to_set(m), k)
    assert bits_to_set(int(new[0])) == ref_new
    assert bool(hit[0]) == ref_hit
    assert 0 < int(new[0]) <= full  # never empty


# ---------------------------------------------------------------------- table tests
def test_gfa_gfb_frontier_and_rewards_follow_the_definition():
    prod = Product(LetterEnv(), gfa_gfb())
    assert prod.num_q == 1 and prod.num_jumps == 0 and prod.num_actions == 4
    rows = drive(prod, letters_of("- a a b ab b - a"))
    expected = [
        (0, 0b11, None, None),  # reset reads '-': nothing
        (0, 0b10, True, 1.0),  # a hits set 0
        (0, 0b10, False, 0.0),  # a again: set 0 already visited
        (0, 0b01, True, 1.0),  # b empties the frontier: reset to all but set 1
        (0, 0b11, True, 1.0),  # ab empties it; all sets but {0, 1} is none: all sets
        (0, 0b01, True, 1.0),  # b hits set 1 (bit 1): set 0 is left
        (0, 0b01, False, 0.0),
        (0, 0b10, True, 1.0),  # a: last set, reset to all but set 0
    ]
    assert rows == expected


def test_initial_label_is_read_and_updates_the_frontier_without_reward():
    prod = Product(LetterEnv(), gfa_gfb())
    rows = drive(prod, letters_of("a a b"))
    assert rows[0] == (0, 0b10, None, None)  # L(s0) = {a} already removed set 0
    assert rows[1] == (0, 0b10, False, 0.0)
    assert rows[2] == (0, 0b01, True, 1.0)


def test_jumps_offered_only_where_they_exist_and_move_q_only():
    prod = Product(LetterEnv(), fga())
    assert prod.num_env_actions == 4 and prod.num_jumps == 1 and prod.num_actions == 5
    assert prod.jump_targets.tolist() == [[1], [-1]]
    mask = prod.action_mask(np.array([0, 1, -1]))
    assert mask.tolist() == [
        [True, True, True, True, True],
        [True, True, True, True, False],
        [True, True, True, True, False],
    ]
    rng = np.random.default_rng(1)
    prod.env.start = 1
    b = prod.reset(2, rng)
    assert b.q.tolist() == [0, 0]
    r = prod.step(b, np.array([4, 1]), rng)  # run 0 jumps, run 1 stays on 'a'
    assert r.batch.q.tolist() == [1, 0]
    assert r.batch.s.tolist() == b.s.tolist()  # both at letter 1: jump kept s, go1 -> 1
    assert r.batch.t.tolist() == [0, 1]  # a jump is not a time step
    assert r.batch.frontier.tolist() == [1, 1]
    assert r.hit.tolist() == [False, False] and r.reward.tolist() == [0.0, 0.0]
    assert b.q.tolist() == [0, 0]  # pure: the input batch is unchanged
    r2 = prod.step(r.batch, np.array([1, 3]), rng)  # run 0 reads a in the accepting part
    assert r2.hit.tolist() == [True, False] and r2.reward.tolist() == [1.0, 0.0]
    r3 = prod.step(r2.batch, np.array([2, 0]), rng)  # run 0 reads !a: no edge, sink
    assert r3.died.tolist() == [True, False]
    assert r3.batch.q.tolist() == [-1, 0] and r3.batch.alive.tolist() == [False, True]
    with pytest.raises(EnvError, match="jump"):
        prod.step(r.batch, np.array([4, 0]), rng)  # run 0 is in state 1: no jump


def test_sink_ends_runs_and_dead_runs_stay_dead_with_reward_zero():
    prod = Product(LetterEnv(), fa_dead(), reward=RewardConfig(random=True))
    assert prod.dead.tolist() == [False, False, True]
    assert prod.delta[0].tolist() == [2, 1, 2, 1]  # the automaton's own edges are kept
    prod.env.start = 0  # reset reads '-' from state 0: into dead state 2
    rng = np.random.default_rng(3)
    b = prod.reset(3, rng)
    assert b.q.tolist() == [-1, -1, -1] and not b.alive.any()
    r = prod.step(b, np.array([0, 1, 2]), rng)
    assert r.reward.tolist() == [0.0, 0.0, 0.0]
    assert not r.died.any() and not r.hit.any()
    assert r.batch.s.tolist() == b.s.tolist() and r.batch.t.tolist() == [0, 0, 0]


def test_move_into_dead_state_dies_with_r_n():
    aut = Automaton(
        ("a", "b"),
        3,
        (0,),
        (Edge(0, NB, 0), Edge(0, B, 1), Edge(1, TT, 2), Edge(2, TT, 2, frozenset({0}))),
        1,
        accepting_part=frozenset({0, 1, 2}),
    )
    # 0 loops unmarked on !b, but every b leads to 1 -> 2 (marked loop): all live.
    prod = Product(LetterEnv(), aut)
    assert not prod.dead.any()
    aut2 = aut.with_(
        edges=(
            Edge(0, NA & NB, 0),
            Edge(0, A & NB, 2),
            Edge(0, B, 1),
            Edge(2, TT, 2, frozenset({0})),
        )
    )
    prod2 = Product(LetterEnv(), aut2)  # state 1 has no edge: dead
    assert prod2.dead.tolist() == [False, True, False]
    rows = drive(prod2, letters_of("- - b a"))
    assert [r[0] for r in rows] == [0, 0, -1, -1]
    assert rows[2][3] == 0.0 and rows[3][3] == 0.0


def test_no_acceptance_set_rewards_every_surviving_step():
    prod = Product(LetterEnv(), safety_no_sets())
    assert prod.num_sets == 1 and prod.accepting_states == (0,)
    rows = drive(prod, letters_of("- a - b a"))
    assert [r[3] for r in rows[1:]] == [1.0, 1.0, 0.0, 0.0]
    assert [r[0] for r in rows] == [0, 0, 0, -1, -1]


def test_random_reward_term_bounds_and_seed_determinism():
    cfg = RewardConfig(M=2.0, m=0.1, y=1.0, random=True)
    prod = Product(LetterEnv(slip=0.3), gfa_gfb(), reward=cfg)

    def rollout(seed: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        b = prod.reset(500, rng)
        rewards, hits = [], []
        for _ in range(20):
            r = prod.step(b, rng.integers(0, 4, size=500), rng)
            b = r.batch
            rewards.append(r.reward)
            hits.append(r.hit)
        return np.array(rewards), np.array(hits)

    r1, h1 = rollout(7)
    r2, h2 = rollout(7)
    assert np.array_equal(r1, r2) and np.array_equal(h1, h2)
    r3, _ = rollout(8)
    assert not np.array_equal(r1, r3)
    assert h1.any() and (~h1).any()
    assert (r1[h1] >= 2.0).all() and (r1[h1] < 2.1).all()  # r_p = M + y*m*rand
    assert (r1[~h1] >= 0.0).all() and (r1[~h1] < 0.1).all()  # r_n = y*m*rand
    assert len(np.unique(r1)) > 100  # the random term is really random
    y0 = Product(LetterEnv(), gfa_gfb(), reward=RewardConfig(y=0.0, random=True))
    rows = drive(y0, letters_of("- a b"))
    assert [r[3] for r in rows[1:]] == [1.0, 1.0]


# ---------------------------------------------------------------------- refusals
def test_refuses_automata_that_are_not_product_ready():
    two_init = Automaton(("a",), 1, (0, 0), (), 1, accepting_part=frozenset({0}))
    assert two_init.is_product_ready()  # a repeated initial state is one state
    nondet = Automaton(
        ("a", "b"), 2, (0,), (Edge(0, TT, 0), Edge(0, A, 1)), 1, accepting_part=frozenset({0, 1})
    )
    with pytest.raises(AutomatonError, match="product-ready"):
        Product(LetterEnv(), nondet)
    several = Automaton(("a", "b"), 2, (0, 1), (), 1, accepting_part=frozenset({0, 1}))
    with pytest.raises(AutomatonError):
        Product(LetterEnv(), several)


def test_refuses_unbound_aps_and_applies_bindings():
    aut = Automaton(
        ("t",),
        1,
        (0,),
        (Edge(0, GD.literal(0, 1), 0, frozenset({0})),),
        1,
        accepting_part=frozenset({0}),
    )
    with pytest.raises(SpecError, match="'t' is not bound"):
        Product(LetterEnv(), aut)
    with pytest.raises(SpecError, match="label 'c'"):
        Product(LetterEnv(), aut, {"t": "c"})
    prod = Product(LetterEnv(), aut, {"t": "b", "unused": "zzz"})
    assert dict(prod.binding) == {"t": "b"}
    labels = np.array([[True, False], [False, True], [True, True]])
    assert prod.labels_to_valuation(labels).tolist() == [0, 1, 1]
    rows = drive(prod, [2, 1, 2])  # reads b, a, b
    assert [r[0] for r in rows] == [0, -1, -1]


def test_bad_actions_are_refused():
    prod = Product(LetterEnv(), gfa_gfb())
    rng = np.random.default_rng(0)
    b = prod.reset(2, rng)
    with pytest.raises(EnvError):
        prod.step(b, np.array([0]), rng)
    with pytest.raises(EnvError):
        prod.step(b, np.array([0, 9]), rng)
    with pytest.raises(EnvError):
        prod.step(b, np.array([-1, 0]), rng)


def test_backward_order_runs_from_accepting_states_to_the_initial_one():
    # chain 0 -a-> 1 -a-> 2 (marked loop); 3 dead; jump-free.
    aut = Automaton(
        ("a", "b"),
        4,
        (0,),
        (
            Edge(0, A, 1),
            Edge(0, NA, 3),
            Edge(1, A, 2),
            Edge(1, NA, 0),
            Edge(2, TT, 2, frozenset({0})),
            Edge(3, TT, 3),
        ),
        1,
        accepting_part=frozenset(range(4)),
    )
    prod = Product(LetterEnv(), aut)
    assert prod.accepting_states == (2,)
    assert prod.backward_order() == [2, 1, 0]
    assert Product(LetterEnv(), fga()).backward_order() == [1, 0]


# ---------------------------------------------------------------------- properties
@st.composite
def product_ready_automata(draw, k: int = 2):
    """Random product-ready LDBAs over k APs: an initial part, an accepting part, jumps."""
    n_init = draw(st.integers(0, 2))
    n_acc = draw(st.integers(1, 3))
    n = n_init + n_acc
    sets = draw(st.integers(0, 2))
    nv = 1 << k
    edges: list[Edge] = []
    for q in range(n):
        targets = range(n) if q < n_init else range(n_init, n)
        table = {}
        for v in range(nv):
            if draw(st.integers(0, 5)) == 0:
                continue  # missing edge
            d = draw(st.sampled_from(list(targets)))
            marks = (
                frozenset(draw(st.sets(st.integers(0, sets - 1))) if sets else set())
                if q >= n_init
                else frozenset()
            )
            table[v] = (d, marks)
        edges += edges_by_letter(q, k, table)
    jumps = tuple(
        sorted({(s, d) for s in range(n_init) for d in range(n_init, n) if draw(st.booleans())})
    )
    return Automaton(
        tuple("ab"[:k]),
        n,
        (0,),
        tuple(edges),
        sets,
        jumps=jumps,
        accepting_part=frozenset(range(n_init, n)),
    )


@given(product_ready_automata(), st.lists(st.integers(0, 3), min_size=1, max_size=30))
def test_automaton_state_along_a_run_equals_the_run_on_the_label_word(aut, word):
    assert aut.is_product_ready()
    prod = Product(LetterEnv(), aut)
    assert prod.dead.tolist() == [not x for x in ref_live(aut)]
    rows = drive(prod, word)
    ref = ref_run(aut, word)
    for (q, f, hit, reward), (rq, rf, rhit) in zip(rows, ref, strict=True):
        assert q == rq
        if rq >= 0:
            assert bits_to_set(f) == rf
        if hit is not None:
            assert hit == rhit
            assert reward == (1.0 if rhit else 0.0)
    qs, _ = prod.run_word(np.array(word))
    assert qs.tolist() == [r[0] for r in ref]


@settings(max_examples=40)
@given(product_ready_automata(), st.integers(0, 2**32 - 1))
def test_batched_and_one_at_a_time_agree(aut, seed):
    prod = Product(LetterEnv(start=-1), aut)
    n, steps = 6, 12
    rng = np.random.default_rng(seed)
    policy = np.random.default_rng(seed + 1)
    b = prod.reset(n, rng)
    singles = [b.row(i) for i in range(n)]
    for _ in range(steps):
        mask = prod.action_mask(b.q)
        acts = np.array([policy.choice(np.flatnonzero(m)) for m in mask])
        r = prod.step(b, acts, rng)
        for i in range(n):
            nb, rew, hit, died = prod.step_one(singles[i], int(acts[i]), rng)
            assert (int(nb.q[0]), int(nb.frontier[0]), int(nb.t[0])) == (
                int(r.batch.q[i]),
                int(r.batch.frontier[i]),
                int(r.batch.t[i]),
            )
            assert nb.s[0].tolist() == r.batch.s[i].tolist()
            assert (rew, hit, died) == (float(r.reward[i]), bool(r.hit[i]), bool(r.died[i]))
            singles[i] = nb
        b = r.batch


def test_all_letters_exercised_by_letter_env():
    env = LetterEnv(("a", "b", "c"))
    states = np.arange(8, dtype=np.float64).reshape(-1, 1)
    got = env.labels_batch(states)
    assert [tuple(r) for r in got.astype(int)] == [
        tuple(x) for x in (tuple(v >> i & 1 for i in range(3)) for v in range(8))
    ]
    assert list(itertools.chain.from_iterable(got.sum(1, keepdims=True))) == [
        bin(v).count("1") for v in range(8)
    ]


# ---------------------------------------------------------------------- against LTL semantics
def _word_ints(letters) -> list[int]:
    return [(1 if "a" in x else 0) | (2 if "b" in x else 0) for x in letters]


def product_accepts_lasso(prod: Product, prefix: list[int], loop: list[int]) -> bool:
    """Whether some jump schedule makes the product run on ``prefix·loop^ω`` accepting.

    Accepting = alive with infinitely many frontier hits; a hit rule argument (a set visited
    finitely often blocks the frontier for good) makes "some hit in the last P steps of a
    long enough run" decide it, with P the number of (state, frontier, loop position)
    configurations.  Jumps are tried before the first letter and after each of the first
    J letters, beyond which (state, loop position) pairs repeat.
    """
    n, nj = prod.num_q, prod.num_jumps
    p_conf = n * (1 << prod.num_sets) * len(loop)
    j_max = len(prefix) + n * len(loop)
    total = len(prefix) + j_max + 3 * p_conf
    word = (prefix + loop * (total // len(loop) + 2))[: total + 1]
    schedules = [(-2, -1)] + [(t, j) for t in range(-1, j_max + 1) for j in range(nj)]
    rows = len(schedules)
    when = np.array([t for t, _ in schedules])
    which = np.array([j for _, j in schedules])
    prod.env.start = word[0]
    rng = np.random.default_rng(0)
    q0_has = prod.jump_targets[prod.q0][np.maximum(which, 0)] >= 0 if nj else which < -1
    b = prod.reset(rows, rng, initial_jumps=np.where((when == -1) & q0_has, which, -1))
    jumped = when < 0
    last_hit = np.full(rows, -1)
    for _ in range(total + j_max + 2):
        done = (b.t >= total) | ~b.alive
        if done.all():
            break
        mask = prod.action_mask(b.q)
        want = ~jumped & (b.t == when) & b.alive
        col = np.minimum(prod.num_env_actions + np.maximum(which, 0), prod.num_actions - 1)
        can = want & (which >= 0) & mask[np.arange(rows), col]
        acts = np.where(can, prod.num_env_actions + which, np.take(word, b.t + 1, mode="clip"))
        jumped |= want
        acts = np.where(done, 0, acts)
        r = prod.step(b, acts, rng)
        # finished rows must not move: restore them
        keep = done
        nb = r.batch
        b = type(b)(
            np.where(keep[:, None], b.s, nb.s),
            np.where(keep, b.q, nb.q),
            np.where(keep, b.frontier, nb.frontier),
            np.where(keep, b.alive, nb.alive),
            np.where(keep, b.t, nb.t),
        )
        last_hit = np.where(r.hit & ~keep, b.t, last_hit)
    assert (b.t[b.alive] >= total).all()
    ok = b.alive & (last_hit > total - p_conf)
    return bool(ok.any())


@settings(max_examples=60)
@given(st.data())
def test_product_acceptance_agrees_with_holds_on_lasso_words(data):
    from ltlsynth.automata.translate import translate
    from ltlsynth.errors import ResourceLimitError
    from ltlsynth.ltl.semantics import holds
    from ltlsynth.testing.strategies import formulas, lasso_words

    f = data.draw(formulas(aps=("a", "b"), max_depth=3))
    prefix, loop = data.draw(lasso_words(aps=("a", "b"), max_prefix=3, max_loop=3))
    try:
        aut = translate(f, kind="ldba", max_states=40)
    except ResourceLimitError:
        return
    prod = Product(LetterEnv(), aut)
    expected = holds(f, prefix, loop)
    assert product_accepts_lasso(prod, _word_ints(prefix), _word_ints(loop)) == expected, (
        str(f),
        prefix,
        loop,
    )


JUMPY = [
    "F G a",
    "F G (a | X b)",
    "G a | F G b",
    "F (a & X G b)",
    "(F G a) U b",
    "G F a -> F G b",
    "F G a & G F b",
    "X F G !a | G F b",
]


@settings(max_examples=60)
@given(st.sampled_from(JUMPY), st.data())
def test_jumps_make_the_product_accept_exactly_the_formulas_words(text, data):
    from ltlsynth.automata.translate import translate
    from ltlsynth.ltl.parser import parse
    from ltlsynth.ltl.semantics import holds
    from ltlsynth.testing.strategies import lasso_words

    f = parse(text)
    prefix, loop = data.draw(lasso_words(aps=("a", "b"), max_prefix=3, max_loop=3))
    prod = Product(LetterEnv(), translate(f, kind="ldba"))
    assert prod.num_jumps > 0
    got = product_accepts_lasso(prod, _word_ints(prefix), _word_ints(loop))
    assert got == holds(f, prefix, loop), (text, prefix, loop)
