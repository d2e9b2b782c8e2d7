"""Sound interval kernels and box labels of maps (``MapEnv.interval_kernel`` & co.).

The bounds are checked against the sampler itself (``step_batch``) with Clopper-Pearson
tolerances, against brute-force minima and maxima for the closed forms, and against
planted unsound variants (labels read at a box's centre, a kernel sampled at a few points)
that the same checks must reject.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.stats import beta

from ltlsynth.envs.base import IntervalEnv
from ltlsynth.envs.maps import Dynamics, MapEnv, MapSpec, NamedRegion
from ltlsynth.envs.mars import coprates, melas
from ltlsynth.envs.regions import (
    INSIDE,
    MIXED,
    OUTSIDE,
    Box,
    Complement,
    Disc,
    Intersection,
    Polygon,
    Region,
    Union,
)
from ltlsynth.errors import EnvError

#: Per comparison, the chance that a sound bound fails the Clopper-Pearson check.
ALPHA = 1e-7


def _cp(k: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided Clopper-Pearson interval of k successes in n, each end at ALPHA."""
    k = np.asarray(k, dtype=np.float64)
    lo = np.where(k > 0, beta.ppf(ALPHA, k, n - k + 1), 0.0)
    hi = np.where(k < n, beta.ppf(1 - ALPHA, k + 1, n - k), 1.0)
    return lo, hi


# ----------------------------------------------------------------- box semantics
def _member(p: np.ndarray, lo: np.ndarray, hi: np.ndarray, area: np.ndarray, how: str):
    """bool[N]: p[N, 2] in the box, read as closed, its interior, or half-open."""
    if how == "closed":
        return np.all((p >= lo) & (p <= hi), axis=1)
    if how == "interior":
        return np.all((p > lo) & (p < hi), axis=1)
    ca = ~((lo == area) & (hi > area))
    cb = (hi == area) | (lo == hi)
    ok_lo = (p > lo) | (ca & (p == lo))
    ok_hi = (p < hi) | (cb & (p == hi))
    return np.all(ok_lo & ok_hi, axis=1)


def _source_points(lo, hi, area, half_open: bool, rng, k: int = 6) -> np.ndarray:
    """The box's corners, edge midpoints, centre and k random points (the half-open box's
    own points only)."""
    xs = [lo[0], 0.5 * (lo[0] + hi[0]), hi[0]]
    ys = [lo[1], 0.5 * (lo[1] + hi[1]), hi[1]]
    pts = np.array([[x, y] for x in xs for y in ys] + rng.uniform(lo, hi, size=(k, 2)).tolist())
    if half_open:
        pts = pts[_member(pts, lo, hi, area, "half")]
    return pts


def violations(
    env,
    lo,
    hi,
    action,
    ptr,
    cl,
    ch,
    bounds,
    *,
    half_open,
    rng,
    draws=3000,
    points=6,
    restrict_area=True,
):
    """Every (source point, cell) where the sampler's frequency contradicts the bounds."""
    low, up, rest_low, rest_up = bounds
    area = np.array([env.spec.width, env.spec.height])
    out = []
    for m in range(len(lo)):
        pts = _source_points(lo[m], hi[m], area, half_open, rng, points)
        if restrict_area and env.spec.dynamics.boundary != "absorb":
            pts = pts[np.all((pts >= 0) & (pts <= area), axis=1)]
        cells = range(ptr[m], ptr[m + 1])
        for s in pts:
            sp = env.step_batch(np.tile(s, (draws, 1)), np.full(draws, action), rng)
            if half_open:
                ins = np.array([_member(sp, cl[e], ch[e], area, "half") for e in cells])
                k_lo = k_up = ins.sum(axis=1)
                k_out_closed = k_out_open = draws - ins.any(axis=0).sum() if len(ins) else draws
            else:
                closed = np.array([_member(sp, cl[e], ch[e], area, "closed") for e in cells])
                inner = np.array([_member(sp, cl[e], ch[e], area, "interior") for e in cells])
                k_up, k_lo = closed.sum(axis=1), inner.sum(axis=1)
                k_out_closed = draws - (closed.any(axis=0).sum() if len(cells) else 0)
                k_out_open = draws - (inner.any(axis=0).sum() if len(cells) else 0)
            cells_lo_hi = _cp(k_lo, draws)[1]
            cells_up_lo = _cp(k_up, draws)[0]
            for i, e in enumerate(cells):
                if low[e] > cells_lo_hi[i]:
                    out.append(("low", m, tuple(s), e, low[e], k_lo[i] / draws))
                if up[e] < cells_up_lo[i]:
                    out.append(("up", m, tuple(s), e, up[e], k_up[i] / draws))
            if rest_low[m] > _cp(k_out_closed, draws)[1]:
                out.append(("rest_low", m, tuple(s), rest_low[m], k_out_closed / draws))
            if rest_up[m] < _cp(k_out_open, draws)[0]:
                out.append(("rest_up", m, tuple(s), rest_up[m], k_out_open / draws))
    return out


