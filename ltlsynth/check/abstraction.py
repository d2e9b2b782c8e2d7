"""A grid abstraction of an environment and the exact figures on it: optimum and policy value.

The state box of the environment (``env.bounds()``; the map's area for a
:class:`~ltlsynth.envs.maps.MapEnv`) is cut into cubes of side ``cell``.  For every cell and
action the successor-cell distribution is *estimated* by sampling the simulator:
``samples`` points drawn uniformly in the cell, each stepped once with ``env.step_batch``
(one seeded :class:`numpy.random.Generator`), the frequencies of the successor cells taken
as the probabilities (or exactly, where the environment exposes its cell kernel and the
grid is that kernel's grid: :class:`~ltlsynth.envs.tasks.Room` with unit cells).  A cell's
label is the label of its **centre**; a cell whose samples do not all carry that label is
*mixed* (the fraction of mixed cells is reported: where it is large, the abstraction
misreads the property).  The start distribution is the distribution
of the cells of ``env.reset_batch`` draws.

On this finite MDP and its product with the policy's LDBA (:mod:`ltlsynth.check.mdp`):

* the **optimum**: the maximal probability of reaching an accepting end component, by the
  LP in cvxpy (``max_ec_probability(..., method="lp")``), which is the abstraction's maximal
  probability of φ when the LDBA is good for MDPs;
* the **policy value**: the learned policy read on the abstraction (its action at each
  cell's centre, or the most frequent action over the cell's samples, for every automaton
  state), the Markov chain it induces on the product, and the probability that the product
  run is accepting (a lower bound on the probability that the chain's traces satisfy φ,
  equal to it when the automaton has no jumps);
* where stormpy is installed, Storm's numbers for both: ``Pmax=? [φ]`` on the abstract MDP
  with Storm's own automaton (an independent check of the product, the end components and
  the LP), and the acceptance probability of the policy's product chain.

These are **figures of the abstraction, not guarantees for the continuous system**: the
transition probabilities are estimates, a cell lumps states that the dynamics and the
labelling tell apart, and the policy is read at a few points of each cell.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ltlsynth.check import prism  # by module: tests stand in for Storm there
from ltlsynth.check.mdp import (
    FiniteMDP,
    ProductMDP,
    accepting_states,
    max_reachability,
    policy_probability,
)
from ltlsynth.check.mdp import product as build_product
from ltlsynth.errors import CheckError, LtlsynthError
from ltlsynth.ltl import formula as Fm
from ltlsynth.ltl.parser import parse

if TYPE_CHECKING:
    from ltlsynth.envs.base import LabelledEnv
    from ltlsynth.ltl.formula import Formula
    from ltlsynth.product import Product

__all__ = [
    "DEFAULT_SAMPLES",
    "MAX_CELLS",
    "MAX_PRODUCT_STATES",
    "AbstractionResult",
    "Grid",
    "GridAbstraction",
    "abstract",
    "check_abstraction",
    "policy_choices",
]

#: Samples per (cell, action) unless told otherwise.
DEFAULT_SAMPLES = 64
#: The most grid cells an abstraction may have.
MAX_CELLS = 1_000_000
#: The most product states the exact figures are computed on.
MAX_PRODUCT_STATES = 200_000
#: Draws of the start distribution (when the start is not a fixed point).
START_SAMPLES = 4096
#: Storm and ltlsynth may differ by this much (Storm's default precision is 1e-6, relative).
STORM_TOLERANCE = 1e-4
#: Points stepped per call of ``env.step_batch`` (bounds the memory).
CHUNK = 1 << 18

Act = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class Grid:
    """Cubes of side ``cell`` covering the box ``[lo, hi]`` (cells numbered row-major)."""

    lo: np.ndarray
    hi: np.ndarray
    cell: float

    @property
    def shape(self) -> tuple[int, ...]:
        """Cells along each axis."""
        return tuple(
            max(1, math.ceil((h - lo) / self.cell - 1e-9))
            for lo, h in zip(self.lo, self.hi, strict=True)
        )

    @property
    def num_cells(self) -> int:
        """The number of cells."""
        return int(np.prod(self.shape))

    def index(self, points: np.ndarray) -> np.ndarray:
        """The cell of each point (points outside the box go to the nearest cell)."""
        p = np.asarray(points, dtype=np.float64).reshape(len(points), -1)
        ijk = np.floor((p - self.lo) / self.cell).astype(np.int64)
        shape = np.array(self.shape)
        np.clip(ijk, 0, shape - 1, out=ijk)
        return np.ravel_multi_index(tuple(ijk.T), self.shape).astype(np.int64)

    def corners(self, cells: np.ndarray) -> np.ndarray:
        """The lower corner of each cell."""
        ijk = np.stack(np.unravel_index(np.asarray(cells, dtype=np.int64), self.shape), axis=1)
        return self.lo + ijk * self.cell

    def sides(self, corners: np.ndarray) -> np.ndarray:
        """The side lengths of the cells with these corners, cut to the box (the last cells
        of an axis whose length is not a multiple of ``cell`` are shorter)."""
        return np.minimum(self.cell, self.hi - corners)

    def centres(self, cells: np.ndarray | None = None) -> np.ndarray:
        """The centre of each cell's part inside the box (all cells when ``cells`` is None)."""
        c = np.arange(self.num_cells) if cells is None else cells
        lo = self.corners(c)
        return lo + self.sides(lo) / 2

    def uniform(self, cells: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One uniform point in each of ``cells``, inside the box."""
        lo = self.corners(cells)
        return lo + rng.random(lo.shape) * self.sides(lo)


@dataclass(frozen=True, eq=False)
class GridAbstraction:
    """The abstract MDP of an environment (see the module docstring) and its grid.

    ``mdp`` has one state per cell, one choice per environment action (in the env's order),
    labels over ``env.label_names``; ``mixed[c]`` says whether cell ``c``'s samples disagree
    with its centre's label; ``kernel`` whether the probabilities were sampled or are the
    environment's exact ones.
    """

    grid: Grid
    mdp: FiniteMDP
    mixed: np.ndarray
    samples: int
    seconds: float
    kernel: Literal["sampled", "exact"] = "sampled"


def _box(env: LabelledEnv, cell: float) -> Grid:
    if not (isinstance(cell, int | float) and math.isfinite(cell) and cell > 0):
        raise CheckError(f"abstraction: the cell size must be a positive number, not {cell!r}")
    bounds = getattr(env, "bounds", None)
    if not callable(bounds):
        raise CheckError(
            f"abstraction: environment {env.ref or env!r} has no bounds(), so no grid covers it"
        )
    lo, hi = (np.asarray(b, dtype=np.float64).reshape(-1) for b in bounds())
    if lo.shape != (env.state_dim,) or hi.shape != lo.shape:
        raise CheckError("abstraction: bounds() does not match the state dimension")
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or bool((hi <= lo).any()):
        raise CheckError(
            "abstraction: the environment's state box is unbounded or empty (e.g. Gaussian "
            "noise with an absorbing boundary), so no finite grid covers it"
        )
    return Grid(lo, hi, float(cell))


def _bits(labels: np.ndarray) -> np.ndarray:
    lab = np.asarray(labels, dtype=bool)
    return (lab.astype(np.int64) << np.arange(lab.shape[1], dtype=np.int64)).sum(axis=1)


def abstract(
    env: LabelledEnv,
    *,
    cell: float,
    samples: int = DEFAULT_SAMPLES,
    seed: int | np.random.Generator = 0,
    max_cells: int = MAX_CELLS,
    exact: bool = True,
) -> GridAbstraction:
    """Build the grid abstraction of ``env`` by sampling its simulator (module docstring).

    With ``exact`` and an environment that exposes its cell kernel (``cell_transitions()``,
    ``P[a, i, j]`` over unit cells numbered ``x * height + y``, as
    :class:`~ltlsynth.envs.tasks.Room` does) on exactly that grid, the kernel is taken
    from the environment instead of estimated (the samples then only find mixed cells).
    """
    t0 = time.perf_counter()
    if not (isinstance(samples, int) and samples >= 1):
        raise CheckError(f"abstraction: samples must be a positive integer, not {samples!r}")
    grid = _box(env, cell)
    n = grid.num_cells
    if n > max_cells:
        raise CheckError(
            f"abstraction: {n} cells of side {cell} exceed the limit of {max_cells} "
            "(use a larger cell, or raise max_cells)"
        )
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    k = env.num_actions
    if k < 1:
        raise CheckError("abstraction: the environment has no actions")
    centre_bits = _bits(env.labels_batch(grid.centres()))
    mixed = np.zeros(n, dtype=bool)
    kernel = _exact_kernel(env, grid) if exact else None
    # Rows (cell, action) in order; each sample's successor cell is counted per row.
    pairs_per_chunk = max(1, CHUNK // samples)
    rows_all = n * k
    codes_parts: list[np.ndarray] = []
    count_parts: list[np.ndarray] = []
    for r0 in range(0, rows_all, pairs_per_chunk):
        rows = np.arange(r0, min(rows_all, r0 + pairs_per_chunk), dtype=np.int64)
        rr = np.repeat(rows, samples)
        cells, actions = rr // k, rr % k
        pts = grid.uniform(cells, rng)
        lab = _bits(env.labels_batch(pts))
        bad = lab != centre_bits[cells]
        mixed[cells[bad]] = True
        if kernel is not None:
            continue
        nxt = np.asarray(env.step_batch(pts, actions, rng), dtype=np.float64)
        if not np.isfinite(nxt).all():
            raise CheckError("abstraction: the simulator returned a non-finite state")
        succ = grid.index(nxt)
        u, c = np.unique(rr * n + succ, return_counts=True)
        codes_parts.append(u)
        count_parts.append(c)
    if kernel is None:
        # Chunks hold consecutive rows, so the concatenated codes stay sorted by row.
        codes = np.concatenate(codes_parts)
        prob = np.concatenate(count_parts) / float(samples)
        row = codes // n
        succ = codes % n
    else:
        # kernel[a, i, j] -> rows i * k + a, successors in increasing j
        flat = kernel.transpose(1, 0, 2).reshape(rows_all, n)
        row, succ = np.nonzero(flat)
        prob = flat[row, succ]
    ptr = np.concatenate([[0], np.cumsum(np.bincount(row, minlength=rows_all))])
    # Start distribution over cells.
    start_state = getattr(env, "start_state", None)
    if start_state is not None:
        init = int(grid.index(np.asarray(start_state, dtype=np.float64).reshape(1, -1))[0])
        start = None
    else:
        s0 = np.asarray(env.reset_batch(START_SAMPLES, rng), dtype=np.float64)
        c0 = np.bincount(grid.index(s0), minlength=n).astype(np.float64)
        start = c0 / c0.sum()
        init = int(np.argmax(c0))
        if int((c0 > 0).sum()) == 1:
            start = None
    mdp = FiniteMDP(
        np.arange(0, rows_all + 1, k, dtype=np.int64),
        ptr,
        succ,
        prob,
        centre_bits,
        tuple(env.label_names),
        init,
        np.tile(np.arange(k, dtype=np.int64), n),
        tuple(env.actions),
        start,
    )
    return GridAbstraction(
        grid,
        mdp,
        mixed,
        samples,
        time.perf_counter() - t0,
        "sampled" if kernel is None else "exact",
    )


def _exact_kernel(env: LabelledEnv, grid: Grid) -> np.ndarray | None:
    """The environment's own cell kernel when the grid is its unit-cell grid, else None."""
    hook = getattr(env, "cell_transitions", None)
    width, height = getattr(env, "width", None), getattr(env, "height", None)
    if not callable(hook) or not isinstance(width, int) or not isinstance(height, int):
        return None
    if grid.cell != 1.0 or grid.shape != (width, height) or bool(grid.lo.any()):
        return None
    P = np.asarray(hook(), dtype=np.float64)
    if P.shape != (env.num_actions, grid.num_cells, grid.num_cells):
        return None
    return P


def policy_choices(
    ab: GridAbstraction,
    pmdp: ProductMDP,
    act: Act,
    *,
    how: Literal["centre", "majority"] = "centre",
    rng: np.random.Generator | None = None,
    points: int = 16,
) -> np.ndarray:
    """Return the local choice of every product state under the policy ``act(states, qs)``.

    ``act`` returns product actions (environment actions, then ``num_env_actions + i`` for
    the ``i``-th jump of ``q``, as :class:`~ltlsynth.product.Product` numbers them).  ``how``:
    the action at the cell's centre, or the most frequent action over ``points`` uniform
    points of the cell.  The start state takes no initial jump (as
    :meth:`Product.reset <ltlsynth.product.Product.reset>` does by default), the sink its
    only choice.  A jump the automaton state lacks is a :class:`CheckError`.
    """
    x = np.flatnonzero(pmdp.s_of >= 0)
    cells = pmdp.s_of[x]
    qs = pmdp.q_of[x]
    if how == "centre":
        acts = np.asarray(act(ab.grid.centres(cells), qs), dtype=np.int64).reshape(-1)
    elif how == "majority":
        rng = rng if rng is not None else np.random.default_rng(0)
        votes = []
        for _ in range(points):
            votes.append(np.asarray(act(ab.grid.uniform(cells, rng), qs), dtype=np.int64))
        v = np.stack(votes, axis=1)
        top = int(v.max()) + 1 if v.size else 1
        counts = np.zeros((len(x), top), dtype=np.int64)
        np.add.at(counts, (np.repeat(np.arange(len(x)), points), v.reshape(-1)), 1)
        acts = np.argmax(counts, axis=1)
    else:
        raise CheckError(f"unknown policy reading {how!r} (centre or majority)")
    if acts.shape != (len(x),):
        raise CheckError("the policy returned the wrong number of actions")
    m = pmdp.mdp
    k = np.diff(m.row_groups)
    choice = np.zeros(m.num_states, dtype=np.int64)
    # A cell state's rows are its n_env environment actions in order (see abstract()), then
    # its jumps in order, so a product action is its own local choice index.
    local = acts
    if bool((acts < 0).any()) or bool((local >= k[x]).any()):
        bad = int(np.flatnonzero((acts < 0) | (local >= k[x]))[0])
        raise CheckError(
            f"the policy chose action {int(acts[bad])} in automaton state {int(qs[bad])}, "
            "which has no such action"
        )
    choice[x] = local
    return choice


@dataclass(frozen=True)
class AbstractionResult:
    """The figures of a grid abstraction (module docstring); all probabilities in [0, 1].

    ``mixed_cells`` is the *fraction* of cells whose samples carry another label than the
    centre; ``kernel`` is ``"sampled"`` or ``"exact"``; ``optimum`` the LP's maximal
    satisfaction probability, ``optimum_vi`` value iteration's (the two agree to ~1e-6);
    ``policy_value`` the policy's; ``storm_*`` Storm's (None without stormpy or with
    ``storm=False``; ``storm_error`` says why when Storm was tried and failed); ``seconds``
    the wall time of it all; ``sentence`` the report's summary (it flags a disagreement
    with Storm beyond ``1e-4``).
    """

    cell: float
    cells: int
    mixed_cells: float
    samples: int
    kernel: str
    productstates: int
    optimum: float
    optimum_vi: float
    policy_value: float
    storm_optimum: float | None
    storm_policy: float | None
    seconds: float
    sentence: str
    storm_error: str | None = None

    @property
    def gap(self) -> float:
        """How far the policy is from the abstraction's optimum (optimum - policy value)."""
        return self.optimum - self.policy_value

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of every field (and the gap)."""
        return {
            "cell": self.cell,
            "cells": self.cells,
            "mixed_cells": self.mixed_cells,
            "samples": self.samples,
            "kernel": self.kernel,
            "productstates": self.productstates,
            "optimum": self.optimum,
            "optimum_vi": self.optimum_vi,
            "policy_value": self.policy_value,
            "gap": self.gap,
            "storm_optimum": self.storm_optimum,
            "storm_policy": self.storm_policy,
            "seconds": self.seconds,
            "sentence": self.sentence,
            "storm_error": self.storm_error,
        }


def _sentence(
    cell: float,
    cells: int,
    mixed: float,
    how: str,
    opt: float,
    pol: float,
    storm_opt: float | None,
    storm_pol: float | None,
    storm_error: str | None,
) -> str:
    gap = opt - pol
    if abs(gap) < 1e-9:  # rounding of the two solvers, not a policy better than optimal
        gap = 0.0
    text = (
        f"On a grid abstraction of {cells} cells of side {cell:g} ({how}; {mixed:.1%} of the "
        f"cells have a non-constant label), the maximal probability of the property is "
        f"{opt:.4f} and the policy reaches {pol:.4f} (a gap of {gap:.4f})"
    )
    if storm_opt is not None and storm_pol is not None:
        text += f"; Storm gives {storm_opt:.4f} and {storm_pol:.4f}"
        off = max(abs(storm_opt - opt), abs(storm_pol - pol))
        if off > STORM_TOLERANCE:
            text += (
                f" — a disagreement of {off:.2g} beyond Storm's precision, so one of the "
                "two computations is wrong"
            )
    elif storm_error is not None:
        text += f"; the Storm cross-check failed ({storm_error})"
    return (
        text + ". These are figures of the abstraction, not guarantees for the continuous system."
    )


def _formula_of(product: Product, formula: Formula | str | None) -> Formula | None:
    if formula is not None:
        return parse(formula) if isinstance(formula, str) else formula
    name = product.automaton.name
    if not name:
        return None
    try:
        f = parse(name)
    except LtlsynthError:
        return None
    return f if set(_aps(f)) <= set(product.automaton.aps) else None


def _aps(f: Formula) -> list[str]:
    out: list[str] = []
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, Fm.Ap):
            out.append(g.name)
        elif isinstance(g, Fm.Unary):
            stack.append(g.arg)
        elif isinstance(g, Fm.Binary):
            stack += [g.left, g.right]
        elif isinstance(g, Fm._NAry):
            stack += list(g.args)
    return out


def check_abstraction(
    product: Product,
    act: Act,
    *,
    cell: float,
    samples: int = DEFAULT_SAMPLES,
    seed: int | np.random.Generator = 0,
    storm: bool = True,
    formula: Formula | str | None = None,
    policy_reading: Literal["centre", "majority"] = "centre",
    max_states: int = MAX_PRODUCT_STATES,
    max_cells: int = MAX_CELLS,
    exact: bool = True,
) -> AbstractionResult:
    """Abstract ``product.env`` on a grid and compute the optimum and the policy's value.

    ``product`` is the :class:`~ltlsynth.product.Product` the policy was trained on (its
    LDBA and binding are used); ``act(states, qs)`` the policy.  ``formula`` (default: the
    automaton's name, when it parses as a formula over its APs) is what Storm checks on the
    abstract MDP; without it Storm checks the product's acceptance condition instead.
    ``policy_reading``: the policy's action at each cell's centre or its majority over the
    cell; ``exact``: use the environment's exact cell kernel where it has one.
    Refuses (:class:`CheckError`, saying how to raise the limit) grids over ``max_cells``
    cells and products over ``max_states`` states.
    """
    t0 = time.perf_counter()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    # The product has a state for (nearly) every cell, so refuse before sampling a grid
    # that cannot fit (sampling it may take minutes).
    cells = _box(product.env, cell).num_cells
    if cells > max_states:
        raise CheckError(
            f"abstraction: {cells} cells of side {cell} give a product over the limit of "
            f"{max_states} states (use a larger cell, or raise max_states)"
        )
    ab = abstract(
        product.env, cell=cell, samples=samples, seed=rng, max_cells=max_cells, exact=exact
    )
    try:
        pm = build_product(ab.mdp, product, max_states=max_states)
    except CheckError as exc:
        raise CheckError(
            f"{exc} (abstraction: max_states={max_states}; the CLI's limit is an option)"
        ) from None
    target = accepting_states(pm)
    opt_lp = float(max_reachability(pm.mdp, target, "lp")[pm.initial])
    opt_vi = float(max_reachability(pm.mdp, target, "vi")[pm.initial])
    choice = policy_choices(ab, pm, act, how=policy_reading, rng=rng)
    pol = float(policy_probability(pm, choice)[pm.initial])
    storm_opt = storm_pol = None
    storm_error = None
    if storm:
        try:
            import stormpy
        except ImportError:
            stormpy = None
        if stormpy is not None:
            f = _formula_of(product, formula)
            try:
                if f is not None:
                    storm_opt = prism.storm_value(
                        ab.mdp, f, binding=product.binding, stormpy=stormpy
                    )
                else:
                    storm_opt = prism.storm_acceptance(pm, stormpy=stormpy)
                storm_pol = prism.storm_acceptance(pm, choice, stormpy=stormpy)
            except CheckError as exc:  # a failed cross-check is reported, not fatal
                storm_opt = storm_pol = None
                storm_error = exc.one_line()
    mixed = float(ab.mixed.mean())
    return AbstractionResult(
        cell=float(cell),
        cells=ab.grid.num_cells,
        mixed_cells=mixed,
        samples=samples,
        kernel=ab.kernel,
        productstates=pm.num_states,
        optimum=opt_lp,
        optimum_vi=opt_vi,
        policy_value=pol,
        storm_optimum=storm_opt,
        storm_policy=storm_pol,
        seconds=time.perf_counter() - t0,
        sentence=_sentence(
            float(cell),
            ab.grid.num_cells,
            mixed,
            f"{samples} samples per cell and action"
            if ab.kernel == "sampled"
            else "the environment's exact cell kernel",
            opt_lp,
            pol,
            storm_opt,
            storm_pol,
            storm_error,
        ),
        storm_error=storm_error,
    )
