"""Evaluate LTL on many finite runs at once under H-bounded finite-trace semantics (LTLf).

This is the headline figure of a certificate (DESIGN.md, "Honesty of a certificate"): φ read
on the first ``H`` letters of each run, with the finite-trace semantics of De Giacomo & Vardi
(IJCAI 2013) — ``X a`` is false at the last letter (strong next), ``F``/``U`` must be
fulfilled within the word, ``G``/``R``/``W`` need only hold up to its end, and ``M`` is strong
release.  The reading is exactly that of :func:`ltlsynth.ltl.semantics.holds_finite` (the
per-word reference, tested against this module), including its reductions::

    G a = ¬F¬a      a R b = ¬(¬a U ¬b)      a W b = (a U b) ∨ G a      a M b = b U (a ∧ b)

Vectorisation.  Words are an integer array ``[N, T]`` of letters as valuation bitmasks (bit
``i`` ⇔ ``aps[i]``, the convention of :mod:`ltlsynth.automata.guards` and of
``Product.labels_to_valuation``); run ``n`` may be shorter than ``T`` (``lengths[n]``).  Each
distinct subformula gets one truth matrix ``bool[N, T]``, computed children first.  Positions
at or after a run's end are held *false* in every matrix ("nothing is there"), so that
negation is ``¬a ∧ valid`` and ``X a`` at ``t`` is simply ``a`` at ``t + 1``.  The matrices are
held time-major (``[T, N]``, each time step one contiguous row of runs), so ``a U b`` is one
backward pass over time, ``Z_t = b_t ∨ (a_t ∧ Z_{t+1})``, of two in-place numpy operations on
a row of all runs per step (``F`` likewise, with one).  The cost is O(T·|φ|) per run;
the Python loop costs O(T) calls per ``U``/``R``/``W``/``M`` whatever the number of runs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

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

__all__ = ["evaluate_finite", "truth_finite"]


def _check_words(
    words: object, lengths: object
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Return ``words`` as int64 ``[N, T]``, the validity mask (or None) and the lengths."""
    w = np.asarray(words)
    if w.ndim == 1 and w.size == 0:
        w = w.reshape(0, 0)
    if w.ndim != 2:
        raise CheckError(f"words must be an integer array of shape [N, T], not of shape {w.shape}")
    if w.size and not np.issubdtype(w.dtype, np.integer):
        raise CheckError(f"words must hold integer letters (valuation bitmasks), not {w.dtype}")
    if w.size and int(w.min()) < 0:
        raise CheckError("letters are valuation bitmasks and cannot be negative")
    top = int(w.max()) if w.size else 0
    # the narrowest unsigned type: shifting and masking uint8 rows is several times faster
    dtype = next(d for d in (np.uint8, np.uint16, np.uint32, np.uint64) if top <= np.iinfo(d).max)
    w = w.astype(dtype, copy=False)
    n, t = w.shape
    if lengths is None:
        if t == 0 and n > 0:
            raise CheckError("finite-trace semantics needs non-empty words (T = 0 given)")
        return w, None, np.full(n, t, dtype=np.int64)
    ln = np.asarray(lengths)
    if ln.shape != (n,):
        raise CheckError(f"lengths must have shape ({n},), not {ln.shape}")
    if ln.size and not np.issubdtype(ln.dtype, np.integer):
        raise CheckError(f"lengths must be integers, not {ln.dtype}")
    ln = ln.astype(np.int64, copy=False)
    if ln.size and (ln.min() < 1 or ln.max() > t):
        raise CheckError(f"every length must lie in 1..{t} (finite words are non-empty)")
    valid = np.arange(t)[None, :] < ln[:, None]
    return w, (None if bool(valid.all()) else valid), ln


def _ap_index(formula: Formula, aps: Sequence[str]) -> dict[str, int]:
    if isinstance(aps, str):
        raise CheckError("aps must be a sequence of AP names, not one string")
    names = list(aps)
    if len(set(names)) != len(names):
        raise CheckError(f"duplicate atomic propositions in {tuple(names)}")
    index = {name: i for i, name in enumerate(names)}
    missing = sorted(formula.aps() - set(index))
    if missing:
        raise CheckError(
            f"the formula uses {', '.join(missing)}, which the words do not record"
            f" (their APs are {', '.join(names) or 'none'})"
        )
    if len(names) > 62:
        raise CheckError(f"{len(names)} APs do not fit an int64 letter (at most 62)")
    return index


