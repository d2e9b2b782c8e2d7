"""Tests of ``ltlsynth autfilt`` (cli/autfilt_cmd.py) and the HOA hint of ``translate -F``."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from ltlsynth.automata.compare import check_language
from ltlsynth.automata.hoa import read_hoa_many, write_hoa, write_hoa_many
from ltlsynth.automata.language import accepts, is_empty
from ltlsynth.automata.translate import translate
from ltlsynth.cli import main
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds

FORMULAS = ["G F a", "F a & G b", "a & !a", "F G a", "G (a -> F b)"]


def run(*args: str, input: str | bytes | None = None):
    return CliRunner().invoke(main, ["autfilt", *args], input=input)


@pytest.fixture
def stream(tmp_path):
    """A file holding several automata (LDBAs with and without jumps, an empty one)."""
    p = tmp_path / "many.hoa"
    p.write_text(write_hoa_many(translate(f) for f in FORMULAS))
    return p


def test_help_shows_defaults_and_stats_sequences():
    """--help lists every option with its default, and the --stats sequences."""
    res = run("--help")
    assert res.exit_code == 0
    for word in ("--type", "--acc", "--complete", "--is-empty", "--equivalent-to", "--stats"):
        assert word in res.output
    assert "[default: hoa]" in res.output
    assert "%s states" in res.output


def test_reads_a_stream_from_a_file_and_from_stdin(stream):
    """Every automaton of a stream comes out, in order, whether from a file or stdin."""
    res = run(str(stream))
    assert res.exit_code == 0, res.output
    out = read_hoa_many(res.output)
    assert [a.name for a in out] == [translate(f).name for f in FORMULAS]
    res2 = run(input=stream.read_text())
    assert res2.exit_code == 0 and res2.output == res.output
    res3 = run("-", str(stream), input=stream.read_text())
    assert len(read_hoa_many(res3.output)) == 2 * len(FORMULAS)


def test_stats_prints_one_line_per_automaton(stream):
    """--stats expands its sequences from the automaton actually printed."""
    res = run(str(stream), "--stats", "%s,%j,%a,%r,%E,%n")
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert len(lines) == len(FORMULAS)
    for line, f in zip(lines, FORMULAS, strict=True):
        a = translate(f)
        s, j, k, r, e, name = line.split(",", 5)
        assert (int(s), int(j), int(k)) == (a.num_states, len(set(a.jumps)), a.num_sets)
        assert r == "1" and e == str(int(is_empty(a))) and name == a.name


def test_stats_unknown_sequence_is_one_line_error(stream):
    """An unknown %-sequence is a clean error, exit status 2."""
    res = run(str(stream), "--stats", "%q")
    assert res.exit_code == 2
    assert "unknown sequence '%q'" in res.output


def test_is_empty_keeps_only_empty_automata(stream):
    """--is-empty filters; status 1 when nothing is left."""
    res = run(str(stream), "--is-empty", "--stats", "%n")
    assert res.exit_code == 0
    assert res.stdout.splitlines() == ["false"]
    res = run("--is-empty", input=write_hoa(translate("G F a")))
    assert res.exit_code == 1 and res.output == ""


@pytest.mark.parametrize("kind", ["ldba", "tgba", "nba"])
@pytest.mark.parametrize("acc", ["state", "transition"])
def test_conversions_keep_the_language(stream, kind, acc):
    """--type and --acc give the requested shape and keep each automaton's language."""
    res = run(str(stream), "--type", kind, "--acc", acc, "--minimise")
    assert res.exit_code == 0, res.output
    outs = read_hoa_many(res.output)
    assert len(outs) == len(FORMULAS)
    for a, f in zip(outs, FORMULAS, strict=True):
        if kind == "ldba":
            assert a.is_product_ready()
        else:
            assert not a.jumps
        if kind == "nba":
            assert a.num_sets == 1
        if acc == "state":
            assert all(len({e.marks for e in a.out[q]}) <= 1 for q in range(a.num_states))
        res = check_language(a, parse(f))
        assert res.counterexample is None, (f, kind, acc, res.counterexample)


def test_type_ldba_semi_determinises_a_nondeterministic_automaton():
    """A TGBA that is not limit-deterministic becomes a product-ready LDBA of its language."""
    tgba = translate("F G a | G F b", kind="tgba")
    res = run("--type", "ldba", input=write_hoa(tgba))
    assert res.exit_code == 0, res.output
    (a,) = read_hoa_many(res.output)
    assert a.is_product_ready()
    assert check_language(a, parse("F G a | G F b")).counterexample is None


