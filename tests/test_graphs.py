"""The graph algorithms of automata/graphs.py against networkx on random graphs."""

from __future__ import annotations

import networkx as nx
from hypothesis import given
from hypothesis import strategies as st

from ltlsynth.automata.graphs import reachable, scc_ids, sccs, spread


@st.composite
def graphs(draw):
    n = draw(st.integers(1, 12))
    edges = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=30))
    succ = [[] for _ in range(n)]
    for s, d in edges:
        succ[s].append(d)
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from(edges)
    return succ, g, edges


@given(graphs())
def test_sccs_are_networkx_sccs_in_reverse_topological_order(data):
    """Same components as networkx; every edge between components goes to an earlier one."""
    succ, g, edges = data
    comps = sccs(succ)
    assert sorted(map(sorted, comps)) == sorted(map(sorted, nx.strongly_connected_components(g)))
    ids = scc_ids(len(succ), edges)
    for s, d in edges:
        assert ids[d] <= ids[s]


@given(graphs(), st.data())
def test_reachable_and_spread_agree_with_networkx(data, more):
    """reachable = roots plus their descendants; spread marks the same set from marked nodes."""
    succ, g, _ = data
    roots = more.draw(st.sets(st.integers(0, len(succ) - 1), max_size=3))
    want = set(roots).union(*(nx.descendants(g, r) for r in roots))
    assert set(reachable(succ, roots)) == want
    marked = [x in roots for x in range(len(succ))]
    assert {x for x, m in enumerate(spread(succ, marked)) if m} == want
