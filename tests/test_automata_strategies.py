"""Tests of the automata strategies and the counterexample assertions."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import find, given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.language import accepts, is_empty
from ltlsynth.ltl.formula import Ap, F
from ltlsynth.ltl.formula import G as Always
from ltlsynth.testing.assertions import assert_accepts, assert_equivalent
from ltlsynth.testing.strategies import automata, lasso_words, ldbas


@given(
    st.data(),
    st.sampled_from([("a",), ("a", "b"), ("x", "y", "z")]),
    st.integers(1, 5),
    st.sampled_from(["buchi", "generalised", "all"]),
    st.booleans(),
    st.booleans(),
)
def test_automata_generate_what_they_say(data, aps, max_states, acceptance, det, comp):  # type: ignore[no-untyped-def]
    a = data.draw(automata(aps, max_states, acceptance, deterministic=det, complete=comp))
    assert isinstance(a, Automaton)
    assert a.aps == aps
    assert 1 <= a.num_states <= max_states
    assert a.initial == (0,)
    assert a.num_sets == {"buchi": 1, "all": 0}.get(acceptance, a.num_sets)
    if acceptance == "generalised":
        assert 1 <= a.num_sets <= 3
    if det:
        assert a.is_deterministic()
    if comp:
        assert a.is_complete()
    assert all(e.guard for e in a.edges)


@given(automata(acceptance="generalised", num_sets=4))
def test_automata_fixed_number_of_sets(a: Automaton) -> None:
    assert a.num_sets == 4


@given(st.data(), st.integers(1, 5), st.integers(0, 3), st.booleans())
def test_ldbas_are_product_ready(data, max_states, num_sets, comp) -> None:  # type: ignore[no-untyped-def]
    a = data.draw(ldbas(("p", "q"), max_states, num_sets, complete=comp))
    assert a.aps == ("p", "q")
    assert 1 <= a.num_states <= max_states and a.num_sets == num_sets
    assert a.accepting_part is not None and a.accepting_part
    assert a.is_limit_deterministic()
    assert a.is_product_ready()
    assert all(d in a.accepting_part and s not in a.accepting_part for s, d in a.jumps)
    if comp:
        assert a.is_complete()


def test_strategies_reject_bad_arguments() -> None:
    with pytest.raises(ValueError):
        find(automata(acceptance="rabin"), lambda a: True)
    with pytest.raises(ValueError):
        find(automata(max_states=0), lambda a: True)
    with pytest.raises(ValueError):
        find(ldbas(num_sets=-1), lambda a: True)


# ------------------------------------------------------------------ shrinking
def test_nonempty_automaton_shrinks_to_one_marked_self_loop() -> None:
    a = find(automata(), lambda a: not is_empty(a))
    assert a.num_states == 1
    assert a.edges == (Edge(0, 1, 0, frozenset({0})),)


def test_state_count_shrinks_exactly_and_edges_vanish() -> None:
    a = find(automata(max_states=6), lambda a: a.num_states >= 3)
    assert a.num_states == 3 and a.num_edges == 0


def test_guards_shrink_to_small_sets() -> None:
    a = find(automata(("a", "b")), lambda a: any(e.guard >> 3 & 1 for e in a.edges))
    assert a.num_states == 1 and a.num_edges == 1
    # valuation 3 (a & b) is required; the shrunk guard holds nothing it does not need
    assert a.edges[0].guard == 1 << 3 or a.edges[0].guard.bit_count() <= 2


def test_deterministic_automaton_shrinks() -> None:
    a = find(automata(deterministic=True), lambda a: accepts(a, [], [{"a"}]) and a.num_states > 1)
    assert a.num_states == 2
    assert a.num_edges == 1


def test_ldba_with_a_jump_that_matters_shrinks() -> None:
    def needs_jump(a: Automaton) -> bool:
        return bool(a.jumps) and accepts(a, [], [set()])

    a = find(ldbas(), needs_jump)
    assert a.num_states == 2 and a.accepting_part == frozenset({1})
    assert a.jumps == ((0, 1),)
    assert a.edges == (Edge(1, 1, 1, frozenset({0})),)


# ------------------------------------------------------------------ assertions
UNIVERSAL = Automaton(("a",), 1, (0,), (Edge(0, G.full(1), 0, frozenset({0})),))
INF_A = Automaton(
    ("a",),
    1,
    (0,),
    (Edge(0, G.literal(0, 1), 0, frozenset({0})), Edge(0, G.literal(0, 1, False), 0)),
)


def test_assert_equivalent_reports_the_shortest_word() -> None:
    with pytest.raises(AssertionError) as info:
        assert_equivalent(UNIVERSAL, INF_A)
    assert "cycle{!a}" in str(info.value)
    assert "first accepts" in str(info.value)
    assert_equivalent(INF_A, INF_A)


def test_assert_accepts_reports_the_shortest_word() -> None:
    assert_accepts(INF_A, Always(F(Ap("a"))))
    with pytest.raises(AssertionError) as info:
        assert_accepts(UNIVERSAL, Always(F(Ap("a"))))
    assert str(info.value).startswith("the automaton accepts cycle{!a}")
    with pytest.raises(AssertionError, match=r"rejects cycle\{!a\}, on which"):
        assert_accepts(INF_A, Always(F(Ap("a"))) | Always(~Ap("a")))


def test_long_counterexamples_are_found_and_shrunk() -> None:
    # Accepts exactly the words whose 6th letter has a (and then anything): the shortest
    # witness against the universal automaton is longer than the enumeration budget.
    n = 6
    edges = [Edge(i, G.full(1), i + 1) for i in range(n - 1)]
    edges += [Edge(n - 1, G.literal(0, 1), n), Edge(n, G.full(1), n, frozenset({0}))]
    sixth = Automaton(("a",), n + 1, (0,), tuple(edges))
    with pytest.raises(AssertionError) as info:
        assert_equivalent(UNIVERSAL, sixth)
    text = str(info.value)
    assert text.count(";") <= n + 1, text


@settings(max_examples=50)
@given(automata(max_states=3), lasso_words(("a", "b"), 2, 2))
def test_assert_equivalent_of_an_automaton_and_itself_passes(a: Automaton, w) -> None:  # type: ignore[no-untyped-def]
    assert_equivalent(a, a)
    swapped = a.with_(edges=tuple(reversed(a.edges)))
    assert_equivalent(a, swapped)
    assert accepts(a, *w) == accepts(swapped, *w)


@settings(max_examples=50)
@given(automata(max_states=3, deterministic=True), automata(max_states=3, deterministic=True))
def test_assert_equivalent_agrees_with_exact_check(a: Automaton, b: Automaton) -> None:
    from ltlsynth.automata.compare import find_counterexample

    exact_diff = find_counterexample(a, b) is not None
    try:
        assert_equivalent(a, b)
        raised = False
    except AssertionError:
        raised = True
    assert raised == exact_diff


# ------------------------------------------------------------------ docs/testing.md runs
def test_docs_testing_example_runs() -> None:
    doc = Path(__file__).resolve().parents[1] / "docs" / "testing.md"
    blocks = re.findall(r"```python\n(.*?)```", doc.read_text(encoding="utf-8"), re.DOTALL)
    assert blocks, "docs/testing.md has no python code block"
    namespace: dict[str, object] = {"__name__": "docs_testing"}
    for block in blocks:
        exec(compile(block, str(doc), "exec"), namespace)
    tests = [v for k, v in namespace.items() if k.startswith("test_") and callable(v)]
    assert tests
    for t in tests:
        t()