def test_complete_adds_a_sink_without_changing_the_language():
    """--complete makes every state read every letter; the language is the same."""
    a = translate("a U b")
    assert not a.is_complete()
    res = run("--complete", input=write_hoa(a))
    (b,) = read_hoa_many(res.output)
    assert b.is_complete()
    assert check_language(b, parse("a U b")).counterexample is None


def test_equivalent_to_formula_and_file(stream, tmp_path):
    """--equivalent-to takes a formula or a HOA file; non-equivalent automata are dropped."""
    res = run(str(stream), "--equivalent-to", "G F a", "--stats", "%n")
    assert res.exit_code == 0
    assert res.stdout.splitlines() == ["G F a"]
    assert "automaton 2 (F a & G b): not equivalent" in res.stderr
    other = tmp_path / "gfa.hoa"
    other.write_text(write_hoa(translate("G F a", kind="nba", acceptance="state")))
    res = run(str(stream), "--equivalent-to", str(other), "--stats", "%n")
    assert res.stdout.splitlines() == ["G F a"]


def test_included_in_prints_a_counterexample_lasso(stream):
    """An automaton not included in the target is dropped with a lasso that really separates."""
    res = CliRunner().invoke(
        main, ["autfilt", str(stream), "--included-in", "G a | G F a", "--stats", "%n"]
    )
    assert res.exit_code == 0
    kept = res.stdout.splitlines()
    assert "G F a" in kept and "false" in kept and "F a & G b" not in kept
    assert "not included" in res.stderr and "F a & G b" in res.stderr


def test_included_in_counterexample_word_is_a_real_witness():
    """The word printed for 'F a & G b ⊄ G a' is accepted and violates G a."""
    a = translate("F a & G b")
    res = run("--included-in", "G a", input=write_hoa(a))
    assert res.exit_code == 1
    from ltlsynth.automata.compare import check_inclusion

    chk = check_inclusion(a, parse("G a"))
    cex = chk.counterexample
    assert cex is not None and chk.exact
    assert accepts(a, *cex.lasso) and not holds(parse("G a"), *cex.lasso)


@pytest.mark.parametrize("fmt", ["dot", "json"])
def test_text_formats(fmt):
    """DOT and JSON outputs describe the automaton read."""
    a = translate("F G a")
    res = run("--format", fmt, input=write_hoa(a))
    assert res.exit_code == 0, res.output
    if fmt == "dot":
        assert res.output.startswith("digraph")
    else:
        obj = json.loads(res.output)
        assert obj["states"] == a.num_states and obj["jumps"] == [list(j) for j in a.jumps]


@pytest.mark.parametrize("fmt", ["svg", "png"])
def test_pictures_to_stdout_and_to_a_file(fmt, tmp_path):
    """SVG/PNG go to stdout with -o -, to a file with -o FILE, and need one of them."""
    pytest.importorskip("graphviz")
    import shutil

    if shutil.which("dot") is None:
        pytest.skip("graphviz's dot is not installed")
    text = write_hoa(translate("F G a"))
    res = run("--format", fmt, "-o", "-", input=text)
    assert res.exit_code == 0
    magic = b"<?xml" if fmt == "svg" else b"\x89PNG"
    assert res.stdout_bytes.startswith(magic)
    out = tmp_path / f"a.{fmt}"
    res = run("--format", fmt, "-o", str(out), input=text)
    assert res.exit_code == 0 and out.read_bytes().startswith(magic)
    res = run("--format", fmt, input=text)
    assert res.exit_code == 2 and "-o" in res.output


def test_bad_input_is_one_line_and_no_file(tmp_path):
    """A malformed HOA file: one error line naming it, exit 2, no output file."""
    bad = tmp_path / "bad.hoa"
    bad.write_text("HOA: v1\nStates: x\n")
    out = tmp_path / "out.hoa"
    res = run(str(bad), "-o", str(out))
    assert res.exit_code == 2
    assert str(bad) in res.output and "Traceback" not in res.output
    assert not out.exists()
    res = run(str(tmp_path / "missing.hoa"))
    assert res.exit_code == 2 and "cannot read file" in res.output


def test_translate_F_on_a_hoa_file_points_to_autfilt(tmp_path):
    """translate -F on a HOA file says to use autfilt instead of a formula syntax error."""
    p = tmp_path / "a.hoa"
    p.write_text(write_hoa(translate("G F a")))
    res = CliRunner().invoke(main, ["translate", "-F", str(p)])
    assert res.exit_code == 2
    assert "ltlsynth autfilt" in res.output and "SERE" not in res.output
