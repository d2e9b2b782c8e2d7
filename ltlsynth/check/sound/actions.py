"""Over-approximate the actions a policy can choose anywhere in a closed box of states.

:func:`possible_actions` returns, for boxes ``[lo_m, hi_m]`` and automaton states ``q_m``,
a mask that holds ``policy.act(s, q_m)`` for **every** ``s`` in the box: the greedy choice
``argmax`` (ties: the lowest index) of the value model, with every choice rule the policy
file carries applied the way :meth:`ltlsynth.synth.policy.Policy.act` applies them.

**The nets** (LCNFQ's :class:`~ltlsynth.synth.qnets.QNets`, one hidden layer).  Action
``a`` is ruled out when some valid ``b`` beats it at every point of the box.  What is
bounded is the *difference* ``Q_b - Q_a``, not each value on its own: the first layer's
pre-activations are bounded exactly over the box (an affine map of a box), the activation
is replaced by linear lower and upper bounds on that interval, and the output difference,
linear in the activations, is then a linear function of the input whose minimum over the
box is read off its coefficients' signs.  That is one backward step of CROWN (Zhang, Weng,
Chen, Hsieh, Daniel, "Efficient Neural Network Robustness Certification with General
Activation Functions", NeurIPS 2018) and DeepPoly (Singh et al., POPL 2019): for ReLU the
usual triangle upper bound and the adaptive 0/1 lower slope; for tanh two bounds parallel
to the chord, each offset by the exact extreme of ``tanh(x) - αx`` on the interval (at
an end or where ``1 - tanh² = α``).  The value maps are applied on top: identity; the log
map ``Q = exp(z) - c``, for which ``Q_b - Q_a = e^{z_a}(e^{z_b - z_a} - 1)`` is bounded
from the score difference and the range of ``z_a``; the survival factorisation
(``Q = P(alive)·Q_alive``), bounded from the value and death-logit ranges of each action.
The twin nets of clipped double Q are a fitting device; a policy file holds one set.

**Floating point.**  The policy evaluates its nets in float32.  Every bound here is a bound
on what that evaluation returns: the input box is widened by the rounding of the states
and of the input scaling, each layer's pre-activations and outputs by ``2^-16`` times the
sum of the absolute terms (far above the ``n·u`` of a float32 dot product of ``n`` terms),
tanh by ``2^-20``, the value maps by their own rounding.  A box where a log-map score may
reach ``exp``'s float32 overflow gets every valid action.  Exact ties are claimed only
where two outputs' last-layer weights are all zero and their biases equal (so every
evaluation gives the same bits, as for untrained zero-output nets); every other near tie
keeps both actions.

**The choice rules.**  The action mask of q.  The correction table
(:class:`~ltlsynth.synth.correction.CellCorrection`): the box may span several cells, and
a comparison of two env actions takes the least ``corr_b - corr_a`` over them (a box
spanning more than :data:`MAX_CORRECTION_CELLS` takes the least over every row of q and
0).  The idle rule (:mod:`ltlsynth.synth.idle`): the letters the box can show come from
``product.env.box_labels`` (must/may per label; every valuation over the formula's APs
consistent with them, APs bound to one label reading it alike); each possible letter's
idle code says which of three outcomes can happen -- the fitted choice, the choice without
the idle action (WORST), the idle action (BEST) -- and the stay margin is decided from the
env's ``label_clearance`` at the box's centre, which is a distance to a closed set and so
1-Lipschitz: over the box it lies within the half-diagonal of its centre value, and where
the margin falls inside that range both outcomes are possible.  An env without a
clearance is judged by its probe points, each probe box's letters compared with the box's.
The outcomes' masks are united.  ε-jumps are actions like the others.

**Baselines.**  VQ (nearest centroid, float32 distances): the centroids that can be
nearest somewhere in the box -- those whose least distance to the box is at most the least
greatest distance of any centroid, plus rounding -- and ``Q_b - Q_a`` is at least the least
table difference among them.  FVI (a Gaussian-kernel average of the ``k`` nearest support
points): the points that can be among the ``k`` nearest somewhere in the box, by the same
test against the ``k``-th least greatest distance; the average is a convex combination of
their values, so the least difference among them bounds it.

Bisection (``splits``): a box with more than one possible action is halved along its
widest side, and its mask is the union of its halves' masks, up to ``splits`` rounds.

Written by hand, not with auto_LiRPA: the nets are one hidden layer held as batched
per-automaton-state weights, the bound needed is on output *differences* through value
maps that are not layers (the log map, the survival combination), and the float32
rounding of the policy's own evaluation must be in the bound; a library bound on a
float64 copy of the net would give none of the three, and auto_LiRPA is not a dependency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ltlsynth.envs.maps import MapEnv
from ltlsynth.errors import CheckError
from ltlsynth.synth.baselines.fvi import KernelQ
from ltlsynth.synth.baselines.vq import CentroidTable
from ltlsynth.synth.idle import BEST, FITTED, WORST, idle_codes, inward_offsets, probe_offsets
from ltlsynth.synth.policy import Policy
from ltlsynth.synth.qnets import QNets

__all__ = ["MAX_CORRECTION_CELLS", "PossibleActions", "possible_actions"]

#: A box spanning more correction cells than this compares actions by the least and
#: greatest correction of the whole automaton state (sound, looser).
MAX_CORRECTION_CELLS = 4096
#: Most letters (valuations over the formula's APs) enumerated per box; above it every
#: letter counts as possible.
MAX_LETTERS = 1 << 12
#: The relative error allowed for each float32 dot product of the nets' evaluation.
_U32 = 2.0**-16
#: Absolute error allowed for float32 tanh.
_TANH_ERR = 2.0**-20
#: Above this score the log map's float32 ``exp`` may overflow; such boxes keep every action.
_EXP_SAFE = 80.0
#: Rows of a chunk of the bound computation (memory: rows x pairs x hidden floats).
_CHUNK = 2048


@dataclass(frozen=True)
class PossibleActions:
    """What :func:`possible_actions` returns.

    ``mask``: ``bool[M, num_actions]``, holding ``policy.act(s, q_m)`` for every ``s`` in
    box ``m``; ``exact``: ``bool[M]``, where the mask is one action; ``reason``: why the
    policy's value model is not bounded (then the mask is every valid action), or None.
    """

    mask: np.ndarray
    exact: np.ndarray
    reason: str | None = None


def possible_actions(
    policy: Policy,
    product: Any,
    lo: np.ndarray,
    hi: np.ndarray,
    qs: np.ndarray,
    *,
    splits: int = 2,
) -> PossibleActions:
    """Return a sound over-approximation of the actions ``policy`` takes in each box.

    ``lo``, ``hi``: ``float64[M, d]`` closed boxes (``lo <= hi``); ``qs``: ``int64[M]``
    automaton states (``>= 0``).  ``splits``: rounds of bisection of the boxes left with
    more than one action (0: none).  :class:`CheckError` for malformed boxes.
    """
    lo, hi, qs = _check_boxes(policy, lo, hi, qs)
    if policy.idle_action is not None and product.env.idle_action != policy.idle_action:
        raise CheckError(
            f"the policy's idle rule uses action {policy.idle_action}, but its environment "
            f"declares {product.env.idle_action}"
        )
    mask, reason = _mask(policy, product, lo, hi, qs)
    if reason is None and splits > 0 and len(qs):
        mask = _bisect(policy, product, lo, hi, qs, mask, int(splits))
    return PossibleActions(mask, mask.sum(axis=1) == 1, reason)


# ---------------------------------------------------------------------- inputs
def _check_boxes(
    policy: Policy, lo: np.ndarray, hi: np.ndarray, qs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    qs = np.asarray(qs, dtype=np.int64).reshape(-1)
    if lo.ndim != 2 or lo.shape != hi.shape or lo.shape[0] != qs.shape[0]:
        raise CheckError(
            f"boxes must be lo, hi of shape [M, d] and qs of shape [M], got "
            f"{lo.shape}, {hi.shape}, {qs.shape}"
        )
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise CheckError("box bounds must be finite")
    if bool((lo > hi).any()):
        raise CheckError("every box needs lo <= hi")
    num_q = int(policy.action_mask.shape[0])
    if qs.size and (int(qs.min()) < 0 or int(qs.max()) >= num_q):
        raise CheckError(f"automaton states must lie in 0..{num_q - 1}")
    return lo, hi, qs


# ---------------------------------------------------------------------- the mask
def _mask(
    policy: Policy, product: Any, lo: np.ndarray, hi: np.ndarray, qs: np.ndarray
) -> tuple[np.ndarray, str | None]:
    valid = np.asarray(policy.action_mask, dtype=bool)[qs]
    order = _order(policy.nets, lo, hi, qs, int(policy.num_actions))
    if isinstance(order, str):
        return valid.copy(), order
    dl, tie, vmag = order
    if policy.correction is not None:
        dl, tie = _with_correction(policy, dl, tie, vmag, lo, hi, qs)
    a = dl.shape[1]
    below = np.arange(a)[:, None] < np.arange(a)[None, :]  # [b, a]: b comes first
    dom = (dl > 0) | (((dl >= 0) | tie) & below[None])
    dom &= valid[:, :, None]  # only a valid b rules an action out
    dom[:, np.arange(a), np.arange(a)] = False
    fitted = valid & ~dom.any(axis=1)
    if policy.idle_action is None:
        return fitted, None
    idle = int(policy.idle_action)
    fit_s, worst_s, best_s, inward = _idle_outcomes(policy, product, lo, hi, qs, valid)
    without = dom.copy()
    without[:, idle, :] = False
    worst = valid & ~without.any(axis=1)
    worst[:, idle] = False
    mask = fitted & fit_s[:, None]
    mask |= worst & worst_s[:, None]
    mask[:, idle] |= best_s
    mask |= inward
    return mask, None


def _bisect(
    policy: Policy,
    product: Any,
    lo: np.ndarray,
    hi: np.ndarray,
    qs: np.ndarray,
    mask: np.ndarray,
    rounds: int,
) -> np.ndarray:
    """Tighten ``mask`` by halving the boxes with several actions ``rounds`` times."""
    parent = np.arange(len(qs))
    p_lo, p_hi, p_mask = lo.copy(), hi.copy(), mask.copy()
    for _ in range(rounds):
        width = p_hi - p_lo
        split = (p_mask.sum(axis=1) > 1) & (width.max(axis=1) > 0)
        sel = np.flatnonzero(split)
        if not sel.size:
            break
        dim = width[sel].argmax(axis=1)
        mid = (p_lo[sel, dim] + p_hi[sel, dim]) / 2.0
        a_lo, a_hi = p_lo[sel].copy(), p_hi[sel].copy()
        b_lo, b_hi = p_lo[sel].copy(), p_hi[sel].copy()
        a_hi[np.arange(sel.size), dim] = mid
        b_lo[np.arange(sel.size), dim] = mid
        c_lo, c_hi = np.concatenate([a_lo, b_lo]), np.concatenate([a_hi, b_hi])
        c_q = np.concatenate([qs[parent[sel]]] * 2)
        c_mask, _ = _mask(policy, product, c_lo, c_hi, c_q)
        c_mask &= np.concatenate([p_mask[sel]] * 2)
        keep = np.flatnonzero(~split)
        parent = np.concatenate([parent[keep], parent[sel], parent[sel]])
        p_lo = np.concatenate([p_lo[keep], c_lo])
        p_hi = np.concatenate([p_hi[keep], c_hi])
        p_mask = np.concatenate([p_mask[keep], c_mask])
    out = np.zeros_like(mask)
    np.logical_or.at(out, parent, p_mask)
    return out & mask


# ---------------------------------------------------------------------- value order
Order = tuple[np.ndarray, np.ndarray, np.ndarray]


def _order(
    nets: Any, lo: np.ndarray, hi: np.ndarray, qs: np.ndarray, num_actions: int
) -> Order | str:
    """``(dl, tie, vmag)``: ``dl[m, b, a]`` a lower bound on ``Q_b - Q_a`` as the policy
    computes it anywhere in box m, ``tie[m, b, a]`` where both are the same float
    everywhere, ``vmag[m]`` a bound on ``|Q|``; or a string saying why there is none."""
    m = len(qs)
    dl = np.full((m, num_actions, num_actions), -np.inf)
    tie = np.zeros((m, num_actions, num_actions), dtype=bool)
    vmag = np.zeros(m)
    if isinstance(nets, QNets):
        if nets.num_actions != num_actions:
            return "the nets' outputs do not match the policy's actions"
        fn = _qnets_order
    elif isinstance(nets, CentroidTable):
        fn = _centroid_order
    elif isinstance(nets, KernelQ):
        fn = _kernel_order
    else:
        return f"no bound for the value model {type(nets).__name__}"
    params = [p for p in nets.parameters()] + [b for b in nets.buffers()]
    if any(bool(~np.isfinite(t.detach().double().numpy()).all()) for t in params):
        return "the value model holds non-finite numbers"
    for q in np.unique(qs).tolist():
        rows = np.flatnonzero(qs == q)
        for start in range(0, rows.size, _CHUNK * 8):
            r = rows[start : start + _CHUNK * 8]
            d, t, v = fn(nets, lo[r], hi[r], int(q))
            dl[r], tie[r], vmag[r] = d, t, v
    dl[np.isnan(dl)] = -np.inf
    return dl, tie, vmag


def _dot_err(n: int) -> float:
    """The relative error allowed for a float32 sum of ``n`` products (``n·u`` with
    ``u = 2^-24``, twice over, and never below :data:`_U32`)."""
    return max(_U32, 4.0 * n * 2.0**-24)


def _relax(act: str, lw: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, ...]:
    """Linear bounds ``αl·x + βl <= σ(x) <= αu·x + βu`` on ``[lw, up]`` (elementwise)."""
    if act == "relu":
        pos, neg = lw >= 0, up <= 0
        span = np.where(pos | neg, 1.0, up - lw)
        au = np.where(pos, 1.0, np.where(neg, 0.0, up / span))
        bu = np.where(pos | neg, 0.0, -au * lw)
        al = np.where(pos, 1.0, np.where(neg, 0.0, (up > -lw).astype(np.float64)))
        bl = np.zeros_like(lw)
        bu = bu + 1e-12 * (np.abs(lw) + np.abs(up))
        return al, bl, au, bu
    # tanh: both bounds with the chord's slope, offset by the extremes of tanh(x) - αx
    mid = (lw + up) / 2.0
    span = up - lw
    narrow = span < 1e-9
    tl, tu = np.tanh(lw), np.tanh(up)
    alpha = np.where(narrow, 1.0 - np.tanh(mid) ** 2, (tu - tl) / np.where(narrow, 1.0, span))
    alpha = np.clip(alpha, 0.0, 1.0)
    cands = [lw, up]
    inner = np.arctanh(np.sqrt(np.clip(1.0 - alpha, 0.0, 1.0 - 1e-16)))
    for x in (inner, -inner):
        cands.append(np.clip(x, lw, up))
    g = np.stack([np.tanh(x) - alpha * x for x in cands])
    slack = 1e-12 * (1.0 + np.abs(lw) + np.abs(up)) + np.where(narrow, span, 0.0) + _TANH_ERR
    bl = g.min(axis=0) - slack
    bu = g.max(axis=0) + slack
    return alpha, bl, alpha, bu


class _Layer:
    """The first layer and activation of one net over a batch of boxes, relaxed."""

    def __init__(self, nets: QNets, lo: np.ndarray, hi: np.ndarray, q: int) -> None:
        c = nets.centre.detach().double().numpy()
        ih = nets.inv_half.detach().double().numpy()
        self.w1 = nets.w1[q].detach().double().numpy()  # [d, H]
        self.b1 = nets.b1[q].detach().double().numpy()
        xl, xu = (lo - c) * ih, (hi - c) * ih
        smax = np.maximum(np.abs(lo), np.abs(hi))
        ex = 2.0**-20 * ((2.0 * smax + np.abs(c)) * ih + np.maximum(np.abs(xl), np.abs(xu)))
        self.xl, self.xu = xl - ex - 1e-300, xu + ex + 1e-300
        xc, xr = (self.xl + self.xu) / 2.0, (self.xu - self.xl) / 2.0
        aw = np.abs(self.w1)
        xmax = np.maximum(np.abs(self.xl), np.abs(self.xu))
        self.u_pre = _dot_err(self.w1.shape[0] + 1)
        self.u_out = _dot_err(self.w1.shape[1] + 1)
        self.e_pre = self.u_pre * (xmax @ aw + np.abs(self.b1)) + 1e-300
        hc, hr = xc @ self.w1 + self.b1, xr @ aw
        self.l, self.u = hc - hr - self.e_pre, hc + hr + self.e_pre
        self.al, self.bl, self.au, self.bu = _relax(nets.activation, self.l, self.u)
        act = np.tanh if nets.activation == "tanh" else (lambda x: np.maximum(x, 0.0))
        err = _TANH_ERR if nets.activation == "tanh" else 0.0
        self.hmax = np.maximum(np.abs(act(self.l)), np.abs(act(self.u))) + err

    def lower(self, cw: np.ndarray, cb: np.ndarray) -> np.ndarray:
        """``[M, P]``: lower bounds of ``cw[p]·σ(h) + cb[p]`` over each box (exact arithmetic
        on the computed activations, the pre-activation rounding included)."""
        cp, cn = np.maximum(cw, 0.0), np.minimum(cw, 0.0)
        cpt, cnt = np.ascontiguousarray(cp.T), np.ascontiguousarray(cn.T)
        cabs = np.abs(cnt)
        # Λ[m, p, h] = cp[p, h]·αl[m, h] + cn[p, h]·αu[m, h], never formed: each term below
        # is a matrix product with cp or cn (one of the two is 0 at every (p, h))
        xc, xr = (self.xl + self.xu) / 2.0, (self.xu - self.xl) / 2.0
        out = self.bl @ cpt + self.bu @ cnt + cb[None]
        out += (self.al * self.b1) @ cpt + (self.au * self.b1) @ cnt
        out -= (self.al * self.e_pre) @ cpt + (self.au * self.e_pre) @ cabs
        for i in range(self.w1.shape[0]):  # the input dimensions: coef[m, p] of x_i
            coef = (self.al * self.w1[i]) @ cpt + (self.au * self.w1[i]) @ cnt
            out += coef * xc[:, i : i + 1] - np.abs(coef) * xr[:, i : i + 1]
        return out

    def out_err(self, w2: np.ndarray, b2: np.ndarray) -> np.ndarray:
        """``[M, O]``: the float32 rounding allowed for each output."""
        return self.u_out * (self.hmax @ np.abs(w2) + np.abs(b2)[None]) + 1e-300

    def outputs(self, w2: np.ndarray, b2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``[M, O]`` lower and upper bounds of each computed output."""
        err = self.out_err(w2, b2)
        low = self.lower(w2.T, b2) - err
        up = -self.lower(-w2.T, -b2) + err
        return low, up


