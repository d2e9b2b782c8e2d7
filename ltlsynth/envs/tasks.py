"""Small tasks with exactly known optimal satisfaction probabilities, for fast tests.

The states are really continuous (float positions), but every move shifts a position by a
whole unit, so the fractional part of a coordinate never changes and the process seen at
the level of unit cells is a finite Markov decision process whose optimum is exact:

- :class:`Corridor`: 1-D, the gambler's-ruin formula.
- :class:`Room`: 2-D grid room with holes and a goal; value iteration on the cells.
- :func:`patrol`: a 2-D map with two regions ``a``, ``b`` and a hazard ``h``, for
  recurrence properties such as ``G F a & G F b`` (optimal probability 1).

:func:`optimal_probability` looks up the known optimum of a task and a formula.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.maps import Dynamics, MapEnv, MapSpec, NamedRegion
from ltlsynth.envs.regions import Box
from ltlsynth.envs.registry import load_env
from ltlsynth.errors import EnvError
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.rewrite import simplify

__all__ = [
    "REACH_AVOID",
    "Corridor",
    "Room",
    "formula_key",
    "optimal_probability",
    "patrol",
    "patrol_spec",
]

#: The formula the tasks are built for: reach the goal, never touch the hole.
REACH_AVOID = "F goal & G !hole"

# Offsets of a start point inside its cell: away from the cell's integer walls, so that the
# fractional part (which moves never change) keeps every boundary test strict.
_CELL_LO, _CELL_SPAN = 0.01, 0.98


def formula_key(formula: object) -> str:
    """Key a formula for the tables of known optima: the simplified parsed formula, printed.

    ``formula`` is a :class:`~ltlsynth.ltl.formula.Formula` or its text.  Keying by the
    parsed formula keeps apart texts that differ only in their parentheses (``G (a | b)`` and
    ``G a | b``); :func:`~ltlsynth.ltl.rewrite.simplify` puts ``&``/``|`` operands in a
    canonical order, so ``F goal & G !hole`` and ``(G !hole) & (F goal)`` share a key.  Equal
    keys mean equivalent formulas (simplification preserves the language), so a table entry
    never answers for a formula with another optimum.  ParseError for text that is not LTL.
    """
    f = formula if isinstance(formula, Formula) else parse(str(formula), source="<formula>")
    return str(simplify(f))


# ---------------------------------------------------------------------- sound interval kernels
# The grid envs move a state by whole units, so a box of states maps, piece by piece, to
# shifted copies of itself.  Each env describes a box by *pieces*: closed sub-boxes that
# cover it, each with the list of (shift, probability) outcomes every state of the piece
# shares (a piece is closed, so it may hold a few boundary points that in fact behave like
# a neighbouring piece; that only widens the bounds).  The bounds over a box are then the
# extremes over its pieces, and they are exact where the box is one piece, as a cell of a
# grid env holding the states a run can reach (``k + [0.01, 0.99]`` per coordinate) is.
Piece = tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, float]]]


def _successor_box_of(pieces: list[list[Piece]], d: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.empty((len(pieces), d))
    hi = np.empty((len(pieces), d))
    for m, ps in enumerate(pieces):
        los = [plo + sh for plo, _, outs in ps for sh, p in outs if p > 0]
        his = [phi + sh for _, phi, outs in ps for sh, p in outs if p > 0]
        lo[m] = np.min(los, axis=0)
        hi[m] = np.max(his, axis=0)
    return lo, hi


def _successor_pieces_of(
    pieces: list[list[Piece]], d: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    owner, los, his = [], [], []
    for m, ps in enumerate(pieces):
        for plo, phi, outs in ps:
            for sh, p in outs:
                if p > 0:
                    owner.append(m)
                    los.append(plo + sh)
                    his.append(phi + sh)
    return (
        np.array(owner, dtype=np.int64),
        np.array(los, dtype=np.float64).reshape(-1, d),
        np.array(his, dtype=np.float64).reshape(-1, d),
    )


def _kernel_of(
    pieces: list[list[Piece]], ptr: np.ndarray, cell_lo: np.ndarray, cell_hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bounds of the interface ``interval_kernel`` from the pieces of each source box."""
    ptr = np.asarray(ptr, dtype=np.int64)
    cl = np.asarray(cell_lo, dtype=np.float64)
    ch = np.asarray(cell_hi, dtype=np.float64)
    low = np.zeros(len(cl))
    up = np.zeros(len(cl))
    rest_low = np.zeros(len(pieces))
    rest_up = np.zeros(len(pieces))
    for m, ps in enumerate(pieces):
        a, b = int(ptr[m]), int(ptr[m + 1])
        lo_m = np.full(b - a, np.inf)
        up_m = np.zeros(b - a)
        rl, ru = np.inf, 0.0
        for plo, phi, outs in ps:
            p_in = np.zeros(b - a)  # mass surely inside the interior of each cell
            p_touch = np.zeros(b - a)  # mass that may land in the closed cell
            p_out = 0.0  # mass surely outside every closed candidate cell
            p_not_in = 0.0  # mass that may land outside every candidate interior
            for sh, p in outs:
                slo, shi = plo + sh, phi + sh
                inside = np.all((slo > cl[a:b]) & (shi < ch[a:b]), axis=1)
                touch = np.all((slo <= ch[a:b]) & (shi >= cl[a:b]), axis=1)
                p_in += p * inside
                p_touch += p * touch
                if not touch.any():
                    p_out += p
                if not inside.any():
                    p_not_in += p
            lo_m = np.minimum(lo_m, p_in)
            up_m = np.maximum(up_m, p_touch)
            rl = min(rl, p_out)
            ru = max(ru, p_not_in)
        low[a:b] = np.minimum(lo_m, 1.0)
        up[a:b] = np.minimum(up_m, 1.0)
        rest_low[m] = min(rl, 1.0)
        rest_up[m] = min(ru, 1.0)
    return low, up, rest_low, rest_up


