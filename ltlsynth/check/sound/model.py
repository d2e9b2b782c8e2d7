"""The interval MDP of the closed loop: cells of a partition × automaton states.

:func:`build_model` explores, from the start region, the product of a :class:`Partition`
with the LDBA of a :class:`~ltlsynth.product.Product`, under the actions a policy may take
on each cell (:func:`ltlsynth.check.sound.actions.possible_actions`, or a caller's
function), with the environment's sound interval kernel (``successor_box``,
``interval_kernel``, ``box_labels``: the protocol of :mod:`ltlsynth.envs.base`).

Product states:

* ``S(c, q)`` — the run is in cell ``c`` with automaton state ``q`` after reading the cell's
  letter; its rows are the actions the policy may take there: an environment action leads,
  with the kernel's intervals, to the candidate cells (and, with the kernel's ``rest``, to
  the *unknown* sink); a jump moves ``q`` only (no letter, no time step).
* ``P(c, q)`` — the run has just entered a cell whose letter is not determined (mixed
  labels that splitting did not resolve); its rows are the letters the cell may carry, each
  leading to ``S(c, δ(q, v))`` with that edge's acceptance marks: the letter is chosen by the
  same side as everything else.  Cells with one letter need no ``P`` state.
* ``REJ`` — the automaton has no edge or entered a dead state; ``UNK`` — the unknown sink:
  mass outside the domain, outside every candidate cell, or beyond the exploration budget.

The start: the automaton reads ``L(s0)`` from its initial state (no jump before the first
letter, as :meth:`Product.reset` is called by the checker), so each start cell ``c`` and each
letter ``v`` it may carry gives the start state ``S(c, δ(q0, v))``.

Where the environment declares ``successor_box_exact`` (its successor boxes hold every
successor: no unbounded noise), the kernel's ``rest`` is dropped wherever the successor box
lies inside the domain (the candidate cells then cover it, and mass on their faces belongs
to a closed cell that holds it), and, where the env also offers ``successor_pieces``, each
cell is first shrunk to its *effective box*, the hull
of the parts of the start region and of the successor boxes (under every action) that meet
it — every state a run can be in while in that cell lies there.  The labels, the policy's
actions and the kernel are then taken on the effective box, which makes the abstraction of
a grid env with unit cells exact.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlsynth.check.sound.imdp import IntervalMDP, _ranges
from ltlsynth.check.sound.partition import Partition
from ltlsynth.errors import CheckError

if TYPE_CHECKING:
    from ltlsynth.product import Product

__all__ = ["KIND_P", "KIND_REJ", "KIND_S", "KIND_UNK", "PossibleFn", "SoundModel", "build_model"]

#: ``possible(lo [M, d], hi [M, d], qs [M]) -> bool[M, num_actions]``.
PossibleFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

KIND_S, KIND_P, KIND_REJ, KIND_UNK = 0, 1, 2, 3
#: The most letters one cell may carry (free APs beyond this: refuse).
MAX_FREE_APS = 8
#: Growth rounds of an effective box before it is set to the whole cell.
MAX_GROWTH = 6


@dataclass(eq=False)
class SoundModel:
    """The explored interval MDP and what each of its states stands for."""

    imdp: IntervalMDP
    num_sets: int
    kind: np.ndarray
    cell: np.ndarray
    q: np.ndarray
    init: np.ndarray
    init_cell: np.ndarray
    rej: int
    unk: int
    eff_lo: np.ndarray
    eff_hi: np.ndarray
    explored: np.ndarray  # leaves with an S state
    mixed: np.ndarray  # leaves (explored) with more than one letter
    truncated: bool
    env_mask: dict[int, np.ndarray] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _letters(product: Product, must: np.ndarray, may: np.ndarray) -> list[list[int]]:
    """The automaton letters each box may carry."""
    cols = product.label_columns
    out: list[list[int]] = []
    fixed = np.zeros(len(must), dtype=np.int64)
    free: list[list[int]] = [[] for _ in range(len(must))]
    for i, c in enumerate(cols.tolist()):
        fixed |= must[:, c].astype(np.int64) << i
        undecided = may[:, c] & ~must[:, c]
        for m in np.flatnonzero(undecided).tolist():
            free[m].append(i)
    for m in range(len(must)):
        bits = free[m]
        if len(bits) > MAX_FREE_APS:
            raise CheckError(f"a cell may carry {2 ** len(bits)} letters; refine the partition")
        vs = [int(fixed[m])]
        for b in bits:
            vs = vs + [v | (1 << b) for v in vs]
        out.append(sorted(set(vs)))
    return out


def _hull_into(
    lo: np.ndarray, hi: np.ndarray, idx: np.ndarray, blo: np.ndarray, bhi: np.ndarray
) -> np.ndarray:
    """Grow boxes ``idx`` to hold ``[blo, bhi]``; return the mask of grown entries (unique)."""
    old_lo, old_hi = lo.copy(), hi.copy()
    np.minimum.at(lo, idx, blo)
    np.maximum.at(hi, idx, bhi)
    changed = (lo != old_lo).any(axis=1) | (hi != old_hi).any(axis=1)
    # NaN compares unequal: a first entry into an empty box counts as growth
    return changed


def effective_boxes(
    env: Any, part: Partition, start_lo: np.ndarray, start_hi: np.ndarray, deadline: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(lo, hi, reached)``: the effective box of each leaf (module docstring)."""
    k, d = part.num_leaves, part.d
    lo = np.full((k, d), np.inf)
    hi = np.full((k, d), -np.inf)
    reached = np.zeros(k, dtype=bool)
    growth = np.zeros(k, dtype=np.int64)
    ptr, leaf = part.candidates(start_lo[None], start_hi[None])
    blo = np.maximum(part.lo[leaf], start_lo)
    bhi = np.minimum(part.hi[leaf], start_hi)
    _hull_into(lo, hi, leaf, blo, bhi)
    reached[leaf] = True
    work = np.unique(leaf)
    n_act = int(env.num_actions)
    pieces = getattr(env, "successor_pieces", None)
    pieces = pieces if callable(pieces) else None
    while work.size:
        if deadline is not None and time.monotonic() > deadline:
            # out of time: every reached cell is taken whole (sound)
            lo[reached], hi[reached] = part.lo[reached], part.hi[reached]
            break
        grown = np.zeros(k, dtype=bool)
        for a in range(n_act):
            if pieces is not None:
                _, slo, shi = pieces(lo[work], hi[work], a)
            else:
                slo, shi = env.successor_box(lo[work], hi[work], a)
            ptr, leaf = part.candidates(slo, shi)
            src = np.repeat(np.arange(len(slo)), np.diff(ptr))
            blo = np.maximum(part.lo[leaf], slo[src])
            bhi = np.minimum(part.hi[leaf], shi[src])
            before_lo, before_hi = lo[leaf].copy(), hi[leaf].copy()
            np.minimum.at(lo, leaf, blo)
            np.maximum.at(hi, leaf, bhi)
            ch = (lo[leaf] != before_lo).any(axis=1) | (hi[leaf] != before_hi).any(axis=1)
            grown[leaf[ch]] = True
            reached[leaf] = True
        growth[grown] += 1
        whole = grown & (growth > MAX_GROWTH)
        lo[whole], hi[whole] = part.lo[whole], part.hi[whole]
        work = np.flatnonzero(grown)
    return lo, hi, reached


