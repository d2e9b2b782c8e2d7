"""State-based LDBAs: the conversion of the shared or of the unshared LDBA, whichever is smaller.

:func:`ltlsynth.automata.simulation.share_jumps` and
:func:`ltlsynth.automata.simulation.widen_jump_targets` are kept when they shrink the
transition-based LDBA, but its state-based conversion can be larger than without them (on
Owl's table: 20 of the 40 formulas that sharing changes).  So
``translate(acceptance="state")`` converts both and keeps the smaller
(:func:`ltlsynth.automata.minimise.without_shared_jumps`).  Tested on sizes, shape, Spot and
Storm.
"""

from __future__ import annotations

import pytest

from ltlsynth.automata import minimise as Mn
from ltlsynth.automata import transform as T
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.translate import translate
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.rewrite import simplify

try:  # Storm's side of the good-for-MDPs tests (stormpy is a test extra)
    import stormpy  # noqa: F401

    from tests.test_gfm import _mismatches, random_mdp
except ImportError:  # pragma: no cover - without stormpy those tests skip
    _mismatches = random_mdp = None  # type: ignore[assignment]

#: Formulas of Owl's table whose state-based LDBA grew through shared jumps (the shared
#: LDBA's conversion → ours, when this was written: 28 → 21, 6 → 5, 25 → 14 states).
GREW = [
    "((FGa | GFb) & (FGc | GFd) & (FGe | GFf))",
    "((FG!a | GFb) & (FG!b | GFa))",
    "((FG!a | FG!b | FG!c | FG!d | FG!e) & (GFc | (GFa & GFb & GFd & GFe)))",
]


def _state_shaped(a: Automaton) -> bool:
    return all(len({e.marks for e in a.out[q]}) <= 1 for q in range(a.num_states))


def _shared_conversion(text: str) -> Automaton:
    """The state-based conversion of the (shared) transition-based LDBA, minimised."""
    return Mn.minimise(T.to_state_based(T.at_least_one_set(translate(text))))


@pytest.mark.parametrize("text", GREW)
def test_state_based_ldba_is_smaller_than_the_shared_ldbas_conversion(text):
    """The state-based result beats converting the shared LDBA, and is still state-based."""
    ours = translate(text, acceptance="state")
    assert ours.num_states < _shared_conversion(text).num_states
    assert ours.is_product_ready() and _state_shaped(ours)


def test_widened_ldba_is_not_converted_when_that_is_larger():
    """A widened LDBA whose state-based conversion is larger is not the one converted.

    ``(G(a M b) U (b <-> G c)) -> !c`` (a random formula): widening keeps the
    transition-based size, but its state-based conversion would have one state more.
    """
    text = "(G(a M b) U (b <-> Gc)) -> !c"
    with Mn.without_shared_jumps():
        plain = translate(text, acceptance="state")
    ours = translate(text, acceptance="state")
    assert ours.num_states <= plain.num_states < _shared_conversion(text).num_states
    assert _state_shaped(ours)


def test_sharing_is_kept_where_its_conversion_is_smaller():
    """``(a U G a) | (b U G b)``: the shared LDBA's conversion (5 states) is what we return."""
    text = "(a U G a) | (b U G b)"
    assert translate(text, acceptance="state").num_states == _shared_conversion(text).num_states
    with Mn.without_shared_jumps():
        unshared = translate(text, acceptance="state")
    assert translate(text, acceptance="state").num_states < unshared.num_states


#: Spot's complement of the first one's state-based LDBA takes about two minutes: slow.
SPOT_CASES = [pytest.param(GREW[0], marks=pytest.mark.slow), *GREW[1:]]


@pytest.mark.parametrize("text", SPOT_CASES)
def test_state_based_ldba_keeps_the_language_against_spot(text):
    """Spot finds no word that the state-based LDBA adds or loses."""
    pytest.importorskip("spot")
    from ltlsynth.crosscheck import compare_with_spot

    res = compare_with_spot(translate(text, acceptance="state"), simplify(parse(text)))
    assert res.too_big is None and res.too_small is None, res


def test_state_based_ldba_is_good_for_mdps():
    """Every LDBA variant of a formula whose state-based LDBA is now unshared: Storm's Pmax."""
    if _mismatches is None:
        pytest.skip("stormpy is not installed")
    f = parse(GREW[1])
    assert (
        _mismatches(f, [random_mdp(31 * i, max_states=6, aps=("a", "b")) for i in range(3)]) == []
    )
