"""The policy's possible actions on a box (:mod:`ltlsynth.check.sound.actions`).

The law: for every state ``s`` of box m, ``policy.act(s, q_m)`` is in ``mask[m]``; a box
shrunk to a point gives the one action ``act`` gives there (away from near ties).  Tested
on random nets (every activation, value map and the survival head), random correction
tables, random idle-rule settings and random label layouts, in a small map of boxes whose
``box_labels`` and ``label_clearance`` are exact; and planted bugs must fail the law.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ltlsynth.automata.translate import translate
from ltlsynth.check.sound import actions as sa
from ltlsynth.check.sound.actions import possible_actions, possible_letters
from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.regions import Box
from ltlsynth.errors import CheckError
from ltlsynth.product import Product
from ltlsynth.synth.correction import CellCorrection
from ltlsynth.synth.policy import Policy
from ltlsynth.synth.qnets import QNets

SIDE = 10.0


class BoxWorld(LabelledEnv):
    """``[0, 10]^2`` with labels "a", "b", "c", each a union of axis-aligned boxes; five
    actions (four moves and "stay", the idle action).  ``box_labels`` and
    ``label_clearance`` are exact (the distance to the nearest region boundary)."""

    state_dim = 2
    actions = ("left", "right", "up", "down", "stay")
    label_names = ("a", "b", "c")
    ref = "tests:boxworld"
    idle_action: int | None = 4
    idle_jitter = 0.02

    def __init__(self, regions: tuple[tuple[Box, ...], ...], clearance: bool = True) -> None:
        self.regions = regions
        self._clear = clearance

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(2), np.full(2, SIDE)

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(0, SIDE, size=(n, 2))

    def step_batch(self, s: np.ndarray, a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        move = np.array([[-1, 0], [1, 0], [0, 1], [0, -1], [0, 0]], dtype=float)
        return np.clip(s + move[a], 0, SIDE)

    def successor_box(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray]:
        move = np.array([[-1, 0], [1, 0], [0, 1], [0, -1], [0, 0]], dtype=float)[action]
        return np.clip(lo + move, 0, SIDE), np.clip(hi + move, 0, SIDE)

    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        s = np.asarray(states, dtype=np.float64).reshape(-1, 2)
        out = np.zeros((len(s), 3), dtype=bool)
        for j, boxes in enumerate(self.regions):
            for b in boxes:
                out[:, j] |= b.contains(s)
        return out

    def box_labels(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = len(lo)
        must = np.zeros((m, 3), dtype=bool)
        may = np.zeros((m, 3), dtype=bool)
        for j, boxes in enumerate(self.regions):
            for b in boxes:
                blo, bhi = np.asarray(b.lo), np.asarray(b.hi)
                may[:, j] |= ((lo <= bhi) & (hi >= blo)).all(axis=1)
                must[:, j] |= ((lo >= blo) & (hi <= bhi)).all(axis=1)
        return must, may

    def label_clearance(self, states: np.ndarray) -> np.ndarray | None:
        if not self._clear:
            return None
        s = np.asarray(states, dtype=np.float64).reshape(-1, 2)
        out = np.full(len(s), np.inf)
        for boxes in self.regions:
            for b in boxes:
                out = np.minimum(out, b.boundary_distance(s))
        return out


class NoClearance(BoxWorld):
    """The same world, judged by the idle rule's probe points (no ``label_clearance``)."""

    label_clearance = None  # type: ignore[assignment]


FORMULAS = (
    "F (a & F b) & G (b -> G b) & G (c -> G c)",
    "G F a & G F b & G !c",
    "F G a | F G b",
    "G (a -> F b) & F G !c",
    "F a & G !c",
)


@cache
def _automaton(i: int):
    return translate(FORMULAS[i], kind="ldba")


boxes_st = st.lists(
    st.tuples(st.floats(0, 9), st.floats(0, 9), st.floats(0.3, 5), st.floats(0.3, 5)).map(
        lambda t: Box((t[0], t[1]), (min(t[0] + t[2], SIDE), min(t[1] + t[3], SIDE)))
    ),
    min_size=0,
    max_size=3,
)