def _until(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a U b`` on time-major truth values ``[T, N]``: one backward pass over time."""
    z = np.empty_like(b)
    z[-1] = b[-1]
    for t in range(b.shape[0] - 2, -1, -1):
        np.logical_and(a[t], z[t + 1], out=z[t])
        np.logical_or(z[t], b[t], out=z[t])
    return z


def _eventually(a: np.ndarray) -> np.ndarray:
    """``F a`` on time-major truth values: a backward running OR over time.

    (A loop of in-place row operations: ``np.logical_or.accumulate`` along a reversed axis 0
    is over ten times slower on ``[1000, 10⁴]`` arrays.)
    """
    z = np.empty_like(a)
    z[-1] = a[-1]
    for t in range(a.shape[0] - 2, -1, -1):
        np.logical_or(a[t], z[t + 1], out=z[t])
    return z


def _truth(formula: Formula, words: object, aps: Sequence[str], lengths: object) -> np.ndarray:
    """Return the truth of ``formula`` at every position, time-major: ``bool[T, N]``."""
    if not isinstance(formula, Formula):
        raise CheckError(f"expected a Formula, not {type(formula).__name__}")
    w, valid, _ = _check_words(words, lengths)
    index = _ap_index(formula, aps)
    n, t = w.shape
    wt = np.ascontiguousarray(w.T)
    vt = None if valid is None else np.ascontiguousarray(valid.T)
    if t == 0:
        return np.zeros((0, n), dtype=bool)
    full = np.ones((t, n), dtype=bool) if vt is None else vt

    def neg(a: np.ndarray) -> np.ndarray:
        return ~a if vt is None else ~a & vt

    def nxt(a: np.ndarray) -> np.ndarray:
        out = np.zeros_like(a)
        out[:-1] = a[1:]
        return out

    vals: dict[Formula, np.ndarray] = {}
    for node in formula.subformulas():
        v: np.ndarray
        if isinstance(node, Ap):
            v = ((wt >> wt.dtype.type(index[node.name])) & 1).astype(bool)
            if vt is not None:
                v &= vt
        elif isinstance(node, Constant):
            v = full.copy() if node.value else np.zeros((t, n), dtype=bool)
        elif isinstance(node, Not):
            v = neg(vals[node.arg])
        elif isinstance(node, And):
            v = vals[node.args[0]].copy()
            for c in node.args[1:]:
                v &= vals[c]
        elif isinstance(node, Or):
            v = vals[node.args[0]].copy()
            for c in node.args[1:]:
                v |= vals[c]
        elif isinstance(node, X):
            v = nxt(vals[node.arg])
        elif isinstance(node, F):
            v = _eventually(vals[node.arg])
        elif isinstance(node, G):
            v = neg(_eventually(neg(vals[node.arg])))
        elif isinstance(node, U):
            v = _until(vals[node.left], vals[node.right])
        elif isinstance(node, R):
            v = neg(_until(neg(vals[node.left]), neg(vals[node.right])))
        elif isinstance(node, W):
            a, b = vals[node.left], vals[node.right]
            v = _until(a, b) | neg(_eventually(neg(a)))
        elif isinstance(node, M):
            a, b = vals[node.left], vals[node.right]
            v = _until(b, a & b)
        elif isinstance(node, Implies):
            v = neg(vals[node.left]) | vals[node.right]
        elif isinstance(node, Equiv):
            v = neg(vals[node.left] ^ vals[node.right])
        elif isinstance(node, Xor):
            v = vals[node.left] ^ vals[node.right]
        else:  # pragma: no cover - every node class of ltl.formula is handled above
            raise CheckError(f"unknown formula node {type(node).__name__}")
        vals[node] = v
    return vals[formula]


def truth_finite(
    formula: Formula,
    words: np.ndarray,
    aps: Sequence[str],
    lengths: np.ndarray | None = None,
) -> np.ndarray:
    """Return the finite-trace truth of ``formula`` at every position: ``bool[N, T]``.

    Entry ``[n, t]`` says whether the suffix of run ``n`` that starts at ``t`` (and ends at
    ``lengths[n]``) satisfies ``formula``; positions at or past a run's end are False.
    """
    return np.ascontiguousarray(_truth(formula, words, aps, lengths).T)


def evaluate_finite(
    formula: Formula,
    words: np.ndarray,
    aps: Sequence[str],
    lengths: np.ndarray | None = None,
) -> np.ndarray:
    """Return, per run, whether ``formula`` holds on its finite word: ``bool[N]``.

    ``words`` is ``int[N, T]`` of letters as valuation bitmasks over ``aps`` (bit ``i`` ⇔
    ``aps[i]``); ``lengths`` (``int[N]``, each in ``1..T``) cuts run ``n`` to its first
    ``lengths[n]`` letters, the rest of the row being ignored.  Every AP of the formula must
    be among ``aps`` (a missing one is an error rather than silently false: it would mean the
    traces recorded the wrong labels).  Same reading as
    :func:`ltlsynth.ltl.semantics.holds_finite`; bad input raises
    :class:`~ltlsynth.errors.CheckError`.
    """
    truth = _truth(formula, words, aps, lengths)
    if truth.shape[0] == 0:
        return np.zeros(truth.shape[1], dtype=bool)
    return truth[0].copy()
