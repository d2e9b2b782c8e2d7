"""Translate LTL to automata: the entry point for every kind (LDBA, TGBA, NBA).

:func:`translate` parses and simplifies the formula, puts it in the normal form of
:func:`ltlsynth.automata.constructors.normalise`, and builds the automaton: the tableau TGBA
of :mod:`ltlsynth.automata.tableau` (degeneralised for an NBA), or the LDBA portfolio of
:mod:`ltlsynth.automata.ldba`; the clean-ups live in :mod:`ltlsynth.automata.minimise`.
The modules form one direction of imports: constructors ← tableau, af ← ldba ← translate.
The names ``normalise``, ``is_safety``, ``is_cosafety``, ``Tableau``, ``tgba_of`` and
``DEFAULT_MAX_STATES`` are re-exported here for existing callers.
"""

from __future__ import annotations

import contextlib
import gc
import os
from collections.abc import Iterator
from typing import Literal

from ltlsynth import limits
from ltlsynth.automata import guards as Gd
from ltlsynth.automata import ldba as L
from ltlsynth.automata import minimise as Mn
from ltlsynth.automata import transform as T
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.constructors import is_cosafety, is_safety, normalise
from ltlsynth.automata.language import find_accepting_lasso, is_empty
from ltlsynth.automata.tableau import DEFAULT_MAX_STATES, Tableau, tgba_of
from ltlsynth.errors import FormulaError, ResourceLimitError
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.rewrite import simplify as _simplify

