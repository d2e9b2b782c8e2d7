"""The vectorised hot paths give exactly what their plain one-at-a-time forms give.

The training speed-ups of issue 11 must not change one float or boolean (the same seed gives
the same policy as before), so each vectorised path is checked against a straightforward
reference on random inputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.envs.maps import load_map
from ltlsynth.envs.regions import Disc, Polygon
from ltlsynth.synth.experience import VisitCounts

MAPS = Path(__file__).resolve().parents[1] / "specs" / "maps"


def _inside_edge_by_edge(poly: Polygon, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # the crossing-number / winding-number test one edge at a time (the obvious loop)
    v = np.asarray(poly.vertices, dtype=np.float64)
    w = np.roll(v, -1, axis=0)
    odd = np.zeros(len(x), dtype=bool)
    wind = np.zeros(len(x), dtype=np.int64)
    for (x0, y0), (x1, y1) in zip(v, w, strict=True):
        dy = y1 - y0
        slope = (x1 - x0) / dy if dy != 0 else 0.0
        right = x < x0 + (y - y0) * slope
        odd ^= ((y0 <= y) != (y1 <= y)) & right
        wind += ((y0 <= y) & (y1 > y) & right).astype(np.int64)
        wind -= ((y1 <= y) & (y0 > y) & right).astype(np.int64)
    return odd if poly.rule == "evenodd" else wind != 0


coords = st.floats(-3, 3, allow_nan=False).map(lambda v: round(v, 1))


@settings(max_examples=60, deadline=None)
@given(
    verts=st.lists(st.tuples(coords, coords), min_size=3, max_size=40, unique=True),
    rule=st.sampled_from(["evenodd", "nonzero"]),
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 3000),
)
def test_polygon_inside_matches_edge_by_edge(
    verts: list[tuple[float, float]], rule: str, seed: int, n: int
) -> None:
    """Catches the all-edges-at-once test disagreeing with the per-edge loop on any point.

    Points on a 0.1 grid like the vertices, so many lie on edges and vertex heights (the
    half-open cases), and more points than one chunk, so the chunking is exercised too.
    """
    try:
        poly = Polygon(vertices=tuple(verts), rule=rule)
    except ValueError:
        return  # degenerate polygons are refused at construction
    rng = np.random.default_rng(seed)
    x = np.round(rng.uniform(-3.5, 3.5, n), 1)
    y = np.round(rng.uniform(-3.5, 3.5, n), 1)
    got = poly._inside(x, y)
    assert got.dtype == np.bool_
    np.testing.assert_array_equal(got, _inside_edge_by_edge(poly, x, y))


@settings(max_examples=60, deadline=None)
@given(
    dim=st.integers(1, 3),
    cell=st.floats(0.05, 2.0),
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 60),
    lead=st.integers(0, 3),
)
def test_visit_cells_match_ravel_multi_index(
    dim: int, cell: float, seed: int, n: int, lead: int
) -> None:
    """Catches a wrong stride, a missed clip at the border or a lost leading axis in cells()."""
    rng = np.random.default_rng(seed)
    lo = rng.normal(size=dim)
    hi = lo + rng.uniform(0.1, 4.0, size=dim)
    grid = VisitCounts.grid(lo, hi, cell, 2)
    shape = (lead, n, dim) if lead else (n, dim)
    s = rng.normal(size=shape) * 3.0
    idx = np.floor((s - grid.lo) / grid.cell).astype(np.int64)
    idx = np.clip(idx, 0, np.asarray(grid.shape) - 1).reshape(-1, dim)
    ref = np.ravel_multi_index(tuple(idx.T), grid.shape).reshape(shape[:-1])
    got = grid.cells(s)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("name", ["mars-melas", "mars-coprates"])
def test_map_labels_match_region_by_region(name: str) -> None:
    """Catches the all-discs-at-once labelling disagreeing with each region's own test."""
    env = load_map(MAPS / f"{name}.toml")
    rng = np.random.default_rng(11)
    lo, hi = env.bounds()
    s = rng.uniform(lo, hi, size=(4000, 2))
    rims = [
        (r.region.center[0] + r.region.radius, r.region.center[1])
        for r in env.spec.regions
        if isinstance(r.region, Disc)
    ]
    s = np.concatenate([np.asarray(rims).reshape(-1, 2), s])  # points on (or by) disc rims
    want = np.zeros((len(s), len(env.label_names)), dtype=bool)
    cols = {lab: i for i, lab in enumerate(env.label_names)}
    for r in env.spec.regions:
        inside = r.region.contains(s)
        for lab in r.labels:
            want[:, cols[lab]] |= inside
    b = env.spec.dynamics.boundary_label
    if b is not None:
        w, h = env.spec.width, env.spec.height
        want[:, cols[b]] |= (s[:, 0] < 0) | (s[:, 0] > w) | (s[:, 1] < 0) | (s[:, 1] > h)
    np.testing.assert_array_equal(env.labels_batch(s), want)
