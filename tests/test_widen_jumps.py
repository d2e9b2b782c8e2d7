"""Widening a jump target so that another jump of the same source becomes redundant.

Claims (:func:`ltlsynth.automata.simulation.widen_jump_targets`): copying the marks of a
jump target ``d1`` onto the run of another target ``d2`` of the same source, on the product
SCCs where ``d1``'s run accepts, lets ``d2`` accept ``L(d1)``; the widened automaton is kept
only when the check :func:`ltlsynth.automata.simulation._widening_keeps_language` shows that
every source that jumps into a widened state still accepts only its own language.  Then the
language and the good-for-MDPs property are kept.  Tested on words, against Spot, against
Storm, and with the check switched off (a planted bug the same tests must catch).
"""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import minimise as Mn
from ltlsynth.automata import simulation as S
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.language import accepts
from ltlsynth.automata.translate import translate
from ltlsynth.ltl.formula import Formula, G, Or
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.rewrite import simplify
from ltlsynth.testing.strategies import formulas
from tests.storm_util import _compare, _mismatches, random_mdp
from tests.storm_util import need_storm as _storm

APS = ("a", "b", "c")


def _without_widening(f: Formula | str, **options: object) -> Automaton:
    """``translate`` with :func:`widen_jump_targets` switched off (the baseline)."""
    orig = Mn.widen_jump_targets
    Mn.widen_jump_targets = lambda a, shrink: a  # type: ignore[assignment]
    try:
        return translate(f, **options)  # type: ignore[arg-type]
    finally:
        Mn.widen_jump_targets = orig


def _unchecked(f: Formula | str) -> Automaton:
    """``translate`` with the widening's language check answering yes (the planted bug)."""
    orig = S._widening_keeps_language
    S._widening_keeps_language = lambda aut, wide, budget: True
    try:
        return translate(f)
    finally:
        S._widening_keeps_language = orig


def _lassos(rng: random.Random, aps: tuple[str, ...], count: int) -> list[tuple[list, list]]:
    def letter() -> set[str]:
        return {p for p in aps if rng.random() < 0.5}

    return [
        ([letter() for _ in range(rng.randint(0, 4))], [letter() for _ in range(rng.randint(1, 4))])
        for _ in range(count)
    ]


def _spot_differences(aut: Automaton, f: Formula) -> tuple[object, object]:
    """The words Spot finds that ``aut`` wrongly accepts and wrongly rejects (or ``None``)."""
    pytest.importorskip("spot")
    from ltlsynth.crosscheck import compare_with_spot

    res = compare_with_spot(aut, simplify(f))
    return res.too_big, res.too_small


#: The formulas of Owl's table where the widening saves states (transition-based sizes
#: without → with it, measured when it was written: 10 → 9 and 15 → 14 match Owl's
#: portfolio, 9 and 14, the only two formulas of the table where ours were larger).
WIDENED = [
    "G(a | ((!b) U (((b) U ((!b & ((c) R (!b))))))))",
    "G(a | (((!b & !c)) U ((c | (((b & !c)) U ((c | (((!b & !c)) U ((c | (((b & !c)) U "
    "((c | Gb | ((!b) W (c)))))))))))))))",
    "(GFa | (GFb & GFc))",
    "G(a | G!b | (((b | c | X((b) R ((b | d))))) U ((b | e))))",
    "G(a | G(b | XGc) | (((b | d | X((d) R ((c | d))))) U ((d | e))))",
    "((!a | GF(a & ((!b) M (!a))) | GF(!a & ((b) W (a)))) & "
    "(a | (FG(a | ((!b) M (!a))) & FG(!a | ((b) W (a))))))",
]

#: Owl's portfolio sizes (ldba.asymmetric.portfolio in Owl's published table) for the first two.
OWL_PORTFOLIO = {WIDENED[0]: 9, WIDENED[1]: 14}


@pytest.mark.parametrize("text", WIDENED)
def test_widening_saves_states_and_keeps_the_language(text):
    """Each formula is smaller with the widening than without, and Spot finds no wrong word."""
    f = parse(text)
    wide, base = translate(f), _without_widening(f)
    assert wide.num_states < base.num_states
    assert wide.is_product_ready()
    assert _spot_differences(wide, f) == (None, None)
    if text in OWL_PORTFOLIO:
        assert wide.num_states <= OWL_PORTFOLIO[text]