def _grid_cells(slo, shi, area, rng, splits=3, margin=0.3):
    """A partition of a box around [slo, shi] into a grid of cells whose lines include the
    area's edges where they pass through it."""
    lines = []
    for i in range(2):
        a, b = slo[i] - rng.uniform(0, margin), shi[i] + rng.uniform(0, margin)
        inner = np.sort(rng.uniform(a, b, size=int(rng.integers(0, splits + 1))))
        edges = [v for v in (0.0, float(area[i])) if a < v < b]
        lines.append(np.unique(np.concatenate([[a], inner, edges, [b]])))
    cl, ch = [], []
    for x0, x1 in zip(lines[0][:-1], lines[0][1:], strict=True):
        for y0, y1 in zip(lines[1][:-1], lines[1][1:], strict=True):
            cl.append([x0, y0])
            ch.append([x1, y1])
    return np.array(cl), np.array(ch)


def _cells_for(env, lo, hi, action, rng, **kw):
    slo, shi = env.successor_box(lo, hi, action)
    area = np.array([env.spec.width, env.spec.height])
    cls, chs, ptr = [], [], [0]
    for m in range(len(lo)):
        cl, ch = _grid_cells(slo[m], shi[m], area, rng, **kw)
        cls.append(cl)
        chs.append(ch)
        ptr.append(ptr[-1] + len(cl))
    return np.array(ptr), np.concatenate(cls), np.concatenate(chs)


def _laws(bounds, ptr):
    low, up, rest_low, rest_up = bounds
    assert np.all(low >= 0) and np.all(up <= 1) and np.all(low <= up)
    assert np.all(rest_low >= 0) and np.all(rest_up <= 1) and np.all(rest_low <= rest_up)
    owner = np.repeat(np.arange(len(ptr) - 1), np.diff(ptr))
    m = len(ptr) - 1
    assert np.all(np.bincount(owner, low, minlength=m) + rest_low <= 1 + 1e-12)
    assert np.all(np.bincount(owner, up, minlength=m) + rest_up >= 1 - 1e-12)


