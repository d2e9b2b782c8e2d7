"""Sound interval bounds of a map's transition kernel and labels over boxes.

:class:`ltlsynth.envs.maps.MapEnv` delegates ``successor_box``, ``interval_kernel`` and
``box_labels`` (the :class:`ltlsynth.envs.base.IntervalEnv` protocol) here.  Every figure is
a bound on the kernel of :meth:`MapEnv.step_batch` in exact arithmetic, never a sample;
``docs/sound-kernels.md`` gives, for each dynamics, the closed form or the argument.

The successor of ``s`` under a moving action is ``post(s + M)`` with a move ``M`` that does
not depend on ``s`` (``l R(theta) u`` plus Gaussian noise), and under "stay"
``post(s + U)``, ``U`` uniform on the stay disc; ``post`` is the boundary rule, coordinate
by coordinate (clip, reflect), or the identity (absorb; a state outside the area stays).
So ``P(s' in C | s) = P(M in post^-1(C) - s)``.  The computations:

- *Exact*, axis-aligned moves without noise and a uniform step: the probability is
  ``g(s_x) h(s_y)`` (for a horizontal move), ``h`` the indicator of the other coordinate's
  interval and ``g`` continuous and piecewise linear, so its extremes over an interval are
  at the ends or the breakpoints (``_axis_uniform``).
- *Exact*, the stay disc (radius > 0, clip or absorb): ``area(disc(s) & B) / area(disc)``
  for a box ``B`` is log-concave and, in each coordinate, even about ``B``'s centre, so its
  maximum over a box is at the point nearest that centre and its minimum at the farthest
  corner (``_stay_disc``).
- *Minkowski bounds* otherwise: for a source box ``S``, ``P(M in (B - s))`` lies between
  ``P(M in B (-) S)`` and ``P(M in B (+) S)`` (the intersection and the union of the shifted
  boxes), on ``_SUB x _SUB`` sub-boxes of ``S``; ``P(M in box)`` is exact without noise
  (the step's law on an interval of lengths), and bounded with angular noise (bins of the
  angle, each widened by the arc it spans; the tail beyond ``_KSIG`` standard deviations
  counts fully in the upper bound) and with Gaussian noise (bins of the step length, each
  coordinate's Gaussian window mass bounded over the bin, where it is unimodal).

Intervals carry closed/open flags per end because the sampler puts mass on points: a
clipped successor on the area's edge, a fixed step, the other coordinate of an
axis-aligned move.  ``half_open`` (see :func:`interval_kernel`) chooses the semantics of the
boxes.  Float rounding of the sampler (one ulp at a cell's edge) is not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ltlsynth.envs.regions import INSIDE, OUTSIDE
from ltlsynth.errors import EnvError

__all__ = ["KernelModel", "box_labels", "interval_kernel", "successor_box"]

#: Sub-boxes per axis of a source box for the Minkowski bounds.
_SUB = 4
#: Bins of the noise angle (angular) or of the step length (Gaussian noise).
_BINS = 48
#: Standard deviations of angular noise that the bins cover; the rest is the tail.
_KSIG = 8.0
#: Standard deviations of Gaussian noise inside :func:`successor_box`.
BOX_KSIG = 6.0
#: Direction components below this (but not 0) are refused: float rounding of the sampler.
_TINY = 1e-9
#: Entries per chunk of the vectorised computation (bounds the memory).
_CHUNK = 1 << 15

def ndtr(x: np.ndarray | float) -> np.ndarray:
    """The standard normal CDF (scipy's, imported on first use: maps load without scipy)."""
    from scipy.special import ndtr as _ndtr

    return np.asarray(_ndtr(x))


Iv = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # a, b, a closed, b closed


@dataclass(frozen=True)
class KernelModel:
    """What the bounds need of a map: the area, the unit directions and the dynamics."""

    area: np.ndarray  # [2]: width, height
    unit: np.ndarray  # [A, 2]
    is_stay: np.ndarray  # [A] bool
    step: str
    step_max: float
    step_length: float
    step_sigma: float
    noise: str
    noise_sigma: float
    stay_radius: float
    boundary: str

    @property
    def reach(self) -> float:
        """The longest step length."""
        if self.step == "fixed":
            return self.step_length
        if self.step == "normal" and self.step_sigma == 0:
            return min(self.step_length, self.step_max)
        return self.step_max

    def noisy(self) -> bool:
        return self.noise != "none" and self.noise_sigma > 0


# ------------------------------------------------------------------ 1-D interval algebra
_EMPTY = (math.inf, -math.inf)


def _nonempty(v: Iv) -> np.ndarray:
    a, b, ca, cb = v
    return (a < b) | ((a == b) & ca & cb)


def _contains(v: Iv, x: float | np.ndarray) -> np.ndarray:
    a, b, ca, cb = v
    return ((x > a) | (ca & (x == a))) & ((x < b) | (cb & (x == b)))


def _intersect(v: Iv, w: Iv) -> Iv:
    a = np.maximum(v[0], w[0])
    ca = np.where(v[0] > w[0], v[2], np.where(w[0] > v[0], w[2], v[2] & w[2]))
    b = np.minimum(v[1], w[1])
    cb = np.where(v[1] < w[1], v[3], np.where(w[1] < v[1], w[3], v[3] & w[3]))
    return _canon((a, b, ca, cb))


def _canon(v: Iv) -> Iv:
    """Write every empty interval as ``(inf, -inf)`` (so growing it keeps it empty)."""
    ok = _nonempty(v)
    if ok.all():
        return v
    return (
        np.where(ok, v[0], math.inf),
        np.where(ok, v[1], -math.inf),
        v[2] & ok,
        v[3] & ok,
    )


def _subset(s: Iv, t: Iv) -> np.ndarray:
    """``S subset of T`` for non-empty ``S``."""
    lo = (s[0] > t[0]) | ((s[0] == t[0]) & (t[2] | ~s[2]))
    hi = (s[1] < t[1]) | ((s[1] == t[1]) & (t[3] | ~s[3]))
    return lo & hi


def _meets(s: Iv, t: Iv) -> np.ndarray:
    return _nonempty(_intersect(s, t))


def _shrunk(r: Iv, s: Iv) -> Iv:
    """The intersection of ``R - x`` over ``x in S``."""
    return _canon((r[0] - s[0], r[1] - s[1], r[2] | ~s[2], r[3] | ~s[3]))


def _grown(r: Iv, s: Iv) -> Iv:
    """The union of ``R - x`` over ``x in S`` (``R`` non-empty or ``(inf, -inf)``)."""
    return (r[0] - s[1], r[1] - s[0], r[2] & s[3], r[3] & s[2])


def _scale(v: Iv, c: np.ndarray | float) -> Iv:
    """``{x / c : x in v}`` elementwise for ``c != 0`` (broadcasting)."""
    c = np.asarray(c, dtype=np.float64)
    pos = c > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = v[0] / c, v[1] / c
    return _canon(
        (
            np.where(pos, x, y),
            np.where(pos, y, x),
            np.where(pos, v[2], v[3]),
            np.where(pos, v[3], v[2]),
        )
    )


def _stack(ivs: list[Iv]) -> Iv:
    return tuple(np.stack(parts) for parts in zip(*ivs, strict=True))  # type: ignore[return-value]


def _preimages(m: KernelModel, t: Iv, axis: int, zlo: float, zhi: float) -> Iv:
    """Disjoint intervals, stacked on a leading axis, whose union is ``post^-1(T)`` on
    ``[zlo, zhi]`` (clip: one ray-extended interval; reflect: the mirror images that meet
    the range; absorb: ``T``)."""
    A = float(m.area[axis])
    full = np.ones_like(t[2])
    if m.boundary == "absorb":
        return _stack([t])
    area: Iv = (np.zeros_like(t[0]), np.full_like(t[0], A), full, full)
    tt = _intersect(t, area)
    if m.boundary == "clip":
        a = np.where(_contains(tt, 0.0), -math.inf, tt[0])
        b = np.where(_contains(tt, A), math.inf, tt[1])
        return _stack([_canon((a, b, tt[2], tt[3]))])
    inner = _intersect(tt, (np.zeros_like(t[0]), np.full_like(t[0], A), ~full, ~full))
    out: list[Iv] = []
    period = 2 * A
    for k in range(math.floor(zlo / period) - 1, math.floor(zhi / period) + 1):
        base = k * period
        top = base + period
        for img in (
            (tt[0] + base, tt[1] + base, tt[2], tt[3]),
            (top - inner[1], top - inner[0], inner[3], inner[2]),
        ):
            img = _canon(img)
            if np.any(_nonempty(img) & (img[0] <= zhi) & (img[1] >= zlo)):
                out.append(img)
    if not out:
        out.append(_canon((full * 1.0, full * 0.0, full, full)))
    return _stack(out)


# ------------------------------------------------------------------ the laws of the move
def _step_prob(m: KernelModel, j: Iv) -> np.ndarray:
    """``P(length in J)`` under the step law of ``step_batch``."""
    a, b = j[0], j[1]
    if m.step == "uniform":
        L = m.step_max
        return np.clip(np.minimum(b, L) - np.maximum(a, 0.0), 0.0, None) / L
    if m.step == "fixed":
        return _contains(j, m.step_length).astype(np.float64)
    mu, sig, L = m.step_length, m.step_sigma, m.step_max
    if sig == 0:
        return _contains(j, min(max(mu, 0.0), L)).astype(np.float64)
    lo = np.maximum(a, 0.0)
    hi = np.minimum(b, L)
    cont = np.where(hi > lo, ndtr((hi - mu) / sig) - ndtr((lo - mu) / sig), 0.0)
    p0 = float(ndtr(-mu / sig))
    pL = float(ndtr((mu - L) / sig))
    return cont + p0 * _contains(j, 0.0) + pL * _contains(j, L)


def _segment_prob(
    m: KernelModel, ux: np.ndarray | float, uy: np.ndarray | float, rx: Iv, ry: Iv
) -> np.ndarray:
    """``P(l u in Rx x Ry)`` exactly: the lengths form one interval (broadcasting)."""
    parts = []
    for u, r in ((ux, rx), (uy, ry)):
        u = np.asarray(u, dtype=np.float64)
        ok = _contains(r, 0.0)
        free: Iv = (
            np.where(ok, -math.inf, math.inf),
            np.where(ok, math.inf, -math.inf),
            np.zeros_like(ok),
            np.zeros_like(ok),
        )
        if not np.any(u != 0):
            parts.append(free)
            continue
        sc = _scale(r, np.where(u == 0, 1.0, u))
        zero = u == 0
        parts.append(tuple(np.where(zero, f, v) for f, v in zip(free, sc, strict=True)))  # type: ignore[arg-type]
    return _step_prob(m, _intersect(parts[0], parts[1]))


def _widen(r: Iv, e: float) -> Iv:
    return (r[0] - e, r[1] + e, r[2], r[3])


def _length_bins(m: KernelModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bins ``[la, lb]`` of the step length with their probabilities (atoms as ``la == lb``)."""
    if m.step == "fixed":
        return np.array([m.step_length]), np.array([m.step_length]), np.array([1.0])
    L = m.step_max
    if m.step == "uniform":
        e = np.linspace(0.0, L, _BINS + 1)
        return e[:-1], e[1:], np.full(_BINS, 1.0 / _BINS)
    mu, sig = m.step_length, m.step_sigma
    if sig == 0:
        v = min(max(mu, 0.0), L)
        return np.array([v]), np.array([v]), np.array([1.0])
    e = np.linspace(0.0, L, _BINS + 1)
    w = np.diff(ndtr((e - mu) / sig))
    la = np.concatenate([[0.0, L], e[:-1]])
    lb = np.concatenate([[0.0, L], e[1:]])
    return la, lb, np.concatenate([[ndtr(-mu / sig), ndtr((mu - L) / sig)], w])


def _window(r: Iv, t: np.ndarray | float, sig: float) -> np.ndarray:
    """``P(t + N(0, sig^2) in R)``."""
    return np.maximum(ndtr((r[1] - t) / sig) - ndtr((r[0] - t) / sig), 0.0)


def _window_range(
    r: Iv, t0: np.ndarray, t1: np.ndarray, sig: float
) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of ``_window(r, t)`` over ``t in [t0, t1]``: it is unimodal in ``t`` with
    its mode at the interval's centre (monotone for a ray)."""
    lo = np.minimum(_window(r, t0, sig), _window(r, t1, sig))
    with np.errstate(invalid="ignore"):
        mid = 0.5 * (r[0] + r[1])
    mid = np.where(np.isnan(mid), t0, mid)
    return lo, _window(r, np.clip(mid, t0, t1), sig)


def _move_prob(m: KernelModel, action: int, rx: Iv, ry: Iv) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds on ``P(M in Rx x Ry)`` for the move of ``action`` (the
    intervals broadcast against each other)."""
    shape = np.broadcast_shapes(rx[0].shape, ry[0].shape)
    if m.is_stay[action]:
        r = m.stay_radius
        if r == 0:
            p = (_contains(rx, 0.0) & _contains(ry, 0.0)).astype(np.float64)
            return np.broadcast_to(p, shape), np.broadcast_to(p, shape)
        p = _disc_box_fraction(r, rx[0], rx[1], ry[0], ry[1])
        return p, p
    ux, uy = (float(v) for v in m.unit[action])
    if not m.noisy():
        p = np.broadcast_to(_segment_prob(m, ux, uy, rx, ry), shape)
        return p, p
    sig = m.noise_sigma
    if m.noise == "angular":
        edges = np.linspace(-_KSIG * sig, _KSIG * sig, _BINS + 1)
        w = np.diff(ndtr(edges / sig))
        th = 0.5 * (edges[:-1] + edges[1:])
        # |l u(theta) - l u(mid)| <= l |theta - mid| <= reach * half a bin, per coordinate too
        e = m.reach * 0.5 * (edges[1] - edges[0])
        nd = (len(th),) + (1,) * len(shape)
        vx = (np.cos(th) * ux - np.sin(th) * uy).reshape(nd)
        vy = (np.sin(th) * ux + np.cos(th) * uy).reshape(nd)
        wk = w.reshape(nd)
        lo = (wk * _segment_prob(m, vx, vy, _canon(_widen(rx, -e)), _canon(_widen(ry, -e)))).sum(0)
        hi = (wk * _segment_prob(m, vx, vy, _widen(rx, e), _widen(ry, e))).sum(0)
        hi = hi + float(2 * ndtr(-_KSIG))
        return np.broadcast_to(lo, shape), np.broadcast_to(np.minimum(hi, 1.0), shape)
    # Gaussian noise: N(0, sig^2 I) added to l u; given l the coordinates are independent
    la, lb, w = _length_bins(m)
    keep = w > 0
    nd = (int(keep.sum()),) + (1,) * len(shape)
    la, lb, wk = la[keep].reshape(nd), lb[keep].reshape(nd), w[keep].reshape(nd)
    fx = _window_range(rx, np.minimum(la * ux, lb * ux), np.maximum(la * ux, lb * ux), sig)
    fy = _window_range(ry, np.minimum(la * uy, lb * uy), np.maximum(la * uy, lb * uy), sig)
    lo = (wk * fx[0] * fy[0]).sum(0)
    hi = (wk * fx[1] * fy[1]).sum(0)
    return (
        np.broadcast_to(np.minimum(lo, 1.0), shape),
        np.broadcast_to(np.minimum(hi, 1.0), shape),
    )


# ------------------------------------------------------------------ the stay disc
def _quadrant(r: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The signed area of ``disc(0, r) & [0, x] x [0, y]``."""
    sx, sy = np.sign(x), np.sign(y)
    x = np.minimum(np.abs(x), r)
    y = np.minimum(np.abs(y), r)
    x0 = np.sqrt(np.maximum(r * r - y * y, 0.0))  # where the circle is at height y

    def prim(u: np.ndarray) -> np.ndarray:  # integral of sqrt(r^2 - t^2) from 0 to u
        return 0.5 * (u * np.sqrt(np.maximum(r * r - u * u, 0.0)) + r * r * np.arcsin(u / r))

    area = y * np.minimum(x, x0) + np.where(x > x0, prim(x) - prim(np.minimum(x0, x)), 0.0)
    return sx * sy * area


def _disc_box_fraction(
    r: float, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray
) -> np.ndarray:
    """``area(disc(0, r) & [x0, x1] x [y0, y1]) / area(disc)`` (infinite ends allowed)."""
    ok = (x1 > x0) & (y1 > y0)
    a, b = np.clip(x0, -r, r), np.clip(x1, -r, r)
    c, d = np.clip(y0, -r, r), np.clip(y1, -r, r)
    q = _quadrant(r, b, d) - _quadrant(r, a, d) - _quadrant(r, b, c) + _quadrant(r, a, c)
    return np.where(ok, np.clip(q / (math.pi * r * r), 0.0, 1.0), 0.0)


def _centre(p: Iv) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        c = 0.5 * (p[0] + p[1])
    return np.where(np.isnan(c), 0.0, c)


def _stay_disc(m: KernelModel, s: list[Iv], c: list[Iv]) -> tuple[np.ndarray, np.ndarray]:
    """Exact min and max over ``S`` of ``P(post(s + U) in C)`` (stay disc, clip/absorb)."""
    pre = [tuple(v[0] for v in _preimages(m, c[i], i, -math.inf, math.inf)) for i in range(2)]
    near, far = [], []
    for i in range(2):
        mid = _centre(pre[i])
        near.append(np.clip(mid, s[i][0], s[i][1]))
        left = np.abs(s[i][0] - mid) >= np.abs(s[i][1] - mid)
        left = np.where(np.isinf(mid), mid > 0, left)  # a ray: the end away from it
        far.append(np.where(left, s[i][0], s[i][1]))
    r = m.stay_radius

    def f(px: np.ndarray, py: np.ndarray) -> np.ndarray:
        return _disc_box_fraction(r, pre[0][0] - px, pre[0][1] - px, pre[1][0] - py, pre[1][1] - py)

    return f(far[0], far[1]), f(near[0], near[1])


# ------------------------------------------------------------------ axis-aligned, uniform
def _axis_uniform(
    m: KernelModel, action: int, s: list[Iv], c: list[Iv], zrange: list[tuple[float, float]]
) -> tuple[np.ndarray, np.ndarray]:
    """Exact min and max over ``S`` for an axis-aligned move, no noise, uniform step."""
    u = m.unit[action]
    i = 0 if u[0] != 0 else 1
    j = 1 - i
    sign = float(np.sign(u[i]))
    L = m.step_max
    # the other coordinate does not move (s in the area, so post is the identity there)
    h_lo = _subset(s[j], c[j])
    h_hi = _meets(s[j], c[j])
    stacked = _preimages(m, c[i], i, *zrange[i])
    pres = [tuple(v[k] for v in stacked) for k in range(len(stacked[0]))]
    s0, s1 = s[i][0], s[i][1]
    cand = [s0, s1]
    for p in pres:
        for e in (p[0], p[1]):
            for off in (0.0, -sign * L):
                with np.errstate(invalid="ignore"):
                    cand.append(np.clip(e + off, s0, s1))
    pts = np.stack(cand, axis=1)  # [N, K]
    pts = np.where(np.isnan(pts), s0[:, None], pts)
    g = np.zeros(pts.shape)
    for p in pres:
        a, b = p[0][:, None], p[1][:, None]
        if sign > 0:  # l in [a - x, b - x]
            lo_l, hi_l = a - pts, b - pts
        else:  # x - l in [a, b]: l in [x - b, x - a]
            lo_l, hi_l = pts - b, pts - a
        with np.errstate(invalid="ignore"):
            seg = np.minimum(hi_l, L) - np.maximum(lo_l, 0.0)
        g += np.clip(np.nan_to_num(seg, nan=0.0), 0.0, None)
    g = np.minimum(g / L, 1.0)
    return g.min(axis=1) * h_lo, g.max(axis=1) * h_hi


# ------------------------------------------------------------------ Minkowski bounds
def _minkowski(
    m: KernelModel,
    action: int,
    s: list[Iv],
    c: list[Iv],
    zrange: list[tuple[float, float]],
    sub: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Sound min/max over ``S``: on ``sub x sub`` sub-boxes, the probabilities of the
    shrunk and the grown preimage boxes."""
    pres = [_preimages(m, c[i], i, *zrange[i]) for i in range(2)]
    n = len(s[0][0])
    low = np.full(n, np.inf)
    up = np.zeros(n)
    tail = 0.0
    if m.boundary == "reflect" and m.noise == "gaussian" and m.noisy() and not m.is_stay[action]:
        tail = float(4 * ndtr(-_KSIG))  # the images cover _KSIG sigma of the noise
    cuts = [
        [s[i][0]] + [s[i][0] + (s[i][1] - s[i][0]) * (k / sub) for k in range(1, sub)] + [s[i][1]]
        for i in range(2)
    ]
    for kx in range(sub):
        for ky in range(sub):
            part: list[Iv] = []
            for i, k in ((0, kx), (1, ky)):
                a, b = cuts[i][k], cuts[i][k + 1]
                ca = s[i][2] if k == 0 else np.ones(n, dtype=bool)
                cb = s[i][3] if k == sub - 1 else np.ones(n, dtype=bool)
                part.append((a, b, ca, cb))
            # images of x on axis 0, of y on axis 1, entries last: [Kx, Ky, n]
            px = tuple(v[:, None, :] for v in pres[0])
            py = tuple(v[None, :, :] for v in pres[1])
            lo_k = _move_prob(m, action, _shrunk(px, part[0]), _shrunk(py, part[1]))[0]  # type: ignore[arg-type]
            up_k = _move_prob(m, action, _grown(px, part[0]), _grown(py, part[1]))[1]  # type: ignore[arg-type]
            lo_k = lo_k.sum(axis=(0, 1))
            up_k = up_k.sum(axis=(0, 1))
            np.minimum(low, lo_k, out=low)
            np.maximum(up, up_k, out=up)
    return np.clip(low, 0.0, 1.0), np.clip(up + tail, 0.0, 1.0)


def _inside_bounds(
    m: KernelModel, action: int, s: list[Iv], c: list[Iv], zrange: list[tuple[float, float]]
) -> tuple[np.ndarray, np.ndarray]:
    """Min/max over ``S`` (inside the area) of ``P(s' in C | s, action)``."""
    stay = bool(m.is_stay[action])
    if stay and m.stay_radius > 0 and m.boundary != "reflect":
        return _stay_disc(m, s, c)
    u = m.unit[action]
    axis = (u[0] == 0) != (u[1] == 0)
    if not stay and axis and not m.noisy() and m.step == "uniform":
        return _axis_uniform(m, action, s, c, zrange)
    exact = (stay and m.stay_radius == 0) or (not m.noisy() and m.step == "fixed")
    if stay and m.stay_radius == 0 and m.boundary == "reflect":
        exact = True
    return _minkowski(m, action, s, c, zrange, 1 if exact else _SUB)


# ------------------------------------------------------------------ flags of the boxes
def _flags(m: KernelModel, lo: np.ndarray, hi: np.ndarray, half_open: bool, which: str) -> list[Iv]:
    """Per coordinate, the interval of each box under the chosen semantics."""
    out: list[Iv] = []
    for i in range(2):
        a, b = lo[:, i], hi[:, i]
        if not half_open:
            closed = np.full(len(a), which != "interior")
            out.append(_canon((a, b, closed, closed.copy())))
            continue
        A = float(m.area[i])
        ca = ~((a == A) & (b > A))
        cb = (b == A) | (a == b)
        out.append((a, b, ca, cb))
    return out


def _check_boxes(lo: np.ndarray, hi: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(lo, dtype=np.float64)
    b = np.asarray(hi, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2 or a.shape != b.shape:
        raise EnvError(
            f"{what}: expected two float arrays of shape [M, 2], got {a.shape} and {b.shape}"
        )
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise EnvError(f"{what}: box corners must be finite")
    if (a > b).any():
        raise EnvError(f"{what}: every box needs lo <= hi")
    return a, b


def _check_action(m: KernelModel, action: int) -> int:
    if isinstance(action, bool) or not isinstance(action, int | np.integer):
        raise EnvError(f"action must be an int, got {action!r}")
    if not 0 <= int(action) < len(m.unit):
        raise EnvError(f"action {action} out of range (0..{len(m.unit) - 1})")
    u = np.abs(m.unit[int(action)])
    if np.any((u > 0) & (u < _TINY)):
        raise EnvError(
            f"action {action}: a direction component of {float(u[(u > 0)].min()):.3g} is "
            "not bounded soundly (the sampler's float rounding decides on which side of a "
            "cell's edge such a move ends)"
        )
    return int(action)


# ------------------------------------------------------------------ the public functions
def successor_box(
    m: KernelModel, lo: np.ndarray, hi: np.ndarray, action: int
) -> tuple[np.ndarray, np.ndarray]:
    """A box per source box that holds every successor (Gaussian noise: but a tail of
    probability at most ``4 Phi(-BOX_KSIG)``)."""
    lo, hi = _check_boxes(lo, hi, "successor_box")
    action = _check_action(m, action)
    if m.is_stay[action]:
        r = m.stay_radius
        mlo, mhi = np.array([-r, -r]), np.array([r, r])
    else:
        u = m.unit[action]
        if m.step == "fixed":
            lmin = lmax = m.step_length
        elif m.step == "normal" and m.step_sigma == 0:
            lmin = lmax = m.reach
        else:
            lmin, lmax = 0.0, m.step_max
        if m.noise == "angular" and m.noisy():
            half = _KSIG * m.noise_sigma
            phi = math.atan2(u[1], u[0])
            mlo, mhi = np.empty(2), np.empty(2)
            for i, fn in enumerate((math.cos, math.sin)):
                ang = np.linspace(phi - half, phi + half, 2)
                vals = [fn(a) for a in ang]
                # the extremes of cos/sin over the arc: its ends, or +-1 where it passes
                shift = 0.0 if i == 0 else math.pi / 2
                for t, v in ((shift, 1.0), (shift + math.pi, -1.0)):
                    k = math.ceil((phi - half - t) / (2 * math.pi))
                    if t + 2 * math.pi * k <= phi + half:
                        vals.append(v)
                ends = [lv * v for lv in (lmin, lmax) for v in vals]
                mlo[i], mhi[i] = min(ends), max(ends)
        else:
            pts = np.array([lmin * u, lmax * u])
            mlo, mhi = pts.min(axis=0), pts.max(axis=0)
            if m.noise == "gaussian" and m.noisy():
                mlo = mlo - BOX_KSIG * m.noise_sigma
                mhi = mhi + BOX_KSIG * m.noise_sigma
    zlo, zhi = lo + mlo, hi + mhi
    A = m.area
    if m.boundary == "clip":
        return np.clip(zlo, 0.0, A), np.clip(zhi, 0.0, A)
    if m.boundary == "reflect":
        return _fold_box(zlo, zhi, A)
    outside = ((lo < 0) | (hi > A)).any(axis=1)
    zlo[outside] = np.minimum(zlo[outside], lo[outside])
    zhi[outside] = np.maximum(zhi[outside], hi[outside])
    return zlo, zhi


def _fold(x: np.ndarray, A: np.ndarray) -> np.ndarray:
    y = np.mod(x, 2 * A)
    return np.where(y > A, 2 * A - y, y)


def _fold_box(z0: np.ndarray, z1: np.ndarray, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The image of ``[z0, z1]`` under the mirror fold into ``[0, A]`` (it is continuous, so
    the ends and the folds it passes give the extremes)."""
    f0, f1 = _fold(z0, A), _fold(z1, A)
    P = 2 * A
    has0 = np.floor(z1 / P) * P >= z0
    hasA = np.floor((z1 - A) / P) * P + A >= z0
    lo = np.where(has0, 0.0, np.minimum(f0, f1))
    hi = np.where(hasA, A, np.maximum(f0, f1))
    return lo, hi


def interval_kernel(
    m: KernelModel,
    lo: np.ndarray,
    hi: np.ndarray,
    action: int,
    ptr: np.ndarray,
    cell_lo: np.ndarray,
    cell_hi: np.ndarray,
    *,
    half_open: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bounds ``(low[E], up[E], rest_low[M], rest_up[M])``; see
    :meth:`ltlsynth.envs.base.IntervalEnv.interval_kernel`."""
    lo, hi = _check_boxes(lo, hi, "interval_kernel source boxes")
    clo, chi = _check_boxes(cell_lo, cell_hi, "interval_kernel cells")
    action = _check_action(m, action)
    p = np.asarray(ptr)
    M, E = len(lo), len(clo)
    if (
        p.ndim != 1
        or len(p) != M + 1
        or not np.issubdtype(p.dtype, np.integer)
        or p[0] != 0
        or p[-1] != E
        or (np.diff(p) < 0).any()
    ):
        raise EnvError(f"interval_kernel: ptr must be int[{M + 1}], non-decreasing from 0 to {E}")
    owner = np.repeat(np.arange(M), np.diff(p))
    low = np.empty(E)
    up = np.empty(E)
    # noise bins and reflect images multiply the work per entry: smaller chunks
    factor = (_BINS if m.noisy() and not m.is_stay[action] else 1) * (
        16 if m.boundary == "reflect" else 1
    )
    chunk = max(256, min(_CHUNK, (1 << 20) // factor))
    for start in range(0, E, chunk):
        sl = slice(start, min(E, start + chunk))
        o = owner[sl]
        low[sl], up[sl] = _entries(m, action, lo[o], hi[o], clo[sl], chi[sl], half_open)
    rest_low = np.clip(1.0 - np.bincount(owner, weights=up, minlength=M), 0.0, 1.0)
    rest_up = np.clip(1.0 - np.bincount(owner, weights=low, minlength=M), 0.0, 1.0)
    return low, up, rest_low, rest_up


def _entries(
    m: KernelModel,
    action: int,
    slo: np.ndarray,
    shi: np.ndarray,
    clo: np.ndarray,
    chi: np.ndarray,
    half_open: bool,
) -> tuple[np.ndarray, np.ndarray]:
    n = len(slo)
    A = m.area
    reach = m.stay_radius if m.is_stay[action] else m.reach
    if m.noise == "gaussian" and m.noisy():
        reach += _KSIG * m.noise_sigma
    zrange = [
        (float(slo[:, i].min(initial=0.0)) - reach, float(shi[:, i].max(initial=0.0)) + reach)
        for i in range(2)
    ]
    src = _flags(m, slo, shi, half_open, "closed")
    area = [
        (np.zeros(n), np.full(n, float(A[i])), np.ones(n, bool), np.ones(n, bool)) for i in range(2)
    ]
    inside = [_intersect(src[i], area[i]) for i in range(2)]
    has_in = _nonempty(inside[0]) & _nonempty(inside[1])
    if half_open:
        cells_low = cells_up = _flags(m, clo, chi, True, "closed")
    else:
        cells_low = _flags(m, clo, chi, False, "interior")
        cells_up = _flags(m, clo, chi, False, "closed")
    low = np.zeros(n)
    up = np.ones(n)  # vacuous where no source point is reachable (outside, clip/reflect)
    idx = np.flatnonzero(has_in)
    if len(idx):
        s = [tuple(v[idx] for v in inside[i]) for i in range(2)]
        cl = [tuple(v[idx] for v in cells_low[i]) for i in range(2)]
        cu = [tuple(v[idx] for v in cells_up[i]) for i in range(2)]
        if cl is cu or half_open:
            lo_b, up_b = _inside_bounds(m, action, s, cl, zrange)  # type: ignore[arg-type]
        else:
            lo_b = _inside_bounds(m, action, s, cl, zrange)[0]  # type: ignore[arg-type]
            up_b = _inside_bounds(m, action, s, cu, zrange)[1]  # type: ignore[arg-type]
        low[idx], up[idx] = lo_b, up_b
    if m.boundary == "absorb":
        # a source point outside the area stays where it is
        has_out = ((slo < 0) | (shi > A)).any(axis=1)
        j = np.flatnonzero(has_out)
        if len(j):
            s_all = [tuple(v[j] for v in src[i]) for i in range(2)]
            cl = [tuple(v[j] for v in cells_low[i]) for i in range(2)]
            cu = [tuple(v[j] for v in cells_up[i]) for i in range(2)]
            stay_lo = (_subset(s_all[0], cl[0]) & _subset(s_all[1], cl[1])).astype(float)  # type: ignore[arg-type]
            stay_up = (_meets(s_all[0], cu[0]) & _meets(s_all[1], cu[1])).astype(float)  # type: ignore[arg-type]
            both = has_in[j]
            low[j] = np.where(both, np.minimum(low[j], stay_lo), stay_lo)
            up[j] = np.where(both, np.maximum(up[j], stay_up), stay_up)
    return low, np.maximum(up, low)


def box_labels(env: object, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(must, may)``, ``bool[M, L]``; see :meth:`ltlsynth.envs.base.IntervalEnv.box_labels`."""
    lo, hi = _check_boxes(lo, hi, "box_labels")
    names = env.label_names  # type: ignore[attr-defined]
    must = np.zeros((len(lo), len(names)), dtype=bool)
    may = np.zeros((len(lo), len(names)), dtype=bool)
    for region, cols in env._region_cols:  # type: ignore[attr-defined]
        mem = region.box_membership(lo, hi)
        for c in cols:
            must[:, c] |= mem == INSIDE
            may[:, c] |= mem != OUTSIDE
    out = env._out_col  # type: ignore[attr-defined]
    if out is not None:
        w, h = env.spec.width, env.spec.height  # type: ignore[attr-defined]
        every = (hi[:, 0] < 0) | (lo[:, 0] > w) | (hi[:, 1] < 0) | (lo[:, 1] > h)
        some = (lo[:, 0] < 0) | (hi[:, 0] > w) | (lo[:, 1] < 0) | (hi[:, 1] > h)
        must[:, out] |= every
        may[:, out] |= some
    return must, may
