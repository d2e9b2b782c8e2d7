"""Language equivalence of every public variant of ``translate`` against Spot 2.13.

For a formula φ and an automaton A from :func:`translate`: ``A ⊗ Spot(¬φ)`` must be empty
(A accepts no word that violates φ) and ``Spot(φ) ⊗ complement(A)`` must be empty (A rejects
no model of φ), both decided exactly by Spot on A's HOA text
(:func:`ltlsynth.crosscheck.compare_with_spot`).  The default run takes a moderate random
sample from Spot's ``randltl``; the ``slow`` run takes many more random formulas and, when
``$LTLSYNTH_OWL_TABLE`` names Owl's formula table (a TSV whose first column is the formula;
not part of the project), every formula of it.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import pytest

spot = pytest.importorskip("spot")

from ltlsynth.automata.hoa import read_hoa, write_hoa  # noqa: E402
from ltlsynth.automata.language import accepts  # noqa: E402
from ltlsynth.automata.translate import translate  # noqa: E402
from ltlsynth.crosscheck import Tool, compare_with_spot, crosscheck, spot_translate  # noqa: E402
from ltlsynth.ltl.formula import Formula  # noqa: E402
from ltlsynth.ltl.parser import parse  # noqa: E402
from ltlsynth.ltl.semantics import holds  # noqa: E402

#: (kind, acceptance, generalised, minimise, simplify): every public variant of translate.
VARIANTS = [
    v
    for v in itertools.product(
        ("ldba", "tgba", "nba"),
        ("transition", "state"),
        (True, False),
        (True, False),
        (True, False),
    )
    if v[0] == "ldba" or v[2]
]


def _random_formulas(n: int, seed: int, aps: int = 3, tree_size: int = 15) -> list[Formula]:
    names = [chr(ord("a") + i) for i in range(aps)]
    gen = spot.randltl(names, seed=seed, tree_size=tree_size)
    out: list[Formula] = []
    seen: set[Formula] = set()
    for sf in gen:
        f = parse(str(sf))
        if f not in seen:
            seen.add(f)
            out.append(f)
        if len(out) == n:
            break
    return out


def _check(f: Formula, variants: list[tuple] = VARIANTS) -> list[str]:
    """Every disagreement of a variant of translate(f) with Spot, as readable lines."""
    bad = []
    for kind, acc, gen, mini, simp in variants:
        a = translate(f, kind=kind, acceptance=acc, generalised=gen, minimise=mini, simplify=simp)
        text = write_hoa(a)
        back = read_hoa(text)
        if write_hoa(back) != text:  # the HOA round trip is exact, jumps included
            bad.append(f"{f} {kind}/{acc}/gen={gen}/min={mini}/simp={simp}: HOA round trip")
        res = compare_with_spot(back, f)
        for what, w in (
            ("accepts a violating", res.too_big),
            ("rejects a satisfying", res.too_small),
        ):
            if w is not None:
                assert holds(f, *w) == (what == "rejects a satisfying")  # Spot is right
                bad.append(f"{f} {kind}/{acc}/gen={gen}/min={mini}/simp={simp}: {what} {w}")
    return bad


def test_compare_with_spot_finds_both_kinds_of_error():
    """The comparison catches an automaton too big and one too small, and passes a right one."""
    f = parse("G F a")
    too_big = translate("G F (a | b)")
    too_small = translate("G F (a & b)")
    res = compare_with_spot(too_big, f)
    assert res.too_big is not None and res.too_small is None
    assert accepts(too_big, *res.too_big) and not holds(f, *res.too_big)
    res = compare_with_spot(too_small, f)
    assert res.too_small is not None and res.too_big is None
    assert holds(f, *res.too_small) and not accepts(too_small, *res.too_small)
    assert compare_with_spot(translate(f), f).ok


# The reproducers: wrong before the breakpoint fix, each in some variant.
REPRODUCERS = [
    "G b & G F (X b & c)",
    "G (X a | X b) & G F a",
    "G F (a W c)",
    "G F (b & X c)",
    "!(F G (c U b))",
    "GF(!a & (b W a))",
    "GF(a & (!b M !a)) | GF(!a & (b W a))",
    "a <-> (FG(a | (!b M !a)) & FG(!a | (b W a)))",
]

#: Formulas that exercise the size reductions (simulation, late F G jumps, universal states).
REDUCED = [
    "FG(a | X!a) & FG(!a | Xa) & FG(b | X!b) & FG(!b | Xb)",
    "FG(a | XXa) & FG(!a | XX!a)",
    "F a | G b",
    "F a | F G b | F G c",
    "F G a & (F G b | F G c)",
    "(FG!a | FG!b | FG!c) & (GFc | (GFa & GFb))",
]


@pytest.mark.parametrize("text", REDUCED)
def test_reduced_automata_equal_spot_in_every_variant(text):
    """The formulas whose automata the size reductions change keep Spot's language."""
    assert _check(parse(text)) == []


@pytest.mark.parametrize("text", REPRODUCERS)
def test_reproducers_equal_spot_in_every_variant(text):
    """The formulas that were translated wrongly now have Spot's language in every variant."""
    assert _check(parse(text)) == []


@pytest.mark.parametrize("seed", range(2))
def test_random_formulas_equal_spot_in_every_variant(seed):
    """Random formulas (Spot's randltl, 3 APs): every variant has the formula's language."""
    bad = [line for f in _random_formulas(6, seed=seed) for line in _check(f)]
    assert bad == []


def test_spot_builtin_tool_in_crosscheck():
    """crosscheck accepts the built-in ``spot`` tool and finds it consistent with ours."""
    tools = [Tool.parse("spot"), Tool.parse("spot:ba"), Tool.parse("ltlsynth:ldba")]
    assert [t.name for t in tools] == ["spot", "spot:ba", "ltlsynth:ldba"]
    res = crosscheck([parse("G(a -> F b)"), parse("F G a | G F b")], tools, lassos=10)
    assert res.failures == []
    assert spot_translate(parse("a U b"), "ba").state_based


def test_crosscheck_with_spot_catches_a_wrong_tool():
    """A translator that drops a conjunct is caught against the built-in spot tool."""

    def wrong(f: Formula) -> object:
        return translate("G F a")

    tools = [Tool.parse("spot"), Tool.from_function("wrong", wrong)]
    res = crosscheck([parse("G F a & G F b")], tools, lassos=10)
    assert any("wrong" in x.tools for x in res.failures)


# ----------------------------------------------------------------------------- slow
@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_many_random_formulas_equal_spot(seed):
    """Many more random formulas, 3 and 4 APs, larger trees (slow)."""
    fs = _random_formulas(20, seed=100 + seed, aps=3 + seed % 2, tree_size=20)
    bad = [line for f in fs for line in _check(f)]
    assert bad == []


def _owl_formulas() -> list[str]:
    path = os.environ.get("LTLSYNTH_OWL_TABLE")
    if not path or not Path(path).is_file():
        pytest.skip("set $LTLSYNTH_OWL_TABLE to Owl's formula table (owl-sizes.tsv)")
    lines = Path(path).read_text(encoding="utf-8").splitlines()[1:]
    return [ln.split("\t", 1)[0] for ln in lines if ln.strip()]


@pytest.mark.slow
def test_owl_table_equals_spot():
    """Every formula of Owl's table, every variant, against Spot (slow; needs the table)."""
    bad = []
    for text in _owl_formulas():
        bad += _check(parse(text))
    assert bad == [], "\n".join(bad[:20])
