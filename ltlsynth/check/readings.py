"""A reading of φ for formulas whose H-bounded figure is constant by construction.

The H-bounded property (:mod:`ltlsynth.check.finite`) reads φ on the first ``H + 1``
letters with LTLf semantics.  For some formulas that reading is the same on every word the
environment can produce, whatever the policy does: under LTLf ``G F a & G F b`` needs ``a``
and ``b`` *at the last letter*, so on a map where the two regions are disjoint it is false
on every word, and a certificate leading with ``P(φ within H) ≤ 0.005`` would report a
perfect patrol as a failure.  Such a figure must not lead a report.

**Deciding constancy** (:func:`bounded_constant`).  φ is put in negation normal form for
the finite-trace semantics (``¬X = N``, weak next; ``F``/``G``, ``U``/``R`` dual; ``W``
and ``M`` by the reductions :func:`ltlsynth.ltl.semantics.holds_finite` uses) and
*progressed* letter by letter (Bacchus & Kabanza's formula progression, here for LTLf as
in De Giacomo & Vardi, IJCAI 2013): a state is the obligation on the rest of the word, a
positive Boolean combination of φ's temporal subformulas kept as an absorbed DNF, so the
reachable states are finitely many and form a DFA; ``acc(state, σ)`` is the truth of the
obligation on the one-letter word ``σ``, i.e. φ's truth when ``σ`` is the last letter.
The H-bounded reading is constant for every ``H ≥ 1`` iff ``acc`` takes one value over
every state reached after at least one letter and every letter the environment can
produce; otherwise the search returns two witness words, one on which φ holds and one on
which it fails.  A search that exceeds :data:`MAX_STATES` says "not constant" (unsure).

**The environment's letters** (:func:`env_letters`) are over-approximated, never sampled,
so that more letters can only make the answer "not constant": on a map, a label may hold
in a box only if the box meets the bounding box of a region carrying it (a complement
region may hold anywhere; a boundary label anywhere outside the area), and boxes whose
two or more labels may hold are halved until :data:`LETTER_BOXES` boxes; the plane
outside the map's boxes adds the letter of the unbounded regions and the boundary label.
An env with ``box_labels`` and ``bounds()`` is covered the same way over its bounds; any
other env counts every letter as possible.

**The reading** for such formulas: ``accepting-rounds>=k`` -- the run the policy takes
in the product with φ's LDBA completes at least ``k`` (:data:`READING_ROUNDS`) rounds of
the accepting frontier within the ``H`` steps (a round: every acceptance set visited
since the last round; with one set, a visit to it) and has not entered the rejecting sink
by step ``H``.  It is a statement about the finite run, not about φ's infinite-trace
probability: it does not establish that the accepting sets are visited again after ``H``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlsynth.envs.maps import MapEnv
from ltlsynth.errors import CheckError
from ltlsynth.ltl.formula import (
    And,
    Ap,
    Constant,
    Equiv,
    F,
    Formula,
    G,
    Implies,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
    Xor,
)
from ltlsynth.product import frontier_update

__all__ = [
    "LETTER_BOXES",
    "MAX_STATES",
    "READING_ROUNDS",
    "Constancy",
    "accepting_rounds",
    "bounded_constant",
    "env_letters",
    "reading_name",
    "reading_note",
]

#: Most progression states :func:`bounded_constant` explores before it gives up (unsure).
MAX_STATES = 20_000
#: Most boxes :func:`env_letters` halves a map into.
LETTER_BOXES = 1 << 14
#: ``k`` of the reading ``accepting-rounds>=k``.
READING_ROUNDS = 2

Node = tuple[Any, ...]
Dnf = frozenset[frozenset[Node]]
TRUE: Dnf = frozenset({frozenset()})
FALSE: Dnf = frozenset()


def reading_name(k: int = READING_ROUNDS) -> str:
    """The reading's name in a certificate, e.g. ``accepting-rounds>=2``."""
    return f"accepting-rounds>={k}"


