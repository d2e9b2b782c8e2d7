"""Sound bounds on P(φ) for a policy in the loop: interval abstraction plus refinement.

:func:`sound_bounds` computes, for the closed loop of a policy and a
:class:`~ltlsynth.product.Product`,

* ``lower`` — a lower bound on P(φ) that holds for **every** start state in the start
  region: the minimum, over the start cells, the letters they may carry, the policy's
  possible actions, and every resolution of the kernel's intervals, of the probability that
  the run the policy tracks is accepted by the LDBA (an accepted run's word satisfies φ);
* ``upper`` — an upper bound on P(φ) from any start state in the start region: the maximum
  of the acceptance probability, where the automaton's jumps are free (the run that judges
  the word may jump otherwise than the run the policy tracks; with a good-for-MDPs LDBA the
  best jumps accept with probability P(φ)) and the policy's environment action on a cell is
  any action it may take there in any automaton state.  Without jumps it is the same model
  as for the lower bound.

Method (Lahijanian, Andersson & Belta, IEEE TAC 2015; Dutreix & Coogan, CDC 2018 and their
specification-guided refinement, 2019): on the interval MDP of :mod:`.model`, the lower
bound is ``1 - Pmax(reach W)`` with ``W`` the unknown sink, the rejecting sink and the end
components that avoid some acceptance set (:func:`.imdp.rejecting_region`), ``Pmax`` taken
from above (:func:`.imdp.max_reach`); the upper bound is ``Pmax(reach A)`` from above with
``A`` the unknown sink and the accepting end components.  Both are sound at whatever sweep
the iteration stops.  Refinement splits the explored cells whose states' bounds differ
most (and first the cells with mixed labels) until the gap, the cell budget or the time
budget is met.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ltlsynth.check.sound.actions import possible_actions
from ltlsynth.check.sound.imdp import accepting_region, max_reach, rejecting_region
from ltlsynth.check.sound.model import KIND_S, PossibleFn, SoundModel, build_model
from ltlsynth.check.sound.partition import Partition
from ltlsynth.errors import CheckError, EnvError, LtlsynthError

if TYPE_CHECKING:
    from ltlsynth.product import Product

__all__ = [
    "DEFAULT_CELLS",
    "DEFAULT_GAP",
    "DEFAULT_SECONDS",
    "SoundResult",
    "base_partition",
    "model_bounds",
    "policy_possible",
    "sound_bounds",
]

#: Default cell budget and time budget (seconds) of the refinement.
DEFAULT_CELLS = 20_000
DEFAULT_SECONDS = 60.0
#: Default gap target: refinement stops once the bounds are this close.
DEFAULT_GAP = 0.01
#: Base cells of the first partition of a continuous map (about; square cells).
BASE_CELLS = 1024
#: The most base cells the step-based first grid may have.
MAX_BASE_CELLS = 400_000
#: Splits never go deeper than this below a base cell.
MAX_DEPTH = 10
#: Simulated runs (and their steps) that steer the exploration (:func:`simulate_visits`).
HOT_RUNS = 200
HOT_STEPS = 400
#: States farther than this from a simulated run's are left to the unknown sink.
MAX_DEPTH_FROM_RUNS = 16
#: The most product states one model may have.
MAX_STATES = 400_000
#: Refinement stops when two rounds shrank the gap by less than this.
STALL = 1e-3
#: Convergence tolerance of the interval iteration.
VI_TOL = 1e-9


@dataclass(frozen=True)
class SoundResult:
    """The sound figures of one abstraction run (:func:`sound_bounds`)."""

    lower: float | None
    upper: float | None
    reason: str | None
    cells: int
    seconds: float
    rounds: tuple[dict[str, Any], ...] = ()
    gap_cells: tuple[tuple[float, ...], ...] = ()
    notes: tuple[str, ...] = ()
    converged: bool = True
    actions_note: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def policy_possible(policy: Any, product: Product) -> tuple[PossibleFn, list[str]]:
    """The policy's possible actions on boxes, and a list that collects why they are loose.

    Uses :func:`ltlsynth.check.sound.actions.possible_actions`; where it cannot bound the
    policy's choice it says why (its ``reason``), and the list collects those reasons.
    """
    notes: list[str] = []

    def fn(lo: np.ndarray, hi: np.ndarray, qs: np.ndarray) -> np.ndarray:
        pa = possible_actions(policy, product, lo, hi, qs)
        reason = getattr(pa, "reason", None)
        if reason and reason not in notes:
            notes.append(str(reason))
        return np.asarray(pa.mask, dtype=bool)

    return fn, notes


def base_partition(env: Any, cells: int = BASE_CELLS) -> Partition:
    """The first partition: the env's own grid (``sound_grid``), else square cells over its
    bounded ``bounds()`` box, about ``cells`` of them (EnvError where there is no bound)."""
    hook = getattr(env, "sound_grid", None)
    if callable(hook):
        origin, size, shape = hook()
        return Partition(origin, size, shape)
    bounds = getattr(env, "bounds", None)
    if not callable(bounds):
        raise EnvError("the environment declares no bounded state space")
    lo, hi = (np.asarray(v, dtype=np.float64) for v in bounds())
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or bool((hi <= lo).any()):
        raise EnvError("the environment's state space is unbounded")
    ext = hi - lo
    side = float((np.prod(ext) / max(cells, 1)) ** (1.0 / len(ext)))
    step = _step_reach(env, lo, hi)
    if step is not None and step / 2 < side:
        # Cells wider than a step hold spurious end components (the abstraction forgets where
        # in the cell a run is, so "it may never leave" is possible for the adversary): start
        # at half the longest step, if the domain allows it.
        fine = step / 2
        if float(np.prod(np.ceil(ext / fine))) <= MAX_BASE_CELLS:
            side = fine
    shape = np.maximum(1, np.ceil(ext / side - 1e-9)).astype(np.int64)
    return Partition(lo, ext / shape, shape)


def _step_reach(env: Any, lo: np.ndarray, hi: np.ndarray) -> float | None:
    """The longest one-step displacement of any action from the domain's centre (from the
    env's ``successor_box`` of a point), or None where the env cannot say."""
    p = ((lo + hi) / 2)[None]
    far = 0.0
    try:
        for a in range(int(env.num_actions)):
            slo, shi = env.successor_box(p, p, a)
            far = max(far, float(np.max(np.maximum(p - np.asarray(slo), np.asarray(shi) - p))))
    except LtlsynthError:
        return None
    return far if far > 0 and np.isfinite(far) else None