__all__ = [
    "DEBUG_ENV",
    "DEFAULT_MAX_STATES",
    "Tableau",
    "check_emptiness",
    "debug_checks",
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


# ===================================================================== entry points
def _prepare(formula: Formula | str, simplify: bool) -> Formula:
    if isinstance(formula, str):
        formula = parse(formula)
    if not isinstance(formula, Formula):
        raise FormulaError(f"translate() takes a Formula or a string, not {type(formula).__name__}")
    if simplify:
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
    (what the command line's ``--max-states``, ``--max-edges`` and ``--timeout`` set).  With
    ``$LTLSYNTH_DEBUG_CHECKS`` set, every result is checked against the plain tableau for
    (non-)emptiness (:func:`check_emptiness`).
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
    with (
        _collector_paused(),
        Mn.remembering(),
        limits.budget(what=what, max_edges=max_edges, timeout=timeout),
    ):
        aut = _translate(formula, kind, acceptance, generalised, simplify, minimise, max_states)
    if len(aut.edges) > max_edges:
        raise ResourceLimitError(
            f"the automaton has {len(aut.edges)} edges, over max_edges={max_edges} "
            "(raise --max-edges / max_edges= to allow more)"
        )
    return aut


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector for one translation (restored afterwards).

    A translation allocates many small objects that live until it ends, so the collector's
    generation thresholds trigger full collections, and each of those traverses every
    object of the process — every interned formula and memo entry of earlier translations
    included.  In a long run (the benchmark's 785 formulas in one process) that made late
    formulas two to three times slower than the same formulas alone.  The constructions make
    no reference cycles that must be freed before they end (reference counting frees the
    rest at once), and whatever cycles there are get collected once the collector resumes.
    """
    paused = gc.isenabled()
    if paused:
        gc.disable()
    try:
        yield
    finally:
        if paused:
            gc.enable()


def _translate(
    formula: Formula | str,
    kind: Kind,
    acceptance: AccStyle,
    generalised: bool,
    simplify: bool,
    minimise: bool,
    max_states: int,
) -> Automaton:
    """The body of :func:`translate`, under its limits."""
    if kind not in ("ldba", "tgba", "nba"):
        raise FormulaError(f"unknown automaton kind {kind!r} (ldba, tgba or nba)")
    if acceptance not in ("transition", "state"):
        raise FormulaError(f"unknown acceptance style {acceptance!r} (transition or state)")
    if max_states < 1:
        raise FormulaError("max_states must be at least 1")
    f = _prepare(formula, simplify)
    Gd.check_ap_count(len(f.aps()))  # before any guard is widened to 2^|AP| bits
    built: Automaton | None = None  # the portfolio's result, already minimised
    if kind == "ldba":
        shared = Mn.shared_jumps_kept[0]
        aut = built = L.ldba_of(f, max_states=max_states, minimise=minimise)
        shared = Mn.shared_jumps_kept[0] != shared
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
    if minimise and kind != "tgba" and aut is not built:
        aut = Mn.minimise(aut)
    if kind == "ldba" and acceptance == "state" and minimise and shared:
        # Shared jumps and widened targets pay on the transition-based LDBA, but its
        # state-based conversion can be larger than without them (Mn.without_shared_jumps).
        # Out of time or states there, the result in hand stands.
        with Mn.without_shared_jumps(), contextlib.suppress(ResourceLimitError):
            alt = L.ldba_of(f, max_states=max_states, minimise=True)
            alt = T.at_least_one_set(alt if generalised else T.degeneralise(alt))
            alt = Mn.minimise(T.to_state_based(alt))
            if alt.num_states < aut.num_states:
                aut = alt
    if kind == "ldba" and aut.num_states == 0:
        aut = L.empty_ldba(aut.aps).with_(state_based=acceptance == "state")
    if aut.num_states > max_states:
        raise ResourceLimitError(
            f"the automaton of {f} has {aut.num_states} states, over max_states={max_states}"
        )
    if debug_checks():
        check_emptiness(f, aut, max_states=max_states)
    return aut.with_(name=str(f))


#: Set this environment variable to a non-empty value other than ``0`` to make
#: :func:`translate` check every result it returns (see :func:`check_emptiness`).
DEBUG_ENV = "LTLSYNTH_DEBUG_CHECKS"


def debug_checks() -> bool:
    """Whether the debug self-checks of :func:`translate` are on (``$LTLSYNTH_DEBUG_CHECKS``)."""
    return os.environ.get(DEBUG_ENV, "") not in ("", "0")


def check_emptiness(f: Formula, aut: Automaton, *, max_states: int = DEFAULT_MAX_STATES) -> None:
    """Raise ``AssertionError`` when ``aut`` is empty but the NNF formula ``f`` is satisfiable.

    The reference is the plain tableau TGBA of ``f`` (:func:`tgba_of`, no minimisation), which
    is non-empty exactly when ``f`` is satisfiable; it shares no code with the LDBA
    constructions, the breakpoint semi-determinisation or minimisation, so an automaton that
    one of those wrongly emptied is caught.  The check costs one tableau and two SCC
    decompositions; it is skipped (not failed) when the tableau exceeds ``max_states``.  An
    unsatisfiable formula with a non-empty automaton is reported too.
    """
    ours = is_empty(aut)
    try:
        ref, _, _ = tgba_of(f, max_states=max_states)
    except ResourceLimitError:
        return
    word = find_accepting_lasso(ref)
    if ours and word is not None:
        raise AssertionError(
            f"internal error: the automaton of {f} is empty, but the formula is satisfied by "
            f"the lasso {word} (please report this bug)"
        )
    if not ours and word is None:
        raise AssertionError(
            f"internal error: the automaton of {f} is not empty, but the formula is "
            "unsatisfiable (please report this bug)"
        )


def to_tgba(formula: Formula | str, **options: object) -> Automaton:
    """Translate to a transition-based generalised Büchi automaton (see :func:`translate`)."""
    return translate(formula, kind="tgba", **options)  # type: ignore[arg-type]


def to_ldba(formula: Formula | str, **options: object) -> Automaton:
    """Translate to a product-ready LDBA (see :func:`translate`)."""
    return translate(formula, kind="ldba", **options)  # type: ignore[arg-type]
