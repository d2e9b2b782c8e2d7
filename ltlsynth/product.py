"""The on-the-fly synchronised product of a labelled MDP and an LDBA, with the accepting frontier.

This is the product MDP of Hasanbeig, Abate and Kroening, *Logically-Constrained Neural Fitted
Q-iteration* (arXiv 1809.07823, Def. 3.1), stepped for ``N`` runs at once with numpy, and the
adaptive reward built on the *accepting frontier* of *Certified Reinforcement Learning with
Logic Guidance* (arXiv 1902.00778, Sec. 4).  Nothing of the product is built explicitly: the
automaton is compiled once into integer tables and every step is a handful of vectorised
gathers.

Conventions (the learner and the checker rely on them):

* **Letters.**  An automaton AP ``p`` reads the environment label ``binding[p]``; the letter of
  an environment state ``s`` is the valuation ``v`` with bit ``i`` set iff ``aps[i]``'s label
  holds in ``s`` (:mod:`ltlsynth.automata.guards`).
* **The initial state's label is read.**  The word of a run is ``L(s0) L(s1) L(s2) ...``
  (LCNFQ, Def. 2.2), so :meth:`Product.reset` draws ``s0`` and moves the automaton from its
  initial state on ``L(s0)``: after a reset ``q = delta(q0, L(s0))`` and the frontier already
  reflects the marks of that first transition (no reward is paid for it: no action was taken).
  After ``t`` environment steps the automaton has read exactly ``t + 1`` letters.  A run
  that must leave the initial part before its first letter takes its jump in
  :meth:`Product.reset` (``initial_jumps``).
* **Jumps.**  Action ``a < num_env_actions`` is an environment action; action
  ``num_env_actions + i`` takes the ``i``-th ε-jump of the current automaton state
  (``jump_targets[q, i]``, targets sorted increasingly).  A jump moves ``q`` only: the
  environment state, the frontier and the step counter ``t`` stay (a jump reads no letter, so
  it is *not* a time step of the word; it is one transition of the product MDP and earns
  ``r_n``).  A jump that is not offered in ``q`` (see :meth:`Product.action_mask`) is refused
  with :class:`~ltlsynth.errors.EnvError`.
* **The rejecting sink.**  A letter with no edge, or a move into a *dead* automaton state (one
  from which no accepting cycle is reachable), ends the run: ``q`` becomes ``-1``, ``alive``
  becomes false, and from then on the run stays put and earns reward 0.  The move that kills
  the run earns ``r_n``.  ``delta`` keeps the automaton's own edges (a dead target is still
  shown); :attr:`Product.dead` says which targets end a run.
* **Acceptance sets.**  With ``k = num_sets >= 1`` the frontier is a bitmask over the sets
  ``0..k-1``.  An automaton with no acceptance set (``Inf(true)``: every infinite run accepts)
  is treated as one set marking every edge, so that each surviving step is rewarded.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.graphs import sccs, spread
from ltlsynth.envs.base import LabelledEnv
from ltlsynth.errors import AutomatonError, EnvError, ResourceLimitError, SpecError

__all__ = [
    "Product",
    "ProductBatch",
    "RewardConfig",
    "StepResult",
    "frontier_update",
]

#: The largest transition table (``num_q * 2**k`` entries) the product compiles.
MAX_TABLE = 1 << 24
#: Up to this many acceptance sets the frontier update is a precomputed table.
_FRONTIER_TABLE_SETS = 8


@dataclass(frozen=True, slots=True)
class RewardConfig:
    """The reward of LCNFQ (arXiv 1809.07823, Sec. 3): ``r_p`` on a frontier hit, else ``r_n``.

    ``r_p = M + y·m·rand`` and ``r_n = y·m·rand`` with ``rand ~ U[0, 1)`` drawn per run and
    step from the generator passed to :meth:`Product.step`; without ``random`` the random term
    is left out (``r_p = M``, ``r_n = 0``).  The paper's values are the defaults.
    """

    M: float = 1.0
    m: float = 0.05
    y: float = 1.0
    random: bool = False

    def __post_init__(self) -> None:
        for name in ("M", "m", "y"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise SpecError(f"reward {name} must be a finite number, not {value!r}")
        if self.m < 0 or self.y < 0:
            raise SpecError("reward m and y must be non-negative")


@dataclass(frozen=True, slots=True)
class ProductBatch:
    """The states of ``N`` product runs (all arrays have first dimension ``N``).

    ``s`` environment states, ``q`` automaton states (``-1`` once dead), ``frontier`` the
    accepting frontier as a bitmask over acceptance sets, ``alive`` whether the run has not hit
    the rejecting sink, ``t`` the number of environment steps taken.
    """

    s: np.ndarray
    q: np.ndarray
    frontier: np.ndarray
    alive: np.ndarray
    t: np.ndarray

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def row(self, i: int) -> ProductBatch:
        """The batch of size 1 holding run ``i``."""
        sl = slice(i, i + 1)
        return ProductBatch(
            self.s[sl].copy(),
            self.q[sl].copy(),
            self.frontier[sl].copy(),
            self.alive[sl].copy(),
            self.t[sl].copy(),
        )


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one product step returns: the new batch and per-run reward, hit and died flags.

    ``hit``: the move's marks met the frontier; ``died``: the run was alive and this move sent
    it to the rejecting sink; ``letters``: when every run took an environment action, the
    letter each run's new state was read as (a dead run's: of the successor it was not
    moved to), else None.
    """

    batch: ProductBatch
    reward: np.ndarray
    hit: np.ndarray
    died: np.ndarray
    letters: np.ndarray | None = None


