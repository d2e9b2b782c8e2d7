"""Guards: sets of valuations of the atomic propositions, held as int bitsets.

With APs ``aps = (p0, ..., pk-1)`` a *valuation* is an int ``v`` in ``[0, 2**k)`` whose bit
``i`` says whether ``p_i`` holds.  A *guard* is an int whose bit ``v`` is set iff valuation
``v`` satisfies it, so conjunction is ``&``, disjunction is ``|`` and the full guard is
``2**(2**k) - 1``.  This is exact and fast for the AP counts of real specs (up to ~16).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, TypeVar

from ltlsynth.errors import FormulaError
from ltlsynth.ltl import formula as F
from ltlsynth.ltl.formula import Ap
from ltlsynth.ltl.printer import to_spot

if TYPE_CHECKING:
    from ltlsynth.ltl.formula import Formula

T = TypeVar("T")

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
    """The guard ``p_i`` (or ``!p_i``) over ``k`` APs.

    Valuations with bit ``i`` set come in runs of ``2^i`` every ``2^(i+1)``: one block is
    built and repeated by a multiplication (linear in the guard's bits; a loop over the
    ``2^k`` valuations is quadratic and takes seconds at 20 APs, which a hostile HOA file
    could ask for thousands of times).
    """
    if not 0 <= i < k:
        raise FormulaError(f"AP index {i} out of range for {k} atomic propositions")
    half = 1 << i
    block = 2 * half
    reps = 1 << (k - i - 1)
    pattern = ((1 << half) - 1) << half
    g = pattern * (((1 << (block * reps)) - 1) // ((1 << block) - 1))
    return g if positive else full(k) ^ g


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
    check_ap_count(n)  # before widening to 2^n bits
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


def letter_classes(guards: Iterable[int], full: int) -> list[int]:
    """Partition the valuations ``full`` into the classes that no guard distinguishes.

    The classes are the non-empty atoms of the Boolean algebra the guards generate, found
    by refining ``[full]`` with one guard at a time (cost: guards × classes).
    """
    parts = [full]
    for g in dict.fromkeys(guards):
        if g == full or not g:
            continue
        nxt = []
        for c in parts:
            a = c & g
            if a and a != c:
                nxt.append(a)
                nxt.append(c & ~g)
            else:
                nxt.append(c)
        parts = nxt
    return parts


def split_by_targets(items: Iterable[tuple[int, T]], full: int) -> dict[frozenset[T], int]:
    """Map each non-empty set ``S`` of targets to the valuations whose enabled targets are ``S``.

    ``items`` are ``(guard, target)`` pairs (targets hashable, repeats allowed): valuation
    ``v`` enables the targets of the pairs whose guard holds at ``v``.  This is the successor
    function of a subset construction grouped by successor, computed in one refinement pass:
    guards of the same target are united first, then each class of the partition carries
    the bitmask of the (distinct) targets enabled on it, so no class is tested against every
    pair afterwards (the quadratic part of the textbook loop).
    """
    by_target: dict[T, int] = {}
    for g, t in items:
        by_target[t] = by_target.get(t, 0) | g
    targets = list(by_target)
    parts: list[tuple[int, int]] = [(full, 0)]
    for j, t in enumerate(targets):
        g = by_target[t]
        bit = 1 << j
        if g == full:
            parts = [(c, m | bit) for c, m in parts]
            continue
        nxt: list[tuple[int, int]] = []
        for c, m in parts:
            a = c & g
            if not a:
                nxt.append((c, m))
            elif a == c:
                nxt.append((c, m | bit))
            else:
                nxt.append((a, m | bit))
                nxt.append((c & ~g, m))
        parts = nxt
    grouped: dict[int, int] = {}
    for c, m in parts:
        if m:
            grouped[m] = grouped.get(m, 0) | c
    out: dict[frozenset[T], int] = {}
    for m, c in grouped.items():
        key = frozenset(targets[j] for j in range(m.bit_length()) if m >> j & 1)
        out[key] = c
    return out


# ===================================================================== guards <-> formulas
#: Up to this many APs :func:`cubes` asks sympy for a minimum DNF; above it, or for guards
#: with more minterms than :data:`SYMPY_MAX_MINTERMS`, the irredundant cover alone is used.
SYMPY_MAX_APS = 8
SYMPY_MAX_MINTERMS = 96

Cube = tuple[tuple[int, bool], ...]
"""A conjunction of literals ``(ap index, positive)``, sorted by index; ``()`` is ``true``."""


def guard_from_formula(formula: Formula, aps: Sequence[str]) -> int:
    """Return the guard of a propositional formula over ``aps``.

    Temporal operators and APs outside ``aps`` raise :class:`FormulaError`.
    """
    k = len(aps)
    check_ap_count(k)
    index = {p: i for i, p in enumerate(aps)}
    all_ = full(k)
    memo: dict[F.Formula, int] = {}

    def go(f: F.Formula) -> int:
        g = memo.get(f)
        if g is not None:
            return g
        if isinstance(f, F.Constant):
            g = all_ if f.value else 0
        elif isinstance(f, F.Ap):
            if f.name not in index:
                raise FormulaError(f"atomic proposition {f.name!r} is not among {tuple(aps)}")
            g = literal(index[f.name], k)
        elif isinstance(f, F.Not):
            g = all_ & ~go(f.arg)
        elif isinstance(f, F.And):
            g = all_
            for x in f.args:
                g &= go(x)
        elif isinstance(f, F.Or):
            g = 0
            for x in f.args:
                g |= go(x)
        elif isinstance(f, F.Implies):
            g = (all_ & ~go(f.left)) | go(f.right)
        elif isinstance(f, F.Equiv):
            g = all_ & ~(go(f.left) ^ go(f.right))
        elif isinstance(f, F.Xor):
            g = go(f.left) ^ go(f.right)
        else:
            raise FormulaError(f"{f} is not propositional: a guard cannot contain {f.kind}")
        memo[f] = g
        return g

    return go(formula)


def _cofactors(f: int, i: int, k: int) -> tuple[int, int]:
    """The cofactors ``f|p_i=0`` and ``f|p_i=1`` as guards that do not depend on ``p_i``."""
    pos = _literal_cached(i, k)
    step = 1 << i
    f1 = f & pos
    f0 = f & ~pos
    return f0 | (f0 << step), f1 | (f1 >> step)


_LITERALS: dict[tuple[int, int], int] = {}


def _literal_cached(i: int, k: int) -> int:
    g = _LITERALS.get((i, k))
    if g is None:
        g = _LITERALS[(i, k)] = literal(i, k)
    return g


def _isop(lower: int, upper: int, i: int, k: int) -> tuple[list[list[tuple[int, bool]]], int]:
    """Minato–Morreale irredundant sum of products of some ``g`` with ``lower ⊆ g ⊆ upper``."""
    if lower == 0:
        return [], 0
    all_ = full(k)
    if upper == all_:
        return [[]], all_
    while i < k:
        l0, l1 = _cofactors(lower, i, k)
        u0, u1 = _cofactors(upper, i, k)
        if l0 != l1 or u0 != u1:
            break
        i += 1
    else:  # pragma: no cover - a constant function was handled above
        return [[]], all_
    c0, g0 = _isop(l0 & ~u1, u0, i + 1, k)
    c1, g1 = _isop(l1 & ~u0, u1, i + 1, k)
    rest = (l0 & ~g0) | (l1 & ~g1)
    cs, gs = _isop(rest, u0 & u1, i + 1, k)
    pos = _literal_cached(i, k)
    cover = (g0 & ~pos & all_) | (g1 & pos) | gs
    cubes = [[*c, (i, False)] for c in c0] + [[*c, (i, True)] for c in c1] + cs
    return cubes, cover


def _sympy_cubes(guard: int, k: int) -> list[Cube] | None:
    try:
        from sympy import And, Not, Or, Symbol, false, true
        from sympy.logic import SOPform
    except ImportError:  # pragma: no cover - sympy is a dependency
        return None
    syms = [Symbol(f"p{i}") for i in range(k)]
    minterms = [[v >> i & 1 for i in range(k)] for v in valuations(guard)]
    expr = SOPform(syms, minterms)
    if expr is true:
        return [()]
    if expr is false:
        return []
    out: list[Cube] = []
    for term in expr.args if isinstance(expr, Or) else (expr,):
        lits = term.args if isinstance(term, And) else (term,)
        cube = []
        for lit in lits:
            if isinstance(lit, Not):
                cube.append((syms.index(lit.args[0]), False))
            else:
                cube.append((syms.index(lit), True))
        out.append(tuple(sorted(cube)))
    return out


_CUBES: dict[tuple[int, int], tuple[Cube, ...]] = {}


def cubes(guard: int, k: int) -> tuple[Cube, ...]:
    """Return a short DNF of ``guard`` over ``k`` APs as a tuple of cubes (cached).

    For up to :data:`SYMPY_MAX_APS` APs (and not too many minterms) sympy's ``SOPform``
    (Quine–McCluskey) gives a minimum cover; otherwise, or when it would be longer, the
    Minato–Morreale irredundant cover is used.  ``()`` is ``false`` and ``((),)`` is ``true``.
    The cubes are sorted, so the result is deterministic.
    """
    key = (guard, k)
    hit = _CUBES.get(key)
    if hit is not None:
        return hit
    all_ = full(k)
    if not 0 <= guard <= all_:
        raise FormulaError(f"guard out of range for {k} atomic propositions")
    if guard == 0:
        result: list[Cube] = []
    elif guard == all_:
        result = [()]
    else:
        raw, _ = _isop(guard, guard, 0, k)
        result = [tuple(sorted(c)) for c in raw]
        if (
            k <= SYMPY_MAX_APS
            and bin(guard).count("1") <= SYMPY_MAX_MINTERMS
            and len(result) > 1
            and not _all_essential(result, guard, k)
        ):
            alt = _sympy_cubes(guard, k)
            if alt is not None and _cost(alt) < _cost(result):
                result = alt
    ordered = tuple(sorted(result, key=lambda c: (len(c), c)))
    if len(_CUBES) > 100_000:
        _CUBES.clear()
    _CUBES[key] = ordered
    return ordered


def _all_essential(cover: Sequence[Cube], guard: int, k: int) -> bool:
    """Whether every cube of ``cover`` is an essential prime implicant of ``guard``.

    A cube ``c`` is one when some minterm ``m`` of it has no neighbour ``m ⊕ e_i`` in
    ``guard`` across any of ``c``'s literals: every implicant containing ``m`` then keeps
    all of ``c``'s literals, so lies inside ``c``.  A cover of such cubes is a minimum one
    (cubes and literals): any cover needs, for each ``c``, a cube holding ``c``'s witness,
    inside ``c`` and inside no other cube of the cover.  Then sympy's ``SOPform`` cannot
    be cheaper and is not asked (nor imported).
    """
    for cube in cover:
        g = cube_guard(cube, k)
        flips = [1 << i for i, _ in cube]
        for m in valuations(g):
            if not any(guard >> (m ^ f) & 1 for f in flips):
                break
        else:
            return False
    return True


def _cost(cs: Sequence[Cube]) -> tuple[int, int]:
    return len(cs), sum(len(c) for c in cs)


def cube_guard(cube: Cube, k: int) -> int:
    """The guard of one cube."""
    g = full(k)
    for i, positive in cube:
        g &= _literal_cached(i, k) if positive else full(k) & ~_literal_cached(i, k)
    return g


def guard_to_formula(guard: int, aps: Sequence[str]) -> Formula:
    """Return a short DNF formula equivalent to ``guard`` (``TRUE``/``FALSE`` for full/empty)."""
    cs = cubes(guard, len(aps))
    if not cs:
        return F.FALSE
    terms = []
    for c in cs:
        lits = [F.Ap(aps[i]) if pos else F.Not(F.Ap(aps[i])) for i, pos in c]
        terms.append(F.And(*lits) if lits else F.TRUE)
    return F.Or(*terms)


def guard_to_str(guard: int, aps: Sequence[str], syntax: str = "spot") -> str:
    """Print ``guard`` as a short DNF.

    ``syntax="hoa"``: AP indices, ``0&!1 | 2``, ``t``/``f`` (HOA label expressions);
    ``"spot"``: AP names in Spot's syntax, ``a & !b | c``, ``true``/``false``;
    ``"dot"``: AP names, ``a&!b | c``, ``t``/``f`` (compact, for edge labels).
    """
    if syntax not in ("spot", "hoa", "dot"):
        raise FormulaError(f"unknown guard syntax {syntax!r} (spot, hoa or dot)")
    cs = cubes(guard, len(aps))
    if syntax == "hoa":
        name: Callable[[int], str] = str
        t, f, conj = "t", "f", "&"
    else:

        def name(i: int) -> str:
            return to_spot(Ap(aps[i]))

        t, f = ("true", "false") if syntax == "spot" else ("t", "f")
        conj = " & " if syntax == "spot" else "&"
    if not cs:
        return f
    terms = []
    for c in cs:
        terms.append(conj.join(("" if pos else "!") + name(i) for i, pos in c) if c else t)
    return " | ".join(terms)