def test_the_wait_for_c_state_absorbs_the_g_a_jump():
    """``G(a | (!b U (b U (c R !b))))``: the ``G a`` target goes, its source keeps two jumps.

    Without widening the initial state jumps to ``G !b``, to ``G a`` and to the state that
    waits for ``c ∧ ¬b``; that state's ``a``-loop, marked, covers ``G a``.
    """
    f = parse(WIDENED[0])
    base, wide = _without_widening(f), translate(f)
    src = base.initial[0]
    assert len(base.jumps_from[src]) == 3
    assert len(wide.jumps_from[wide.initial[0]]) == 2
    rng = random.Random(5)
    for word in _lassos(rng, base.aps, 300):
        assert accepts(wide, *word) == accepts(base, *word), word


#: Formulas where widening without the check gives a wrong automaton (found on Owl's table).
UNSOUND_WITHOUT_CHECK = [
    "F(a & G(b | Fc | (Fd & Ge)))",
    "FG((a & Fb) | ((Fc) U ((a & Fc))))",
    "GF((a | Gb) & ((Gc) R ((a | Gc))))",
]


@pytest.mark.parametrize("text", UNSOUND_WITHOUT_CHECK)
def test_planted_unchecked_widening_is_wrong_and_the_check_refuses_it(text):
    """With the language check switched off, Spot finds a wrong word; with it, none.

    The widened states are the targets of other sources too (or of the same source at other
    times), whose languages the copied marks would grow: that is what the check is for.
    """
    f = parse(text)
    assert _spot_differences(_unchecked(f), f) != (None, None)
    assert _spot_differences(translate(f), f) == (None, None)


@st.composite
def g_or_formulas(draw: st.DrawFn) -> Formula:
    """``G(p | ψ)`` and ``GF p | ψ``: the shapes whose jump targets the widening merges."""
    p = draw(formulas(APS, max_depth=1, constants=False))
    psi = draw(formulas(APS, max_depth=3, constants=False))
    return draw(st.sampled_from([G(Or(p, psi)), Or(parse("G F a"), psi), Or(G(p), psi)]))


@settings(max_examples=40, deadline=None)
@given(st.one_of(formulas(APS, max_depth=3), g_or_formulas()), st.integers(0, 10**6))
def test_widening_keeps_every_lasso_verdict(f, seed):
    """The widened LDBA and the baseline agree on random lassos; the result is product-ready."""
    wide, base = translate(f), _without_widening(f)
    assert wide.is_product_ready()
    assert wide.num_states <= base.num_states
    rng = random.Random(seed)
    for word in _lassos(rng, base.aps, 30):
        assert accepts(wide, *word) == accepts(base, *word), (str(f), word)


@settings(max_examples=15, deadline=None)
@given(g_or_formulas())
def test_widened_ldbas_keep_the_language_against_spot(f):
    """Spot finds no word that the widened LDBA adds or loses."""
    assert _spot_differences(translate(f), f) == (None, None), str(f)


@pytest.mark.parametrize("text", WIDENED[:3])
def test_widened_formulas_are_good_for_mdps(text):
    """Every LDBA variant of a widened formula gives Storm's Pmax on random MDPs."""
    _storm()
    f = parse(text)
    aps = tuple(sorted(f.aps()))
    assert _mismatches(f, [random_mdp(11 * i, max_states=5, aps=aps) for i in range(2)]) == []


@pytest.mark.slow
@pytest.mark.parametrize("text", WIDENED)
def test_widened_formulas_on_many_mdps(text):
    """The widened LDBA of each formula on 20 random MDPs up to 7 states (slow)."""
    _storm()
    f = parse(text)
    aps = tuple(sorted(f.aps()))
    mdps = [random_mdp(9000 + i, max_states=7, aps=aps) for i in range(20)]
    assert _compare(f, {"widened": translate(f)}, mdps) == []


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(g_or_formulas(), st.integers(0, 10**6))
def test_widened_random_formulas_are_good_for_mdps(f, seed):
    """Random formulas of the widened shapes × random MDPs against Storm (slow)."""
    _storm()
    mdps = [random_mdp(seed, max_states=6), random_mdp(seed + 1)]
    assert _compare(f, {"widened": translate(f)}, mdps) == []