def reading_note(horizon: int, k: int = READING_ROUNDS) -> str:
    """One plain sentence saying what the reading is and is not."""
    return (
        f"Read on φ's automaton instead: a run counts when, within {horizon} steps, it "
        f"completes at least {k} rounds of the accepting condition (every acceptance set "
        f"visited, again) and never violates φ; this is evidence of recurrence within the "
        f"horizon, not a bound on P(φ) over an infinite run, because the bounded reading of "
        f"this formula is the same on every word the environment can produce."
    )


# ---------------------------------------------------------------------- constancy
@dataclass(frozen=True)
class Constancy:
    """What :func:`bounded_constant` decides.

    ``constant``: the H-bounded reading is ``value`` on every word of at least two letters
    over ``letters``; ``decided``: False when the search ran out of states (then
    ``constant`` is False); ``witnesses``: words (tuples of letters) on which φ holds and
    fails, when not constant; ``how``: how the letters were obtained.
    """

    constant: bool
    value: bool | None
    decided: bool
    witnesses: tuple[tuple[int, ...], tuple[int, ...]] | None
    letters: tuple[int, ...]
    how: str = ""


def _nnf(f: Formula, neg: bool) -> Node:
    """φ (negated when ``neg``) in negation normal form for the LTLf reading."""
    if isinstance(f, Constant):
        return ("c", bool(f.value) != neg)
    if isinstance(f, Ap):
        return ("p", f.name, not neg)
    if isinstance(f, Not):
        return _nnf(f.arg, not neg)
    if isinstance(f, And | Or):
        kind = "and" if isinstance(f, And) != neg else "or"
        return (kind, tuple(_nnf(c, neg) for c in f.args))
    if isinstance(f, Implies):
        return _nnf(Or(Not(f.left), f.right), neg)
    if isinstance(f, Equiv):
        a, b = f.left, f.right
        return _nnf(Or(And(a, b), And(Not(a), Not(b))), neg)
    if isinstance(f, Xor):
        return _nnf(Equiv(f.left, f.right), not neg)
    if isinstance(f, X):
        return ("N" if neg else "X", _nnf(f.arg, neg))
    if isinstance(f, F):
        return (
            ("R", ("c", False), _nnf(f.arg, True))
            if neg
            else ("U", ("c", True), _nnf(f.arg, False))
        )
    if isinstance(f, G):
        return (
            ("U", ("c", True), _nnf(f.arg, True))
            if neg
            else ("R", ("c", False), _nnf(f.arg, False))
        )
    if isinstance(f, U):
        return ("R" if neg else "U", _nnf(f.left, neg), _nnf(f.right, neg))
    if isinstance(f, R):
        return ("U" if neg else "R", _nnf(f.left, neg), _nnf(f.right, neg))
    if isinstance(f, W):  # a W b = (a U b) | G a
        return _nnf(Or(U(f.left, f.right), G(f.left)), neg)
    if isinstance(f, M):  # a M b = b U (a & b)
        return _nnf(U(f.right, And(f.left, f.right)), neg)
    raise CheckError(f"unknown formula node {type(f).__name__}")


def _absorb(clauses: Iterable[frozenset[Node]]) -> Dnf:
    cs = sorted(set(clauses), key=len)
    kept: list[frozenset[Node]] = []
    for c in cs:
        if not any(k <= c for k in kept):
            kept.append(c)
    return frozenset(kept)


def _and(a: Dnf, b: Dnf) -> Dnf:
    if not a or not b:
        return FALSE
    return _absorb(x | y for x in a for y in b)


def _or(a: Dnf, b: Dnf) -> Dnf:
    return _absorb(a | b)


