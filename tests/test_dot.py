"""Tests of the Graphviz export (automata/dot.py)."""

from __future__ import annotations

import shutil

import graphviz
import pytest

from ltlsynth.automata import guards as G
from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.automata.dot import merged_edges, render, to_dot
from ltlsynth.errors import LtlsynthError, ToolError


def ldba() -> Automaton:
    aps = ("a", "b")
    a, b = G.literal(0, 2), G.literal(1, 2)
    return Automaton(
        aps,
        3,
        (0,),
        (
            Edge(0, G.full(2), 0),
            Edge(1, a & b, 1, frozenset({0, 1})),
            Edge(1, a & ~b & G.full(2), 2, frozenset({0})),
            Edge(2, a, 1),
        ),
        num_sets=2,
        jumps=((0, 1),),
        accepting_part=frozenset({1, 2}),
        state_names=("start", "x<y", "z"),
        name="demo",
    )


def test_dot_contents():
    text = to_dot(ldba())
    assert text.startswith("digraph demo {") or text.startswith('digraph "demo"')
    assert "subgraph cluster_initial" in text and "subgraph cluster_accepting" in text
    # the boxes carry no titles (edge labels ran over them); the graph title explains them
    assert 'label="initial part"' not in text and 'label="accepting part"' not in text
    assert "dashed box: initial part; shaded box: accepting part" in text
    assert "__init0 -> 0" in text and "shape=point" in text
    assert '0 -> 1 [label="ε" style=dashed]' in text
    assert "a&amp;b {" in text and "<b>0</b>" in text and "<b>1</b>" in text
    assert "a&amp;!b {" in text
    assert "0 -> 0 [label=<t>]" in text
    assert "x&lt;y" in text  # state names are escaped
    # the initial part holds exactly state 0, the accepting part 1 and 2
    init_block = text.split("subgraph cluster_initial")[1].split("}")[0]
    acc_block = text.split("subgraph cluster_accepting")[1].split("}")[0]
    assert "0 [label=<start>]" in init_block and "1 [" not in init_block
    assert "1 [label=<x&lt;y>]" in acc_block and "2 [label=<z>]" in acc_block


def test_dot_without_partition_and_several_initial_states():
    aut = ldba().with_(accepting_part=None, initial=(0, 2), state_names=None, name="")
    text = to_dot(aut)
    assert "cluster" not in text
    assert "__init0 -> 0" in text and "__init1 -> 2" in text
    assert "0 [label=<0>]" in text


def test_state_based_marks_are_double_circles():
    a = G.literal(0, 1)
    aut = Automaton(
        ("a",),
        2,
        (0,),
        (Edge(0, a, 1), Edge(1, G.full(1), 0, frozenset({0}))),
        state_based=True,
    )
    text = to_dot(aut)
    assert "1 [label=<1> shape=doublecircle]" in text
    assert "0 [label=<0>]" in text
    assert "{" not in text.split("1 -> 0")[1].split("\n")[0]  # no mark on the edge itself
    two = aut.with_(num_sets=2, edges=(Edge(0, a, 1), Edge(1, G.full(1), 0, frozenset({0, 1}))))
    assert "<b>1</b>" in to_dot(two).split("1 [label=")[1].split("\n")[0]


def test_dot_parses_with_graphviz():
    if shutil.which("dot") is None:
        pytest.skip("graphviz's dot is not installed")
    out = graphviz.Source(to_dot(ldba())).pipe(format="plain").decode()
    assert out.startswith("graph") and "node 0" in out


@pytest.mark.parametrize("fmt", ["svg", "png"])
def test_render(tmp_path, fmt):
    if shutil.which("dot") is None:
        pytest.skip("graphviz's dot is not installed")
    target = tmp_path / f"a.{fmt}"
    assert render(ldba(), target, fmt) == target
    data = target.read_bytes()
    assert data.startswith(b"\x89PNG") if fmt == "png" else b"<svg" in data
    assert [p.name for p in tmp_path.iterdir()] == [target.name]  # no temp file left


def test_render_errors(tmp_path, monkeypatch):
    with pytest.raises(ToolError, match="format"):
        render(ldba(), tmp_path / "a.pdf", "pdf")
    with pytest.raises(LtlsynthError, match="cannot write"):
        render(ldba(), tmp_path / "missing" / "a.svg")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ToolError, match="'dot' program was not found"):
        render(ldba(), tmp_path / "a.svg")
    assert not list(tmp_path.iterdir())


def _edges(text: str) -> list[str]:
    return [x.strip() for x in text.splitlines() if " -> " in x and "__init" not in x]


def test_edges_with_the_same_source_destination_and_marks_are_one_edge():
    # Broken when each guard of a split transition was drawn as its own parallel edge.
    aps = ("a", "b")
    a, b = G.literal(0, 2), G.literal(1, 2)
    aut = Automaton(
        aps,
        2,
        (0,),
        (
            Edge(0, a & b, 1),
            Edge(0, a & ~b, 1),
            Edge(0, ~a & b, 1, frozenset({0})),
            Edge(1, G.full(2), 1, frozenset({0})),
        ),
        num_sets=1,
    )
    edges = [e for e in _edges(to_dot(aut)) if e.startswith("0 -> 1")]
    assert len(edges) == 2  # one per marks: {} and {0}
    (plain,) = [e for e in edges if "<b>0</b>" not in e]
    assert "label=<a>" in plain  # a&b | a&!b is printed as the short DNF "a"
    assert set(merged_edges(aut)) == {
        (0, 1, frozenset()),
        (0, 1, frozenset({0})),
        (1, 1, frozenset({0})),
    }


def test_a_states_self_loops_are_one_loop_with_a_line_per_marks():
    # Broken when G F a -> G F b's state 1 had two loops drawn on top of each other.
    from ltlsynth.automata.translate import translate

    aut = translate("G F a -> G F b")
    text = to_dot(aut, formula="G F a -> G F b", translated=aut.name)
    for q in range(aut.num_states):
        loops = [e for e in _edges(text) if e.startswith(f"{q} -> {q} ")]
        marks = {m for (s, d, m) in merged_edges(aut) if s == d == q}
        assert len(loops) == (1 if marks else 0)
        if loops:
            assert loops[0].count("<br/>") == len(marks) - 1
    assert any(e.count("<br/>") == 1 for e in _edges(text))  # state 1: "b {0}" and "!b"


def test_title_is_the_users_formula_with_the_translated_one_below():
    text = to_dot(ldba(), formula="G (a -> b)", translated="G (!a | b)")
    title = next(x for x in text.splitlines() if x.strip().startswith("label=<"))
    assert title.index("G (a -&gt; b)") < title.index("simplified: G (!a | b)")
    same = to_dot(ldba(), formula="G a", translated="G a")
    assert "simplified" not in same
    assert "demo" in to_dot(ldba())  # without a formula, the automaton's name


def test_the_legend_names_only_what_the_picture_has():
    """Would catch a title describing a dashed initial box or ε-jumps on an automaton that
    has neither (a deterministic automaton whose states are all in the accepting part)."""
    full = to_dot(ldba())
    assert "dashed box: initial part; shaded box: accepting part; ε: jumps" in full
    no_jumps = to_dot(ldba().with_(jumps=()))
    assert "dashed box: initial part; shaded box: accepting part<" in no_jumps.replace("\n", "")
    assert "ε: jumps" not in no_jumps
    det = ldba().with_(jumps=(), accepting_part=frozenset({0, 1, 2}))
    text = to_dot(det)
    assert "shaded box: accepting part" in text and "dashed box" not in text
