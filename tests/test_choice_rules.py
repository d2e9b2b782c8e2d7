"""The greedy choice's two rules: the idle rule (:mod:`ltlsynth.synth.idle`) and the local
correction (:mod:`ltlsynth.synth.correction`), in the trainer, the policy and its file."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.envs.mars import melas
from ltlsynth.errors import PolicyError
from ltlsynth.policyfile import load_policy, save_policy
from ltlsynth.policyfile.integrity import validate_policy
from ltlsynth.product import Product, RewardConfig
from ltlsynth.synth.correction import CellCorrection, fit_correction
from ltlsynth.synth.idle import BEST, FITTED, WORST, IdleRule, idle_codes, stay_margin
from ltlsynth.synth.lcnfq import Trainer
from ltlsynth.synth.policy import policy_from_nets
from tests.test_lcnfq import FAST, Bridge, bridge_product, reach_avoid


class IdleBridge(Bridge):
    """The bridge, declaring its "stay" (action 2, which never moves) as the idle action."""

    idle_action = 2


def idle_product() -> Product:
    return Product(IdleBridge(), reach_avoid(), reward=RewardConfig())


# ---------------------------------------------------------------------- the idle codes
@settings(max_examples=60, deadline=None)
@given(
    nq=st.integers(1, 5),
    nv=st.integers(1, 6),
    sets=st.integers(1, 3),
    data=st.data(),
)
def test_idle_codes_follow_the_loop_and_its_marks(nq: int, nv: int, sets: int, data) -> None:
    """Every code is what its letter does from its state: a loop with no marks or an edge
    into the sink is WORST, a loop marking every set BEST, anything else FITTED.

    Breaks if a loop marking only some sets of a generalised condition is called BEST (it
    does not close an accepting cycle alone), or if a move to another state is ruled.
    """
    full = (1 << sets) - 1
    delta = np.array(
        data.draw(st.lists(st.integers(-1, nq - 1), min_size=nq * nv, max_size=nq * nv))
    )
    delta = delta.reshape(nq, nv)
    marks = np.array(data.draw(st.lists(st.integers(0, full), min_size=nq * nv, max_size=nq * nv)))
    marks = marks.reshape(nq, nv)
    dead = np.array(data.draw(st.lists(st.booleans(), min_size=nq, max_size=nq)))
    codes = idle_codes(delta, marks, dead, full)
    for q in range(nq):
        for v in range(nv):
            d = int(delta[q, v])
            if d < 0 or dead[d] or (d == q and marks[q, v] == 0):
                want = WORST
            elif d == q and marks[q, v] == full:
                want = BEST
            else:
                want = FITTED
            assert codes[q, v] == want, (q, v, d, marks[q, v])


def test_the_bridge_goal_loop_is_best_and_the_waiting_loop_worst() -> None:
    """On ``F t & G !u``: waiting in q0 off t loops unmarked (WORST); q1 on t loops marked
    (BEST); q0 on t moves to q1 (FITTED).  Breaks if the product's letters are misread."""
    p = idle_product()
    rule = IdleRule.of(p)
    assert rule is not None and rule.idle == 2
    s = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.0]])
    q = np.array([0, 1, 0])
    assert rule.row_codes(s, q).tolist() == [WORST, BEST, FITTED]
    assert IdleRule.of(bridge_product()) is None  # the plain bridge declares no idle action


@settings(max_examples=60, deadline=None)
@given(vals=st.lists(st.floats(-5, 5), min_size=9, max_size=9), best=st.booleans())
def test_the_idle_rule_changes_only_the_idle_column(vals: list[float], best: bool) -> None:
    """WORST makes the idle action lose to every valid other action; FITTED rows are kept;
    the other columns never change.  Breaks if the rule touches a move's value or lets a
    WORST idle win."""
    p = idle_product()
    rule = IdleRule(p, 2, stay_margin=0.0 if best else None)
    v = torch.tensor(vals, dtype=torch.float64).reshape(3, 3)
    s = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.0]])
    q = np.array([0, 1, 0])
    out = rule.apply(v, s, q)
    torch.testing.assert_close(out[:, :2], v[:, :2])
    assert int(out[0].argmax()) != 2  # waiting off t: never idle
    torch.testing.assert_close(out[2], v[2])  # q0 on t: the letter moves q, fitted value
    if best:
        assert int(out[1].argmax()) == 2
    else:
        torch.testing.assert_close(out[1], v[1])