# ----------------------------------------------------------------- random maps
def _dynamics(draw) -> Dynamics:
    step = draw(st.sampled_from(["uniform", "fixed", "normal"]))
    noise = draw(st.sampled_from(["none", "angular", "gaussian"]))
    kw: dict = {"step": step, "noise": noise}
    if step == "uniform":
        kw["step_max"] = draw(st.sampled_from([0.4, 1.0, 2.0]))
    elif step == "fixed":
        kw["step_length"] = draw(st.sampled_from([0.0, 0.5, 1.0, 1.5]))
    else:
        kw["step_length"] = draw(st.sampled_from([0.3, 1.0]))
        kw["step_sigma"] = draw(st.sampled_from([0.0, 0.3, 0.8]))
        kw["step_max"] = kw["step_length"] * draw(st.sampled_from([1.0, 1.5, 3.0]))
    if noise != "none":
        kw["noise_sigma"] = draw(st.sampled_from([0.0, 0.05, 0.4]))
    angle = draw(st.floats(0, 2 * math.pi))
    kw["actions"] = (
        ("left", (-1.0, 0.0)),
        ("up", (0.0, 1.0)),
        ("odd", (math.cos(angle), math.sin(angle))),
        ("stay", (0.0, 0.0)),
    )
    kw["stay_radius"] = draw(st.sampled_from([0.0, 0.02, 0.3]))
    kw["boundary"] = draw(st.sampled_from(["clip", "reflect", "absorb"]))
    if kw["boundary"] == "absorb":
        kw["boundary_label"] = "out"
    return Dynamics(**kw)


@st.composite
def kernel_cases(draw):
    dyn = _dynamics(draw)
    w = draw(st.sampled_from([1.5, 3.0, 6.0]))
    h = draw(st.sampled_from([1.0, 3.0, 6.0]))
    spec = MapSpec(width=w, height=h, dynamics=dyn, start_point=(0.0, 0.0))
    env = MapEnv(spec)
    action = draw(st.integers(0, len(dyn.actions) - 1))
    seed = draw(st.integers(0, 2**31 - 1))
    half_open = draw(st.booleans())
    return env, action, seed, half_open


def _source_boxes(env, rng, n=2, outside=False):
    area = np.array([env.spec.width, env.spec.height])
    lo = np.empty((n, 2))
    hi = np.empty((n, 2))
    for m in range(n):
        kind = rng.integers(4)
        width = rng.choice([0.0, 0.05, 0.3]) * np.ones(2) * rng.uniform(0.5, 1.5, 2)
        if kind == 0:  # touching the lower edges
            lo[m] = 0.0
        elif kind == 1:  # touching the upper edges
            lo[m] = area - width
        else:
            lo[m] = rng.uniform(0, area - width)
        if outside and kind == 3:
            lo[m] = rng.uniform(-0.4, area + 0.1)
        hi[m] = lo[m] + width
    return lo, hi


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kernel_cases())
def test_bounds_hold_for_the_sampler_on_random_maps(case):
    """For every dynamics option, the sampler's frequency of every cell (and of the rest)
    lies in [low, up] from every sampled source point, corners and edges included.  Would
    catch: a wrong closed form, a missed clip atom on the area's edge, a wrong boundary
    preimage, a missed reflect image, noise bounds that are not bounds."""
    env, action, seed, half_open = case
    rng = np.random.default_rng(seed)
    absorb = env.spec.dynamics.boundary == "absorb"
    lo, hi = _source_boxes(env, rng, outside=absorb)
    u = np.abs(env._unit[action])
    if np.any((u > 0) & (u < 1e-9)):  # float rounding decides such moves: refused
        with pytest.raises(EnvError, match="not bounded soundly"):
            env.interval_kernel(lo, hi, action, np.array([0, 0, 0]), lo[:0], hi[:0])
        return
    ptr, cl, ch = _cells_for(env, lo, hi, action, rng)
    bounds = env.interval_kernel(lo, hi, action, ptr, cl, ch, half_open=half_open)
    _laws(bounds, ptr)
    bad = violations(
        env, lo, hi, action, ptr, cl, ch, bounds, half_open=half_open, rng=rng, draws=2000, points=4
    )
    assert not bad, (env.spec.dynamics, lo, hi, bad[:3])


