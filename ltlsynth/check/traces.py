"""Monte Carlo runs of a policy on the product, recorded for checking.

The checker judges a run by its *letters*, not by the automaton: a run is the word
``L(s0) L(s1) ... L(sH)`` of ``H + 1`` letters over the formula's APs (bit ``i`` of a letter
is ``aps[i]``), and :mod:`ltlsynth.check.finite` and :mod:`ltlsynth.check.verdicts` read that
word.  The automaton run, the accepting-frontier hits and the discounted return are recorded
beside it for the learner's own figures (the proxy, the value calibration).

Conventions (those of :mod:`ltlsynth.product`):

* **Time.**  ``t`` counts environment steps; after ``t`` steps the automaton has read
  ``t + 1`` letters.  A horizon of ``H`` steps gives ``H + 1`` letters per run.
* **Jumps** are not time steps.  Before each environment step, every live run whose policy
  chooses an ε-jump takes it (and chooses again, at most :attr:`Product.num_q` times in a row),
  then every run takes its environment step.  A jump is one transition of the product MDP, so
  it earns ``r_n`` and advances the discount exponent, as in LCNFQ's Q-targets.
* **After the automaton dies** the environment keeps going: the run is judged on its letters,
  and the rejecting sink of the automaton is a fact about the automaton only.  At the sink the
  run takes the policy's action there, which :meth:`Policy.act` defines as action ``0`` (the
  nets have no automaton state ``-1``); :data:`SINK_ACTION` records that choice.  A dead run
  earns reward 0 (the product's rule).
* **Hits.**  ``hits[:, t]`` says that the move that read letter ``t`` hit the accepting
  frontier (the reward ``r_p``).  Reading ``L(s0)`` in :meth:`Product.reset` is not a move (no
  action was taken), so ``hits[:, 0]`` is always false, as in the learner's rollouts.
* **Letters** are stored in the smallest unsigned integer type that holds them: ``uint8`` up
  to 8 APs, then ``uint16``, ``uint32``, ``uint64`` (at most 64 APs).

Seeds.  The check has its own stream, disjoint from training and testing:
``SeedSequence([seed, CHECK_STREAM])``.  Runs are simulated in chunks of :data:`CHUNK`; chunk
``c`` draws from the ``c``-th child of that sequence (``spawn_key=(c,)``, exactly what
``SeedSequence.spawn`` would hand out as its ``c``-th child).  Run ``j`` therefore depends
only on the seed and on ``j``, never on how many runs were asked for, in what increments,
or by how many workers: a chunk is always simulated whole, and the unused runs of the last
one are kept for the next request.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ltlsynth.errors import EnvError, PolicyError, SpecError
from ltlsynth.product import Product, ProductBatch

__all__ = [
    "CHECK_STREAM",
    "CHUNK",
    "SINK_ACTION",
    "TraceSampler",
    "Traces",
    "chunk_rng",
    "concat",
    "letter_dtype",
    "simulate_chunk",
    "simulate_chunks",
]

#: The entropy word that separates the checker's stream from training (``seed``) and the
#: learner's test runs: the ASCII bytes of "check" read as an integer.
CHECK_STREAM = int.from_bytes(b"check", "big")
#: Runs per simulated chunk (the unit of seeding; see the module docstring).
CHUNK = 512
#: The action a run takes once its automaton is dead (:meth:`Policy.act` at ``q = -1``).
SINK_ACTION = 0
#: Most APs a letter can carry (``uint64``).
MAX_APS = 64


def chunk_rng(seed: int, c: int) -> np.random.Generator:
    """The generator of chunk ``c``: child ``c`` of ``SeedSequence([seed, CHECK_STREAM])``."""
    return np.random.default_rng(np.random.SeedSequence([seed, CHECK_STREAM], spawn_key=(c,)))


def letter_dtype(num_aps: int) -> np.dtype[Any]:
    """The smallest unsigned dtype for letters over ``num_aps`` APs."""
    if num_aps < 0 or num_aps > MAX_APS:
        raise SpecError(f"a checked formula may have at most {MAX_APS} APs, not {num_aps}")
    for dt in (np.uint8, np.uint16, np.uint32):
        if num_aps <= np.iinfo(dt).bits:
            return np.dtype(dt)
    return np.dtype(np.uint64)


@dataclass(frozen=True)
class Traces:
    """The record of ``N`` runs of ``H`` environment steps (all arrays have first dim ``N``).

    ``letters[N, H+1]`` (the word over :attr:`aps`), ``qs[N, H+1]`` (``int16``: the automaton
    state after reading letter ``t`` and taking the jumps before letter ``t + 1``; ``-1``
    once dead), ``hits[N, H+1]``, ``first_hit[N]`` (the step of the first hit, ``-1`` none),
    ``died_at[N]`` (the step whose letter killed the automaton, ``-1`` alive at ``H``),
    ``alive[N]``, ``returns[N]`` (the discounted return ``sum_k gamma^k r_k`` over the
    product transitions, jumps included), ``jumped_at[N]`` (the step before whose next letter
    the run took its first jump, ``-1`` none), ``start[N, n]`` and ``q_start[N]`` (the start
    state and the automaton state after reading ``L(s0)``: where the nets' value
    ``U(s0)`` is read), ``states`` (``[K, H+1, n]``, the environment
    states of the first ``K`` runs, for pictures), ``index`` (the global run numbers).
    """

    aps: tuple[str, ...]
    horizon: int
    letters: np.ndarray
    qs: np.ndarray
    hits: np.ndarray
    first_hit: np.ndarray
    died_at: np.ndarray
    alive: np.ndarray
    returns: np.ndarray
    jumped_at: np.ndarray
    index: np.ndarray
    start: np.ndarray
    q_start: np.ndarray
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))

    def __len__(self) -> int:
        return int(self.letters.shape[0])

    @property
    def num_hits(self) -> np.ndarray:
        """Frontier hits per run."""
        return self.hits.sum(axis=1)

    @property
    def proxy_success(self) -> np.ndarray:
        """The learner's old judgement: a frontier hit within ``H`` and alive at ``H``.

        This is :func:`ltlsynth.synth.lcnfq.rollouts.rollout`'s ``success``; on reach-and-stay
        properties it equals the H-bounded finite-trace verdict (tests check that).
        """
        return (self.first_hit >= 0) & self.alive

    def take(self, n: int) -> Traces:
        """The first ``n`` runs."""
        k = min(n, int(self.states.shape[0]))
        return Traces(
            self.aps,
            self.horizon,
            self.letters[:n],
            self.qs[:n],
            self.hits[:n],
            self.first_hit[:n],
            self.died_at[:n],
            self.alive[:n],
            self.returns[:n],
            self.jumped_at[:n],
            self.index[:n],
            self.start[:n],
            self.q_start[:n],
            self.states[:k],
        )

    def drop(self, n: int) -> Traces:
        """All but the first ``n`` runs."""
        k = min(n, int(self.states.shape[0]))
        return Traces(
            self.aps,
            self.horizon,
            self.letters[n:],
            self.qs[n:],
            self.hits[n:],
            self.first_hit[n:],
            self.died_at[n:],
            self.alive[n:],
            self.returns[n:],
            self.jumped_at[n:],
            self.index[n:],
            self.start[n:],
            self.q_start[n:],
            self.states[k:],
        )


def concat(parts: list[Traces]) -> Traces:
    """Join traces of the same APs and horizon (states are joined too)."""
    if not parts:
        raise ValueError("nothing to join")
    head = parts[0]
    states = [p.states for p in parts if p.states.size]
    return Traces(
        head.aps,
        head.horizon,
        np.concatenate([p.letters for p in parts]),
        np.concatenate([p.qs for p in parts]),
        np.concatenate([p.hits for p in parts]),
        np.concatenate([p.first_hit for p in parts]),
        np.concatenate([p.died_at for p in parts]),
        np.concatenate([p.alive for p in parts]),
        np.concatenate([p.returns for p in parts]),
        np.concatenate([p.jumped_at for p in parts]),
        np.concatenate([p.index for p in parts]),
        np.concatenate([p.start for p in parts]),
        np.concatenate([p.q_start for p in parts]),
        np.concatenate(states) if states else head.states[:0],
    )


def _letters(env: Any, states: np.ndarray, columns: np.ndarray, dtype: np.dtype[Any]) -> np.ndarray:
    return _word_letters(np.asarray(env.labels_batch(states), dtype=bool), columns, dtype)


def _word_letters(labels: np.ndarray, columns: np.ndarray, dtype: np.dtype[Any]) -> np.ndarray:
    """The recorded letters (bit ``i``: label column ``columns[i]``) of ``bool[N, L]`` labels."""
    out = np.zeros(labels.shape[0], dtype=dtype)
    for i, c in enumerate(columns.tolist()):
        out |= labels[:, c].astype(dtype) << dtype.type(i)
    return out


def _takes(act: Callable[..., np.ndarray], name: str) -> bool:
    """Whether ``act`` takes the keyword ``name`` (as :meth:`Policy.act` takes ``letters``)."""
    try:
        return name in inspect.signature(act).parameters
    except (TypeError, ValueError):
        return False


def simulate_chunk(
    product: Product,
    act: Callable[..., np.ndarray],
    n: int,
    horizon: int,
    rng: np.random.Generator,
    *,
    aps: tuple[str, ...],
    label_columns: np.ndarray,
    gamma: float,
    keep_states: int = 0,
    first_index: int = 0,
) -> Traces:
    """Simulate ``n`` runs of ``horizon`` environment steps; return their :class:`Traces`.

    ``act(states, qs)`` is the policy (:meth:`Policy.act`); ``aps``/``label_columns`` say
    which environment label column each bit of a recorded letter reads (the formula's APs,
    which may be more than the automaton's: translation can simplify an AP away, the
    finite-trace semantics cannot).  Each step labels every run's state once
    (:meth:`Product.step_word`): the automaton, the recorded letter and, when ``act`` takes
    ``letters=`` (the automaton letters of its rows), the policy's choice rules read it.
    """
    return simulate_chunks(
        product,
        act,
        [(n, rng, keep_states, first_index)],
        horizon,
        aps=aps,
        label_columns=label_columns,
        gamma=gamma,
    )[0]


def simulate_chunks(
    product: Product,
    act: Callable[..., np.ndarray],
    chunks: list[tuple[int, np.random.Generator, int, int]],
    horizon: int,
    *,
    aps: tuple[str, ...],
    label_columns: np.ndarray,
    gamma: float,
) -> list[Traces]:
    """:func:`simulate_chunk` for several chunks at once, each exactly as if alone.

    ``chunks`` holds ``(n, rng, keep_states, first_index)`` per chunk.  Each chunk draws
    from its own generator what it would draw alone (:meth:`Product.step_word` with
    bounds); the policy, the labelling and the automaton see all runs together, one call
    per step, which is where a chunk of 512 runs spends its time.  The policy's actions do
    not depend on which other rows share a call (each net evaluates each row alike,
    :meth:`QNets.forward_grouped`), so the traces are those of the chunks one by one.
    """
    if horizon < 0:
        raise SpecError(f"the horizon must be >= 0, not {horizon}")
    env = product.env
    dt = letter_dtype(len(aps))
    n_env = product.num_env_actions
    sizes = [int(c[0]) for c in chunks]
    rngs = [c[1] for c in chunks]
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n = int(bounds[-1])
    h1 = horizon + 1
    letters = np.zeros((n, h1), dtype=dt)
    qs = np.zeros((n, h1), dtype=np.int16 if product.num_q < 2**15 else np.int32)
    hits = np.zeros((n, h1), dtype=bool)
    jumped_at = np.full(n, -1, dtype=np.int32)
    returns = np.zeros(n, dtype=np.float64)
    discount = np.ones(n, dtype=np.float64)
    kept = [
        np.arange(lo, lo + min(int(c[2]), size))
        for lo, size, c in zip(bounds[:-1].tolist(), sizes, chunks, strict=True)
    ]
    keep_rows = np.concatenate(kept) if kept else np.zeros(0, dtype=np.int64)
    states = np.zeros((keep_rows.size, h1, int(env.state_dim)), dtype=np.float64)
    with_letters = _takes(act, "letters")
    owner = getattr(act, "__self__", None)
    make_memo = getattr(owner, "choice_memo", None) if _takes(act, "memo") else None
    memo = make_memo(n) if callable(make_memo) else None
    every_run = np.arange(n)
    has_jumps = product.num_jumps > 0
    chunk_of = np.repeat(np.arange(len(chunks)), sizes)

    def choose(rows: np.ndarray | None) -> np.ndarray:
        if not with_letters:
            return act(batch.s, batch.q) if rows is None else act(batch.s[rows], batch.q[rows])
        if rows is None:
            if memo is not None:
                return act(batch.s, batch.q, letters=aut_letters, runs=every_run, memo=memo)
            return act(batch.s, batch.q, letters=aut_letters)
        if memo is not None:
            return act(
                batch.s[rows], batch.q[rows], letters=aut_letters[rows], runs=rows, memo=memo
            )
        return act(batch.s[rows], batch.q[rows], letters=aut_letters[rows])

    parts = [product.reset(size, g) for size, g in zip(sizes, rngs, strict=True)]
    batch = parts[0] if len(parts) == 1 else _cat(parts)
    start, q_start = batch.s.copy(), batch.q.copy()
    s_env = batch.s.copy()
    labels = np.asarray(env.labels_batch(s_env), dtype=bool)
    aut_letters = product.labels_to_valuation(labels)
    letters[:, 0] = _word_letters(labels, label_columns, dt)
    if keep_rows.size:
        states[:, 0] = s_env[keep_rows]
    for t in range(horizon):
        if bool(batch.alive.all()):
            actions = np.asarray(choose(None), dtype=np.int64)
        else:
            actions = np.full(n, SINK_ACTION, dtype=np.int64)
            live = np.flatnonzero(batch.alive)
            if live.size:
                actions[live] = choose(live)
        # ε-jumps first: they read no letter, so they happen before the environment moves.
        if has_jumps:
            for _ in range(product.num_q + 1):
                jumping = np.flatnonzero(batch.alive & (actions >= n_env))
                if not jumping.size:
                    break
                # each chunk's jumps draw from its own generator (the reward's noise)
                for c in np.unique(chunk_of[jumping]).tolist():
                    mine = jumping[chunk_of[jumping] == c]
                    res = product.step(_rows(batch, mine), actions[mine], rngs[c])
                    batch = _put(batch, mine, res.batch)
                    returns[mine] += discount[mine] * res.reward
                    discount[mine] *= gamma
                    jumped_at[mine] = np.where(jumped_at[mine] < 0, t, jumped_at[mine])
                actions[jumping] = SINK_ACTION
                still = jumping[batch.alive[jumping]]
                if still.size:
                    actions[still] = choose(still)
            else:
                raise PolicyError(
                    f"the policy takes more than {product.num_q} ε-jumps in a row (at step {t})"
                )
        if bool((actions < 0).any()) or bool((actions >= n_env).any()):
            raise EnvError("the policy chose an action the product does not have")
        qs[:, t] = batch.q  # the state in which letter t + 1 is read (after any jump)
        was_alive = batch.alive
        if len(chunks) == 1:
            res, s_env, labels = product.step_word(batch, s_env, actions, rngs[0])
        else:
            res, s_env, labels = product.step_word(batch, s_env, actions, rngs, bounds.tolist())
        batch = res.batch
        aut_letters = product.labels_to_valuation(labels)
        letters[:, t + 1] = _word_letters(labels, label_columns, dt)
        hits[:, t + 1] = res.hit & was_alive
        returns += discount * np.where(was_alive, res.reward, 0.0)
        discount *= gamma
        qs[:, t + 1] = batch.q
        if keep_rows.size:
            states[:, t + 1] = s_env[keep_rows]
    qs[:, horizon] = batch.q
    alive = np.asarray(batch.alive, dtype=bool)
    dead_q = qs < 0
    died_at = np.where(dead_q.any(axis=1), dead_q.argmax(axis=1), -1).astype(np.int32)
    any_hit = hits.any(axis=1)
    first_hit = np.where(any_hit, hits.argmax(axis=1), -1).astype(np.int32)
    out: list[Traces] = []
    k0 = 0
    for i, (size, chunk) in enumerate(zip(sizes, chunks, strict=True)):
        lo, hi = int(bounds[i]), int(bounds[i + 1])
        k = kept[i].size
        first = int(chunk[3])
        out.append(
            Traces(
                aps=tuple(aps),
                horizon=horizon,
                letters=letters[lo:hi],
                qs=qs[lo:hi],
                hits=hits[lo:hi],
                first_hit=first_hit[lo:hi],
                died_at=died_at[lo:hi],
                alive=alive[lo:hi],
                returns=returns[lo:hi],
                jumped_at=jumped_at[lo:hi],
                index=np.arange(first, first + size, dtype=np.int64),
                start=start[lo:hi],
                q_start=q_start[lo:hi],
                states=states[k0 : k0 + k],
            )
        )
        k0 += k
    return out


def _cat(parts: list[ProductBatch]) -> ProductBatch:
    return ProductBatch(
        *(
            np.concatenate([getattr(p, f) for p in parts])
            for f in ("s", "q", "frontier", "alive", "t")
        )
    )


def _rows(batch: ProductBatch, rows: np.ndarray) -> ProductBatch:
    return ProductBatch(
        batch.s[rows], batch.q[rows], batch.frontier[rows], batch.alive[rows], batch.t[rows]
    )


def _put(batch: ProductBatch, rows: np.ndarray, sub: ProductBatch) -> ProductBatch:
    s, q, f, a, t = (
        batch.s.copy(),
        batch.q.copy(),
        batch.frontier.copy(),
        batch.alive.copy(),
        batch.t.copy(),
    )
    s[rows], q[rows], f[rows], a[rows], t[rows] = sub.s, sub.q, sub.frontier, sub.alive, sub.t
    return ProductBatch(s, q, f, a, t)


class TraceSampler:
    """Draw runs of a policy on a product in order, chunk by chunk (module docstring).

    ``draw(m)`` returns the next ``m`` runs; run ``j`` is the same whatever the sequence of
    requests that reached it.  ``keep_states`` environment-state traces of the first runs are
    kept for pictures.
    """

    def __init__(
        self,
        product: Product,
        act: Callable[[np.ndarray, np.ndarray], np.ndarray],
        horizon: int,
        seed: int,
        *,
        aps: tuple[str, ...],
        label_columns: np.ndarray,
        gamma: float,
        keep_states: int = 0,
        chunk: int = CHUNK,
    ) -> None:
        if chunk < 1:
            raise ValueError("chunk must be >= 1")
        if seed < 0:
            raise SpecError(f"the seed must be >= 0, not {seed}")
        self.product = product
        self.act = act
        self.horizon = int(horizon)
        self.seed = int(seed)
        self.aps = tuple(aps)
        self.label_columns = np.asarray(label_columns, dtype=np.int64)
        self.gamma = float(gamma)
        self.keep_states = int(keep_states)
        self.chunk = int(chunk)
        self._next_chunk = 0
        self._buffer: Traces | None = None
        self.drawn = 0
        self.env_steps = 0

    def chunk_rng(self, c: int) -> np.random.Generator:
        """The generator of chunk ``c`` (:func:`chunk_rng`)."""
        return chunk_rng(self.seed, c)

    def _simulate(self) -> Traces:
        c = self._next_chunk
        self._next_chunk += 1
        first = c * self.chunk
        keep = max(0, min(self.chunk, self.keep_states - first))
        tr = simulate_chunk(
            self.product,
            self.act,
            self.chunk,
            self.horizon,
            self.chunk_rng(c),
            aps=self.aps,
            label_columns=self.label_columns,
            gamma=self.gamma,
            keep_states=keep,
            first_index=first,
        )
        self.env_steps += self.chunk * self.horizon
        return tr

    def draw(self, m: int) -> Traces:
        """The next ``m`` runs (``m >= 1``)."""
        if m < 1:
            raise ValueError("draw at least one run")
        parts: list[Traces] = []
        need = m
        while need > 0:
            if self._buffer is None or len(self._buffer) == 0:
                self._buffer = self._simulate()
            got = min(need, len(self._buffer))
            parts.append(self._buffer.take(got))
            self._buffer = self._buffer.drop(got)
            need -= got
        self.drawn += m
        return parts[0] if len(parts) == 1 else concat(parts)