@settings(max_examples=80, deadline=None)
@given(x=st.floats(3.0, 6.0), margin=st.floats(0.0, 1.0))
def test_the_stay_margin_takes_the_idle_action_only_clear_of_every_label_change(
    x: float, margin: float
) -> None:
    """On the bridge, idling at ``(x, 0)`` in q1 (on t) loops marked.  With a stay margin
    it is BEST exactly where ``x - margin >= 3`` (t does not end within the margin) and
    ``margin < 0.5`` (u does not begin within it), else FITTED.  Breaks if the probes miss a
    direction, or the margin is ignored (a run at a region's rim idles out of it)."""
    rule = IdleRule(idle_product(), 2, stay_margin=margin)
    code = int(rule.row_codes(np.array([[x, 0.0]]), np.array([1]))[0])
    assert code == (BEST if x - margin >= 3.0 and margin < 0.5 else FITTED)
    v = torch.tensor([[1.0, 2.0, 0.0]], dtype=torch.float64)  # "dash" valued highest
    chosen = int(rule.apply(v, np.array([[x, 0.0]]), np.array([1])).argmax())
    assert chosen == (2 if code == BEST else 1)


def test_the_stay_margin_holds_the_rovers_idle_drift_over_the_horizon() -> None:
    """2000 rovers idle 300 steps at Melas's target 2; the walk of the stay jitter leaves
    the disc of radius :func:`stay_margin` around its start (checked along both axes and
    the diagonals, as the probes are) in at most 2 runs (expected: 0.3).  Breaks if the
    margin is computed from the jitter wrongly (e.g. without the square root's factor)."""
    env = melas()
    assert env.idle_action is not None and env.idle_jitter == pytest.approx(0.02)
    m = stay_margin(env.idle_jitter, 300)
    assert m == pytest.approx(2 * 0.02 * np.sqrt(300))
    rng = np.random.default_rng(7)
    start = np.array([[300.0, 150.0]])
    s = np.repeat(start, 2000, axis=0)
    stay = np.full(2000, env.idle_action)
    dirs = np.array([[1, 0], [0, 1], [1, 1], [1, -1]]) / np.array([[1], [1], [2**0.5], [2**0.5]])
    far = np.zeros(2000, dtype=bool)
    for _ in range(300):
        s = env.step_batch(s, stay, rng)
        far |= (np.abs((s - start) @ dirs.T) > m).any(axis=1)
    assert int(far.sum()) <= 2
    with pytest.raises(ValueError, match="jitter"):
        stay_margin(float("nan"), 300)


def _idle_policy_dict(margin) -> dict:
    p = idle_product()
    tr = Trainer(p, dataclasses.replace(FAST, seed=3))
    d = policy_from_nets(tr.nets, p, idle_rule=True, stay_margin=0.25).to_dict()
    d["idle_rule"] = dict(d["idle_rule"], stay_margin=margin)
    return d


def test_the_stay_margin_survives_the_policy_file_and_a_bad_one_is_refused(tmp_path) -> None:
    """The file keeps the margin (the bound policy idles on t clear of it, moves within it);
    a margin that is negative, not finite, or not a number is refused by the loader and by
    ``validate_policy``.  Breaks if the margin is dropped on save (the loaded policy would
    choose differently from the trained one) or a hostile value reaches the rule."""
    p = idle_product()
    tr = Trainer(p, dataclasses.replace(FAST, seed=3))
    with torch.no_grad():
        tr.nets.b2[1, 2] = -1e3  # the fitted "stay" in q1 is worst
    pol = policy_from_nets(tr.nets, p, idle_rule=True, stay_margin=0.25)
    path = tmp_path / "p.pt"
    save_policy(pol, path)
    back = load_policy(path).bind(p)
    assert back.idle_stay_margin == 0.25
    s, q = np.array([[3.5, 0.0], [3.1, 0.0]]), np.array([1, 1])
    acts = back.act(s, q)
    assert acts[0] == 2 and acts[1] != 2
    np.testing.assert_array_equal(acts, pol.act(s, q))
    for bad in (-1.0, float("nan"), float("inf"), "far", True):
        d = _idle_policy_dict(bad)
        with pytest.raises(PolicyError, match=r"stay.margin"):
            validate_policy(d, "x", check_automaton=False)
        with pytest.raises(PolicyError, match=r"stay.margin"):
            type(pol).from_dict(d, "x")
    with pytest.raises(PolicyError, match=r"stay.margin"):
        dataclasses.replace(pol, idle_action=None)


def test_a_policy_with_the_idle_rule_refuses_to_act_unbound_and_survives_its_file(tmp_path) -> None:
    """The rule reads the env's labels, so an unbound policy must not guess; the file keeps
    the idle action, and binding to an env with another idle action is refused."""
    p = idle_product()
    tr = Trainer(p, dataclasses.replace(FAST, idle_choice=True, seed=3))
    pol = policy_from_nets(tr.nets, p, idle_rule=True)
    s, q = np.array([[0.0, 0.0]]), np.array([0])
    assert pol.act(s, q)[0] != 2
    path = tmp_path / "p.pt"
    save_policy(pol, path)
    back = load_policy(path)
    assert back.idle_action == 2
    with pytest.raises(PolicyError, match="bind"):
        back.act(s, q)
    back.bind(p)
    np.testing.assert_array_equal(back.act(s, q), pol.act(s, q))
    with pytest.raises(PolicyError, match="declares none"):
        back.bind(bridge_product())