@settings(max_examples=60, deadline=None)
@given(kernel_cases())
def test_successor_box_holds_every_draw(case):
    """Every successor drawn from a box's corners and random points lies in the successor
    box (Gaussian noise: its 6-sigma tail is allowed one stray draw).  Would catch: a box
    that misses the clip or reflect image, the angular arc, or absorbing states."""
    env, action, seed, _ = case
    if np.any((np.abs(env._unit[action]) > 0) & (np.abs(env._unit[action]) < 1e-9)):
        return  # refused by the kernels (float rounding), see the test above
    rng = np.random.default_rng(seed)
    lo, hi = _source_boxes(env, rng, n=3, outside=env.spec.dynamics.boundary == "absorb")
    slo, shi = env.successor_box(lo, hi, action)
    stray = 0
    area = np.array([env.spec.width, env.spec.height])
    for m in range(len(lo)):
        pts = _source_points(lo[m], hi[m], area, False, rng)
        s = np.repeat(pts, 500, axis=0)
        sp = env.step_batch(s, np.full(len(s), action), rng)
        stray += int((~np.all((sp >= slo[m] - 1e-12) & (sp <= shi[m] + 1e-12), axis=1)).sum())
    gaussian = env.spec.dynamics.noise == "gaussian" and env.spec.dynamics.noise_sigma > 0
    assert stray <= (1 if gaussian else 0)


# ----------------------------------------------------------------- the Mars dynamics
MARS = [melas, coprates]
_LS = (np.arange(4000) + 0.5) / 4000  # midpoints of the unit step-length interval


def _brute(env: MapEnv, s: np.ndarray, action: int, cl, ch) -> tuple[np.ndarray, np.ndarray]:
    """P(s' in closed cell), P(s' in its interior) by quadrature (lengths or disc points),
    independent of the closed forms."""
    dy = env.spec.dynamics
    area = np.array([env.spec.width, env.spec.height])
    if env._is_stay[action]:
        r = dy.stay_radius
        g = (np.arange(120) + 0.5) / 120 * 2 - 1
        gx, gy = np.meshgrid(g, g)
        keep = gx**2 + gy**2 <= 1
        d = np.stack([gx[keep], gy[keep]], axis=1) * r
    else:
        d = _LS[:, None] * dy.step_max * env._unit[action]
    p = np.clip(s[:, None, :] + d[None], 0.0, area)  # [S, K, 2]
    closed = np.all((p >= cl) & (p <= ch), axis=2).mean(axis=1)
    inner = np.all((p > cl) & (p < ch), axis=2).mean(axis=1)
    return closed, inner


@pytest.mark.parametrize("make", [melas])  # coprates has the same dynamics
def test_mars_closed_forms_are_tight_against_brute_force(make):
    """On the Mars maps' dynamics (axis-aligned uniform moves, the stay disc, clip), low is
    the minimum and up the maximum over the source box of the probability, to quadrature
    accuracy, at the map's interior and at its edges.  Would catch: a missed breakpoint,
    a wrong corner of the disc's extremes, a bound that is sound only by being loose."""
    env = make()
    rng = np.random.default_rng(7)
    area = np.array([env.spec.width, env.spec.height])
    worst = 0.0
    for trial in range(20):
        action = trial % env.num_actions
        stay = bool(env._is_stay[action])
        where = [np.array([200.0, 150.0]), np.array([0.0, 3.0]), area - 0.7][trial % 3]
        size = rng.uniform(0.001, 0.05, 2) if stay else rng.uniform(0.02, 0.8, 2)
        lo = np.minimum(where + rng.uniform(0, 0.1, 2) * (trial % 3 != 1), area - size)[None]
        hi = lo + size
        slo, shi = env.successor_box(lo, hi, action)
        span = shi[0] - slo[0]
        c0 = slo[0] + rng.uniform(-0.1, 0.9, 2) * span
        c1 = c0 + rng.uniform(0.2, 1.2, 2) * np.maximum(span, 0.01)
        c0, c1 = np.maximum(c0, 0.0), np.minimum(c1, area)
        if np.any(c1 <= c0):
            continue
        low, up, _, _ = env.interval_kernel(lo, hi, action, np.array([0, 1]), c0[None], c1[None])
        # dense along the move (the probability varies there), every corner and edge
        gx = np.linspace(0, 1, 17 if stay else 65)
        gy = np.linspace(0, 1, 17 if stay else 5)
        if not stay and env._unit[action][1] != 0:
            gx, gy = gy, gx
        pts = lo[0] + np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2) * (hi[0] - lo[0])
        closed, inner = _brute(env, pts, action, c0, c1)
        tol = 1e-2 if stay else 1e-3  # the quadrature's error
        assert up[0] >= closed.max() - tol and low[0] <= inner.min() + tol  # sound
        worst = max(worst, up[0] - closed.max(), inner.min() - low[0])
        # tight: to the quadrature and the grid spacing (slope <= 1/2 per km, 1/80 km)
        assert up[0] <= closed.max() + 0.015 and low[0] >= inner.min() - 0.015, (action, lo, hi)
    assert worst < 0.015


