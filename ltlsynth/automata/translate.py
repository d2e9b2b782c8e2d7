"""Translate LTL to transition-based generalised Büchi automata (TGBA), and dispatch to LDBAs.

The translation is a tableau ("derivative") construction with transition-based generalised
acceptance in the style of Couvreur (FM'99) and of Spot's basic ltl2tgba (Duret-Lutz,
Poitrenaud; Babiak et al., TACAS'12):

* the formula is put in negation normal form and simplified (:func:`normalise`);
* a *state* is a conjunction of obligations, kept as a sorted tuple of formula ids; the empty
  tuple is the state ``true``;
* a state is expanded into a list of *terms* ``(guard, next, pending)``: the letters it reads
  (a guard bitset), the obligations for the next step (the arguments of the ``X`` it produced)
  and the eventualities (``U``, ``F``, ``M`` subformulas) it *postponed*;
* there is one acceptance set per eventuality, and a transition carries set ``i`` unless the
  term postponed eventuality ``i``.  A run is accepting iff no eventuality is postponed forever,
  which is exactly the condition that all obligations are met.

Two reductions keep the automaton small without changing its language: a term is dropped when
another one reads a superset of its letters with fewer obligations and fewer postponements
(the completeness argument picks an undominated term at every step), and an obligation ``f`` is
dropped from a state that holds ``G f`` (the ``G`` regenerates it at every step).  Acceptance
sets that every cycle visits anyway are removed afterwards.

:func:`translate` is the entry point for every kind of automaton; the LDBA constructions live
in :mod:`ltlsynth.automata.ldba`, the clean-ups in :mod:`ltlsynth.automata.minimise`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from typing import Literal

from ltlsynth import limits
from ltlsynth.automata import guards as Gd
from ltlsynth.automata.af import _s
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.errors import FormulaError, ResourceLimitError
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

__all__ = [
    "Tableau",
    "is_cosafety",
    "is_safety",
    "normalise",
    "tgba_of",
    "to_ldba",
    "to_tgba",
    "translate",
]

Kind = Literal["ldba", "tgba", "nba"]
AccStyle = Literal["transition", "state"]

DEFAULT_MAX_STATES = limits.DEFAULT_MAX_STATES


# ===================================================================== NNF and simplification
def _junction(op: type[And] | type[Or], args: Iterable[Formula]) -> Formula:
    """Build a simplified ``op`` of ``args`` (flattened, deduplicated, constants folded).

    ``p`` together with its negation (for a literal ``p``) folds to the absorbing constant.
    """
    unit, absorbing = (TRUE, FALSE) if op is And else (FALSE, TRUE)
    out: list[Formula] = []
    seen: set[Formula] = set()
    for a in args:
        parts = a.args if isinstance(a, op) else (a,)
        for p in parts:
            if p is unit:
                continue
            if p is absorbing:
                return absorbing
            if p in seen:
                continue
            if _neg_literal(p) in seen:
                return absorbing
            seen.add(p)
            out.append(p)
    return op(*out)


def _and(args: Iterable[Formula]) -> Formula:
    # G a & G b = G (a & b) is not applied: separate G obligations share states better.
    return _junction(And, args)


def _or(args: Iterable[Formula]) -> Formula:
    return _junction(Or, args)


def _neg_literal(f: Formula) -> Formula | None:
    if isinstance(f, Ap):
        return Not(f)
    if isinstance(f, Not) and isinstance(f.arg, Ap):
        return f.arg
    return None


def _is_gf(f: Formula) -> bool:
    return isinstance(f, G) and isinstance(f.arg, F)


def _is_fg(f: Formula) -> bool:
    return isinstance(f, F) and isinstance(f.arg, G)


def _suspendable(f: Formula) -> bool:
    """Whether ``f`` is insensitive to finite prefixes, syntactically (``GF a``, ``FG a``, ...)."""
    if _is_gf(f) or _is_fg(f):
        return True
    if isinstance(f, And | Or):
        return all(_suspendable(a) for a in f.args)
    return False


def _x(a: Formula) -> Formula:
    if isinstance(a, Constant) or _suspendable(a):
        return a
    return X(a)


def _f(a: Formula) -> Formula:
    if isinstance(a, (Constant, F)) or _suspendable(a):
        return a
    if isinstance(a, U):
        return _f(a.right)
    if isinstance(a, M):
        return _f(_and((a.left, a.right)))
    if isinstance(a, X):
        return _x(_f(a.arg))
    if isinstance(a, G) and isinstance(a.arg, F):
        return a
    if isinstance(a, Or):
        # F distributes over |; keep the disjunction inside unless parts are suspendable.
        sus = [b for b in a.args if _suspendable(b)]
        if sus:
            rest = [b for b in a.args if not _suspendable(b)]
            return _or([*sus, _f(_or(rest))])
    if isinstance(a, And):
        sus = [b for b in a.args if _suspendable(b)]
        if sus:
            rest = [b for b in a.args if not _suspendable(b)]
            return _and([*sus, _f(_and(rest))])
    return F(a)


def _g(a: Formula) -> Formula:
    if isinstance(a, (Constant, G)) or _suspendable(a):
        return a
    if isinstance(a, R):
        return _g(a.right)
    if isinstance(a, W):
        return _g(_or((a.left, a.right)))
    if isinstance(a, X):
        return _x(_g(a.arg))
    if isinstance(a, F) and isinstance(a.arg, G):
        return a
    if isinstance(a, And):
        return _and(_g(b) for b in a.args)
    if isinstance(a, Or):
        sus = [b for b in a.args if _suspendable(b)]
        if sus:
            rest = [b for b in a.args if not _suspendable(b)]
            return _or([*sus, _g(_or(rest))])
    return G(a)


def _u(a: Formula, b: Formula) -> Formula:
    if isinstance(b, Constant) or a is FALSE or a == b:
        return b
    if a is TRUE:
        return _f(b)
    if _suspendable(b):
        return b
    if isinstance(b, F) and a != b:
        return b  # a U F b = F b
    return U(a, b)


def _r(a: Formula, b: Formula) -> Formula:
    if isinstance(b, Constant) or a is TRUE or a == b:
        return b
    if a is FALSE:
        return _g(b)
    if _suspendable(b):
        return b
    if isinstance(b, G):
        return b  # a R G b = G b
    return R(a, b)


def _w(a: Formula, b: Formula) -> Formula:
    if a is TRUE or b is TRUE:
        return TRUE
    if a is FALSE or a == b:
        return b
    if b is FALSE:
        return _g(a)
    if _suspendable(a):
        return _or((a, b))
    return W(a, b)


def _m(a: Formula, b: Formula) -> Formula:
    if a is FALSE or b is FALSE:
        return FALSE
    if a is TRUE or a == b:
        return b
    if b is TRUE:
        return _f(a)
    if _suspendable(b):
        return _and((_f(a), b))
    return M(a, b)


_BUILD: dict[type[Formula], Callable[[Formula, Formula], Formula]] = {U: _u, R: _r, W: _w, M: _m}


def normalise(f: Formula) -> Formula:
    """Return an equivalent formula in negation normal form, lightly simplified.

    The result uses only constants, literals, ``& | X F G U R W M``.  The rewrites are
    language-preserving identities (constant folding, ``F F a = F a``, ``F (a U b) = F b``,
    ``G (a & b) = G a & G b``, ``X`` of a suspendable formula such as ``G F a`` is the formula
    itself, ``F (a & G F b) = F a & G F b`` ...; Babiak et al., TACAS'12, Sec. 3), applied
    bottom-up to :func:`ltlsynth.ltl.rewrite.nnf` of ``f``.
    """
    if not isinstance(f, Formula):
        raise FormulaError(f"translate() takes a Formula or a string, not {type(f).__name__}")
    from ltlsynth.ltl.rewrite import nnf

    g = nnf(f)
    done: dict[Formula, Formula] = {}
    for node in g.subformulas():
        r: Formula
        if isinstance(node, Constant | Ap | Not):
            r = node
        elif isinstance(node, And):
            r = _and(done[c] for c in node.args)
        elif isinstance(node, Or):
            r = _or(done[c] for c in node.args)
        elif isinstance(node, X):
            r = _x(done[node.arg])
        elif isinstance(node, F):
            r = _f(done[node.arg])
        elif isinstance(node, G):
            r = _g(done[node.arg])
        elif isinstance(node, U | R | W | M):
            r = _BUILD[type(node)](done[node.left], done[node.right])
        else:  # pragma: no cover - nnf leaves no other operator
            raise FormulaError(f"cannot translate the operator {type(node).__name__}")
        done[node] = r
    return done[g]


def is_safety(f: Formula) -> bool:
    """Whether the NNF formula ``f`` is syntactically safe (no ``U``, ``F``, ``M``)."""
    return not any(isinstance(s, U | F | M) for s in f.subformulas())


def is_cosafety(f: Formula) -> bool:
    """Whether the NNF formula ``f`` is syntactically co-safe (no ``R``, ``G``, ``W``)."""
    return not any(isinstance(s, R | G | W) for s in f.subformulas())


# ===================================================================== the tableau
Term = tuple[int, tuple[int, ...], int]  # guard, next obligations (sorted ids), pending bitmask


class Tableau:
    """The expansion machinery for one NNF formula: formula ids, literal guards, memo tables."""

    def __init__(self, formula: Formula, aps: tuple[str, ...] | None = None) -> None:
        self.formula = formula
        self.aps = tuple(sorted(formula.aps())) if aps is None else aps
        Gd.check_ap_count(len(self.aps))
        k = len(self.aps)
        self.full = Gd.full(k)
        self._lit: dict[Formula, int] = {}
        for i, p in enumerate(self.aps):
            self._lit[Ap(p)] = Gd.literal(i, k, True)
            self._lit[Not(Ap(p))] = Gd.literal(i, k, False)
        self.ids: dict[Formula, int] = {}
        self.formulas: list[Formula] = []
        # Eventualities: one acceptance set each, in a deterministic order.
        self.ev: dict[Formula, int] = {}
        for s in formula.subformulas():
            if isinstance(s, U | F | M):
                self.ev[s] = len(self.ev)
        self._fexp: dict[Formula, list[Term]] = {}
        self._sexp: dict[tuple[int, ...], list[Term]] = {}
        self._canon: dict[tuple[int, ...], tuple[int, ...]] = {}

    @property
    def num_eventualities(self) -> int:
        """The number of eventualities (acceptance sets before compaction)."""
        return len(self.ev)

    def fid(self, f: Formula) -> int:
        """The id of ``f`` (assigned in order of first use, so numbering is deterministic)."""
        i = self.ids.get(f)
        if i is None:
            i = self.ids[f] = len(self.formulas)
            self.formulas.append(f)
        return i

    def state_of(self, fs: Iterable[Formula]) -> tuple[int, ...] | None:
        """The canonical state of a conjunction of obligations (``None`` if it is false)."""
        parts: set[Formula] = set()
        stack = list(fs)
        while stack:
            f = stack.pop()
            if f is TRUE:
                continue
            if f is FALSE:
                return None
            if isinstance(f, And):
                stack.extend(f.args)
                continue
            parts.add(f)
        # An obligation implied by a G in the same state is regenerated by it: drop it.
        drop: set[Formula] = set()
        for f in parts:
            if isinstance(f, G):
                a = f.arg
                for c in a.args if isinstance(a, And) else (a,):
                    if c in parts:
                        drop.add(c)
        # Ids in a hash-independent order, so that state numbering is the same in every run.
        return tuple(sorted(self.fid(f) for f in sorted(parts, key=_s) if f not in drop))

    def canon(self, state: tuple[int, ...]) -> tuple[int, ...]:
        """Re-canonicalise a union of states (drop obligations that a ``G`` regenerates)."""
        hit = self._canon.get(state)
        if hit is None:
            got = self.state_of(self.formulas[i] for i in state)
            hit = self._canon[state] = () if got is None else got
        return hit

    def state_formula(self, state: tuple[int, ...]) -> Formula:
        """The conjunction a state stands for."""
        return And(*(self.formulas[i] for i in state))

    # ----------------------------------------------------------------- expansion
    def _product(self, a: list[Term], b: list[Term]) -> list[Term]:
        out: dict[tuple[tuple[int, ...], int], int] = {}
        for g1, n1, p1 in a:
            for g2, n2, p2 in b:
                g = g1 & g2
                if not g:
                    continue
                n = n1 if not n2 else n2 if not n1 else tuple(sorted(set(n1) | set(n2)))
                key = (n, p1 | p2)
                out[key] = out.get(key, 0) | g
        return _prune([(g, n, p) for (n, p), g in out.items()])

    def _union(self, a: list[Term], b: list[Term]) -> list[Term]:
        out: dict[tuple[tuple[int, ...], int], int] = {}
        for g, n, p in (*a, *b):
            out[(n, p)] = out.get((n, p), 0) | g
        return _prune([(g, n, p) for (n, p), g in out.items()])

    def _next(self, f: Formula, pend: int) -> list[Term]:
        st = self.state_of((f,))
        if st is None:
            return []
        return [(self.full, st, pend)]

    def expand(self, f: Formula) -> list[Term]:
        """The terms of one obligation (memoised)."""
        hit = self._fexp.get(f)
        if hit is not None:
            return hit
        r: list[Term]
        if f is TRUE:
            r = [(self.full, (), 0)]
        elif f is FALSE:
            r = []
        elif f in self._lit:
            r = [(self._lit[f], (), 0)]
        elif isinstance(f, And):
            r = [(self.full, (), 0)]
            for a in f.args:
                r = self._product(r, self.expand(a))
                if not r:
                    break
        elif isinstance(f, Or):
            r = []
            for a in f.args:
                r = self._union(r, self.expand(a))
        elif isinstance(f, X):
            r = self._next(f.arg, 0)
        elif isinstance(f, F):
            r = self._union(self.expand(f.arg), self._next(f, 1 << self.ev[f]))
        elif isinstance(f, G):
            r = self._product(self.expand(f.arg), self._next(f, 0))
        elif isinstance(f, U):
            later = self._product(self.expand(f.left), self._next(f, 1 << self.ev[f]))
            r = self._union(self.expand(f.right), later)
        elif isinstance(f, M):
            now = self.expand(And(f.left, f.right))
            later = self._product(self.expand(f.right), self._next(f, 1 << self.ev[f]))
            r = self._union(now, later)
        elif isinstance(f, R):
            now = self.expand(And(f.left, f.right))
            later = self._product(self.expand(f.right), self._next(f, 0))
            r = self._union(now, later)
        elif isinstance(f, W):
            later = self._product(self.expand(f.left), self._next(f, 0))
            r = self._union(self.expand(f.right), later)
        else:  # pragma: no cover - normalise() leaves nothing else
            raise FormulaError(f"not in negation normal form: {f}")
        self._fexp[f] = r
        return r

    def expand_state(self, state: tuple[int, ...]) -> list[Term]:
        """The terms of a state: the product of the terms of its obligations (memoised)."""
        hit = self._sexp.get(state)
        if hit is not None:
            return hit
        r: list[Term] = [(self.full, (), 0)]
        for i in state:
            r = self._product(r, self.expand(self.formulas[i]))
            if not r:
                break
        self._sexp[state] = r
        return r


def _prune(terms: list[Term]) -> list[Term]:
    """Restrict each term to the letters on which no better term applies.

    Term ``t1`` is better than ``t2`` when it has fewer (or equal) obligations and
    postponements; on the letters of ``t1`` a run never needs ``t2``, so ``t2`` loses those
    letters (and vanishes when none are left).  Completeness: at every step some consistent
    term is minimal among those reading the letter, and it keeps the letter.  This removes
    most of the tableau's nondeterminism (``G (a -> F b)`` comes out deterministic).
    """
    if len(terms) <= 1:
        return terms
    terms.sort(key=lambda t: (len(t[1]), t[2].bit_count(), t[1], t[2]))
    kept: list[tuple[int, frozenset[int], int, tuple[int, ...]]] = []
    for g, n, p in terms:
        ns = frozenset(n)
        for g1, n1, p1, _ in kept:
            if p1 & ~p == 0 and n1 <= ns:
                g &= ~g1
                if not g:
                    break
        if g:
            kept.append((g, ns, p, n))
    return [(g, n, p) for g, _, p, n in kept]


def tgba_of(
    formula: Formula,
    *,
    max_states: int = DEFAULT_MAX_STATES,
    aps: tuple[str, ...] | None = None,
) -> tuple[Automaton, Tableau, list[tuple[int, ...]]]:
    """Build the tableau TGBA of an NNF formula (no minimisation).

    Returns the automaton, the tableau (for formula-level queries) and the obligation tuple of
    each state.  Marks are those of the construction (one set per eventuality, unused sets
    compacted away); ``num_sets`` may be 0 (every infinite run accepts).
    """
    tab = Tableau(formula, aps)
    init = tab.state_of((formula,))
    k = tab.num_eventualities
    allmarks = (1 << k) - 1
    if init is None:
        return (
            Automaton(aps=tab.aps, num_states=0, initial=(), edges=(), num_sets=k),
            tab,
            [],
        )
    index: dict[tuple[int, ...], int] = {init: 0}
    states: list[tuple[int, ...]] = [init]
    raw: list[tuple[int, int, int, int]] = []
    queue: deque[tuple[int, ...]] = deque([init])
    while queue:
        s = queue.popleft()
        src = index[s]
        for g, n0, p in tab.expand_state(s):
            n = tab.canon(n0)
            d = index.get(n)
            if d is None:
                if len(states) >= max_states:
                    raise ResourceLimitError(
                        f"the automaton of {formula} exceeds {max_states} states "
                        "(raise max_states / --max-states to allow more)"
                    )
                d = index[n] = len(states)
                states.append(n)
                queue.append(n)
            raw.append((src, g, d, allmarks & ~p))
        limits.check_edges(len(raw), formula)
    aut = _compact_marks(tab.aps, len(states), raw, k)
    names = tuple(str(tab.state_formula(s)) for s in states)
    return aut.with_(state_names=names), tab, states


def _compact_marks(
    aps: tuple[str, ...], n: int, raw: list[tuple[int, int, int, int]], k: int
) -> Automaton:
    """Build an automaton, dropping acceptance sets that no cycle can miss.

    A set that every edge inside every SCC carries constrains nothing; sets that carry the
    same edges inside SCCs are merged.  Marks on edges between SCCs are kept as they are
    (minimisation strips them).
    """
    from ltlsynth.automata.minimise import scc_ids

    edges = [Edge(s, g, d) for s, g, d, _ in raw]
    comp = scc_ids(n, [(e.src, e.dst) for e in edges])
    inner = [m for (s, _, d, m) in raw if comp[s] == comp[d]]
    # Signature of each set: the set of inner edges (by position) that miss it.
    sigs: dict[int, int] = {}
    for i in range(k):
        sig = 0
        for j, m in enumerate(inner):
            if not m >> i & 1:
                sig |= 1 << j
        sigs[i] = sig
    keep: list[int] = []
    seen: set[int] = set()
    for i in range(k):
        if sigs[i] == 0 or sigs[i] in seen:
            continue
        seen.add(sigs[i])
        keep.append(i)
    remap = {old: new for new, old in enumerate(keep)}
    out = []
    for s, g, d, m in raw:
        marks = frozenset(remap[i] for i in keep if m >> i & 1)
        out.append(Edge(s, g, d, marks))
    return Automaton(aps=aps, num_states=n, initial=(0,), edges=tuple(out), num_sets=len(keep))


# ===================================================================== entry points
def _prepare(formula: Formula | str, simplify: bool) -> Formula:
    if isinstance(formula, str):
        from ltlsynth.ltl.parser import parse

        formula = parse(formula)
    if not isinstance(formula, Formula):
        raise FormulaError(f"translate() takes a Formula or a string, not {type(formula).__name__}")
    if simplify:
        from ltlsynth.ltl.rewrite import simplify as _simplify

        formula = _simplify(formula)
    return normalise(formula)


def translate(
    formula: Formula | str,
    *,
    kind: Kind = "ldba",
    acceptance: AccStyle = "transition",
    generalised: bool = True,
    simplify: bool = True,
    minimise: bool = True,
    max_states: int | None = None,
    max_edges: int | None = None,
    timeout: float | None = None,
) -> Automaton:
    """Translate an LTL formula (or its Spot text) into an automaton of the requested kind.

    ``kind="tgba"``: a generalised Büchi automaton (nondeterministic); ``"nba"``: the same,
    degeneralised to one acceptance set; ``"ldba"``: a product-ready limit-deterministic
    automaton (:mod:`ltlsynth.automata.ldba`), degeneralised when ``generalised=False``.
    ``acceptance="state"`` makes the acceptance state-based (states split by incoming marks).
    Every result has at least one acceptance set (when the formula needs none, every edge
    carries set 0).  Past ``max_states`` states or ``max_edges`` edges of one construction
    (counted while building), or after ``timeout`` seconds, a :class:`ResourceLimitError`
    is raised.  Unset limits take the process-wide defaults of :mod:`ltlsynth.limits`
    (what the command line's ``--max-states``, ``--max-edges`` and ``--timeout`` set).
    """
    lim = limits.defaults()
    max_states = lim.max_states if max_states is None else max_states
    max_edges = lim.max_edges if max_edges is None else max_edges
    timeout = lim.timeout if timeout is None else timeout
    if max_edges < 1:
        raise FormulaError("max_edges must be at least 1")
    if timeout is not None and not timeout > 0:
        raise FormulaError("timeout must be a positive number of seconds")
    what = "the translation of the formula"
    with limits.budget(what=what, max_edges=max_edges, timeout=timeout):
        aut = _translate(formula, kind, acceptance, generalised, simplify, minimise, max_states)
    if len(aut.edges) > max_edges:
        raise ResourceLimitError(
            f"the automaton has {len(aut.edges)} edges, over max_edges={max_edges} "
            "(raise --max-edges / max_edges= to allow more)"
        )
    return aut


def _translate(
    formula: Formula | str,
    kind: Kind,
    acceptance: AccStyle,
    generalised: bool,
    simplify: bool,
    minimise: bool,
    max_states: int,
) -> Automaton:
    from ltlsynth.automata import ldba as L
    from ltlsynth.automata import minimise as Mn
    from ltlsynth.automata import transform as T

    if kind not in ("ldba", "tgba", "nba"):
        raise FormulaError(f"unknown automaton kind {kind!r} (ldba, tgba or nba)")
    if acceptance not in ("transition", "state"):
        raise FormulaError(f"unknown acceptance style {acceptance!r} (transition or state)")
    if max_states < 1:
        raise FormulaError("max_states must be at least 1")
    f = _prepare(formula, simplify)
    Gd.check_ap_count(len(f.aps()))  # before any guard is widened to 2^|AP| bits
    if kind == "ldba":
        aut = L.ldba_of(f, max_states=max_states, minimise=minimise)
        if not generalised:
            aut = T.degeneralise(aut)
    else:
        aut, _, _ = tgba_of(f, max_states=max_states)
        if minimise:
            aut = Mn.minimise(aut)
        if kind == "nba":
            aut = T.degeneralise(aut)
    aut = T.at_least_one_set(aut)
    if acceptance == "state":
        aut = T.to_state_based(aut)
    if minimise and kind != "tgba":
        aut = Mn.minimise(aut)
    if kind == "ldba" and aut.num_states == 0:
        aut = L.empty_ldba(aut.aps).with_(state_based=acceptance == "state")
    if aut.num_states > max_states:
        raise ResourceLimitError(
            f"the automaton of {f} has {aut.num_states} states, over max_states={max_states}"
        )
    return aut.with_(name=str(f))


def to_tgba(formula: Formula | str, **options: object) -> Automaton:
    """Translate to a transition-based generalised Büchi automaton (see :func:`translate`)."""
    return translate(formula, kind="tgba", **options)  # type: ignore[arg-type]


def to_ldba(formula: Formula | str, **options: object) -> Automaton:
    """Translate to a product-ready LDBA (see :func:`translate`)."""
    return translate(formula, kind="ldba", **options)  # type: ignore[arg-type]