def test_idle_choice_never_stalls_on_the_waiting_loop() -> None:
    """The trainer's greedy choice with ``idle_choice`` never idles off t in q0, whatever
    the fitted idle column says.  Breaks if the trainer's chooser ignores the rule."""
    p = idle_product()
    tr = Trainer(p, dataclasses.replace(FAST, idle_choice=True, seed=5))
    with torch.no_grad():
        tr.nets.b2[0, 2] = 1e3  # an absurdly overvalued "stay" in q0
    s = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert (tr.greedy()(s, np.zeros(3, dtype=np.int64)) != 2).all()
    plain = Trainer(p, dataclasses.replace(FAST, seed=5, idle_choice=False))
    with torch.no_grad():
        plain.nets.b2[0, 2] = 1e3
    assert (plain.greedy()(s, np.zeros(3, dtype=np.int64)) == 2).all()


# ---------------------------------------------------------------------- the correction
@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 60),
    prior=st.sampled_from([0.0, 1.0, 5.0]),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_correction_is_the_shrunk_mean_residual_of_each_cell(
    n: int, prior: float, seed: int
) -> None:
    """At any state of a cell, ``corr(q, a)`` is ``Σ w·res / (Σ w + λ)`` over that cell's rows
    of ``(q, a)``, and 0 for a pair with no row.  Breaks on a wrong cell index, a row
    counted in the wrong cell or action, or a shrinkage that is not n / (n + λ)."""
    rng = np.random.default_rng(seed)
    low, high, cell = np.array([0.0, -1.0]), np.array([4.0, 1.0]), 0.5
    s = rng.uniform(low, high, size=(n, 2))
    a = rng.integers(0, 3, size=n)
    states = np.array([0, 2])
    res = rng.normal(size=(2, n))
    w = (rng.random((2, n)) < 0.8).astype(float)
    corr = fit_correction(
        low=low,
        high=high,
        cell=cell,
        num_q=3,
        num_env_actions=3,
        states=states,
        s=s,
        a=a,
        residual=res,
        weight=w,
        prior=prior,
    )
    if not w.any():
        assert corr is None
        return
    assert corr is not None
    cells = np.floor((s - low) / cell).astype(int)
    probe = rng.integers(0, n)
    got = corr.lookup(s[probe : probe + 1].repeat(3, 0), np.array([0, 1, 2]))
    same = (cells == cells[probe]).all(axis=1)
    for row, q in enumerate((0, 1, 2)):
        for act in range(3):
            if q == 1:
                want = 0.0  # no rows read from q = 1
            else:
                k = int(np.flatnonzero(states == q)[0])
                sel = same & (a == act)
                tot = float(w[k, sel].sum())
                want = float((w[k, sel] * res[k, sel]).sum()) / (tot + prior) if tot > 0 else 0.0
            assert got[row, act] == pytest.approx(want, rel=1e-5, abs=1e-6)


def _correction() -> CellCorrection:
    corr = fit_correction(
        low=np.zeros(2),
        high=np.array([3.0, 1.0]),
        cell=1.0,
        num_q=2,
        num_env_actions=3,
        states=np.array([0, 1]),
        s=np.array([[0.2, 0.1], [2.5, 0.4]]),
        a=np.array([0, 2]),
        residual=np.array([[-0.5, 0.25], [0.1, -0.3]]),
        weight=np.ones((2, 2)),
        prior=1.0,
    )
    assert corr is not None
    return corr


def test_the_correction_survives_the_policy_file_and_steers_the_choice(tmp_path) -> None:
    """A policy's correction is written, checked and read back exactly, and ``act`` adds it
    to the nets' values.  Breaks if the file drops it or the policy ignores it."""
    p = bridge_product()
    tr = Trainer(p, dataclasses.replace(FAST, seed=1))
    s, q = np.array([[0.2, 0.1]]), np.array([0])
    plain = policy_from_nets(tr.nets, p)
    vals = plain.values(s, q)[0]
    big = _correction()
    # push the plain choice's rival ahead by more than the gap
    first = int(np.argmax(vals))
    other = (first + 1) % 3
    big.values = big.values.copy()
    key = np.flatnonzero(big.keys == 0 * big.cells + big.cell_index(s)[0])
    big.values[key, other] = float(vals[first] - vals[other]) + 1.0
    pol = policy_from_nets(tr.nets, p, correction=big)
    assert pol.act(s, q)[0] == other and plain.act(s, q)[0] == first
    path = tmp_path / "c.pt"
    save_policy(pol, path)
    back = load_policy(path)
    assert back.correction is not None
    np.testing.assert_array_equal(back.correction.keys, big.keys)
    np.testing.assert_array_equal(back.correction.values, big.values)
    assert back.act(s, q)[0] == other


