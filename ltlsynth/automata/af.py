"""The "after" function af and the asymmetric LDBA construction built on it.

af (Esparza, Křetínský, Sickert, JACM 2020, "A unified translation of linear temporal logic to
ω-automata", Sec. 3) unrolls a formula by one letter: ``af(F ψ, σ) = af(ψ, σ) | F ψ``,
``af(G ψ, σ) = af(ψ, σ) & G ψ``, ``af(X ψ, σ) = ψ``, ``af(ψ1 U ψ2, σ) = af(ψ2, σ) | (af(ψ1, σ) &
ψ1 U ψ2)`` and so on; a word ``σ w`` satisfies ``φ`` iff ``w`` satisfies ``af(φ, σ)``.  Its
values are Boolean combinations of *atoms* (literals and formulas with a temporal top
operator), kept here as a DNF (a set of clauses, each a set of atoms) with subsumed and
contradictory clauses removed, and identified up to propositional equivalence by their truth
table over the atoms (:func:`canonical`).

:func:`asymmetric_ldba` is the LDBA of the Master Theorem (Esparza, Křetínský, Sickert, LICS'18,
"One theorem to rule them all", Thm. 7 and Sec. 5; Owl's ``ldba.asymmetric``): a word ``w``
satisfies ``φ`` iff for some set ``X`` of μ-subformulas (``F U M``) and ``Y`` of ν-subformulas
(``G R W``)

1. for some ``i``, ``w_i`` satisfies ``af(φ, w_0..w_{i-1})[X]ν``,
2. every ``ψ ∈ X`` has ``G F (ψ[Y]μ)``, and
3. every ``ψ ∈ Y`` has ``F G (ψ[X]ν)``,

where ``ψ[X]ν`` replaces a μ-subformula outside ``X`` by ``false`` and one inside by its weak
version (``F χ ↦ true``, ``U ↦ W``, ``M ↦ R``), and ``ψ[Y]μ`` replaces a ν-subformula inside
``Y`` by ``true`` and one outside by its strong version (``G χ ↦ false``, ``W ↦ U``, ``R ↦
M``).  The initial part runs af on ``φ`` (deterministic); a jump guesses ``(X, Y)`` (over the
subformulas of the current state only) and the time ``i``; the accepting part checks the
safety formula ``af(φ, u)[X]ν & ⋀_{ψ∈Y} G (ψ[X]ν)`` by af (dead once it is false) and the
``G F`` obligations one after the other, each by af on ``F (ψ[Y]μ)`` restarted when it
becomes true; a completed round is marked.  Every guess is sound by the theorem, and the right
guess at a late enough time is accepting, so the language is exact.

States without ν-subformulas are co-safe (accepted iff af reaches ``true``) and states
without μ-subformulas are safe (accepted iff af never reaches ``false``): those need no
guesses, and safe states are put straight into the accepting part.

With ``mu_form=True`` a component checks instead the co-safe *remainder* ``af(φ, u)[Y]μ``
once, then ``G (ψ[X]ν)`` for ``ψ ∈ Y`` and the monitors, with ``X`` inside ``Y``'s members
(the form of Owl's accepting components); both forms are exact, and neither is always the
smaller, so the portfolio builds both.  The guesses are enumerated clause by clause
(``guesses``), components included in another one are dropped, jumps are offered only from
initial states on a cycle that no co-safe conjunct blocks (:func:`_blocked`), and jumps into
an entry state are postponed by one letter (:func:`postpone_jumps`); each of these keeps the
language and the good-for-MDPs property, for the reasons given where it is done.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Iterable
from itertools import chain, combinations, product

from ltlsynth import limits
from ltlsynth.automata import graphs as Gr
from ltlsynth.automata import guards as Gd
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.constructors import and_ as _and
from ltlsynth.automata.constructors import eventually as _f
from ltlsynth.automata.constructors import globally as _g
from ltlsynth.automata.constructors import is_cosafety
from ltlsynth.automata.constructors import next_ as _x
from ltlsynth.automata.constructors import or_ as _or
from ltlsynth.automata.constructors import release as _r
from ltlsynth.automata.constructors import sort_key as _s
from ltlsynth.automata.constructors import strong_release as _m
from ltlsynth.automata.constructors import suspendable as _suspendable
from ltlsynth.automata.constructors import until as _u
from ltlsynth.automata.constructors import weak_until as _w
from ltlsynth.errors import ResourceLimitError
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Constant,
    F,
    Formula,
    G,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
)
from ltlsynth.ltl.rewrite import nnf, syntactic_implies

__all__ = [
    "AfEngine",
    "Dnf",
    "asymmetric_ldba",
    "canonical",
    "dnf_and",
    "dnf_or",
    "g_cosafety_dba",
    "postpone_jumps",
    "to_dnf",
]

Clause = frozenset[Formula]
Dnf = frozenset[Clause]
#: An accepting component: safety formula, monitors, co-safe remainder.
Component = tuple[Dnf, tuple[Dnf, ...], Dnf]

D_TRUE: Dnf = frozenset({frozenset()})
D_FALSE: Dnf = frozenset()

#: Truth tables are used as state keys up to this many propositional variables.
MAX_TABLE_VARS = 14
#: Guesses are enumerated up to this many μ- and ν-subformulas in one state ...
MAX_GUESS_ATOMS = 12
#: ... and up to this many guesses in all (the construction gives up beyond).
MAX_GUESSES = 40_000


def _negation(a: Formula) -> Formula | None:
    if isinstance(a, Ap):
        return Not(a)
    if isinstance(a, Not):
        return a.arg
    return None


def _reduce(clauses: Iterable[Clause]) -> Dnf:
    """Drop contradictory clauses and clauses that another one subsumes."""
    return _absorb(
        [c for c in set(clauses) if not any(isinstance(a, Not) and a.arg in c for a in c)]
    )


def _absorb(clauses: list[Clause]) -> Dnf:
    """Drop clauses that another one subsumes (the clauses are known not contradictory)."""
    if len(clauses) <= 1:
        return frozenset(clauses)
    cs = sorted(set(clauses), key=len)
    if not cs[0]:
        return D_TRUE
    kept: list[Clause] = []
    for c in cs:
        if not any(k <= c for k in kept):
            kept.append(c)
    return frozenset(kept)


def dnf_or(a: Dnf, b: Dnf) -> Dnf:
    """The disjunction of two DNFs."""
    if not a:
        return b
    if not b:
        return a
    return _reduce(chain(a, b))


def dnf_and(a: Dnf, b: Dnf) -> Dnf:
    """The conjunction of two DNFs (clauses multiplied out)."""
    if not a or not b:
        return D_FALSE
    if a == D_TRUE:
        return b
    if b == D_TRUE:
        return a
    return _reduce(x | y for x in a for y in b)


def to_dnf(f: Formula) -> Dnf:
    """The DNF of a formula over its atoms (literals and temporal subformulas)."""
    if f is TRUE:
        return D_TRUE
    if f is FALSE:
        return D_FALSE
    if isinstance(f, And):
        r = D_TRUE
        for a in f.args:
            r = dnf_and(r, to_dnf(a))
            if not r:
                break
        return r
    if isinstance(f, Or):
        r = D_FALSE
        for a in f.args:
            r = dnf_or(r, to_dnf(a))
        return r
    return frozenset({frozenset({f})})


def dnf_formula(d: Dnf) -> Formula:
    """The formula a DNF stands for (clauses and atoms in a deterministic order)."""
    return Or(*(And(*sorted(c, key=_s)) for c in sorted(d, key=lambda c: sorted(map(_s, c)))))


def dnf_key(d: Dnf) -> tuple[tuple[str, ...], ...]:
    """A sort key for DNFs that does not depend on hash randomisation."""
    return tuple(sorted(tuple(sorted(map(_s, c))) for c in d))


_IMPL: dict[tuple[Formula, Formula], bool] = {}


def _implied(a: Formula, b: Formula) -> bool:
    key = (a, b)
    r = _IMPL.get(key)
    if r is None:
        if len(_IMPL) > 1 << 18:
            _IMPL.clear()
        # G x -> G y and G x -> X y follow from G x -> y, since G x = G G x -> X G x.
        r = _IMPL[key] = a is not b and (
            syntactic_implies(a, b)
            or (isinstance(a, G) and isinstance(b, G | X) and syntactic_implies(a, b.arg))
        )
    return r


def simplify_dnf(d: Dnf) -> Dnf:
    """Drop atoms implied by another atom of their clause, and clauses implied by another.

    Implication is :func:`ltlsynth.ltl.rewrite.syntactic_implies` (sound, incomplete), so
    the result is equivalent to ``d``: ``(b | F b) & G F b`` becomes ``G F b``.
    """
    if len(d) <= 1 and all(len(c) <= 1 for c in d):
        return d
    cl = []
    for c in d:
        if len(c) > 1:
            # One at a time: of two equivalent atoms only one may go.
            left = set(c)
            for a in sorted(c, key=_s):
                if any(_implied(b, a) for b in left if b is not a):
                    left.discard(a)
            c = frozenset(left)
        cl.append(c)
    cs = sorted(set(cl), key=lambda c: (len(c), sorted(map(_s, c))))  # hash-independent order
    kept: list[Clause] = []
    for c in cs:
        # c implies k when every atom of k is implied by an atom of c: then c | k = k.
        if not any(all(a in c or any(_implied(b, a) for b in c) for a in k) for k in kept):
            kept.append(c)
    return _reduce(kept)


def _atoms(d: Dnf) -> set[Formula]:
    return {a for c in d for a in c}


def canonical(d: Dnf) -> tuple[Hashable, Dnf]:
    """A key that identifies ``d`` up to propositional equivalence, and a simplified ``d``.

    The variables are the APs of the literals and the temporal atoms; with at most
    ``MAX_TABLE_VARS`` of them the key is the truth table over those the function depends on
    (the others are cofactored away), else the DNF itself (equal keys still mean equivalent
    formulas, only fewer equivalences are found).
    """
    if d in (D_TRUE, D_FALSE):
        return d, d
    hit = _CANON.get(d)
    if hit is None:
        if len(_CANON) > 1 << 16:
            _CANON.clear()
        hit = _CANON[d] = _canonical(simplify_dnf(d))
    return hit


_CANON: dict[Dnf, tuple[Hashable, Dnf]] = {}


def _canonical(d: Dnf) -> tuple[Hashable, Dnf]:
    vs = sorted({a.arg if isinstance(a, Not) else a for a in _atoms(d)}, key=_s)
    if len(vs) > MAX_TABLE_VARS:
        return d, d
    while True:
        n = len(vs)
        idx = {v: i for i, v in enumerate(vs)}
        size = 1 << n
        full = (1 << size) - 1
        masks = [_var_mask(i, n) for i in range(n)]
        tt = 0
        for c in d:
            m = full
            for a in c:
                if isinstance(a, Not):
                    m &= ~masks[idx[a.arg]]
                else:
                    m &= masks[idx[a]]
            tt |= m
        tt &= full
        if tt == 0:
            return D_FALSE, D_FALSE
        if tt == full:
            return D_TRUE, D_TRUE
        free = [v for i, v in enumerate(vs) if (tt & masks[i]) >> (1 << i) == tt & ~masks[i] & full]
        if not free:
            return (tuple(vs), tt), d
        # Cofactor every variable the function does not depend on (set it true).
        drop = set(free)
        cl = []
        for c in d:
            if any(isinstance(a, Not) and a.arg in drop for a in c):
                continue
            cl.append(frozenset(a for a in c if a not in drop))
        d = _reduce(cl)
        vs = [v for v in vs if v not in drop]
        if d in (D_TRUE, D_FALSE):
            return d, d


_MASKS: dict[tuple[int, int], int] = {}


def _var_mask(i: int, n: int) -> int:
    """The truth table of variable ``i`` over ``n`` variables (bit ``v`` = valuation ``v``)."""
    key = (i, n)
    m = _MASKS.get(key)
    if m is None:
        block = ((1 << (1 << i)) - 1) << (1 << i)  # 2^i ones above 2^i zeros
        period = 1 << (i + 1)
        m = 0
        for start in range(0, 1 << n, period):
            m |= block << start
        _MASKS[key] = m
    return m


class AfEngine:
    """af on DNFs, with memo tables; letters are sets of true AP names."""

    def __init__(self) -> None:
        self._aps: dict[Formula, frozenset[str]] = {}
        self._memo: dict[tuple[Formula, frozenset[str]], Dnf] = {}
        self._susp: dict[Formula, bool] = {}
        self._now: dict[Formula, frozenset[str]] = {}
        self._clause_aps: dict[Clause, frozenset[str]] = {}
        self._cmemo: dict[tuple[Clause, frozenset[str]], Dnf] = {}
        self._umemo: dict[frozenset[Dnf], Dnf] = {}

    def suspendable(self, f: Formula) -> bool:
        """Whether ``f`` is prefix-invariant (then ``af(f, σ) = f`` is a valid unrolling)."""
        r = self._susp.get(f)
        if r is None:
            r = self._susp[f] = _suspendable(f)
        return r

    def aps(self, f: Formula) -> frozenset[str]:
        """The APs of ``f`` (memoised)."""
        r = self._aps.get(f)
        if r is None:
            r = self._aps[f] = f.aps()
        return r

    def now_aps(self, f: Formula) -> frozenset[str]:
        """The APs that ``af(f, ·)`` reads: those not under an ``X`` (memoised)."""
        r = self._now.get(f)
        if r is None:
            if isinstance(f, Ap):
                r = frozenset({f.name})
            elif isinstance(f, Not):
                r = self.now_aps(f.arg)
            elif isinstance(f, X | Constant) or self.suspendable(f):
                r = frozenset()
            else:
                r = frozenset().union(*(self.now_aps(c) for c in f.children))
            self._now[f] = r
        return r

    def dnf_aps(self, d: Dnf) -> frozenset[str]:
        """The APs that af of a DNF reads."""
        out: set[str] = set()
        for a in _atoms(d):
            out |= self.now_aps(a)
        return frozenset(out)

    def step(self, f: Formula, letter: frozenset[str]) -> Dnf:
        """``af(f, letter)`` as a DNF."""
        letter = letter & self.now_aps(f)
        key = (f, letter)
        r = self._memo.get(key)
        if r is not None:
            return r
        if isinstance(f, Constant):
            r = to_dnf(f)
        elif isinstance(f, Ap):
            r = D_TRUE if f.name in letter else D_FALSE
        elif isinstance(f, Not):
            r = D_FALSE if f.arg.name in letter else D_TRUE  # type: ignore[attr-defined]
        elif isinstance(f, And):
            r = D_TRUE
            for a in f.args:
                r = dnf_and(r, self.step(a, letter))
                if not r:
                    break
        elif isinstance(f, Or):
            r = D_FALSE
            for a in f.args:
                r = dnf_or(r, self.step(a, letter))
        elif isinstance(f, X):
            r = to_dnf(f.arg)
        elif self.suspendable(f):
            r = to_dnf(f)
        else:
            me = frozenset({frozenset({f})})
            if isinstance(f, F):
                r = dnf_or(self.step(f.arg, letter), me)
            elif isinstance(f, G):
                r = dnf_and(self.step(f.arg, letter), me)
            elif isinstance(f, U | W):
                r = dnf_or(self.step(f.right, letter), dnf_and(self.step(f.left, letter), me))
            elif isinstance(f, R | M):
                r = dnf_and(self.step(f.right, letter), dnf_or(self.step(f.left, letter), me))
            else:  # pragma: no cover - NNF has nothing else
                raise TypeError(f"af: not in negation normal form: {f}")
        self._memo[key] = r
        return r

    def step_dnf(self, d: Dnf, letter: frozenset[str]) -> Dnf:
        """``af`` of a DNF: the union over clauses of the product over atoms."""
        rs = []
        for c in d:
            r = self._step_clause(c, letter)
            if r == D_TRUE:
                return D_TRUE
            rs.append(r)
        # Many letters give the same clause results: their union is memoised.
        key = frozenset(rs)
        hit = self._umemo.get(key)
        if hit is None:
            # Each part is a clause of a reduced DNF, hence not contradictory: only absorb.
            hit = self._umemo[key] = _absorb([x for r in rs for x in r])
        return hit

    def _step_clause(self, c: Clause, letter: frozenset[str]) -> Dnf:
        ca = self._clause_aps.get(c)
        if ca is None:
            ca = self._clause_aps[c] = frozenset().union(*(self.now_aps(a) for a in c))
        key = (c, letter & ca)
        r = self._cmemo.get(key)
        if r is None:
            r = D_TRUE
            for a in sorted(c, key=lambda a: len(self.step(a, letter))):
                r = dnf_and(r, self.step(a, letter))
                if not r:
                    break
            self._cmemo[key] = r
        return r


# ===================================================================== [X]ν and [Y]μ
def _is_mu(f: Formula) -> bool:
    return isinstance(f, F | U | M)


def _is_nu(f: Formula) -> bool:
    return isinstance(f, G | R | W)


def _sub_nu(f: Formula, xs: frozenset[Formula], memo: dict[Formula, Formula]) -> Formula:
    """``f[X]ν``: μ-subformulas in ``X`` weakened, the others ``false``.

    A ``G``-formula in ``xs`` (never a μ-subformula, so no clash) is replaced by ``false``:
    the guesses put there the ``G``-subformulas outside ``Y``, which are false at every
    position of a word whose almost-always-true set is ``Y`` (``G ψ`` true once is true from
    then on), so the substitution is sound (it only strengthens) and loses no word under the
    true guess.
    """

    hit = memo.get(f)
    if hit is not None:
        return hit
    r: Formula
    if isinstance(f, Constant | Ap | Not):
        r = f
    elif isinstance(f, And):
        r = _and(_sub_nu(a, xs, memo) for a in f.args)
    elif isinstance(f, Or):
        r = _or(_sub_nu(a, xs, memo) for a in f.args)
    elif isinstance(f, X):
        r = _x(_sub_nu(f.arg, xs, memo))
    elif isinstance(f, F):
        r = TRUE if f in xs else FALSE
    elif isinstance(f, U):
        r = _w(_sub_nu(f.left, xs, memo), _sub_nu(f.right, xs, memo)) if f in xs else FALSE
    elif isinstance(f, M):
        r = _r(_sub_nu(f.left, xs, memo), _sub_nu(f.right, xs, memo)) if f in xs else FALSE
    elif isinstance(f, G):
        r = FALSE if f in xs else _g(_sub_nu(f.arg, xs, memo))
    elif isinstance(f, R):
        r = _r(_sub_nu(f.left, xs, memo), _sub_nu(f.right, xs, memo))
    elif isinstance(f, W):
        r = _w(_sub_nu(f.left, xs, memo), _sub_nu(f.right, xs, memo))
    else:  # pragma: no cover
        raise TypeError(f"not in negation normal form: {f}")
    memo[f] = r
    return r


def _sub_mu(f: Formula, ys: frozenset[Formula], memo: dict[Formula, Formula]) -> Formula:
    """``f[Y]μ``: ν-subformulas in ``Y`` are ``true``, the others strengthened."""

    hit = memo.get(f)
    if hit is not None:
        return hit
    r: Formula
    if isinstance(f, Constant | Ap | Not):
        r = f
    elif isinstance(f, And):
        r = _and(_sub_mu(a, ys, memo) for a in f.args)
    elif isinstance(f, Or):
        r = _or(_sub_mu(a, ys, memo) for a in f.args)
    elif isinstance(f, X):
        r = _x(_sub_mu(f.arg, ys, memo))
    elif isinstance(f, G):
        r = TRUE if f in ys else FALSE
    elif isinstance(f, R):
        r = TRUE if f in ys else _m(_sub_mu(f.left, ys, memo), _sub_mu(f.right, ys, memo))
    elif isinstance(f, W):
        r = TRUE if f in ys else _u(_sub_mu(f.left, ys, memo), _sub_mu(f.right, ys, memo))
    elif isinstance(f, F):
        r = _f(_sub_mu(f.arg, ys, memo))
    elif isinstance(f, U):
        r = _u(_sub_mu(f.left, ys, memo), _sub_mu(f.right, ys, memo))
    elif isinstance(f, M):
        r = _m(_sub_mu(f.left, ys, memo), _sub_mu(f.right, ys, memo))
    else:  # pragma: no cover
        raise TypeError(f"not in negation normal form: {f}")
    memo[f] = r
    return r


def _subsets(xs: list[Formula]) -> Iterable[frozenset[Formula]]:
    return (frozenset(c) for k in range(len(xs) + 1) for c in combinations(xs, k))


def dnf_implies(a: Dnf, b: Dnf) -> bool:
    """Whether ``a -> b`` is shown: propositionally, or clause by clause by syntax (sound)."""
    if a == b or not a or b == D_TRUE:
        return True
    if not b or a == D_TRUE:
        return False
    key = (a, b)
    r = _DNF_IMPL.get(key)
    if r is None:
        if len(_DNF_IMPL) > 1 << 16:
            _DNF_IMPL.clear()
        r = _DNF_IMPL[key] = all(any(_clause_implies(c, k) for k in b) for c in a) or (
            canonical(dnf_and(a, b))[0] == canonical(a)[0]
        )
    return r


_DNF_IMPL: dict[tuple[Dnf, Dnf], bool] = {}


def _clause_implies(c: Clause, k: Clause) -> bool:
    return all(x in c or any(_implied(y, x) for y in c) for x in k)


def _component_included(g: Component, h: Component) -> bool:
    """Whether the accepting component ``g`` accepts only words that ``h`` accepts.

    A component ``(S, M, R)`` accepts the words satisfying the co-safe remainder ``R``, the
    safety formula ``S`` and ``G F m`` for every monitor ``m ∈ M``; so ``g ⊆ h`` when
    ``S_g & R_g`` implies ``S_h`` and ``R_h`` and every monitor of ``h`` is implied by one
    of ``g``'s.
    """
    if not all(x in g[1] or any(dnf_implies(y, x) for y in g[1]) for x in h[1]):
        return False  # the cheap test first
    sg = g[0] if g[2] == D_TRUE else dnf_and(g[0], g[2])
    return dnf_implies(sg, h[0]) and (h[2] == D_TRUE or dnf_implies(sg, h[2]))


def _maximal(gs: list[Component]) -> list[Component]:
    """The components not included in another one (of two equal ones, the first in order)."""
    kept: list[Component] = []
    for i, g in enumerate(gs):
        if any(
            _component_included(g, h) and (j < i or not _component_included(h, g))
            for j, h in enumerate(gs)
            if j != i
        ):
            continue
        kept.append(g)
    return kept


def _blocked(d: Dnf) -> bool:
    """Whether a state has a co-safe temporal conjunct that nothing in it can regenerate.

    Such a conjunct ``C`` (in every clause, co-safe, not a proper subformula of any atom of
    the state) must be met after finitely many letters on every accepted word, and af never
    brings it back, so a run that is accepted leaves the states holding ``C`` for good: the
    jumps can wait (Owl's ``BlockingElements.isBlockedByCoSafety`` rests on the same
    observation; Esparza, Křetínský, Sickert, JACM 2020, Sec. 7).
    """
    if not d:
        return False
    common = frozenset.intersection(*d)
    cands = [a for a in common if not isinstance(a, Ap | Not | Constant) and _is_cosafe(a)]
    if not cands:
        return False
    others = _atoms(d)
    return any(all(c not in _proper_subformulas(a) for a in others) for c in cands)


_SUBS: dict[Formula, frozenset[Formula]] = {}


def _proper_subformulas(a: Formula) -> frozenset[Formula]:
    r = _SUBS.get(a)
    if r is None:
        if len(_SUBS) > 1 << 16:
            _SUBS.clear()
        r = _SUBS[a] = frozenset(x for x in a.subformulas() if x != a)
    return r


#: The μ-, ν- and ``G``-subformulas of a formula (shared by all constructions, bounded).
_KINDS: dict[Formula, tuple[frozenset[Formula], frozenset[Formula], frozenset[Formula]]] = {}


def _is_cosafe(a: Formula) -> bool:
    return is_cosafety(a)


# ===================================================================== the LDBA
class _Build:
    def __init__(self, what: str, max_states: int) -> None:
        self.what, self.max_states = what, max_states
        self.index: dict[Hashable, int] = {}
        self.rep: list[tuple[object, ...]] = []
        self.queue: deque[int] = deque()

    def node(self, key: Hashable, rep: tuple[object, ...]) -> int:
        x = self.index.get(key)
        if x is None:
            if len(self.rep) >= self.max_states:
                raise ResourceLimitError(
                    f"the automaton of {self.what} exceeds {self.max_states} states "
                    "(raise max_states / --max-states to allow more)"
                )
            x = self.index[key] = len(self.rep)
            self.rep.append(rep)
            self.queue.append(x)
        return x


def asymmetric_ldba(
    f: Formula,
    *,
    aps: tuple[str, ...] | None = None,
    max_states: int = 10_000,
    max_guesses: int = MAX_GUESSES,
    mu_form: bool = False,
) -> Automaton:
    """Build the product-ready asymmetric LDBA of an NNF formula (see the module docstring).

    One acceptance set; jumps are the guesses ``(X, Y)``.  Not minimised.  Past
    ``max_states`` states, with more than ``MAX_GUESS_ATOMS`` μ/ν-subformulas in one state,
    or past ``max_guesses`` candidate guesses in all (``2^(|μ|+|ν|)`` per state; the cost of
    the construction), a :class:`ResourceLimitError` is raised.
    """
    aps = tuple(sorted(f.aps())) if aps is None else aps
    k = len(aps)
    Gd.check_ap_count(k)
    pos = {p: i for i, p in enumerate(aps)}
    eng = AfEngine()
    b = _Build(str(f), max_states)
    edges: list[Edge] = []
    jumps: list[tuple[int, int]] = []
    accepting: set[int] = set()
    mark = frozenset({0})
    cube_memo: dict[tuple[tuple[str, ...], int], int] = {}

    def letters(names: frozenset[str]) -> Iterable[tuple[frozenset[str], int]]:
        """Each valuation of ``names`` as a letter, with its guard over all APs."""
        ns = tuple(sorted(names, key=pos.__getitem__))
        for v in range(1 << len(ns)):
            limits.check()  # 2^|names| letters per state: the time budget
            g = cube_memo.get((ns, v))
            if g is None:
                g = Gd.cube_guard(tuple((pos[p], bool(v >> j & 1)) for j, p in enumerate(ns)), k)
                cube_memo[(ns, v)] = g
            yield frozenset(p for j, p in enumerate(ns) if v >> j & 1), g

    kind_memo = _KINDS

    def kind_of(a: Formula) -> tuple[frozenset[Formula], frozenset[Formula], frozenset[Formula]]:
        """The μ-, ν- and ``G``-subformulas of an atom (memoised)."""
        km = kind_memo.get(a)
        if km is None:
            if len(kind_memo) > 1 << 16:
                kind_memo.clear()
            sub = list(a.subformulas())
            km = kind_memo[a] = (
                frozenset(x for x in sub if _is_mu(x)),
                frozenset(x for x in sub if _is_nu(x)),
                frozenset(x for x in sub if isinstance(x, G)),
            )
        return km

    def kinds(d: Dnf) -> tuple[list[Formula], list[Formula]]:
        mus: set[Formula] = set()
        nus: set[Formula] = set()
        for a in _atoms(d):
            km = kind_of(a)
            mus |= km[0]
            nus |= km[1]
        return sorted(mus, key=_s), sorted(nus, key=_s)

    sub_cache: dict[tuple[bool, Formula, frozenset[Formula]], Formula] = {}

    def sub_of(a: Formula, guess: frozenset[Formula], nu: bool) -> Formula:
        """``a[X]ν`` (``nu``) or ``a[Y]μ``, memoised on the part of the guess ``a`` reads."""
        km = kind_of(a)
        rel = guess & ((km[0] | km[2]) if nu else km[1])
        key = (nu, a, rel)
        r = sub_cache.get(key)
        if r is None:
            r = sub_cache[key] = _sub_nu(a, rel, {}) if nu else _sub_mu(a, rel, {})
        return r

    sub_dnf_cache: dict[tuple[bool, Formula, frozenset[Formula]], Dnf] = {}

    def sub_dnf(a: Formula, guess: frozenset[Formula], nu: bool) -> Dnf:
        km = kind_of(a)
        key = (nu, a, guess & ((km[0] | km[2]) if nu else km[1]))
        r = sub_dnf_cache.get(key)
        if r is None:
            r = sub_dnf_cache[key] = to_dnf(sub_of(a, guess, nu))
        return r

    def dnf_sub(d: Dnf, guess: frozenset[Formula], nu: bool) -> Dnf:
        """``d[X]ν`` or ``d[Y]μ`` as a DNF, atom by atom."""
        r = D_FALSE
        for c in d:
            cl = D_TRUE
            for a in c:
                cl = dnf_and(cl, sub_dnf(a, guess, nu))
                if not cl:
                    break
            r = dnf_or(r, cl)
        return r

    def acc_node(safety: Dnf, mons: tuple[Dnf, ...], j: int, cur: Dnf) -> int:
        ks, safety = canonical(safety)
        if mons or j < 0:
            kc, cur = canonical(cur)
        else:
            kc = None
        x = b.node(("A", ks, mons, j, kc), ("A", safety, mons, j, cur))
        accepting.add(x)
        return x

    init_memo: dict[Dnf, int | None] = {}  # one lookup per letter instead of canonical+kinds

    def init_node(d: Dnf) -> int | None:
        hit = init_memo.get(d, -1)
        if hit != -1:
            return hit
        key, dc = canonical(d)
        if not dc:
            x = None
        elif not kinds(dc)[0]:  # safe (or true): accepted iff af never reaches false
            x = acc_node(dc, (), 0, D_TRUE)
        else:
            x = b.node(("I", key), ("I", dc))
        init_memo[d] = x
        return x

    spent = [0]
    opt_memo: dict[Formula, list[tuple[frozenset[Formula], frozenset[Formula]]]] = {}

    def atom_options(a: Formula) -> list[tuple[frozenset[Formula], frozenset[Formula]]]:
        """The guesses ``(X, Y)`` restricted to the subformulas of one atom (memoised).

        Form ν (the Master Theorem's ``af(φ)[X]ν``): a μ-atom outside ``X`` is false, so a
        μ-atom is in ``X``.  Form μ (the remainder ``φ[Y]μ``): a ν-atom outside ``Y`` is
        false, and ``X`` only matters inside the members of ``Y``.
        """
        hit = opt_memo.get(a)
        if hit is not None:
            return hit
        mus, nus = kinds(frozenset({frozenset({a})}))
        if len(mus) + len(nus) > MAX_GUESS_ATOMS:
            raise ResourceLimitError(
                f"the asymmetric automaton of {f} needs too many guesses "
                f"({len(mus)} μ- and {len(nus)} ν-subformulas in one atom)"
            )
        spent[0] += 1 << (len(mus) + len(nus))
        if spent[0] > max_guesses:
            raise ResourceLimitError(f"the asymmetric automaton of {f} needs too many guesses")
        need_x, need_y, need_yx = closure(mus, nus)
        opts = []
        for ys in _subsets(nus):
            if any(not need_y[p] <= ys for p in ys):
                continue
            if mu_form:
                if sub_of(a, ys, False) is FALSE:
                    continue
                inner = {x for y in ys for x in _proper_subformulas(y) if _is_mu(x)}
                xmus = [x for x in mus if x in inner]
            else:
                xmus = mus
            # In form μ, X is only asked for inside Y's members, so its closure is too (F ¬a
            # is implied by F (¬a ∧ F c) but need not be a subformula of a member of Y).
            within = set(xmus)
            for xs in _subsets(xmus):
                if any(not need_x[p] & within <= xs for p in xs) or any(
                    not need_yx[p] <= xs for p in ys
                ):
                    continue
                gout = kind_of(a)[2] - ys
                if not mu_form and (
                    (_is_mu(a) and a not in xs) or sub_of(a, xs | gout, True) is FALSE
                ):
                    continue
                opts.append((xs, ys))
        opt_memo[a] = opts
        return opts

    def closure(
        mus: Iterable[Formula], nus: Iterable[Formula]
    ) -> tuple[dict[Formula, set[Formula]], ...]:
        # Only guesses closed as the true sets are (X = what holds infinitely often, Y = what
        # holds almost always): ψ ∈ X and ψ → F χ give χ ∈ X; ψ ∈ Y and ψ → χ give χ ∈ Y;
        # ψ ∈ Y and ψ → F χ give χ ∈ X.  The completeness argument uses only the true sets.
        mus, nus = list(mus), list(nus)
        need_x = {p: {c for c in mus if c is not p and _implied(p, F(c))} for p in mus}
        need_y = {p: {c for c in nus if c is not p and _implied(p, c)} for p in nus}
        need_yx = {p: {c for c in mus if _implied(p, F(c))} for p in nus}
        if mu_form:  # X lives inside Y: only what Y's members contain is asked for
            need_yx = {p: {c for c in v if c in _proper_subformulas(p)} for p, v in need_yx.items()}
        return need_x, need_y, need_yx

    def guesses(d: Dnf) -> list[Component]:
        """The jump targets of an initial-part state: one per guess, dominated ones dropped.

        The guesses are enumerated clause by clause of the state's DNF, and within a clause
        as the product of the guesses of its atoms, each over that atom's subformulas only.
        This is complete: if ``w`` satisfies the state late enough, some clause ``C`` holds
        under the true sets ``(X_w, Y_w)`` (Master Theorem), and ``C[X]ν``, ``ψ[Y]μ`` for
        ``ψ ∈ X`` and ``ψ[X]ν`` for ``ψ ∈ Y`` only read ``X``, ``Y`` on subformulas of ``C``'s
        atoms, so ``(X_w, Y_w)`` cut down to them is a guess that accepts (the same
        observation as the Selector of Owl's asymmetric construction, which takes unions over
        disjunctions instead of all subsets).  A guess whose accepting component has a
        language included in another one's (see :func:`_component_included`) is dropped:
        jumping to the larger one is never worse, so the automaton stays good for MDPs.
        """
        found: dict[tuple[Hashable, tuple[Dnf, ...], Hashable], Component] = {}
        gs_d = frozenset().union(*(kind_of(a)[2] for a in _atoms(d)))
        for clause in sorted(d, key=lambda c: sorted(map(_s, c))):
            atoms = sorted((a for a in clause if not isinstance(a, Ap | Not)), key=_s)
            per_atom = [atom_options(a) for a in atoms]
            n = 1
            for o in per_atom:
                n *= len(o)
            spent[0] += n
            if spent[0] > max_guesses:
                raise ResourceLimitError(f"the asymmetric automaton of {f} needs too many guesses")
            if n == 0:
                continue
            cmus, cnus = kinds(frozenset({frozenset(atoms)}))
            need_x, need_y, need_yx = closure(cmus, cnus)
            seen: set[tuple[frozenset[Formula], frozenset[Formula]]] = set()
            for combo in product(*per_atom):
                xs = frozenset().union(*(c[0] for c in combo))
                ys = frozenset().union(*(c[1] for c in combo))
                if (xs, ys) in seen or (mu_form and not ys):
                    # Y = ∅ in form μ: φ[∅]μ is co-safe and af commutes with [∅]μ, so the
                    # initial part reaches true on every word it covers.
                    continue
                seen.add((xs, ys))
                within = (
                    {x for y in ys for x in _proper_subformulas(y) if _is_mu(x)}
                    if mu_form
                    else set(cmus)
                )
                if any(not need_x[p] & within <= xs for p in xs) or any(
                    not (need_y[p] <= ys and need_yx[p] <= xs) for p in ys
                ):
                    continue
                if mu_form:
                    rem = dnf_sub(d, ys, False)
                    if not rem:
                        continue
                    sd = D_TRUE
                else:
                    rem = D_TRUE
                    sd = dnf_sub(d, xs | (gs_d - ys), True)
                for y in sorted(ys, key=_s):
                    if not sd:
                        break
                    sd = dnf_and(sd, to_dnf(_g(sub_of(y, xs | (gs_d - ys), True))))
                if not sd:
                    continue
                mons = set()
                for x in xs:
                    m = _f(sub_of(x, ys, False))
                    if m is FALSE:
                        break
                    if m is not TRUE:
                        mons.add(m)
                else:
                    ms = tuple(to_dnf(m) for m in sorted(mons, key=_s))
                    sd = prune(sd, ms)
                    if not sd:
                        continue
                    ks, sd = canonical(sd)
                    kr, rem = canonical(rem)
                    if implies_memo(dnf_and(sd, recurring(ms)), rem):
                        kr, rem = D_TRUE, D_TRUE
                    found.setdefault((ks, ms, kr), (sd, ms, rem))
        order = sorted(
            found.values(), key=lambda g: (dnf_key(g[0]), list(map(dnf_key, g[1])), dnf_key(g[2]))
        )
        return _maximal(order)

    start = init_node(to_dnf(f))
    if start is None:
        return Automaton(
            aps=aps, num_states=1, initial=(0,), edges=(), num_sets=1, accepting_part=frozenset({0})
        )
    init_succ: dict[int, list[int]] = {}

    def explore() -> None:
        while b.queue:
            src = b.queue.popleft()
            rep = b.rep[src]
            if rep[0] == "I":
                d: Dnf = rep[1]  # type: ignore[assignment]
                succ: dict[int, int] = {}
                for letter, g in letters(eng.dnf_aps(d)):
                    nd = init_node(eng.step_dnf(d, letter))
                    if nd is not None:
                        succ[nd] = succ.get(nd, 0) | g
                for nd, g in succ.items():
                    edges.append(Edge(src, g, nd))
                init_succ[src] = list(succ)
                limits.check_edges(len(edges), f)
            else:
                accepting_edges(src, rep)

    def accepting_edges(src: int, rep: tuple[object, ...]) -> None:
        _, safety, mons, j, cur = rep
        reads_cur = bool(mons) or j < 0  # type: ignore[operator]
        names = eng.dnf_aps(safety) | (eng.dnf_aps(cur) if reads_cur else frozenset())  # type: ignore[arg-type]
        succ2: dict[tuple[int, bool], int] = {}
        for letter, g in letters(names):
            s2 = prune(eng.step_dnf(safety, letter), mons)  # type: ignore[arg-type]
            if not s2:
                continue
            j2: int = j  # type: ignore[assignment]
            hit = False
            c2 = eng.step_dnf(cur, letter) if reads_cur else D_TRUE  # type: ignore[arg-type]
            if j2 < 0:
                # The remainder φ[Y]μ: met once (co-safe), then the monitors take over.  A
                # remainder that the safety formula and the monitors' ``G F`` imply is met:
                # every accepted run satisfies those (Owl's accepting component does so).
                # (A monitor must not be met by the monitors' own ``G F``: that is circular.)
                if not c2:
                    continue
                if c2 == D_TRUE or implies_memo(dnf_and(s2, recurring(mons)), c2):  # type: ignore[arg-type]
                    j2, c2 = 0, (mons[0] if mons else D_TRUE)  # type: ignore[index]
                    if not mons:
                        key2 = (acc_node(s2, (), 0, D_TRUE), False)
                        succ2[key2] = succ2.get(key2, 0) | g
                        continue
                else:
                    key2 = (acc_node(s2, mons, -1, c2), False)  # type: ignore[arg-type]
                    succ2[key2] = succ2.get(key2, 0) | g
                    continue
            elif not mons:
                key2 = (acc_node(s2, (), 0, D_TRUE), True)
                succ2[key2] = succ2.get(key2, 0) | g
                continue
            # A monitor that the safety formula implies is met as well: move on at once,
            # past several if need be (Owl's scan).
            for _ in range(len(mons)):  # type: ignore[arg-type]
                if not (c2 == D_TRUE or implies_memo(s2, c2)):
                    break
                j2 = (j2 + 1) % len(mons)  # type: ignore[arg-type]
                hit = hit or j2 == 0
                c2 = mons[j2]  # type: ignore[index]
            key2 = (acc_node(s2, mons, j2, c2), hit)  # type: ignore[arg-type]
            succ2[key2] = succ2.get(key2, 0) | g
        for (nd, hit), g in succ2.items():
            edges.append(Edge(src, g, nd, mark if hit else frozenset()))
        limits.check_edges(len(edges), f)

    imp_memo: dict[tuple[Dnf, Dnf], bool] = {}
    prune_memo: dict[tuple[Dnf, tuple[Dnf, ...]], Dnf] = {}
    never_memo: dict[tuple[Dnf, ...], list[Formula]] = {}

    def prune(sd: Dnf, ms: tuple[Dnf, ...]) -> Dnf:
        """Drop the clauses of a safety formula that contradict a monitor's ``G F χ``.

        A clause with an atom implying ``G ¬χ`` cannot hold on a run that meets ``F χ``
        infinitely often, and every accepted run does; so the component's language is the
        same without it (``G !b`` next to the monitor ``F b`` goes).
        """
        if not ms or not sd:
            return sd
        key = (sd, ms)
        r = prune_memo.get(key)
        if r is None:
            nev = never_memo.get(ms)
            if nev is None:
                nev = []
                for m in ms:
                    x = dnf_formula(m)
                    if isinstance(x, F):
                        nev.append(_g(nnf(Not(x.arg))))
                never_memo[ms] = nev
            r = frozenset(
                c for c in sd if not any(a == n or _implied(a, n) for a in c for n in nev)
            )
            if r != sd:
                r = canonical(r)[1]
            prune_memo[key] = r
        return r

    rec_memo: dict[tuple[Dnf, ...], Dnf] = {}

    def recurring(ms: tuple[Dnf, ...]) -> Dnf:
        """``G m`` for every monitor ``m = F ψ``: what an accepted run satisfies."""
        r = rec_memo.get(ms)
        if r is None:
            r = D_TRUE
            for m in ms:
                r = dnf_and(r, to_dnf(_g(dnf_formula(m))))
            rec_memo[ms] = r
        return r

    def implies_memo(a: Dnf, c: Dnf) -> bool:
        r = imp_memo.get((a, c))
        if r is None:
            r = imp_memo[(a, c)] = dnf_implies(a, c)
        return r

    # First the initial part (and the safe states it enters), then the jumps: they are only
    # offered from states on a cycle of the initial part and not blocked by a co-safe
    # conjunct (see _blocked), then the accepting components they lead to.
    explore()
    inits = sorted(init_succ)
    pos_of = {x: i for i, x in enumerate(inits)}
    graph = [[pos_of[y] for y in init_succ[x] if y in pos_of] for x in inits]
    cyclic: set[int] = set()
    for comp in Gr.sccs(graph):
        if len(comp) > 1 or comp[0] in graph[comp[0]]:
            cyclic.update(inits[i] for i in comp)
    for src in inits:
        if src not in cyclic:
            continue  # transient: every run leaves it for good, a later jump does as well
        d = b.rep[src][1]
        _, nus = kinds(d)  # type: ignore[arg-type]
        if not nus or _blocked(d):  # type: ignore[arg-type]
            continue  # a co-safe state needs no guess: it is accepted iff af reaches true
        for sd, ms, rem in guesses(d):  # type: ignore[arg-type]
            if rem != D_TRUE:
                jumps.append((src, acc_node(sd, ms, -1, rem)))
            else:
                jumps.append((src, acc_node(sd, ms, 0, ms[0] if ms else D_TRUE)))
    explore()
    n = len(b.rep)
    return postpone_jumps(
        Automaton(
            aps=aps,
            num_states=n,
            initial=(start,),
            edges=tuple(edges),
            num_sets=1,
            jumps=tuple(dict.fromkeys(jumps)),
            accepting_part=frozenset(accepting),
        )
    )


def postpone_jumps(a: Automaton) -> Automaton:
    """Replace the jumps into an entry state of the accepting part by jumps one letter later.

    An accepting-part state ``c`` that no letter edge enters is only reached by jumps.  A
    jump ``s -> c`` followed by the letter ``σ`` ends in ``δ(c, σ)``; staying in the initial
    part for ``σ`` and jumping from ``δ(s, σ)`` to ``δ(c, σ)`` ends there too, so when every
    ``δ(s, σ)`` is in the initial part the jumps into ``c`` can all be postponed and ``c``
    becomes unreachable (left for :func:`ltlsynth.automata.minimise.trim`).  The language
    stays the same when every initial state's language is its af-residual (``σ w`` from ``s``
    iff ``w`` from ``δ(s, σ)``), as in :func:`asymmetric_ldba`; and the automaton stays good
    for MDPs: a strategy may always jump one step later, having seen one more letter.
    Repeated while it applies, so a component's transient entry path goes (the states a
    jump enters then lie on cycles, as Owl's accepting components do).
    """
    acc = a.accepting_part
    if not a.jumps:
        # Deterministic: all of it may count as the accepting part, which lets a minimiser
        # merge an initial-part state with an accepting one (``F a | X F !a`` is one state).
        return a.with_(accepting_part=frozenset(range(a.num_states)))
    if acc is None:
        return a
    jumps = list(dict.fromkeys(a.jumps))
    indeg = [0] * a.num_states
    for e in a.edges:
        indeg[e.dst] += 1
    initial = set(a.initial)
    changed = True
    while changed:
        changed = False
        for c in sorted({d for _, d in jumps}):
            if indeg[c] or c in initial:
                continue
            new: list[tuple[int, int]] = []
            ok = True
            for s in [x for x, d in jumps if d == c]:
                cover = 0
                for e2 in a.out[s]:
                    cover |= e2.guard
                for e in a.out[c]:
                    if e.guard & ~cover:
                        ok = False
                        break
                    for e2 in a.out[s]:
                        if not e.guard & e2.guard or e2.dst == e.dst:
                            continue
                        if e2.dst in acc:
                            ok = False
                            break
                        new.append((e2.dst, e.dst))
                    if not ok:
                        break
                if not ok:
                    break
            if not ok:
                continue
            jumps = [j for j in jumps if j[1] != c]
            jumps = list(dict.fromkeys([*jumps, *new]))
            for e in a.out[c]:
                indeg[e.dst] -= 1
            indeg[c] = -1  # gone: never looked at again
            changed = True
    return a.with_(jumps=tuple(jumps))


def g_cosafety_dba(
    f: Formula, *, aps: tuple[str, ...] | None = None, max_states: int = 10_000
) -> Automaton:
    """Build a deterministic Büchi automaton for ``G ψ`` with ``ψ`` co-safe (NNF).

    A state ``(O, N)`` holds the af of the ψ-instances started before the last breakpoint
    (``O``) and since (``N``); each letter starts a new instance in ``N``.  When ``O`` reaches
    ``true`` the edge is marked and ``N`` becomes the new ``O``.  An instance that fails
    reaches ``false`` (the run dies) or never reaches ``true`` (no more marks); every
    satisfied co-safe instance reaches ``true`` after finitely many letters, so a word is
    accepted iff all instances hold.  When ``O`` implies ``N`` (propositionally), ``N`` is
    dropped: its instances hold once ``O`` is met.  (The breakpoint idea of Miyano and
    Hayashi, 1984, on af; cf. the Π2 fragment of Esparza, Křetínský, Sickert, JACM 2020.)
    """
    if not isinstance(f, G):
        raise ValueError("g_cosafety_dba needs a formula G ψ")
    aps = tuple(sorted(f.aps())) if aps is None else aps
    k = len(aps)
    Gd.check_ap_count(k)
    pos = {p: i for i, p in enumerate(aps)}
    eng = AfEngine()
    psi = to_dnf(f.arg)
    b = _Build(str(f), max_states)
    edges: list[Edge] = []
    mark = frozenset({0})

    def node(o: Dnf, n: Dnf) -> int:
        ko, o = canonical(o)
        kn, n = canonical(n)
        return b.node((ko, kn), (o, n))

    node(D_TRUE, D_TRUE)
    while b.queue:
        src = b.queue.popleft()
        o, n = b.rep[src]
        on = dnf_and(n, psi)  # type: ignore[arg-type]
        names = sorted(eng.dnf_aps(o) | eng.dnf_aps(on), key=pos.__getitem__)  # type: ignore[arg-type]
        succ: dict[tuple[int, bool], int] = {}
        for v in range(1 << len(names)):
            letter = frozenset(p for j, p in enumerate(names) if v >> j & 1)
            o2 = eng.step_dnf(o, letter)  # type: ignore[arg-type]
            n2 = eng.step_dnf(on, letter)
            if not o2 or not n2:
                continue
            ko = canonical(o2)[0]
            hit = ko == D_TRUE
            if hit:
                key = (node(n2, D_TRUE), True)
            elif canonical(dnf_and(o2, n2))[0] == ko:
                # O implies N: the new instances hold once the old ones do.
                key = (node(o2, D_TRUE), False)
            else:
                key = (node(o2, n2), False)
            g = Gd.cube_guard(tuple((pos[p], bool(v >> j & 1)) for j, p in enumerate(names)), k)
            succ[key] = succ.get(key, 0) | g
        add_marked_edges(edges, src, succ, mark)
    return deterministic_buchi(aps, len(b.rep), edges)


def add_marked_edges(
    edges: list[Edge],
    src: int,
    succ: dict[tuple[int, bool], int],
    mark: frozenset[int],
) -> None:
    """Append one edge per ``(destination, hit) -> guard`` of ``succ``; a hit carries ``mark``."""
    for (dst, hit), g in succ.items():
        edges.append(Edge(src, g, dst, mark if hit else frozenset()))


def deterministic_buchi(aps: tuple[str, ...], n: int, edges: list[Edge]) -> Automaton:
    """A one-set deterministic Büchi automaton from state 0: all of it the accepting part."""
    return Automaton(
        aps=aps,
        num_states=n,
        initial=(0,),
        edges=tuple(edges),
        num_sets=1,
        accepting_part=frozenset(range(n)),
    )
