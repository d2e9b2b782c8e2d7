"""A check's Monte Carlo runs as seeded batches: the job unit of a parallel certificate.

Batch ``c`` is runs ``c·CHUNK .. (c+1)·CHUNK − 1`` of :data:`ltlsynth.check.traces.CHUNK`
(512) runs, simulated from child ``c`` of ``SeedSequence([seed, CHECK_STREAM])`` — what
``SeedSequence(...).spawn`` hands out as its ``c``-th child (:class:`~ltlsynth.check.traces.
TraceSampler`'s chunks).  The batch size is a constant, not a function of the number of
workers, and each batch is judged (finite-trace verdict, three-valued verdict, value read)
by :func:`check_batch` wherever it runs; the caller consumes batches in index order.  So
``ltlsynth check POLICY --runs N --seed S`` gives the same certificate — every count and
bound — in one process, in a pool or on Ray with any number of workers, and the
sequential methods (SPRT, confidence sequence), which read the runs in order and stop on
them, stop at the same run.

A worker rebuilds the policy's product once per policy (cached by a hash of it) from
the policy file's plain dict; the policy's spec must therefore resolve on the worker (a
registry environment, or a map file at the same path on every node).
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import math
import pickle
from collections.abc import Generator, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlsynth.errors import CheckError

if TYPE_CHECKING:
    from ltlsynth.check.run import CheckSetup
    from ltlsynth.check.traces import Traces
    from ltlsynth.scale.executor import Executor, Shared

__all__ = ["BatchResult", "BatchTask", "batch_results", "check_batch", "register_setup"]


@dataclass(frozen=True)
class BatchTask:
    """What every batch job of one check needs (shared once per check, see ``share``)."""

    token: str
    policy: dict[str, Any]
    trust_env: bool
    horizon: int
    seed: int
    gamma: float
    keep_states: int
    chunk: int


@dataclass(frozen=True)
class BatchResult:
    """The per-run outcomes of batch :attr:`index` (all arrays have :attr:`size` rows).

    ``bounded`` (the H-bounded verdict), ``verdicts`` (1 satisfied, −1 violated, 0
    undetermined), ``proxy`` (the learner's success), ``first_hit``, ``returns``,
    ``predicted`` (the nets' ``max_a U(s0, q0, a)``, 0 where the automaton died on
    ``L(s0)``), and ``kept``: the traces with states of the runs kept for pictures.
    """

    index: int
    bounded: np.ndarray
    verdicts: np.ndarray
    proxy: np.ndarray
    first_hit: np.ndarray
    returns: np.ndarray
    predicted: np.ndarray
    kept: Traces | None

    @property
    def size(self) -> int:
        """Runs in the batch."""
        return int(self.bounded.shape[0])


#: token -> (setup, verdict checker): a worker's product and checker for one check.
_SETUPS: dict[str, tuple[Any, Any]] = {}


def register_setup(token: str, setup: CheckSetup) -> None:
    """Give this process's ready setup to the batches of check ``token`` (no rebuild)."""
    from ltlsynth.check.verdicts import VerdictChecker

    if token in _SETUPS:
        return
    if len(_SETUPS) >= 4:
        _SETUPS.pop(next(iter(_SETUPS)))
    _SETUPS[token] = (setup, VerdictChecker(setup.formula, setup.aps))


def _setup(task: BatchTask) -> tuple[Any, Any]:
    got = _SETUPS.get(task.token)
    if got is None:
        from ltlsynth.check.run import policy_setup
        from ltlsynth.synth.policy import Policy

        setup = policy_setup(Policy.from_dict(task.policy), trust_env=task.trust_env)
        register_setup(task.token, setup)
        got = _SETUPS[task.token]
    return got


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Torch on one thread while a batch runs, so that no float depends on the thread count.

    Ray and a pool give each worker one CPU; the driver may have many threads.  The nets
    are small, so one thread costs nothing, and the greedy action (an argmax) never sees a
    different rounding in another mode.
    """
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def check_batch(handle: Shared | BatchTask, index: int) -> BatchResult:
    """Simulate and judge batch ``index`` of a check (module docstring): the job function."""
    from ltlsynth.check.finite import evaluate_finite
    from ltlsynth.check.traces import chunk_rng, simulate_chunk
    from ltlsynth.scale.executor import resolve

    task: BatchTask = resolve(handle)
    setup, checker = _setup(task)
    first = index * task.chunk
    keep = max(0, min(task.chunk, task.keep_states - first))
    sampler_rng = chunk_rng(task.seed, index)
    with _one_thread():
        tr = simulate_chunk(
            setup.product,
            setup.policy.act,
            task.chunk,
            task.horizon,
            sampler_rng,
            aps=setup.aps,
            label_columns=setup.label_columns,
            gamma=task.gamma,
            keep_states=keep,
            first_index=first,
        )
        bounded = np.asarray(evaluate_finite(setup.formula, tr.letters, setup.aps), dtype=bool)
        verdicts = np.asarray(checker.classify(tr.letters), dtype=np.int8)
        vals = setup.policy.values(tr.start, np.maximum(tr.q_start, 0))
    predicted = np.where(tr.q_start >= 0, vals.max(axis=1), 0.0)
    kept = tr.take(keep) if keep else None
    return BatchResult(
        index=index,
        bounded=bounded,
        verdicts=verdicts,
        proxy=np.asarray(tr.proxy_success, dtype=bool),
        first_hit=tr.first_hit,
        returns=tr.returns,
        predicted=predicted,
        kept=kept,
    )


def batch_results(
    setup: CheckSetup,
    executor: Executor,
    *,
    horizon: int,
    seed: int,
    gamma: float,
    keep_states: int,
    chunk: int,
    most_runs: int,
    trust_env: bool = False,
) -> Generator[BatchResult, None, None]:
    """Batches ``0, 1, ...`` of the check, in index order, computed by ``executor``.

    At most ``ceil(most_runs / chunk)`` batches are asked for; the executor's window runs
    a few ahead of the consumer, and closing this generator cancels them.  A batch that
    fails stops the check with a :class:`CheckError` naming it.
    """
    policy = setup.policy.to_dict()
    # The same policy gets the same token, so a worker rebuilds its product once, not once
    # per check (a missed match only costs a rebuild).
    token = hashlib.sha256(pickle.dumps((policy, trust_env), protocol=4)).hexdigest()[:24]
    register_setup(token, setup)
    task = BatchTask(
        token=token,
        policy=policy,
        trust_env=trust_env,
        horizon=int(horizon),
        seed=int(seed),
        gamma=float(gamma),
        keep_states=int(keep_states),
        chunk=int(chunk),
    )
    from ltlsynth.scale.executor import Job

    handle = executor.share(task)
    n_batches = max(1, math.ceil(most_runs / chunk))
    jobs = (
        Job(check_batch, (handle, c), key="check batch", inputs={"batch": c, "seed": seed})
        for c in itertools.islice(itertools.count(), n_batches)
    )
    stream = executor.run(jobs, ordered=True)
    try:
        for out in stream:
            if out.error is not None:
                raise CheckError(f"{out.job.describe()} failed: {out.error.one_line()}")
            yield out.value
    finally:
        stream.close()
