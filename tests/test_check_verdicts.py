"""Tests of ltlsynth.check.verdicts: three-valued verdicts on finite prefixes and their interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.guards import letter_of
from ltlsynth.automata.language import find_accepting_lasso
from ltlsynth.automata.translate import is_cosafety, is_safety, normalise
from ltlsynth.check.bounds import interval
from ltlsynth.check.verdicts import (
    SATISFIED,
    UNDETERMINED,
    VIOLATED,
    VerdictChecker,
    interval_infinite,
    interval_infinite_outcomes,
)
from ltlsynth.errors import CheckError
from ltlsynth.ltl.formula import Formula
from ltlsynth.ltl.semantics import holds
from ltlsynth.testing.strategies import formulas

APS = ("a", "b")
letter_ints = st.integers(0, 3)
small_formulas = formulas(APS, max_depth=3)


def _sets(word: list[int]) -> list[frozenset[str]]:
    return [letter_of(v, APS) for v in word]


_CACHE: dict[Formula, VerdictChecker] = {}


def _checker(f: Formula) -> VerdictChecker:
    if f not in _CACHE:
        _CACHE[f] = VerdictChecker(f, APS)
    return _CACHE[f]


def _verdict(vc: VerdictChecker, word: list[int]) -> int:
    return int(vc.classify(np.array([word], dtype=np.int64).reshape(1, len(word)))[0])


@settings(max_examples=150, deadline=None)
@given(
    small_formulas,
    st.lists(letter_ints, max_size=5),
    st.lists(letter_ints, max_size=3),
    st.lists(letter_ints, min_size=1, max_size=3),
)
def test_verdicts_are_sound_on_every_lasso_extension(f, prefix, more, loop):
    """Catches a verdict that a continuation contradicts: SATISFIED must imply φ holds on
    every lasso extending the prefix, VIOLATED that it holds on none (ground truth: holds)."""
    vc = _checker(f)
    v = _verdict(vc, prefix)
    truth = holds(f, _sets(prefix + more), _sets(loop))
    if v == SATISFIED:
        assert truth
    elif v == VIOLATED:
        assert not truth


@settings(max_examples=100, deadline=None)
@given(small_formulas, st.lists(letter_ints, max_size=5))
def test_undetermined_prefixes_have_both_continuations(f, prefix):
    """Catches verdicts that are too cautious: an UNDETERMINED prefix must have a continuation
    satisfying φ and one violating it (found in the automata, confirmed by holds)."""
    vc = _checker(f)
    if _verdict(vc, prefix) != UNDETERMINED:
        return
    pos, neg = vc.live_states(prefix)
    assert pos and neg
    for aut, states, want in ((vc.automaton, pos, True), (vc.negation, neg, False)):
        lasso = find_accepting_lasso(aut.with_(initial=tuple(sorted(states))))
        assert lasso is not None
        pre, loop = lasso
        assert holds(f, _sets(prefix) + list(pre), list(loop)) is want


@settings(max_examples=100, deadline=None)
@given(
    small_formulas, st.lists(letter_ints, max_size=3), st.lists(letter_ints, min_size=1, max_size=3)
)
def test_safety_and_guarantee_flags_match_the_lasso_verdicts(f, prefix, loop):
    """Catches wrong is_safety/is_guarantee/can_be_*_finitely: a safety property shows every
    violation finitely, a guarantee every satisfaction; "never finitely" means never."""
    vc = _checker(f)
    truth = holds(f, _sets(prefix), _sets(loop))
    v = vc.verdict_of_lasso(prefix, loop)
    assert v != (VIOLATED if truth else SATISFIED)  # soundness on the whole lasso
    if vc.is_safety and not truth:
        assert v == VIOLATED
    if vc.is_guarantee and truth:
        assert v == SATISFIED
    if vc.can_be_satisfied_finitely is False:
        assert v != SATISFIED
    if vc.can_be_violated_finitely is False:
        assert v != VIOLATED
    nf = normalise(f)
    if is_safety(nf):  # syntactic safety implies semantic safety
        assert vc.is_safety
    if is_cosafety(nf):
        assert vc.is_guarantee


@settings(max_examples=150, deadline=None)
@given(small_formulas)
def test_safety_and_guarantee_agree_with_spots_manna_pnueli_class(f):
    """Catches a wrong semantic classification, against Spot's mp_class (an independent
    implementation): safety iff class S or B, guarantee iff class G or B."""
    spot = pytest.importorskip("spot")
    cls = spot.mp_class(spot.formula(str(f)))
    vc = _checker(f)
    assert vc.is_safety == (cls in ("S", "B"))
    assert vc.is_guarantee == (cls in ("G", "B"))


@settings(max_examples=60, deadline=None)
@given(small_formulas, st.lists(letter_ints, min_size=1, max_size=8))
def test_decision_time_is_the_shortest_deciding_prefix(f, word):
    """Catches a wrong first-decision time: undecided one letter earlier, decided at it."""
    vc = _checker(f)
    w = np.array([word], dtype=np.int64)
    v, t = vc.classify(w, times=True)
    if v[0] == UNDETERMINED:
        assert t[0] == -1
        return
    k = int(t[0])
    assert 0 <= k <= len(word)
    assert _verdict(vc, word[:k]) == v[0]
    if k > 0:
        assert _verdict(vc, word[: k - 1]) == UNDETERMINED


@pytest.mark.parametrize(
    ("formula", "word", "want"),
    [
        ("F a", [0, 0, 1], SATISFIED),
        ("F a", [0, 0, 0], UNDETERMINED),
        ("G a", [1, 1, 0], VIOLATED),
        ("G a", [1, 1, 1], UNDETERMINED),
        ("a U b", [1, 1, 2], SATISFIED),
        ("a U b", [1, 0, 2], VIOLATED),
        ("F G a", [1, 1, 1, 1], UNDETERMINED),
        ("F G a", [0, 0, 0, 0], UNDETERMINED),
        ("G F a", [1, 0, 1, 0], UNDETERMINED),
        ("G F a", [0, 0, 0, 0], UNDETERMINED),
        ("X X b", [0, 0, 2], SATISFIED),
        ("X X b", [3, 3, 1], VIOLATED),
        ("false", [], VIOLATED),
        ("true", [], SATISFIED),
    ],
)
def test_known_verdicts(formula, word, want):
    """Catches the textbook cases: F a good after an a, G a bad after a !a, F G / G F never."""
    assert _verdict(VerdictChecker(formula, APS), word) == want


def test_reach_and_stay_cannot_be_satisfied_finitely_and_says_so():
    """Catches a report that would pass F G t off as decidable: no good prefix exists."""
    for text in ("F G a", "G F a"):
        vc = VerdictChecker(text, APS)
        assert vc.can_be_satisfied_finitely is False
        assert vc.can_be_violated_finitely is False
        assert not vc.is_safety and not vc.is_guarantee
    notes = " ".join(VerdictChecker("F G a", APS).notes())
    assert "No finite run can show this property satisfied" in notes
    reach = VerdictChecker("F a & G !b", APS)
    assert reach.can_be_satisfied_finitely is False and reach.can_be_violated_finitely is True
    assert VerdictChecker("G a", APS).is_safety and VerdictChecker("F a", APS).is_guarantee


def test_batch_with_lengths_matches_row_by_row():
    """Catches state leaking between runs or letters past a run's length being read."""
    rng = np.random.default_rng(12)
    words = rng.integers(0, 4, size=(300, 30))
    lengths = rng.integers(0, 31, size=300)
    vc = VerdictChecker("(a U b) & G(b -> X !b) | F G a", APS)
    v, t = vc.classify(words, lengths, times=True)
    for i in range(300):
        assert v[i] == _verdict(vc, words[i, : lengths[i]].tolist())
        assert t[i] <= lengths[i]