@pytest.mark.parametrize("make", MARS)
def test_mars_bounds_hold_for_the_sampler_half_open_and_closed(make):
    """The Mars kernels against step_batch on a 0.5-km grid around boxes in open ground,
    at the map's corners and edges, in both box semantics.  Would catch: wrong clip atoms,
    wrong half-open flags at the area's upper edges."""
    env = make()
    rng = np.random.default_rng(3)
    area = np.array([env.spec.width, env.spec.height])
    lo = np.array([[200.0, 150.0], [0.0, 10.0], [area[0] - 0.5, 100.0], area - 0.5, [50.25, 0.0]])
    hi = lo + 0.5
    for action in range(env.num_actions):
        slo, shi = env.successor_box(lo, hi, action)
        cls, chs, ptr = [], [], [0]
        for m in range(len(lo)):
            xs = np.arange(math.floor(slo[m, 0] * 2) / 2, shi[m, 0], 0.5)
            ys = np.arange(math.floor(slo[m, 1] * 2) / 2, shi[m, 1], 0.5)
            for x in xs:
                for y in ys:
                    cls.append([x, y])
                    chs.append(np.minimum([x + 0.5, y + 0.5], area))
            ptr.append(len(cls))
        ptr_a, cl, ch = np.array(ptr), np.array(cls), np.array(chs)
        for half_open in (False, True):
            b = env.interval_kernel(lo, hi, action, ptr_a, cl, ch, half_open=half_open)
            _laws(b, ptr_a)
            assert not violations(
                env,
                lo,
                hi,
                action,
                ptr_a,
                cl,
                ch,
                b,
                half_open=half_open,
                rng=rng,
                draws=3000,
                points=3,
            )
            if half_open:  # the grid partitions the area: the rest is empty
                assert np.allclose(b[2], 0.0)


def test_half_open_keeps_a_row_for_horizontal_moves():
    """With half-open boxes a horizontal move from a row of cells stays in that row with
    certainty (nothing can leave the row's cells, and the per-cell bounds are exact); with
    closed boxes the source's top edge moves along the next row's edge, so low is 0.  Would
    catch: half-open flags that are not applied to the fixed coordinate."""
    env = melas()
    lo, hi = np.array([[200.0, 150.0]]), np.array([[200.5, 150.5]])
    cl = np.array([[x, 150.0] for x in np.arange(198.0, 203.0, 0.5)])
    ch = cl + 0.5
    ptr = np.array([0, len(cl)])
    low, up, rl, _ = env.interval_kernel(lo, hi, 1, ptr, cl, ch, half_open=True)
    assert rl[0] == 0.0 and up.sum() >= 1.0
    # right move from [200, 200.5): the cell [200, 200.5) gets (0.5 - x)/2 at most 0.25
    assert up[cl[:, 0] == 200.0][0] == pytest.approx(0.25)
    assert low[cl[:, 0] == 200.5][0] == pytest.approx(0.25)
    low_c = env.interval_kernel(lo, hi, 1, ptr, cl, ch)[0]
    assert np.all(low_c == 0.0)


