"""Tests of the crosscheck engine."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth import crosscheck as cc
from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.compare import find_counterexample
from ltlsynth.automata.language import accepts, is_empty, product
from ltlsynth.crosscheck.statespace import _lasso_from
from ltlsynth.errors import ParseError, ToolError
from ltlsynth.ltl.formula import Formula, Not
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import automata, formulas, lasso_words, ldbas

needs_spin = pytest.mark.skipif(shutil.which("spin") is None, reason="spin is not installed")
needs_lbt = pytest.mark.skipif(shutil.which("lbt") is None, reason="lbt is not installed")


def spin_automaton(f: Formula) -> Automaton:
    from ltlsynth.automata.neverclaim import read_never_claim
    from ltlsynth.ltl.printer import to_spin

    out = subprocess.run(["spin", "-f", to_spin(f)], capture_output=True, text=True, check=True)
    return read_never_claim(out.stdout)


def corruptions(a: Automaton):  # type: ignore[no-untyped-def]
    """Every single-edge drop and every single-edge mark move (add or remove set 0)."""
    for i in range(len(a.edges)):
        yield f"drop edge {i}", a.with_(edges=a.edges[:i] + a.edges[i + 1 :])
    for i, e in enumerate(a.edges):
        marks = frozenset() if e.marks else frozenset({0})
        moved = Edge(e.src, e.guard, e.dst, marks)
        yield f"move mark on edge {i}", a.with_(edges=(*a.edges[:i], moved, *a.edges[i + 1 :]))


PLANT_FORMULAS = [
    "a U b",
    "G(a -> F b)",
    "GFa & GFb",
    "FGa",
    "a W b",
    "G(a | Fb)",
    "(a U b) | Gc",
    "G(!a | (b U c))",
    "FGa | GFb",
]


# ------------------------------------------------------------------ planted bugs
@needs_spin
@pytest.mark.parametrize("text", PLANT_FORMULAS)
def test_planted_bug_in_negative_automaton_is_always_caught(text: str) -> None:
    f = parse(text)
    good_n = spin_automaton(Not(f))
    caught = 0
    for what, bad in corruptions(good_n):
        if find_counterexample(good_n, bad) is None:
            continue  # the corruption did not change the language: nothing to catch

        def corrupt(g: Formula, bad: Automaton = bad) -> Automaton:
            return bad if g == Not(f) else spin_automaton(g)

        res = cc.crosscheck([f], [cc.Tool.parse("spin"), cc.Tool.from_function("bad", corrupt)])
        assert not res.ok, f"{what} of N for {text} went unnoticed"
        witnessed = [x for x in res.failures if x.word is not None and "bad" in x.tools]
        assert witnessed, what
        # the reported word really separates the corrupted automaton from the formula
        x = witnessed[0]
        assert x.word is not None
        truth = holds(f, *x.word)
        assert accepts(bad, *x.word) == truth or accepts(bad, *x.word) != (not truth)
        caught += 1
    assert caught > 0


WRAPPER = """
import subprocess, sys
formula = sys.argv[1]
out = subprocess.run(["spin", "-f", formula], capture_output=True, text=True).stdout
if formula.startswith("!"):
    # the planted bug: the negation's claim loses the acceptance of its states
    out = out.replace("accept_", "plain_")
