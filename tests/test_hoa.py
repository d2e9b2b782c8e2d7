"""Tests of HOA reading and writing (automata/hoa.py) and guard printing (automata/guards.py)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.hoa import read_hoa, read_hoa_many, write_hoa, write_hoa_many
from ltlsynth.automata.language import accepts, is_empty, isomorphic
from ltlsynth.errors import FormulaError, LtlsynthError, ParseError
from ltlsynth.ltl.formula import FALSE, TRUE, And, Ap, Equiv, F, Implies, Not, Or, X, Xor
from ltlsynth.ltl.formula import G as Glob
from ltlsynth.ltl.semantics import holds

DATA = Path(__file__).parent / "data" / "hoa"
a, b = Ap("a"), Ap("b")


def lassos(aps, max_prefix=2, max_loop=3):
    letters = [frozenset(c) for r in range(len(aps) + 1) for c in itertools.combinations(aps, r)]
    for lu in range(max_prefix + 1):
        for u in itertools.product(letters, repeat=lu):
            for lv in range(1, max_loop + 1):
                for v in itertools.product(letters, repeat=lv):
                    yield u, v


def same_language(aut, formula, aps):
    for u, v in lassos(aps):
        assert accepts(aut, u, v) == holds(formula, u, v), (u, v)


# ----------------------------------------------------------------- fixtures
@pytest.mark.parametrize(
    ("fixture", "formula", "aps"),
    [
        ("tgba_gfa_gfb.hoa", And(Glob(F(a)), Glob(F(b))), ("a", "b")),
        ("ldba_fga_named.hoa", F(Glob(a)), ("a",)),
        ("nba_state_based.hoa", Or(F(b), Glob(F(a))), ("a", "b")),
        ("safety_all.hoa", Glob(Or(a, X(b))), ("a", "b")),
        ("empty_none.hoa", FALSE, ("p",)),
        ("state_labels.hoa", Glob(F(a)), ("a",)),
    ],
)
def test_fixtures_have_the_expected_language(fixture, formula, aps):
    aut = read_hoa((DATA / fixture).read_text(), source=fixture)
    assert aut.aps == aps
    same_language(aut, formula, aps)
    again = read_hoa(write_hoa(aut))
    assert isomorphic(aut, again)
    same_language(again, formula, aps)


def test_fixture_details():
    tgba = read_hoa((DATA / "tgba_gfa_gfb.hoa").read_text())
    assert tgba.num_sets == 2 and tgba.name == "G F a & G F b" and tgba.is_deterministic()
    ldba = read_hoa((DATA / "ldba_fga_named.hoa").read_text())
    assert ldba.state_names == ("waiting", "stable") and not ldba.state_based
    nba = read_hoa((DATA / "nba_state_based.hoa").read_text())
    assert nba.initial == (0, 2) and nba.state_based and nba.num_states == 4
    assert {e.marks for e in nba.out[1]} == {frozenset({0})}
    safety = read_hoa((DATA / "safety_all.hoa").read_text())
    assert safety.num_sets == 0
    assert is_empty(read_hoa((DATA / "empty_none.hoa").read_text()))


def test_stream_with_abort():
    auts = read_hoa_many((DATA / "stream.hoa").read_text())
    assert [x.num_aps for x in auts] == [1, 2]
    same_language(auts[1], Glob(F(Or(a, b))), ("a", "b"))
    with pytest.raises(ParseError, match="expected one automaton, found 2"):
        read_hoa((DATA / "stream.hoa").read_text())


@pytest.mark.parametrize(
    ("fixture", "message", "line"),
    [
        ("rabin_refused.hoa", "unsupported acceptance condition near 'Fin'", 6),
        ("implicit_refused.hoa", "implicit labels", 10),
    ],
)
def test_refused_fixtures(fixture, message, line):
    with pytest.raises(ParseError, match=message) as info:
        read_hoa((DATA / fixture).read_text(), source=fixture)
    assert info.value.line == line and info.value.column is not None
    assert info.value.source == fixture
    assert str(info.value).startswith(f"{fixture}:{line}:")


HEAD = 'HOA: v1\nStates: 2\nStart: 0\nAP: 2 "a" "b"\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (HEAD + "Acceptance: 1 Inf(0) | Inf(1)\n--BODY--\n--END--", "near '|'"),
        (HEAD + "Acceptance: 2 Inf(!0)\n--BODY--\n--END--", "Inf"),
        (
            HEAD + "acc-name: parity min even 2\nAcceptance: 2 Inf(0) | Fin(1)\n--BODY--\n--END--",
            "near '|'",
        ),
        ("HOA: v1\nStart: 0&1\nAcceptance: 0 t\n--BODY--\n--END--", "universal"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[0] 0&1\n--END--", "universal branching"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[2] 0\n--END--", "AP index 2"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[0 &] 0\n--END--", "incomplete label"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[(0] 0\n--END--", r"missing '\)'"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[@x] 0\n--END--", "undefined alias"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[0] 5\n--END--", "out of range"),
        (HEAD + "Acceptance: 1 Inf(0)\n--BODY--\nState: 0\n[0] 0 {3}\n--END--", "set 3 out"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[0] 0\n", "end of input"),
        (HEAD + "Acceptance: 0 t\nFoo: 1\n--BODY--\n--END--", "unsupported header 'Foo:'"),
        (HEAD + "--BODY--\n--END--", "missing 'Acceptance:'"),
        ("HOA: v2\n", "version"),
        (HEAD + "Acceptance: 0 t /* open\n--BODY--", "unterminated comment"),
        (HEAD + "Acceptance: 0 t\n--BODY--\nState: 0\n[0] 0 ~\n--END--", "unexpected character"),
        ('HOA: v1\nAP: 2 "a"\nAcceptance: 0 t\n--BODY--\n--END--', "announces 2"),
    ],
)
def test_bad_hoa_is_refused_with_a_location(text, message):
    with pytest.raises(ParseError, match=message) as info:
        read_hoa(text)
    assert info.value.line is not None and info.value.column is not None
    assert info.value.caret()


def test_spot_and_owl_spellings():
    text = (
        'HOA: v1\nname: "x"\nStates: 2\nStart: 0\nAP: 1 "p"\nacc-name: generalized-Buchi 2\n'
        "Acceptance: 2 (Inf(0)) & (Inf(1))\nproperties: trans-labels explicit-labels\n"
        "properties: trans-acc\nspot.highlight.edges: 1 2\ncontrollable-AP: 0\n--BODY--\n"
        "State: 0\n[0] 1 {0}\n[!0] 0\nState: 1\n[t] 0 {1}\n--END--\n"
    )
    aut = read_hoa(text)
    assert aut.num_sets == 2 and aut.name == "x"
    assert accepts(aut, [], [{"p"}, set()]) and not accepts(aut, [], [set()])


def test_unused_acceptance_sets_are_dropped():
    text = HEAD + "Acceptance: 3 Inf(2)\n--BODY--\nState: 0\n[0] 0 {0 2}\n[!0] 1 {1}\n--END--"
    aut = read_hoa(text)
    assert aut.num_sets == 1 and aut.edges[0].marks == frozenset({0})
    assert aut.edges[1].marks == frozenset()


# ----------------------------------------------------------------- writer
def test_writer_headers():
    aps = ("a", "b")
    aut = Automaton(
        aps,
        3,
        (0, 1),
        (
            Edge(0, G.literal(0, 2), 1, frozenset({0, 1})),
            Edge(1, G.full(2), 1),
            Edge(2, 0b0101, 2, frozenset({1})),
        ),
        num_sets=2,
        jumps=((0, 2),),
        accepting_part=frozenset({2}),
        name='with "quotes"',
    )
    text = write_hoa(aut)
    lines = text.splitlines()
    assert lines[0] == "HOA: v1"
    assert 'name: "with \\"quotes\\""' in lines
    assert "Start: 0" in lines and "Start: 1" in lines
    assert 'AP: 2 "a" "b"' in lines
    assert "acc-name: generalized-Buchi 2" in lines
    assert "Acceptance: 2 Inf(0)&Inf(1)" in lines
    assert "ltlsynth-jumps: 0 2" in lines and "ltlsynth-accepting-part: 2" in lines
    props = next(x for x in lines if x.startswith("properties:")).split()[1:]
    assert "trans-acc" in props and "deterministic" not in props and "complete" not in props
    assert "[0] 1 {0 1}" in lines
    assert "[!0] 2 {1}" in lines  # the copy of state 2's edge for the jump 0 => 2
    assert text.endswith("--END--\n")
    # a plain HOA reader (one that ignores the lower-case headers) sees the same language
    plain = read_hoa("\n".join(x for x in lines if not x.startswith("ltlsynth-")))
    assert not plain.jumps
    for u, v in lassos(aps, 1, 2):
        assert accepts(plain, u, v) == accepts(aut, u, v)
    back = read_hoa(text)
    assert isomorphic(aut, back) and back.name == aut.name


def test_writer_state_based_and_properties():
    aut = Automaton(
        ("a",),
        2,
        (0,),
        (
            Edge(0, G.literal(0, 1), 1, frozenset({0})),
            Edge(0, G.literal(0, 1, False), 0, frozenset({0})),
            Edge(1, G.full(1), 0),
        ),
        state_based=True,
    )
    text = write_hoa(aut, name="sb")
    assert "State: 0 {0}" in text and "properties: trans-labels explicit-labels state-acc" in text
    assert "deterministic complete" in text and 'name: "sb"' in text
    back = read_hoa(text)
    assert back.state_based and isomorphic(aut, back)
    assert "acc-name: all\nAcceptance: 0 t" in write_hoa(aut.with_(num_sets=0, edges=()))
    assert "acc-name: Buchi\nAcceptance: 1 Inf(0)" in text


def test_write_many_round_trip():
    auts = [
        Automaton(("a",), 1, (0,), (Edge(0, 1, 0),)),
        Automaton(("x", "y"), 0, (), (), num_sets=0),
    ]
    back = read_hoa_many(write_hoa_many(auts))
    assert len(back) == 2 and all(isomorphic(x, y) for x, y in zip(auts, back, strict=True))


@st.composite
def automata(draw, max_states=5):
    """Random automata; jumps (when any) are acyclic, from lower to higher states."""
    k = draw(st.integers(0, 3))
    aps = tuple(draw(st.permutations(["p", "q r", 'we"ird', "s"]))[:k])
    n = draw(st.integers(0, max_states))
    sets = draw(st.integers(0, 3))
    if n == 0:
        return Automaton(aps, 0, (), (), sets)
    edges = draw(
        st.lists(
            st.builds(
                Edge,
                st.integers(0, n - 1),
                st.integers(0, G.full(k)),
                st.integers(0, n - 1),
                st.frozensets(st.integers(0, sets - 1)) if sets else st.just(frozenset()),
            ),
            max_size=3 * n,
        )
    )
    jumps = [
        (s, d)
        for s, d in draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1))))
        if s < d
    ]
    init = draw(st.lists(st.integers(0, n - 1), max_size=2, unique=True))
    part = draw(st.none() | st.frozensets(st.integers(0, n - 1)))
    names = draw(st.none() | st.just(tuple(f"s{i}" for i in range(n))))
    return Automaton(
        aps,
        n,
        tuple(init),
        tuple(edges),
        sets,
        tuple(jumps),
        part,
        draw(st.booleans()),
        names,
        draw(st.sampled_from(["", "aut", "x y"])),
    )


@given(automata())
def test_round_trip_is_isomorphic(aut):
    text = write_hoa(aut)
    back = read_hoa(text)
    assert isomorphic(aut, back)
    assert back.accepting_part == aut.accepting_part
    assert set(back.jumps) == set(aut.jumps)
    assert back.state_names == aut.state_names and back.name == aut.name
    assert back.aps == aut.aps
    uniform = all(len({e.marks for e in aut.out[q]}) <= 1 for q in range(aut.num_states))
    if not aut.jumps and uniform:
        assert back.state_based == aut.state_based
    assert write_hoa(back) == text


@settings(max_examples=40)
@given(automata(max_states=4))
def test_plain_readers_see_the_same_language(aut):
    text = write_hoa(aut)
    plain = read_hoa("\n".join(x for x in text.splitlines() if not x.startswith("ltlsynth-")))
    assert not plain.jumps and plain.accepting_part is None
    for u, v in itertools.islice(lassos(aut.aps[:2], 1, 2), 60):
        assert accepts(plain, u, v) == accepts(aut, u, v)


# ----------------------------------------------------------------- guards
@given(st.integers(0, 5).flatmap(lambda k: st.tuples(st.just(k), st.integers(0, G.full(k)))))
def test_cubes_cover_exactly(kg):
    k, g = kg
    cs = G.cubes(g, k)
    cover = 0
    for c in cs:
        cover |= G.cube_guard(c, k)
        assert all(i < k for i, _ in c)
    assert cover == g
    aps = tuple("abcde"[:k])
    assert G.guard_from_formula(G.guard_to_formula(g, aps), aps) == g
    # a cube never contains a redundant literal pair, and no cube is contained in another
    guards = [G.cube_guard(c, k) for c in cs]
    for i, x in enumerate(guards):
        assert all(i == j or x | y != y for j, y in enumerate(guards))


def test_cubes_are_short_and_deterministic():
    aps = ("a", "b", "c")
    ga, gb, gc = (G.literal(i, 3) for i in range(3))
    g = (ga & gb) | gc
    assert G.guard_to_str(g, aps, "spot") == "c | a & b"
    assert G.guard_to_str(g, aps, "hoa") == "2 | 0&1"
    assert G.guard_to_str(g, aps, "dot") == "c | a&b"
    full = G.full(3)
    assert G.guard_to_str(full, aps, "hoa") == "t" and G.guard_to_str(0, aps, "hoa") == "f"
    assert G.guard_to_str(full, aps) == "true" and G.guard_to_str(0, aps) == "false"
    assert G.guard_to_str(full & ~ga, aps, "spot") == "!a"
    assert G.guard_to_formula(full, aps) == TRUE and G.guard_to_formula(0, aps) == FALSE
    assert G.guard_to_str(G.literal(0, 1), ("X y",)) == '"X y"'
    xor = ga ^ gb
    assert G.guard_to_str(xor, aps, "hoa") in ("0&!1 | !0&1", "!0&1 | 0&!1")


def test_many_aps_use_the_cheap_cover():
    k = 12
    g = G.literal(0, k) & G.literal(11, k) | G.literal(5, k, False)
    assert G.cubes(g, k) == (((5, False),), ((0, True), (11, True)))


def test_guard_from_formula():
    aps = ("a", "b")
    ga, gb = G.literal(0, 2), G.literal(1, 2)
    full = G.full(2)
    assert G.guard_from_formula(Implies(a, b), aps) == (full & ~ga) | gb
    assert G.guard_from_formula(Equiv(a, b), aps) == full & ~(ga ^ gb)
    assert G.guard_from_formula(Xor(a, Not(b)), aps) == full & ~(ga ^ gb)
    assert G.guard_from_formula(TRUE, aps) == full
    with pytest.raises(FormulaError, match="not propositional"):
        G.guard_from_formula(F(a), aps)
    with pytest.raises(FormulaError, match="'c'"):
        G.guard_from_formula(Ap("c"), aps)
    with pytest.raises(FormulaError, match="syntax"):
        G.guard_to_str(1, ("a",), "latex")


def test_lift():
    g = G.literal(0, 1)
    assert G.lift(g, ("a",), ("a", "b")) == G.literal(0, 2)
    assert G.lift(g, ("a",), ("b", "a")) == G.literal(1, 2)
    with pytest.raises(FormulaError):
        G.lift(g, ("a",), ("b",))


FIXTURE_TEXTS = sorted(p.read_text() for p in DATA.glob("*.hoa"))


@settings(max_examples=200)
@given(
    st.sampled_from(FIXTURE_TEXTS),
    st.lists(
        st.tuples(
            st.integers(0, 2000), st.integers(0, 3), st.sampled_from(list('0 1[]{}&|!"@/*tf\n:-'))
        ),
        max_size=4,
    ),
)
def test_damaged_hoa_never_crashes(text, edits):
    for pos, cut, ch in edits:
        pos %= len(text) + 1
        text = text[:pos] + ch + text[pos + cut :]
    try:
        read_hoa_many(text, source="fuzz")
    except ParseError as exc:
        assert exc.line is not None and exc.source == "fuzz"
    except LtlsynthError:
        pass
