"""The simulations' small-automaton path (Python-int bitsets) computes numpy's relations.

``direct_simulation`` and ``delayed_simulation`` run on bitsets below
``BITSET_MAX_CELLS`` pair-letter cells (so that ``ltlsynth translate`` needs no numpy) and
on numpy's boolean sweeps above it.  Both compute the same unique fixed points; these tests
run both paths on the same inputs and ask for the same relation, so a wrong update rule in
either (a missed mark bit, a pending bit set on the wrong side, a Jacobi/Gauss–Seidel slip
that stops short of the fixed point) shows as a difference.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as Gd
from ltlsynth.automata import minimise as Mn
from ltlsynth.automata import simulation as S
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.translate import translate
from ltlsynth.testing.strategies import formulas


@st.composite
def deterministic_parts(draw: st.DrawFn) -> Automaton:
    """A random deterministic automaton over two APs (letters may be missing), 1–3 sets,
    all of it the accepting part."""
    n = draw(st.integers(1, 10))
    k = draw(st.integers(1, 3))
    full = Gd.full(2)
    edges = []
    for q in range(n):
        # a random partition of the four letters into guards
        cut = draw(st.lists(st.integers(0, 3), min_size=4, max_size=4))
        for part in sorted(set(cut)):
            g = 0
            for v in range(4):
                if cut[v] == part:
                    g |= 1 << v
            if draw(st.integers(0, 6)) == 0:
                continue  # a missing letter: the run dies
            d = draw(st.integers(0, n - 1))
            marks = frozenset(i for i in range(k) if draw(st.booleans()))
            edges.append(Edge(q, g & full, d, marks))
    return Automaton(
        aps=("a", "b"),
        num_states=n,
        initial=(0,),
        edges=tuple(edges),
        num_sets=k,
        accepting_part=frozenset(range(n)),
    )


def _both(monkeypatch: pytest.MonkeyPatch, fn, aut: Automaton, states: list[int]):
    small = fn(aut, states)
    with monkeypatch.context() as m:
        m.setattr(S, "BITSET_MAX_CELLS", -1)
        m.setattr(Mn, "BITSET_MAX_CELLS", -1)
        big = fn(aut, states)
    return small, big


@settings(max_examples=200, deadline=None)
@given(deterministic_parts())
def test_bitset_and_numpy_simulations_agree_on_random_parts(aut: Automaton) -> None:
    """Breaks if the bitset direct or delayed simulation differs from numpy's on any pair."""
    states = list(range(aut.num_states))
    with pytest.MonkeyPatch.context() as mp:
        for fn in (Mn.direct_simulation, S.delayed_simulation):
            small, big = _both(mp, fn, aut, states)
            assert small == big, fn.__name__


@settings(max_examples=60, deadline=None)
@given(formulas(("a", "b", "c"), max_depth=4))
def test_bitset_and_numpy_simulations_agree_on_translations(f) -> None:
    """The same on the accepting parts the translator builds (before minimisation)."""
    a = translate(f, minimise=False)
    states = sorted(a.accepting_part or ())
    if not states or not a.is_limit_deterministic():
        return
    with pytest.MonkeyPatch.context() as mp:
        small, big = _both(mp, Mn.direct_simulation, a, states)
        assert small == big
        small, big = _both(mp, S.delayed_simulation, a, states)
        assert small == big


def test_the_bitset_path_refuses_what_the_numpy_path_refuses() -> None:
    """A nondeterministic part is an error on both paths of ``delayed_simulation``."""
    full = Gd.full(1)
    a = Automaton(
        aps=("a",),
        num_states=2,
        initial=(0,),
        edges=(Edge(0, full, 0), Edge(0, full, 1), Edge(1, full, 1)),
        num_sets=1,
        accepting_part=frozenset({0, 1}),
    )
    with pytest.raises(ValueError, match="deterministic"):
        S.delayed_simulation(a, [0, 1])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(S, "BITSET_MAX_CELLS", -1)
        with pytest.raises(ValueError, match="deterministic"):
            S.delayed_simulation(a, [0, 1])
