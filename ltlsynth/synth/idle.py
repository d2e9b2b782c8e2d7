"""The idle action's value where the automaton knows it: a choice rule for greedy policies.

An environment may declare an *idle* action, one whose successor is the state itself up to
a jitter far below a move (:attr:`ltlsynth.envs.base.LabelledEnv.idle_action`, a rover's
"stay").  In the product, idling at ``(s, q)`` reads the letter ``L(s)`` again from ``q``.
Where that letter loops on ``q``, the Bellman equation gives the idle action's value
exactly, whatever a fitted net says:

* **a loop that closes no accepting cycle** (no marks): ``Q(s, idle) = γ·V(s) <= V(s)``, so
  idling is never better than the best other action, and it is strictly worse wherever
  ``V(s) > 0``.  The rule takes the best other action;
* **a loop that marks every acceptance set**: every idle step is an accepting-frontier hit,
  so ``Q(s, idle) = r_p / (1 - γ)``, the largest value any action can have.  Idling is
  optimal, and the rule takes it, with a *stay margin* (below);
* a letter on which ``q`` has no edge, or an edge into a dead state, ends the run
  (value 0): the rule takes the best other action.

Everywhere else (the letter moves ``q`` elsewhere, or the loop marks only some sets of a
generalised condition) the idle action keeps its fitted value.

The stay margin.  An idle step moves the state by up to the env's jitter
(:attr:`ltlsynth.envs.base.LabelledEnv.idle_jitter`, 0.02 km on the Mars maps), and many
idle steps add up to a random walk: taken at a region's rim, the idle action carries a run
out of it (traced on Mars Experiment 1: seed 0 fell from 100 % to 92 %, its runs leaving
target 2 after 40-186 steps).  So the rule takes the idle action on an accepting loop only
where no label changes within :func:`stay_margin` of ``s``: four standard deviations of the
walk's drift over the horizon, past which a run of idle steps crosses with probability
below 1e-4.  An env that knows its geometry says how far each state is from a label change
(``label_clearance``: a map computes the distance to its regions' boundaries); for any
other env the rule reads the labels at probe points around ``s`` (two rings of axis and
diagonal directions, :func:`probe_offsets`).  Nearer a label change the fitted values
choose, as they do without the rule.

The inward step.  The margin holds for a horizon; over an infinite one the walk of idle
steps comes back to the margin again and again (a walk in the plane is recurrent), and each
time the fitted values choose there, a run may step out: under "stay there forever" the
probability of the property is then below the horizon's figure, and a sound bound on it is
0.  So on an accepting loop within the margin the rule takes, instead of the fitted choice,
an action whose every successor keeps the letter — by the same Bellman argument such an
action is worth as much as idling, ``r_p / (1 - γ)`` — and among those the one that leads
deepest into the region: the greatest clearance at the point its nominal displacement
reaches (:func:`inward_offsets`; the clip to the env's bounds keeps the score 1-Lipschitz
in ``s``, which the sound check's bounds over boxes use).  "Every successor keeps the
letter" is decided over the action's successor box (``successor_box``, ``box_labels``:
sound, never sampled).  Where no action keeps the letter surely, the fitted values choose,
as before.  The step needs an env with ``successor_box``, ``box_labels``,
``label_clearance`` and ``bounds`` (a map has them); a policy file says whether its rule
takes it (``idle_rule.inward``; older files do not).

Why at the choice and not in the fit: a fitted net extrapolates the idle column where the
data hold no idle row, and greedy runs then stall on an overvalued "stay" (traced on Mars
Experiment 1, ``docs/lcnfq.md``).  Adding idle rows to the fit
(:func:`ltlsynth.synth.experience.with_idle_rows`) fixes the column but changes every
other value too; the rule changes the choice only where the automaton settles the value.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from ltlsynth.synth.protocol import ProductLike
from ltlsynth.synth.qnets import QNets

__all__ = [
    "BEST",
    "FITTED",
    "INWARD",
    "UNKNOWN",
    "WORST",
    "ClearanceMemo",
    "FiniteGrid",
    "IdleRule",
    "idle_codes",
    "inward_offsets",
    "inward_supported",
    "probe_offsets",
    "stay_margin",
]

#: Codes of :func:`idle_codes`: keep the fitted value, never idle, always idle.
FITTED, WORST, BEST = 0, -1, 1
#: Code of a row the inward step rules (:meth:`IdleRule.row_codes`): an accepting loop
#: within the stay margin of a label change.
INWARD = 2
#: A row whose code :meth:`IdleRule.apply` is to find itself (its ``known`` argument).
UNKNOWN = 3


def inward_supported(env: Any) -> bool:
    """Whether ``env`` has what the inward step reads (module docstring)."""
    return all(
        callable(getattr(env, name, None))
        for name in ("successor_box", "box_labels", "label_clearance", "bounds")
    )


def inward_offsets(env: Any, num_actions: int) -> np.ndarray:
    """``float64[A, d]``: each action's nominal displacement, the centre of its successor box
    from the centre of the env's ``bounds()`` minus that centre (a move's mean step; ~0 for
    the idle action)."""
    lo, hi = (np.asarray(v, dtype=np.float64) for v in env.bounds())
    p = ((lo + hi) / 2.0)[None, :]
    out = np.zeros((num_actions, p.shape[1]))
    for a in range(num_actions):
        slo, shi = env.successor_box(p, p, a)
        out[a] = (
            np.asarray(slo, dtype=np.float64)[0] + np.asarray(shi, dtype=np.float64)[0]
        ) / 2 - p[0]
    return out


def idle_codes(delta: np.ndarray, marks: np.ndarray, dead: np.ndarray, full: int) -> np.ndarray:
    """``int8[num_q, num_letters]``: what idling on letter ``v`` in state ``q`` is worth.

    ``delta[q, v]`` is the successor (-1: no edge), ``marks[q, v]`` its acceptance bitmask,
    ``dead[q]`` whether no accepting cycle is reachable from ``q``, ``full`` the bitmask of
    all sets.  See the module docstring for the three codes.
    """
    delta = np.asarray(delta, dtype=np.int64)
    marks = np.asarray(marks, dtype=np.int64)
    dead = np.asarray(dead, dtype=bool)
    nq = delta.shape[0]
    codes = np.full(delta.shape, FITTED, dtype=np.int8)
    loop = delta == np.arange(nq)[:, None]
    ends = (delta < 0) | np.where(delta >= 0, dead[np.clip(delta, 0, None)], False)
    codes[loop & ((marks & full) == full)] = BEST
    codes[loop & (marks == 0)] = WORST
    codes[ends] = WORST  # an edge into the sink or a dead state ends the run, loop or not
    return codes


def stay_margin(jitter: float, horizon: int) -> float:
    """How far from a label change the idle action may be taken on an accepting loop.

    One idle step moves the state to a uniform point of the disc of radius ``jitter``, so
    each coordinate moves with variance ``jitter² / 4``; after ``horizon`` steps the drift
    along any line has standard deviation ``jitter·√horizon / 2``, and the margin is four
    of those.  On Mars (0.02 km, 300 steps) that is 0.69 km, beside targets of 9.56 km.
    """
    if not (math.isfinite(jitter) and jitter >= 0):
        raise ValueError(f"the idle jitter must be a finite number >= 0, got {jitter!r}")
    if horizon < 0:
        raise ValueError(f"the horizon must be >= 0, got {horizon}")
    return 2.0 * float(jitter) * math.sqrt(horizon)


def probe_offsets(dim: int, margin: float) -> np.ndarray:
    """``float[P, dim]``: the points, relative to ``s``, where the stay margin reads labels.

    The axis directions and, up to 4 dimensions, the pairwise diagonals, each at the
    margin and at half of it (two rings, so a region thinner than the margin that crosses
    the ring between two directions is still seen from the inner one).
    """
    eye = np.eye(dim)
    dirs = [eye, -eye]
    if dim <= 4:
        for i in range(dim):
            for j in range(i + 1, dim):
                for si in (1.0, -1.0):
                    for sj in (1.0, -1.0):
                        d = np.zeros(dim)
                        d[i], d[j] = si / math.sqrt(2.0), sj / math.sqrt(2.0)
                        dirs.append(d[None, :])
    unit = np.concatenate(dirs, axis=0)
    return np.concatenate([unit * margin, unit * (margin / 2.0)], axis=0)


class ClearanceMemo:
    """Each run's last measured clearance, so that a simulation measures it again only near
    the margin.

    A map's ``label_clearance`` is a distance to a set of boundaries, so it is 1-Lipschitz:
    a run whose clearance was ``c`` at ``p`` has at least ``c - |s - p|`` at ``s``.  Where
    that bound exceeds the margin (by :data:`SLACK` for the floats' rounding), the run is
    clear, as measuring would say; elsewhere it is measured and remembered.  So the rule's
    decisions are those of measuring at every step, and a run that idles deep inside a
    region is measured once.  One memo serves one simulation; runs are its row numbers.
    """

    #: How much more than the margin the carried bound must be (km on a map; the rounding
    #: of the distances is some 1e-14 of the coordinates).
    SLACK = 1e-7

    def __init__(self, n: int, dim: int) -> None:
        self.lower = np.full(n, -np.inf)
        self.at = np.zeros((n, dim))

    def near(
        self, clearance: Any, states: np.ndarray, runs: np.ndarray, margin: float
    ) -> np.ndarray | None:
        """``bool[N]``: ``clearance(states) <= margin`` row by row; None when it cannot say."""
        d = states - self.at[runs]
        bound = self.lower[runs] - np.sqrt((d * d).sum(axis=1))
        need = np.flatnonzero(~(bound > margin * (1.0 + 1e-9) + self.SLACK))
        out = np.zeros(len(runs), dtype=bool)
        if need.size:
            got = clearance(states[need])
            if got is None:
                return None
            c = np.asarray(got, dtype=np.float64)
            out[need] = c <= margin
            r = runs[need]
            self.lower[r] = c
            self.at[r] = states[need]
        return out


class IdleRule:
    """The idle rule for one product: adjusts the idle column of a batch of action values."""

    def __init__(
        self,
        product: ProductLike,
        idle: int,
        *,
        stay_margin: float | None = None,
        inward: bool = False,
    ) -> None:
        """``stay_margin``: also take the idle action on a loop marking every set, where the
        letter is the same at every probe point this close (:func:`stay_margin`); None: the
        fitted values choose there.  ``inward``: within the margin take the inward step
        (module docstring) instead of the fitted choice; ValueError where the env lacks what
        it reads or there is no margin."""
        if not 0 <= idle < product.num_env_actions:
            raise ValueError(f"idle action {idle} is not an environment action")
        if stay_margin is not None and not (math.isfinite(stay_margin) and stay_margin >= 0):
            raise ValueError(f"the stay margin must be a finite number >= 0, got {stay_margin!r}")
        self.idle = int(idle)
        self.stay_margin = None if stay_margin is None else float(stay_margin)
        full = (1 << max(product.automaton.num_sets, 1)) - 1
        self.codes = idle_codes(product.delta, product.marks, product.dead, full)
        #: The automaton states where some letter's idle loop marks every set.
        self.best_q = (self.codes == BEST).any(axis=1)
        self._labels = product.env.labels_batch
        self._letters = product.labels_to_valuation
        self._probes = probe_offsets(int(product.env.state_dim), self.stay_margin or 0.0)
        #: The env's exact clearance from a label change, when it has one (a map does).
        self._clearance = getattr(product.env, "label_clearance", None)
        self.inward = bool(inward)
        if self.inward:
            if self.stay_margin is None:
                raise ValueError("the inward step needs a stay margin")
            if not inward_supported(product.env):
                raise ValueError(
                    "the inward step needs an env with successor_box, box_labels, "
                    "label_clearance and bounds"
                )
            env: Any = product.env  # an IntervalEnv with a clearance (checked above)
            self._env = env
            self._num_env = int(product.num_env_actions)
            self._offsets = inward_offsets(env, self._num_env)
            blo, bhi = (np.asarray(v, dtype=np.float64) for v in env.bounds())
            self._bounds = (blo, bhi)
            self._inward_clearance: Any = env.label_clearance
            cols = getattr(product, "label_columns", None)
            self._cols = (
                np.arange(len(env.label_names))
                if cols is None
                else np.asarray(cols, dtype=np.int64)
            )

    @classmethod
    def of(cls, product: ProductLike, horizon: int | None = None) -> IdleRule | None:
        """The rule for ``product``'s env, or None when the env declares no idle action.

        With ``horizon`` the rule also takes the idle action on accepting loops, at the
        :func:`stay_margin` of the env's ``idle_jitter`` over that many steps, and the inward
        step within it where the env supports it (:func:`inward_supported`).
        """
        env = product.env
        if env.idle_action is None:
            return None
        margin = (
            None
            if horizon is None
            else stay_margin(float(getattr(env, "idle_jitter", 0.0)), int(horizon))
        )
        inward = margin is not None and margin > 0 and inward_supported(env)
        return cls(product, int(env.idle_action), stay_margin=margin, inward=inward)

    def inward_scores(self, states: np.ndarray) -> np.ndarray:
        """``float64[N, A_env]``: the inward step's score of each env action at each state,
        the clearance at the clipped nominal successor (module docstring)."""
        states = np.asarray(states, dtype=np.float64)
        n, a = states.shape[0], self._num_env
        pts = states[:, None, :] + self._offsets[None, :, :]
        pts = np.clip(pts, self._bounds[0], self._bounds[1]).reshape(n * a, -1)
        got = self._inward_clearance(pts) if n else np.zeros(0)
        if got is None:
            return np.full((n, a), -np.inf)
        return np.asarray(got, dtype=np.float64).reshape(n, a)

    def inward_keeps(self, states: np.ndarray) -> np.ndarray:
        """``bool[N, A_env]``: whether every successor of the action keeps the state's labels
        (those the formula reads), over its successor box."""
        states = np.asarray(states, dtype=np.float64)
        n = states.shape[0]
        own = np.asarray(self._env.labels_batch(states), dtype=bool)[:, self._cols]
        keep = np.zeros((n, self._num_env), dtype=bool)
        for a in range(self._num_env):
            slo, shi = self._env.successor_box(states, states, a)
            must, may = self._env.box_labels(np.asarray(slo), np.asarray(shi))
            must = np.asarray(must, dtype=bool)[:, self._cols]
            may = np.asarray(may, dtype=bool)[:, self._cols]
            keep[:, a] = ((must == own) & (may == own)).all(axis=1)
        return keep

    def inward_pick(self, states: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """``int64[N]``: the inward step's action at each state among the ``valid`` env
        actions (``bool[N, A_env]``), ties to the lowest index; -1 where no valid action
        keeps the letter surely."""
        score = self.inward_scores(states)
        score[~(self.inward_keeps(states) & valid)] = -np.inf
        pick = score.argmax(axis=1).astype(np.int64)
        pick[~np.isfinite(score.max(axis=1, initial=-np.inf))] = -1
        return pick

    def letters(self, states: np.ndarray) -> np.ndarray:
        """The letter (valuation index) of each state."""
        return np.asarray(self._letters(self._labels(np.asarray(states))), dtype=np.int64)

    def row_codes(
        self,
        states: np.ndarray,
        qs: np.ndarray,
        letters: np.ndarray | None = None,
        runs: np.ndarray | None = None,
        memo: ClearanceMemo | None = None,
    ) -> np.ndarray:
        """The code of idling at each ``(s, q)`` (``q >= 0``), the stay margin applied.

        With a stay margin, a BEST row with a label change within the margin (by the env's
        ``label_clearance``, else by the probe points) is FITTED, or INWARD with the inward
        step.  (Without one,
        :meth:`apply` leaves BEST rows to the fitted values.)  ``letters``: the states'
        letters (:meth:`letters`) when the caller has them already; ``memo`` and ``runs``
        (the rows' run numbers in it): a simulation's :class:`ClearanceMemo`, the same codes.
        """
        states = np.asarray(states, dtype=np.float64)
        qs = np.asarray(qs, dtype=np.int64)
        if not self.stay_margin:  # no margin (None), or a margin of 0: nothing to measure
            return self.codes[qs, self.letters(states) if letters is None else letters]
        near_rows = np.flatnonzero(self.best_q[qs])
        close: np.ndarray | None = None
        if self._clearance is not None:
            if memo is not None and runs is not None:
                close = memo.near(
                    self._clearance, states[near_rows], runs[near_rows], self.stay_margin
                )
            else:
                clear = self._clearance(states[near_rows])
                close = None if clear is None else np.asarray(clear) <= self.stay_margin
        if close is not None:
            if letters is None:
                letters = self.letters(states)
            changes = near_rows[close]
        else:
            # one labelling call: the states, then the probes of the rows whose automaton
            # state has an accepting idle loop
            n, k = states.shape[0], self._probes.shape[0]
            pts = states[near_rows][:, None, :] + self._probes[None, :, :]
            every = self.letters(np.concatenate([states, pts.reshape(-1, states.shape[1])]))
            letters, near = every[:n], every[n:].reshape(near_rows.size, k)
            changes = near_rows[(near != letters[near_rows][:, None]).any(axis=1)]
        codes = self.codes[qs, letters]
        codes[changes[codes[changes] == BEST]] = INWARD if self.inward else FITTED
        return codes

    def settle(
        self,
        states: np.ndarray,
        qs: np.ndarray,
        letters: np.ndarray,
        runs: np.ndarray | None,
        memo: ClearanceMemo | None,
        mask: np.ndarray,
        finite: Any,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rows (``q >= 0``) whose greedy choice is the idle action whatever the values,
        and the codes of the rows looked at (:data:`UNKNOWN` elsewhere, for :meth:`apply`'s
        ``known``).

        A row whose idle action is valid (``mask[q, idle]``) and whose code is BEST gets
        the idle column at ``+inf`` in :meth:`apply`, so the argmax is the idle action
        provided no other value of the row is ``+inf`` or NaN; ``finite(states, qs)``
        (:meth:`FiniteGrid.finite`) says where the values cannot be either.  Such rows need
        no nets: skipping them changes no action (``tests/test_settled_idle.py``).  Every
        row whose state has an accepting idle loop is looked at, as :meth:`apply` would,
        so the memo is asked once per row and step.
        """
        qs = np.asarray(qs, dtype=np.int64)
        looked = np.flatnonzero(self.best_q[qs])
        known = np.full(qs.shape[0], UNKNOWN, dtype=np.int8)
        stays = np.zeros(qs.shape[0], dtype=bool)
        if not looked.size:
            return stays, known
        codes = self.row_codes(
            states[looked],
            qs[looked],
            np.asarray(letters, dtype=np.int64)[looked],
            None if runs is None else runs[looked],
            memo,
        )
        known[looked] = codes
        ok = (codes == BEST) & np.asarray(mask, dtype=bool)[qs[looked], self.idle]
        ok &= finite(states[looked], qs[looked])
        stays[looked[ok]] = True
        return stays, known

    def apply(
        self,
        vals: torch.Tensor,
        states: np.ndarray,
        qs: np.ndarray,
        letters: np.ndarray | None = None,
        runs: np.ndarray | None = None,
        memo: ClearanceMemo | None = None,
        known: np.ndarray | None = None,
    ) -> torch.Tensor:
        """``vals`` ``[N, A]`` (masked: -inf at invalid actions) with the idle column ruled.

        WORST puts the idle action below every valid other action (it stays chosen only
        where it is the one valid action); BEST puts it above every other.  Only the rows
        where the idle action would win, and with a stay margin the rows in a state with an
        accepting idle loop, read their letters (the env's labels), so a choice that rarely
        idles costs little; ``letters`` (every row's, :meth:`letters`) spares even that, and
        ``memo``/``runs`` carry the clearance between steps (:meth:`row_codes`).
        ``known``: the rows' codes where the caller has taken them already
        (:meth:`row_codes` of the rows whose state has an accepting idle loop, so that the
        memo is not asked twice in one step; :data:`UNKNOWN` elsewhere).
        """
        # numpy on the small [N, A] table: a handful of array ops, each far cheaper than a
        # torch op's dispatch (the rule runs at every step of every test run)
        qs = np.asarray(qs, dtype=np.int64)
        v = vals.detach().cpu().numpy()
        wins = v.argmax(axis=1) == self.idle
        if self.stay_margin is not None:
            wins |= self.best_q[qs]
        pick = np.flatnonzero(wins)
        if not pick.size:
            return vals
        lt = None if letters is None else np.asarray(letters, dtype=np.int64)[pick]
        rn = None if runs is None else np.asarray(runs)[pick]
        if known is None:
            codes = self.row_codes(np.asarray(states)[pick], qs[pick], lt, rn, memo)
        else:
            codes = np.asarray(known)[pick].copy()
            ask = np.flatnonzero(codes == UNKNOWN)
            if ask.size:
                codes[ask] = self.row_codes(
                    np.asarray(states)[pick[ask]],
                    qs[pick[ask]],
                    None if lt is None else lt[ask],
                    None if rn is None else rn[ask],
                    memo,
                )
        out: np.ndarray | None = None
        # the inward step replaces the idle action where that is valid (as BEST does)
        inward = np.flatnonzero((codes == INWARD) & np.isfinite(v[pick, self.idle]))
        if inward.size:
            rows = pick[inward]
            ne = self._num_env
            chosen = self.inward_pick(np.asarray(states)[rows], np.isfinite(v[rows, :ne]))
            ok = chosen >= 0
            if ok.any():
                out = v.copy()
                out[rows[ok], chosen[ok]] = np.inf
        if (codes == INWARD).any():
            # done above, or fitted: no action keeps the letter surely, or idling is invalid
            codes = np.where(codes == INWARD, FITTED, codes).astype(codes.dtype)
        ruled = codes != FITTED
        if not ruled.any():
            return vals if out is None else torch.as_tensor(out, device=vals.device)
        pick, codes = pick[ruled], codes[ruled]
        sub = v[pick]
        col = sub[:, self.idle].copy()
        valid = np.isfinite(col)
        has_other = np.isfinite(np.delete(sub, self.idle, axis=1)).any(axis=1)
        if self.stay_margin is not None:
            col[(codes == BEST) & valid] = np.inf
        col[(codes == WORST) & valid & has_other] = -np.inf
        out = v.copy() if out is None else out
        out[pick, self.idle] = col
        return torch.as_tensor(out, device=vals.device)


class FiniteGrid:
    """Where a policy's nets surely output finite values: a grid over their input box.

    For :class:`QNets` with ``tanh`` hidden units and finite weights, interval arithmetic
    over each cell of a grid on the nets' input box (the hidden pre-activations are linear,
    so their range over a box is its centre's value plus or minus the radius times
    ``|w1|``; ``tanh`` is monotone; the output layer is linear again) bounds every score of
    every net there.  A cell is *finite* for net ``q`` when all its scores lie within
    :data:`MAX_SCORE` (``e^88`` is float32's largest, so the log value map's ``exp``
    cannot overflow, and no NaN can arise from bounded terms).  States outside the box are
    never finite.  Built once per policy (:data:`CELLS` cells per net, in float64).
    """

    #: The largest score a finite cell may reach (float32's ``exp`` overflows past 88.7).
    MAX_SCORE = 80.0
    #: Most cells of the grid (per net); the sides are as equal as that allows.
    CELLS = 4096

    def __init__(self, low: np.ndarray, high: np.ndarray, side: int, ok: np.ndarray) -> None:
        self.low, self.high, self.side, self.ok = low, high, side, ok  # ok: bool[Q, cells]
        self.width = np.where(high > low, (high - low) / side, 1.0)
        d = int(low.shape[0])
        self._place = side ** np.arange(d - 1, -1, -1, dtype=np.int64)  # row-major cells

    @classmethod
    def of(cls, nets: torch.nn.Module, which: np.ndarray | None = None) -> FiniteGrid | None:
        """The grid of ``nets`` (``which``: ``bool[Q]``, the nets to bound; the others have
        no finite cell), or None for a value model it cannot bound."""
        if not isinstance(nets, QNets) or nets.activation != "tanh":
            return None
        sel = np.ones(nets.num_q, dtype=bool) if which is None else np.asarray(which, dtype=bool)
        with torch.no_grad():
            w1, b1, w2, b2 = (
                t.detach().cpu().double().numpy()[sel] for t in (nets.w1, nets.b1, nets.w2, nets.b2)
            )
        if not all(np.isfinite(t).all() for t in (w1, b1, w2, b2)):
            return None
        low, high = nets.input_box()
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            return None
        d = int(low.shape[0])
        side = max(1, math.floor(cls.CELLS ** (1.0 / d) + 1e-9))
        edges = [np.linspace(low[i], high[i], side + 1) for i in range(d)]
        lo = np.stack(np.meshgrid(*[e[:-1] for e in edges], indexing="ij"), -1).reshape(-1, d)
        hi = np.stack(np.meshgrid(*[e[1:] for e in edges], indexing="ij"), -1).reshape(-1, d)
        centre, half = (low + high) / 2.0, (high - low) / 2.0
        half = np.where(half > 0, half, 1.0)
        xlo, xhi = (lo - centre) / half, (hi - centre) / half  # normalised cell corners
        mid, rad = (xlo + xhi) / 2.0, np.abs(xhi - xlo) / 2.0
        pre = np.einsum("kd,qdh->qkh", mid, w1) + b1[:, None, :]
        spread = np.einsum("kd,qdh->qkh", rad, np.abs(w1))
        t_lo, t_hi = np.tanh(pre - spread), np.tanh(pre + spread)
        tc, tr = (t_lo + t_hi) / 2.0, (t_hi - t_lo) / 2.0
        out_c = np.einsum("qkh,qho->qko", tc, w2) + b2[:, None, :]
        out_r = np.einsum("qkh,qho->qko", tr, np.abs(w2))
        # a unit of slack for the float32 rounding of the nets' own evaluation
        ok = np.zeros((nets.num_q, lo.shape[0]), dtype=bool)
        ok[sel] = (np.abs(out_c) + out_r + 1.0 <= cls.MAX_SCORE).all(axis=2)
        return cls(low, high, side, ok)

    def finite(self, states: np.ndarray, qs: np.ndarray) -> np.ndarray:
        """``bool[N]``: whether each row's state lies in a finite cell of net ``qs``."""
        s = np.asarray(states, dtype=np.float64)
        inside = ((s >= self.low) & (s <= self.high)).all(axis=1)
        with np.errstate(invalid="ignore"):  # NaN rows are outside; their index is moot
            idx = ((s - self.low) / self.width).astype(np.int64)  # floor where inside
        np.clip(idx, 0, self.side - 1, out=idx)
        flat = idx @ self._place
        return inside & self.ok[np.asarray(qs, dtype=np.int64), flat]