@st.composite
def setups(draw: st.DrawFn, kind: str = "qnets") -> tuple[Policy, Product]:
    """A random world, formula, value model and choice rules."""
    regions = tuple(tuple(draw(boxes_st)) for _ in range(3))
    env_cls = draw(st.sampled_from([BoxWorld, BoxWorld, NoClearance]))
    env = env_cls(regions)
    aut = _automaton(draw(st.integers(0, len(FORMULAS) - 1)))
    product = Product(env, aut)
    seed = draw(st.integers(0, 2**31))
    gen = torch.Generator().manual_seed(seed)
    a = product.num_actions
    nets: torch.nn.Module
    if kind == "qnets":
        nets = QNets(
            product.num_q,
            2,
            a,
            draw(st.sampled_from([3, 8, 16])),
            activation=draw(st.sampled_from(["tanh", "relu"])),
            low=np.zeros(2),
            high=np.full(2, SIDE),
            generator=gen,
            value_map=draw(st.sampled_from(["identity", "log"])),
            value_offset=draw(st.sampled_from([0.01, 1.0])),
            survival=draw(st.booleans()),
            zero_output=draw(st.sampled_from([False, False, False, True])),
        )
        if draw(st.booleans()):  # scale the weights: sharper nets, larger values
            with torch.no_grad():
                for p in nets.parameters():
                    p.mul_(draw(st.sampled_from([1.0, 3.0])))
    elif kind == "centroids":
        from ltlsynth.synth.baselines.vq import CentroidTable

        rng = np.random.default_rng(seed)
        cents = [
            rng.uniform(0, SIDE, size=(int(rng.integers(0, 12)), 2)) for _ in range(product.num_q)
        ]
        tabs = [np.round(rng.normal(size=(c.shape[0], a)), 1) for c in cents]
        nets = CentroidTable.from_lists(cents, tabs, a, 2)
    else:
        from ltlsynth.synth.baselines.fvi import KernelQ

        rng = np.random.default_rng(seed)
        pts = int(rng.integers(1, 30))
        nets = KernelQ(product.num_q, 2, a, pts, int(rng.integers(1, 6)))
        with torch.no_grad():
            nets.support.copy_(torch.as_tensor(rng.uniform(0, SIDE, size=(product.num_q, pts, 2))))
            nets.qvals.copy_(torch.as_tensor(rng.normal(size=(product.num_q, pts, a))))
            nets.bandwidth.fill_(float(rng.uniform(0.3, 3)))
    correction = None
    if draw(st.booleans()):
        rng = np.random.default_rng(seed + 1)
        cell = draw(st.sampled_from([0.5, 1.3, 4.0]))
        dims = (np.floor(SIDE / cell) + 1).astype(np.int64) * np.ones(2, dtype=np.int64)
        total = product.num_q * int(np.prod(dims))
        keys = np.sort(rng.choice(total, size=min(total, int(rng.integers(1, 40))), replace=False))
        correction = CellCorrection(
            cell=cell,
            low=np.zeros(2),
            dims=dims,
            num_q=product.num_q,
            keys=keys.astype(np.int64),
            values=rng.normal(scale=0.5, size=(keys.size, product.num_env_actions)).astype(
                np.float32
            ),
        )
    idle = draw(st.sampled_from(["none", "plain", "margin0", "margin", "inward", "inward"]))
    margin = {
        "none": None,
        "plain": None,
        "margin0": 0.0,
        "margin": draw(st.sampled_from([0.3, 1.0])),
        "inward": draw(st.sampled_from([0.3, 1.0, 2.5])),
    }[idle]
    inward = idle == "inward" and env.label_clearance is not None
    mask = np.asarray(product.action_mask(np.arange(product.num_q)), dtype=bool)
    if draw(st.booleans()):  # a policy file's own mask: some jumps or moves switched off
        off = np.random.default_rng(seed + 2).random(mask.shape) < 0.2
        mask &= ~off
        mask[:, 0] = True
    policy = Policy(
        nets=nets,
        automaton=aut,
        action_mask=mask,
        num_env_actions=product.num_env_actions,
        idle_action=None if idle == "none" else 4,
        idle_stay_margin=margin,
        idle_inward=inward,
        correction=correction,
    ).bind(product)
    return policy, product