def start_box(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """The closed box that holds the start region (CheckError where none is known)."""
    hook = getattr(env, "start_box", None)
    if callable(hook):
        lo, hi = hook()
        return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    s0 = getattr(env, "start_state", None)
    if s0 is not None:
        p = np.asarray(s0, dtype=np.float64).reshape(-1)
        return p.copy(), p.copy()
    spec = getattr(env, "spec", None)
    reg = getattr(spec, "start_region", None)
    if reg is not None and hasattr(reg, "bounding_box"):
        lo, hi = reg.bounding_box()
        return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    raise CheckError("the environment declares no start region as a box")


def build_model(
    product: Product,
    part: Partition,
    possible: PossibleFn,
    *,
    max_states: int = 2_000_000,
    deadline: float | None = None,
    free_jumps: bool = False,
    env_mask: dict[int, np.ndarray] | None = None,
    hot: set[int] | None = None,
    max_depth: int | None = None,
) -> SoundModel:
    """Explore the interval MDP of the closed loop on ``part`` (module docstring).

    ``possible`` gives the actions the policy may take on a box at an automaton state.  With
    ``free_jumps`` every jump is allowed and the environment actions of cell ``c`` are
    ``env_mask[c]`` (every action where it has no entry): the model for the upper bound on
    P(φ) when the automaton has jumps (the run that judges φ may jump otherwise than the
    run the policy tracks).  ``max_states`` and ``deadline`` bound the exploration; what is
    left unexplored leads to the unknown sink (sound for both bounds).  ``hot`` (codes
    ``cell * num_q + q`` of states simulated runs visited) steers the exploration: states are
    expanded in the order of their distance from a hot state, and ``max_depth`` stops it that
    far from the hot states — where the budget runs out, it runs out far from the runs.
    """
    env: Any = product.env
    for name in ("successor_box", "interval_kernel", "box_labels"):
        if not callable(getattr(env, name, None)):
            raise CheckError(f"the environment has no sound kernel ({name} is missing)")
    slo, shi = start_box(env)
    complete = bool(getattr(env, "successor_box_exact", False))
    # Half-open cells (an env's kernel that takes ``half_open``): every state belongs to
    # exactly one cell, so a run cannot be "on a face" of two cells at once — with closed
    # cells the upper bounds let the adversary slide along faces from cell to cell.

    try:
        kw_half = (
            {"half_open": True}
            if "half_open" in inspect.signature(env.interval_kernel).parameters
            else {}
        )
    except (TypeError, ValueError):
        kw_half = {}
    dom_lo, dom_hi = part.domain
    if complete and callable(getattr(env, "successor_pieces", None)):
        eff_lo, eff_hi, _ = effective_boxes(env, part, slo, shi, deadline)
        empty = ~(eff_lo <= eff_hi).all(axis=1)
        eff_lo[empty], eff_hi[empty] = part.lo[empty], part.hi[empty]
    else:
        eff_lo, eff_hi = part.lo.copy(), part.hi.copy()
    nq = product.num_q
    n_env = product.num_env_actions
    nxt = product.delta.copy()
    nxt[(nxt >= 0) & product.dead[np.maximum(nxt, 0)]] = -1
    mk = np.where(nxt >= 0, product.marks, 0)
    jt = product.jump_targets.copy()
    jt_dead = (jt >= 0) & product.dead[np.maximum(jt, 0)]

    letter_cache: dict[int, list[int]] = {}

    def letters_of(cells: np.ndarray) -> list[list[int]]:
        need = [c for c in np.unique(cells).tolist() if c not in letter_cache]
        if need:
            idx = np.array(need, dtype=np.int64)
            must, may = env.box_labels(eff_lo[idx], eff_hi[idx])
            for c, ls in zip(
                need, _letters(product, np.asarray(must), np.asarray(may)), strict=True
            ):
                letter_cache[c] = ls
        return [letter_cache[c] for c in cells.tolist()]

    # state ids: code = (cell * nq + q) * 2 + kind (0: S, 1: P); the two sinks first
    ids: dict[int, int] = {}
    kinds: list[int] = [KIND_REJ, KIND_UNK]
    cells: list[int] = [-1, -1]
    qs_: list[int] = [-1, -1]
    REJ, UNK = 0, 1

    def sid(kind: int, c: int, q: int) -> tuple[int, bool]:
        code = (c * nq + q) * 2 + kind
        got = ids.get(code)
        if got is not None:
            return got, False
        i = len(kinds)
        ids[code] = i
        kinds.append(kind)
        cells.append(c)
        qs_.append(q)
        return i, True

    rows_src: list[np.ndarray] = []
    ent_row_cnt: list[np.ndarray] = []
    ent_succ: list[np.ndarray] = []
    ent_low: list[np.ndarray] = []
    ent_up: list[np.ndarray] = []
    ent_mk: list[np.ndarray] = []

    def add_rows(src: list[int], entries: list[list[tuple[int, float, float, int]]]) -> None:
        rows_src.append(np.array(src, dtype=np.int64))
        ent_row_cnt.append(np.array([len(e) for e in entries], dtype=np.int64))
        flat = [t for e in entries for t in e]
        ent_succ.append(np.array([t[0] for t in flat], dtype=np.int64))
        ent_low.append(np.array([t[1] for t in flat], dtype=np.float64))
        ent_up.append(np.array([t[2] for t in flat], dtype=np.float64))
        ent_mk.append(np.array([t[3] for t in flat], dtype=np.int64))

    def after_letter(c: int, q: int, v: int) -> tuple[int, int]:
        t = int(nxt[q, v])
        if t < 0:
            return REJ, 0
        return sid(KIND_S, c, t)[0], int(mk[q, v])

    # start states
    _, start_cells = part.candidates(slo[None], shi[None])
    if start_cells.size == 0:
        raise CheckError("the start region lies outside the abstraction's domain")
    init: list[int] = []
    init_cell: list[int] = []
    done_s: set[int] = set()
    pending: dict[int, int] = {}  # S states to expand -> their distance from a hot state
    frontier_p: list[int] = []
    hot_codes = hot or set()
    cur = 0

    def push(state: int) -> None:
        if state in done_s or state <= 1:
            return
        d = 0 if (cells[state] * nq + qs_[state]) in hot_codes else cur + 1
        old_d = pending.get(state)
        if old_d is None or d < old_d:
            pending[state] = d

    q0 = product.q0
    # The run the policy tracks reads L(s0) from q0; the run that judges φ (free jumps)
    # may also jump before the first letter.
    firsts = [q0]
    if free_jumps:
        firsts += [
            int(t) for t, dead in zip(jt[q0], jt_dead[q0], strict=True) if t >= 0 and not dead
        ]
    for c, ls in zip(start_cells.tolist(), letters_of(start_cells), strict=True):
        for v in ls:
            for qa in firsts:
                if product.dead[qa]:
                    init.append(REJ)
                else:
                    t = int(nxt[qa, v])
                    if t < 0:
                        init.append(REJ)
                    else:
                        i, new = sid(KIND_S, c, t)
                        init.append(i)
                        if new:
                            pending[i] = 0
                init_cell.append(c)
    add_rows([REJ, UNK], [[(REJ, 1.0, 1.0, 0)], [(UNK, 1.0, 1.0, 0)]])

    kernel_cache: dict[
        tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray, float, float]
    ] = {}
    truncated = False

    def kernels(pairs: list[tuple[int, int]]) -> None:
        by_action: dict[int, list[int]] = {}
        for c, a in pairs:
            if (c, a) not in kernel_cache:
                by_action.setdefault(a, []).append(c)
        for a, cs in by_action.items():
            cs_u = np.array(sorted(set(cs)), dtype=np.int64)
            blo, bhi = env.successor_box(eff_lo[cs_u], eff_hi[cs_u], a)
            ptr, cand = part.candidates(np.asarray(blo), np.asarray(bhi))
            low, up, rl, ru = env.interval_kernel(
                eff_lo[cs_u], eff_hi[cs_u], a, ptr, part.lo[cand], part.hi[cand], **kw_half
            )
            low, up = np.asarray(low, dtype=np.float64), np.asarray(up, dtype=np.float64)
            rl, ru = np.asarray(rl, dtype=np.float64), np.asarray(ru, dtype=np.float64)
            if complete:
                # Every successor lies in the successor box; where that box lies in the
                # domain, the candidate cells (the leaves meeting it) cover it, so no mass
                # leaves their closed union.  Mass on their faces is attributed to a cell
                # whose closed box holds it, which the upper bounds allow: no rest.
                blo_a, bhi_a = np.asarray(blo), np.asarray(bhi)
                inside = (blo_a >= dom_lo).all(axis=1) & (bhi_a <= dom_hi).all(axis=1)
                rl = np.where(inside, 0.0, rl)
                ru = np.where(inside, 0.0, ru)
            for m, c in enumerate(cs_u.tolist()):
                sl = slice(int(ptr[m]), int(ptr[m + 1]))
                keep = up[sl] > 0
                kernel_cache[(c, a)] = (
                    cand[sl][keep],
                    np.clip(low[sl][keep], 0, 1),
                    np.clip(up[sl][keep], 0, 1),
                    float(np.clip(rl[m], 0, 1)),
                    float(np.clip(ru[m], 0, 1)),
                )

    env_masks: dict[int, np.ndarray] = {}
    while pending or frontier_p:
        if (deadline is not None and time.monotonic() > deadline) or len(kinds) > max_states:
            truncated = True
            break
        # P states: one row per letter
        if frontier_p:
            src_p, ent_p = [], []
            new_s: list[int] = []
            for i in frontier_p:
                c, q = cells[i], qs_[i]
                for v in letter_cache[c]:
                    t, m_ = after_letter(c, q, v)
                    src_p.append(i)
                    ent_p.append([(t, 1.0, 1.0, m_)])
                    if t > UNK:
                        new_s.append(t)
            add_rows(src_p, ent_p)
            frontier_p = []
            cur -= 1  # a letter is no step: the states behind it are as far as the P state
            for t in new_s:
                push(t)
            cur += 1
        if not pending:
            break
        cur = min(pending.values())
        if max_depth is not None and cur > max_depth:
            truncated = True
            break
        layer = np.array(sorted(k for k, d in pending.items() if d == cur), dtype=np.int64)
        for k in layer.tolist():
            del pending[k]
        if layer.size == 0:
            continue
        done_s.update(layer.tolist())
        lc = np.array([cells[i] for i in layer.tolist()], dtype=np.int64)
        lq = np.array([qs_[i] for i in layer.tolist()], dtype=np.int64)
        valid = product.action_mask(lq)
        if free_jumps:
            mask = valid.copy()
            for r, c in enumerate(lc.tolist()):
                em = (env_mask or {}).get(c)
                if em is not None:
                    mask[r, :n_env] = em
        else:
            mask = np.asarray(possible(eff_lo[lc], eff_hi[lc], lq), dtype=bool) & valid
            for r, c in enumerate(lc.tolist()):
                prev = env_masks.get(c)
                env_masks[c] = mask[r, :n_env] if prev is None else (prev | mask[r, :n_env])
        empty = ~mask.any(axis=1)
        mask[empty] = valid[empty]  # a possible-action function that allows nothing: all
        pairs = [
            (c, a)
            for c, row in zip(lc.tolist(), mask, strict=True)
            for a in np.flatnonzero(row[:n_env]).tolist()
        ]
        kernels(pairs)
        if pairs:
            letters_of(np.unique(np.concatenate([kernel_cache[p][0] for p in pairs])))
        src, entries = [], []
        new_p: list[int] = []
        for r, (i, c, q) in enumerate(zip(layer.tolist(), lc.tolist(), lq.tolist(), strict=True)):
            for a in np.flatnonzero(mask[r]).tolist():
                if a >= n_env:
                    j = a - n_env
                    t = int(jt[q, j])
                    if jt_dead[q, j]:
                        target = REJ
                    else:
                        target, new = sid(KIND_S, c, t)
                        push(target)
                    src.append(i)
                    entries.append([(target, 1.0, 1.0, 0)])
                    continue
                cand, low, up, rl, ru = kernel_cache[(c, a)]
                row: list[tuple[int, float, float, int]] = []
                for e, lo_, up_ in zip(cand.tolist(), low.tolist(), up.tolist(), strict=True):
                    ls = letter_cache[e]
                    if len(ls) == 1:
                        t_, m_ = after_letter(e, q, ls[0])
                        if t_ > UNK:
                            push(t_)
                    else:
                        t_, new = sid(KIND_P, e, q)
                        m_ = 0
                        if new:
                            new_p.append(t_)
                    row.append((t_, lo_, up_, m_))
                if ru > 0:
                    row.append((UNK, rl, ru, 0))
                src.append(i)
                entries.append(_merge(row))
        add_rows(src, entries)
        frontier_p = new_p
    # States never expanded (budget): a single row into the unknown sink.
    have_rows = set(np.concatenate(rows_src).tolist()) if rows_src else set()
    missing = [i for i in range(len(kinds)) if i not in have_rows]
    if missing:
        truncated = truncated or any(kinds[i] == KIND_S for i in missing)
        add_rows(missing, [[(UNK, 1.0, 1.0, 0)] for _ in missing])
    src_all = np.concatenate(rows_src)
    cnt_all = np.concatenate(ent_row_cnt)
    order = np.argsort(src_all, kind="stable")
    starts_e = np.concatenate([[0], np.cumsum(cnt_all)])
    ents = _ranges(starts_e[:-1][order], cnt_all[order])
    n = len(kinds)
    rg = np.concatenate([[0], np.cumsum(np.bincount(src_all, minlength=n))])
    rp = np.concatenate([[0], np.cumsum(cnt_all[order])])
    succ = np.concatenate(ent_succ)[ents]
    low = np.concatenate(ent_low)[ents]
    up = np.concatenate(ent_up)[ents]
    marks = np.concatenate(ent_mk)[ents]
    imdp = IntervalMDP(rg, rp, succ, low, up, marks)
    kind = np.array(kinds, dtype=np.int8)
    cell = np.array(cells, dtype=np.int64)
    explored = np.zeros(part.num_leaves, dtype=bool)
    explored[cell[kind == KIND_S]] = True
    mixed = np.zeros(part.num_leaves, dtype=bool)
    for c, ls in letter_cache.items():
        if len(ls) > 1 and explored[c]:
            mixed[c] = True
    return SoundModel(
        imdp=imdp,
        num_sets=product.num_sets,
        kind=kind,
        cell=cell,
        q=np.array(qs_, dtype=np.int64),
        init=np.array(init, dtype=np.int64),
        init_cell=np.array(init_cell, dtype=np.int64),
        rej=REJ,
        unk=UNK,
        eff_lo=eff_lo,
        eff_hi=eff_hi,
        explored=explored,
        mixed=mixed,
        truncated=truncated,
        env_mask=env_masks,
    )


def _merge(row: list[tuple[int, float, float, int]]) -> list[tuple[int, float, float, int]]:
    """Merge entries of one row that lead to the same state with the same marks.

    Two cells whose letters lead to the same automaton state give one successor: the
    probability of landing in either is at least the sum of the lower bounds and at most
    the sum of the upper bounds (capped at 1).
    """
    acc: dict[tuple[int, int], list[float]] = {}
    for t, lo, up, m in row:
        k = (t, m)
        if k in acc:
            acc[k][0] += lo
            acc[k][1] += up
        else:
            acc[k] = [lo, up]
    return [(t, min(lo, 1.0), min(up, 1.0), m) for (t, m), (lo, up) in acc.items()]