sys.stdout.write(out)
"""


@needs_spin
def test_planted_bug_in_an_external_wrapper_is_caught(tmp_path: Path) -> None:
    script = tmp_path / "badspin.py"
    script.write_text(textwrap.dedent(WRAPPER))
    bad = cc.Tool.parse(f"bad={sys.executable} {script} %s")
    res = cc.crosscheck([parse("G(a -> F b)")], [cc.Tool.parse("spin"), bad])
    assert not res.ok
    assert all("bad" in x.tools for x in res.failures)
    assert any(x.word is not None for x in res.failures)


# ------------------------------------------------------------------ agreement
@needs_spin
@needs_lbt
def test_spin_lbt_and_ltlsynth_agree() -> None:
    fs = [parse(t) for t in ["a U b", "G(a -> F b)", "FGa | GFb", "a W b", "true", "!a R b"]]
    tools = [cc.Tool.parse("spin"), cc.Tool.parse("lbt"), cc.Tool.parse("ltlsynth:nba")]
    res = cc.crosscheck(fs, tools, lassos=10)
    assert res.ok, [x.describe() for x in res.failures]
    assert len(res.rows) == 2 * len(fs) * len(tools)
    assert all(r.status == "ok" and r.states is not None for r in res.rows)


def test_builtin_tools_agree_with_each_other() -> None:
    tools = [cc.Tool.parse(f"ltlsynth:{k}") for k in ("ldba", "tgba", "nba")]
    res = cc.crosscheck([parse("G(a -> F b) & F c"), parse("X(a U !b)")], tools, lassos=10)
    assert res.ok, [x.describe() for x in res.failures]


# ------------------------------------------------------------------ tool failures
def test_timeouts_crashes_and_garbage_are_per_tool_failures(tmp_path: Path) -> None:
    tools = [
        cc.Tool.parse("slow=sleep 5"),
        cc.Tool.parse("fails=echo oops >&2; exit 3"),
        cc.Tool.parse("garbage=echo hello"),
        cc.Tool.parse("nofile=true %O"),
        cc.Tool.from_function("raises", lambda f: 1 / 0),  # type: ignore[arg-type,return-value]
        cc.Tool.parse("ltlsynth:tgba"),
    ]
    res = cc.crosscheck([parse("F a")], tools, timeout=0.5, lassos=3)
    status = {(r.tool, r.polarity): r.status for r in res.rows}
    assert status[("slow", "P")] == "timeout"
    assert status[("fails", "P")] == "exit"
    assert status[("garbage", "P")] == "unreadable"
    assert status[("nofile", "P")] == "unreadable"
    assert status[("raises", "P")] == "crash"
    assert status[("ltlsynth:tgba", "P")] == "ok"
    rows = {(r.tool, r.polarity): r for r in res.rows}
    assert rows[("fails", "P")].exit_code == 3 and "oops" in rows[("fails", "P")].message
    assert {x.check for x in res.failures} == {"tool"}
    assert not any("ltlsynth:tgba" in x.tools for x in res.failures)
    # As in ltlcross, a timeout alone is reported but is no failure unless asked for.
    assert not any("slow" in x.tools for x in res.failures)


def test_timeouts_fail_only_when_asked() -> None:
    tools = [cc.Tool.parse("slow=sleep 5"), cc.Tool.parse("ltlsynth:tgba")]
    quiet = cc.crosscheck([parse("F a")], tools, timeout=0.3, lassos=2)
    assert quiet.ok
    assert "timed out" in cc.summary_table(quiet)
    strict = cc.crosscheck([parse("F a")], tools, timeout=0.3, lassos=2, fail_on_timeout=True)
    assert not strict.ok and all(x.tools == ("slow",) for x in strict.failures)


# ------------------------------------------------------------------ commands
def test_tool_parse_forms() -> None:
    assert cc.Tool.parse("x=spin -f %s").name == "x"
    t = cc.Tool.parse("{my tool} lbt < %L > %O")
    assert (t.name, t.command) == ("my tool", "lbt < %L > %O")
    assert cc.Tool.parse("spin").command == "spin -f %[WM]s >%O"
    assert cc.Tool.parse("/usr/bin/lbt").command == "/usr/bin/lbt <%[WM]L >%O"
    b = cc.Tool.parse("ltlsynth:ldba")
    assert b.function is not None and b.name == "ltlsynth:ldba"
    assert cc.Tool.parse("mine=ltlsynth:nba").name == "mine"
    with pytest.raises(ToolError):
        cc.Tool.parse("ltlsynth:dra")
    with pytest.raises(ToolError):
        cc.Tool.parse("  ")


def test_expand_command(tmp_path: Path) -> None:
    f = parse("a W (b & c)")
    cmd, out, back = cc.expand_command("t %f %s %l %% %O", f, str(tmp_path))
    assert out is not None and out.startswith(str(tmp_path))
    assert "%" in cmd and "W" in cmd.split("'")[1]
    assert "[]" in cmd or "V" in cmd  # spin has no W
    assert back == {"p0": "a", "p1": "b", "p2": "c"}
    assert '"' not in cmd  # relabelled atoms need no quotes in LBT syntax
    cmd2, out2, _ = cc.expand_command("lbt < %[WM]L", f, str(tmp_path))
    assert out2 is None
    path = cmd2.split("< ")[1].strip("'")
    text = Path(path).read_text()
    assert "W" not in text and "p0" in text


@settings(max_examples=60)
@given(
    formulas(("a", "b"), 3),
    st.sampled_from(["WM", "R", "ei^", "FG", "WMReiFG^"]),
    lasso_words(("a", "b")),
)
def test_remove_operators_preserves_meaning(f, ops, w) -> None:  # type: ignore[no-untyped-def]
    g = cc.remove_operators(f, ops)
    assert holds(g, *w) == holds(f, *w)
    kinds = {n.kind for n in g.subformulas()}
    names = {"W": "W", "M": "M", "R": "R", "e": "<->", "i": "->", "^": "xor", "F": "F", "G": "G"}
    assert not kinds & {names[o] for o in ops}


def test_read_automaton_recognises_formats() -> None:
    from ltlsynth.automata.hoa import write_hoa

    a = Automaton(("a",), 1, (0,), (Edge(0, G.full(1), 0, frozenset({0})),))
    assert cc.read_automaton(write_hoa(a)).num_states == 1
    assert cc.read_automaton("never { accept_init: skip }").num_states == 1
    assert cc.read_automaton("1 0\n0 1 -1\n0 t\n-1\n").num_sets == 0
    with pytest.raises(ParseError, match="not an automaton"):
        cc.read_automaton("hello")


# ------------------------------------------------------------------ graph algorithms
@settings(max_examples=80)
@given(st.one_of(automata(max_states=3, acceptance="generalised"), ldbas(max_states=3)))
def test_shortest_accepting_lasso_is_accepted_and_short(a: Automaton) -> None:
    w = cc.shortest_accepting_lasso(a)
    assert (w is None) == is_empty(a)
    if w is None:
        return
    assert accepts(a, *w)
    assert cc.canonical_lasso(w) == w
    # a shortest path, then a shortest loop through all sets of one SCC
    n = a.num_states
    assert len(w[0]) <= n and len(w[1]) <= n * (a.num_sets + 1)


@given(lasso_words(("a",), 4, 4))
def test_canonical_lasso_spells_the_same_word(w) -> None:  # type: ignore[no-untyped-def]
    c = cc.canonical_lasso((tuple(w[0]), tuple(w[1])))
    assert len(c[0]) + len(c[1]) <= len(w[0]) + len(w[1])
    unrolled = lambda x, k: (list(x[0]) + list(x[1]) * k)[:12]  # noqa: E731
    assert unrolled(c, 12) == unrolled(w, 12)


@settings(max_examples=60)
@given(automata(max_states=3), st.integers(0, 2**32 - 1))
def test_accepting_states_match_per_state_emptiness(a: Automaton, seed: int) -> None:
    space = cc.random_state_space(("a", "b"), 5, 0.3, np.random.default_rng(seed))
    got = cc.accepting_states(a, space)
    for s in range(space.num_states):
        edges = tuple(
            Edge(t, 1 << space.labels[t], u) for t in range(space.num_states) for u in space.succ[t]
        )
        ss = Automaton(space.aps, space.num_states, (s,), edges, num_sets=0)
        assert (s in got) == (not is_empty(product(ss, a)))
        if s in got:
            w = _lasso_from(a, space, s)
            assert w is not None and accepts(a, *w)


def test_random_state_space_has_no_deadlock_and_is_seeded() -> None:
    s1 = cc.random_state_space(("a", "b"), 30, 0.05, np.random.default_rng(3))
    s2 = cc.random_state_space(("a", "b"), 30, 0.05, np.random.default_rng(3))
    assert s1 == s2
    assert all(s1.succ[s] for s in range(30))
    assert all(0 <= v < 4 for v in s1.labels)


# ------------------------------------------------------------------ grind
def test_mutations_are_smaller_or_simpler() -> None:
    f = parse("G(a -> F(b & c))")
    ms = cc.mutations(f)
    assert f not in ms and len(ms) == len(set(ms))
    assert ms == sorted(ms, key=lambda g: (g.size(), len(g.aps()), str(g)))
    assert parse("a") in ms and parse("G(a -> F b)") in ms


def test_grind_finds_a_smallest_failing_formula() -> None:
    def bogus(g: Formula) -> bool:  # "the translator is wrong on every U with b on its right"
        return any(n.kind == "U" and "b" in n.right.aps() for n in g.subformulas())

    small = cc.grind(parse("G((c | a) -> (c U (a & b)))"), bogus)
    assert bogus(small)
    assert small.size() == 3, str(small)
    assert all(not bogus(m) for m in cc.mutations(small) if m.size() < small.size())


def test_crosscheck_with_grind_reports_the_shrunk_formula() -> None:
    def buggy(g: Formula) -> Automaton:
        from ltlsynth.automata.translate import translate

        a = translate(g, kind="tgba")
        if any(n.kind == "U" for n in g.subformulas()):  # drop all marks: accepts nothing
            a = a.with_(edges=tuple(Edge(e.src, e.guard, e.dst) for e in a.edges))
        return a

    res = cc.crosscheck(
        [parse("G(c -> (b U a))")],
        [cc.Tool.parse("ltlsynth:tgba"), cc.Tool.from_function("buggy", buggy)],
        lassos=5,
        do_grind=True,
    )
    assert not res.ok
    ((orig, small),) = res.ground
    assert orig == str(parse("G(c -> (b U a))"))
    assert parse(small).size() <= 3, small


# ------------------------------------------------------------------ output
def test_csv_json_and_summary(tmp_path: Path) -> None:
    res = cc.crosscheck([parse("F a")], [cc.Tool.parse("ltlsynth:nba")], lassos=3)
    cc.write_csv(res, str(tmp_path / "r.csv"))
    cc.write_json(res, str(tmp_path / "r.json"))
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[0].startswith("formula,polarity,tool,status")
    assert len(lines) == 3
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["ok"] is True and len(doc["rows"]) == 2
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    table = cc.summary_table(res)
    assert "ltlsynth:nba" in table and "No problem detected." in table


def test_format_word() -> None:
    w = ((frozenset({"a"}),), (frozenset(), frozenset({"a", "b"})))
    assert cc.format_word(w, ("a", "b")) == "a & !b; cycle{!a & !b; a & b}"
    assert cc.format_word(((), (frozenset(),)), ()) == "cycle{1}"


def test_duplicate_tool_names_are_refused() -> None:
    with pytest.raises(ToolError):
        cc.crosscheck([parse("a")], [cc.Tool.parse("spin"), cc.Tool.parse("spin")])
