"""Tests of the Spin never-claim reader."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as G
from ltlsynth.automata.language import accepts
from ltlsynth.automata.neverclaim import looks_like_never_claim, read_never_claim
from ltlsynth.errors import ParseError
from ltlsynth.ltl.formula import Ap
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

needs_spin = pytest.mark.skipif(shutil.which("spin") is None, reason="spin is not installed")


def spin(text: str) -> str:
    return subprocess.run(
        ["spin", "-f", text], capture_output=True, text=True, check=True, timeout=30
    ).stdout


SPIN_FGP = """never  {    /* <>p */
T0_init:
\tdo
\t:: atomic { ((p)) -> assert(!((p))) }
\t:: (1) -> goto T0_init
\tod;
accept_all:
\tskip
}
"""


def test_spin_eventually_claim_structure() -> None:
    a = read_never_claim(SPIN_FGP)
    assert a.aps == ("p",)
    assert a.num_states == 2 and a.initial == (0,)
    assert a.state_based and a.num_sets == 1
    p = G.literal(0, 1)
    full = G.full(1)
    edges = {(e.src, e.guard, e.dst, e.marks) for e in a.edges}
    assert edges == {
        (0, p, 1, frozenset()),
        (0, full, 0, frozenset()),
        (1, full, 1, frozenset({0})),
    }
    assert accepts(a, [set()], [{"p"}])
    assert not accepts(a, [], [set()])


def test_if_fi_form_labels_comments_and_false() -> None:
    text = """
    /* a claim in the older if/fi style, as ltl2ba prints it */
    never { /* GF a */
    T0_init:
        if
        :: (a) -> goto accept_S1
        :: (1) -> goto T0_init
        fi;
    accept_S1: /* two labels on one state */
    T1:
        if
        :: (true) -> goto T0_init
        fi;
    T9_dead:
        false;
    }
    """
    assert looks_like_never_claim(text)
    a = read_never_claim(text)
    assert a.num_states == 3
    assert a.state_names == ("T0_init", "accept_S1/T1", "T9_dead")
    assert not a.out[2]
    assert accepts(a, [], [{"a"}, set()])
    assert not accepts(a, [{"a"}], [set()])


def test_do_option_without_goto_loops_and_guard_operators() -> None:
    text = "never { accept_init: do :: (!(a) && (b || 0)) od; }"
    a = read_never_claim(text)
    assert a.num_states == 1
    assert accepts(a, [], [{"b"}])
    assert not accepts(a, [], [{"a", "b"}])
    assert not accepts(a, [{"b"}], [set()])


def test_true_and_false_claims_from_spin_shape() -> None:
    false_claim = """never { accept_init: T0_init: do
      :: atomic { (false) -> assert(!(false)) } od; accept_all: skip }"""
    a = read_never_claim(false_claim)
    assert not accepts(a, [], [set()])
    true_claim = false_claim.replace("false", "1")
    assert accepts(read_never_claim(true_claim), [], [set()])


@pytest.mark.parametrize(
    ("text", "line", "column", "fragment"),
    [
        ("never { T0_init: if :: (a) -> goto nowhere fi; }", 1, 36, "undefined label"),
        ("never {\n T0_init: if :: (a) goto T0_init fi; }", 2, 21, "'->'"),
        ("never { T0_init: if :: (a -> goto T0_init fi; }", 1, 27, "')'"),
        ("never { T0_init: skip", 1, 22, "'}'"),
        ("never { T0_init: if :: (2) -> goto T0_init fi; }", 1, 25, "0 and 1"),
        ("never { T0_init: if :: (a) -> goto T0_init fi; } junk", 1, 50, "after"),
        ("never { T0_init: if :: (a$) -> goto T0_init fi; }", 1, 26, "character"),
        ("claim { }", 1, 1, "'never'"),
    ],
)
def test_errors_carry_line_and_column(text: str, line: int, column: int, fragment: str) -> None:
    with pytest.raises(ParseError) as info:
        read_never_claim(text, source="x.never")
    err = info.value
    assert err.source == "x.never"
    assert (err.line, err.column) == (line, column)
    assert fragment in str(err)


@needs_spin
@settings(max_examples=40)
@given(
    f=formulas(("a", "b"), max_depth=3, operators=("!", "&", "|", "F", "G", "U", "R", "->")),
    words=st.lists(lasso_words(("a", "b"), 2, 3), min_size=5, max_size=5),
)
def test_spin_claims_agree_with_semantics(f, words) -> None:  # type: ignore[no-untyped-def]
    from ltlsynth.ltl.printer import to_spin

    a = read_never_claim(spin(to_spin(f)))
    for prefix, loop in words:
        assert accepts(a, prefix, loop) == holds(f, prefix, loop), (str(f), prefix, loop)


@needs_spin
def test_spin_claim_of_conjunction_of_recurrences() -> None:
    f = Ap("p") & Ap("q")
    a = read_never_claim(spin("[]<>p && []<>q"))
    assert set(a.aps) == {"p", "q"}
    assert accepts(a, [], [{"p"}, {"q"}])
    assert not accepts(a, [], [{"p"}, {"p"}])
    assert f.aps() == frozenset(a.aps)