def _flip(d: dict) -> None:
    d["keys"] = d["keys"].flip(0)


def _beyond(d: dict) -> None:
    d["keys"] = d["keys"].clone()
    d["keys"][-1] = 10**12


def _nan(d: dict) -> None:
    d["values"] = torch.full_like(d["values"], float("nan"))


def _narrow(d: dict) -> None:
    d["values"] = d["values"][:, :2].contiguous()


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (_flip, "increase strictly"),
        (_beyond, "increase strictly"),
        (_nan, "finite"),
        (_narrow, "shape"),
        (lambda d: d.update(dims=[2**40, 2**40]), "too large"),
        (lambda d: d.update(cell=-1.0), "positive"),
        (lambda d: d.update(low=[0.0]), "low must list"),
        (lambda d: d.update(num_q=7), "num_q"),
        (lambda d: d.update(keys=d["keys"].float()), "int64"),
    ],
)
def test_a_malformed_correction_is_refused(change, why: str) -> None:
    """Every declared size and value of a policy file's correction is checked.  Breaks if a
    hostile file can make the lookup index out of range, allocate a huge grid, or act on NaN."""
    d = _correction().to_plain()
    CellCorrection.from_plain(d, state_dim=2, num_q=2, num_env_actions=3, source="x")  # sound
    change(d)
    with pytest.raises(PolicyError, match=why):
        CellCorrection.from_plain(d, state_dim=2, num_q=2, num_env_actions=3, source="x")


def test_the_trainer_keeps_the_corrected_candidate_only_when_it_wins() -> None:
    """With ``correct_cell`` a cycle whose plain choice fails a test run also judges the
    corrected choice on the same runs; it becomes the candidate only when it succeeds more
    often, both candidates' env steps are counted, and collection and fit never read it.
    Breaks if a losing rival replaces the plain choice, its steps go uncounted, or the
    correction or the idle rule leaks into the nets."""
    p = idle_product()
    cfg = dataclasses.replace(
        FAST, seed=2, correct_cell=1.0, idle_choice=True, cycles=6, stop_after_perfect=None
    )
    tr = Trainer(p, cfg)
    base = Trainer(p, dataclasses.replace(cfg, correct_cell=None))  # the idle rule only
    bare = Trainer(p, dataclasses.replace(cfg, correct_cell=None, idle_choice=False))
    rivals = 0
    prev_t = prev_b = 0
    while not (tr.finished or base.finished or bare.finished):
        r, b = tr.step(), base.step()
        bare.step()
        for other in (base, bare):
            for x, y in zip(tr.nets.parameters(), other.nets.parameters(), strict=True):
                torch.testing.assert_close(x, y, rtol=0, atol=0)
        steps_t, steps_b = r.eval_steps - prev_t, b.eval_steps - prev_b
        prev_t, prev_b = r.eval_steps, b.eval_steps
        plain_failed = b.test_count == cfg.test_runs and b.success_rate < 1.0
        if not plain_failed:
            assert not r.corrected and steps_t == steps_b and r.score == b.score
            continue
        rivals += 1
        if r.corrected:
            assert r.test_count > cfg.test_runs or r.success_rate > b.success_rate
        else:
            assert steps_t > steps_b and r.score == b.score  # the losing rival's runs count
    assert rivals > 0, "no cycle judged the rival: the test checks nothing"
    kept = tr.history[tr.best_cycle]
    assert (tr.best_correction is not None) == kept.corrected


def test_the_summary_and_the_progress_line_say_when_the_choice_is_corrected() -> None:
    """``--json``'s ``choice`` and the progress line name the corrected choice exactly when
    the kept candidate (or the cycle's) is the corrected one.  Breaks if a user cannot tell
    that the policy file's choice is not the nets' own argmax."""
    from ltlsynth.cli.synth_cmd import _progress_line
    from ltlsynth.pipeline import summary

    p = bridge_product()
    tr = Trainer(p, dataclasses.replace(FAST, seed=4, cycles=1))
    rec = tr.step()
    assert summary(tr)["choice"] == ("corrected" if rec.corrected else "plain")
    tr.best_correction = _correction()
    assert summary(tr)["choice"] == "corrected"
    tr.best_correction = None
    assert summary(tr)["choice"] == "plain"
    on = dataclasses.replace(rec, corrected=True)
    off = dataclasses.replace(rec, corrected=False)
    assert _progress_line(on, tr.config).endswith("(corrected choice)")
    assert "corrected" not in _progress_line(off, tr.config)