def test_aps_follow_the_callers_order_and_may_be_more():
    """Catches reading bit i as the automaton's i-th AP instead of aps[i]."""
    vc = VerdictChecker("G !p", ("q", "r", "p"))
    words = np.array([[0b001, 0b011], [0b001, 0b100]], dtype=np.int64)
    assert vc.classify(words).tolist() == [UNDETERMINED, VIOLATED]


def test_extra_aps_in_the_letters_do_not_change_verdicts():
    """Catches letters over more APs than the formula being read through the wrong bits."""
    rng = np.random.default_rng(21)
    wide = ("z0", "b", "z1", "z2", "a", "z3")
    words = rng.integers(0, 1 << len(wide), size=(200, 12))
    narrow = ((words >> 4) & 1) | (((words >> 1) & 1) << 1)  # a -> bit 0, b -> bit 1
    f = "(a U b) | G(a -> X !b)"
    got = VerdictChecker(f, wide).classify(words)
    want = VerdictChecker(f, APS).classify(narrow)
    assert np.array_equal(got, want)


def test_interval_infinite_covers_a_known_probability():
    """Catches an unsound three-valued interval: with i.i.d. letters P(a U b) is known
    exactly, and [lower, upper] must contain it in ≥ 1−δ of repeated checks (fixed seed; the
    slack is three binomial standard deviations of the miscoverage count)."""
    rng = np.random.default_rng(4242)
    probs = rng.dirichlet(np.ones(4))  # letters 0: none, 1: a, 2: b, 3: a and b
    exact = (probs[2] + probs[3]) / (probs[0] + probs[2] + probs[3])
    trials, n, h, conf = 800, 40, 4, 0.9
    vc = VerdictChecker("a U b", APS)
    words = rng.choice(4, size=(trials * n, h), p=probs)
    verdicts = vc.classify(words).reshape(trials, n)
    assert (verdicts == UNDETERMINED).any()  # the horizon leaves some runs open
    miss = 0
    for row in verdicts:
        s, b = int((row == SATISFIED).sum()), int((row == VIOLATED).sum())
        lo, hi = interval_infinite(s, b, n, conf, "cp")
        miss += not lo <= exact <= hi
    delta = 1 - conf
    assert miss / trials <= delta + 3 * math.sqrt(delta * (1 - delta) / trials)