def test_stay_disc_in_its_cell_is_at_least_a_quarter():
    """The stay disc from any point of a cell stays in it with probability at least 1/4
    (a corner, exactly) and reaches a neighbour with at most 1/2 (an edge's midpoint)."""
    env = melas()
    lo, hi = np.array([[200.0, 150.0]]), np.array([[200.5, 150.5]])
    cl = np.array([[200.0, 150.0], [200.5, 150.0], [200.5, 150.5]])
    ch = cl + 0.5
    low, up, _, _ = env.interval_kernel(lo, hi, 4, np.array([0, 3]), cl, ch, half_open=True)
    assert low[0] == pytest.approx(0.25) and up[0] == pytest.approx(1.0)
    assert low[1] == 0.0 and up[1] == pytest.approx(0.5)
    assert up[2] == pytest.approx(0.25)


# ----------------------------------------------------------------- planted bugs
def _sampled_kernel(points):
    """A planted unsound kernel: frequencies from a few source points (``points(lo, hi)``)."""

    def kernel(env, lo, hi, action, ptr, cl, ch, half_open=False):
        rng = np.random.default_rng(0)
        low = np.empty(len(cl))
        up = np.empty(len(cl))
        for m in range(len(lo)):
            s = points(lo[m], hi[m])
            sp = env.step_batch(np.repeat(s, 400, axis=0), np.full(400 * len(s), action), rng)
            for e in range(ptr[m], ptr[m + 1]):
                f = _member(sp, cl[e], ch[e], None, "closed").mean()
                low[e] = up[e] = f
        owner = np.repeat(np.arange(len(lo)), np.diff(ptr))
        rest = np.clip(1 - np.bincount(owner, low, minlength=len(lo)), 0, 1)
        return low, up, rest, rest

    return kernel


@pytest.mark.parametrize(
    "points",
    [
        lambda lo, hi: (0.5 * (lo + hi))[None],
        lambda lo, hi: np.array([lo, hi, [lo[0], hi[1]], [hi[0], lo[1]]]),
    ],
    ids=["centre", "corners"],
)
def test_a_sampled_kernel_is_caught(points):
    """A kernel estimated at the box's centre or at its corners (the unsound abstraction
    this replaces) fails the very check that the sound kernel passes."""
    env = melas()
    rng = np.random.default_rng(5)
    lo = np.array([[200.0, 150.0], [0.0, 40.0]])
    hi = lo + 0.5
    caught = 0
    for action in range(env.num_actions):
        ptr, cl, ch = _cells_for(env, lo, hi, action, rng)
        sound = env.interval_kernel(lo, hi, action, ptr, cl, ch)
        assert not violations(
            env, lo, hi, action, ptr, cl, ch, sound, half_open=False, rng=rng, draws=2000
        )
        bad = _sampled_kernel(points)(env, lo, hi, action, ptr, cl, ch)
        caught += bool(
            violations(env, lo, hi, action, ptr, cl, ch, bad, half_open=False, rng=rng, draws=2000)
        )
    assert caught >= 3


# ----------------------------------------------------------------- labels
def label_violations(env, lo, hi, must, may, rng, k=15):
    """Boxes where a sampled point contradicts (must, may)."""
    out = []
    g = np.linspace(0, 1, k)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    for m in range(len(lo)):
        pts = lo[m] + np.concatenate([grid, rng.random((200, 2))]) * (hi[m] - lo[m])
        lab = env.labels_batch(pts)
        if np.any(lab.any(axis=0) & ~may[m]):
            out.append(("may", m))
        if np.any(must[m] & ~lab.all(axis=0)):
            out.append(("must", m))
    return out