def _zero_ties(w2: np.ndarray, b2: np.ndarray, cols: list[np.ndarray]) -> np.ndarray:
    """``[A, A]``: outputs that are the same float at every input (all-zero last-layer
    weights and equal biases, for each set of columns in ``cols``)."""
    a = cols[0].size
    tie = np.ones((a, a), dtype=bool)
    for c in cols:
        zero = ~(w2[:, c] != 0).any(axis=0)
        tie &= zero[:, None] & zero[None, :] & (b2[c][:, None] == b2[c][None, :])
    return tie


def _qnets_order(
    nets: QNets, lo: np.ndarray, hi: np.ndarray, q: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    layer = _Layer(nets, lo, hi, q)
    w2 = nets.w2[q].detach().double().numpy()  # [H, O]
    b2 = nets.b2[q].detach().double().numpy()
    a = nets.num_actions
    m = lo.shape[0]
    vcol, dcol = np.arange(a), np.arange(a, 2 * a)
    c = nets.value_offset
    if not nets.survival:
        zl, zu = layer.outputs(w2, b2)  # [M, A]
        err = layer.out_err(w2, b2)
        bi, ai = np.meshgrid(vcol, vcol, indexing="ij")  # pairs [b, a]
        dw = (w2[:, bi] - w2[:, ai]).reshape(w2.shape[0], -1).T  # [A*A, H]
        db = (b2[bi] - b2[ai]).reshape(-1)
        dz = layer.lower(dw, db).reshape(m, a, a) - err[:, :, None] - err[:, None, :]
        tie = np.broadcast_to(_zero_ties(w2, b2, [vcol]), (m, a, a)).copy()
        if nets.value_map == "identity":
            vmag = np.maximum(np.abs(zl), np.abs(zu)).max(axis=1)
            return dz, tie, vmag
        over = (zu > _EXP_SAFE).any(axis=1)
        zl, zu, dzc = (
            np.minimum(zl, _EXP_SAFE),
            np.minimum(zu, _EXP_SAFE),
            np.minimum(dz, _EXP_SAFE),
        )
        k = np.expm1(dzc)
        za = np.where(k >= 0, zl[:, None, :], zu[:, None, :])  # z_a's end that minimises
        vhi = np.exp(zu)
        verr = 2.0**-19 * (vhi + c)
        dl = np.exp(za) * k - verr[:, :, None] - verr[:, None, :] - 1e-12 * vhi[:, None, :]
        dl[over] = -np.inf
        tie[over] = False
        return dl, tie, vhi.max(axis=1) + c
    lo_o, up_o = layer.outputs(w2, b2)  # [M, 2A]
    zl, zu = lo_o[:, :a], up_o[:, :a]
    alive_lo = _sigmoid(-up_o[:, a:])
    alive_hi = _sigmoid(-lo_o[:, a:])
    tie = np.broadcast_to(_zero_ties(w2, b2, [vcol, dcol]), (m, a, a)).copy()
    if nets.value_map == "identity":
        prods = np.stack([zl * alive_lo, zl * alive_hi, zu * alive_lo, zu * alive_hi])
        vl, vu = prods.min(axis=0), prods.max(axis=0)
        zabs = np.maximum(np.abs(zl), np.abs(zu))
        verr = 2.0**-18 * (zabs + 1e-300)
    else:
        over = (zu > _EXP_SAFE).any(axis=1)
        vl = np.maximum(np.exp(np.minimum(zl, _EXP_SAFE)) - c, 0.0) * alive_lo
        vu = np.maximum(np.exp(np.minimum(zu, _EXP_SAFE)) - c, 0.0) * alive_hi
        verr = 2.0**-16 * (vu + c) * (1.0 + abs(math.log(c)) + np.abs(np.log(vu + c)))
    dl = vl[:, :, None] - vu[:, None, :] - verr[:, :, None] - verr[:, None, :]
    if nets.value_map == "log":
        dl[over] = -np.inf
        tie[over] = False
    vmag = np.maximum(np.abs(vl), np.abs(vu)).max(axis=1) + (
        0.0 if nets.value_map == "identity" else c
    )
    return dl, tie, vmag


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(x / 2.0))


