"""Tests of ltlsynth.check.finite: the vectorised H-bounded (LTLf) evaluator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.guards import letter_of
from ltlsynth.check.finite import evaluate_finite, truth_finite
from ltlsynth.errors import CheckError
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.semantics import holds_finite, truth_vector_finite
from ltlsynth.testing.strategies import formulas

APS = ("a", "b", "c")


def _words(rows: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Pad ragged rows of letters into ``int[N, T]`` and their lengths (padding is noise)."""
    t = max(len(r) for r in rows)
    out = np.full((len(rows), t), 7, dtype=np.int64)  # padding: every AP true, must be ignored
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out, np.array([len(r) for r in rows], dtype=np.int64)


@settings(max_examples=300, deadline=None)
@given(
    formulas(APS, max_depth=4),
    st.lists(st.lists(st.integers(0, 7), min_size=1, max_size=7), min_size=1, max_size=6),
)
def test_agrees_with_the_recursive_reference_on_random_formulas_and_words(f, rows):
    """Catches any operator whose vectorised reading differs from holds_finite (X at the end,
    U/R/W/M duals, G up to the end, runs of different lengths in one batch)."""
    words, lengths = _words(rows)
    got = evaluate_finite(f, words, APS, lengths)
    want = [holds_finite(f, [letter_of(v, APS) for v in r]) for r in rows]
    assert got.tolist() == want
    # every position, not only the first: the backward pass is right everywhere
    truth = truth_finite(f, words, APS, lengths)
    for i, r in enumerate(rows):
        ref = truth_vector_finite(f, [letter_of(v, APS) for v in r])
        assert truth[i, : len(r)].tolist() == ref
        assert not truth[i, len(r) :].any()


@settings(max_examples=100, deadline=None)
@given(formulas(APS, max_depth=3), st.lists(st.integers(0, 7), min_size=1, max_size=6))
def test_lengths_equal_truncating_the_array(f, row):
    """Catches the padding beyond a run's length leaking into the verdict."""
    words = np.array([[*row, 7, 0, 5]], dtype=np.int64)
    short = evaluate_finite(f, words, APS, np.array([len(row)]))
    cut = evaluate_finite(f, np.array([row], dtype=np.int64), APS)
    assert short.tolist() == cut.tolist()


def test_known_finite_readings():
    """Catches the textbook LTLf cases: strong X at the last letter, F within, G up to end."""
    a, na = 1, 0
    words = np.array([[na, na, a], [a, a, a], [a, na, na]], dtype=np.int64)
    ev = {s: evaluate_finite(parse(s), words, APS).tolist() for s in ("F a", "G a", "X a")}
    assert ev["F a"] == [True, True, True]
    assert ev["G a"] == [False, True, False]
    assert ev["X a"] == [False, True, False]
    # X true fails on a one-letter word (strong next); G X true never holds on a finite word
    one = np.array([[a], [na]], dtype=np.int64)
    assert evaluate_finite(parse("X true"), one, APS).tolist() == [False, False]
    assert evaluate_finite(parse("G X true"), words, APS).tolist() == [False] * 3
    assert evaluate_finite(parse("X true"), words, APS).tolist() == [True] * 3


def test_aps_order_follows_the_caller():
    """Catches reading bit i as the i-th AP of the formula instead of aps[i]."""
    words = np.array([[0b01], [0b10]], dtype=np.int64)  # bit 0 = "q", bit 1 = "p"
    assert evaluate_finite(parse("p"), words, ("q", "p")).tolist() == [False, True]


def test_letter_dtypes_give_the_same_result():
    """Catches the narrowing of letters to uint8/uint16 losing bits or shifting wrongly."""
    rng = np.random.default_rng(3)
    aps = tuple(f"p{i}" for i in range(10))
    words = rng.integers(0, 1 << 10, size=(50, 12))
    f = parse("F p9 & G(p0 -> X p8) | (p1 U p9)")
    ref = [holds_finite(f, [letter_of(int(v), aps) for v in row]) for row in words]
    for dtype in (np.int64, np.uint16, np.int32):
        assert evaluate_finite(f, words.astype(dtype), aps).tolist() == ref


def test_a_large_batch_matches_row_by_row():
    """Catches batch-dependent results (one row evaluated alone versus in a batch)."""
    rng = np.random.default_rng(7)
    words = rng.integers(0, 8, size=(200, 40))
    lengths = rng.integers(1, 41, size=200)
    f = parse("G(a -> F b) & (c U (a | X b)) & F G !c")
    batch = evaluate_finite(f, words, APS, lengths)
    single = [evaluate_finite(f, words[i : i + 1], APS, lengths[i : i + 1])[0] for i in range(200)]
    assert batch.tolist() == single


@pytest.mark.parametrize(
    ("words", "lengths", "aps", "match"),
    [
        (np.zeros(3, dtype=np.int64) + 1, None, APS, "shape"),
        (np.zeros((2, 3)), None, APS, "integer"),
        (np.zeros((2, 0), dtype=np.int64), None, APS, "non-empty"),
        (np.zeros((2, 3), dtype=np.int64), np.array([0, 3]), APS, "1..3"),
        (np.zeros((2, 3), dtype=np.int64), np.array([4, 3]), APS, "1..3"),
        (np.zeros((2, 3), dtype=np.int64), np.array([3]), APS, "shape"),
        (np.zeros((2, 3), dtype=np.int64), None, ("a", "b"), "uses c"),
        (np.zeros((2, 3), dtype=np.int64), None, ("a", "a", "b", "c"), "duplicate"),
        (np.full((2, 3), -1, dtype=np.int64), None, APS, "negative"),
    ],
)
def test_bad_input_raises_check_error(words, lengths, aps, match):
    """Catches bad shapes, empty words, impossible lengths and missing APs slipping through."""
    with pytest.raises(CheckError, match=match):
        evaluate_finite(parse("a U (b & c)"), words, aps, lengths)


@pytest.mark.parametrize("method", ["cp", "hoeffding"])
def test_bounded_interval_covers_a_known_probability(method):
    """Catches an evaluator or interval that is off on a task with a known answer: with
    i.i.d. letters P(a U b within H letters) = Σ_{j<H} P(a∧¬b)^j P(b) exactly, and the
    interval must contain it in ≥ 1−δ of repeated checks (fixed seed; slack three binomial
    standard deviations of the miscoverage count)."""
    from ltlsynth.check.bounds import interval

    rng = np.random.default_rng(606)
    probs = rng.dirichlet(np.ones(8))  # letters over a, b, c
    p_b = probs[[v for v in range(8) if v & 2]].sum()
    p_a_only = probs[[v for v in range(8) if v & 1 and not v & 2]].sum()
    h, trials, n, conf = 6, 600, 50, 0.9
    exact = sum(p_a_only**j * p_b for j in range(h))
    words = rng.choice(8, size=(trials * n, h), p=probs)
    ok = evaluate_finite(parse("a U b"), words, APS).reshape(trials, n)
    hits = sum(interval(int(row.sum()), n, conf, method).contains(exact) for row in ok)
    delta = 1 - conf
    assert hits / trials >= conf - 3 * np.sqrt(delta * (1 - delta) / trials)
