"""Labelled regions of a continuous state space: immutable shapes with vectorised membership.

A region is a closed (disc, box) or even-odd/nonzero (polygon) subset of R^n; composites
(union, intersection, complement) combine them.  ``contains(points[N, n]) -> bool[N]`` is
numpy-vectorised; a polygon first tests its bounding box so that the crossing test runs only
on the points that can be inside.  Every region converts to and from a plain dict (the TOML
form of :mod:`ltlsynth.envs.maps`).

``box_membership(lo[M, n], hi[M, n]) -> int8[M]`` is three-valued over closed boxes:
:data:`INSIDE` (every point of the box is in the region), :data:`OUTSIDE` (no point is) or
:data:`MIXED` (either, or not decided); exact for discs and boxes, conservative for polygons,
Kleene logic (max, min, negation) for the combinators.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ltlsynth.errors import MapError

__all__ = [
    "INSIDE",
    "MIXED",
    "OUTSIDE",
    "SHAPES",
    "Box",
    "Complement",
    "Disc",
    "Intersection",
    "Polygon",
    "Region",
    "Union",
    "distance_to_edges",
    "edge_table",
    "region_from_dict",
]

#: The shape names of the dict/TOML form, in the order error messages list them.
SHAPES = ("disc", "box", "polygon", "union", "intersection", "complement")

#: Samples used for the Monte Carlo estimate of a composite region's area.
_AREA_SAMPLES = 200_000
#: Three-valued box membership (Kleene: a union is the max, an intersection the min, a
#: complement the negation).
INSIDE, MIXED, OUTSIDE = 1, 0, -1
#: Relative margin of the box tests: a box within this distance of a region's boundary is
#: MIXED, so the float membership tests of ``contains`` cannot disagree with a decided box.
_BOX_EPS = 1e-9
#: Polygon._inside works on at most about this many (edge, point) pairs at a time.
_INSIDE_CHUNK = 1 << 16


def edge_table(vertices: np.ndarray) -> tuple[np.ndarray, ...]:
    """The edges of the closed polygon through ``vertices`` ``[E, 2]``, as ``[E, 1]`` columns:
    start x, start y, direction x, direction y, squared length (1 for a zero-length edge,
    whose direction is 0).  Tables of several polygons concatenate column by column."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    d = np.roll(v, -1, axis=0) - v
    length2 = (d * d).sum(axis=1)
    cols = (v[:, 0], v[:, 1], d[:, 0], d[:, 1], np.where(length2 > 0, length2, 1.0))
    return tuple(c[:, None] for c in cols)


