"""Judge finite runs against the infinite-trace property: satisfied, violated or undetermined.

A finite prefix ``u`` of a run decides an LTL property φ only in two cases (Kupferman &
Vardi, "Model checking of safety properties", FMSD 2001):

* ``u`` is a **bad prefix** — no infinite continuation satisfies φ — and the run is
  **violated**;
* ``u`` is a **good prefix** — every continuation satisfies φ, i.e. ``u`` is bad for ¬φ — and
  the run is **satisfied**.

Otherwise it is **undetermined**.  With an automaton ``A`` for φ (here the TGBA of
:func:`ltlsynth.automata.translate.translate`), ``u`` is bad iff no state reachable on ``u``,
over every nondeterministic choice and every jump, has a non-empty language.  A state's
language is non-empty iff it reaches an accepting SCC (one whose internal edges carry every
acceptance set; Couvreur, FM'99), which :func:`ltlsynth.automata.minimise.accepting_sccs` and
``spread`` decide.  So each run tracks the set of *live* states reachable on its prefix; the
prefix is bad exactly when that set is empty.  Running the same on the automaton of ¬φ gives
the good prefixes.

Vectorisation.  The reachable live sets are the states of the subset automaton of ``A``
restricted to live states, which is deterministic: one table ``next[set, letter]``.  The
table is built lazily — only the (set, letter) pairs that some run actually meets are
expanded, from per-state successor bitmasks over the automaton's own valuations (Python
ints, so any number of states; caller letters that agree on the formula's APs share an
entry) — and every time step is then a single numpy gather ``ids = next[ids, letters[t]]``
over all runs (letters time-major, one contiguous row per step).  This replaces the
per-state bitmask loop (one pass per automaton state per step) by one gather per step; the
distinct sets met are few in practice (the subset automaton of a reach/avoid formula has a
handful of states).  Written by hand: Spot decides safety classes and builds monitors, but
nothing classifies numpy batches of prefixes; ``benchmarks/check_stats.py`` measures it
against a per-run set-of-states loop.

Counting undetermined runs as failures gives a sound lower bound on ``P(φ)``, counting them as
successes a sound upper bound (:func:`interval_infinite`).  For properties with no good
prefix at all (reach-and-stay ``F G t``, recurrence ``G F t``) every run that satisfies φ is
undetermined: :attr:`VerdictChecker.can_be_satisfied_finitely` says so, for the report.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from functools import cached_property

import numpy as np

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.language import intersects
from ltlsynth.automata.minimise import accepting_sccs, spread
from ltlsynth.automata.translate import translate
from ltlsynth.check.bounds import interval, interval_from_outcomes
from ltlsynth.errors import CheckError, ResourceLimitError
from ltlsynth.ltl.formula import Formula, Not
from ltlsynth.ltl.parser import parse

__all__ = [
    "SATISFIED",
    "UNDETERMINED",
    "VIOLATED",
    "LiveSets",
    "VerdictChecker",
    "interval_infinite",
    "interval_infinite_outcomes",
]

VIOLATED = np.int8(-1)
UNDETERMINED = np.int8(0)
SATISFIED = np.int8(1)

#: Past this many distinct live sets the eager subset exploration behind the
#: ``can_be_…_finitely`` answers gives up (and they answer None, "unknown").
MAX_SUBSETS = 50_000

# Entries of the lazily built table next[set, letter] (int32, so also the flat index bound).
_MAX_TABLE = 1 << 28


def _live_states(aut: Automaton) -> list[bool]:
    """Return which states have a non-empty language (reach an accepting SCC)."""
    n = aut.num_states
    pred: list[list[int]] = [[] for _ in range(n)]
    for e in aut.edges:
        pred[e.dst].append(e.src)
    for s, d in aut.jumps:
        pred[d].append(s)
    comp, acc = accepting_sccs(aut)
    return spread(pred, [comp[q] in acc for q in range(n)])


class LiveSets:
    """The lazily built subset automaton of ``aut`` on its live states, over ``aps`` letters.

    Set ids index :attr:`sets` (bitmasks of live states); id 0 is the empty set (the prefix is
    bad), id 1 the initial live set (the jump closure of the initial states).  Letters are
    valuations over the caller's ``aps``, which must include every AP of ``aut``.
    """

    def __init__(self, aut: Automaton, aps: Sequence[str]) -> None:
        index = {p: i for i, p in enumerate(aps)}
        missing = [p for p in aut.aps if p not in index]
        if missing:
            raise CheckError(
                f"the property uses {', '.join(missing)}, which the runs do not record"
                f" (their APs are {', '.join(aps) or 'none'})"
            )
        self.num_letters = 1 << len(aps)
        live = _live_states(aut)
        n = aut.num_states
        jumps = [[d for d in aut.jumps_from[q] if live[d]] for q in range(n)]

        def close(mask: int) -> int:
            stack = [q for q in range(n) if mask >> q & 1]
            while stack:
                q = stack.pop()
                for d in jumps[q]:
                    if not mask >> d & 1:
                        mask |= 1 << d
                        stack.append(d)
            return mask

        # the automaton valuation of each caller letter (APs the formula lacks are ignored)
        to_aut = np.zeros(self.num_letters, dtype=np.int64)
        caller = np.arange(self.num_letters, dtype=np.int64)
        for j, p in enumerate(aut.aps):
            to_aut |= ((caller >> index[p]) & 1) << j
        self._to_aut = to_aut
        #: one caller letter per automaton valuation, for exploring the subset automaton
        self._representatives = np.unique(to_aut, return_index=True)[1].tolist()
        # succ[q][av]: bitmask of the live successors of q on automaton valuation av,
        # jump-closed
        by_edge: list[list[Edge]] = [[e for e in aut.out[q] if live[e.dst]] for q in range(n)]
        self._succ: list[list[int]] = []
        for q in range(n):
            row = []
            for av in range(1 << len(aut.aps)):
                m = 0
                for e in by_edge[q]:
                    if e.guard >> av & 1:
                        m |= 1 << e.dst
                row.append(close(m) if m else 0)
            self._succ.append(row)
        init = 0
        for q in aut.initial:
            if live[q]:
                init |= 1 << q
        self.sets: list[int] = [0]
        self._ids: dict[int, int] = {0: 0}
        self._table = np.full((16, self.num_letters), -1, dtype=np.int32)
        self._table[0, :] = 0
        self._size = 1
        self.initial = self._id(close(init))

    def _id(self, mask: int) -> int:
        i = self._ids.get(mask)
        if i is None:
            if (len(self.sets) + 1) * self.num_letters > _MAX_TABLE:
                raise ResourceLimitError(
                    f"the runs meet more than {len(self.sets)} distinct sets of automaton"
                    " states: the verdict table would not fit in memory"
                )
            i = self._ids[mask] = len(self.sets)
            self.sets.append(mask)
            if i >= self._table.shape[0]:
                grown = np.full((2 * self._table.shape[0], self.num_letters), -1, dtype=np.int32)
                grown[: self._table.shape[0]] = self._table
                self._table = grown
        return i

    def _expand(self, i: int, v: int) -> int:
        av = int(self._to_aut[v])
        mask = self.sets[i]
        out = 0
        q = 0
        while mask:
            if mask & 1:
                out |= self._succ[q][av]
            mask >>= 1
            q += 1
        j = self._id(out)
        # every caller letter that agrees on the automaton's APs goes the same way
        self._table[i, self._to_aut == av] = j
        return j

    def step(self, ids: np.ndarray, letters: np.ndarray) -> np.ndarray:
        """Return the set ids after reading ``letters`` (one per run) from ``ids``."""
        # A flat take with int32 indices is about 3x faster than 2-d fancy indexing.
        flat_index = ids * np.int32(self.num_letters) + letters
        nxt = np.take(self._table.reshape(-1), flat_index)
        if int(nxt.min(initial=0)) < 0:
            for pair in np.unique(flat_index[nxt < 0]).tolist():
                i, v = divmod(pair, self.num_letters)
                if self._table[i, v] < 0:  # not filled by an expansion earlier in this loop
                    self._expand(i, v)
            nxt = np.take(self._table.reshape(-1), flat_index)
        return nxt

    def reaches_empty(self, limit: int = MAX_SUBSETS) -> bool | None:
        """Return whether some finite word leads to the empty set (None past ``limit`` sets).

        The limit shrinks with the alphabet so that the exploration never takes more than a
        quarter of the table's memory budget.
        """
        if self.initial == 0:
            return True
        limit = max(1, min(limit, _MAX_TABLE // (4 * self.num_letters)))
        seen = {self.initial}
        queue = deque([self.initial])
        while queue:
            i = queue.popleft()
            for v in self._representatives:
                j = int(self._table[i, v])
                if j < 0:
                    j = self._expand(i, v)
                if j == 0:
                    return True
                if j not in seen:
                    if len(seen) >= limit:
                        return None
                    seen.add(j)
                    queue.append(j)
        return False


def _closure_automaton(aut: Automaton) -> Automaton:
    """Return the automaton of the safety closure of ``aut``'s language.

    Keep the live states only and accept every infinite run: a word is accepted iff every
    prefix has a live run, i.e. iff it has no bad prefix (for finitely branching automata,
    by König's lemma).
    """
    live = _live_states(aut)
    keep = {q: i for i, q in enumerate(q for q in range(aut.num_states) if live[q])}
    return Automaton(
        aps=aut.aps,
        num_states=len(keep),
        initial=tuple(keep[q] for q in aut.initial if q in keep),
        edges=tuple(
            Edge(keep[e.src], e.guard, keep[e.dst], frozenset({0}))
            for e in aut.edges
            if e.src in keep and e.dst in keep
        ),
        num_sets=1,
        jumps=tuple((keep[s], keep[d]) for s, d in aut.jumps if s in keep and d in keep),
    )


class VerdictChecker:
    """Classify finite runs as satisfying, violating or not deciding an LTL property.

    ``formula`` is the property φ (a :class:`~ltlsynth.ltl.formula.Formula` or its Spot text),
    ``aps`` the APs the runs' letters are valuations over (bit ``i`` ⇔ ``aps[i]``; the
    product's convention).  φ and ¬φ are translated to TGBAs once; ``max_states`` bounds each
    translation (:class:`~ltlsynth.errors.ResourceLimitError` past it).
    """

    def __init__(
        self, formula: Formula | str, aps: Sequence[str], *, max_states: int = 10_000
    ) -> None:
        if isinstance(formula, str):
            formula = parse(formula)
        if not isinstance(formula, Formula):
            raise CheckError(f"expected a Formula or its text, not {type(formula).__name__}")
        if isinstance(aps, str):
            raise CheckError("aps must be a sequence of AP names, not one string")
        self.aps = tuple(aps)
        if len(set(self.aps)) != len(self.aps):
            raise CheckError(f"duplicate atomic propositions in {self.aps}")
        if len(self.aps) > 16:
            raise CheckError(f"{len(self.aps)} APs: the verdict tables support at most 16")
        missing = sorted(formula.aps() - set(self.aps))
        if missing:
            raise CheckError(
                f"the property uses {', '.join(missing)}, which the runs do not record"
                f" (their APs are {', '.join(self.aps) or 'none'})"
            )
        self.formula = formula
        self.automaton = translate(formula, kind="tgba", max_states=max_states)
        self.negation = translate(Not(formula), kind="tgba", max_states=max_states)
        self._pos = LiveSets(self.automaton, self.aps)
        self._neg = LiveSets(self.negation, self.aps)

    # ------------------------------------------------------------------ per-run verdicts
    def _letters(self, words: object, lengths: object) -> tuple[np.ndarray, np.ndarray]:
        w = np.asarray(words)
        if w.ndim != 2:
            raise CheckError(f"words must be an integer array of shape [N, T], not {w.shape}")
        if w.size and not np.issubdtype(w.dtype, np.integer):
            raise CheckError(f"words must hold integer letters (valuation bitmasks), not {w.dtype}")
        w = w.astype(np.int64, copy=False)
        if w.size and (w.min() < 0 or w.max() >= self._pos.num_letters):
            raise CheckError(
                f"a letter lies outside 0..{self._pos.num_letters - 1}, the valuations of"
                f" {len(self.aps)} APs"
            )
        n, t = w.shape
        if lengths is None:
            return w, np.full(n, t, dtype=np.int64)
        ln = np.asarray(lengths)
        if ln.shape != (n,):
            raise CheckError(f"lengths must have shape ({n},), not {ln.shape}")
        if ln.size and not np.issubdtype(ln.dtype, np.integer):
            raise CheckError(f"lengths must be integers, not {ln.dtype}")
        ln = ln.astype(np.int64, copy=False)
        if ln.size and (ln.min() < 0 or ln.max() > t):
            raise CheckError(f"every length must lie in 0..{t}")
        return w, ln

    def _run(
        self, live: LiveSets, wt: np.ndarray, ln: np.ndarray | None, times: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Run ``live`` over time-major letters ``wt[T, N]``; return the final set ids and,
        with ``times``, how many letters each run read before its set became empty (−1:
        never).  The empty set (id 0) is absorbing, so no masking is needed after it."""
        n = wt.shape[1]
        ids = np.full(n, live.initial, dtype=np.int32)
        hit = None
        if times:
            hit = np.where(ids == 0, 0, -1).astype(np.int64)
        for k in range(wt.shape[0]):
            nxt = live.step(ids, wt[k])
            if ln is not None:
                nxt = np.where(ln > k, nxt, ids)
            if hit is not None:
                hit[(nxt == 0) & (ids != 0)] = k + 1
            ids = nxt
            if k % 64 == 63 and not ids.any():
                break
        return ids, hit

    def classify(
        self,
        words: np.ndarray,
        lengths: np.ndarray | None = None,
        *,
        times: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Return the verdict of each run's prefix: ``int8[N]`` of VIOLATED/UNDETERMINED/SATISFIED.

        ``words`` is ``int[N, T]`` of letters over :attr:`aps`; ``lengths`` (``int[N]``, each
        in ``0..T``) cuts run ``n`` to its first ``lengths[n]`` letters.  With ``times=True``
        also return ``int64[N]``: the length of the shortest prefix that decided the verdict
        (−1 for undetermined runs).
        """
        w, ln = self._letters(words, lengths)
        small = np.uint8 if self._pos.num_letters <= 256 else np.uint16
        wt = np.ascontiguousarray(w.T.astype(small))  # one contiguous row of runs per step
        cut = None if bool((ln == w.shape[1]).all()) else ln
        n = w.shape[0]
        never = np.zeros(n, dtype=bool), (np.full(n, -1, dtype=np.int64) if times else None)
        # An automaton whose subset automaton never reaches the empty set need not be run.
        if self.can_be_violated_finitely is False:
            bad, bad_t = never
        else:
            bad_ids, bad_t = self._run(self._pos, wt, cut, times)
            bad = bad_ids == 0
        if self.can_be_satisfied_finitely is False:
            good, good_t = never
        else:
            good_ids, good_t = self._run(self._neg, wt, cut, times)
            good = good_ids == 0
        if bool((bad & good).any()):  # pragma: no cover - a translation bug
            raise CheckError("a prefix came out both good and bad: the automata disagree")
        verdict = np.zeros(w.shape[0], dtype=np.int8)
        verdict[bad] = VIOLATED
        verdict[good] = SATISFIED
        if times:
            assert bad_t is not None and good_t is not None
            return verdict, np.where(bad, bad_t, good_t)
        return verdict

    def counts(self, words: np.ndarray, lengths: np.ndarray | None = None) -> tuple[int, int, int]:
        """Return ``(satisfied, violated, undetermined)`` over the runs."""
        v = np.asarray(self.classify(words, lengths))
        s, b = int((v == SATISFIED).sum()), int((v == VIOLATED).sum())
        return s, b, int(v.size) - s - b

    def live_states(self, word: Sequence[int]) -> tuple[frozenset[int], frozenset[int]]:
        """Return the live states of φ's and of ¬φ's automaton reachable on ``word``.

        ``word`` is a sequence of letters (valuations over :attr:`aps`); the states index
        :attr:`automaton` and :attr:`negation`.  The prefix is bad iff the first set is empty,
        good iff the second is.
        """
        w = np.asarray([list(word)], dtype=np.int64).reshape(1, -1)
        out = []
        for live in (self._pos, self._neg):
            ids = np.array([live.initial], dtype=np.int32)
            for k in range(w.shape[1]):
                ids = live.step(ids, self._letters(w[:, k : k + 1], None)[0][:, 0])
            mask = live.sets[int(ids[0])]
            out.append(frozenset(q for q in range(mask.bit_length()) if mask >> q & 1))
        return out[0], out[1]

    def verdict_of_lasso(self, prefix: Sequence[int], loop: Sequence[int]) -> int:
        """Return the verdict some finite prefix of ``prefix·loop^ω`` reaches (or UNDETERMINED).

        Runs both subset automata along the lasso until the pair (set ids, position in the
        loop) repeats; a verdict not reached by then is never reached.
        """
        if len(loop) == 0:
            raise CheckError("the loop of a lasso word must be non-empty")
        letters = self._letters(np.asarray([list(prefix) + list(loop)], dtype=np.int64), None)[0]
        u = len(prefix)
        ids = [np.array([live.initial], dtype=np.int32) for live in (self._pos, self._neg)]
        seen: set[tuple[int, int, int]] = set()
        i = 0
        while True:
            if int(ids[0][0]) == 0:
                return int(VIOLATED)
            if int(ids[1][0]) == 0:
                return int(SATISFIED)
            pos = i if i < u else u + (i - u) % len(loop)
            if i >= u:
                key = (pos, int(ids[0][0]), int(ids[1][0]))
                if key in seen:
                    return int(UNDETERMINED)
                seen.add(key)
            v = letters[:, pos]
            ids = [self._pos.step(ids[0], v), self._neg.step(ids[1], v)]
            i += 1

    # ------------------------------------------------------------------ what runs can show
    @cached_property
    def can_be_violated_finitely(self) -> bool | None:
        """Whether φ has a bad prefix at all (None: too many subsets to tell)."""
        return self._pos.reaches_empty()

    @cached_property
    def can_be_satisfied_finitely(self) -> bool | None:
        """Whether φ has a good prefix at all; False for reach-and-stay ``F G t``, ``G F t``."""
        return self._neg.reaches_empty()

    @cached_property
    def is_safety(self) -> bool:
        """Whether every violating run has a bad prefix (φ is a safety property).

        Decided as ``closure(L(φ)) ∩ L(¬φ) = ∅`` (Alpern & Schneider 1987; Sistla 1994):
        φ is safety iff its language contains its safety closure.
        """
        return not intersects(_closure_automaton(self.automaton), self.negation)

    @property
    def is_safety_like(self) -> bool:
        """Alias of :attr:`is_safety`: every violation shows on some finite prefix."""
        return self.is_safety

    @cached_property
    def is_guarantee(self) -> bool:
        """Whether every satisfying run has a good prefix (φ is a guarantee/co-safety property)."""
        return not intersects(_closure_automaton(self.negation), self.automaton)

    def notes(self) -> list[str]:
        """Return plain sentences for the report on what finite runs can and cannot show."""
        out: list[str] = []
        if self.can_be_satisfied_finitely is False:
            out.append(
                "No finite run can show this property satisfied: every run that satisfies it"
                " is undetermined (it asks for something forever, e.g. reach and stay), so the"
                " infinite-trace lower bound counts no successes."
            )
        elif not self.is_guarantee:
            out.append(
                "Some runs that satisfy this property never show it on a finite prefix; they"
                " count as undetermined."
            )
        if self.can_be_violated_finitely is False:
            out.append(
                "No finite run can show this property violated: every violating run is"
                " undetermined, so the infinite-trace upper bound counts no failures."
            )
        elif not self.is_safety:
            out.append(
                "Some runs that violate this property never show it on a finite prefix; they"
                " count as undetermined."
            )
        return out


# ============================================================================ the interval
def interval_infinite(
    satisfied: int, violated: int, runs: int, confidence: float, method: str = "cp"
) -> tuple[float, float]:
    """Return bounds ``(lower, upper)`` on ``P(φ)`` from the three-valued verdict counts.

    ``P(good prefix) ≤ P(φ) ≤ P(no bad prefix)``, so ``lower`` is the method's lower bound on
    ``satisfied/N`` and ``upper`` its upper bound on ``(N − violated)/N``.  Each end is a
    one-sided bound at level ``1 − δ/2`` — the matching end of the two-sided interval at
    ``1 − δ``, which for every method of :func:`ltlsynth.check.bounds.interval` (all equal-
    tailed or symmetric) leaves ``δ/2`` on each side — so by the union bound both hold
    jointly with probability at least ``1 − δ``.  Only the fixed-size methods apply; for the
    sequential ones use :func:`interval_infinite_outcomes`.
    """
    s = _count(satisfied, "satisfied")
    b = _count(violated, "violated")
    n = _count(runs, "runs")
    if s + b > n:
        raise CheckError(f"{s} satisfied and {b} violated runs exceed the {n} runs")
    lo = interval(s, n, confidence, method).lower
    hi = interval(n - b, n, confidence, method).upper
    return lo, hi


def interval_infinite_outcomes(
    verdicts: np.ndarray, confidence: float, method: str = "cs"
) -> tuple[float, float]:
    """Return :func:`interval_infinite` from the verdicts in run order (any method).

    For ``"cs"`` (and ``"sprt"``, which reports the confidence sequence) the two ends come
    from confidence sequences on the indicators ``verdict = SATISFIED`` and
    ``verdict ≠ VIOLATED``; each end is one-sided at ``1 − δ/2`` (the sequence's two
    gamblers each spend ``δ/2``), so both hold jointly with ``1 − δ`` at every run count.
    """
    v = np.asarray(verdicts)
    if v.ndim != 1 or (v.size and not np.isin(v, (-1, 0, 1)).all()):
        raise CheckError("verdicts must be a 1-d array of -1, 0 and 1")
    lo = interval_from_outcomes(v == SATISFIED, confidence, method).lower
    hi = interval_from_outcomes(v != VIOLATED, confidence, method).upper
    return lo, hi


def _count(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 0:
        raise CheckError(f"the number of {what} runs must be a non-negative integer, not {value!r}")
    return int(value)
