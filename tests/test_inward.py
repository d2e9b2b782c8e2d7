"""The idle rule's inward step: runs that reached a region they must stay in never step
out of it, and the sound bound on "reach and stay" is then more than 0.

On an accepting loop within the stay margin of a label change, the rule takes an action
whose every successor keeps the letter, the one that leads deepest
(:mod:`ltlsynth.synth.idle`).  Without it the fitted values choose there, and over an
unbounded horizon every run that idles comes back to that band again and again.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ltlsynth.automata.translate import translate
from ltlsynth.check.sound.certify import policy_possible, sound_bounds
from ltlsynth.envs.maps import Dynamics, MapEnv, MapSpec, NamedRegion
from ltlsynth.envs.regions import Box, Disc
from ltlsynth.errors import PolicyError
from ltlsynth.ltl.parser import parse
from ltlsynth.policyfile.files import load_policy, save_policy
from ltlsynth.policyfile.integrity import validate_policy
from ltlsynth.product import Product
from ltlsynth.spec import WithRegions
from ltlsynth.synth.idle import INWARD, IdleRule
from ltlsynth.synth.policy import Policy
from ltlsynth.synth.qnets import QNets

FORMULA = "F t & G (t -> G t)"
RIGHT = 1


def world(noise: float = 0.0) -> MapEnv:
    """12 x 12 km, a target disc of radius 2.5 at (8, 6), the start at (3, 6)."""
    dyn = Dynamics(noise="gaussian", noise_sigma=noise) if noise else Dynamics()
    return MapEnv(
        MapSpec(
            width=12.0,
            height=12.0,
            regions=(NamedRegion("site", Disc((8.0, 6.0), 2.5), ("t",)),),
            dynamics=dyn,
            start_point=(3.0, 6.0),
        )
    )


def policy(env, *, inward: bool, margin: float = 2.0) -> tuple[Policy, Product]:
    """Nets that say "right" everywhere (zero weights, a bias), the idle rule on top."""
    prod = Product(env, translate(parse(FORMULA)))
    nets = QNets(
        prod.num_q,
        2,
        prod.num_actions,
        4,
        low=np.zeros(2),
        high=np.full(2, 12.0),
        generator=torch.Generator().manual_seed(0),
        zero_output=True,
    )
    with torch.no_grad():
        nets.b2[:, RIGHT] = 1.0
    pol = Policy(
        nets=nets,
        automaton=prod.automaton,
        action_mask=np.asarray(prod.action_mask(np.arange(prod.num_q)), dtype=bool),
        num_env_actions=prod.num_env_actions,
        idle_action=int(env.idle_action),
        idle_stay_margin=margin,
        idle_inward=inward,
    ).bind(prod)
    return pol, prod


def died_after_entering(pol: Policy, prod: Product, runs: int = 400, steps: int = 150) -> int:
    rng = np.random.default_rng(5)
    batch = prod.reset(runs, rng)
    entered = np.zeros(runs, dtype=bool)
    for _ in range(steps):
        batch = prod.step(batch, pol.act(batch.s, batch.q), rng).batch
        entered |= prod.env.labels_batch(batch.s)[:, 0] & batch.alive
    return int((entered & ~batch.alive).sum())


def test_runs_that_entered_the_target_never_leave_with_the_inward_step():
    """With the step no run that reached the target leaves it; without it (the fitted
    "right" within the margin) most do.  Breaks if the step is not taken, or takes an
    action that may leave the letter."""
    env = world()
    assert died_after_entering(*policy(env, inward=True)) == 0
    assert died_after_entering(*policy(env, inward=False)) > 100


def test_the_step_keeps_the_letter_and_goes_deepest():
    """At points of the band the chosen action's successor box lies in the target, and no
    other letter-keeping action reaches a point of greater clearance."""
    env = world()
    pol, _prod = policy(env, inward=True)
    rule = pol._idle
    assert isinstance(rule, IdleRule) and rule.inward
    rng = np.random.default_rng(1)
    ang = rng.uniform(0, 2 * np.pi, 300)
    rad = rng.uniform(0.6, 2.45, 300)
    s = np.stack([8 + rad * np.cos(ang), 6 + rad * np.sin(ang)], axis=1)
    q_acc = int(np.flatnonzero(rule.best_q)[0])
    codes = rule.row_codes(s, np.full(300, q_acc))
    assert (codes == INWARD).all()
    acts = pol.act(s, np.full(300, q_acc))
    for a in range(env.num_actions):
        sel = acts == a
        if sel.any():
            lo, hi = env.successor_box(s[sel], s[sel], a)
            must, _ = env.box_labels(lo, hi)
            assert must[:, 0].all()
    score = rule.inward_scores(s)
    score[~rule.inward_keeps(s)] = -np.inf
    np.testing.assert_array_equal(score[np.arange(300), acts], score.max(axis=1))


def test_the_sound_bound_of_reach_and_stay_is_positive_and_below_monte_carlo():
    """Reach and stay with the step: the sound lower bound is more than 0 (it is 0 where a
    run may leave, and was before noiseless successor boxes were exact) and below the
    Clopper-Pearson upper bound of the runs that are still alive."""
    env = world()
    pol, prod = policy(env, inward=True, margin=1.0)
    possible, _ = policy_possible(pol, prod)
    res = sound_bounds(prod, possible, max_cells=2000, seconds=600, gap=0.01, act=pol.act)
    assert res.lower is not None and res.lower > 0.5, res.rounds
    rng = np.random.default_rng(0)
    batch = prod.reset(2000, rng)
    for _ in range(120):
        batch = prod.step(batch, pol.act(batch.s, batch.q), rng).batch
    assert res.lower <= batch.alive.mean() + 0.02


def test_a_noisy_map_keeps_its_rest_mass():
    """Gaussian noise leaves a tail outside every successor box: such a map does not claim
    exact successor boxes; a noiseless one does."""
    assert world().successor_box_exact
    assert not world(noise=0.1).successor_box_exact


def test_the_inward_flag_survives_the_policy_file_and_a_bad_one_is_refused(tmp_path):
    """The file keeps the flag (the loaded policy steps inward as the saved one); files
    without it load with the step off; a flag that is not a boolean is refused."""
    env = world()
    pol, _prod = policy(env, inward=True)
    pol.env_ref = "tests:inward"
    path = tmp_path / "p.pt"
    save_policy(pol, path)
    back = load_policy(path)
    assert back.idle_inward
    d = pol.to_dict()
    assert d["idle_rule"]["inward"] is True
    d["idle_rule"] = {k: v for k, v in d["idle_rule"].items() if k != "inward"}
    assert not Policy.from_dict(d, "x").idle_inward
    d["idle_rule"]["inward"] = 1
    with pytest.raises(PolicyError, match="inward"):
        validate_policy(d, "x", check_automaton=False)
    with pytest.raises(PolicyError, match="inward"):
        Policy.from_dict(d, "x")


def test_inline_regions_count_in_the_clearance_and_the_box_labels():
    """A spec's inline region is a label change like the map's own: the wrapper's clearance
    is the least of both and its box labels decide boxes inside and outside the region.
    Breaks if the wrapper hands on the map's clearance alone (the stay margin would then
    ignore the region)."""
    env = WithRegions(world(), {"@h": Box((1.0, 1.0), (2.0, 2.0))})
    s = np.array([[1.5, 1.5], [2.2, 1.5], [8.0, 6.0]])
    np.testing.assert_allclose(env.label_clearance(s), [0.5, 0.2, 2.5])
    must, may = env.box_labels(
        np.array([[1.2, 1.2], [3.0, 3.0]]), np.array([[1.4, 1.4], [3.5, 3.5]])
    )
    assert must[0, 1] and may[0, 1] and not may[1, 1] and not must[1, 1]
