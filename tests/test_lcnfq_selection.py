"""Issue 11's LCNFQ changes: fresh test runs and their confirmation, the Wilson ranking of the
kept policy, restarting hopeless exploration runs, and the twin nets of clipped double Q."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.automata.automaton import Automaton, Edge
from ltlsynth.product import Product, RewardConfig
from ltlsynth.synth.experience import ExperienceSet, collect_episodes, hopeless_letters
from ltlsynth.synth.lcnfq import LcnfqConfig, Trainer, rollout, wilson_lower
from tests.test_lcnfq import FAST, Bridge, bridge_product

# letters over aps (t, u): bit0 = t, bit1 = u; a guard has bit v set iff letter v satisfies it
NONE, T, U, TU = 1 << 0b00, 1 << 0b01, 1 << 0b10, 1 << 0b11


class Cliff(Bridge):
    """The bridge, but t is "at x >= 3 and on the bridge": a fallen run never reads ``{t, u}``."""

    ref = "tests:cliff"

    def labels_batch(self, s: np.ndarray) -> np.ndarray:
        on = s[:, 1] < 0.5
        return np.stack([(s[:, 0] >= 3) & on, ~on], axis=1)


class Landed(Bridge):
    """The bridge with every run starting at x = 3 (inside t): "stay" always succeeds."""

    ref = "tests:landed"

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.tile(np.array([3.0, 0.0]), (n, 1))


def reach_stay_trap() -> Automaton:
    """``F t & G (t -> G t)``-like with the unsafe trap of the rover specs.

    q0 waits; on t it enters q1 (accepting while not u); on u it enters q2, a trap that
    loops on u and leaves only on ``{t, u}`` (so q2 is not structurally dead, as the rover's
    trap states are not: their way out needs a letter the map never shows).
    """
    return Automaton(
        aps=("t", "u"),
        num_states=3,
        initial=(0,),
        edges=(
            Edge(0, NONE, 0),
            Edge(0, T, 1),
            Edge(0, U, 2),
            Edge(1, NONE | T, 1, frozenset({0})),
            Edge(2, U, 2),
            Edge(2, TU, 1),
        ),
        num_sets=1,
        accepting_part=frozenset({1}),
    )


def trap_product() -> Product:
    return Product(Cliff(), reach_stay_trap(), reward=RewardConfig())


# ---------------------------------------------------------------------- hopeless letters
def test_hopeless_letters_mark_the_trap_once_the_goal_has_been_seen() -> None:
    """The unsafe letter is hopeless (only the trap q2 reads it); the others are not.

    Breaks if a trap with a structural way out (on the unseen ``{t, u}``) is kept alive, or
    if a letter that a live state can read (``{}``, ``{t}``) is declared hopeless.
    """
    p = trap_product()
    assert not bool(np.asarray(p.dead)[2])  # structurally alive: the trap is no sink
    seen = np.array([True, True, True, False])  # {}, {t}, {u}
    assert hopeless_letters(p, seen).tolist() == [False, False, True, False]
    # once {t, u} has been read the trap has a way out, and nothing is hopeless
    assert not hopeless_letters(p, np.ones(4, dtype=bool)).any()


def test_nothing_is_hopeless_before_any_reward_was_seen() -> None:
    """Before an accepting edge is reachable on seen letters, the initial state itself is
    hopeless by the definition; restarting then would end every run, so nothing is.

    Breaks if ``collect_episodes`` would restart every run from the first step.
    """
    p = trap_product()
    assert not hopeless_letters(p, np.array([True, False, True, False])).any()


def test_restarted_runs_spend_the_round_on_live_states() -> None:
    """With ``restart`` no row leaves an unsafe state, and the round still takes
    ``episodes x length`` steps (fallen runs are replaced by fresh ones).

    Breaks if fallen runs keep filling E with trap rows (the sample budget lost to runs that
    can no longer succeed), or if a restarted run stops collecting.
    """
    p = trap_product()
    restart = hopeless_letters(p, np.array([True, True, True, False]))
    counts = {}
    for flag in (False, True):
        e = ExperienceSet(2)
        added = collect_episodes(
            p, e, episodes=16, length=20, epsilon=1.0, values=None,
            rng=np.random.default_rng(4), restart=restart if flag else None,
        )  # fmt: skip
        in_trap = int((e.q == 2).sum())
        counts[flag] = (added, in_trap)
    (plain_added, plain_trap), (re_added, re_trap) = counts[False], counts[True]
    assert plain_trap > 50  # random runs fall and then sit in the trap
    assert re_trap == 0
    assert re_added == 16 * 20 >= plain_added


def test_trainer_restarts_only_when_asked() -> None:
    """``restart_hopeless`` is what turns the restarts on (the letters come from E)."""
    p = trap_product()
    for flag in (False, True):
        cfg = LcnfqConfig(**{**FAST.to_dict(), "restart_hopeless": flag, "cycles": 3})
        tr = Trainer(p, cfg)
        for _ in range(3):
            tr.step()
        rows_in_trap = int((tr.experience.q == 2).sum())
        # cycle 0 cannot restart (nothing seen yet); later cycles add no trap rows
        first = tr.history[0].samples
        later_trap = int((tr.experience.q[first:] == 2).sum())
        if flag:
            assert later_trap == 0
        else:
            assert rows_in_trap > later_trap > 0


# ---------------------------------------------------------------------- fresh test runs
def test_every_cycle_draws_its_own_test_runs() -> None:
    """Nets that never change (no fit epochs) are judged on new runs every cycle.

    Zero-initialised nets choose "right" everywhere, which succeeds with probability 0.729;
    judged on the same 20 runs every cycle the rate would be the same in every cycle.
    """
    cfg = LcnfqConfig(**{**FAST.to_dict(), "epochs": 0, "cycles": 6, "patience": 99})
    tr = Trainer(bridge_product(), cfg)
    res = tr.run()
    rates = {r.success_rate for r in res.history}
    assert len(rates) > 1
    assert all(r.test_count == cfg.test_runs for r in res.history if r.success_rate < 1.0)


def test_a_perfect_screen_is_confirmed_on_more_runs_and_counted() -> None:
    """A policy that passes all test runs gets ``confirm_runs`` more, and their env steps count.

    Breaks if the confirmation is skipped (a 96 % policy would stop training after 20 lucky
    runs) or if its environment steps go unreported.
    """
    p = Product(Landed(), bridge_product().automaton, reward=RewardConfig())
    stay = list(Landed.actions).index("stay")
    cfg = LcnfqConfig(**{**FAST.to_dict(), "test_runs": 5, "confirm_runs": 30, "seed": 1})
    tr = Trainer(p, cfg)
    tr.greedy = lambda nets=None, correction=None: lambda s, q: np.full(len(q), stay)  # type: ignore[method-assign]
    res = tr._evaluate()
    assert res.success.size == 35 and bool(res.success.all())
    assert res.steps == 35 * cfg.horizon
    tr.config = cfg.replace(confirm_runs=None)
    assert tr._evaluate().success.size == 5


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 400), st.data(), st.floats(0.5, 3.0))
def test_wilson_lower_bound_ranks_more_evidence_higher(
    n: int, data: st.DataObject, z: float
) -> None:
    """The bound lies in [0, rate], grows with successes, and with runs at the same rate.

    Breaks if the kept policy is ranked by the raw rate (20 of 20 over 119 of 120) or if
    the bound leaves [0, 1].
    """
    k = data.draw(st.integers(0, n))
    lb = wilson_lower(k, n, z)
    assert 0.0 <= lb <= k / n + 1e-12
    if k < n:
        assert wilson_lower(k + 1, n, z) >= lb
    if z > 0 and k > 0:
        assert wilson_lower(2 * k, 2 * n, z) > lb
    assert wilson_lower(0, 0, z) == 0.0


def test_confirmed_evidence_outranks_a_lucky_screen() -> None:
    """The ranking the trainer keeps by: 119 of 120 beats 20 of 20, which beats 19 of 20."""
    z = LcnfqConfig().confidence_z
    assert wilson_lower(119, 120, z) > wilson_lower(20, 20, z) > wilson_lower(19, 20, z)


# ---------------------------------------------------------------------- twin nets
def test_twin_targets_bootstrap_from_the_smaller_of_the_two_nets() -> None:
    """With ``twin`` the bootstrapped value is the min of both nets at the first's argmax.

    Breaks if the twin is ignored (targets as high as the single net's max) or if it takes
    its own argmax (the max of the smaller net, not clipped double Q).
    """
    p = bridge_product()
    cfg = LcnfqConfig(**{**FAST.to_dict(), "twin": True, "zero_init": False})
    tr = Trainer(p, cfg)
    assert tr.twin is not None
    s = torch.rand(50, 2) * torch.tensor([3.0, 1.0])
    got = tr._max_valid_all(s)
    with torch.no_grad():
        first, second = tr.nets.forward_all(s), tr.twin.forward_all(s)
        mask = tr.mask_t[:, None, :].expand_as(first)
        a = torch.where(mask, first, torch.full_like(first, -math.inf)).argmax(dim=2, keepdim=True)
        want = tr.nets.to_value(torch.minimum(first.gather(2, a), second.gather(2, a)).squeeze(2))
        single = tr.nets.to_value(
            torch.where(mask, first, torch.full_like(first, -math.inf)).amax(2)
        )
    assert torch.allclose(got, want)
    assert bool((got <= single + 1e-6).all()) and bool((got < single - 1e-4).any())


def test_twin_training_is_reproducible_and_resumable() -> None:
    """The twin's weights come from the seed, and a snapshot resumes to the same weights."""
    cfg = LcnfqConfig(**{**FAST.to_dict(), "twin": True, "cycles": 4, "patience": 99})
    a = Trainer(bridge_product(), cfg)
    a.step()
    snap = copy.deepcopy(a.state_dict())  # as written to disk (the live tensors move on)
    a.step()
    b = Trainer(bridge_product(), cfg)
    b.load_state_dict(snap)
    b.step()
    assert a.twin is not None and b.twin is not None
    for k, v in a.twin.state_dict().items():
        assert torch.equal(v, b.twin.state_dict()[k])
    for k, v in a.nets.state_dict().items():
        assert torch.equal(v, b.nets.state_dict()[k])
    with pytest.raises(KeyError):  # a snapshot without the twin cannot resume a twin run
        Trainer(bridge_product(), cfg).load_state_dict(
            {k: v for k, v in snap.items() if k != "twin"}
        )


# ---------------------------------------------------------------------- the benchmark driver
def _bench() -> object:
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "lcnfq_mars.py"
    spec = importlib.util.spec_from_file_location("lcnfq_mars_bench", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_config_overrides_parse_literals_and_refuse_unknown_keys() -> None:
    """``--config KEY=VALUE`` reaches LcnfqConfig typed; a typo is refused, not ignored."""
    bench = _bench()
    got = bench.parse_overrides(["twin=True", "fit_clip=1.0", "fit_space=log"])  # type: ignore[attr-defined]
    assert got == {"twin": True, "fit_clip": 1.0, "fit_space": "log"}
    with pytest.raises(SystemExit, match="twinn"):
        bench.parse_overrides(["twinn=True"])  # type: ignore[attr-defined]


def test_bench_per_seed_table_marks_and_counts_the_seeds_below_the_threshold() -> None:
    bench = _bench()
    row = {"samples": 10, "env_steps": 20, "cycles": 3, "seconds": 1.0, "cpu": 0.5, "stop": "x"}
    per = [{**row, "seed": 0, "success": 1.0}, {**row, "seed": 1, "success": 0.97}]
    text = bench.per_seed_table("exp1", per, 0.99)  # type: ignore[attr-defined]
    assert "| 1 | **97 %** |" in text and "| 0 | 100 % |" in text
    assert "1 of 2 seeds reach >= 99 %" in text


# ---------------------------------------------------------------------- patience and budget
def test_patience_waits_for_the_sample_budget_when_asked() -> None:
    """With ``patience_after_budget`` no-improvement never stops a run that can still collect.

    Breaks if the flag is ignored (patience 1 would stop the bridge within a few cycles),
    or if it also holds back the rule once the budget is spent (then it must act exactly
    as without the flag).
    """
    base: dict[str, Any] = {**FAST.to_dict(), "patience": 1, "cycles": 6}
    base["stop_after_perfect"] = None
    open_budget = LcnfqConfig(**{**base, "patience_after_budget": True, "max_samples": 10**6})
    res = Trainer(bridge_product(), open_budget).run()
    assert len(res.history) == 6 and res.stop_reason.startswith("cycle budget")
    plain = Trainer(bridge_product(), LcnfqConfig(**{**base, "max_samples": 50})).run()
    spent = LcnfqConfig(**{**base, "max_samples": 50, "patience_after_budget": True})
    waited = Trainer(bridge_product(), spent).run()
    assert plain.stop_reason.startswith("no improvement")
    assert [r.to_dict() | {"seconds": 0} for r in waited.history] == [
        r.to_dict() | {"seconds": 0} for r in plain.history
    ]


# ---------------------------------------------------------------------- stopping the confirmation
class Shaky(Landed):
    """Landed, but "dash" falls off the bridge (u, the sink of ``F t & G !u``) half the time."""

    ref = "tests:shaky"

    def step_batch(self, s: np.ndarray, a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        s = s.copy()
        u = rng.random(len(a))
        s[(a == 1) & (u < 0.5), 1] = 1.0
        return s


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), runs=st.integers(1, 40))
def test_rollout_stopped_at_the_first_failure_is_the_full_rollout_cut_there(
    seed: int, runs: int
) -> None:
    """``stop_at_failure`` returns exactly the runs of the full rollout that died first, and
    the steps taken up to that step; with no death it is the full rollout.

    Breaks if the early stop counts unfinished runs as failures or successes, miscounts the
    environment steps it saved, or draws differently from the full rollout before the stop.
    """
    p = bridge_product()
    right = list(Bridge.actions).index("right")

    def choose(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.full(len(q), right)

    full = rollout(p, choose, runs, 6, np.random.default_rng(seed))
    cut = rollout(p, choose, runs, 6, np.random.default_rng(seed), stop_at_failure=True)
    died = full.died_at >= 0
    assert (full.died_at >= 0).tolist() == (~full.alive).tolist()
    if not died.any():
        assert cut.success.tolist() == full.success.tolist() and cut.steps == full.steps
        return
    k = int(full.died_at[died].min())
    first = full.died_at == k
    assert cut.success.size == int(first.sum()) and not cut.success.any()
    assert cut.died_at.tolist() == [k] * int(first.sum())
    # every run took k + 1 steps, except those that died before (none did: k is the first)
    assert cut.steps == runs * (k + 1) <= full.steps


def test_confirm_stop_ends_the_confirmation_at_its_first_failed_run() -> None:
    """A candidate that passes the screen and then fails is judged on the screen plus the
    runs that failed first, for fewer env steps; ``confirm_stop`` off judges all of them.

    Breaks if a failed confirmation still runs to the horizon, if the failure is dropped
    from the evidence (the candidate would look perfect), or if the screen is cut short.
    """
    p = Product(Shaky(), bridge_product().automaton, reward=RewardConfig())
    stay, dash = list(Shaky.actions).index("stay"), list(Shaky.actions).index("dash")
    cfg = LcnfqConfig(**{**FAST.to_dict(), "test_runs": 5, "confirm_runs": 30, "seed": 2})
    outcome = {}
    for flag in (False, True):
        tr = Trainer(p, cfg.replace(confirm_stop=flag))

        def choose(s: np.ndarray, q: np.ndarray, calls: list[int] = [0]) -> np.ndarray:  # noqa: B006
            calls[0] += 1  # the screen takes `horizon` calls; the confirmation dashes
            return np.full(len(q), stay if calls[0] <= cfg.horizon else dash)

        tr.greedy = lambda nets=None, correction=None, c=choose: c  # type: ignore[method-assign,misc]
        outcome[flag] = tr._evaluate()
    full, cut = outcome[False], outcome[True]
    assert full.success.size == 35 and full.success[:5].all() and not full.success[5:].all()
    assert cut.success[:5].all() and not cut.success[5:].any()
    first = full.died_at[5:] == full.died_at[5:][full.died_at[5:] >= 0].min()
    assert cut.success.size == 5 + int(first.sum())
    assert cut.steps < full.steps and cut.steps >= 5 * cfg.horizon


# ---------------------------------------------------------------------- the floor fit
@settings(max_examples=60, deadline=None)
@given(
    q=st.floats(0.0, 10.0),
    y=st.one_of(st.just(0.0), st.floats(0.0, 10.0)),
    c=st.sampled_from([0.01, 0.1]),
)
def test_floor_fit_pulls_hard_on_worthless_targets_only(q: float, y: float, c: float) -> None:
    """``fit_space="floor"``: a target worth at most c is fitted in log space, any other by
    the relative error, and an overestimated zero target's residual grows with the value.

    Breaks if the floor case leaks into positive targets (the relative fit's mean-seeking
    lost: Exp 2's backups shrink) or if a trap row's pull stays bounded by 1, as the
    relative error's does (the cause of Exp 1's deaths at the ridge's tip).
    """
    from ltlsynth.synth.qnets import QNets

    nets = QNets(1, 2, 3, value_map="log", value_offset=c)
    z = torch.log(torch.tensor([q + c], dtype=torch.float64))
    t = torch.tensor([y], dtype=torch.float64)
    rel = float(nets.fit_error(z, t))
    nets.floor_fit = True
    got = float(nets.fit_error(z, t))
    if y <= c:
        assert got == pytest.approx(math.log((q + c) / (y + c)), abs=1e-9)
    else:
        assert got == pytest.approx(rel, abs=1e-12)
    if y == 0.0 and q > 2 * math.e * c:
        assert abs(rel) <= 1.0 < got  # bounded by 1 in the relative fit; not in the floor fit


# ---------------------------------------------------------------------- the exam at the stop
class Slip(Landed):
    """Landed, but "dash" (action 1) falls off (into u, the sink) with probability 1/2."""

    ref = "tests:slip"

    def step_batch(self, s: np.ndarray, a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = super().step_batch(s, a, rng)
        out[(a == 1) & (rng.random(len(a)) < 0.5), 1] = 1.0
        return out


def _marked(state: dict[str, torch.Tensor], mark: float) -> dict[str, torch.Tensor]:
    return {k: (torch.full_like(v, mark) if k == "b2" else v.clone()) for k, v in state.items()}


def test_the_exam_catches_a_lucky_candidate_and_keeps_the_next_best() -> None:
    """Two cycles passed all 120 of their runs; the later (kept on ties) "dashes" and dies in
    half of its runs.  The exam catches it, counts its failure, and keeps the earlier one
    after it passes its own exam; the exam's env steps are counted.  Breaks if the kept
    candidate is not examined, a failed exam does not demote it, or its steps go uncounted."""
    from ltlsynth.synth.lcnfq import CycleRecord
    from tests.test_lcnfq import reach_avoid

    p = Product(Slip(), reach_avoid(), reward=RewardConfig())
    cfg = LcnfqConfig(**{**FAST.to_dict(), "exam_runs": 50, "seed": 1})
    tr = Trainer(p, cfg)
    base = tr.nets.state_dict()
    z = cfg.confidence_z

    def rec(c: int, ok: int, n: int) -> CycleRecord:
        return CycleRecord(c, 0, 0.0, 0.0, ok / n, 0.0, 0.0, 10, 10, n, wilson_lower(ok, n, z))

    tr.history = [rec(0, 120, 120), rec(1, 120, 120), rec(2, 19, 20)]
    tr.pool = {c: (_marked(base, float(c)), None) for c in range(3)}
    tr.perfect_cycles = 2
    dash, stay = 1, list(Slip.actions).index("stay")

    def greedy(nets: Any = None, correction: object = None) -> Any:
        bad = float(nets.b2.detach().flatten()[0]) == 1.0
        return lambda s, q: np.full(len(q), dash if bad else stay)

    tr.greedy = greedy  # type: ignore[method-assign]
    tr._exam()
    h = {r.cycle: r for r in tr.history}
    assert tr.best_cycle == 0 and float(tr.best_nets.b2.detach().flatten()[0]) == 0.0
    assert 1 <= h[1].exam_runs <= 50 and h[1].success_rate < 1.0
    assert (h[0].exam_runs, h[0].test_count, h[0].success_rate) == (50, 170, 1.0)
    assert h[2].exam_runs == 0  # an imperfect candidate is never examined
    assert tr.perfect_cycles == 1
    assert h[2].eval_steps >= 10 + 50 * cfg.horizon  # the last record carries the exam steps
    assert h[2].env_steps == h[2].eval_steps  # both grew by the exam's steps


def test_a_stop_examines_the_kept_candidate_and_the_result_counts_it() -> None:
    """On Landed every action succeeds: the first cycle is perfect, training stops, and the
    kept candidate takes the exam; its runs are in the record, the result's env steps and the
    pipeline's summary.  With ``exam_runs=None`` nothing is examined or pooled.  Breaks if the
    exam is skipped on a stop or its runs are not reported."""
    from ltlsynth.pipeline import summary

    p = Product(Landed(), bridge_product().automaton, reward=RewardConfig())
    cfg = LcnfqConfig(**{**FAST.to_dict(), "stop_after_perfect": 1, "exam_runs": 40, "seed": 2})
    tr = Trainer(p, cfg)
    res = tr.run()
    kept = res.history[res.best_cycle]
    assert kept.exam_runs == 40 and kept.test_count == cfg.test_runs + 100 + 40
    runs = kept.test_count
    assert res.env_steps == res.samples + runs * cfg.horizon
    assert summary(tr)["exam_runs"] == 40 and summary(tr)["test_runs"] == runs
    off = Trainer(p, cfg.replace(exam_runs=None))
    res_off = off.run()
    assert not off.pool and res_off.history[res_off.best_cycle].exam_runs == 0
    assert res_off.env_steps == res.env_steps - 40 * cfg.horizon


def test_the_exam_pool_survives_a_checkpoint_and_a_bad_one_is_refused() -> None:
    """The pool's nets and cycles come back from ``state_dict``; a pool entry with a foreign
    key is refused by ``validate_checkpoint``.  Breaks if a resumed run could keep a candidate
    whose nets were lost, or a hostile checkpoint could smuggle a field in."""
    from ltlsynth.errors import PolicyError
    from ltlsynth.policyfile.integrity import validate_checkpoint
    from ltlsynth.synth.policy import policy_from_nets

    p = bridge_product()
    cfg = LcnfqConfig(**{**FAST.to_dict(), "cycles": 3})
    tr = Trainer(p, cfg)
    tr.step()
    tr.step()
    snap = copy.deepcopy(tr.state_dict())
    back = Trainer(p, cfg)
    back.load_state_dict(snap)
    assert set(back.pool) == set(tr.pool) == {0, 1}
    for c in tr.pool:
        for k, v in tr.pool[c][0].items():
            assert torch.equal(v, back.pool[c][0][k])
    ckpt = {"trainer": snap, "policy": policy_from_nets(tr.nets, p).to_dict()}
    validate_checkpoint(ckpt, "x")
    snap["pool"][0]["code"] = "import os"
    with pytest.raises(PolicyError, match="pool"):
        validate_checkpoint(ckpt, "x")


# ---------------------------------------------------------------------- the sequential selection
SEQ_CONFIRM, SEQ_EXAM = 30, 20
SEQ = FAST.replace(
    sequential=True,
    screen_runs=5,
    confirm_runs=SEQ_CONFIRM,
    exam_runs=SEQ_EXAM,
    stop_after_perfect=1,
)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), runs=st.integers(1, 40), k=st.integers(1, 6))
def test_rollout_stopped_by_a_decided_verdict_is_the_full_rollout_cut_there(
    seed: int, runs: int, k: int
) -> None:
    """``stop_when`` stops at the first step at which ``k`` runs have failed, and returns
    exactly the full rollout's runs that had died by then, with the steps up to that step.

    Breaks if the stop counts unfinished runs, drops a run that died before the stop step,
    miscounts the steps saved, or draws differently from the full rollout before the stop.
    """
    p = bridge_product()
    right = list(Bridge.actions).index("right")

    def choose(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.full(len(q), right)

    full = rollout(p, choose, runs, 6, np.random.default_rng(seed))
    calls: list[int] = []

    def decided(failures: int) -> bool:
        calls.append(failures)
        return failures >= k

    cut = rollout(p, choose, runs, 6, np.random.default_rng(seed), stop_when=decided)
    times = np.sort(full.died_at[full.died_at >= 0])
    if times.size < k:
        assert cut.success.tolist() == full.success.tolist() and cut.steps == full.steps
        return
    t = int(times[k - 1])
    gone = (full.died_at >= 0) & (full.died_at <= t)
    assert not cut.success.any() and cut.success.size == int(gone.sum()) >= k
    assert cut.died_at.tolist() == full.died_at[gone].tolist()
    alive_before = [int(((full.died_at < 0) | (full.died_at >= j)).sum()) for j in range(t + 1)]
    assert cut.steps == sum(alive_before) <= full.steps
    assert calls and calls[-1] == int(gone.sum()) and all(c < k for c in calls[:-1])


def test_the_screen_stops_once_it_cannot_beat_the_kept_candidate() -> None:
    """With a kept candidate no screen can beat, the screen ends at its first certain
    failure; with none kept it judges all its runs on the same draws.  Breaks if the screen
    stops on a verdict that is not certain, or runs on after it is."""
    p = Product(Slip(), bridge_product().automaton, reward=RewardConfig())
    dash = 1
    out = {}
    for best in (-1.0, 0.99):
        tr = Trainer(p, SEQ.replace(value_gate=False, correct_cell=None, seed=4))
        tr.best_success = best
        tr.greedy = lambda nets=None, correction=None: (  # type: ignore[method-assign]
            lambda s, q: np.full(len(q), dash)
        )
        out[best] = (tr._evaluate(), dict(tr.eval_parts))
    (full, parts_full), (cut, parts_cut) = out[-1.0], out[0.99]
    assert full.success.size == SEQ.screen_runs and not full.success.all()
    first = full.died_at[full.died_at >= 0].min()
    assert cut.success.size == int((full.died_at == first).sum()) and not cut.success.any()
    assert cut.steps < full.steps and parts_cut["test"] == cut.steps
    # an imperfect screen is not confirmed
    assert parts_full["confirm"] == parts_cut["confirm"] == 0


def test_only_a_perfect_screen_is_confirmed_and_one_confirmed_cycle_stops() -> None:
    """On Landed every run succeeds: the first judged cycle passes its screen, is confirmed,
    examined, and training stops there, every step counted by kind.  Breaks if a confirmed
    cycle does not stop training, or the breakdown does not add up to the env steps."""
    p = Product(Landed(), bridge_product().automaton, reward=RewardConfig())
    tr = Trainer(p, SEQ.replace(value_gate=False, seed=2))
    res = tr.run()
    kept = res.history[res.best_cycle]
    assert len(res.history) == 1 and kept.success_rate == 1.0
    n = SEQ.screen_runs + SEQ_CONFIRM + SEQ_EXAM
    assert kept.test_count == n and res.env_steps == res.samples + n * SEQ.horizon
    assert sum(tr.eval_parts.values()) == res.history[-1].eval_steps
    assert tr.eval_parts["exam"] == SEQ_EXAM * SEQ.horizon


def test_the_value_gate_judges_no_candidate_that_expects_no_hit() -> None:
    """Nets that never learn (no fit epochs, zero outputs: U(s0) = 0) are never judged with
    the gate, and judged every cycle without it.  Breaks if the gate lets a candidate whose
    own values see no hit within the horizon spend test runs, or blocks one that does."""
    cfg = SEQ.replace(epochs=0, cycles=3, patience=99, seed=1)
    gated = Trainer(bridge_product(), cfg).run()
    assert all(r.test_count == 0 for r in gated.history)
    assert gated.env_steps == gated.samples
    open_ = Trainer(bridge_product(), cfg.replace(value_gate=False)).run()
    assert all(r.test_count >= 1 for r in open_.history) and open_.env_steps > open_.samples
    assert open_.samples == gated.samples  # the selection never changes collection


def test_a_failed_exam_after_one_confirmed_cycle_trains_on() -> None:
    """With the sequential selection one confirmed cycle stops training; when its candidate
    then fails the exam, no confirmed candidate is left, so training goes on (here to the
    cycle budget, each cycle's candidate failing its own exam).  Breaks if a failed exam
    still ends training, or an examined candidate is examined again."""
    p = Product(Slip(), reach_avoid_automaton(), reward=RewardConfig())
    cfg = SEQ.replace(value_gate=False, correct_cell=None, cycles=3, seed=5)
    tr = Trainer(p, cfg)
    stay = list(Slip.actions).index("stay")

    def greedy(nets: object = None, correction: object = None) -> Any:
        act = 1 if nets is not None else stay  # the exam passes its nets: it dashes
        return lambda s, q: np.full(len(q), act)

    tr.greedy = greedy  # type: ignore[method-assign]
    res = tr.run()
    assert res.stop_reason == "cycle budget (3)" and len(res.history) == 3
    assert all(0 < r.exam_runs <= SEQ_EXAM and r.success_rate < 1.0 for r in res.history)
    assert tr.perfect_cycles == 0


def reach_avoid_automaton() -> Automaton:
    """The automaton of ``tests.test_lcnfq.reach_avoid``."""
    from tests.test_lcnfq import reach_avoid

    return reach_avoid()