def distance_to_edges(x: np.ndarray, y: np.ndarray, edges: tuple[np.ndarray, ...]) -> np.ndarray:
    """``float[N]``: each point's distance to the nearest edge of :func:`edge_table`'s ``edges``
    (``[edges, points]`` arrays, in chunks of points)."""
    ax, ay, dx, dy, length2 = edges
    out = np.empty(len(x))
    step = max(1, _INSIDE_CHUNK // max(1, len(ax)))
    for i in range(0, len(x), step):
        px, py = x[i : i + step], y[i : i + step]
        t = np.clip(((px - ax) * dx + (py - ay) * dy) / length2, 0.0, 1.0)
        ex, ey = px - (ax + t * dx), py - (ay + t * dy)
        out[i : i + step] = np.sqrt((ex * ex + ey * ey).min(axis=0))
    return out


def _boxes(lo: np.ndarray, hi: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(lo, dtype=np.float64)
    b = np.asarray(hi, dtype=np.float64)
    a = a.reshape(-1, dim) if a.ndim == 1 else a
    b = b.reshape(-1, dim) if b.ndim == 1 else b
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != dim:
        raise ValueError(f"expected boxes of shape (M, {dim}), got {a.shape} and {b.shape}")
    return a, b


def _eps(a: np.ndarray, b: np.ndarray, scale: float) -> np.ndarray:
    """``float[M]``: the absolute margin of a box test at boxes and a region of this size."""
    big = np.maximum(np.abs(a).max(axis=1), np.abs(b).max(axis=1))
    return _BOX_EPS * (1.0 + big + scale)


def _columns(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = _points(points, 2)
    return np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])


def _points(points: np.ndarray, dim: int) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1:
        p = p.reshape(-1, dim) if dim > 1 else p.reshape(-1, 1)
    if p.ndim != 2 or p.shape[1] != dim:
        raise ValueError(f"expected points of shape (N, {dim}), got {p.shape}")
    return p


class Region(ABC):
    """A subset of R^n with vectorised membership."""

    @property
    @abstractmethod
    def dim(self) -> int:
        """The dimension n of the space the region lives in."""

    @abstractmethod
    def contains(self, points: np.ndarray) -> np.ndarray:
        """Return ``bool[N]``: which of ``points`` (shape ``(N, dim)``) lie in the region."""

    def contains_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Return ``bool[N]`` for the 2-D points ``(x[i], y[i])`` (contiguous float arrays).

        The fast path of :meth:`contains` for 2-D regions: column arrays avoid strided
        access and reductions over the short axis.
        """
        return self.contains(np.stack([x, y], axis=1))

    @abstractmethod
    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(lo, hi)``, each of shape ``(dim,)``; infinite for unbounded regions."""

    def boundary_distance(self, points: np.ndarray) -> np.ndarray | None:
        """``float[N]``: a lower bound on each point's distance to the region's boundary, so
        every point nearer than it has the same membership; None when the region cannot
        say (a subclass that does not implement it).

        Exact for discs, boxes and polygons; for a union, an intersection or a complement
        the nearest boundary among the parts (the combined boundary lies in theirs).
        """
        return None

    def box_membership(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Classify the closed boxes ``[lo[m], hi[m]]`` (``[M, dim]`` each) as ``int8[M]``.

        :data:`INSIDE`: every point of box m is in the region (``contains`` is True there);
        :data:`OUTSIDE`: no point is; :data:`MIXED`: some may be and some not.  A decided
        answer is a guarantee; MIXED may also mean "not decided" (this default says it for
        every box, which is sound for any region).
        """
        a, _ = _boxes(lo, hi, self.dim)
        return np.full(len(a), MIXED, dtype=np.int8)

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """Return the plain-dict (TOML) form; :func:`region_from_dict` inverts it."""

    def area(self) -> float:
        """Return the n-dimensional volume (exact for primitives, Monte Carlo for composites).

        The estimate samples a fixed number of points uniformly in the bounding box with a
        fixed seed, so it is deterministic; its relative error is about 1/sqrt(200000)
        of the box's volume.  An unbounded region has area ``inf``.
        """
        lo, hi = self.bounding_box()
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return math.inf
        box_volume = float(np.prod(np.maximum(hi - lo, 0.0)))
        if box_volume == 0.0:
            return 0.0
        rng = np.random.default_rng(0)
        pts = rng.uniform(lo, hi, size=(_AREA_SAMPLES, self.dim))
        return box_volume * float(self.contains(pts).mean())

    def __or__(self, other: Region) -> Union:
        return Union((self, other))

    def __and__(self, other: Region) -> Intersection:
        return Intersection((self, other))

    def __invert__(self) -> Complement:
        return Complement(self)


def _floats(values: Sequence[float], what: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be finite numbers, got {list(values)}")
    return out


@dataclass(frozen=True)
class Disc(Region):
    """The closed ball ``|x - center| <= radius`` (a disc in 2-D, an interval in 1-D)."""

    center: tuple[float, ...]
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _floats(self.center, "center"))
        object.__setattr__(self, "radius", float(self.radius))
        if not self.center:
            raise ValueError("center must have at least one coordinate")
        if not (math.isfinite(self.radius) and self.radius >= 0):
            raise ValueError(f"radius must be a finite number >= 0, got {self.radius}")

    @property
    def dim(self) -> int:
        return len(self.center)

    def contains(self, points: np.ndarray) -> np.ndarray:
        if self.dim == 2:
            return self.contains_xy(*_columns(points))
        p = _points(points, self.dim)
        d = p - np.asarray(self.center)
        return np.einsum("ij,ij->i", d, d) <= self.radius * self.radius

    def contains_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.dim != 2:
            return super().contains_xy(x, y)
        dx = x - self.center[0]
        dy = y - self.center[1]
        dx *= dx
        dy *= dy
        dx += dy
        return dx <= self.radius * self.radius

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(self.center)
        return c - self.radius, c + self.radius

    def boundary_distance(self, points: np.ndarray) -> np.ndarray:
        p = _points(points, self.dim)
        return np.abs(np.linalg.norm(p - np.asarray(self.center), axis=1) - self.radius)

    def box_membership(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Exact: the nearest point of the box against the radius (OUTSIDE) and its farthest
        corner (INSIDE), up to the float margin."""
        a, b = _boxes(lo, hi, self.dim)
        c = np.asarray(self.center)
        near = np.linalg.norm(np.clip(c, a, b) - c, axis=1)
        far = np.linalg.norm(np.maximum(np.abs(a - c), np.abs(b - c)), axis=1)
        eps = _eps(a, b, float(np.abs(c).max()) + self.radius)
        out = np.full(len(a), MIXED, dtype=np.int8)
        out[far <= self.radius - eps] = INSIDE
        out[near > self.radius + eps] = OUTSIDE
        return out

    def area(self) -> float:
        n = self.dim
        return math.pi ** (n / 2) / math.gamma(n / 2 + 1) * self.radius**n

    def to_dict(self) -> dict[str, Any]:
        return {"shape": "disc", "center": list(self.center), "radius": self.radius}


@dataclass(frozen=True)
class Box(Region):
    """The closed axis-aligned box ``lo <= x <= hi`` (componentwise)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", _floats(self.lo, "min"))
        object.__setattr__(self, "hi", _floats(self.hi, "max"))
        if len(self.lo) != len(self.hi) or not self.lo:
            raise ValueError(f"min and max must have the same length >= 1: {self.lo}, {self.hi}")
        if any(a > b for a, b in zip(self.lo, self.hi, strict=True)):
            raise ValueError(f"min must be <= max componentwise: {list(self.lo)} > {list(self.hi)}")

    @classmethod
    def from_bounds(cls, xmin: float, ymin: float, xmax: float, ymax: float) -> Box:
        """Build the 2-D box ``[xmin, xmax] x [ymin, ymax]``."""
        return cls((xmin, ymin), (xmax, ymax))

    @property
    def dim(self) -> int:
        return len(self.lo)

    def contains(self, points: np.ndarray) -> np.ndarray:
        if self.dim == 2:
            return self.contains_xy(*_columns(points))
        p = _points(points, self.dim)
        return np.all((p >= np.asarray(self.lo)) & (p <= np.asarray(self.hi)), axis=1)

    def contains_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.dim != 2:
            return super().contains_xy(x, y)
        out = x >= self.lo[0]
        out &= x <= self.hi[0]
        out &= y >= self.lo[1]
        out &= y <= self.hi[1]
        return out

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.lo), np.asarray(self.hi)

    def boundary_distance(self, points: np.ndarray) -> np.ndarray:
        p = _points(points, self.dim)
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        # outside: the distance to the box; inside: to its nearest face
        gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
        outside = np.linalg.norm(gap, axis=1)
        inside = np.minimum(p - lo, hi - p).min(axis=1)
        return np.where(outside > 0, outside, np.maximum(inside, 0.0))

    def box_membership(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Exact (both closed): containment is INSIDE, disjointness OUTSIDE; a box that only
        touches a face is MIXED, as is one within the float margin of a face."""
        a, b = _boxes(lo, hi, self.dim)
        rlo, rhi = np.asarray(self.lo), np.asarray(self.hi)
        e = _eps(a, b, float(max(np.abs(rlo).max(), np.abs(rhi).max())))[:, None]
        out = np.full(len(a), MIXED, dtype=np.int8)
        out[np.all((a >= rlo + e) & (b <= rhi - e), axis=1)] = INSIDE
        out[np.any((b < rlo - e) | (a > rhi + e), axis=1)] = OUTSIDE
        return out

    def area(self) -> float:
        return float(np.prod(np.asarray(self.hi) - np.asarray(self.lo)))

    def to_dict(self) -> dict[str, Any]:
        return {"shape": "box", "min": list(self.lo), "max": list(self.hi)}


@dataclass(frozen=True)
class Polygon(Region):
    """A 2-D polygon given by its vertices (closed implicitly), even-odd or nonzero rule.

    Membership is the crossing-number test (even-odd) or the winding number (nonzero); a
    point exactly on an edge may fall either way.  For a simple polygon both rules agree and
    :meth:`area` (the shoelace formula) is exact; for a self-intersecting one the area is
    estimated by Monte Carlo.
    """

    vertices: tuple[tuple[float, float], ...]
    rule: str = "evenodd"

    def __post_init__(self) -> None:
        verts = tuple(_floats(v, "vertex") for v in self.vertices)
        if len(verts) < 3:
            raise ValueError(f"a polygon needs at least 3 vertices, got {len(verts)}")
        if any(len(v) != 2 for v in verts):
            raise ValueError("polygon vertices must be [x, y] pairs")
        if self.rule not in ("evenodd", "nonzero"):
            raise ValueError(f"unknown fill rule {self.rule!r} (expected evenodd, nonzero)")
        object.__setattr__(self, "vertices", verts)
        v = np.asarray(verts)
        w = np.roll(v, -1, axis=0)
        # Precomputed edge arrays (not fields: excluded from eq/hash/repr).
        object.__setattr__(self, "_x0", v[:, 0].copy())
        object.__setattr__(self, "_y0", v[:, 1].copy())
        object.__setattr__(self, "_y1", w[:, 1].copy())
        dy = w[:, 1] - v[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(dy != 0, (w[:, 0] - v[:, 0]) / np.where(dy != 0, dy, 1.0), 0.0)
        object.__setattr__(self, "_slope", slope)
        object.__setattr__(self, "_lo", v.min(axis=0))
        object.__setattr__(self, "_hi", v.max(axis=0))
        object.__setattr__(self, "_edge_table", edge_table(v))
        # Horizontal slabs between consecutive vertex heights: for y in [ys[k], ys[k+1])
        # the edges whose half-open y-span holds y are the same, those of row k (padded
        # with -1; a last row of -1 for heights outside every slab).
        ys = np.unique(v[:, 1])
        lo_e, hi_e = np.minimum(v[:, 1], w[:, 1]), np.maximum(v[:, 1], w[:, 1])
        rows = [np.flatnonzero((lo_e <= y) & (y < hi_e)) for y in ys[:-1]]
        width = max([1, *(len(r) for r in rows)])
        slabs = np.full((len(rows) + 1, width), -1, dtype=np.int64)
        for k, r in enumerate(rows):
            slabs[k, : len(r)] = r
        object.__setattr__(self, "_slab_y", ys)
        object.__setattr__(self, "_slabs", slabs)
        object.__setattr__(self, "_up", dy > 0)

    @property
    def dim(self) -> int:
        return 2

    def _inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Membership of the points ``(x, y)`` by the slabs: only the edges whose y-span
        holds a point's height can cross its ray, so only those are tested, with the same
        float ops per (edge, point) as :meth:`_inside_all_edges` (the same booleans;
        ``tests/test_regions_slabs.py``)."""
        n = len(x)
        if n == 0:
            return np.zeros(0, dtype=bool)
        ys: np.ndarray = self._slab_y  # type: ignore[attr-defined]
        slabs: np.ndarray = self._slabs  # type: ignore[attr-defined]
        k = np.searchsorted(ys, y, side="right") - 1
        k[(k < 0) | (k >= len(ys) - 1)] = len(slabs) - 1  # no slab: no edge crosses
        e = slabs[k]  # [N, W] edge indices, -1: none
        real = e >= 0
        e = np.where(real, e, 0)
        x0: np.ndarray = self._x0  # type: ignore[attr-defined]
        y0: np.ndarray = self._y0  # type: ignore[attr-defined]
        slope: np.ndarray = self._slope  # type: ignore[attr-defined]
        yc = y[:, None]
        right = x[:, None] < x0[e] + (yc - y0[e]) * slope[e]
        right &= real
        if self.rule == "evenodd":
            return np.logical_xor.reduce(right, axis=1)
        up = self._up[e]  # type: ignore[attr-defined]
        wind = np.count_nonzero(right & up, axis=1) - np.count_nonzero(right & ~up, axis=1)
        return wind != 0

    def _inside_all_edges(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The crossing test against every edge (the reference of :meth:`_inside`)."""
        x0: np.ndarray = self._x0  # type: ignore[attr-defined]
        y0: np.ndarray = self._y0  # type: ignore[attr-defined]
        y1: np.ndarray = self._y1  # type: ignore[attr-defined]
        slope: np.ndarray = self._slope  # type: ignore[attr-defined]
        # All edges at once ([edges, points] arrays, in chunks of points), with the same
        # float ops per (edge, point) as an edge-by-edge loop, so the same booleans.
        n = len(x)
        if n == 0:
            return np.zeros(0, dtype=bool)
        step = max(1, _INSIDE_CHUNK // max(1, len(x0)))
        if n > step:
            return np.concatenate(
                [
                    self._inside_all_edges(x[i : i + step], y[i : i + step])
                    for i in range(0, n, step)
                ]
            )
        x0c, y0c, y1c, sc = x0[:, None], y0[:, None], y1[:, None], slope[:, None]
        below0 = y0c <= y
        below1 = y1c <= y
        right = x < x0c + (y - y0c) * sc
        if self.rule == "evenodd":
            cross = (below0 != below1) & right  # half-open: each vertex counted once
            return np.logical_xor.reduce(cross, axis=0)
        wind = np.count_nonzero(below0 & (y1c > y) & right, axis=0)
        wind -= np.count_nonzero(below1 & (y0c > y) & right, axis=0)
        return wind != 0

    def contains(self, points: np.ndarray) -> np.ndarray:
        return self.contains_xy(*_columns(points))

    def contains_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        lo: np.ndarray = self._lo  # type: ignore[attr-defined]
        hi: np.ndarray = self._hi  # type: ignore[attr-defined]
        cand = x >= lo[0]
        cand &= x <= hi[0]
        cand &= y >= lo[1]
        cand &= y <= hi[1]
        idx = np.flatnonzero(cand)
        if len(idx) == len(x):
            return self._inside(x, y)
        out = np.zeros(len(x), dtype=bool)
        if len(idx):
            out[idx] = self._inside(x[idx], y[idx])
        return out

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        return self._lo.copy(), self._hi.copy()  # type: ignore[attr-defined]

    def boundary_distance(self, points: np.ndarray) -> np.ndarray:
        return distance_to_edges(*_columns(points), self._edge_table)  # type: ignore[attr-defined]

    def box_membership(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Conservative: a box that no edge meets (separating-axis test against each edge,
        with the float margin) lies in one face of the edge arrangement, where membership is
        constant, so the crossing test at its centre decides it; a box that an edge meets is
        MIXED.  Boxes away from the bounding box are OUTSIDE without further work."""
        a, b = _boxes(lo, hi, 2)
        out = np.full(len(a), OUTSIDE, dtype=np.int8)
        plo: np.ndarray = self._lo  # type: ignore[attr-defined]
        phi: np.ndarray = self._hi  # type: ignore[attr-defined]
        eps = _eps(a, b, float(max(np.abs(plo).max(), np.abs(phi).max())))
        near = np.all((b >= plo - eps[:, None]) & (a <= phi + eps[:, None]), axis=1)
        idx = np.flatnonzero(near)
        if not len(idx):
            return out
        ax, ay, dx, dy, _ = self._edge_table  # type: ignore[attr-defined]
        bx = ax + dx
        by = ay + dy
        hit = np.zeros(len(idx), dtype=bool)
        step = max(1, _INSIDE_CHUNK // max(1, len(ax)))
        for i in range(0, len(idx), step):
            j = idx[i : i + step]
            x0, y0, x1, y1 = a[j, 0], a[j, 1], b[j, 0], b[j, 1]
            e = eps[j]
            x0, y0, x1, y1 = x0 - e, y0 - e, x1 + e, y1 + e
            # the edge's bounding box meets the box ...
            meet = (np.minimum(ax, bx) <= x1) & (np.maximum(ax, bx) >= x0)
            meet &= (np.minimum(ay, by) <= y1) & (np.maximum(ay, by) >= y0)
            # ... and the box's corners are not all strictly on one side of the edge's line
            side = [
                dx * (cy - ay) - dy * (cx - ax)
                for cx, cy in ((x0, y0), (x1, y0), (x0, y1), (x1, y1))
            ]
            smin = np.minimum(np.minimum(side[0], side[1]), np.minimum(side[2], side[3]))
            smax = np.maximum(np.maximum(side[0], side[1]), np.maximum(side[2], side[3]))
            meet &= (smin <= 0) & (smax >= 0)
            hit[i : i + step] = meet.any(axis=0)
        free = idx[~hit]
        if len(free):
            cx = 0.5 * (a[free, 0] + b[free, 0])
            cy = 0.5 * (a[free, 1] + b[free, 1])
            out[free] = np.where(self._inside(cx, cy), INSIDE, OUTSIDE)
        out[idx[hit]] = MIXED
        return out

    def is_simple(self) -> bool:
        """Return True when no two non-adjacent edges intersect (O(E^2))."""
        v = np.asarray(self.vertices)
        n = len(v)
        edges = [(v[i], v[(i + 1) % n]) for i in range(n)]

        def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
            return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

        for i in range(n):
            for j in range(i + 1, n):
                if j == i + 1 or (i == 0 and j == n - 1):
                    continue
                a, b = edges[i]
                c, d = edges[j]
                o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
                if o1 * o2 <= 0 and o3 * o4 <= 0:
                    return False
        return True

    def signed_area(self) -> float:
        """Return the shoelace sum (positive for counter-clockwise vertex order)."""
        v = np.asarray(self.vertices)
        w = np.roll(v, -1, axis=0)
        return 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))

    def area(self) -> float:
        if self.is_simple():
            return abs(self.signed_area())
        return super().area()

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"shape": "polygon", "vertices": [list(v) for v in self.vertices]}
        if self.rule != "evenodd":
            d["rule"] = self.rule
        return d


def _parts(parts: Sequence[Region], what: str) -> tuple[Region, ...]:
    out = tuple(parts)
    if not out:
        raise ValueError(f"{what} needs at least one part")
    if not all(isinstance(p, Region) for p in out):
        raise ValueError(f"{what} parts must be regions")
    dims = {p.dim for p in out}
    if len(dims) != 1:
        raise ValueError(f"{what} parts have different dimensions {sorted(dims)}")
    return out


@dataclass(frozen=True)
class _Combination(Region):
    """Parts combined pointwise by ``_join`` (``|`` for a union, ``&`` for an intersection)."""

    parts: tuple[Region, ...]
    _shape: ClassVar[str]

    def __post_init__(self) -> None:
        object.__setattr__(self, "parts", _parts(self.parts, self._shape))

    @staticmethod
    def _join(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError

    @property
    def dim(self) -> int:
        return self.parts[0].dim

    def contains(self, points: np.ndarray) -> np.ndarray:
        if self.dim == 2:
            return self.contains_xy(*_columns(points))
        p = _points(points, self.dim)
        out = self.parts[0].contains(p)
        for part in self.parts[1:]:
            out = self._join(out, part.contains(p))
        return out

    def contains_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = self.parts[0].contains_xy(x, y)
        for part in self.parts[1:]:
            out = self._join(out, part.contains_xy(x, y))
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"shape": self._shape, "parts": [p.to_dict() for p in self.parts]}

    def box_membership(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Kleene logic over the parts: the max for a union, the min for an intersection
        (sound, not exact: parts that together cover a box leave it MIXED)."""
        out = self.parts[0].box_membership(lo, hi)
        for part in self.parts[1:]:
            other = part.box_membership(lo, hi)
            out = np.maximum(out, other) if self._shape == "union" else np.minimum(out, other)
        return out

    def boundary_distance(self, points: np.ndarray) -> np.ndarray | None:
        out = None
        for part in self.parts:
            d = part.boundary_distance(points)
            if d is None:
                return None
            out = d if out is None else np.minimum(out, d)
        return out


@dataclass(frozen=True)
class Union(_Combination):
    """The union of its parts."""

    _shape: ClassVar[str] = "union"

    @staticmethod
    def _join(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a | b

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        boxes = [p.bounding_box() for p in self.parts]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    def area(self) -> float:
        boxes = [p.bounding_box() for p in self.parts]
        disjoint = all(
            np.any(boxes[i][1] < boxes[j][0]) or np.any(boxes[j][1] < boxes[i][0])
            for i in range(len(boxes))
            for j in range(i + 1, len(boxes))
        )
        if disjoint:  # parts with disjoint bounding boxes: exact when the parts are
            return float(sum(p.area() for p in self.parts))
        return super().area()


@dataclass(frozen=True)
class Intersection(_Combination):
    """The intersection of its parts."""

    _shape: ClassVar[str] = "intersection"

    @staticmethod
    def _join(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a & b

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        boxes = [p.bounding_box() for p in self.parts]
        lo = np.max([b[0] for b in boxes], axis=0)
        hi = np.min([b[1] for b in boxes], axis=0)
        return lo, np.maximum(hi, lo)


@dataclass(frozen=True)
class Complement(Region):
    """Everything outside ``region`` (unbounded: its area is infinite)."""

    region: Region

    def __post_init__(self) -> None:
        if not isinstance(self.region, Region):
            raise ValueError("complement needs a region")

    @property
    def dim(self) -> int:
        return self.region.dim

    def contains(self, points: np.ndarray) -> np.ndarray:
        return ~self.region.contains(points)

    def contains_xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return ~self.region.contains_xy(x, y)

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        return np.full(self.dim, -np.inf), np.full(self.dim, np.inf)

    def to_dict(self) -> dict[str, Any]:
        return {"shape": "complement", "of": self.region.to_dict()}

    def box_membership(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The negation of the region's (INSIDE and OUTSIDE swap; MIXED stays)."""
        return -self.region.box_membership(lo, hi)

    def boundary_distance(self, points: np.ndarray) -> np.ndarray | None:
        return self.region.boundary_distance(points)


# ---------------------------------------------------------------------------- dict form
_KEYS: dict[str, tuple[set[str], set[str]]] = {  # shape -> (required keys, optional keys)
    "disc": ({"center", "radius"}, set()),
    "box": ({"min", "max"}, set()),
    "polygon": ({"vertices"}, {"rule"}),
    "union": ({"parts"}, set()),
    "intersection": ({"parts"}, set()),
    "complement": ({"of"}, set()),
}


def region_from_dict(
    d: Mapping[str, Any], *, where: str = "region", extra: Sequence[str] = ()
) -> Region:
    """Build a region from its dict form; errors are :class:`MapError` naming the key path.

    ``where`` is the key path of ``d`` in the enclosing document (e.g. ``region[2]``) and
    ``extra`` the keys the caller handles itself (e.g. ``name``, ``labels``).
    """
    if not isinstance(d, Mapping):
        raise MapError(f"{where}: expected a table, got {type(d).__name__}")
    shape = d.get("shape")
    if shape is None:
        raise MapError(f"{where}.shape: missing (expected one of {', '.join(SHAPES)})")
    if shape not in _KEYS:
        raise MapError(f"{where}.shape: unknown shape {shape!r} (expected {', '.join(SHAPES)})")
    required, optional = _KEYS[shape]
    for key in sorted(required):
        if key not in d:
            raise MapError(
                f"{where}.{key}: missing (a {shape} needs {', '.join(sorted(required))})"
            )
    allowed = required | optional | {"shape"} | set(extra)
    for key in d:
        if key not in allowed:
            raise MapError(f"{where}.{key}: unknown key for a {shape}")

    def nums(key: str, length: int | None = None) -> list[float]:
        v = d[key]
        if not isinstance(v, list | tuple) or not all(_is_num(x) for x in v):
            raise MapError(f"{where}.{key}: expected a list of numbers, got {v!r}")
        if length is not None and len(v) != length:
            raise MapError(f"{where}.{key}: expected {length} numbers, got {len(v)}")
        return [float(x) for x in v]

    try:
        if shape == "disc":
            r = d["radius"]
            if not _is_num(r):
                raise MapError(f"{where}.radius: expected a number, got {r!r}")
            return Disc(tuple(nums("center")), float(r))
        if shape == "box":
            lo = nums("min")
            return Box(tuple(lo), tuple(nums("max", len(lo))))
        if shape == "polygon":
            verts = d["vertices"]
            if not isinstance(verts, list | tuple):
                raise MapError(f"{where}.vertices: expected a list of [x, y] pairs")
            pairs = []
            for i, v in enumerate(verts):
                if not (isinstance(v, list | tuple) and len(v) == 2 and all(map(_is_num, v))):
                    raise MapError(f"{where}.vertices[{i}]: expected [x, y], got {v!r}")
                pairs.append((float(v[0]), float(v[1])))
            return Polygon(tuple(pairs), str(d.get("rule", "evenodd")))
        if shape in ("union", "intersection"):
            parts = d["parts"]
            if not isinstance(parts, list | tuple) or not parts:
                raise MapError(f"{where}.parts: expected a non-empty list of shapes")
            built = tuple(
                region_from_dict(p, where=f"{where}.parts[{i}]") for i, p in enumerate(parts)
            )
            return Union(built) if shape == "union" else Intersection(built)
        return Complement(region_from_dict(d["of"], where=f"{where}.of"))
    except ValueError as exc:
        raise MapError(f"{where}: {exc}") from None


def _is_num(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)