class _Progression:
    """``acc`` and ``δ`` of LTLf formula progression, memoised per (atom, letter)."""

    def __init__(self, aps: Sequence[str]) -> None:
        self.index = {a: i for i, a in enumerate(aps)}
        self._delta: dict[tuple[Node, int], Dnf] = {}
        self._acc: dict[tuple[Node, int], bool] = {}

    def dnf(self, n: Node) -> Dnf:
        kind = n[0]
        if kind == "c":
            return TRUE if n[1] else FALSE
        if kind in ("and", "or"):
            out = TRUE if kind == "and" else FALSE
            for c in n[1]:
                out = _and(out, self.dnf(c)) if kind == "and" else _or(out, self.dnf(c))
            return out
        return frozenset({frozenset({n})})

    def acc_node(self, n: Node, v: int) -> bool:
        kind = n[0]
        if kind == "c":
            return bool(n[1])
        if kind == "and":
            return all(self.acc_node(c, v) for c in n[1])
        if kind == "or":
            return any(self.acc_node(c, v) for c in n[1])
        key = (n, v)
        got = self._acc.get(key)
        if got is None:
            if kind == "p":
                got = bool((v >> self.index[n[1]]) & 1) == n[2]
            elif kind == "X":
                got = False
            elif kind == "N":
                got = True
            else:  # U and R: the right operand at the last letter
                got = self.acc_node(n[2], v)
            self._acc[key] = got
        return got

    def delta_node(self, n: Node, v: int) -> Dnf:
        kind = n[0]
        if kind == "c":
            return TRUE if n[1] else FALSE
        if kind in ("and", "or"):
            out = TRUE if kind == "and" else FALSE
            for c in n[1]:
                d = self.delta_node(c, v)
                out = _and(out, d) if kind == "and" else _or(out, d)
            return out
        key = (n, v)
        got = self._delta.get(key)
        if got is None:
            if kind == "p":
                got = TRUE if bool((v >> self.index[n[1]]) & 1) == n[2] else FALSE
            elif kind in ("X", "N"):
                got = self.dnf(n[1])
            elif kind == "U":
                me = frozenset({frozenset({n})})
                got = _or(self.delta_node(n[2], v), _and(self.delta_node(n[1], v), me))
            else:  # R
                me = frozenset({frozenset({n})})
                got = _and(self.delta_node(n[2], v), _or(self.delta_node(n[1], v), me))
            self._delta[key] = got
        return got

    def acc(self, s: Dnf, v: int) -> bool:
        return any(all(self.acc_node(a, v) for a in c) for c in s)

    def step(self, s: Dnf, v: int) -> Dnf:
        out = FALSE
        for c in s:
            cl = TRUE
            for a in c:
                cl = _and(cl, self.delta_node(a, v))
                if not cl:
                    break
            out = _or(out, cl)
        return out


def bounded_constant(
    formula: Formula,
    aps: Sequence[str],
    letters: Iterable[int],
    *,
    how: str = "",
    max_states: int = MAX_STATES,
) -> Constancy:
    """Decide whether φ's H-bounded (LTLf) reading is the same on every word over
    ``letters`` (valuation bitmasks over ``aps``) of at least two letters (module
    docstring); unsure (more than ``max_states`` states) is "not constant"."""
    letters = tuple(sorted({int(v) for v in letters}))
    missing = sorted(formula.aps() - set(aps))
    if missing:
        raise CheckError(f"the formula uses {', '.join(missing)}, which the letters do not cover")
    if not letters:
        raise CheckError("the environment can produce no letter")
    prog = _Progression(aps)
    start = prog.dnf(_nnf(formula, False))
    # states reached after at least one letter, each with a shortest word reaching it
    word: dict[Dnf, tuple[int, ...]] = {}
    queue: deque[Dnf] = deque()
    for v in letters:
        s = prog.step(start, v)
        if s not in word:
            if len(word) >= max_states:
                return Constancy(False, None, False, None, letters, how)
            word[s] = (v,)
            queue.append(s)
    seen_true: tuple[int, ...] | None = None
    seen_false: tuple[int, ...] | None = None
    while queue:
        s = queue.popleft()
        for v in letters:
            w = (*word[s], v)
            if prog.acc(s, v):
                seen_true = seen_true or w
            else:
                seen_false = seen_false or w
            if seen_true and seen_false:
                return Constancy(False, None, True, (seen_true, seen_false), letters, how)
            t = prog.step(s, v)
            if t not in word:
                if len(word) >= max_states:
                    return Constancy(False, None, False, None, letters, how)
                word[t] = w
                queue.append(t)
    return Constancy(True, seen_true is not None, True, None, letters, how)


