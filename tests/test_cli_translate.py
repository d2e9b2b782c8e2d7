"""Tests of ``ltlsynth translate`` (cli/translate_cmd.py)."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from ltlsynth.automata.hoa import read_hoa, read_hoa_many
from ltlsynth.automata.language import accepts
from ltlsynth.cli import main
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds


def run(*args: str, input: str | None = None):
    return CliRunner().invoke(main, ["translate", *args], input=input)


def lassos(aps, max_prefix=2, max_loop=2):
    letters = [frozenset(c) for r in range(len(aps) + 1) for c in itertools.combinations(aps, r)]
    for lu in range(max_prefix + 1):
        for u in itertools.product(letters, repeat=lu):
            for lv in range(1, max_loop + 1):
                for v in itertools.product(letters, repeat=lv):
                    yield u, v


@pytest.mark.parametrize("kind", ["ldba", "tgba", "nba"])
@pytest.mark.parametrize("acc", ["transition", "state"])
def test_hoa_output_has_the_formula_language(kind, acc):
    text = "G F a -> F G b"
    res = run(text, "--type", kind, "--acc", acc)
    assert res.exit_code == 0, res.output
    aut = read_hoa(res.output)
    f = parse(text)
    for u, v in lassos(("a", "b")):
        assert accepts(aut, u, v) == holds(f, u, v)
    if kind == "ldba":
        assert aut.is_product_ready()
        assert "ltlsynth-accepting-part:" in res.output
    if acc == "state":
        assert aut.state_based


def test_file_gives_one_stream_in_order(tmp_path):
    src = tmp_path / "f.ltl"
    src.write_text("# a comment\nG F a\n\nF G b   # trailing comment\na U (b & c)\n")
    res = run("-F", str(src))
    assert res.exit_code == 0, res.output
    auts = read_hoa_many(res.output)
    assert [a.aps for a in auts] == [("a",), ("b",), ("a", "b", "c")]
    assert res.output.count("HOA: v1") == 3 and res.output.count("--END--") == 3
    stdin = run("-F", "-", input="G F a\nF G b\n")
    assert stdin.exit_code == 0 and stdin.output.count("--END--") == 2


def test_stats(tmp_path):
    src = tmp_path / "f.ltl"
    src.write_text("G F a\nF G a\n")
    res = run("-F", str(src), "--format", "stats")
    assert res.exit_code == 0, res.output
    header, *rows = res.output.strip().split("\n")
    assert header.split("\t")[:6] == [
        "states",
        "edges",
        "jumps",
        "sets",
        "deterministic",
        "limit_deterministic",
    ]
    assert len(rows) == 2
    gfa, fga = (r.split("\t") for r in rows)
    assert gfa[4] == "yes" and gfa[5] == "yes" and gfa[7] == "G F a"
    assert fga[4] == "no" and fga[5] == "yes" and int(fga[2]) >= 1
    assert float(gfa[6]) >= 0


def test_json(tmp_path):
    res = run("F G a", "--format", "json")
    assert res.exit_code == 0, res.output
    obj = json.loads(res.output)
    assert obj["formula"] == "F G a" and obj["aps"] == ["a"]
    assert obj["states"] == 2 and obj["initial"] == [0]
    assert obj["jumps"] and obj["accepting_part"] is not None
    assert obj["limit_deterministic"] and not obj["deterministic"]
    assert all(set(e) == {"src", "dst", "guard", "marks"} for e in obj["edges"])
    src = tmp_path / "f.ltl"
    src.write_text("G F a\nF G a\n")
    lines = run("-F", str(src), "--format", "json").output.strip().split("\n")
    assert [json.loads(x)["formula"] for x in lines] == ["G F a", "F G a"]


def test_dot_and_pictures(tmp_path):
    res = run("F G a", "--format", "dot")
    assert res.exit_code == 0 and res.output.startswith("digraph")
    assert "cluster_accepting" in res.output
    missing = run("F G a", "--format", "svg")
    assert missing.exit_code == 2 and "-o" in missing.output
    out = tmp_path / "a.svg"
    ok = run("F G a", "--format", "svg", "-o", str(out))
    assert ok.exit_code == 0, ok.output
    assert b"<svg" in out.read_bytes()
    png = tmp_path / "a.png"
    said = run("F G a", "--format", "png", "-o", str(png))
    assert said.exit_code == 0 and said.output == f"wrote {png}\n"
    assert png.read_bytes().startswith(b"\x89PNG")


@pytest.mark.parametrize(("fmt", "magic"), [("png", b"\x89PNG"), ("svg", b"<?xml")])
def test_dash_o_writes_the_picture_to_stdout(fmt: str, magic: bytes, tmp_path) -> None:
    # Broken when "-o -" wrote a file named "-".
    res = CliRunner().invoke(main, ["translate", "G F a", "--format", fmt, "-o", "-"])
    assert res.exit_code == 0, res.output
    assert res.stdout_bytes.startswith(magic)
    assert b"wrote" not in res.stdout_bytes


def test_the_picture_title_is_the_users_formula_then_the_simplified_one() -> None:
    # Broken when the title showed only the rewritten formula "G F b | F G !a".
    res = run("G F a -> G F b", "--format", "dot")
    title = next(x for x in res.output.splitlines() if x.strip().startswith("label=<"))
    assert title.index("G F a -&gt; G F b") < title.index("simplified: G F b | F G !a")
    raw = run("G F a -> G F b", "--format", "dot", "--no-simplify").output
    assert "simplified:" not in raw and "G F a -&gt; G F b" in raw


def test_output_file_and_options(tmp_path):
    out = tmp_path / "a.hoa"
    res = run("G (a -> F b)", "--no-simplify", "--no-minimise", "-o", str(out))
    assert res.exit_code == 0 and res.output == f"wrote {out}\n"
    aut = read_hoa(out.read_text())
    f = parse("G (a -> F b)")
    assert all(accepts(aut, u, v) == holds(f, u, v) for u, v in lassos(("a", "b")))


def test_max_states_error_leaves_no_file(tmp_path):
    out = tmp_path / "a.hoa"
    res = run("F G a | G F b", "--max-states", "2", "-o", str(out))
    assert res.exit_code == 2
    assert "exceeds 2 states" in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not out.exists() and not list(tmp_path.iterdir())


def test_errors(tmp_path):
    bad = tmp_path / "bad.ltl"
    bad.write_text("G F a\nF (a U\n")
    out = tmp_path / "o.hoa"
    res = run("-F", str(bad), "-o", str(out))
    assert res.exit_code == 2 and f"{bad}:2:" in res.output and not out.exists()
    assert run().exit_code == 2
    both = run("G a", "-F", str(bad))
    assert both.exit_code == 2 and "exactly one" in both.output
    assert run("G a", "--type", "dra").exit_code == 2
    syntax = run("G (a")
    assert syntax.exit_code == 2 and "<formula>:1:" in syntax.output
    two = tmp_path / "two.ltl"
    two.write_text("G a\nF a\n")
    pic = run("-F", str(two), "--format", "svg", "-o", str(tmp_path / "x.svg"))
    assert pic.exit_code == 2 and "one automaton" in pic.output
    assert run("-F", str(tmp_path / "nope.ltl")).exit_code == 2


def test_translate_does_not_import_torch():
    code = (
        "import sys\n"
        "from ltlsynth.cli import main\n"
        "try:\n"
        "    main(['translate', 'G F a -> F G b', '--format', 'stats'])\n"
        "except SystemExit as e:\n"
        "    assert e.code == 0, e.code\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'gymnasium'))\n"
        "assert not bad, bad\n"
        "assert 'ltlsynth.envs.base' not in sys.modules\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "G F a -> F G b" in proc.stdout