@st.composite
def boxes(draw: st.DrawFn, num_q: int, m: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    size = draw(st.sampled_from([0.0, 0.05, 0.5, 2.0, 10.0]))
    lo = rng.uniform(-0.5, SIDE, size=(m, 2))
    w = rng.uniform(0, size, size=(m, 2)) if size else np.zeros((m, 2))
    return lo, lo + w, rng.integers(0, num_q, size=m)


def sample_points(lo: np.ndarray, hi: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """``[M, P, d]``: the corners, edge midpoints, the centre and ``k`` uniform points."""
    _m, d = lo.shape
    corners = np.array(np.meshgrid(*[[0.0, 0.5, 1.0]] * d, indexing="ij")).reshape(d, -1).T
    u = np.concatenate([corners, rng.random((k, d))])
    return lo[:, None, :] + u[None] * (hi - lo)[:, None, :]


def acted(policy: Policy, pts: np.ndarray, qs: np.ndarray) -> np.ndarray:
    m, p, d = pts.shape
    return policy.act(pts.reshape(-1, d), np.repeat(qs, p)).reshape(m, p)


def law_holds(policy: Policy, product: Product, data: st.DataObject, fn=possible_actions) -> None:
    lo, hi, qs = data.draw(boxes(product.num_q))
    res = fn(policy, product, lo, hi, qs)
    pts = sample_points(lo, hi, 40, np.random.default_rng(0))
    got = acted(policy, pts, qs)
    inside = np.take_along_axis(res.mask, got, axis=1)
    assert inside.all(), (np.argwhere(~inside)[:3], res.mask[~inside.all(axis=1)][:3])


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(setup=setups("qnets"), data=st.data())
def test_every_action_the_nets_policy_takes_in_a_box_is_in_its_mask(setup, data) -> None:
    """The law, for LCNFQ nets with every value map, the survival head, the correction
    and the idle rule.  Breaks if any bound, rule or rounding allowance is unsound."""
    law_holds(setup[0], setup[1], data)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(setup=setups("centroids"), data=st.data())
def test_every_action_a_vq_policy_takes_in_a_box_is_in_its_mask(setup, data) -> None:
    """The law for the nearest-centroid table.  Breaks if a centroid that is nearest
    somewhere in the box is left out."""
    law_holds(setup[0], setup[1], data)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(setup=setups("kernel"), data=st.data())
def test_every_action_an_fvi_policy_takes_in_a_box_is_in_its_mask(setup, data) -> None:
    """The law for the kernel averager.  Breaks if a support point that is among the k
    nearest somewhere in the box is left out."""
    law_holds(setup[0], setup[1], data)


def top_gap(policy: Policy, s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The gap between the best and the second-best value the choice compares."""
    vals = policy.values(s, q)
    if policy.correction is not None:
        vals = policy.correction.apply(torch.as_tensor(vals), s, q).numpy()
    top = np.sort(np.where(np.isfinite(vals), vals, -1e300), axis=1)
    return top[:, -1] - top[:, -2]


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(setup=st.sampled_from(["qnets", "centroids", "kernel"]).flatmap(setups), data=st.data())
def test_a_point_box_gives_exactly_the_action_act_gives(setup, data) -> None:
    """A box of one point has one possible action, ``act``'s, wherever the choice is not
    a near tie and the idle rule's margin is not met exactly.  Breaks if the bounds are
    loose where they need not be (a mask of several actions at a point) or pick the
    wrong action."""
    policy, product = setup
    lo, _, qs = data.draw(boxes(product.num_q))
    res = possible_actions(policy, product, lo, lo, qs)
    want = policy.act(lo, qs)
    assert res.mask[np.arange(len(qs)), want].all()
    gap = top_gap(policy, lo, qs)
    vals = np.abs(policy.values(lo, qs))
    clear = np.abs(top_gap(policy, lo, qs)) > 1e-3 * (
        1 + np.where(np.isfinite(vals), vals, 0).max(axis=1)
    )
    if policy.idle_stay_margin:
        fn = getattr(product.env, "label_clearance", None)
        c = None if fn is None else fn(lo)
        if c is not None:
            clear &= np.abs(c - policy.idle_stay_margin) > 1e-6
    if policy.idle_inward:  # the inward step's own near ties (equal clearances) keep both
        rule = policy._idle
        sc = rule.inward_scores(lo)
        sc[~rule.inward_keeps(lo)] = -np.inf
        top = np.sort(sc, axis=1)
        with np.errstate(invalid="ignore"):  # inf - inf where two scores are infinite
            both = np.isfinite(top[:, -2]) & ~(np.abs(top[:, -1] - top[:, -2]) > 1e-6)
        clear &= ~both
    sure = clear & (gap > 0)
    assert res.exact[sure].all(), (np.flatnonzero(sure & ~res.exact), res.mask[sure & ~res.exact])


@pytest.mark.parametrize("kind", ["qnets", "centroids", "kernel"])
def test_each_value_model_is_exact_at_points(kind: str) -> None:
    """Most point boxes of random policies without choice rules have one action, for each
    value model.  Breaks if one model's bound is trivially loose (every action possible)."""
    rates: list[float] = []

    @settings(max_examples=8, deadline=None, database=None)
    @given(setup=setups(kind))
    def run(setup) -> None:
        policy, product = setup
        policy = dataclasses.replace(
            policy, correction=None, idle_action=None, idle_stay_margin=None, idle_inward=False
        )
        rng = np.random.default_rng(1)
        lo = rng.uniform(0, SIDE, size=(300, 2))
        qs = rng.integers(0, product.num_q, size=300)
        res = possible_actions(policy, product, lo, lo, qs)
        assert res.mask[np.arange(300), policy.act(lo, qs)].all()
        rates.append(float(res.exact.mean()))

    run()
    assert np.mean(rates) > 0.9, rates


# ---------------------------------------------------------------------- planted bugs
def _fixed_setup() -> tuple[Policy, Product]:
    regions = (
        (Box((1.0, 1.0), (4.0, 4.0)),),
        (Box((6.0, 6.0), (9.0, 9.0)),),
        (Box((0.0, 7.0), (3.0, 10.0)),),
    )
    env = BoxWorld(regions)
    aut = _automaton(0)
    product = Product(env, aut)
    gen = torch.Generator().manual_seed(3)
    nets = QNets(
        product.num_q,
        2,
        product.num_actions,
        16,
        low=np.zeros(2),
        high=np.full(2, SIDE),
        generator=gen,
    )
    with torch.no_grad():
        for p in nets.parameters():
            p.mul_(3.0)
    return Policy(
        nets=nets,
        automaton=aut,
        action_mask=np.asarray(product.action_mask(np.arange(product.num_q))),
        num_env_actions=product.num_env_actions,
    ).bind(product), product


def violations(
    policy: Policy, product: Product, fn=possible_actions, size: float = 1.0, n: int = 400
) -> int:
    rng = np.random.default_rng(5)
    lo = rng.uniform(0, SIDE - size, size=(n, 2))
    hi = lo + size
    qs = rng.integers(0, product.num_q, size=n)
    res = fn(policy, product, lo, hi, qs)
    got = acted(policy, sample_points(lo, hi, 60, rng), qs)
    return int((~np.take_along_axis(res.mask, got, axis=1)).any(axis=1).sum())


def centre_only(policy, product, lo, hi, qs, **kw):
    """A planted bug: the bounds of the box's centre only."""
    c = (lo + hi) / 2
    return possible_actions(policy, product, c, c, qs, **kw)


def test_bounds_read_at_the_centre_only_are_caught() -> None:
    """Breaks if the law's sampling misses boxes that hold several choices."""
    policy, product = _fixed_setup()
    assert violations(policy, product) == 0
    assert violations(policy, product, centre_only) > 0


def test_ignoring_the_correction_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """A correction large enough to flip choices; the mask that ignores it misses them."""
    policy, product = _fixed_setup()
    rng = np.random.default_rng(0)
    dims = np.array([11, 11])
    keys = np.arange(product.num_q * 121, dtype=np.int64)
    policy.correction = CellCorrection(
        1.0,
        np.zeros(2),
        dims,
        product.num_q,
        keys,
        rng.normal(scale=3.0, size=(keys.size, product.num_env_actions)).astype(np.float32),
    )
    assert violations(policy, product) == 0
    monkeypatch.setattr(sa, "_with_correction", lambda policy, dl, tie, *a: (dl, tie))
    assert violations(policy, product) > 0


def test_ignoring_the_idle_rule_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The idle rule at margin 0 idles in q's accepting loop wherever the letter allows;
    a mask that ignores the rule misses those idle steps."""
    policy, product = _fixed_setup()
    policy.idle_action = 4
    policy.idle_stay_margin = 0.0
    policy.bind(product)
    assert violations(policy, product) == 0
    monkeypatch.setattr(policy, "idle_action", None)
    ignoring = possible_actions(policy, product, *_grid(product))
    monkeypatch.undo()
    lo, hi, qs = _grid(product)
    got = acted(policy, sample_points(lo, hi, 30, np.random.default_rng(2)), qs)
    assert (~np.take_along_axis(ignoring.mask, got, axis=1)).any()


def _grid(product: Product) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xs = np.arange(0, SIDE, 0.5)
    g = np.array(np.meshgrid(xs, xs, indexing="ij")).reshape(2, -1).T
    lo = np.repeat(g, product.num_q, axis=0)
    qs = np.tile(np.arange(product.num_q), len(g))
    return lo, lo + 0.5, qs


def test_an_idle_rule_that_ignores_the_stay_margin_is_caught(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With a margin, boxes near a label change may be judged by the fitted values; a mask
    that always idles on a BEST letter misses those choices."""
    policy, product = _fixed_setup()
    policy.idle_action = 4
    policy.idle_stay_margin = 1.0
    policy.bind(product)
    lo, hi, qs = _grid(product)
    res = possible_actions(policy, product, lo, hi, qs)
    got = acted(policy, sample_points(lo, hi, 30, np.random.default_rng(2)), qs)
    assert np.take_along_axis(res.mask, got, axis=1).all()
    monkeypatch.setattr(
        sa,
        "_stay_clear",
        lambda product, lo, hi, m, own: (np.ones(len(lo), bool), np.zeros(len(lo), bool)),
    )
    bad = possible_actions(policy, product, lo, hi, qs)
    assert (~np.take_along_axis(bad.mask, got, axis=1)).any()


def test_an_inward_step_left_to_the_fitted_values_is_caught(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With the inward step, boxes within the margin of a BEST letter's edge step inward
    whatever the nets say; a mask that leaves them to the fitted values (as without the
    step) misses those choices."""
    policy, product = _fixed_setup()
    policy.idle_action = 4
    policy.idle_stay_margin = 1.0
    policy.idle_inward = True
    policy.bind(product)
    lo, hi, qs = _grid(product)
    res = possible_actions(policy, product, lo, hi, qs)
    got = acted(policy, sample_points(lo, hi, 30, np.random.default_rng(2)), qs)
    assert np.take_along_axis(res.mask, got, axis=1).all()
    monkeypatch.setattr(
        sa,
        "_inward_step",
        lambda policy, product, lo, hi, valid: (
            np.zeros(valid.shape, dtype=bool),
            np.ones(len(lo), dtype=bool),
        ),
    )
    bad = possible_actions(policy, product, lo, hi, qs)
    assert (~np.take_along_axis(bad.mask, got, axis=1)).any()


# ---------------------------------------------------------------------- pieces
@settings(max_examples=80, deadline=None)
@given(regions=st.tuples(boxes_st, boxes_st, boxes_st), data=st.data())
def test_possible_letters_hold_every_letter_of_the_box(regions, data) -> None:
    """Every letter read at a point of a box is among its possible letters, and a point box
    has exactly its own letter.  Breaks if must/may are mapped to the APs wrongly."""
    env = BoxWorld(regions)
    product = Product(env, _automaton(data.draw(st.integers(0, len(FORMULAS) - 1))))
    lo, hi, _ = data.draw(boxes(1))
    pl = possible_letters(product, lo, hi)
    pts = sample_points(lo, hi, 30, np.random.default_rng(0))
    letters = product.labels_to_valuation(env.labels_batch(pts.reshape(-1, 2))).reshape(
        pts.shape[:2]
    )
    assert np.take_along_axis(pl, letters, axis=1).all()
    own = product.labels_to_valuation(env.labels_batch(lo))
    point = possible_letters(product, lo, lo)
    assert (point.sum(axis=1) == 1).all() and point[np.arange(len(lo)), own].all()


def test_the_maps_label_clearance_is_1_lipschitz() -> None:
    """The bundled maps' clearance (discs, polygons, unions, the area's edge) changes by at
    most the distance moved, so its range over a box is its centre value ± half-diagonal.
    Breaks if a region's boundary distance is not a distance to its boundary."""
    from ltlsynth.envs.registry import load_env

    rng = np.random.default_rng(0)
    for name in ("mars-melas", "mars-coprates"):
        env: Any = load_env(name)
        lo, hi = env.bounds()
        a = rng.uniform(lo, hi, size=(20000, 2))
        step = rng.choice([0.01, 0.3, 3.0], size=(20000, 1))
        b = a + rng.normal(size=(20000, 2)) * step
        ca, cb = env.label_clearance(a), env.label_clearance(b)
        assert ca is not None and cb is not None
        assert (np.abs(ca - cb) <= np.linalg.norm(a - b, axis=1) * (1 + 1e-9) + 1e-9).all()


def test_malformed_boxes_are_refused() -> None:
    """lo > hi, wrong shapes, non-finite bounds and automaton states out of range are one
    CheckError each."""
    policy, product = _fixed_setup()
    lo = np.zeros((2, 2))
    with pytest.raises(CheckError):
        possible_actions(policy, product, lo + 1, lo, np.zeros(2, dtype=int))
    with pytest.raises(CheckError):
        possible_actions(policy, product, lo, lo[:1], np.zeros(2, dtype=int))
    with pytest.raises(CheckError):
        possible_actions(policy, product, lo * np.nan, lo, np.zeros(2, dtype=int))
    with pytest.raises(CheckError):
        possible_actions(policy, product, lo, lo, np.array([0, product.num_q]))


def test_an_unknown_value_model_gets_every_valid_action_and_a_reason() -> None:
    """A value model the module cannot bound: the mask is the valid actions, with a reason."""
    policy, product = _fixed_setup()

    class Odd(torch.nn.Module):
        def forward(self, s, q):
            return torch.zeros((len(s), product.num_actions))

    odd = dataclasses.replace(policy, nets=Odd())
    lo = np.zeros((3, 2))
    res = possible_actions(odd, product, lo, lo + 1, np.zeros(3, dtype=int))
    assert res.reason and res.mask.all(axis=1).all() == odd.action_mask[0].all()


def test_letters_of_a_region_bound_inline_are_possible_where_it_lies() -> None:
    """A spec's inline region adds a label column the map's ``box_labels`` knows nothing
    of; every letter read at a point of a box, that column included, is possible.  Breaks
    if the added column is read from the wrapped env (or never holds)."""
    from ltlsynth.automata.translate import translate
    from ltlsynth.envs.regions import Disc
    from ltlsynth.spec import WithRegions

    world = BoxWorld(((Box((1.0, 1.0), (4.0, 4.0)),), (), ()))
    env = WithRegions(world, {"@d": Disc((5.0, 5.0), 1.5)})
    product = Product(env, translate("F (a & F d)", kind="ldba"), {"d": "@d"})
    rng = np.random.default_rng(3)
    lo = rng.uniform(0, SIDE - 1, size=(300, 2))
    hi = lo + rng.uniform(0, 1, size=(300, 1))
    pl = possible_letters(product, lo, hi)
    pts = sample_points(lo, hi, 20, rng)
    flat = env.labels_batch(pts.reshape(-1, 2))
    letters = product.labels_to_valuation(flat).reshape(pts.shape[:2])
    assert np.take_along_axis(pl, letters, axis=1).all()
    assert flat[:, 3].any()  # the inline disc is met