def model_bounds(
    model: SoundModel, *, deadline: float | None = None, tol: float = VI_TOL
) -> dict[str, Any]:
    """Bounds of one model: per-state lower (rejection side) and upper (acceptance side)."""
    imdp = model.imdp
    n = imdp.num_states
    watch = np.zeros(n, dtype=bool)
    watch[model.init] = True
    states = np.ones(n, dtype=bool)
    rej = rejecting_region(imdp, model.num_sets, states)
    rej[model.rej] = rej[model.unk] = True
    r = max_reach(imdp, rej, tol=tol, deadline=deadline, watch=watch)
    acc = accepting_region(imdp, model.num_sets, states)
    acc[model.unk] = True
    acc[model.rej] = False
    a = max_reach(imdp, acc, tol=tol, deadline=deadline, watch=watch)
    lower_state = 1.0 - r.upper
    upper_state = a.upper
    return {
        "lower_state": lower_state,
        "upper_state": upper_state,
        "lower": float(lower_state[model.init].min()),
        "upper": float(upper_state[model.init].max()),
        "converged": bool(r.converged and a.converged),
        "sweeps": int(r.sweeps + a.sweeps),
    }


def sound_bounds(
    product: Product,
    possible: PossibleFn,
    *,
    max_cells: int = DEFAULT_CELLS,
    seconds: float = DEFAULT_SECONDS,
    gap: float = 0.0,
    refine: bool = True,
    base_cells: int = BASE_CELLS,
    notes: list[str] | None = None,
    act: Any = None,
    max_depth: int | None = MAX_DEPTH_FROM_RUNS,
) -> SoundResult:
    """Compute the sound bounds, refining until the gap, the cells or the seconds are spent.

    An environment without the sound kernel (or one that refuses it, with
    :class:`EnvError`) gives a result with ``lower = upper = None`` and the reason.
    ``max_cells`` bounds the explored cells (the partition's leaves that some product state
    stands for); ``seconds`` the wall time of the whole refinement (the last round's bounds
    are kept; each is sound).  With ``act`` (the policy's ``act(states, qs)``) a few
    simulated runs steer the exploration: the product states they visit come first, and
    states farther than ``max_depth`` steps from them are left to the unknown sink (which
    only loosens the bounds; soundness never depends on the runs).
    """
    t0 = time.monotonic()
    deadline = t0 + seconds
    env = product.env
    notes = notes if notes is not None else []
    for name in ("successor_box", "interval_kernel", "box_labels"):
        if not callable(getattr(env, name, None)):
            return SoundResult(None, None, "the environment has no sound interval kernel", 0, 0.0)
    try:
        part = base_partition(env, base_cells)
    except LtlsynthError as exc:
        return SoundResult(None, None, str(exc), 0, time.monotonic() - t0)
    has_jumps = product.num_jumps > 0
    rounds: list[dict[str, Any]] = []
    best: dict[str, Any] | None = None
    model: SoundModel | None = None
    # the simulated runs that steer the exploration: simulated once, placed in each round's
    # partition
    visits = None if act is None else simulate_visits(product, act)
    while True:
        t_round = time.monotonic()
        try:
            hot = None if visits is None else place_visits(product, part, *visits)
            depth = None if hot is None else max_depth
            model = build_model(
                product,
                part,
                possible,
                deadline=deadline,
                hot=hot,
                max_depth=depth,
                max_states=MAX_STATES,
            )
            b = model_bounds(model, deadline=deadline)
            upper = b["upper"]
            if has_jumps:
                free = build_model(
                    product,
                    part,
                    possible,
                    deadline=deadline,
                    free_jumps=True,
                    env_mask=model.env_mask,
                    hot=hot,
                    max_depth=depth,
                    max_states=MAX_STATES,
                )
                upper = max(model_bounds(free, deadline=deadline)["upper"], b["lower"])
        except EnvError as exc:
            return SoundResult(None, None, str(exc), 0, time.monotonic() - t0)
        except CheckError as exc:
            if best is None:
                return SoundResult(None, None, str(exc), 0, time.monotonic() - t0)
            notes.append(f"refinement stopped: {exc}")
            break
        explored = int(model.explored.sum())
        entry = {
            "cells": explored,
            "leaves": part.num_leaves,
            "states": model.imdp.num_states,
            "lower": b["lower"],
            "upper": upper,
            "seconds": round(time.monotonic() - t_round, 3),
            "converged": b["converged"],
            "truncated": model.truncated,
        }
        rounds.append(entry)
        better = (
            best is None
            or b["lower"] > best["lower"] + 1e-12
            or (
                abs(b["lower"] - best["lower"]) <= 1e-12
                and upper - b["lower"] < best["upper_free"] - best["lower"] - 1e-12
            )
        )
        if better:
            best = {**entry, "model": model, "bounds": b, "upper_free": upper}
        if not refine or upper - b["lower"] <= gap or time.monotonic() > deadline:
            break
        if callable(getattr(env, "sound_grid", None)):
            break  # the env's own cells are its states: splitting cannot tighten the kernel
        # While cells with mixed labels can still be split, a gap that does not move is no
        # stall: an invariant (a region the runs must never leave) shows in the bounds only
        # once its edge is resolved, and until then they stay where they were.
        edges_left = bool((model.mixed & (part.depth < MAX_DEPTH)).any())
        if len(rounds) >= 3 and not edges_left:
            g = [r["upper"] - r["lower"] for r in rounds[-3:]]
            if g[0] - g[2] < STALL:
                notes.append(
                    f"refinement stopped after {len(rounds)} rounds: the gap moved by less "
                    f"than {STALL:g} in the last two"
                )
                break
        chosen = _to_split(model, b, part, max_cells - explored)
        if chosen.size == 0:
            break
        part.split(chosen)
    assert best is not None and model is not None
    bm: SoundModel = best["model"]
    bb = best["bounds"]
    return SoundResult(
        lower=float(np.clip(best["lower"], 0.0, 1.0)),
        upper=float(np.clip(best["upper_free"], 0.0, 1.0)),
        reason=None,
        cells=int(best["cells"]),
        seconds=time.monotonic() - t0,
        rounds=tuple({k: v for k, v in r.items()} for r in rounds),
        gap_cells=_gap_cells(bm, bb),
        notes=tuple(notes),
        converged=bool(best["converged"]),
        extra={"mixed_cells": int(bm.mixed.sum()), "truncated": bool(bm.truncated)},
    )


