"""Guards: sets of valuations of the atomic propositions, held as int bitsets.

With APs ``aps = (p0, ..., pk-1)`` a *valuation* is an int ``v`` in ``[0, 2**k)`` whose bit
``i`` says whether ``p_i`` holds.  A *guard* is an int whose bit ``v`` is set iff valuation
``v`` satisfies it, so conjunction is ``&``, disjunction is ``|`` and the full guard is
``2**(2**k) - 1``.  This is exact and fast for the AP counts of real specs (up to ~16).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

from ltlsynth.errors import FormulaError

#: Above this many APs a guard would need more than 2**20 bits.
MAX_APS = 20


def check_ap_count(k: int) -> None:
    """Refuse AP counts whose guards would not fit in memory."""
    if k > MAX_APS:
        raise FormulaError(f"{k} atomic propositions: at most {MAX_APS} are supported")


def num_valuations(k: int) -> int:
    """The number of valuations of ``k`` APs."""
    return 1 << k


def full(k: int) -> int:
    """The guard ``true`` over ``k`` APs."""
    return (1 << (1 << k)) - 1


def literal(i: int, k: int, positive: bool = True) -> int:
    """The guard ``p_i`` (or ``!p_i``) over ``k`` APs."""
    g = 0
    for v in range(1 << k):
        if bool(v >> i & 1) == positive:
            g |= 1 << v
    return g


def contains(guard: int, valuation: int) -> bool:
    """Whether ``valuation`` satisfies ``guard``."""
    return bool(guard >> valuation & 1)


def valuations(guard: int) -> Iterator[int]:
    """Yield the valuations of a guard in increasing order."""
    v = 0
    while guard:
        if guard & 1:
            yield v
        guard >>= 1
        v += 1


def valuation_of(letter: Iterable[str], aps: Sequence[str]) -> int:
    """The valuation of a letter given as a set of true AP names (names not in ``aps`` ignored)."""
    index = {p: i for i, p in enumerate(aps)}
    v = 0
    for name in letter:
        i = index.get(name)
        if i is not None:
            v |= 1 << i
    return v


def letter_of(valuation: int, aps: Sequence[str]) -> frozenset[str]:
    """The set of AP names true in ``valuation``."""
    return frozenset(p for i, p in enumerate(aps) if valuation >> i & 1)


def lift(guard: int, src_aps: Sequence[str], dst_aps: Sequence[str]) -> int:
    """Re-express a guard over ``src_aps`` as a guard over the superset ``dst_aps``.

    The new guard ignores the APs that ``src_aps`` lacks.  When ``src_aps`` is a prefix of
    ``dst_aps`` this is a repetition of the bit pattern (one multiplication).
    """
    src, dst = tuple(src_aps), tuple(dst_aps)
    if src == dst:
        return guard
    k, n = len(src), len(dst)
    if dst[:k] == src:
        block, reps = 1 << k, 1 << (n - k)
        return guard * (((1 << (block * reps)) - 1) // ((1 << block) - 1))
    try:
        index = [dst.index(p) for p in src]
    except ValueError as exc:
        raise FormulaError(f"cannot lift a guard over {src} to {dst}: {exc}") from None
    out = 0
    for v in range(1 << n):
        sv = 0
        for i, j in enumerate(index):
            if v >> j & 1:
                sv |= 1 << i
        if guard >> sv & 1:
            out |= 1 << v
    return out