def test_interval_infinite_uses_one_sided_halves():
    """Catches the ends being computed on the wrong counts or at the wrong level."""
    lo, hi = interval_infinite(30, 10, 100, 0.95, "cp")
    assert lo == interval(30, 100, 0.95, "cp").lower
    assert hi == interval(90, 100, 0.95, "cp").upper
    v = np.random.default_rng(0).permutation(np.array([1] * 30 + [-1] * 10 + [0] * 60))
    lo_cs, hi_cs = interval_infinite_outcomes(v, 0.95, "cs")
    assert 0.0 < lo_cs < 0.30 < 0.90 < hi_cs < 1.0
    assert interval_infinite_outcomes(v, 0.95, "cp") == (lo, hi)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: VerdictChecker("F c", APS), "uses c"),
        (lambda: VerdictChecker("F a", ("a", "a")), "duplicate"),
        (lambda: VerdictChecker("F a", APS).classify(np.array([[4]])), "outside 0..3"),
        (lambda: VerdictChecker("F a", APS).classify(np.array([1, 2])), "shape"),
        (lambda: VerdictChecker("F a", APS).classify(np.array([[1.0]])), "integer"),
        (lambda: VerdictChecker("F a", APS).classify(np.array([[1]]), np.array([2])), "0..1"),
        (lambda: VerdictChecker("F a", APS).verdict_of_lasso([1], []), "non-empty"),
        (lambda: interval_infinite(60, 50, 100, 0.9), "exceed"),
        (lambda: interval_infinite(-1, 0, 100, 0.9), "non-negative"),
        (lambda: interval_infinite_outcomes(np.array([2]), 0.9), "-1, 0 and 1"),
    ],
)
def test_bad_input_raises_check_error(call, match):
    """Catches unknown APs, out-of-range letters and inconsistent counts slipping through."""
    with pytest.raises(CheckError, match=match):
        call()
