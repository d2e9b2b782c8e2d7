"""Tests of minimisation and of the acceptance transformations."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.language import accepts
from ltlsynth.automata.minimise import (
    drop_redundant_sets,
    merge_bisimilar,
    minimise,
    scc_ids,
    sccs,
    spread,
    strip_transient,
    trim,
)
from ltlsynth.automata.transform import degeneralise, lift_aps, to_state_based
from ltlsynth.automata.translate import translate
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b")
lassos = st.lists(lasso_words(APS, 3, 3), min_size=8, max_size=8)


@st.composite
def automata(draw, max_sets=2):
    """Random small TGBAs over two APs (guards are arbitrary sets of the 4 valuations)."""
    n = draw(st.integers(1, 5))
    k = draw(st.integers(0, max_sets))
    edges = draw(
        st.lists(
            st.tuples(
                st.integers(0, n - 1),
                st.integers(1, 15),
                st.integers(0, n - 1),
                st.frozensets(st.integers(0, k - 1), max_size=k) if k else st.just(frozenset()),
            ),
            max_size=10,
        )
    )
    return Automaton(
        aps=APS, num_states=n, initial=(0,), edges=tuple(Edge(*e) for e in edges), num_sets=k
    )


@settings(max_examples=150)
@given(automata(), lassos)
def test_minimise_preserves_language_on_random_automata(a, words):
    m = minimise(a)
    assert m.num_states <= a.num_states
    steps = (trim, strip_transient, drop_redundant_sets, merge_bisimilar, degeneralise)
    for step in (*steps, to_state_based):
        b = step(a)
        for u, v in words:
            assert accepts(b, u, v) == accepts(a, u, v), step.__name__
    for u, v in words:
        assert accepts(m, u, v) == accepts(a, u, v)


@settings(max_examples=60)
@given(formulas(("a", "b"), max_depth=4), lassos)
def test_minimise_keeps_ldbas_product_ready(f, words):
    raw = translate(f, minimise=False)
    m = minimise(raw)
    assert m.num_states <= raw.num_states
    # An empty language minimises to no states at all (translate() then returns one state).
    assert m.num_states == 0 or m.is_product_ready()
    for u, v in words:
        assert accepts(m, u, v) == accepts(raw, u, v)


@settings(max_examples=60)
@given(automata())
def test_transformations_keep_determinism(a):
    if a.is_deterministic():
        assert degeneralise(a).is_deterministic()
        assert to_state_based(a).is_deterministic()
        assert merge_bisimilar(a).is_deterministic()
    s = to_state_based(a)
    for q in range(s.num_states):
        assert len({e.marks for e in s.out[q]}) <= 1


def test_bisimilar_states_merge():
    # Two copies of an accepting a-loop reached on a and on !a collapse into one.
    a = Automaton(
        aps=("a",),
        num_states=3,
        initial=(0,),
        edges=(
            Edge(0, 0b10, 1),
            Edge(0, 0b01, 2),
            Edge(1, 0b11, 1, frozenset({0})),
            Edge(2, 0b11, 2, frozenset({0})),
        ),
    )
    m = minimise(a)
    # The loops merge by bisimulation; the automaton is weak, so Löding's colouring also
    # merges the transient initial state, whose language is Σ^ω too (one universal state).
    assert m.num_states == 1
    assert merge_bisimilar(strip_transient(a)).num_states == 1


def test_dead_states_go():
    a = Automaton(
        aps=("a",),
        num_states=3,
        initial=(0,),
        edges=(Edge(0, 0b11, 1), Edge(1, 0b11, 1), Edge(0, 0b10, 0, frozenset({0}))),
    )
    m = trim(a)
    assert m.num_states == 1


def test_scc_ids():
    comp = scc_ids(4, [(0, 1), (1, 0), (1, 2), (2, 3), (3, 2)])
    assert comp[0] == comp[1] != comp[2] == comp[3]


graphs = st.integers(1, 8).flatmap(
    lambda n: st.lists(st.lists(st.integers(0, n - 1), max_size=4), min_size=n, max_size=n)
)


@given(graphs, st.data())
def test_sccs_match_networkx_and_close_sinks_first(succ, data):
    import networkx as nx

    g = nx.DiGraph()
    g.add_nodes_from(range(len(succ)))
    g.add_edges_from((x, y) for x, ys in enumerate(succ) for y in ys)
    roots = data.draw(st.lists(st.integers(0, len(succ) - 1), max_size=3))
    reach = set(roots).union(*(nx.descendants(g, r) for r in roots))
    comps = sccs(succ, roots)
    assert {frozenset(c) for c in comps} == {
        frozenset(c) for c in nx.strongly_connected_components(g) if c <= reach
    }
    # A component closes only after every component it reaches.
    where = {x: i for i, c in enumerate(comps) for x in c}
    for x, ys in enumerate(succ):
        for y in ys:
            if x in where:
                assert where[y] <= where[x]
    assert {frozenset(c) for c in sccs(succ)} == {
        frozenset(c) for c in nx.strongly_connected_components(g)
    }


@settings(max_examples=150)
@given(automata(max_sets=4), lassos)
def test_dropping_redundant_sets_keeps_the_language(a, words):
    b = drop_redundant_sets(a)
    assert b.num_states == a.num_states and b.num_sets <= a.num_sets
    assert (b.num_sets == 0) == (a.num_sets == 0)
    for u, v in words:
        assert accepts(b, u, v) == accepts(a, u, v)


def test_sets_on_the_same_edges_collapse_to_one():
    # One self-loop carrying three sets, another carrying only set 1: set 1 implies nothing
    # smaller, sets 0 and 2 lie above it.
    a = Automaton(
        aps=("a",),
        num_states=1,
        initial=(0,),
        edges=(Edge(0, 0b10, 0, frozenset({0, 1, 2})), Edge(0, 0b01, 0, frozenset({0, 2}))),
        num_sets=3,
    )
    b = drop_redundant_sets(a)
    assert b.num_sets == 1
    # Inf(0)&Inf(1)&Inf(2) is Inf(1) here: a must hold infinitely often.
    assert accepts(b, [], [{"a"}]) and not accepts(b, [{"a"}], [set()])
    assert accepts(b, [], [{"a"}, set()])


def test_mars_reach_and_stay_needs_one_set():
    f = "F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)"
    assert translate(f).num_sets == 1


@given(graphs, st.data())
def test_spread_marks_exactly_the_reachable_nodes(succ, data):
    import networkx as nx

    n = len(succ)
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from((x, y) for x, ys in enumerate(succ) for y in ys)
    marked = data.draw(st.lists(st.booleans(), min_size=n, max_size=n))
    seeds = [x for x in range(n) if marked[x]]
    reach = set(seeds).union(*(nx.descendants(g, x) for x in seeds))
    assert spread(succ, marked) == [x in reach for x in range(n)]


@settings(max_examples=50)
@given(automata(), st.lists(lasso_words(("a", "b", "c"), 3, 3), min_size=4, max_size=4))
def test_lift_aps_leaves_the_new_ap_free(a, words):
    lifted = lift_aps(a, ("a", "b", "c"))
    assert lift_aps(a, a.aps) is a
    assert lifted.aps == ("a", "b", "c") and lifted.num_states == a.num_states
    for u, v in words:
        drop = [[letter - {"c"} for letter in part] for part in (u, v)]
        assert accepts(lifted, u, v) == accepts(a, *drop)
