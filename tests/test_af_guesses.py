"""The asymmetric LDBA's guesses: both forms exact, good for MDPs, and small where Owl is.

``asymmetric_ldba`` enumerates its guesses clause by clause, drops accepting components
included in another one, offers jumps only from cyclic, unblocked initial states, and has two
forms (the Master Theorem's ``af(φ)[X]ν`` safety, or Owl's co-safe remainder ``φ[Y]μ``).
Every one of these is a place where a wrong argument loses words or breaks the good-for-MDPs
property, so each form is tested on lassos against the semantics, on automata against Spot,
and on random MDPs against Storm's exact ``Pmax``.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.af import (
    D_TRUE,
    _blocked,
    _component_included,
    _maximal,
    asymmetric_ldba,
    dnf_implies,
    to_dnf,
)
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.language import accepts
from ltlsynth.automata.minimise import minimise
from ltlsynth.automata.translate import normalise, translate
from ltlsynth.ltl.formula import FALSE
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas, lasso_words

APS = ("a", "b", "c")
lassos = st.lists(lasso_words(APS, 3, 3), min_size=6, max_size=6)

#: Formulas whose guesses the new enumeration handles (from Owl's table; sizes below are
#: Owl's published ``ldba.asymmetric`` state counts, facts from its table).
OWL_ASYM = [
    ("((FG!a | FG!b | FG!c | FG!d | FG!e) & (GFc | (GFa & GFb & GFd & GFe)))", 9),
    ("((FG!a | FG!b | FG!c | FG!d) & (GFc | (GFa & GFb & GFd)))", 7),
    ("((Fa | Gb) & (Fb | Gc) & (Fc | Gd) & (Fd | Ge))", 55),
    ("((Fa | Gb) & (Fb | Gc) & (Fc | Gd))", 24),
    ("((FGa | GFb) & (FGc | GFd | (FGe & GFf)))", 9),
    ("((Fa | G!b) & (Fb | G!a))", 5),
    ("(Fa & Fb & (FGc | FG!c))", 6),
    ("(((a & Xb)) R (X((((((c) U (d))) R (a))) U (((c) R (a))))))", 9),
    ("F(a & ((b) R ((Fc & Fd))))", 9),  # remainder met by the monitors' G F
    ("F(!a & ((a) R (X!a)))", 2),  # the jump is postponed past the entry state
]


def _both(f):
    return [asymmetric_ldba(f), asymmetric_ldba(f, mu_form=True)]


@settings(max_examples=80, deadline=None)
@given(formulas(APS, max_depth=4), lassos)
def test_both_forms_are_exact_on_lassos(f, words):
    """Both forms accept exactly the models of φ (a lost guess or an unsound one fails)."""
    g = normalise(f)
    if g is FALSE:
        return
    for a in _both(g):
        assert a.is_product_ready()
        m = minimise(a)
        for u, v in words:
            t = holds(f, u, v)
            assert accepts(a, u, v) == t, (str(g), u, v)
            assert accepts(m, u, v) == t, (str(g), u, v)


def test_remainder_form_is_needed_for_top_level_eventualities():
    """In form μ a pending ``F a`` is met once, not guessed to recur (Owl's size, 5)."""
    f = normalise(parse("(Fa | G!b) & (Fb | G!a)"))
    mu = minimise(asymmetric_ldba(f, mu_form=True))
    assert mu.num_states <= 5
    assert accepts(mu, [{"a"}, {"b"}], [set()])  # a and b once, then nothing
    assert not accepts(mu, [{"a"}], [set()])  # a without b: neither F b nor G !a
    assert accepts(mu, [], [set()])  # neither ever: G !b & G !a, through the jump


@pytest.mark.parametrize(("text", "owl"), OWL_ASYM)
def test_as_small_as_owls_asymmetric_construction(text, owl):
    """Each of these was larger than Owl's asymmetric LDBA before the guesses were reworked."""
    f = normalise(parse(text))
    best = min(minimise(a).num_states for a in _both(f))
    assert best <= owl
    assert translate(text).num_states <= owl


def test_blocked_states_wait_for_their_co_safe_conjunct():
    """``F a & (FG b | FG !b)``: jumps wait for ``F a``; ``G F a`` is regenerated, no block."""
    assert _blocked(to_dnf(normalise(parse("F a & (F G b | F G !b)"))))
    assert not _blocked(to_dnf(normalise(parse("G F a & (F G b | F G !b)"))))
    # F b also sits inside G(a | F b): af brings it back, so waiting for it could be forever.
    assert not _blocked(to_dnf(normalise(parse("F b & G(a | F b)"))))


def test_postponed_jumps_keep_the_language():
    """After postponing, jumps enter states on cycles and the lassos still agree."""
    from ltlsynth.automata.minimise import trim

    f = normalise(parse("F(!a & ((a) R (X!a))) | X X G b"))
    a = trim(asymmetric_ldba(f))
    assert a.jumps
    for _, d in a.jumps:
        assert any(e.dst == d for q in range(a.num_states) for e in a.out[q])
    words: list[tuple[list[set[str]], list[set[str]]]] = [
        ([], [set()]),
        ([{"a"}], [set()]),
        ([], [{"a"}]),
        ([{"a"}, {"a"}], [{"b"}]),
    ]
    for u, v in words:
        assert accepts(a, u, v) == holds(f, u, v), (u, v)


def test_jumps_come_only_from_cyclic_states():
    """``X a & (F G b | F G c)``: the transient first state offers no jump."""
    a = asymmetric_ldba(normalise(parse("X a & X X (F G b | F G c)")))
    sources = {s for s, _ in a.jumps}
    assert a.initial[0] not in sources
    assert sources
    for s in sources:
        assert any(e.dst == s for e in a.out[s])  # a waiting state loops on itself


def test_component_inclusion_and_maximal_components():
    """A component with more safety or more monitors is included in the weaker one."""
    ga, gab = to_dnf(parse("G a")), to_dnf(parse("G a & G b"))
    fc = to_dnf(parse("F c"))
    weak, strong = (ga, (fc,), D_TRUE), (gab, (fc,), D_TRUE)
    assert _component_included(strong, weak)
    assert not _component_included(weak, strong)
    more = (ga, (fc, to_dnf(parse("F b"))), D_TRUE)
    assert _component_included(more, weak)
    rem = (ga, (fc,), to_dnf(parse("F b")))
    assert _component_included(rem, weak) and not _component_included(weak, rem)
    assert _maximal([strong, weak, more, rem]) == [weak]
    assert _maximal([weak, weak]) == [weak]  # of equal ones, one stays


def test_dnf_implication_is_sound_on_examples():
    assert dnf_implies(to_dnf(parse("G a & G b")), to_dnf(parse("G a")))
    assert dnf_implies(to_dnf(parse("G !b")), to_dnf(parse("G(a | G !b)")))
    assert not dnf_implies(to_dnf(parse("G a")), to_dnf(parse("G a & G b")))
    assert not dnf_implies(to_dnf(parse("F a")), to_dnf(parse("G F a")))


# ----------------------------------------------------------------------------- Spot and Storm
def _random_formulas(n: int, seed: int):
    spot = pytest.importorskip("spot")
    gen = spot.randltl(list(APS), seed=seed, tree_size=16)
    out, seen = [], set()
    for sf in gen:
        f = normalise(parse(str(sf)))
        if f not in seen and f is not FALSE:
            seen.add(f)
            out.append(f)
        if len(out) == n:
            break
    return out


def _owl_texts():
    return [t for t, _ in OWL_ASYM[4:8]]


@pytest.mark.parametrize("seed", range(2))
def test_both_forms_equal_spot(seed):
    """Both forms, raw and minimised, have Spot's language (both inclusions, exactly)."""
    pytest.importorskip("spot")
    from ltlsynth.crosscheck import compare_with_spot

    fs = _random_formulas(12, 300 + seed) + [normalise(parse(t)) for t in _owl_texts()]
    bad = []
    for f in fs:
        for a in _both(f):
            for x in (a, minimise(a)):
                if x.num_states == 0:
                    continue
                r = compare_with_spot(x, f)
                if r.too_big is not None or r.too_small is not None:
                    bad.append((str(f), r.too_big, r.too_small))
    assert bad == []


def _gfm_mismatches(fs, n_mdps: int) -> list[str]:
    pytest.importorskip("stormpy")
    from tests.test_gfm import _compare, random_mdp

    bad = []
    for f in fs:
        aps = tuple(sorted(f.aps())) or ("a",)
        mdps = [random_mdp(s, aps=aps) for s in range(n_mdps)]
        autos: dict[object, Automaton] = {}
        for form, a in zip(("nu", "mu"), _both(f), strict=True):
            autos[form] = a
            m = minimise(a)
            if m.num_states:
                autos[form + "/min"] = m
        bad += _compare(f, autos, mdps)
    return bad


def test_both_forms_are_good_for_mdps():
    """Pmax of MDP × LDBA equals Storm's Pmax for both forms (jumps that bet would fail)."""
    fs = [normalise(parse(t)) for t in _owl_texts()[:3]] + _random_formulas(4, 500)
    assert _gfm_mismatches(fs, 3) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_both_forms_are_good_for_mdps_thoroughly(seed):
    """Many random formulas and MDPs, both forms, raw and minimised (slow)."""
    assert _gfm_mismatches(_random_formulas(15, 600 + seed), 6) == []
