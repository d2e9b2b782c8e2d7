"""The short DNF of a guard skips sympy only where sympy could not do better.

``guards.cubes`` asks sympy's ``SOPform`` for a minimum cover unless the irredundant cover
is made of essential prime implicants (then it is a minimum cover already, and
``ltlsynth translate`` need not import sympy).  These tests check that the shortcut
changes no printed guard.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as G


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 4).flatmap(lambda k: st.tuples(st.just(k), st.integers(0, G.full(k)))))
def test_the_essential_shortcut_changes_no_cover(kg: tuple[int, int]) -> None:
    """Breaks if a cover the shortcut keeps is one sympy would have shortened."""
    k, g = kg
    G._CUBES.clear()
    fast = G.cubes(g, k)
    G._CUBES.clear()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(G, "_all_essential", lambda *_: False)
        slow = G.cubes(g, k)
    G._CUBES.clear()
    assert fast == slow
    union = 0
    for cube in fast:
        union |= G.cube_guard(cube, k)
    assert union == g


def test_a_cover_with_a_non_essential_cube_is_not_taken_as_minimum() -> None:
    """The consensus example ``a&b | !a&c | b&c``: ``b&c`` is redundant, not essential."""
    k = 3
    a, b, c = (G.literal(i, k) for i in range(k))
    na = G.full(k) & ~a
    g = (a & b) | (na & c)
    cover = (((0, True), (1, True)), ((0, False), (2, True)), ((1, True), (2, True)))
    assert not G._all_essential(cover, g, k)
    assert G._all_essential(cover[:2], g, k)