# ---------------------------------------------------------------------- nearest points
def _near(
    points: np.ndarray, lo: np.ndarray, hi: np.ndarray, k: int, rel: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(box, point)``, sorted by box, where the point can be among the ``k``
    nearest of ``points`` to some state of the box, with distances computed within a
    relative error ``rel`` of the squared magnitudes."""
    centre = (lo + hi) / 2.0
    hd = np.linalg.norm(hi - lo, axis=1) / 2.0
    k = min(k, points.shape[0])
    tree = cKDTree(points)
    dk, _ = tree.query(centre, k=k)
    dk = np.asarray(dk).reshape(len(centre), -1)[:, -1]
    scale = np.maximum(np.abs(lo), np.abs(hi)).max(axis=1) + float(np.abs(points).max())
    reach = dk + hd  # >= the k-th least greatest distance
    tol2 = rel * (reach**2 + reach * scale + 1e-6 * scale**2) + 1e-300
    radius = (reach + np.sqrt(tol2) + hd) * (1.0 + 1e-9) + 1e-12
    lists = tree.query_ball_point(centre, radius, return_sorted=False)
    lens = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
    box = np.repeat(np.arange(len(lists)), lens)
    pt = np.fromiter((i for x in lists for i in x), dtype=np.int64, count=int(lens.sum()))
    p = points[pt]
    gap = np.maximum(np.maximum(lo[box] - p, p - hi[box]), 0.0)
    dmin2 = (gap**2).sum(axis=1)
    far = np.maximum(np.abs(p - lo[box]), np.abs(p - hi[box]))
    dmax2 = (far**2).sum(axis=1)
    order = np.lexsort((dmax2, box))
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
    kth = dmax2[order][starts + k - 1]
    keep = dmin2 <= kth[box] + tol2[box]
    return box[keep], pt[keep]


def _segment_diffs(
    box: np.ndarray, vals: np.ndarray, m: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per box: least ``v_b - v_a``, whether ``v_b == v_a`` and ``v_b == v_a == 0`` for all
    its rows, and the largest ``|v|``; ``box`` sorted, every box present."""
    starts = np.flatnonzero(np.r_[True, box[1:] != box[:-1]])
    if starts.size != m:
        raise CheckError("internal: a box without candidate points")
    diff = vals[:, :, None] - vals[:, None, :]  # [T, b, a]
    dmin = np.minimum.reduceat(diff, starts, axis=0)
    same = np.logical_and.reduceat(diff == 0, starts, axis=0)
    zero = np.logical_and.reduceat(vals == 0, starts, axis=0)
    vmag = np.maximum.reduceat(np.abs(vals).max(axis=1), starts)
    return dmin, same, zero[:, :, None] & zero[:, None, :], vmag


def _centroid_order(
    nets: Any, lo: np.ndarray, hi: np.ndarray, q: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m, a = lo.shape[0], nets.num_actions
    size = int(nets.sizes[q])
    if size == 0:  # every value 0: the lowest valid action
        return np.zeros((m, a, a)), np.ones((m, a, a), dtype=bool), np.zeros(m)
    pts = nets.centroids[q, :size].detach().double().numpy()
    table = nets.table[q, :size].detach().double().numpy()
    box, pt = _near(pts, lo, hi, 1, 2.0**-18)
    dmin, same, _, vmag = _segment_diffs(box, table[pt], m)
    return dmin, same, vmag


def _kernel_order(
    nets: Any, lo: np.ndarray, hi: np.ndarray, q: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = lo.shape[0]
    pts = nets.support[q].detach().double().numpy()
    qv = nets.qvals[q].detach().double().numpy()
    k = min(int(nets.neighbours), pts.shape[0])
    box, pt = _near(pts, lo, hi, k, 2.0**-36)
    dmin, _, zero, vmag = _segment_diffs(box, qv[pt], m)
    # a convex combination (weights sum to 1 within rounding), rounded to float32 at the end
    count = np.bincount(box, minlength=m)
    fixed = np.flatnonzero(count == k)  # the same k neighbours everywhere in the box
    if fixed.size:
        sel = np.isin(box, fixed)
        p = pt[sel].reshape(fixed.size, k)
        dmin[fixed] = np.maximum(
            dmin[fixed], _weighted_lower(pts, qv, p, lo[fixed], hi[fixed], float(nets.bandwidth))
        )
    dl = dmin - 2.0**-21 * vmag[:, None, None] - 1e-300
    return dl, zero, vmag


def _weighted_lower(
    pts: np.ndarray, qv: np.ndarray, p: np.ndarray, lo: np.ndarray, hi: np.ndarray, h: float
) -> np.ndarray:
    """``[M, A, A]``: the least ``Σ_p w_p (v_pb - v_pa)`` over the Gaussian weights the
    box's fixed neighbours ``p`` (``[M, k]``) can have: each weight lies between its value
    with its own distance greatest and the others' least and the reverse, the weights sum
    to 1, and the least is the fractional knapsack (lower ends, then the rest to the
    smallest differences first)."""
    x = pts[p]  # [M, k, d]
    gap = np.maximum(np.maximum(lo[:, None, :] - x, x - hi[:, None, :]), 0.0)
    d2lo = (gap**2).sum(axis=2)
    far = np.maximum(np.abs(x - lo[:, None, :]), np.abs(x - hi[:, None, :]))
    d2hi = (far**2).sum(axis=2)
    base = d2lo.min(axis=1, keepdims=True)
    elo = np.exp(-(d2hi - base) / (2.0 * h * h))
    ehi = np.exp(-(d2lo - base) / (2.0 * h * h))
    slo, shi = elo.sum(axis=1, keepdims=True), ehi.sum(axis=1, keepdims=True)
    wlo = elo / np.maximum(elo + (shi - ehi), 1e-300)
    whi = np.minimum(ehi / np.maximum(ehi + (slo - elo), 1e-300), 1.0)
    wlo = np.maximum(wlo * (1 - 1e-9) - 1e-15, 0.0)
    whi = np.minimum(whi * (1 + 1e-9) + 1e-15, 1.0)
    v = qv[p]  # [M, k, A]
    delta = v[:, :, :, None] - v[:, :, None, :]  # [M, k, b, a]
    order = np.argsort(delta, axis=1)
    ds = np.take_along_axis(delta, order, axis=1)
    cap = np.take_along_axis(
        np.broadcast_to((whi - wlo)[:, :, None, None], delta.shape), order, axis=1
    )
    rest = np.maximum(1.0 - wlo.sum(axis=1), 0.0)[:, None, None, None]
    before = np.cumsum(cap, axis=1) - cap
    alloc = np.clip(rest - before, 0.0, cap)
    out = (wlo[:, :, None, None] * delta).sum(axis=1) + (alloc * ds).sum(axis=1)
    # the weights' sum may fall short of 1 by rounding: never below the plain least
    return out - 1e-12 * np.abs(v).max(axis=(1, 2))[:, None, None]


# ---------------------------------------------------------------------- the correction
def _with_correction(
    policy: Policy,
    dl: np.ndarray,
    tie: np.ndarray,
    vmag: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    qs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    corr = policy.correction
    assert corr is not None
    ae = int(corr.values.shape[1])
    dmin, dzero, cmin, cmax = _correction_ranges(corr, lo, hi, qs)
    dl = dl.copy()
    dl[:, :ae, :ae] += dmin
    dl[:, ae:, :ae] -= cmax[:, None, :]
    dl[:, :ae, ae:] += cmin[:, :, None]
    cmag = np.maximum(np.abs(cmin), np.abs(cmax)).max(axis=1) if ae else np.zeros(len(qs))
    dl -= (2.0**-50 * (vmag + cmag) + 1e-300)[:, None, None]
    tie = tie.copy()
    tie[:, :ae, :ae] &= dzero
    flat = (cmin == 0) & (cmax == 0)  # [M, ae]
    tie[:, ae:, :ae] &= flat[:, None, :]
    tie[:, :ae, ae:] &= flat[:, :, None]
    return dl, tie


def _correction_ranges(
    corr: Any, lo: np.ndarray, hi: np.ndarray, qs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per box over the cells it meets: least ``c_b - c_a``, whether that difference is 0
    on every cell, and each action's least and greatest correction."""
    m, ae = len(qs), int(corr.values.shape[1])
    dims = np.asarray(corr.dims, dtype=np.int64)
    ilo = np.clip(np.floor((lo - corr.low) / corr.cell), 0, dims - 1).astype(np.int64)
    ihi = np.clip(np.floor((hi - corr.low) / corr.cell), 0, dims - 1).astype(np.int64)
    sides = ihi - ilo + 1
    count = np.prod(sides.astype(np.float64), axis=1)
    dmin = np.zeros((m, ae, ae))
    dzero = np.ones((m, ae, ae), dtype=bool)
    cmin = np.zeros((m, ae))
    cmax = np.zeros((m, ae))
    big = count > MAX_CORRECTION_CELLS
    keys = np.asarray(corr.keys, dtype=np.int64)
    values = np.asarray(corr.values, dtype=np.float64)
    cells = int(np.prod(dims.astype(object)))
    for q in np.unique(qs[big]).tolist():
        rows = np.flatnonzero(big & (qs == q))
        sel = (keys >= q * cells) & (keys < (q + 1) * cells)
        v = np.concatenate([values[sel], np.zeros((1, ae))])  # a cell without a row: 0
        diff = v[:, :, None] - v[:, None, :]
        dmin[rows] = diff.min(axis=0)
        dzero[rows] = (diff == 0).all(axis=0)
        cmin[rows], cmax[rows] = v.min(axis=0), v.max(axis=0)
    small = np.flatnonzero(~big)
    strides = np.ones(dims.size, dtype=np.int64)
    for i in range(dims.size - 2, -1, -1):
        strides[i] = strides[i + 1] * dims[i + 1]
    budget = 1 << 18
    pos = 0
    while pos < small.size:
        cum = np.cumsum(count[small[pos:]])
        end = pos + max(1, int(np.searchsorted(cum, budget, side="right")))
        rows = small[pos:end]
        pos = end
        n = count[rows].astype(np.int64)
        box = np.repeat(np.arange(rows.size), n)
        off = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        flat = np.zeros_like(off)
        for i in range(dims.size - 1, -1, -1):
            side = sides[rows, i][box]
            flat += (ilo[rows, i][box] + off % side) * strides[i]
            off //= side
        key = qs[rows][box] * cells + flat
        vals = np.zeros((key.size, ae))
        if keys.size:
            at = np.minimum(np.searchsorted(keys, key), keys.size - 1)
            hit = keys[at] == key
            vals[hit] = values[at[hit]]
        starts = np.cumsum(n) - n
        diff = vals[:, :, None] - vals[:, None, :]
        dmin[rows] = np.minimum.reduceat(diff, starts, axis=0)
        dzero[rows] = np.logical_and.reduceat(diff == 0, starts, axis=0)
        cmin[rows] = np.minimum.reduceat(vals, starts, axis=0)
        cmax[rows] = np.maximum.reduceat(vals, starts, axis=0)
    return dmin, dzero, cmin, cmax


# ---------------------------------------------------------------------- the idle rule
def _idle_outcomes(
    policy: Policy,
    product: Any,
    lo: np.ndarray,
    hi: np.ndarray,
    qs: np.ndarray,
    valid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Which of the idle rule's outcomes (fitted, without idle, idle) each box can show, and
    ``bool[M, A]``: the actions its inward step may take there."""
    idle = int(policy.idle_action)  # type: ignore[arg-type]
    full = (1 << max(product.automaton.num_sets, 1)) - 1
    codes = idle_codes(product.delta, product.marks, product.dead, full)[qs]  # [M, V]
    letters = possible_letters(product, lo, hi)
    has = {c: (letters & (codes == c)).any(axis=1) for c in (FITTED, WORST, BEST)}
    idle_ok = valid[:, idle]
    other_ok = np.delete(valid, idle, axis=1).any(axis=1)
    fires = idle_ok & other_ok
    worst_s = has[WORST] & fires
    fit_s = has[FITTED] | (has[WORST] & ~fires)
    best_s = np.zeros(len(qs), dtype=bool)
    inward = np.zeros(valid.shape, dtype=bool)
    margin = policy.idle_stay_margin
    if margin is None:
        fit_s |= has[BEST]
        return fit_s, worst_s, best_s, inward
    best_rows = has[BEST] & idle_ok
    fit_s |= has[BEST] & ~idle_ok
    if margin == 0:
        return fit_s, worst_s, best_rows, inward
    rows = np.flatnonzero(best_rows)
    may_fire, may_not = _stay_clear(product, lo[rows], hi[rows], float(margin), letters[rows])
    best_s[rows] = may_fire
    if not policy.idle_inward:
        fit_s[rows] |= may_not
        return fit_s, worst_s, best_s, inward
    near = rows[may_not]
    step, fallback = _inward_step(policy, product, lo[near], hi[near], valid[near])
    inward[near] = step
    fit_s[near] |= fallback
    return fit_s, worst_s, best_s, inward


def _inward_step(
    policy: Policy, product: Any, lo: np.ndarray, hi: np.ndarray, valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The inward step's possible actions on each box (``bool[M, A]``), and ``bool[M]``:
    whether somewhere in the box no action may keep the letter surely (then the fitted
    choice is possible too).

    ``K`` (the actions whose successor box from the *whole* box keeps the box's labels, all
    of them known there) is kept at every point of the box; an action can be kept at some
    point only if the box's successor box may show the box's labels.  The score — the clearance at
    the clipped nominal successor — is 1-Lipschitz in the state, so over the box it lies
    within the half-diagonal of its value at the centre; an action is possible where its
    greatest score reaches the least score of the best member of ``K``.  With ``K`` empty
    every valid env action is possible, and the fitted choice too.
    """
    env = product.env
    m, a_all = valid.shape
    ne = int(policy.num_env_actions)
    out = np.zeros((m, a_all), dtype=bool)
    if not m:
        return out, np.zeros(0, dtype=bool)
    cols = np.asarray(product.label_columns, dtype=np.int64)
    must, may = _box_labels(env, lo, hi)
    own = must[:, cols]
    known = (own == may[:, cols]).all(axis=1)
    keep = np.zeros((m, ne), dtype=bool)
    may_keep = np.zeros((m, ne), dtype=bool)
    point = (hi == lo).all(axis=1)
    boxes = [env.successor_box(lo, hi, a) for a in range(ne)]  # one labelling call for all
    all_must, all_may = _box_labels(
        env,
        np.concatenate([np.asarray(b[0]) for b in boxes]),
        np.concatenate([np.asarray(b[1]) for b in boxes]),
    )
    for a in range(ne):
        smust = all_must[a * m : (a + 1) * m, cols]
        smay = all_may[a * m : (a + 1) * m, cols]
        keep[:, a] = known & ((smust == own) & (smay == own)).all(axis=1)
        # a point's successor boxes from the cell are its own; else the cell's successor
        # box holds each point's, so a kept letter is one it may show and need not leave
        may_keep[:, a] = np.where(
            point, keep[:, a], ~known | ((smay | ~own) & (~smust | own)).all(axis=1)
        )
    keep &= valid[:, :ne]
    may_keep &= valid[:, :ne]
    blo, bhi = (np.asarray(v, dtype=np.float64) for v in env.bounds())
    centre = (lo + hi) / 2.0
    hd = np.linalg.norm(hi - lo, axis=1) / 2.0
    pts = np.clip(centre[:, None, :] + inward_offsets(env, ne)[None], blo, bhi)
    got = env.label_clearance(pts.reshape(m * ne, -1))
    has: np.ndarray = np.asarray(keep.any(axis=1), dtype=bool)
    if got is None:
        out[:, :ne] = valid[:, :ne]
        return out, np.ones(m, dtype=bool)
    c = np.asarray(got, dtype=np.float64).reshape(m, ne)
    fin = np.isfinite(c)
    eps = 1e-9 * (1.0 + np.abs(np.where(fin, c, 0.0)) + hd[:, None])
    s_lo = np.where(fin, c - hd[:, None] - eps, c)
    s_hi = np.where(fin, c + hd[:, None] + eps, c)
    best_lo = np.where(keep, s_lo, -np.inf).max(axis=1)
    cand = may_keep & (s_hi >= best_lo[:, None])
    out[:, :ne] = np.where(has[:, None], cand, valid[:, :ne])
    return out, ~has


def _stay_clear(
    product: Any, lo: np.ndarray, hi: np.ndarray, margin: float, own: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Whether somewhere in each box the stay margin may be clear (the rule idles) and
    whether somewhere it may not be (the fitted values choose)."""
    env = product.env
    if not len(lo):
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    clearance = getattr(env, "label_clearance", None)
    centre = (lo + hi) / 2.0
    hd = np.linalg.norm(hi - lo, axis=1) / 2.0
    c = None if clearance is None else clearance(centre)
    if c is not None:
        c = np.asarray(c, dtype=np.float64)
        eps = 1e-9 * (1.0 + np.abs(np.where(np.isfinite(c), c, 0.0)) + hd)
        # the clearance is 1-Lipschitz: within hd of its centre value over the box
        return c + hd + eps > margin, c - hd - eps <= margin
    offs = probe_offsets(lo.shape[1], margin)
    r, p = lo.shape[0], offs.shape[0]
    plo = (lo[:, None, :] + offs[None]).reshape(-1, lo.shape[1])
    phi = (hi[:, None, :] + offs[None]).reshape(-1, lo.shape[1])
    pl = possible_letters(product, plo, phi).reshape(r, p, -1)
    single = own.sum(axis=1) == 1
    same = (pl == own[:, None, :]).all(axis=2) & (pl.sum(axis=2) == 1)
    no_change = single & same.all(axis=1)
    change = (~(pl & own[:, None, :]).any(axis=2)).any(axis=1)
    return ~change, ~no_change


def possible_letters(product: Any, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``bool[M, num_letters]``: the letters (valuations over the formula's APs) some state
    of each box may show, from the env's ``box_labels`` (sound over-approximation)."""
    env = product.env
    m = lo.shape[0]
    nv = int(product.num_letters)
    if nv > MAX_LETTERS:
        return np.ones((m, nv), dtype=bool)
    must, may = _box_labels(env, lo, hi)
    nl = len(env.label_names)
    if must.shape != (m, nl) or may.shape != (m, nl):
        raise CheckError(f"box_labels must return two bool[{m}, {nl}] arrays")
    may = may | must
    cols = np.asarray(product.label_columns, dtype=np.int64)
    v = np.arange(nv)
    ok = np.ones((m, nv), dtype=bool)
    for i, col in enumerate(cols.tolist()):
        bit = ((v >> i) & 1).astype(bool)
        ok &= np.where(bit[None, :], may[:, col : col + 1], ~must[:, col : col + 1])
        for j in range(i):
            if cols[j] == col:  # two APs reading one label see it alike
                ok &= (bit == ((v >> j) & 1).astype(bool))[None, :]
    ok[~ok.any(axis=1)] = True  # never: an env whose must/may contradict; stay sound
    return ok


def _box_labels(env: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(must, may)`` from the env's ``box_labels`` (a spec's inline regions'
    :class:`~ltlsynth.spec.WithRegions` has its own); for another wrapper that adds label
    columns (``env.env`` and ``env.regions``) the wrapped env's, then the added regions by
    their bounding boxes (may where the box meets one, never must)."""
    inner = getattr(env, "__dict__", {}).get("env")
    extra = getattr(env, "__dict__", {}).get("regions")
    if callable(getattr(type(env), "box_labels", None)):
        must, may = env.box_labels(lo, hi)
        return np.asarray(must, dtype=bool), np.asarray(may, dtype=bool)
    if inner is not None and isinstance(extra, dict) and extra:
        must, may = _box_labels(inner, lo, hi)
        add = np.zeros((len(lo), len(extra)), dtype=bool)
        for j, region in enumerate(extra.values()):
            rlo, rhi = (np.asarray(x, dtype=np.float64) for x in region.bounding_box())
            add[:, j] = ((lo <= rhi) & (hi >= rlo)).all(axis=1)
        none = np.zeros_like(add)
        return np.concatenate([must, none], axis=1), np.concatenate([may, add], axis=1)
    if hasattr(env, "box_labels"):
        must, may = env.box_labels(lo, hi)
    else:
        must, may = labels_by_clearance(env, lo, hi)
    return np.asarray(must, dtype=bool), np.asarray(may, dtype=bool)


def labels_by_clearance(env: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(must, may)`` for an env without ``box_labels``: for a map, the centre's labels
    where its ``label_clearance`` (no nearer point has other labels) exceeds the box's
    half-diagonal; else (and for any other env) every label may and none must hold."""
    m, nl = lo.shape[0], len(env.label_names)
    # only a map's own clearance speaks for every label column (a wrapper that adds label
    # columns, as a spec's inline regions do, hands on the map's clearance without them)
    clearance = getattr(env, "label_clearance", None) if type(env) is MapEnv else None
    centre = (lo + hi) / 2.0
    c = None if clearance is None or not m else clearance(centre)
    if c is None:
        return np.zeros((m, nl), dtype=bool), np.ones((m, nl), dtype=bool)
    hd = np.linalg.norm(hi - lo, axis=1) / 2.0
    sure = np.asarray(c, dtype=np.float64) > hd * (1.0 + 1e-9) + 1e-12
    lab = np.asarray(env.labels_batch(centre), dtype=bool)
    return lab & sure[:, None], lab | ~sure[:, None]
