"""How far a state is from a label change: ``Region.boundary_distance``, the map's
``label_clearance``, and the idle rule's stay margin that reads it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ltlsynth.envs.mars import coprates, melas
from ltlsynth.envs.regions import Box, Complement, Disc, Polygon, Region, Union
from ltlsynth.spec import load_spec
from ltlsynth.synth.idle import BEST, FITTED, INWARD, IdleRule

coord = st.floats(-5.0, 5.0, allow_nan=False)


@st.composite
def regions(draw: st.DrawFn, depth: int = 0) -> Region:
    kind = draw(
        st.sampled_from(["disc", "box", "polygon"] + (["union", "not"] if depth < 2 else []))
    )
    if kind == "disc":
        return Disc((draw(coord), draw(coord)), draw(st.floats(0.1, 4.0)))
    if kind == "box":
        x, y = draw(coord), draw(coord)
        return Box((x, y), (x + draw(st.floats(0.1, 5.0)), y + draw(st.floats(0.1, 5.0))))
    if kind == "polygon":
        n = draw(st.integers(3, 7))
        return Polygon(tuple((draw(coord), draw(coord)) for _ in range(n)))
    if kind == "union":
        return Union((draw(regions(depth + 1)), draw(regions(depth + 1))))
    return Complement(draw(regions(depth + 1)))


@settings(max_examples=150, deadline=None)
@given(region=regions(), p=st.tuples(coord, coord), seed=st.integers(0, 2**16))
def test_no_point_nearer_than_the_boundary_distance_changes_membership(
    region: Region, p: tuple[float, float], seed: int
) -> None:
    """The law the stay margin relies on: every point strictly within ``boundary_distance``
    of ``p`` is in the region exactly when ``p`` is.  Breaks if a distance overestimates (a
    wrong segment projection, a missed edge, or a part of a union left out)."""
    pt = np.array([p])
    d = region.boundary_distance(pt)
    assert d is not None and d.shape == (1,) and d[0] >= 0.0
    assume(d[0] > 1e-6)  # on the boundary itself membership may fall either way
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * np.pi, 400)
    rad = d[0] * 0.999 * np.sqrt(rng.random(400))
    near = pt + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    assert (region.contains(near) == region.contains(pt)[0]).all()


@settings(max_examples=100, deadline=None)
@given(
    vertices=st.lists(st.tuples(coord, coord), min_size=3, max_size=7),
    p=st.tuples(coord, coord),
)
def test_a_polygons_distance_is_the_distance_to_its_nearest_edge(
    vertices: list[tuple[float, float]], p: tuple[float, float]
) -> None:
    """Against a brute force over 2000 points on each edge: the distance is exact, so the
    margin is not more cautious than it says.  Breaks if the projection is clipped wrongly
    (the distance to an edge's line instead of the segment)."""
    poly = Polygon(tuple(vertices))
    v = np.asarray(vertices)
    w = np.roll(v, -1, axis=0)
    t = np.linspace(0.0, 1.0, 2000)[:, None, None]
    pts = (v + t * (w - v)).reshape(-1, 2)
    brute = np.linalg.norm(pts - np.asarray(p), axis=1).min()
    got = poly.boundary_distance(np.array([p]))[0]
    seg = np.linalg.norm(w - v, axis=1).max() / 1999
    assert brute - seg <= got <= brute + 1e-9


def test_a_disc_and_a_box_measure_the_way_out_exactly() -> None:
    """Inside and outside, the nearest boundary point of a disc and of a box."""
    disc = Disc((0.0, 0.0), 2.0)
    np.testing.assert_allclose(
        disc.boundary_distance(np.array([[0.5, 0.0], [0.0, 5.0]])), [1.5, 3.0]
    )
    box = Box((0.0, 0.0), (4.0, 2.0))
    got = box.boundary_distance(np.array([[1.0, 1.5], [7.0, 6.0], [2.0, -1.0]]))
    np.testing.assert_allclose(got, [0.5, 5.0, 1.0])


@pytest.mark.parametrize("make", [melas, coprates])
def test_a_maps_clearance_is_its_regions_nearest_boundary(make) -> None:
    """The map measures all its discs and polygon edges at once; it must agree with the
    regions' own distances, and no label may change within it.  Breaks if the batched
    form drops a region or an edge."""
    env = make()
    rng = np.random.default_rng(3)
    s = rng.uniform([0.0, 0.0], env._hi, size=(500, 2))
    got = env.label_clearance(s)
    want = np.min([r.boundary_distance(s) for r, _ in env._region_cols], axis=0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    ang = rng.uniform(0, 2 * np.pi, 500)
    near = s + 0.999 * got[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    np.testing.assert_array_equal(env.labels_batch(near), env.labels_batch(s))


def test_the_rover_idles_in_target_2_only_clear_of_its_rim() -> None:
    """In the automaton state that loops on target 2 with every set marked, "stay" is taken
    0.8 km inside the rim (the margin is 0.69 km) and 0.5 km inside it the inward step
    chooses (the nets without it).  Breaks if the map's clearance is not what the rule
    reads, or the margin is ignored."""
    product = load_spec("specs/mars_exp1.ltl").product()
    rule = IdleRule.of(product, 300)
    assert rule is not None and rule.stay_margin == pytest.approx(0.6928, abs=1e-4)
    t2 = next(r.region for r in product.env.spec.regions if "target2" in r.labels)
    q = int(np.flatnonzero(rule.best_q)[0])
    c, r = np.asarray(t2.center), t2.radius
    s = c + np.array([[r - 0.8, 0.0], [r - 0.5, 0.0], [0.0, 0.0]])
    codes = rule.row_codes(s, np.full(3, q))
    assert rule.inward and codes.tolist() == [BEST, INWARD, BEST]
    plain = IdleRule(product, rule.idle, stay_margin=rule.stay_margin)
    assert plain.row_codes(s, np.full(3, q)).tolist() == [BEST, FITTED, BEST]


def test_an_absorbing_maps_edge_is_a_label_change_too() -> None:
    """With a boundary label, leaving the area changes the labels, so the clearance is at most
    the distance to the area's edge; without one the edge is no label change.  Breaks if the
    edge is left out (a rover idling by the edge of an absorbing map would walk out)."""
    from ltlsynth.envs.maps import Dynamics, MapEnv, MapSpec

    absorb = MapEnv(
        MapSpec(width=10.0, height=4.0, dynamics=Dynamics(boundary="absorb", boundary_label="out"))
    )
    clip = MapEnv(MapSpec(width=10.0, height=4.0))
    s = np.array([[5.0, 0.5], [9.0, 2.0], [-1.0, 2.0]])
    np.testing.assert_allclose(absorb.label_clearance(s), [0.5, 1.0, 1.0])
    assert np.isinf(clip.label_clearance(s)).all()  # no regions, no edge label
