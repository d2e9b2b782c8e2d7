"""HOA output of LDBA jumps: the copied edges carry no marks, and read_hoa restores the jumps.

A jump ``q ⇒ d`` is written for plain HOA readers as copies ``q --g--> d'`` of ``d``'s edges.
A copy leaves the initial part for the accepting part, which never returns, so a run takes
at most one: the copies are written without marks (``ltlsynth-jump-copies: unmarked``), the
language is unchanged, and the plain automaton is limit-deterministic as written.
"""

from __future__ import annotations

from collections import Counter

from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.hoa import read_hoa, write_hoa
from ltlsynth.automata.language import accepts
from ltlsynth.automata.translate import translate
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b", "c")


def _plain(text: str) -> Automaton:
    """What a reader that ignores ltlsynth's headers sees."""
    return read_hoa("\n".join(ln for ln in text.splitlines() if not ln.startswith("ltlsynth-")))


def _edge_multiset(a: Automaton) -> Counter:
    return Counter((e.src, e.guard, e.dst, e.marks) for e in a.edges)


def test_fg_a_implies_xa_copies_have_no_marks():
    """The issue's example: state 0 of ``F G (a -> X a)`` no longer has a marked edge."""
    a = translate("F G (a -> X a)")
    assert a.jumps
    text = write_hoa(a)
    assert "ltlsynth-jump-copies: unmarked" in text
    plain = _plain(text)
    for q in a.initial_part:
        assert all(not e.marks for e in plain.out[q]), write_hoa(plain)


@settings(max_examples=60)
@given(
    formulas(APS, max_depth=4),
    st.sampled_from(["transition", "state"]),
    st.lists(lasso_words(APS, max_prefix=3, max_loop=3), min_size=8, max_size=8),
)
def test_plain_view_is_limit_deterministic_with_the_same_language(f, acc, words):
    """The plain automaton has marks only in the accepting part and the LDBA's language."""
    a = translate(f, acceptance=acc)
    text = write_hoa(a)
    plain = _plain(text)
    assert not plain.jumps
    part = a.accepting_part
    assert part is not None
    assert plain.with_(accepting_part=part).is_limit_deterministic() or not a.jumps
    for e in plain.edges:
        assert not e.marks or e.src in part, (str(f), text)
    for u, v in words:
        assert accepts(plain, u, v) == accepts(a, u, v), (str(f), u, v)


@settings(max_examples=60)
@given(formulas(APS, max_depth=4), st.sampled_from(["transition", "state"]))
def test_read_hoa_restores_jumps_partition_and_edges_exactly(f, acc):
    """read_hoa(write_hoa(A)) has A's edges (as a multiset), jumps, partition and flags."""
    a = translate(f, acceptance=acc)
    b = read_hoa(write_hoa(a))
    assert _edge_multiset(b) == _edge_multiset(a)
    assert set(b.jumps) == set(a.jumps)
    assert b.accepting_part == a.accepting_part
    assert b.state_based == a.state_based
    assert b.initial == a.initial
    assert write_hoa(b) == write_hoa(a)


def test_state_based_ldba_with_jumps_is_written_state_acc():
    """Without marked copies a state-based LDBA keeps state-based marks in the file."""
    a = translate("F G a", acceptance="state")
    assert a.jumps and a.state_based
    text = write_hoa(a)
    assert "state-acc" in text
    assert "ltlsynth-state-based" not in text
    assert read_hoa(text).state_based


OLD_STYLE = """HOA: v1
name: "F G a"
States: 2
Start: 0
AP: 1 "a"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels trans-acc
ltlsynth-jumps: 0 1
ltlsynth-accepting-part: 1
--BODY--
State: 0
[t] 0
[0] 1 {0}
State: 1
[0] 1 {0}
--END--
"""


def test_files_with_marked_copies_are_still_read():
    """A file written before this change (copies with marks, no header) restores the jump."""
    a = read_hoa(OLD_STYLE)
    assert a.jumps == ((0, 1),)
    assert _edge_multiset(a) == Counter(
        {(0, 3, 0, frozenset()): 1, (1, 2, 1, frozenset({0})): 1}
    )  # guards: bitsets
    assert _edge_multiset(a) == _edge_multiset(translate("F G a"))


def test_bad_jump_copies_header_is_refused():
    """Only 'unmarked' or 'marked' are understood; anything else names the line."""
    import pytest

    from ltlsynth.errors import ParseError

    text = write_hoa(translate("F G a")).replace("copies: unmarked", "copies: sometimes")
    with pytest.raises(ParseError, match="ltlsynth-jump-copies"):
        read_hoa(text)
