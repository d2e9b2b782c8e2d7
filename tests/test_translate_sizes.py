"""The translator's speed-ups change no automaton: sizes and languages of a fixed sample.

``tests/data/translate_sample.json`` holds, for a sample of formulas written for this test
(the usual temporal patterns, both Mars missions), the size and the HOA text of the LDBA
the translator built before the speed-ups (transition- and state-based).  Every translation
now must be no larger (states, then letter edges and jumps) and have the same language as
the recorded automaton.  ``benchmarks/translate.py --sizes-out/--sizes-check`` does the
same for the whole Owl table.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import graphs as Gr
from ltlsynth.automata import ldba as L
from ltlsynth.automata.compare import equivalent
from ltlsynth.automata.hoa import read_hoa, write_hoa
from ltlsynth.automata.translate import translate

SAMPLE = json.loads((Path(__file__).parent / "data" / "translate_sample.json").read_text())


@pytest.mark.parametrize("row", SAMPLE, ids=[f"{r['formula']}-{r['acceptance']}" for r in SAMPLE])
def test_no_automaton_of_the_sample_grew_or_changed_its_language(row: dict) -> None:
    """Breaks if a speed-up makes an automaton larger or changes what it accepts."""
    a = translate(row["formula"], kind="ldba", acceptance=row["acceptance"])
    assert (a.num_states, len(a.edges), len(a.jumps)) <= (
        row["states"],
        row["edges"],
        row["jumps"],
    )
    before = read_hoa(row["hoa"])
    assert equivalent(a, before)
    assert a.is_product_ready()


def test_the_ldba_memo_builds_what_building_twice_builds(monkeypatch) -> None:
    """A subformula's LDBA built once per translation is the one built every time: the
    same HOA text with the memo bypassed.  Breaks if the memo's key misses what the
    construction depends on (the state budget, minimisation, jump sharing)."""
    forms = [r["formula"] for r in SAMPLE if r["acceptance"] == "transition"][:14]
    with_memo = {f: write_hoa(translate(f, kind="ldba", acceptance="state")) for f in forms}

    def fresh(f, *, max_states=L.DEFAULT_MAX_STATES, minimise=True):
        return L._ldba_of(f, max_states=max_states, minimise=minimise)

    monkeypatch.setattr(L, "ldba_of", fresh)
    for f in forms:
        assert write_hoa(translate(f, kind="ldba", acceptance="state")) == with_memo[f], f


def _tarjan_reference(succ: list[list[int]]) -> list[list[int]]:
    """Tarjan's algorithm, recursive, the textbook order (Tarjan, SIAM J. Comput. 1972)."""
    n = len(succ)
    index, low, on = [-1] * n, [0] * n, [False] * n
    stack: list[int] = []
    out: list[list[int]] = []
    counter = [0]

    def visit(x: int) -> None:
        index[x] = low[x] = counter[0]
        counter[0] += 1
        stack.append(x)
        on[x] = True
        for y in succ[x]:
            if index[y] < 0:
                visit(y)
                low[x] = min(low[x], low[y])
            elif on[y]:
                low[x] = min(low[x], index[y])
        if low[x] == index[x]:
            comp = []
            while True:
                y = stack.pop()
                on[y] = False
                comp.append(y)
                if y == x:
                    break
            out.append(comp)

    for x in range(n):
        if index[x] < 0:
            visit(x)
    return out


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 12).flatmap(
        lambda n: st.lists(st.lists(st.integers(0, n - 1), max_size=4), min_size=n, max_size=n)
    )
)
def test_sccs_come_in_tarjans_order(succ: list[list[int]]) -> None:
    """The iterative SCCs are the recursive algorithm's, components and members in the same
    order (minimisation and the constructions number states by it)."""
    assert Gr.sccs(succ) == _tarjan_reference(succ)


def test_minimise_remembers_within_one_translation_only(monkeypatch) -> None:
    """Handing out an earlier minimisation gives the automaton minimising again gives (the
    same HOA text with remembering off), and nothing is remembered after a translation, so
    a test that replaces a minimisation step sees its own results."""
    import contextlib

    from ltlsynth.automata import minimise as Mn

    forms = [r["formula"] for r in SAMPLE if r["acceptance"] == "transition"][:14]
    remembered = {f: write_hoa(translate(f, kind="ldba", acceptance="state")) for f in forms}
    assert not Mn._RESULTS
    monkeypatch.setattr(Mn, "remembering", contextlib.nullcontext)
    for f in forms:
        assert write_hoa(translate(f, kind="ldba", acceptance="state")) == remembered[f], f
