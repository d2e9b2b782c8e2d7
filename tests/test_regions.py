"""Regions: membership agrees with the geometry; set laws; areas; the dict form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.envs.regions import (
    Box,
    Complement,
    Disc,
    Intersection,
    Polygon,
    Region,
    Union,
    region_from_dict,
)
from ltlsynth.errors import MapError

coord = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
radius = st.floats(0.1, 20, allow_nan=False)


@st.composite
def discs(draw: st.DrawFn) -> Disc:
    return Disc((draw(coord), draw(coord)), draw(radius))


@st.composite
def boxes(draw: st.DrawFn) -> Box:
    x, y = draw(coord), draw(coord)
    return Box((x, y), (x + draw(radius), y + draw(radius)))


@st.composite
def star_polygons(draw: st.DrawFn) -> Polygon:
    """A star-shaped simple polygon: vertices at increasing angles around a centre."""
    cx, cy = draw(coord), draw(coord)
    n = draw(st.integers(3, 9))
    radii = draw(st.lists(st.floats(1.0, 10.0), min_size=n, max_size=n))
    angles = np.linspace(0, 2 * math.pi, n, endpoint=False)
    verts = tuple(
        (cx + r * math.cos(a), cy + r * math.sin(a)) for r, a in zip(radii, angles, strict=True)
    )
    return Polygon(verts)


primitives = st.one_of(discs(), boxes(), star_polygons())
regions = st.recursive(
    primitives,
    lambda sub: st.one_of(
        st.lists(sub, min_size=1, max_size=3).map(lambda ps: Union(tuple(ps))),
        st.lists(sub, min_size=1, max_size=3).map(lambda ps: Intersection(tuple(ps))),
        sub.map(Complement),
    ),
    max_leaves=5,
)


def _sample(region: Region, seed: int, n: int = 400) -> np.ndarray:
    lo, hi = region.bounding_box()
    lo = np.where(np.isfinite(lo), lo, -60.0) - 5
    hi = np.where(np.isfinite(hi), hi, 60.0) + 5
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, region.dim))


@given(discs(), st.integers(0, 2**32 - 1))
def test_disc_membership_is_distance(d: Disc, seed: int) -> None:
    p = _sample(d, seed)
    dist = np.linalg.norm(p - np.asarray(d.center), axis=1)
    inside = d.contains(p)
    assert np.all(inside[dist < d.radius * (1 - 1e-9)])
    assert not np.any(inside[dist > d.radius * (1 + 1e-9)])


@given(boxes(), st.integers(0, 2**32 - 1))
def test_box_membership(b: Box, seed: int) -> None:
    p = _sample(b, seed)
    expect = (
        (p[:, 0] >= b.lo[0]) & (p[:, 0] <= b.hi[0]) & (p[:, 1] >= b.lo[1]) & (p[:, 1] <= b.hi[1])
    )
    assert np.array_equal(b.contains(p), expect)


@given(star_polygons(), st.integers(0, 2**32 - 1))
def test_polygon_agrees_with_matplotlib(poly: Polygon, seed: int) -> None:
    from matplotlib.path import Path

    p = _sample(poly, seed)
    ref = Path(np.asarray(poly.vertices)).contains_points(p)
    ours = poly.contains(p)
    # matplotlib and we may disagree only on the boundary: check at a distance from it
    v = np.asarray(poly.vertices)
    w = np.roll(v, -1, axis=0)
    seg = w - v
    t = np.clip(np.einsum("nkd,kd->nk", p[:, None, :] - v, seg) / np.sum(seg**2, axis=1), 0, 1)
    dist = np.linalg.norm(p[:, None, :] - (v + t[..., None] * seg), axis=2).min(axis=1)
    far = dist > 1e-6
    assert np.array_equal(ours[far], ref[far])


@given(coord, coord, st.lists(st.floats(1.0, 10.0), min_size=3, max_size=9))
def test_star_polygon_rays(cx: float, cy: float, radii: list[float]) -> None:
    """Star-shaped about its centre: each ray from the centre leaves it at its vertex."""
    angles = np.linspace(0, 2 * math.pi, len(radii), endpoint=False)
    v = np.array(
        [[cx + r * math.cos(a), cy + r * math.sin(a)] for r, a in zip(radii, angles, strict=True)]
    )
    poly = Polygon(tuple(map(tuple, v)))
    c = np.array([cx, cy])
    t = np.array([0.05, 0.5, 0.95])
    inner = (c + t[:, None, None] * (v - c)).reshape(-1, 2)
    outer = (c + np.array([1.05, 2.0])[:, None, None] * (v - c)).reshape(-1, 2)
    assert poly.contains(inner).all()
    assert not poly.contains(outer).any()
    assert poly.is_simple()


@given(st.data())
def test_polygon_area_shoelace_matches_monte_carlo(data: st.DataObject) -> None:
    poly = data.draw(star_polygons())
    exact = poly.area()
    estimate = Region.area(poly)  # the generic Monte Carlo estimate
    lo, hi = poly.bounding_box()
    box = float(np.prod(hi - lo))
    assert abs(exact - estimate) <= 0.01 * box


def test_primitive_areas_exact() -> None:
    assert Disc((0.0, 0.0), 2.0).area() == pytest.approx(4 * math.pi)
    assert Disc((0.0,), 1.5).area() == pytest.approx(3.0)  # 1-D: an interval
    assert Disc((0.0, 0.0, 0.0), 1.0).area() == pytest.approx(4 / 3 * math.pi)
    assert Box((0.0, 0.0), (2.0, 3.0)).area() == 6.0
    assert Polygon(((0, 0), (4, 0), (4, 3))).area() == pytest.approx(6.0)
    assert Complement(Disc((0.0, 0.0), 1.0)).area() == math.inf
    # disjoint parts: exact sum
    u = Union((Box((0.0, 0.0), (1.0, 1.0)), Disc((5.0, 5.0), 1.0)))
    assert u.area() == pytest.approx(1 + math.pi)
    # overlapping parts: the estimate is close to inclusion-exclusion
    v = Box((0.0, 0.0), (2.0, 2.0)) | Box((1.0, 1.0), (3.0, 3.0))
    assert v.area() == pytest.approx(7.0, rel=0.02)


def test_polygon_rules_differ_on_a_pentagram() -> None:
    pts = [
        (math.cos(math.pi / 2 + k * 4 * math.pi / 5), math.sin(math.pi / 2 + k * 4 * math.pi / 5))
        for k in range(5)
    ]
    centre = np.array([[0.0, 0.0]])
    assert not Polygon(tuple(pts)).contains(centre)[0]  # even-odd: the centre is a hole
    assert Polygon(tuple(pts), rule="nonzero").contains(centre)[0]  # winding number 2
    assert not Polygon(tuple(pts)).is_simple()


def test_one_dimensional_box_and_disc() -> None:
    x = np.array([[-1.0], [0.0], [0.5], [1.0], [2.0]])
    assert Box((0.0,), (1.0,)).contains(x).tolist() == [False, True, True, True, False]
    assert Disc((0.5,), 0.5).contains(x).tolist() == [False, True, True, True, False]


@given(regions, regions, st.integers(0, 2**32 - 1))
@settings(max_examples=60)
def test_set_laws(a: Region, b: Region, seed: int) -> None:
    p = _sample(Union((a, b)), seed)
    ia, ib = a.contains(p), b.contains(p)
    assert np.array_equal((a | b).contains(p), ia | ib)
    assert np.array_equal((a & b).contains(p), ia & ib)
    assert np.array_equal((~a).contains(p), ~ia)
    assert np.array_equal((~~a).contains(p), ia)  # double complement
    assert np.array_equal((~(a | b)).contains(p), (~a & ~b).contains(p))  # De Morgan
    assert np.array_equal((~(a & b)).contains(p), (~a | ~b).contains(p))


@given(regions, st.integers(0, 2**32 - 1))
@settings(max_examples=60)
def test_bounding_box_contains_region(a: Region, seed: int) -> None:
    p = _sample(a, seed)
    lo, hi = a.bounding_box()
    inside = a.contains(p)
    assert np.all((p[inside] >= lo - 1e-9) & (p[inside] <= hi + 1e-9))


@given(regions)
def test_dict_round_trip(a: Region) -> None:
    b = region_from_dict(a.to_dict())
    assert b == a
    assert hash(b) == hash(a)


@pytest.mark.parametrize(
    ("d", "message"),
    [
        ({"shape": "circle"}, "region.shape: unknown shape 'circle' (expected disc, box"),
        ({}, "region.shape: missing"),
        ({"shape": "disc", "center": [0, 0]}, "region.radius: missing"),
        ({"shape": "disc", "center": [0, 0], "radius": -1}, "region: radius must be"),
        ({"shape": "disc", "center": [0, "x"], "radius": 1}, "region.center: expected a list"),
        ({"shape": "box", "min": [0, 0], "max": [1]}, "region.max: expected 2 numbers"),
        ({"shape": "box", "min": [2, 0], "max": [1, 1]}, "region: min must be <= max"),
        ({"shape": "polygon", "vertices": [[0, 0], [1, 1]]}, "at least 3 vertices"),
        ({"shape": "polygon", "vertices": [[0, 0], [1], [1, 1]]}, "region.vertices[1]"),
        ({"shape": "union", "parts": []}, "region.parts: expected a non-empty list"),
        ({"shape": "union", "parts": [{"shape": "blob"}]}, "region.parts[0].shape: unknown"),
        ({"shape": "complement", "of": {"shape": "disc"}}, "region.of.center: missing"),
        ({"shape": "disc", "center": [0, 0], "radius": 1, "colour": 3}, "region.colour: unknown"),
    ],
)
def test_bad_dicts_name_the_key(d: dict, message: str) -> None:
    with pytest.raises(MapError) as info:
        region_from_dict(d)
    assert message in str(info.value)


def _edge_distance(poly: Polygon, p: np.ndarray) -> np.ndarray:
    v = np.asarray(poly.vertices)
    w = np.roll(v, -1, axis=0)
    seg = w - v
    norm = np.maximum(np.sum(seg**2, axis=1), 1e-300)
    t = np.clip(np.einsum("nkd,kd->nk", p[:, None, :] - v, seg) / norm, 0, 1)
    return np.linalg.norm(p[:, None, :] - (v + t[..., None] * seg), axis=2).min(axis=1)


@given(
    st.lists(st.tuples(coord, coord), min_size=3, max_size=8),
    st.integers(0, 2**32 - 1),
)
def test_arbitrary_polygon_rules_agree_with_references(verts: list, seed: int) -> None:
    """Even-odd agrees with matplotlib; nonzero with the winding number by summed angles."""
    from matplotlib.path import Path

    even = Polygon(tuple(verts))
    nonzero = Polygon(tuple(verts), rule="nonzero")
    p = _sample(even, seed, 300)
    far = _edge_distance(even, p) > 1e-6
    p = p[far]
    assert np.array_equal(even.contains(p), Path(np.asarray(verts)).contains_points(p))
    v = np.asarray(verts)[None, :, :] - p[:, None, :]
    ang = np.arctan2(v[..., 1], v[..., 0])
    turn = np.diff(np.concatenate([ang, ang[:, :1]], axis=1), axis=1)
    turn = (turn + np.pi) % (2 * np.pi) - np.pi
    winding = np.rint(turn.sum(axis=1) / (2 * np.pi)).astype(int)
    assert np.array_equal(nonzero.contains(p), winding != 0)
    assert np.array_equal(even.contains(p), winding % 2 == 1)
