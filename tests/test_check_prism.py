"""PRISM/Storm export: round trips through stormpy give the same numbers as ltlsynth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.translate import translate
from ltlsynth.check.mdp import (
    FiniteMDP,
    max_acceptance,
    max_reachability,
    policy_probability,
    product,
    reachable_part,
)
from ltlsynth.check.prism import (
    explicit_files,
    export,
    export_product,
    ltl_to_prism,
    marks_model,
    prism_text,
    storm_acceptance,
    storm_value,
    write_explicit,
    write_prism,
)
from ltlsynth.errors import CheckError
from ltlsynth.ltl.parser import parse
from tests.test_check_mdp import mdps


def _random_mdp(seed: int, n: int = 6, aps: tuple[str, ...] = ("a", "b")) -> FiniteMDP:
    rng = np.random.default_rng(seed)
    choices = []
    for _ in range(n):
        rows = []
        for _ in range(int(rng.integers(1, 3))):
            succ = rng.choice(n, size=int(rng.integers(1, 4)), replace=False)
            w = rng.integers(1, 5, size=len(succ)).astype(float)
            rows.append({int(t): float(x) for t, x in zip(succ, w / w.sum(), strict=True)})
        choices.append(rows)
    labels = rng.integers(0, 1 << len(aps), size=n).tolist()
    return FiniteMDP.from_choices(choices, labels, aps, int(rng.integers(0, n)))


# ------------------------------------------------------------------ without Storm


def test_prism_text_has_one_command_per_choice_and_labels() -> None:
    """Catches: choices merged or lost in the PRISM text, or labels on the wrong states."""
    m = FiniteMDP.from_choices(
        [[{1: 0.25, 0: 0.75}, {1: 1.0}], [{1: 1.0}]], [0, 1], ("goal",), initial=0
    )
    text = prism_text(m)
    assert text.startswith("mdp\n")
    assert text.count("[] s=0 ->") == 2 and text.count("[] s=1 ->") == 1
    assert "0.25:(s'=1)" in text and "0.75:(s'=0)" in text
    assert 'label "goal" = s=1;' in text
    assert "s : [0..1] init 0;" in text


def test_explicit_files_merge_duplicate_successors() -> None:
    """Catches: a row naming one successor twice (Storm refuses such a row)."""
    m = FiniteMDP(
        np.array([0, 1]),
        np.array([0, 2]),
        np.array([0, 0]),
        np.array([0.5, 0.5]),
        np.array([0]),
        (),
    )
    tra, lab = explicit_files(m)
    assert tra.splitlines() == ["dtmc", "0 0 1.0"]
    assert lab.splitlines()[-1] == "0 init"


def test_labels_that_are_not_prism_names_are_renamed() -> None:
    """Catches: a label such as ``init`` or ``a b`` written verbatim (PRISM rejects it)."""
    m = FiniteMDP.from_choices([[{0: 1.0}]], [3], ("init", "a b"))
    ex = export(m)
    assert set(ex.names.values()) == {"ap0", "ap1"}
    assert 'label "ap0" = s=0;' in prism_text(ex)


def test_start_distribution_adds_a_first_state() -> None:
    """Catches: a start distribution exported as its most likely state only."""
    m = FiniteMDP(
        np.array([0, 1, 2]),
        np.array([0, 1, 2]),
        np.array([0, 1]),
        np.array([1.0, 1.0]),
        np.array([0, 1]),
        ("a",),
        start=np.array([0.3, 0.7]),
    )
    ex = export(m)
    assert ex.shift and ex.mdp.num_states == 3
    np.testing.assert_allclose(ex.mdp.matrix.toarray()[0], [0, 0.3, 0.7])


def test_ltl_printing_brackets_everything() -> None:
    """Catches: ``G F a & F b`` printed bare (Storm reads it as ``G F (a & F b)``)."""
    text = ltl_to_prism("G F a & F b", {"a": "a", "b": "b"})
    assert text == '((G (F "a")) & (F "b"))'
    assert ltl_to_prism("a W b", {"a": "a", "b": "b"}) == '(("a" U "b") | (G "a"))'
    with pytest.raises(CheckError, match="not a label"):
        ltl_to_prism("F c", {"a": "a"})


def test_write_files(tmp_path: Path) -> None:
    """Catches: the writers leaving no file or a different text than the functions return."""
    m = _random_mdp(0)
    write_prism(m, tmp_path / "m.nm")
    assert (tmp_path / "m.nm").read_text() == prism_text(m)
    tra, lab = write_explicit(m, tmp_path / "m")
    assert (tra.read_text(), lab.read_text()) == explicit_files(m)


@settings(max_examples=30, deadline=None)
@given(mdps(max_states=5, max_choices=2), st.sampled_from(["F a", "G F a & G F b", "F G a"]))
def test_marks_model_keeps_the_acceptance_probability(m: FiniteMDP, f: str) -> None:
    """Catches: marks moved onto the wrong states (the GF-reachability value would change)."""
    pm = product(m, translate(f))
    mm = marks_model(pm)
    # In the marks model every acceptance set is a state label; its accepting ECs are found
    # by the same machinery with an automaton of G F acc0 & ... over those labels.
    cond = " & ".join(f"G F {a}" for a in mm.aps)
    pm2 = product(mm, translate(cond))
    assert max_acceptance(pm2)[pm2.initial] == pytest.approx(
        max_acceptance(pm)[pm.initial], abs=1e-9
    )


@settings(max_examples=40, deadline=None)
@given(mdps(max_states=6), st.data())
def test_reachable_part_keeps_values(m: FiniteMDP, data: st.DataObject) -> None:
    """Catches: renumbering that sends a choice to the wrong successor."""
    target = np.array(
        data.draw(st.lists(st.booleans(), min_size=m.num_states, max_size=m.num_states))
    )
    sub, old = reachable_part(m)
    assert bool(np.isin(m.initial, old))
    np.testing.assert_allclose(
        max_reachability(sub, target[old]), max_reachability(m, target)[old], atol=1e-12
    )


# ------------------------------------------------------------------ with Storm


@pytest.mark.parametrize("seed", range(3))
def test_round_trip_through_storm_both_formats(seed: int, tmp_path: Path) -> None:
    """Catches: an export Storm reads differently (Pmax of F a must be ltlsynth's)."""
    stormpy = pytest.importorskip("stormpy")
    m = _random_mdp(seed)
    ours = max_reachability(m, (m.labels & 1).astype(bool))[m.initial]
    write_prism(m, tmp_path / "m.nm")
    prog = stormpy.parse_prism_program(str(tmp_path / "m.nm"))
    model = stormpy.build_model(prog)
    r = stormpy.model_checking(model, stormpy.parse_properties('Pmax=? [ F "a" ]', prog)[0])
    assert r.get_value(model.initial_states[0]) == pytest.approx(ours, abs=1e-6)
    tra, lab = write_explicit(m, tmp_path / "m")
    model2 = stormpy.build_model_from_explicit(str(tra), str(lab))
    sub, _ = reachable_part(m)  # the export keeps the reachable states only
    assert model2.nr_states == sub.num_states
    assert model2.nr_choices == sub.num_choices
    r2 = stormpy.model_checking(model2, stormpy.parse_properties('Pmax=? [ F "a" ]')[0])
    assert r2.get_value(sub.initial) == pytest.approx(ours, abs=1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_storm_agrees_on_product_optimum_and_policy(seed: int) -> None:
    """Catches: the product's acceptance or the policy chain exported wrongly."""
    pytest.importorskip("stormpy")
    m = _random_mdp(10 + seed)
    rng = np.random.default_rng(seed)
    for f in ["G F a & G F b", "F G a", "a U (b & X a)"]:
        pm = product(m, translate(f))
        assert storm_acceptance(pm) == pytest.approx(max_acceptance(pm)[pm.initial], abs=1e-5)
        choice = rng.integers(0, np.diff(pm.mdp.row_groups))
        assert storm_acceptance(pm, choice) == pytest.approx(
            policy_probability(pm, choice)[pm.initial], abs=1e-5
        )


def test_storm_value_with_start_distribution_and_binding() -> None:
    """Catches: the shifted start (X φ) or the AP binding applied wrongly."""
    pytest.importorskip("stormpy")
    base = _random_mdp(3, aps=("goal", "bad"))
    start = np.full(base.num_states, 1.0 / base.num_states)
    m = FiniteMDP(
        base.row_groups, base.row_ptr, base.succ, base.prob, base.labels, base.aps, 0, start=start
    )
    from ltlsynth.check.mdp import max_ec_probability

    f = "F x & G !y"
    ours = max_ec_probability(m, translate("F goal & G !bad"))
    theirs = storm_value(m, parse(f), binding={"x": "goal", "y": "bad"})
    assert theirs == pytest.approx(ours, abs=1e-6)
    with pytest.raises(CheckError, match="does not have"):
        storm_value(m, f, binding={"x": "nope", "y": "bad"})


def test_product_export_round_trips_through_storm_files(tmp_path: Path) -> None:
    """Catches: a written product export that Storm reads with another acceptance value."""
    stormpy = pytest.importorskip("stormpy")
    pm = product(_random_mdp(21), translate("G F a & G F b"))
    ex, prop = export_product(pm)
    tra, lab = write_explicit(ex, tmp_path / "p")
    model = stormpy.build_model_from_explicit(str(tra), str(lab))
    r = stormpy.model_checking(model, stormpy.parse_properties(prop)[0])
    assert r.get_value(ex.mdp.initial) == pytest.approx(max_acceptance(pm)[pm.initial], abs=1e-6)
    write_prism(ex, tmp_path / "p.nm")
    prog = stormpy.parse_prism_program(str(tmp_path / "p.nm"))
    model2 = stormpy.build_model(prog)
    r2 = stormpy.model_checking(model2, stormpy.parse_properties(prop, prog)[0])
    assert r2.get_value(model2.initial_states[0]) == pytest.approx(
        max_acceptance(pm)[pm.initial], abs=1e-6
    )


def _chain(m: FiniteMDP, choice: np.ndarray) -> FiniteMDP:
    """The Markov chain of a memoryless policy of ``m`` (one choice per state)."""
    from ltlsynth.check.mdp import _ranges

    rows = m.row_groups[:-1] + choice
    cnt = m.row_ptr[rows + 1] - m.row_ptr[rows]
    ents = _ranges(m.row_ptr[rows], cnt)
    return FiniteMDP(
        np.arange(m.num_states + 1),
        np.concatenate([[0], np.cumsum(cnt)]),
        m.succ[ents],
        m.prob[ents],
        m.labels,
        m.aps,
        m.initial,
    )


@pytest.mark.parametrize("seed", range(3))
def test_policy_value_equals_storm_on_the_traces(seed: int) -> None:
    """Catches: a product that reads letters wrongly, judged by Storm's own automaton.

    A memoryless policy of the MDP, read on the product (the same choice in every automaton
    state): for automata without jumps a product run accepts iff its trace satisfies φ (a
    run that dies has a bad prefix), so the policy's acceptance probability must be Storm's
    ``P=? [φ]`` on the MDP's own chain under that policy, with Storm's own automaton.
    """
    pytest.importorskip("stormpy")
    m = _random_mdp(40 + seed)
    rng = np.random.default_rng(seed)
    for f in ["X a", "X X b", "!b U a", "X (a U b)", "F a & G !b", "G (a -> X b)", "G F a & G F b"]:
        aut = translate(f)
        assert not aut.jumps
        pm = product(m, aut)
        mdp_choice = rng.integers(0, np.diff(m.row_groups))
        choice = np.where(pm.s_of >= 0, mdp_choice[np.maximum(pm.s_of, 0)], 0)
        ours = policy_probability(pm, choice)[pm.initial]
        assert storm_value(_chain(m, mdp_choice), f) == pytest.approx(ours, abs=1e-5), f
