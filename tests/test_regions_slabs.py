"""A polygon's membership by slabs is the crossing test against every edge, bit for bit.

``Polygon._inside`` tests a point only against the edges whose half-open y-span holds its
height (the rows of a slab table over the vertex heights); every other edge cannot cross
its ray.  The reference ``_inside_all_edges`` tests every edge.  Points are drawn at the
vertex heights and on the edges too, where a slip in the half-open rule (a vertex counted
twice or not at all) would show.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.envs.regions import Polygon

coords = st.integers(-6, 6).map(float)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.tuples(coords, coords), min_size=3, max_size=9),
    st.sampled_from(["evenodd", "nonzero"]),
    st.integers(0, 10**6),
)
def test_slabs_give_the_crossing_test_of_every_edge(verts, rule, seed) -> None:
    """Breaks if an edge that crosses a point's ray is left out of its slab, or the
    winding sign of an edge is wrong (nonzero rule)."""
    poly = Polygon(vertices=tuple(verts), rule=rule)
    rng = np.random.default_rng(seed)
    v = np.asarray(verts)
    w = np.roll(v, -1, axis=0)
    t = rng.random(40)
    pick = rng.integers(0, len(v), 40)
    on_edges = v[pick] + t[:, None] * (w[pick] - v[pick])
    at_heights = np.column_stack([rng.uniform(-7, 7, 40), v[rng.integers(0, len(v), 40), 1]])
    free = rng.uniform(-7, 7, size=(80, 2))
    grid = np.array([(x, y) for x in range(-7, 8) for y in range(-7, 8)], dtype=float)
    pts = np.concatenate([on_edges, at_heights, free, grid, v])
    x, y = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1])
    np.testing.assert_array_equal(poly._inside(x, y), poly._inside_all_edges(x, y))


def test_a_square_by_slabs() -> None:
    """A plain case: the unit square holds its centre, not a point beside it."""
    sq = Polygon(vertices=((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    got = sq._inside(np.array([0.5, 1.5, 0.5]), np.array([0.5, 0.5, -0.2]))
    assert got.tolist() == [True, False, False]