def _regions(draw, depth=0) -> Region:
    kinds = ["disc", "box", "polygon"]
    if depth < 2:
        kinds += ["union", "intersection", "complement"]
    kind = draw(st.sampled_from(kinds))
    c = st.floats(0.0, 6.0).map(lambda v: round(v, 3))
    if kind == "disc":
        return Disc((draw(c), draw(c)), draw(st.floats(0.0, 3.0)))
    if kind == "box":
        x, y = draw(c), draw(c)
        return Box((x, y), (x + draw(st.floats(0, 3)), y + draw(st.floats(0, 3))))
    if kind == "polygon":
        n = draw(st.integers(3, 7))
        verts = tuple((draw(c), draw(c)) for _ in range(n))
        return Polygon(verts, draw(st.sampled_from(["evenodd", "nonzero"])))
    if kind == "complement":
        return Complement(_regions(draw, depth + 1))
    parts = tuple(_regions(draw, depth + 1) for _ in range(draw(st.integers(1, 3))))
    return Union(parts) if kind == "union" else Intersection(parts)


@st.composite
def labelled_maps(draw):
    regions = tuple(
        NamedRegion(f"r{i}", _regions(draw), (draw(st.sampled_from(["a", "b", "c"])),))
        for i in range(draw(st.integers(1, 4)))
    )
    absorb = draw(st.booleans())
    dyn = Dynamics(boundary="absorb", boundary_label="out") if absorb else Dynamics()
    return MapEnv(MapSpec(width=6.0, height=6.0, regions=regions, dynamics=dyn))


@settings(max_examples=80, deadline=None)
@given(labelled_maps(), st.integers(0, 2**31 - 1))
def test_box_labels_agree_with_dense_sampling(env, seed):
    """A label seen at a sampled point of a box is possible there (may); a label the box
    must carry holds at every sampled point, for random regions of every type (nested
    unions, intersections, complements, self-intersecting polygons) and the boundary label.
    Would catch: wrong Kleene logic, a polygon test that misses an edge, a wrong disc test."""
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-1, 7, size=(30, 2))
    hi = lo + rng.choice([0.0, 0.05, 0.5, 2.0], size=(30, 1)) * rng.uniform(0.2, 1, (30, 2))
    must, may = env.box_labels(lo, hi)
    assert not np.any(must & ~may)
    assert not label_violations(env, lo, hi, must, may, rng)


def test_box_labels_decide_boxes_away_from_boundaries():
    """Boxes well inside or outside the Mars regions get definite labels (the check's
    labels are not needlessly mixed): must == may away from every boundary."""
    env = melas()
    rng = np.random.default_rng(0)
    lo = rng.uniform([150, 100], [300, 200], size=(500, 2))
    hi = lo + 0.25
    must, may = env.box_labels(lo, hi)
    clear = env.label_clearance(0.5 * (lo + hi)) > 0.25
    assert clear.sum() > 400
    assert np.array_equal(must[clear], may[clear])
    assert np.array_equal(must[clear], env.labels_batch(0.5 * (lo + hi))[clear])


def test_labels_read_at_the_centre_are_caught(monkeypatch):
    """A planted box_labels that reads the labels at the box's centre (the unsound
    abstraction's rule) fails the dense-sampling check on boxes across a region's rim."""
    env = melas()
    rng = np.random.default_rng(1)
    c = np.array([214.0, 158.0])
    ang = rng.uniform(0, 2 * math.pi, 40)
    mid = c + 9.56 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    lo, hi = mid - 0.3, mid + 0.3
    must, may = env.box_labels(lo, hi)
    assert not label_violations(env, lo, hi, must, may, rng)

    def at_centre(lo, hi):
        lab = env.labels_batch(0.5 * (lo + hi))
        return lab, lab

    monkeypatch.setattr(env, "box_labels", at_centre)
    assert label_violations(env, lo, hi, *env.box_labels(lo, hi), rng)