def _boxes(lo: np.ndarray, hi: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(lo, dtype=np.float64).reshape(-1, d)
    hi = np.asarray(hi, dtype=np.float64).reshape(-1, d)
    if (
        lo.shape != hi.shape
        or bool((lo > hi).any())
        or not (np.isfinite(lo).all() and np.isfinite(hi).all())
    ):
        raise EnvError("boxes must be finite with lo <= hi")
    return lo, hi


class Corridor(LabelledEnv):
    r"""A 1-D corridor ``[0, L]`` with a hole at the left end and the goal at the right end.

    State ``x`` (a float).  ``goal`` holds for ``x >= L``, ``hole`` for ``x <= 0``; both ends
    are absorbing (the state no longer moves).  Actions: ``left``, ``right`` move by exactly
    1 in their direction with probability ``1 - p`` and by 1 the other way (a slip) with
    probability ``p``; ``stay`` keeps ``x``.  A run starts uniformly in the interior of cell
    ``c``: ``x0 in [c + 0.01, c + 0.99)``.

    **Exact optimum of** ``F goal & G !hole``.  Moves are ±1, so ``f = x - floor(x)`` (in
    ``(0, 1)``) never changes and ``k = floor(x)`` is a random walk on the integers from
    ``c``: ``hole`` iff ``k <= -1``, ``goal`` iff ``k >= L``.  Let ``q = max(p, 1 - p)`` be
    the best one-step chance of moving towards the goal and ``r = (1 - q) / q``.  The
    optimal value V(k) of hitting ``L`` before ``-1`` satisfies V(k) = max(q V(k+1) +
    (1-q) V(k-1), V(k)) (the second term is ``stay``, which never helps: staying forever
    never reaches the goal), with V(-1) = 0, V(L) = 1.  V is increasing in k, so the best
    move always maximises the chance of stepping up, and the walk is the gambler's ruin
    with up-probability q, a = c + 1 steps above the hole, N = L + 1 between the ends:

        V(c) = (1 - r^a) / (1 - r^N)   if q != 1/2,      V(c) = a / N   if q = 1/2.

    (Feller, An Introduction to Probability Theory, Vol. 1, XIV.2.)  The formula ``F goal``
    has the same optimum (the hole is absorbing and disjoint from the goal), and
    ``G !hole`` has optimum 1 (``stay`` forever).
    """

    state_dim = 1
    actions = ("left", "right", "stay")
    label_names = ("goal", "hole")

    def __init__(self, length: int = 6, slip: float = 0.2, start_cell: int = 2) -> None:
        if not (isinstance(length, int) and length >= 1):
            raise EnvError(f"corridor: length must be an integer >= 1, got {length!r}")
        if not (0.0 <= slip < 1.0):
            raise EnvError(f"corridor: slip must be in [0, 1), got {slip!r}")
        if not (isinstance(start_cell, int) and 0 <= start_cell < length):
            raise EnvError(f"corridor: start_cell must be in 0..{length - 1}, got {start_cell!r}")
        self.length = length
        self.slip = float(slip)
        self.start_cell = start_cell
        self.ref = "corridor"

    @property
    def start_state(self) -> np.ndarray | None:
        """None: the start is uniform in the interior of the start cell."""
        return None

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Every reachable state lies in ``[-1, L + 1]``."""
        return np.array([-1.0]), np.array([self.length + 1.0])

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        x = self.start_cell + _CELL_LO + _CELL_SPAN * rng.random(n)
        return x.reshape(n, 1)

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        x = np.asarray(states, dtype=np.float64).reshape(-1)
        a = np.asarray(actions, dtype=np.int64)
        direction = np.where(a == 0, -1.0, np.where(a == 1, 1.0, 0.0))
        slipped = rng.random(len(x)) < self.slip
        move = np.where(slipped, -direction, direction)
        done = (x <= 0.0) | (x >= self.length)
        return np.where(done, x, x + move).reshape(-1, 1)

    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        x = np.asarray(states, dtype=np.float64).reshape(-1)
        return np.stack([x >= self.length, x <= 0.0], axis=1)

    # ------------------------------------------------------------------ exact answers
    def exact_value(self, formula: object) -> float | None:
        """Return the optimal satisfaction probability of ``formula`` from the start, if known."""
        key = formula_key(formula)
        if key in (formula_key(REACH_AVOID), formula_key("F goal")):
            q = max(self.slip, 1.0 - self.slip)
            a, n = self.start_cell + 1, self.length + 1
            if q == 1.0:
                return 1.0
            r = (1.0 - q) / q
            if math.isclose(r, 1.0):
                return a / n
            return (1.0 - r**a) / (1.0 - r**n)
        if key == formula_key("G !hole"):
            return 1.0
        return None

    def bounded_value(self, formula: object, horizon: int) -> float | None:
        """Return the optimal probability of ``formula`` within ``horizon`` steps, if known.

        Dynamic programming on the integer walk: V_0 = [k = L], V_{t+1}(k) = q V_t(k+1) +
        (1 - q) V_t(k-1) on the interior (always moving towards the goal is optimal at every
        horizon for the same monotonicity reason as in the infinite case).
        """
        key = formula_key(formula)
        if key == formula_key("G !hole"):
            return 1.0
        if key not in (formula_key(REACH_AVOID), formula_key("F goal")):
            return None
        q = max(self.slip, 1.0 - self.slip)
        v = np.zeros(self.length + 2)  # index k + 1 for k = -1..L
        v[-1] = 1.0
        for _ in range(horizon):
            nv = v.copy()
            nv[1:-1] = q * v[2:] + (1.0 - q) * v[:-2]
            v = nv
        return float(v[self.start_cell + 1])

    def optimal_actions(self, states: np.ndarray, formula: object = REACH_AVOID) -> np.ndarray:
        """Return an optimal action for each state (for the formulas of :meth:`exact_value`)."""
        n = len(np.asarray(states).reshape(-1))
        if formula_key(formula) == formula_key("G !hole"):
            return np.full(n, 2, dtype=np.int64)
        return np.full(n, 1 if self.slip <= 0.5 else 0, dtype=np.int64)

    # ------------------------------------------------------------------ sound kernels
    #: Every successor of a box lies in :meth:`successor_box` (no unbounded noise), so the
    #: sound abstraction may shrink a cell to the hull of what can reach it.
    successor_box_exact = True

    def start_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The closed hull of the start distribution's support."""
        c = self.start_cell
        return np.array([c + _CELL_LO]), np.array([c + _CELL_LO + _CELL_SPAN])

    def sound_grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(origin, cell size, counts)``: the unit cells ``[k, k + 1]``, ``k = -1..L``."""
        return np.array([-1.0]), np.array([1.0]), np.array([self.length + 2])

    def _pieces(self, lo: np.ndarray, hi: np.ndarray, action: int) -> list[list[Piece]]:
        d = {0: -1.0, 1: 1.0}.get(int(action), 0.0)
        L = float(self.length)
        out: list[list[Piece]] = []
        for (a,), (b,) in zip(lo, hi, strict=True):
            ps: list[Piece] = []
            stay = [(np.zeros(1), 1.0)]
            if a <= 0.0:
                ps.append((np.array([a]), np.array([min(b, 0.0)]), stay))
            if b >= L:
                ps.append((np.array([max(a, L)]), np.array([b]), stay))
            if b > 0.0 and a < L:
                mlo, mhi = np.array([max(a, 0.0)]), np.array([min(b, L)])
                if d == 0.0:
                    ps.append((mlo, mhi, stay))
                else:
                    outs = [(np.array([d]), 1.0 - self.slip), (np.array([-d]), self.slip)]
                    ps.append((mlo, mhi, outs))
            out.append(ps)
        return out

    def successor_box(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """A box holding every successor of every state of each box (moves are +-1)."""
        lo, hi = _boxes(lo, hi, 1)
        return _successor_box_of(self._pieces(lo, hi, action), 1)

    def successor_pieces(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(owner, lo, hi)``: boxes whose union holds every successor of box ``owner``
        (one per piece and outcome; finer than the one :meth:`successor_box`)."""
        lo, hi = _boxes(lo, hi, 1)
        return _successor_pieces_of(self._pieces(lo, hi, action), 1)

    def interval_kernel(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        action: int,
        ptr: np.ndarray,
        cell_lo: np.ndarray,
        cell_hi: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sound bounds on moving from each box into each candidate cell (the interface of
        :mod:`ltlsynth.envs.base`); exact for a box inside one unit cell's interior."""
        lo, hi = _boxes(lo, hi, 1)
        return _kernel_of(self._pieces(lo, hi, action), ptr, cell_lo, cell_hi)

    def box_labels(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(must, may)``: ``goal`` is ``x >= L``, ``hole`` is ``x <= 0`` on a closed box."""
        lo, hi = _boxes(lo, hi, 1)
        a, b = lo[:, 0], hi[:, 0]
        L = float(self.length)
        must = np.stack([a >= L, b <= 0.0], axis=1)
        may = np.stack([b >= L, a <= 0.0], axis=1)
        return must, may

    def __repr__(self) -> str:
        return f"Corridor(length={self.length}, slip={self.slip}, start_cell={self.start_cell})"


class Room(LabelledEnv):
    """A 2-D room of ``width x height`` unit cells with hole cells and goal cells.

    State ``(x, y)`` (floats); its cell is ``(floor x, floor y)``.  Actions ``left``,
    ``right``, ``up``, ``down`` move by exactly 1 in their direction with probability
    ``1 - p`` and to each perpendicular direction with probability ``p / 2``; a move that
    would leave the room keeps the state (the wall); ``stay`` keeps the state.  Hole and goal
    cells are absorbing.  A run starts uniformly in the interior of the start cell.

    The optimum of ``F goal & G !hole`` is the maximal probability of reaching a goal cell
    before a hole cell in the finite cell MDP (moves keep the fractional offsets): computed
    by value iteration from 0 (which converges to the least fixed point, the maximal
    reachability probability; Puterman, Markov Decision Processes, 7.2) until the change is
    below 1e-15, then the greedy policy (without ``stay``, which never helps a reachability
    objective) is evaluated exactly by a linear solve.

    The default room is a river of holes across row 2 with one bridge cell ``(2, 2)``, the
    goal in the far corner ``(4, 4)`` and the start in ``(0, 0)``: stepping off the bridge
    (moving up from ``(2, 2)``) slips sideways into the river with probability ``p``, and
    every other step can be made safe, so the optimum is exactly ``1 - p`` (0.8 for the
    default ``p = 0.2``), which value iteration reproduces.  :meth:`bounded_value` gives
    the optimum of the H-step bounded property (within 1e-5 of it for H = 50).
    """

    state_dim = 2
    actions = ("left", "right", "up", "down", "stay")
    label_names = ("goal", "hole")
    _MOVES = np.array([[-1, 0], [1, 0], [0, 1], [0, -1], [0, 0]], dtype=np.int64)

    def __init__(
        self,
        width: int = 5,
        height: int = 5,
        holes: Sequence[tuple[int, int]] = ((0, 2), (1, 2), (3, 2), (4, 2)),
        goals: Sequence[tuple[int, int]] = ((4, 4),),
        start: tuple[int, int] = (0, 0),
        slip: float = 0.2,
    ) -> None:
        if not (width >= 1 and height >= 1):
            raise EnvError(f"room: width and height must be >= 1, got {width} x {height}")
        if not (0.0 <= slip < 1.0):
            raise EnvError(f"room: slip must be in [0, 1), got {slip!r}")
        cells = {*map(tuple, holes), *map(tuple, goals), tuple(start)}
        for c in cells:
            if not (0 <= c[0] < width and 0 <= c[1] < height):
                raise EnvError(f"room: cell {c} lies outside the {width} x {height} room")
        if set(map(tuple, holes)) & set(map(tuple, goals)):
            raise EnvError("room: a cell cannot be both a hole and a goal")
        self.width, self.height = int(width), int(height)
        self.holes = tuple(tuple(map(int, h)) for h in holes)
        self.goals = tuple(tuple(map(int, g)) for g in goals)
        self.start = (int(start[0]), int(start[1]))
        self.slip = float(slip)
        self.ref = "room"
        self._hole = np.zeros((self.width, self.height), dtype=bool)
        self._goal = np.zeros((self.width, self.height), dtype=bool)
        for i, j in self.holes:
            self._hole[i, j] = True
        for i, j in self.goals:
            self._goal[i, j] = True
        self._value: np.ndarray | None = None
        self._policy: np.ndarray | None = None

    @property
    def start_state(self) -> np.ndarray | None:
        """None: the start is uniform in the interior of the start cell."""
        return None

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The room ``[0, width] x [0, height]``."""
        return np.zeros(2), np.array([float(self.width), float(self.height)])

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.asarray(self.start, dtype=np.float64) + _CELL_LO + _CELL_SPAN * rng.random((n, 2))

    def _cells(self, s: np.ndarray) -> np.ndarray:
        c = np.floor(s).astype(np.int64)
        np.clip(c[:, 0], 0, self.width - 1, out=c[:, 0])
        np.clip(c[:, 1], 0, self.height - 1, out=c[:, 1])
        return c

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        s = np.asarray(states, dtype=np.float64).reshape(-1, 2)
        a = np.asarray(actions, dtype=np.int64)
        u = rng.random(len(s))
        # 0: as intended, 1/2: the two perpendicular directions (swap the components).
        move = self._MOVES[a].copy()
        perp = move[:, ::-1].copy()
        side1 = (u >= 1.0 - self.slip) & (u < 1.0 - self.slip / 2)
        side2 = u >= 1.0 - self.slip / 2
        move[side1] = perp[side1]
        move[side2] = -perp[side2]
        c = self._cells(s)
        dst = c + move
        inside = (
            (dst[:, 0] >= 0)
            & (dst[:, 0] < self.width)
            & (dst[:, 1] >= 0)
            & (dst[:, 1] < self.height)
        )
        absorbed = self._hole[c[:, 0], c[:, 1]] | self._goal[c[:, 0], c[:, 1]]
        ok = inside & ~absorbed
        return s + move * ok[:, None]

    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        c = self._cells(np.asarray(states, dtype=np.float64).reshape(-1, 2))
        return np.stack([self._goal[c[:, 0], c[:, 1]], self._hole[c[:, 0], c[:, 1]]], axis=1)

    # ------------------------------------------------------------------ exact answers
    def cell_transitions(self) -> np.ndarray:
        """Return ``P[a, i, j]``: the cell MDP (cells numbered ``x * height + y``)."""
        w, h, p = self.width, self.height, self.slip
        n = w * h
        P = np.zeros((len(self.actions), n, n))
        for a, mv in enumerate(self._MOVES):
            outcomes = (
                [(mv, 1.0)]
                if not mv.any()
                else [(mv, 1 - p), (mv[::-1], p / 2), (-mv[::-1], p / 2)]
            )
            for x in range(w):
                for y in range(h):
                    i = x * h + y
                    if self._hole[x, y] or self._goal[x, y]:
                        P[a, i, i] = 1.0
                        continue
                    for d, pr in outcomes:
                        tx, ty = x + d[0], y + d[1]
                        j = tx * h + ty if (0 <= tx < w and 0 <= ty < h) else i
                        P[a, i, j] += pr
        return P

    def _solve(self) -> tuple[np.ndarray, np.ndarray]:
        if self._value is not None and self._policy is not None:
            return self._value, self._policy
        P = self.cell_transitions()[:4]  # stay never helps reachability
        goal = self._goal.reshape(-1)
        hole = self._hole.reshape(-1)
        v = goal.astype(np.float64)
        for _ in range(100_000):
            q = P @ v  # (actions, cells)
            nv = np.where(goal, 1.0, np.where(hole, 0.0, q.max(axis=0)))
            if np.max(np.abs(nv - v)) < 1e-15:
                v = nv
                break
            v = nv
        policy = _proper_greedy(P, v, goal)
        # exact evaluation of the greedy policy: v = P_pi v on transient cells, fixed ends
        n = len(v)
        Ppi = P[policy, np.arange(n), :]
        trans = ~(goal | hole)
        A = np.eye(n) - np.where(trans[:, None], Ppi, 0.0)
        b = goal.astype(np.float64)
        exact = np.linalg.solve(A, b)
        self._value = exact.reshape(self.width, self.height)
        self._policy = policy.reshape(self.width, self.height)
        self._vi_value = v.reshape(self.width, self.height)
        return self._value, self._policy

    def bounded_value(self, formula: object, horizon: int) -> float | None:
        """Return the optimal probability of ``formula`` within ``horizon`` steps, if known.

        Finite-horizon value iteration on the cells (the optimal policy may depend on time).
        """
        key = formula_key(formula)
        if key not in (formula_key(REACH_AVOID), formula_key("F goal")):
            return 1.0 if key == formula_key("G !hole") and self.start not in self.holes else None
        P = self.cell_transitions()[:4]
        goal = self._goal.reshape(-1)
        hole = self._hole.reshape(-1)
        v = goal.astype(np.float64)
        for _ in range(horizon):
            v = np.where(goal, 1.0, np.where(hole, 0.0, (P @ v).max(axis=0)))
        return float(v.reshape(self.width, self.height)[self.start])

    def cell_values(self) -> np.ndarray:
        """Return the optimal value of ``F goal & G !hole`` per cell, shape (width, height)."""
        return self._solve()[0].copy()

    def exact_value(self, formula: object) -> float | None:
        """Return the optimal satisfaction probability of ``formula`` from the start, if known."""
        key = formula_key(formula)
        if key in (formula_key(REACH_AVOID), formula_key("F goal")):
            return float(self._solve()[0][self.start])
        if key == formula_key("G !hole"):
            return 0.0 if self.start in self.holes else 1.0
        return None

    def optimal_actions(self, states: np.ndarray, formula: object = REACH_AVOID) -> np.ndarray:
        """Return an optimal action for each state (for the formulas of :meth:`exact_value`)."""
        c = self._cells(np.asarray(states, dtype=np.float64).reshape(-1, 2))
        if formula_key(formula) == formula_key("G !hole"):
            return np.full(len(c), 4, dtype=np.int64)
        policy = self._solve()[1]
        return policy[c[:, 0], c[:, 1]].astype(np.int64)

    # ------------------------------------------------------------------ sound kernels
    #: Every successor of a box lies in :meth:`successor_box` (see :class:`Corridor`).
    successor_box_exact = True

    def start_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The closed hull of the start distribution's support."""
        c = np.asarray(self.start, dtype=np.float64)
        return c + _CELL_LO, c + _CELL_LO + _CELL_SPAN

    def sound_grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(origin, cell size, counts)``: the room's unit cells."""
        return np.zeros(2), np.ones(2), np.array([self.width, self.height])

    def _pieces(self, lo: np.ndarray, hi: np.ndarray, action: int) -> list[list[Piece]]:
        mv = self._MOVES[int(action)]
        p = self.slip
        outcomes = (
            [(mv, 1.0)] if not mv.any() else [(mv, 1 - p), (mv[::-1], p / 2), (-mv[::-1], p / 2)]
        )
        w, h = self.width, self.height
        out: list[list[Piece]] = []
        for a, b in zip(lo, hi, strict=True):
            # the unit cells the closed box touches (labels and walls follow floor, clipped)
            i0 = int(np.clip(np.floor(a[0]), 0, w - 1))
            i1 = int(np.clip(np.floor(b[0]), 0, w - 1))
            j0 = int(np.clip(np.floor(a[1]), 0, h - 1))
            j1 = int(np.clip(np.floor(b[1]), 0, h - 1))
            ps: list[Piece] = []
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    clo = np.array([a[0] if i == i0 else i, a[1] if j == j0 else j], float)
                    chi = np.array([b[0] if i == i1 else i + 1, b[1] if j == j1 else j + 1], float)
                    absorbed = self._hole[i, j] or self._goal[i, j]
                    acc: dict[tuple[int, int], float] = {}
                    for d, pr in outcomes:
                        tx, ty = i + int(d[0]), j + int(d[1])
                        ok = (0 <= tx < w and 0 <= ty < h) and not absorbed
                        key = (int(d[0]), int(d[1])) if ok else (0, 0)
                        acc[key] = acc.get(key, 0.0) + pr
                    outs = [(np.array(k, dtype=np.float64), v) for k, v in acc.items()]
                    ps.append((clo, chi, outs))
            out.append(ps)
        return out

    def successor_box(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """A box holding every successor of every state of each box."""
        lo, hi = _boxes(lo, hi, 2)
        return _successor_box_of(self._pieces(lo, hi, action), 2)

    def successor_pieces(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(owner, lo, hi)``: boxes whose union holds every successor of box ``owner``
        (one per piece and outcome; finer than the one :meth:`successor_box`)."""
        lo, hi = _boxes(lo, hi, 2)
        return _successor_pieces_of(self._pieces(lo, hi, action), 2)

    def interval_kernel(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        action: int,
        ptr: np.ndarray,
        cell_lo: np.ndarray,
        cell_hi: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sound bounds on moving from each box into each candidate cell (the interface of
        :mod:`ltlsynth.envs.base`); exact for a box inside one unit cell's interior."""
        lo, hi = _boxes(lo, hi, 2)
        return _kernel_of(self._pieces(lo, hi, action), ptr, cell_lo, cell_hi)

    def box_labels(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(must, may)`` over the unit cells a closed box touches (floor, clipped)."""
        lo, hi = _boxes(lo, hi, 2)
        must = np.zeros((len(lo), 2), dtype=bool)
        may = np.zeros((len(lo), 2), dtype=bool)
        for m, (a, b) in enumerate(zip(lo, hi, strict=True)):
            i0, i1 = (int(np.clip(np.floor(v), 0, self.width - 1)) for v in (a[0], b[0]))
            j0, j1 = (int(np.clip(np.floor(v), 0, self.height - 1)) for v in (a[1], b[1]))
            g = self._goal[i0 : i1 + 1, j0 : j1 + 1]
            hl = self._hole[i0 : i1 + 1, j0 : j1 + 1]
            must[m] = [g.all(), hl.all()]
            may[m] = [g.any(), hl.any()]
        return must, may

    def __repr__(self) -> str:
        return f"Room({self.width} x {self.height}, holes={self.holes}, goals={self.goals})"


def _proper_greedy(P: np.ndarray, v: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Pick, among the value-optimal actions, one that makes progress towards the goal.

    Greedy choice alone can loop (e.g. pushing against a wall ties with moving on when
    the value is 1).  Rank the cells backwards from the goal over the optimal actions'
    positive-probability edges and let each cell take the optimal action most likely to
    reach a cell of smaller rank (Baier & Katoen, Principles of Model Checking, 10.6.1);
    preferring the likeliest step keeps the policy fast (no waiting for a lucky slip).
    """
    q = P @ v
    optimal = q >= q.max(axis=0) - 1e-12  # (actions, cells)
    policy = np.argmax(q, axis=0)
    ranked = goal.copy()
    while True:
        mass = np.where(optimal, P[:, :, ranked].sum(axis=2), 0.0)  # (actions, cells)
        new = (mass > 0).any(axis=0) & ~ranked
        if not new.any():
            break
        idx = np.flatnonzero(new)
        policy[idx] = np.argmax(mass[:, idx], axis=0)  # the likeliest step down the ranks
        ranked |= new
    return policy


def patrol_spec() -> MapSpec:
    """Return the patrol map: regions ``a`` (west) and ``b`` (east), hazard ``h`` between.

    Area 10 x 4; moves go a uniform distance in (0, 1] in their direction (no noise; the
    boundary clips); ``h`` is a wall ``[4.5, 5.5] x [0, 2.5]`` with a pass above it.  The
    optimal probability of ``G F a & G F b`` (and of ``G F a & G F b & G !h``) is 1: a
    policy that shuttles between the two regions through the pass, never entering ``h``,
    reaches each region again within finitely many steps with probability 1, since every
    step advances a uniform (0, 1] distance (so a finite-length route is completed with
    probability 1 and with no chance of straying: directions are exact).
    """
    return MapSpec(
        width=10.0,
        height=4.0,
        regions=(
            NamedRegion("a", Box((0.5, 1.0), (2.0, 3.0)), ("a",)),
            NamedRegion("b", Box((8.0, 1.0), (9.5, 3.0)), ("b",)),
            NamedRegion("h", Box((4.5, 0.0), (5.5, 2.5)), ("h",)),
        ),
        dynamics=Dynamics(step="uniform", step_max=1.0, stay_radius=0.01, boundary="clip"),
        start_point=(1.25, 2.0),
        unit="m",
        name="patrol",
        description="shuttle between a and b through the pass above the hazard h",
    )


def patrol() -> MapEnv:
    """Return the patrol task as a :class:`MapEnv` (see :func:`patrol_spec`)."""
    env = MapEnv(patrol_spec(), ref="patrol")
    return env


_PATROL_OPTIMA = {
    formula_key(f): 1.0
    for f in ("G F a & G F b", "G F a & G F b & G !h", "F a & F b", "G !h", "F (a & F b)")
}


def optimal_probability(env: LabelledEnv | str, formula: object) -> float:
    """Return the known optimal satisfaction probability of ``formula`` on a small task.

    ``env`` is a task object or a registry name (``corridor``, ``room``, ``patrol`` with their
    default parameters).  EnvError when the optimum is not known.
    """
    if isinstance(env, str):
        env = load_env(env)
    hook = getattr(env, "exact_value", None)
    value = hook(formula) if callable(hook) else None
    if value is None and env.ref == "patrol":
        value = _PATROL_OPTIMA.get(formula_key(formula))
    if value is None:
        raise EnvError(f"no known optimal probability of {formula!s} on {env.ref or env!r}")
    return float(value)