# ---------------------------------------------------------------------- the env's letters
def env_letters(env: Any, columns: Sequence[int] | np.ndarray) -> tuple[list[int], str]:
    """The letters (bitmasks over the APs whose labels are ``columns``) the env may
    produce, over-approximated (module docstring), and how they were obtained."""
    cols = [int(c) for c in columns]
    k = len(cols)
    if k > 16:
        return list(range(1 << k)), f"every letter ({k} APs are too many to cover)"
    base, extra = _map_of(env)
    if base is not None:
        return _map_letters(
            env, base, extra, cols
        ), "from the map's regions (bounding boxes, halved)"
    if hasattr(env, "box_labels") and hasattr(env, "bounds"):
        lo, hi = env.bounds()
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        if np.isfinite(lo).all() and np.isfinite(hi).all():

            def may(blo: np.ndarray, bhi: np.ndarray) -> np.ndarray:
                must, may_ = env.box_labels(blo, bhi)
                return np.asarray(may_, dtype=bool) | np.asarray(must, dtype=bool)

            got = _cover(may, lo, hi, cols)
            return sorted(got), "from the environment's box labels over its bounds"
    return list(range(1 << k)), "every letter (the environment cannot bound its labels)"


def _subsets(may: np.ndarray, cols: Sequence[int]) -> set[int]:
    """Every letter whose true APs' labels all may hold (APs on one label read alike)."""
    out: set[int] = set()
    for row in np.unique(may[:, cols], axis=0):
        free = [i for i in range(len(cols)) if row[i]]
        labels = sorted({cols[i] for i in free})
        for mask in range(1 << len(labels)):
            on = {labels[j] for j in range(len(labels)) if (mask >> j) & 1}
            out.add(sum(1 << i for i in free if cols[i] in on))
    return out


def _cover(may_fn: Any, lo: np.ndarray, hi: np.ndarray, cols: Sequence[int]) -> set[int]:
    """The union of the possible letters of boxes covering ``[lo, hi]``, halving boxes
    where two or more labels may hold until :data:`LETTER_BOXES` boxes."""
    blo, bhi = lo[None, :].copy(), hi[None, :].copy()
    letters: set[int] = set()
    while True:
        may = may_fn(blo, bhi)
        # halving separates labels that may co-occur; a box where at most one label may
        # hold shows letters that halving cannot tell apart any better
        several = np.unique(np.asarray(cols))[None, :]
        several = may[:, several[0]].sum(axis=1) > 1
        done = ~several | (len(blo) * 2 > LETTER_BOXES)
        if done.all():
            letters |= _subsets(may, cols)
            return letters
        letters |= _subsets(may[~several], cols) if (~several).any() else set()
        sel = np.flatnonzero(several)
        w = bhi[sel] - blo[sel]
        dim = w.argmax(axis=1)
        mid = (blo[sel, dim] + bhi[sel, dim]) / 2
        a_hi, b_lo = bhi[sel].copy(), blo[sel].copy()
        a_hi[np.arange(sel.size), dim] = mid
        b_lo[np.arange(sel.size), dim] = mid
        blo = np.concatenate([blo[sel], b_lo])
        bhi = np.concatenate([a_hi, bhi[sel]])


def _map_of(env: Any) -> tuple[Any, dict[str, Any]]:
    """The map env behind ``env`` (itself, or the map a spec's inline regions extend) and
    the inline regions by label name; ``(None, {})`` for any other env."""
    if type(env) is MapEnv:
        return env, {}
    inner, extra = (
        getattr(env, "__dict__", {}).get("env"),
        getattr(env, "__dict__", {}).get("regions"),
    )
    if type(inner) is MapEnv and isinstance(extra, dict):
        return inner, dict(extra)
    return None, {}