def frontier_update(
    frontier: np.ndarray, marks: np.ndarray, full: int
) -> tuple[np.ndarray, np.ndarray]:
    """Apply the accepting-frontier rule to bitmasks; return ``(new_frontier, hit)``.

    The frontier rule of arXiv 1902.00778 (Sec. 4), for transition marks: a move *hits* when
    its marks meet the frontier; the sets it carries leave the frontier; if none is left, the
    frontier resets to all sets but those the move carries (and to all sets if it carries all
    of them, e.g. with a single set).
    """
    frontier = np.asarray(frontier, dtype=np.int64)
    marks = np.asarray(marks, dtype=np.int64)
    hit = (frontier & marks) != 0
    new = frontier & ~marks
    reset = full & ~marks
    reset = np.where(reset == 0, full, reset)
    new = np.where(new == 0, reset, new)
    return new, hit


class Product:
    """The product ``env ⊗ automaton`` with the accepting-frontier reward (module docstring).

    ``binding`` maps each automaton AP to an environment label name (default: the AP's own
    name).  Bindings of names that are not APs of the automaton are ignored (translation may
    simplify an AP away).  Refuses automata that are not product-ready
    (:meth:`Automaton.is_product_ready`) with :class:`AutomatonError` and APs bound to no label
    of the environment with :class:`SpecError`.

    Public tables, all numpy arrays: ``delta[q, v]`` the successor on letter ``v`` (``-1``: no
    edge), ``marks[q, v]`` the bitmask of the edge's acceptance sets, ``jump_targets[q, i]``
    (``-1``: none), ``dead[q]``.
    """

    def __init__(
        self,
        env: LabelledEnv,
        automaton: Automaton,
        binding: Mapping[str, str] | None = None,
        reward: RewardConfig = RewardConfig(),
    ) -> None:
        if not automaton.is_product_ready():
            raise AutomatonError(
                "the automaton is not product-ready (one initial state, letter-deterministic, "
                "limit-deterministic with explicit jumps); translate with kind='ldba'"
            )
        self.env = env
        self.automaton = automaton
        self.reward = reward
        binding = dict(binding or {})
        labels = tuple(env.label_names)
        columns: list[int] = []
        bound: dict[str, str] = {}
        for ap in automaton.aps:
            label = binding.get(ap, ap)
            if label not in labels:
                how = f"bound to label {label!r}" if ap in binding else "not bound"
                raise SpecError(
                    f"atomic proposition {ap!r} is {how}, and the environment has no such "
                    f"label (its labels: {', '.join(labels) or 'none'})"
                )
            bound[ap] = label
            columns.append(labels.index(label))
        self.binding: Mapping[str, str] = bound
        self.label_columns = np.array(columns, dtype=np.int64)

        k = automaton.num_aps
        n = automaton.num_states
        nv = 1 << k
        if n * nv > MAX_TABLE:
            raise ResourceLimitError(
                f"product table of {n} states x {nv} letters exceeds {MAX_TABLE} entries"
            )
        self.num_q = n
        self.num_letters = nv
        self.q0 = int(automaton.initial[0])
        self.num_env_actions = int(env.num_actions)
        self.implicit_set = automaton.num_sets == 0
        self.num_sets = max(automaton.num_sets, 1)
        self.full = (1 << self.num_sets) - 1

        delta = np.full((n, nv), -1, dtype=np.int64)
        marks = np.zeros((n, nv), dtype=np.int64)
        nbytes = max(1, (nv + 7) // 8)
        for e in automaton.edges:
            if e.guard == 0:
                continue
            bits = np.unpackbits(
                np.frombuffer(e.guard.to_bytes(nbytes, "little"), dtype=np.uint8),
                bitorder="little",
            )[:nv].astype(bool)
            delta[e.src, bits] = e.dst
            m = self.full if self.implicit_set else sum(1 << j for j in e.marks)
            marks[e.src, bits] = m
        self.delta = delta
        self.marks = marks

        jumps_from = automaton.jumps_from
        self.num_jumps = max((len(js) for js in jumps_from), default=0)
        self.num_actions = self.num_env_actions + self.num_jumps
        jt = np.full((n, self.num_jumps), -1, dtype=np.int64)
        for q, js in enumerate(jumps_from):
            jt[q, : len(js)] = js
        self.jump_targets = jt

        self.dead = self._dead_states()
        self.accepting_states: tuple[int, ...] = tuple(
            q for q in range(n) if bool((marks[q][delta[q] >= 0] != 0).any())
        )
        self._compile()

    # ------------------------------------------------------------------ compilation
    def _dead_states(self) -> np.ndarray:
        """States from which no accepting cycle (an SCC holding every set) is reachable.

        Letter edges form the SCCs; jumps count for reachability only.  (The graph
        algorithms of :mod:`ltlsynth.automata.graphs`: no networkx import for a product.)
        """
        n = self.num_q
        inner: dict[tuple[int, int], int] = {}
        for q in range(n):
            for v in np.flatnonzero(self.delta[q] >= 0).tolist():
                d = int(self.delta[q, v])
                inner[(q, d)] = inner.get((q, d), 0) | int(self.marks[q, v])
        succ: list[list[int]] = [[] for _ in range(n)]
        for a, b in inner:
            succ[a].append(b)
        comp = [0] * n
        for c, nodes in enumerate(sccs(succ)):
            for x in nodes:
                comp[x] = c
        seen: dict[int, int] = {}
        for (a, b), m in inner.items():
            if comp[a] == comp[b]:  # an edge inside an SCC: the SCC has a cycle
                seen[comp[a]] = seen.get(comp[a], 0) | m
        good = [seen.get(comp[q], -1) == self.full for q in range(n)]
        pred: list[list[int]] = [[] for _ in range(n)]
        for a, b in inner:
            pred[b].append(a)
        for q, js in enumerate(self.automaton.jumps_from):
            for d in js:
                pred[d].append(q)
        live = spread(pred, good)
        return np.array([not x for x in live], dtype=bool)

    def _compile(self) -> None:
        """Build the internal tables of the hot path (row ``-1`` is the sink)."""
        n, nv = self.num_q, self.num_letters
        # Successors with dead targets folded into the sink; an extra last row is the sink
        # itself, so that q = -1 indexes it (numpy wraps negative indices).
        nxt = self.delta.copy()
        nxt[(nxt >= 0) & self.dead[np.maximum(nxt, 0)]] = -1
        nxt = np.vstack([nxt, np.full((1, nv), -1, dtype=np.int64)])
        mk = np.vstack([self.marks, np.zeros((1, nv), dtype=np.int64)])
        mk[nxt < 0] = 0
        self._next_flat = np.ascontiguousarray(nxt.ravel())
        self._marks_flat = np.ascontiguousarray(mk.ravel())
        jt = self.jump_targets.copy()
        jt_live = jt.copy()
        jt_live[(jt >= 0) & self.dead[np.maximum(jt, 0)]] = -2  # offered, but kills the run
        self._jumps = np.vstack([jt_live, np.full((1, self.num_jumps), -1, dtype=np.int64)])
        self._pow2 = (1 << np.arange(self.automaton.num_aps, dtype=np.int64)).astype(np.int64)
        if self.num_sets <= _FRONTIER_TABLE_SETS:
            nf = 1 << self.num_sets
            f, m = np.meshgrid(np.arange(nf), np.arange(nf), indexing="ij")
            new, hit = frontier_update(f.ravel(), m.ravel(), self.full)
            self._frontier_table: np.ndarray | None = new
            self._hit_table: np.ndarray | None = hit
        else:
            self._frontier_table = self._hit_table = None
        mask = np.zeros((n + 1, self.num_actions), dtype=bool)
        mask[:, : self.num_env_actions] = True
        mask[:n, self.num_env_actions :] = self.jump_targets >= 0
        self._mask = mask

    # ------------------------------------------------------------------ views
    @property
    def aps(self) -> tuple[str, ...]:
        """The automaton's APs (bit ``i`` of a letter is ``aps[i]``)."""
        return self.automaton.aps

    def backward_order(self) -> list[int]:
        """Order the live automaton states from the accepting ones backwards to the initial one.

        The LCNFQ training schedule (arXiv 1809.07823, Sec. 3): a breadth-first search over
        the reversed automaton graph (letter edges and jumps) from the accepting states, so
        each state comes after every state it can reach in fewer steps towards acceptance.
        Dead states are left out (a run that enters one ends, so it has no Q-function); the
        initial state is moved last if it is live.
        """
        preds: list[set[int]] = [set() for _ in range(self.num_q)]
        for q in range(self.num_q):
            for d in self.delta[q]:
                if d >= 0:
                    preds[int(d)].add(q)
            for d in self.jump_targets[q]:
                if d >= 0:
                    preds[int(d)].add(q)
        order: list[int] = []
        seen: set[int] = set()
        queue: deque[int] = deque()
        for q in self.accepting_states:
            if not self.dead[q]:
                seen.add(q)
                queue.append(q)
        while queue:
            q = queue.popleft()
            order.append(q)
            for p in sorted(preds[q]):
                if p not in seen and not self.dead[p]:
                    seen.add(p)
                    queue.append(p)
        if self.q0 in seen:
            order.remove(self.q0)
            order.append(self.q0)
        return order

    def action_mask(self, q: np.ndarray) -> np.ndarray:
        """Return ``bool[N, num_actions]``: which actions are allowed in automaton states ``q``.

        Environment actions are always allowed; jump ``i`` exactly where ``q`` has an ``i``-th
        jump.  A dead run (``q = -1``) gets the environment actions only, so that a masked
        argmax is always defined.
        """
        return self._mask[np.asarray(q, dtype=np.int64)]

    def labels_to_valuation(self, labels: np.ndarray) -> np.ndarray:
        """Map the environment's labels ``bool[N, L]`` to the automaton letters ``int64[N]``."""
        labels = np.asarray(labels, dtype=bool)
        out = np.zeros(labels.shape[0], dtype=np.int64)
        # One shifted OR per AP beats a gather + matrix product for the few APs of a spec.
        for i, c in enumerate(self.label_columns.tolist()):
            out |= labels[:, c].astype(np.int64) << i
        return out

    def run_word(self, word: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run the automaton from ``q0`` on letters ``word`` (int, shape (T,)); no jumps taken.

        Returns the states after each letter and the frontier after each letter (``-1`` and
        the last frontier once the run has died).  A reference for tests and for checking.
        """
        q, f = self.q0, self.full
        qs = np.empty(len(word), dtype=np.int64)
        fs = np.empty(len(word), dtype=np.int64)
        for i, v in enumerate(np.asarray(word, dtype=np.int64)):
            if q >= 0:
                nq = int(self._next_flat[q * self.num_letters + int(v)])
                if nq >= 0:
                    new, _ = frontier_update(np.array([f]), self.marks[q, v : v + 1], self.full)
                    f = int(new[0])
                q = nq
            qs[i], fs[i] = q, f
        return qs, fs

    # ------------------------------------------------------------------ the hot path
    def _advance(
        self, q: np.ndarray, frontier: np.ndarray, letters: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Move automaton states on ``letters``; return ``(q', frontier', hit)``."""
        idx = q * self.num_letters
        idx += letters
        nq = np.take(self._next_flat, idx)
        mk = np.take(self._marks_flat, idx)
        if self._frontier_table is not None and self._hit_table is not None:
            fi = frontier << self.num_sets
            fi |= mk
            nf = np.take(self._frontier_table, fi)
            hit = np.take(self._hit_table, fi)
        else:
            nf, hit = frontier_update(frontier, mk, self.full)
        # A move into the sink carries no marks, so it leaves the frontier as it was.
        return nq, nf, hit

    def reset(
        self, n: int, rng: np.random.Generator, initial_jumps: np.ndarray | None = None
    ) -> ProductBatch:
        """Start ``n`` runs: draw ``s0`` and read ``L(s0)`` from ``q0`` (module docstring).

        ``initial_jumps`` (int, shape (n,), ``-1`` = none) takes jump ``i`` of ``q0`` *before*
        the first letter is read, for the LDBA runs that leave the initial part at once;
        without it every run reads ``L(s0)`` from ``q0`` and may jump afterwards.
        """
        s = np.asarray(self.env.reset_batch(n, rng), dtype=np.float64)
        letters = self.labels_to_valuation(self.env.labels_batch(s))
        q = np.full(n, self.q0, dtype=np.int64)
        f = np.full(n, self.full, dtype=np.int64)
        if initial_jumps is not None:
            j = np.asarray(initial_jumps, dtype=np.int64)
            if j.shape != (n,):
                raise EnvError(f"expected {n} initial jumps, got an array of shape {j.shape}")
            rows = np.flatnonzero(j >= 0)
            if rows.size:
                if bool((j[rows] >= self.num_jumps).any()):
                    raise EnvError(f"initial jump out of range 0..{self.num_jumps - 1}")
                target = self._jumps[self.q0, j[rows]]
                if bool((target == -1).any()):
                    raise EnvError("an initial jump that the initial automaton state lacks")
                q[rows] = np.where(target == -2, -1, target)
        if self.dead[self.q0]:
            q[:] = -1
        q, f, _ = self._advance(q, f, letters)
        return ProductBatch(s, q, f, q >= 0, np.zeros(n, dtype=np.int64))

    def step(
        self, batch: ProductBatch, actions: np.ndarray, rng: np.random.Generator
    ) -> StepResult:
        """Take one product step for every run; the input batch is not modified.

        Runs with an environment action step the environment and read the new label; runs with
        a jump action move ``q`` along the jump.  Dead runs stay as they are and earn 0 (when
        no run takes a jump they are stepped with the others and put back, so their actions
        must be environment actions; otherwise their actions are ignored).  Randomness: the
        environment's step draws from ``rng`` first, then (with ``RewardConfig.random``) ``N``
        uniforms for the reward's random term.
        """
        actions = np.asarray(actions, dtype=np.int64)
        n = len(batch)
        if actions.shape != (n,):
            raise EnvError(f"expected {n} actions, got an array of shape {actions.shape}")
        alive = batch.alive
        q = batch.q
        n_env = self.num_env_actions
        no_jumps = n > 0 and int(actions.max()) < n_env
        everyone = bool(alive.all())
        if no_jumps:
            if int(actions.min()) < 0:
                raise EnvError("negative action index")
            # Dead runs are stepped too (cheaper than selecting the live ones) and then put
            # back; their automaton state is the sink, whose row maps every letter to itself.
            s = np.asarray(self.env.step_batch(batch.s, actions, rng), dtype=np.float64)
            letters = self.labels_to_valuation(self.env.labels_batch(s))
            nq, nf, hit = self._advance(q, batch.frontier, letters)
            if everyone:
                t = batch.t + 1
            else:
                s = np.where(alive[:, None], s, batch.s)
                t = batch.t + alive
        else:
            letters = None
            nq, nf, hit, s, t = self._step_mixed(batch, actions, actions < n_env, rng)
        alive_new = nq >= 0
        died = alive & ~alive_new
        rc = self.reward
        if rc.random:
            noise = rng.random(n)
            noise *= rc.y * rc.m
            reward = np.where(hit, rc.M, 0.0) + noise
        else:
            reward = np.where(hit, rc.M, 0.0)
        if not everyone:
            reward[~alive] = 0.0
        return StepResult(ProductBatch(s, nq, nf, alive_new, t), reward, hit, died, letters)

    def _step_mixed(
        self,
        batch: ProductBatch,
        actions: np.ndarray,
        is_env: np.ndarray,
        rng: np.random.Generator,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The general step: some runs are dead or take jumps."""
        alive = batch.alive
        q = batch.q
        n_env = self.num_env_actions
        env_rows = np.flatnonzero(alive & is_env)
        jump_rows = np.flatnonzero(alive & ~is_env)
        if bool((actions[env_rows] < 0).any()):
            raise EnvError("negative action index")
        s = batch.s.copy()
        nq = q.copy()
        nf = batch.frontier.copy()
        hit = np.zeros(len(q), dtype=bool)
        t = batch.t.copy()
        if env_rows.size:
            s_env = np.asarray(
                self.env.step_batch(batch.s[env_rows], actions[env_rows], rng), dtype=np.float64
            )
            s[env_rows] = s_env
            letters = self.labels_to_valuation(self.env.labels_batch(s_env))
            nq_e, nf_e, hit_e = self._advance(q[env_rows], batch.frontier[env_rows], letters)
            nq[env_rows], nf[env_rows], hit[env_rows] = nq_e, nf_e, hit_e
            t[env_rows] += 1
        if jump_rows.size:
            j = actions[jump_rows] - n_env
            if bool((j >= self.num_jumps).any()):
                raise EnvError(f"action index out of range 0..{self.num_actions - 1}")
            target = self._jumps[q[jump_rows], j]
            if bool((target == -1).any()):
                bad = int(jump_rows[np.flatnonzero(target == -1)[0]])
                raise EnvError(
                    f"run {bad}: action {int(actions[bad])} is a jump that automaton state "
                    f"{int(q[bad])} does not have (see Product.action_mask)"
                )
            nq[jump_rows] = np.where(target == -2, -1, target)
        return nq, nf, hit, s, t

    def step_word(
        self,
        batch: ProductBatch,
        s_word: np.ndarray,
        actions: np.ndarray,
        rng: np.random.Generator | Sequence[np.random.Generator],
        bounds: Sequence[int] | None = None,
    ) -> tuple[StepResult, np.ndarray, np.ndarray]:
        """:meth:`step` with environment actions, the word of a dead run going on; the labels.

        The checker's step (:mod:`ltlsynth.check.traces`): ``s_word`` holds every run's
        environment state, which for a dead run has moved on from where the product left
        it.  Returns ``(result, s_word', labels')``: ``result`` is exactly :meth:`step`'s
        (the same draws from ``rng``, in the same order, and the same batch, rewards and
        hits), then each dead run's word state takes its step, also from ``rng``, and
        ``labels'`` (``bool[N, L]``, the env's labels of ``s_word'``) is computed once for
        all runs and serves the automaton, the recorded letters and the choice rules.

        With ``bounds`` (``0 = b_0 < b_1 < ... = N``) the runs are independent groups,
        rows ``b_i .. b_{i+1} - 1`` drawing from ``rng[i]`` exactly what :meth:`step_word`
        of that group alone would draw; only the labelling and the automaton are shared.
        """
        actions = np.asarray(actions, dtype=np.int64)
        n = len(batch)
        if actions.shape != (n,):
            raise EnvError(f"expected {n} actions, got an array of shape {actions.shape}")
        if n and (int(actions.min()) < 0 or int(actions.max()) >= self.num_env_actions):
            raise EnvError("step_word takes environment actions only")
        if bounds is None:
            rngs: Sequence[np.random.Generator] = [rng]  # type: ignore[list-item]
            bounds = (0, n)
        else:
            rngs = rng  # type: ignore[assignment]
        alive = batch.alive
        everyone = bool(alive.all())
        rc = self.reward
        s = np.empty_like(batch.s, dtype=np.float64)
        word = s if everyone else np.empty_like(s)
        noise = np.empty(n) if rc.random else None
        if len(rngs) > 1 and _steps_by_draws(self.env):
            # an env that separates its draws from its arithmetic (MapEnv.draw_step): each
            # group draws what it would alone, in the same order, and one call moves all
            self._step_groups(batch, s_word, actions, rngs, bounds, s, word, noise)
            rngs = []
        for i, g in enumerate(rngs):
            lo, hi = int(bounds[i]), int(bounds[i + 1])
            # what step() draws: the env's step of every run (dead ones are put back) ...
            s[lo:hi] = self.env.step_batch(batch.s[lo:hi], actions[lo:hi], g)
            if noise is not None:  # ... then the reward's random term
                noise[lo:hi] = g.random(hi - lo)
            if not everyone:
                # then (the checker's own) the dead runs' words take their step
                word[lo:hi] = s[lo:hi]
                dead = lo + np.flatnonzero(~alive[lo:hi])
                if dead.size:
                    word[dead] = self.env.step_batch(s_word[dead], actions[dead], g)
        if noise is not None:
            noise *= rc.y * rc.m
        if everyone:
            t = batch.t + 1
        else:
            s = np.where(alive[:, None], s, batch.s)
            t = batch.t + alive
        labels = np.asarray(self.env.labels_batch(word), dtype=bool)
        # dead runs sit in the sink row, which maps every letter to itself with no marks,
        # so their letter (here their word's, in step() the discarded successor's) is moot
        nq, nf, hit = self._advance(batch.q, batch.frontier, self.labels_to_valuation(labels))
        alive_new = nq >= 0
        died = alive & ~alive_new
        reward = np.where(hit, rc.M, 0.0)
        if noise is not None:
            reward = reward + noise
        if not everyone:
            reward[~alive] = 0.0
        return StepResult(ProductBatch(s, nq, nf, alive_new, t), reward, hit, died), word, labels

    def _step_groups(
        self,
        batch: ProductBatch,
        s_word: np.ndarray,
        actions: np.ndarray,
        rngs: Sequence[np.random.Generator],
        bounds: Sequence[int],
        s: np.ndarray,
        word: np.ndarray,
        noise: np.ndarray | None,
    ) -> None:
        """:meth:`step_word`'s per-group loop for an env with ``draw_step``/``apply_step``:
        the same draws from each group's generator in the same order (the env's step of
        the group, the reward's noise, the dead runs' words), the arithmetic once."""
        env: Any = self.env
        alive = batch.alive
        everyone = word is s
        draws, dead_rows, dead_draws = [], [], []
        for i, g in enumerate(rngs):
            lo, hi = int(bounds[i]), int(bounds[i + 1])
            draws.append(env.draw_step(actions[lo:hi], g))
            if noise is not None:
                noise[lo:hi] = g.random(hi - lo)
            if not everyone:
                dead = lo + np.flatnonzero(~alive[lo:hi])
                if dead.size:
                    dead_rows.append(dead)
                    dead_draws.append(env.draw_step(actions[dead], g))
        join = type(draws[0]).join
        s[:] = env.apply_step(batch.s, actions, join(draws))
        if not everyone:
            word[:] = s
            if dead_rows:
                dead = np.concatenate(dead_rows)
                word[dead] = env.apply_step(s_word[dead], actions[dead], join(dead_draws))

    def step_one(
        self, batch: ProductBatch, action: int, rng: np.random.Generator
    ) -> tuple[ProductBatch, float, bool, bool]:
        """Step a batch of one run; return ``(batch, reward, hit, died)`` as Python scalars."""
        if len(batch) != 1:
            raise EnvError(f"step_one takes a batch of one run, not {len(batch)}")
        r = self.step(batch, np.array([action], dtype=np.int64), rng)
        return r.batch, float(r.reward[0]), bool(r.hit[0]), bool(r.died[0])


def _steps_by_draws(env: Any) -> bool:
    """Whether ``env``'s ``step_batch`` is defined beside ``draw_step`` and ``apply_step``
    (by the same class: a subclass that overrides ``step_batch`` alone, or a wrapper that
    forwards attributes, steps its own way)."""
    for c in type(env).__mro__:
        if "step_batch" in c.__dict__:
            return "draw_step" in c.__dict__ and "apply_step" in c.__dict__
    return False
