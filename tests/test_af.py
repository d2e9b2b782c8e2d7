"""Tests of af and of the asymmetric (Master Theorem) LDBA: differential against the semantics."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.af import (
    D_FALSE,
    D_TRUE,
    AfEngine,
    asymmetric_ldba,
    canonical,
    dnf_formula,
    to_dnf,
)
from ltlsynth.automata.language import accepts
from ltlsynth.automata.minimise import minimise
from ltlsynth.automata.translate import normalise
from ltlsynth.ltl.formula import FALSE
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b", "c")
lassos = st.lists(lasso_words(APS, 3, 3), min_size=6, max_size=6)


@settings(max_examples=100)
@given(formulas(APS, max_depth=4), lassos)
def test_asymmetric_ldba_is_exact(f, words):
    g = normalise(f)
    if g is FALSE:
        return
    a = asymmetric_ldba(g)
    assert a.is_product_ready()
    m = minimise(a)
    assert m.num_states == 0 or m.is_product_ready()
    for u, v in words:
        t = holds(f, u, v)
        assert accepts(a, u, v) == t, (str(g), u, v)
        assert accepts(m, u, v) == t, (str(g), u, v)


@settings(max_examples=100)
@given(formulas(APS, max_depth=3), lasso_words(APS, 3, 3), st.sets(st.sampled_from(APS)))
def test_af_unrolls_one_letter(f, word, letter):
    """``σ w ⊨ φ`` iff ``w ⊨ af(φ, σ)``."""
    g = normalise(f)
    u, v = word
    d = AfEngine().step_dnf(to_dnf(g), frozenset(letter))
    after = dnf_formula(d)
    assert holds(after, u, v) == holds(g, [set(letter), *u], v)


@settings(max_examples=100)
@given(formulas(APS, max_depth=3), lassos)
def test_canonical_form_is_equivalent(f, words):
    d = to_dnf(normalise(f))
    _, c = canonical(d)
    for u, v in words:
        assert holds(dnf_formula(c), u, v) == holds(dnf_formula(d), u, v)


def test_canonical_keys_identify_equivalent_dnfs():
    a, b = to_dnf(parse("Fa & (Gb | Fa)")), to_dnf(parse("Fa"))
    assert canonical(a)[0] == canonical(b)[0]
    assert canonical(to_dnf(parse("Ga | !Ga")))[0] == canonical(D_TRUE)[0]
    assert canonical(to_dnf(parse("b & !b")))[0] == canonical(D_FALSE)[0]


def test_shapes():
    # Owl's portfolio reaches 72 states on this one; the asymmetric construction stays small.
    a = minimise(asymmetric_ldba(normalise(parse("G((a & Fb) | (c & Fd) | (e & Ff))"))))
    assert a.is_product_ready()
    assert a.num_states <= 40
    s = asymmetric_ldba(normalise(parse("G(a | X b)")))  # safe: all accepting part, no jumps
    assert not s.jumps and s.accepting_part == frozenset(range(s.num_states))
    c = asymmetric_ldba(normalise(parse("a U (b & X c)")))  # co-safe: deterministic
    assert c.is_deterministic()


@st.composite
def g_cosafe(draw):
    """``G ψ`` with ψ co-safe (NNF, no G/R/W)."""
    from ltlsynth.automata.translate import is_cosafety
    from ltlsynth.ltl.formula import G

    f = draw(formulas(APS, max_depth=3))
    g = normalise(f)
    if not is_cosafety(g):
        g = normalise(parse("a U (b & X c)"))
    return G(g)


@settings(max_examples=100)
@given(g_cosafe(), lassos)
def test_g_cosafety_dba_is_exact_and_deterministic(f, words):
    from ltlsynth.automata.af import g_cosafety_dba

    a = g_cosafety_dba(f)
    assert a.is_deterministic() and a.is_product_ready()
    for u, v in words:
        assert accepts(a, u, v) == holds(f, u, v), (str(f), u, v)


def test_g_cosafety_dba_sizes():
    from ltlsynth.automata.af import g_cosafety_dba

    assert minimise(g_cosafety_dba(normalise(parse("G(a | F b)")))).num_states == 2
    assert minimise(g_cosafety_dba(normalise(parse("G(a | Fb | XFc)")))).num_states == 2


def test_equivalent_atoms_are_not_both_dropped():
    # G(a | G a) and G a imply each other: the clause keeps one of them.
    d = to_dnf(parse("a W G a & G (a | G a) & G a"))
    assert canonical(d)[0] != canonical(D_TRUE)[0]
    a = asymmetric_ldba(normalise(parse("a U b | a W G a")))
    assert not accepts(a, [], [set()])
    assert accepts(a, [], [{"a"}])


def test_same_automaton_under_any_hash_seed():
    """State numbering must not depend on Python's string-hash randomisation."""
    import os
    import subprocess
    import sys

    code = (
        "from ltlsynth.automata.translate import translate\n"
        "for t in ['((FGa | GFb) & (FGc | GFa) & (FGd | GFc))', 'G((a & Fb) | (c & Fd))',"
        " 'a U b | a W G a', 'F((a | Gb) & (c | Gd))']:\n"
        "    a = translate(t)\n"
        "    print(a.num_states, a.edges, a.jumps)\n"
    )
    outs = set()
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        outs.add(r.stdout)
    assert len(outs) == 1
