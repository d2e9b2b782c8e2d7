"""Deterministic Büchi automata for the Π2 (safety–co-safety) fragment of LTL.

A formula is in the syntactic Π2 fragment when every least-fixpoint operator (``F``, ``U``,
``M``) in it has a co-safe operand: the greatest-fixpoint operators ``G R W`` may enclose
co-safe formulas, never the other way round (``G (a | F b)``, ``(F a) W b``; not ``F G a``).
Such formulas are recognised by deterministic Büchi automata (Manna, Pnueli, PODC 1990, the
temporal hierarchy); a DBA is good for MDPs trivially (it is deterministic) and needs no
jumps.  The construction is the breakpoint construction on af-states that Owl's portfolio
uses for this fragment (Owl 21's ``DeterministicConstructions.SafetyCoSafety``; Owl:
Křetínský, Meggendorfer, Sickert, ATVA 2018; the fragment constructions are those of
Sickert's dissertation, TU Munich 2019, and of Sickert, Esparza, LICS 2020, "An efficient
normalisation procedure for linear temporal logic and very weak alternating automata").
It is reimplemented here on the DNFs of :mod:`ltlsynth.automata.af`.  A state is ``(A, R)``:

* ``A`` is the *unfolding* of ``af(φ, u)`` for the prefix ``u`` read so far: a Boolean
  combination of literals (of the next letter) and atoms ``X χ``, with
  ``unfold(F ψ) = unfold(ψ) | X F ψ``, ``unfold(G ψ) = unfold(ψ) & X G ψ`` and so on.  Reading
  a letter evaluates the literals and strips the ``X``: the af-state (``raw``) of the next
  position, whose unfolding is the next ``A``.  ``A`` false: the run dies.  States are
  identified up to propositional equivalence of ``A`` (so ``G ψ`` and ``G ψ & ψ`` are one
  state, which plain af-states keep apart) — propositional only: a syntactic
  simplification that drops ``F a`` next to ``G (a & b)`` is sound for the language but
  would hide an obligation inside the ``G`` atom from the watch.
* ``R`` is the co-safety obligation under watch, stepped along with ``A``.  When it becomes
  ``true``, or holds transient obligations only (literals and ``X`` chains, met or failed
  within a bounded number of letters), the edge is marked (a breakpoint) and ``R`` is taken
  afresh from the af-state (:meth:`_Unfolder.rejecting`): its ``F U M`` atoms (unfolded)
  and literals, with ``G R W`` atoms and ``X`` atoms taken as ``true`` — except an ``X``
  atom inside an ``F U M`` atom of the state, which may be the rest of an attempt at it;
  when that leaves nothing but transient obligations, the same is done on the unfolding of
  the af-state (exposing the obligations nested in its ``G R W`` atoms).

Why this is right, in the words of the alternating weak automaton of ``φ`` whose states are
its subformulas: in a Π2 formula a run stays either in ``G R W`` states (accepting) or,
from some time on, in one ``F U M`` state whose obligation is never met (rejecting, and
only then).  ``A`` tracks every run exactly, so a word is rejected iff some choice of runs
does either.  A run stuck forever in ``T`` is an atom ``T`` of every af-state from some time
on; every watch taken after that time holds ``T``'s unfolding and is never met.  Conversely,
when every run leaves the ``F U M`` states, every watch is met after finitely many letters.
Runs in ``X`` states move on after one letter, so leaving them out of a watch only defers
them to the next.  The implementation is tested for language equality against Spot on
Owl's formula table and thousands of random Π2 formulas (``tests/test_pi2.py`` and the
benchmark); each of the three drafts that failed there left a regression test.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable

from ltlsynth import limits
from ltlsynth.automata import guards as Gd
from ltlsynth.automata.af import (
    D_FALSE,
    D_TRUE,
    MAX_TABLE_VARS,
    Dnf,
    _Build,
    _canonical,
    _reduce,
    add_marked_edges,
    deterministic_buchi,
    dnf_and,
    dnf_or,
    to_dnf,
)
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.constructors import is_cosafety, is_gf
from ltlsynth.errors import ResourceLimitError
from ltlsynth.ltl.formula import (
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

__all__ = ["MAX_CLAUSES", "is_pi2", "pi2_candidate", "pi2_dba"]

#: A state whose unfolded DNF has more clauses than this ends the construction (the DNF of
#: ``G F a1 & ... & G F an`` unfolds to 2^n clauses; a round robin has n states).
MAX_CLAUSES = 64


_NNF = (Constant, Ap, Not, And, Or, X, F, G, U, R, W, M)


def is_pi2(f: Formula) -> bool:
    """Whether ``f`` is an NNF formula of the syntactic Π2 fragment (``F U M`` only co-safe)."""
    subs = list(f.subformulas())
    if not all(
        isinstance(s, _NNF) and (not isinstance(s, Not) or isinstance(s.arg, Ap)) for s in subs
    ):
        return False
    return all(is_cosafety(s) for s in subs if isinstance(s, F | U | M))


class _Unfolder:
    """Unfolding and letter steps on DNFs over now-literals and next-atoms ``X χ``."""

    def __init__(self) -> None:
        self._unf: dict[Formula, Dnf] = {}
        self._step: dict[tuple[Dnf, frozenset[str]], Dnf] = {}
        self._cos: dict[Formula, bool] = {}
        self._fin: dict[Formula, bool] = {}
        self._unf_dnf: dict[Dnf, Dnf] = {}
        self._rej: dict[tuple[Dnf, bool], Dnf] = {}
        self._w: dict[Formula, tuple[Dnf, frozenset[Formula], frozenset[Formula]]] = {}
        self._xsub: dict[Formula, frozenset[Formula]] = {}

    def unfold(self, f: Formula) -> Dnf:
        """The unfolding of ``f``: one step of the fixpoint equations, ``X`` kept as atoms."""
        r = self._unf.get(f)
        if r is not None:
            return r
        if isinstance(f, Constant):
            r = to_dnf(f)
        elif isinstance(f, Ap | Not | X):
            r = frozenset({frozenset({f})})
        elif isinstance(f, F | G | U | W | R | M):
            me = frozenset({frozenset({X(f)})})
            if isinstance(f, F):
                r = dnf_or(self.unfold(f.arg), me)
            elif isinstance(f, G):
                r = dnf_and(self.unfold(f.arg), me)
            elif isinstance(f, U | W):
                r = dnf_or(self.unfold(f.right), dnf_and(self.unfold(f.left), me))
            else:
                r = dnf_and(self.unfold(f.right), dnf_or(self.unfold(f.left), me))
        else:  # And / Or
            r = self.unfold_dnf(to_dnf(f))
        self._unf[f] = r
        return r

    def unfold_dnf(self, d: Dnf) -> Dnf:
        """The unfolding of a DNF over atoms (memoised)."""
        r = self._unf_dnf.get(d)
        if r is None:
            r = self._unf_dnf[d] = self._unfold_dnf(d)
        return r

    def _unfold_dnf(self, d: Dnf) -> Dnf:
        out = D_FALSE
        for c in d:
            r = D_TRUE
            for a in c:
                r = dnf_and(r, self.unfold(a))
                if not r:
                    break
            out = dnf_or(out, r)
        return out

    def step(self, d: Dnf, letter: frozenset[str]) -> Dnf:
        """Read one letter on an unfolded DNF: the af-successor, not yet unfolded.

        Literals are evaluated and ``X χ`` becomes ``χ``.
        """
        key = (d, letter)
        r = self._step.get(key)
        if r is not None:
            return r
        out = D_FALSE
        for c in d:
            nxt = D_TRUE
            for a in c:
                if isinstance(a, Ap):
                    ok = a.name in letter
                elif isinstance(a, Not):
                    ok = a.arg.name not in letter  # type: ignore[attr-defined]
                else:
                    continue
                if not ok:
                    nxt = D_FALSE
                    break
            if not nxt:
                continue
            for a in c:
                if isinstance(a, X):
                    nxt = dnf_and(nxt, to_dnf(a.arg))
                if not nxt:
                    break
            out = dnf_or(out, nxt)
            if out == D_TRUE:
                break
        self._step[key] = out
        return out

    def cosafe(self, f: Formula) -> bool:
        r = self._cos.get(f)
        if r is None:
            r = self._cos[f] = is_cosafety(f)
        return r

    def finite(self, f: Formula) -> bool:
        """Whether ``f`` has no temporal operator but ``X`` (its obligations are transient)."""
        r = self._fin.get(f)
        if r is None:
            r = self._fin[f] = all(
                isinstance(s, Ap | Not | X | Constant | And | Or) for s in f.subformulas()
            )
        return r

    def finite_dnf(self, d: Dnf) -> bool:
        return all(self.finite(a) for c in d for a in c)

    def rejecting(self, d: Dnf, *, transient: bool = True) -> Dnf:
        """The co-safety obligations of the af-state ``d`` to watch, unfolded (memoised).

        This is the unfolding of ``d`` with every atom that is not co-safe replaced by
        ``true``: what is left are the obligations of the runs of the weak automaton that sit
        in co-safe states, those nested in a ``G R W`` atom included (``G a R F b`` unfolds
        to ``(b | X F b) & ...``).  With ``transient``, an ``X χ`` atom that comes from an
        ``X`` of ``d`` itself or of the unfolding of a ``G R W`` atom — not from inside an
        ``F U M`` atom, which protects its ``X`` subformulas, as in Owl — is replaced by
        ``true`` too: a run of the weak automaton in such a state leaves it after one step,
        so it cannot be the run that stays in co-safe states forever, and what it becomes is
        an atom of a later af-state, watched from the next breakpoint on.
        """
        key = (d, transient)
        r = self._rej.get(key)
        if r is not None:
            return r
        if transient:
            r = self._shallow(d)
            if r is not None:
                self._rej[key] = r
                return r
        r = D_FALSE
        loose: set[Formula] = set()
        protected: set[Formula] = set()
        for c in d:
            w = D_TRUE
            for a in c:
                wa, ga, ra = self._watch(a)
                w = dnf_and(w, wa)
                loose |= ga
                for t in ra:
                    protected.add(X(t))
                    protected.update(self._xs(t))
            r = dnf_or(r, w)
            if r == D_TRUE:
                break
        drop = loose - protected
        if transient and drop and r != D_TRUE:
            cl = []
            for c in r:
                kept = frozenset(a for a in c if a not in drop)
                if not kept:
                    cl = [kept]
                    break
                cl.append(kept)
            r = _reduce(cl)
        self._rej[key] = r
        return r

    def _shallow(self, d: Dnf) -> Dnf | None:
        """The watch of Owl's construction: the ``F U M`` atoms of ``d`` and its literals.

        ``G R W`` atoms and the ``X`` atoms of ``d`` become ``true`` without being unfolded:
        the co-safe runs nested in them are watched at a later breakpoint, once they are atoms
        of the af-state.  An ``X`` atom that is a subformula of an ``F U M`` atom of ``d`` is
        kept, as in Owl: it may be the rest of an attempt at that atom (``F (a & X b)`` read
        ``a`` is ``X b | F (a & X b)``), and an attempt taken as met before it is would let
        the recurrence start another one forever.  When nothing but transient obligations
        is left this is no watch at all, and ``None`` sends the caller to the unfolded one.
        Decided on the propositional form (which drops variables the function does not
        depend on: ``a | !a | X F !a`` is ``true``); ``None`` too when there are too many
        variables to decide it.
        """
        protected: set[Formula] = set()
        for c in d:
            for a in c:
                if isinstance(a, F | U | M):
                    protected |= self._xs(a)
        cl = []
        for c in d:
            w = D_TRUE
            for a in c:
                if isinstance(a, F | U | M):
                    w = dnf_and(w, _substitute_cosafe(self.unfold(a), self))
                elif isinstance(a, Ap | Not) or (a in protected and self.cosafe(a)):
                    w = dnf_and(w, frozenset({frozenset({a})}))
            if w == D_TRUE:
                return None
            cl.append(w)
        r = D_FALSE
        for w in cl:
            r = dnf_or(r, w)
        atoms = {x.arg if isinstance(x, Not) else x for c in r for x in c}
        if len(atoms) > MAX_TABLE_VARS:
            return None
        _, simple = _canon(r)
        if all(self.finite(x) for c in simple for x in c):
            return None
        return r

    def _xs(self, f: Formula) -> frozenset[Formula]:
        r = self._xsub.get(f)
        if r is None:
            r = self._xsub[f] = frozenset(s for s in f.subformulas() if isinstance(s, X))
        return r

    def _watch(self, f: Formula) -> tuple[Dnf, frozenset[Formula], frozenset[Formula]]:
        """The unfolding of ``f`` with the atoms that are not co-safe replaced by ``true``,
        the ``X`` atoms in it that no ``F U M`` unfolding produced, and the ``F U M``
        formulas whose recurrences ``X T`` it holds."""
        r = self._w.get(f)
        if r is not None:
            return r
        none: frozenset[Formula] = frozenset()
        if isinstance(f, Constant):
            r = (to_dnf(f), none, none)
        elif isinstance(f, Ap | Not):
            r = (frozenset({frozenset({f})}), none, none)
        elif isinstance(f, X):
            if self.cosafe(f):
                r = (frozenset({frozenset({f})}), frozenset({f}), none)
            else:
                r = (D_TRUE, none, none)
        elif isinstance(f, G | R):  # the recurrence X f is not co-safe
            r = self._watch(f.arg if isinstance(f, G) else f.right)
        elif isinstance(f, W):
            (w1, g1, r1), (w2, g2, r2) = self._watch(f.left), self._watch(f.right)
            r = (dnf_or(w2, w1), g1 | g2, r1 | r2)
        elif isinstance(f, F | U | M):  # co-safe in a Π2 formula: the recurrence is watched
            # unfold keeps every X of f (and its recurrence X f): all of them are protected
            r = (_substitute_cosafe(self.unfold(f), self), none, frozenset({f}))
        else:  # And / Or
            out = D_FALSE
            gs: set[Formula] = set()
            rs: set[Formula] = set()
            for c in to_dnf(f):
                w = D_TRUE
                for a in c:
                    wa, ga, ra = self._watch(a)
                    w = dnf_and(w, wa)
                    gs |= ga
                    rs |= ra
                out = dnf_or(out, w)
            r = (out, frozenset(gs), frozenset(rs))
        self._w[f] = r
        return r


def _substitute_cosafe(d: Dnf, u: _Unfolder) -> Dnf:
    """``d`` with every atom that is not co-safe replaced by ``true``."""
    cl = []
    for c in d:
        kept = frozenset(a for a in c if isinstance(a, Ap | Not) or u.cosafe(a))
        if not kept:
            return D_TRUE
        cl.append(kept)
    return _reduce(cl)


_CANON: dict[Dnf, tuple[Hashable, Dnf]] = {}


def _canon(d: Dnf) -> tuple[Hashable, Dnf]:
    """:func:`ltlsynth.automata.af.canonical` without its syntactic simplification.

    Only propositional equivalence over the atoms: dropping an atom that another implies
    (``F a`` next to ``G (a & b)``) is sound for the af-state's language but would hide an
    obligation inside a ``G R W`` atom, which the watch does not look into.
    """
    if d in (D_TRUE, D_FALSE):
        return d, d
    hit = _CANON.get(d)
    if hit is None:
        if len(_CANON) > 1 << 16:
            _CANON.clear()
        hit = _CANON[d] = _canonical(d)
    return hit


def _literal_aps(ds: Iterable[Dnf]) -> set[str]:
    out: set[str] = set()
    for d in ds:
        for c in d:
            for a in c:
                if isinstance(a, Ap):
                    out.add(a.name)
                elif isinstance(a, Not):
                    out.add(a.arg.name)  # type: ignore[attr-defined]
    return out


def pi2_dba(
    f: Formula,
    *,
    aps: tuple[str, ...] | None = None,
    max_states: int = 10_000,
    transient: bool = True,
    max_work: int | None = None,
) -> Automaton:
    """Build a deterministic Büchi automaton for a Π2 formula (see the module docstring).

    With ``transient`` (the default), ``X`` atoms are left out of the watch where that is
    sound (see the module docstring), as Owl does; without, the watch is always the whole
    unfolded co-safe part of the state (simpler, and larger automata).

    Raises ``ValueError`` when ``f`` is not an NNF formula of the fragment and
    :class:`~ltlsynth.errors.ResourceLimitError` past ``max_states`` states, when a state's
    DNF exceeds :data:`MAX_CLAUSES` clauses, or, with ``max_work``, once the clause-letter
    steps of all states explored (``c * 2^k`` for a state of ``c`` clauses whose DNFs
    mention ``k`` APs) exceed it: that is what the construction costs.
    """
    if not is_pi2(f):
        raise ValueError(f"pi2_dba needs a formula of the Π2 fragment, not {f}")
    aps = tuple(sorted(f.aps())) if aps is None else aps
    k = len(aps)
    Gd.check_ap_count(k)
    pos = {p: i for i, p in enumerate(aps)}
    u = _Unfolder()
    b = _Build(str(f), max_states)
    edges: list[Edge] = []
    mark = frozenset({0})

    def node(a: Dnf, r: Dnf) -> int:
        if len(a) > MAX_CLAUSES:
            raise ResourceLimitError(
                f"the deterministic Büchi automaton of {f} has a state of more than "
                f"{MAX_CLAUSES} clauses"
            )
        ka, a = _canon(a)
        kr, r = _canon(r)
        return b.node((ka, kr), (a, r))

    a0 = u.unfold(f)
    if not a0:
        return Automaton(aps=aps, num_states=0, initial=(), edges=(), num_sets=1)
    node(a0, u.rejecting(to_dnf(f), transient=transient))
    work = 0
    while b.queue:
        src = b.queue.popleft()
        a, r = b.rep[src]
        names = sorted(_literal_aps((a, r)), key=pos.__getitem__)  # type: ignore[arg-type]
        work += max(1, len(a)) << len(names)  # type: ignore[arg-type]
        limits.check_edges(len(edges), b.what)  # the edge and time budget
        if max_work is not None and work > max_work:
            raise ResourceLimitError(
                f"the deterministic Büchi automaton of {f} needs more than {max_work} "
                "clause-letter steps"
            )
        succ: dict[tuple[int, bool], int] = {}
        for v in range(1 << len(names)):
            letter = frozenset(p for j, p in enumerate(names) if v >> j & 1)
            raw = u.step(a, letter)  # type: ignore[arg-type]
            a2 = u.unfold_dnf(raw)
            if not a2:
                continue
            if a2 == D_TRUE:
                key = (node(D_TRUE, D_TRUE), True)
            else:
                r2 = _canon(u.unfold_dnf(u.step(r, letter)))[1]  # type: ignore[arg-type]
                if not r2:  # cannot happen while A implies R; restart the watch
                    key = (node(a2, u.rejecting(raw, transient=transient)), False)
                elif r2 == D_TRUE or (transient and u.finite_dnf(r2)):
                    nxt = dnf_and(r2, u.rejecting(raw, transient=transient))
                    if not nxt:
                        continue
                    key = (node(a2, nxt), True)
                else:
                    key = (node(a2, r2), False)
            g = Gd.cube_guard(tuple((pos[p], bool(v >> j & 1)) for j, p in enumerate(names)), k)
            succ[key] = succ.get(key, 0) | g
        add_marked_edges(edges, src, succ, mark)
    return deterministic_buchi(aps, len(b.rep), edges)


def _conjuncts(f: Formula) -> tuple[Formula, ...]:
    return f.args if isinstance(f, And) else (f,)


def pi2_candidate(f: Formula, best: int | None, max_states: int) -> Automaton | None:
    """The DBA of a Π2 formula for a portfolio whose best candidate has ``best`` states.

    ``None`` when ``f`` is not Π2 or the construction would take more than a few times the
    best candidate's size: at most ``8 * best`` states (64 at least) and ``512 * best``
    clause-letter steps (2048 at least; 16384 without a candidate), so that formulas where
    it cannot win (``G F a1 & ... & G F a9``: 2^9 states here, one for the round robin)
    cost little.
    """
    if not is_pi2(f):
        return None
    if all(isinstance(c, G) and is_gf(c) and is_cosafety(c.arg) for c in _conjuncts(f)):
        return None  # G F ψ1 & ... (ψi co-safe): the round robin of ldba.py is as small
    states = max_states if best is None else min(max_states, max(64, 8 * best))
    work = 1 << 14 if best is None else max(2048, 512 * best)
    try:
        return pi2_dba(f, max_states=states, max_work=work)
    except ResourceLimitError:
        return None
