"""A small continuous env with a closed-form interval kernel, policies on boxes, Monte Carlo.

:class:`Line` is a 1-D continuous MDP on ``[0, 10]``: ``left``/``right`` move by a uniform
``(0, 1]`` distance (clipped at the ends, which puts an atom there), ``stay`` jitters by a
uniform ``[-r, r]``.  Its kernel is piecewise linear in the source point, so the bounds over
a box are the extremes at its ends and at the breakpoints inside — exact, not sampled.  The
tests use it where the map env's kernel is not needed, so that the Monte Carlo property test
runs on a genuinely continuous system with mixed-label cells.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import beta

from ltlsynth.check.traces import chunk_rng, simulate_chunk
from ltlsynth.envs.base import LabelledEnv

__all__ = ["Line", "TablePolicy", "clopper_pearson_upper", "monte_carlo"]


class Line(LabelledEnv):
    """A 1-D continuous env (module docstring); ``regions[name] = (lo, hi)`` closed intervals."""

    state_dim = 1
    actions = ("left", "right", "stay")
    idle_action = None
    L = 10.0

    def __init__(
        self,
        regions: dict[str, tuple[float, float]],
        start: tuple[float, float],
        jitter: float = 0.2,
        origin: float = -0.37,
        size: float = 0.5,
    ) -> None:
        self.regions = dict(regions)
        self.label_names = tuple(self.regions)
        self.start = (float(start[0]), float(start[1]))
        self.jitter = float(jitter)
        self.ref = "line"
        self._grid = (origin, size)

    # simulation
    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.start[0], self.start[1], size=(n, 1))

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        x = np.asarray(states, dtype=np.float64).reshape(-1)
        a = np.asarray(actions, dtype=np.int64)
        u = 1.0 - rng.random(len(x))  # (0, 1]
        j = rng.uniform(-self.jitter, self.jitter, len(x))
        nx = np.where(a == 0, x - u, np.where(a == 1, x + u, x + j))
        return np.clip(nx, 0.0, self.L).reshape(-1, 1)

    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        x = np.asarray(states, dtype=np.float64).reshape(-1)
        return np.stack([(x >= lo) & (x <= hi) for lo, hi in self.regions.values()], axis=1)

    # the sound interface
    def start_box(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([self.start[0]]), np.array([self.start[1]])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        o, s = self._grid
        n = int(np.ceil((self.L - o) / s)) + 1
        return np.array([o]), np.array([o + n * s])

    def box_labels(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, b = np.asarray(lo).reshape(-1), np.asarray(hi).reshape(-1)
        a, b = np.clip(a, 0.0, self.L), np.clip(b, 0.0, self.L)  # states live in [0, L]
        must = np.stack([(r0 <= a) & (b <= r1) for r0, r1 in self.regions.values()], axis=1)
        may = np.stack([(a <= r1) & (b >= r0) for r0, r1 in self.regions.values()], axis=1)
        return must, may

    def _reach(self, a: float, b: float, action: int) -> tuple[float, float]:
        if action == 0:
            return max(a - 1.0, 0.0), max(b, 0.0)
        if action == 1:
            return min(a, self.L), min(b + 1.0, self.L)
        return max(a - self.jitter, 0.0), min(b + self.jitter, self.L)

    def successor_box(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.asarray(lo).reshape(-1), np.asarray(hi).reshape(-1)
        out = [
            self._reach(max(a, 0.0), min(b, self.L), action) for a, b in zip(lo, hi, strict=True)
        ]
        return np.array([[o[0]] for o in out]), np.array([[o[1]] for o in out])

    def _mass(self, x: float, action: int, c: float, e: float, closed: bool) -> float:
        """P(s' in [c, e] (closed) or (c, e) (open) | x)."""
        L = self.L
        inside = (lambda p: c <= p <= e) if closed else (lambda p: c < p < e)
        if action == 2:
            r = self.jitter
            lo_, hi_ = x - r, x + r
            m = max(0.0, min(hi_, e, L) - max(lo_, c, 0.0)) / (2 * r)
            if lo_ < 0.0 and inside(0.0):
                m += -lo_ / (2 * r)
            if hi_ > L and inside(L):
                m += (hi_ - L) / (2 * r)
            return min(m, 1.0)
        if action == 1:
            seg_lo, seg_hi = x, x + 1.0
            m = max(0.0, min(seg_hi, e, L) - max(seg_lo, c))
            if inside(L):
                m += max(0.0, x + 1.0 - L)
            return min(m, 1.0)
        seg_lo, seg_hi = x - 1.0, x
        m = max(0.0, min(seg_hi, e) - max(seg_lo, c, 0.0))
        if inside(0.0):
            m += max(0.0, 1.0 - x)
        return min(m, 1.0)

    def _points(self, a: float, b: float, c: float, e: float, action: int) -> list[float]:
        r = self.jitter
        cand = [
            a,
            b,
            c,
            e,
            c - 1,
            e - 1,
            c + 1,
            e + 1,
            self.L - 1,
            1.0,
            c - r,
            c + r,
            e - r,
            e + r,
            r,
            self.L - r,
        ]
        return [p for p in cand if a <= p <= b]

    def interval_kernel(self, lo, hi, action, ptr, cell_lo, cell_hi):
        lo, hi = np.asarray(lo).reshape(-1), np.asarray(hi).reshape(-1)
        cl, ch = np.asarray(cell_lo).reshape(-1), np.asarray(cell_hi).reshape(-1)
        low = np.zeros(len(cl))
        up = np.zeros(len(cl))
        rl = np.zeros(len(lo))
        ru = np.zeros(len(lo))
        for m in range(len(lo)):
            a, b = max(lo[m], 0.0), min(hi[m], self.L)
            s, t = int(ptr[m]), int(ptr[m + 1])
            tot_open = []
            for k in range(s, t):
                pts = self._points(a, b, cl[k], ch[k], action)
                vo = [self._mass(x, action, cl[k], ch[k], False) for x in pts]
                vc = [self._mass(x, action, cl[k], ch[k], True) for x in pts]
                # a margin for rounding, but never on a zero: over an infinite horizon a
                # positive upper bound, however small, is a leak the adversary repeats
                low[k] = max(0.0, min(vo) - 1e-12)
                up[k] = 0.0 if max(vc) <= 0.0 else min(1.0, max(vc) + 1e-12)
                tot_open.append(vo)
            # candidate cells cover the successor box; what is not in an interior lies on a
            # face or is an atom at a face: bound it by 1 - the smallest interior total
            pts_all = sorted(
                {p for k in range(s, t) for p in self._points(a, b, cl[k], ch[k], action)}
            )
            worst = min(
                sum(self._mass(x, action, cl[k], ch[k], False) for k in range(s, t))
                for x in pts_all
            )
            # (a leak below 1e-9 is rounding here: the kernel's masses are sums of a few
            # lengths, and a true leak is an atom or a face of positive measure)
            leak = 1.0 - worst
            ru[m] = 0.0 if leak < 1e-9 else min(1.0, leak + 1e-12)
        return low, up, rl, ru


class TablePolicy:
    """Acts by intervals of the line: ``table[q][i]`` on ``[breaks[i], breaks[i+1])``."""

    def __init__(self, breaks: np.ndarray, table: np.ndarray, num_actions: int, n_env: int):
        self.breaks = np.asarray(breaks, dtype=np.float64)
        self.table = np.asarray(table, dtype=np.int64)  # [num_q, len(breaks) - 1]
        self.num_actions = num_actions
        self.n_env = n_env

    def act(self, states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        x = np.asarray(states).reshape(-1)
        i = np.clip(np.searchsorted(self.breaks, x, side="right") - 1, 0, self.table.shape[1] - 1)
        q = np.maximum(np.asarray(qs), 0)
        return self.table[q, i]

    def possible(self, lo: np.ndarray, hi: np.ndarray, qs: np.ndarray) -> np.ndarray:
        a = np.asarray(lo).reshape(-1)
        b = np.asarray(hi).reshape(-1)
        i0 = np.clip(np.searchsorted(self.breaks, a, side="right") - 1, 0, self.table.shape[1] - 1)
        i1 = np.clip(np.searchsorted(self.breaks, b, side="right") - 1, 0, self.table.shape[1] - 1)
        mask = np.zeros((len(a), self.num_actions), dtype=bool)
        for r in range(len(a)):
            mask[r, self.table[int(qs[r]), i0[r] : i1[r] + 1]] = True
        return mask


def clopper_pearson_upper(k: int, n: int, delta: float) -> float:
    """One-sided Clopper–Pearson upper bound at level ``1 - delta``."""
    return 1.0 if k >= n else float(beta.ppf(1 - delta, k + 1, n - k))


def monte_carlo(product, act, formula, n: int, horizon: int, seed: int = 0) -> dict[str, int]:
    """Counts of ``n`` runs: the policy's automaton run alive at H; no bad prefix within H."""
    from ltlsynth.check.verdicts import VerdictChecker

    aps = tuple(sorted(formula.aps()))
    cols = product.env.label_index([product.binding.get(a, a) for a in aps])
    tr = simulate_chunk(
        product, act, n, horizon, chunk_rng(seed, 0), aps=aps, label_columns=cols, gamma=0.9
    )
    ver = VerdictChecker(formula, aps).classify(tr.letters)
    return {
        "runs": n,
        "alive": int(tr.alive.sum()),
        "not_violated": int((ver != -1).sum()),
        "satisfied": int((ver == 1).sum()),
    }