# ----------------------------------------------------------------- region membership
@settings(max_examples=150, deadline=None)
@given(st.data())
def test_box_membership_is_sound_for_every_region(data):
    """INSIDE: every sampled point of the box is in the region; OUTSIDE: none is.  For every
    region type and nesting."""
    region = _regions(data.draw)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31 - 1)))
    lo = rng.uniform(-1, 7, size=(40, 2))
    hi = lo + rng.choice([0.0, 0.1, 1.0, 3.0], size=(40, 1)) * rng.uniform(0.2, 1, (40, 2))
    mem = region.box_membership(lo, hi)
    assert set(np.unique(mem).tolist()) <= {INSIDE, MIXED, OUTSIDE}
    g = np.linspace(0, 1, 12)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    for m in range(len(lo)):
        inside = region.contains(lo[m] + grid * (hi[m] - lo[m]))
        if mem[m] == INSIDE:
            assert inside.all()
        if mem[m] == OUTSIDE:
            assert not inside.any()


@settings(max_examples=100, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.01, 3), st.floats(0, 2), st.floats(0, 2))
def test_disc_and_box_membership_are_exact(x, y, w, bw, bh):
    """A disc or box calls a box MIXED only when it holds points inside and outside (the
    nearest and the farthest point, off the float margin)."""
    lo, hi = np.array([[x, y]]), np.array([[x + bw, y + bh]])
    d = Disc((0.0, 0.0), w)
    if d.box_membership(lo, hi)[0] == MIXED:
        near = np.clip([0.0, 0.0], lo[0], hi[0])
        far = np.where(np.abs(lo[0]) > np.abs(hi[0]), lo[0], hi[0])
        margin = 1e-6
        if abs(np.linalg.norm(near) - w) > margin and abs(np.linalg.norm(far) - w) > margin:
            assert d.contains(near[None])[0] and not d.contains(far[None])[0]
    b = Box((0.0, 0.0), (w, w))
    if b.box_membership(lo, hi)[0] == MIXED:
        assert np.all(hi[0] >= -1e-6) and np.all(lo[0] <= w + 1e-6)
        assert np.any(lo[0] < 1e-6) or np.any(hi[0] > w - 1e-6)


# ----------------------------------------------------------------- inputs and protocol
def test_map_env_is_an_interval_env_and_checks_its_inputs():
    """MapEnv satisfies the IntervalEnv protocol; malformed boxes, pointers and actions are
    EnvErrors, never tracebacks from numpy."""
    env = melas()
    assert isinstance(env, IntervalEnv)
    lo, hi = np.zeros((1, 2)), np.ones((1, 2))
    with pytest.raises(EnvError):
        env.interval_kernel(hi, lo, 0, np.array([0, 1]), lo, hi)
    with pytest.raises(EnvError):
        env.interval_kernel(lo, hi, 0, np.array([0, 2]), lo, hi)
    with pytest.raises(EnvError):
        env.interval_kernel(lo, hi, 9, np.array([0, 1]), lo, hi)
    with pytest.raises(EnvError):
        env.successor_box(np.zeros((1, 3)), np.ones((1, 3)), 0)
    with pytest.raises(EnvError):
        env.box_labels(lo, np.full((1, 2), np.nan))
    tilted = replace(
        env.spec.dynamics, actions=(("east", (1.0, 1e-12)), *env.spec.dynamics.actions[1:])
    )
    with pytest.raises(EnvError, match="not bounded soundly"):
        MapEnv(replace(env.spec, dynamics=tilted)).interval_kernel(lo, hi, 0, [0, 1], lo, hi)


def test_absorb_boundary_label_on_boxes():
    """With absorb, a box beyond the area must carry the boundary label, one across the edge
    may, one inside may not."""
    spec = replace(melas().spec, dynamics=Dynamics(boundary="absorb", boundary_label="out"))
    env = MapEnv(spec)
    col = env.label_names.index("out")
    lo = np.array([[-2.0, 10.0], [-0.5, 10.0], [5.0, 10.0]])
    must, may = env.box_labels(lo, lo + 1.0)
    assert must[:, col].tolist() == [True, False, False]
    assert may[:, col].tolist() == [True, True, False]