def _map_letters(env: Any, base: Any, extra: dict[str, Any], cols: Sequence[int]) -> list[int]:
    """Over the whole plane: a label may hold in a box that meets one of its regions'
    bounding boxes; anywhere for a region with an unbounded one, and for a label that no
    known region carries; the boundary label anywhere outside the area."""
    spec = base.spec
    names = list(env.label_names)
    boxes: list[tuple[int, np.ndarray, np.ndarray]] = []
    everywhere = np.zeros(len(names), dtype=bool)
    known = np.zeros(len(names), dtype=bool)
    b = spec.dynamics.boundary_label
    parts = [(lab, r.region) for r in spec.regions for lab in r.labels]
    parts += list(extra.items())
    for lab, region in parts:
        if lab not in names:
            continue
        j = names.index(lab)
        known[j] = True
        rlo, rhi = (np.asarray(x, dtype=np.float64) for x in region.bounding_box())
        if np.isfinite(rlo).all() and np.isfinite(rhi).all():
            boxes.append((j, rlo, rhi))
        else:
            everywhere[j] = True
    if b is not None and b in names:
        known[names.index(b)] = True
    everywhere |= ~known
    area_lo, area_hi = np.zeros(2), np.array([spec.width, spec.height], dtype=np.float64)
    out_col = names.index(b) if b is not None else None
    all_lo = np.min([area_lo, *[x[1] for x in boxes]], axis=0) - 1.0
    all_hi = np.max([area_hi, *[x[2] for x in boxes]], axis=0) + 1.0

    def may(blo: np.ndarray, bhi: np.ndarray) -> np.ndarray:
        m = np.broadcast_to(everywhere, (len(blo), len(names))).copy()
        for j, rlo, rhi in boxes:
            m[:, j] |= ((blo <= rhi) & (bhi >= rlo)).all(axis=1)
        if out_col is not None:  # a box not inside the closed area may be outside it
            m[:, out_col] |= ~((blo >= area_lo) & (bhi <= area_hi)).all(axis=1)
        return m

    letters = _cover(may, all_lo, all_hi, cols)
    outside = everywhere.copy()  # the plane beyond the covered box
    if out_col is not None:
        outside[out_col] = True
    letters |= _subsets(outside[None, :], cols)
    return sorted(letters)


# ---------------------------------------------------------------------- the reading
def accepting_rounds(
    product: Any, letters: np.ndarray, qs: np.ndarray, aps: Sequence[str]
) -> np.ndarray:
    """``int64[N]``: the rounds of the accepting frontier each recorded run completes.

    ``letters[N, H+1]`` are over ``aps`` and ``qs[N, H+1]`` the automaton states after each
    letter and its jumps (:class:`~ltlsynth.check.traces.Traces`).  The move that reads
    letter ``t >= 1`` leaves ``qs[:, t-1]``; a round is complete when the moves since the
    last one (from the first step on) have carried every acceptance set.  A move into the
    rejecting sink carries nothing, and a dead run completes no more rounds.
    """
    letters = np.asarray(letters, dtype=np.int64)
    qs = np.asarray(qs, dtype=np.int64)
    pos = {a: i for i, a in enumerate(aps)}
    try:
        bits = [pos[a] for a in product.automaton.aps]
    except KeyError as exc:
        raise CheckError(f"the traces do not record the automaton's AP {exc}") from None
    word = np.zeros_like(letters)
    for i, b in enumerate(bits):
        word |= ((letters >> b) & 1) << i
    n, t_len = letters.shape
    full = int(product.full)
    frontier = np.full(n, full, dtype=np.int64)
    rounds = np.zeros(n, dtype=np.int64)
    delta, marks, dead = product.delta, product.marks, product.dead
    for t in range(1, t_len):
        q = qs[:, t - 1]
        live = q >= 0
        qq = np.maximum(q, 0)
        nxt = delta[qq, word[:, t]]
        ok = live & (nxt >= 0)
        ok &= ~dead[np.maximum(nxt, 0)]
        mk = np.where(ok, marks[qq, word[:, t]], 0)
        rounds += ok & ((frontier & ~mk) == 0)
        new, _ = frontier_update(frontier, mk, full)
        frontier = np.where(ok, new, frontier)
    return rounds