def simulate_visits(
    product: Product,
    act: Any,
    runs: int = HOT_RUNS,
    horizon: int = HOT_STEPS,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """The live product states ``(s[N, d], q[N])`` that simulated runs of ``act`` visit.

    The policy's small nets run on one thread here, as the checker's batches do: on a busy
    machine a second one waits for a core at every op (traced: 12x slower at load 6)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, int.from_bytes(b"sound", "big")]))
    batch = product.reset(runs, rng)
    pts, qs = [batch.s], [batch.q]
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for _ in range(horizon):
            a = np.asarray(act(batch.s, batch.q), dtype=np.int64)
            batch = product.step(batch, a, rng).batch
            pts.append(batch.s)
            qs.append(batch.q)
            if not batch.alive.any():
                break
    finally:
        torch.set_num_threads(before)
    s = np.concatenate(pts)
    q = np.concatenate(qs)
    live = q >= 0
    return s[live], q[live]


def place_visits(product: Product, part: Partition, s: np.ndarray, q: np.ndarray) -> set[int]:
    """Codes ``cell * num_q + q`` of the partition's product states holding the visits."""
    ptr, leaf = part.candidates(s, s)
    owner = np.repeat(np.arange(len(s)), np.diff(ptr))
    return set(np.unique(leaf * product.num_q + q[owner]).tolist())


def _cell_gaps(model: SoundModel, b: dict[str, Any], leaves: int) -> np.ndarray:
    gap = np.full(leaves, -1.0)
    s = model.kind == KIND_S
    g = np.clip(b["upper_state"][s] - b["lower_state"][s], 0.0, 1.0)
    np.maximum.at(gap, model.cell[s], g)
    return gap


def _into_mixed(model: SoundModel, leaves: int) -> np.ndarray:
    """``bool[leaves]``: the explored cells without mixed labels from which some transition
    (upper bound > 0) enters a cell with mixed labels."""
    imdp = model.imdp
    src = imdp.state_of_row[imdp.row_of_entry]
    dst_cell = model.cell[imdp.succ]
    hit = (imdp.up > 0) & (dst_cell >= 0) & (model.kind[src] == KIND_S)
    hit &= model.mixed[np.maximum(dst_cell, 0)]
    out = np.zeros(leaves, dtype=bool)
    out[model.cell[src[hit]]] = True
    return out & ~model.mixed


def _to_split(model: SoundModel, b: dict[str, Any], part: Partition, room: int) -> np.ndarray:
    """The leaves to split next: mixed-label cells first, then the cells that may step into
    one (where an invariant's edge is decided), then the widest gaps."""
    per_split = (1 << part.d) - 1
    can = room // per_split
    if can <= 0:
        return np.zeros(0, dtype=np.int64)
    deep = part.depth < MAX_DEPTH
    gap = _cell_gaps(model, b, part.num_leaves)
    mixed = np.flatnonzero(model.mixed & deep)
    edge = np.flatnonzero(_into_mixed(model, part.num_leaves) & deep)
    first = np.concatenate([mixed, edge])
    loose = np.flatnonzero((gap > 1e-6) & deep & ~model.mixed)
    loose = np.setdiff1d(loose, edge, assume_unique=True)
    loose = loose[np.argsort(-gap[loose], kind="stable")]
    quota = max(1, min(can, math.ceil(0.3 * max(int(model.explored.sum()), 1))))
    pick = np.concatenate([first, loose])[: min(can, max(quota, len(first)))]
    return pick[:can]


def _gap_cells(
    model: SoundModel, b: dict[str, Any], keep: int = 400
) -> tuple[tuple[float, ...], ...]:
    """The loosest explored cells, ``(lo..., hi..., gap)``, widest first (for the picture)."""
    gap = _cell_gaps(model, b, len(model.explored))
    idx = np.flatnonzero(gap > 1e-6)
    idx = idx[np.argsort(-gap[idx], kind="stable")][:keep]
    return tuple(
        tuple(float(v) for v in (*model.eff_lo[i], *model.eff_hi[i], gap[i])) for i in idx.tolist()
    )
