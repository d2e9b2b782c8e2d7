"""A check's Monte Carlo runs as seeded batches: the job unit of a parallel certificate.

Batch ``c`` is runs ``c·CHUNK .. (c+1)·CHUNK − 1`` of :data:`ltlsynth.check.traces.CHUNK`
(512) runs, simulated from child ``c`` of ``SeedSequence([seed, CHECK_STREAM])`` — what
``SeedSequence(...).spawn`` hands out as its ``c``-th child (:class:`~ltlsynth.check.traces.
TraceSampler`'s chunks).  The batch size is a constant, not a function of the number of
workers (a job simulates a few consecutive batches together, :func:`check_batches`, each
drawing exactly what it would draw alone), and each batch is judged (finite-trace verdict,
three-valued verdict, value read) wherever it runs; the caller consumes batches in index order.  So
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
import torch

from ltlsynth.check.finite import evaluate_finite
from ltlsynth.check.readings import accepting_rounds
from ltlsynth.check.setup import policy_setup
from ltlsynth.check.traces import chunk_rng, simulate_chunks
from ltlsynth.check.verdicts import VerdictChecker
from ltlsynth.errors import CheckError
from ltlsynth.scale.executor import Job, resolve
from ltlsynth.synth.policy import Policy

if TYPE_CHECKING:
    from ltlsynth.check.setup import CheckSetup
    from ltlsynth.check.traces import Traces
    from ltlsynth.scale.executor import Executor, Shared

__all__ = [
    "BatchResult",
    "BatchTask",
    "batch_results",
    "check_batch",
    "check_batches",
    "register_setup",
]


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
    ``rounds``: the accepting-frontier rounds each run completed within H
    (:func:`ltlsynth.check.readings.accepting_rounds`), -1 for a run dead at H.
    """

    index: int
    bounded: np.ndarray
    verdicts: np.ndarray
    proxy: np.ndarray
    first_hit: np.ndarray
    returns: np.ndarray
    predicted: np.ndarray
    kept: Traces | None
    rounds: np.ndarray | None = None

    @property
    def size(self) -> int:
        """Runs in the batch."""
        return int(self.bounded.shape[0])


#: token -> (setup, verdict checker): a worker's product and checker for one check.
_SETUPS: dict[str, tuple[Any, Any]] = {}


def register_setup(token: str, setup: CheckSetup) -> None:
    """Give this process's ready setup to the batches of check ``token`` (no rebuild)."""
    if token in _SETUPS:
        return
    if len(_SETUPS) >= 4:
        _SETUPS.pop(next(iter(_SETUPS)))
    _SETUPS[token] = (setup, VerdictChecker(setup.formula, setup.aps))


def _setup(task: BatchTask) -> tuple[Any, Any]:
    got = _SETUPS.get(task.token)
    if got is None:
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
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def check_batch(handle: Shared | BatchTask, index: int) -> BatchResult:
    """Simulate and judge batch ``index`` of a check (module docstring): the job function."""
    return check_batches(handle, index, 1)[0]


def check_batches(handle: Shared | BatchTask, first: int, count: int) -> list[BatchResult]:
    """Batches ``first .. first + count - 1`` of a check, simulated together.

    Each batch draws from its own generator exactly what it would alone
    (:func:`~ltlsynth.check.traces.simulate_chunks`) and is judged alone, so the results
    are :func:`check_batch`'s; one policy call per step for all of them is what is saved.
    """
    task: BatchTask = resolve(handle)
    setup, checker = _setup(task)
    chunks = []
    for index in range(first, first + count):
        start = index * task.chunk
        keep = max(0, min(task.chunk, task.keep_states - start))
        chunks.append((task.chunk, chunk_rng(task.seed, index), keep, start))
    out: list[BatchResult] = []
    with _one_thread():
        traces = simulate_chunks(
            setup.product,
            setup.policy.act,
            chunks,
            task.horizon,
            aps=setup.aps,
            label_columns=setup.label_columns,
            gamma=task.gamma,
        )
        for index, tr, (_, _, keep, _) in zip(
            range(first, first + count), traces, chunks, strict=True
        ):
            bounded = np.asarray(evaluate_finite(setup.formula, tr.letters, setup.aps), bool)
            verdicts = np.asarray(checker.classify(tr.letters), dtype=np.int8)
            vals = setup.policy.values(tr.start, np.maximum(tr.q_start, 0))
            predicted = np.where(tr.q_start >= 0, vals.max(axis=1), 0.0)
            rounds = accepting_rounds(setup.product, tr.letters, tr.qs, setup.aps)
            rounds[~np.asarray(tr.alive, dtype=bool)] = -1
            out.append(
                BatchResult(
                    index=index,
                    bounded=bounded,
                    verdicts=verdicts,
                    proxy=np.asarray(tr.proxy_success, dtype=bool),
                    first_hit=tr.first_hit,
                    returns=tr.returns,
                    predicted=predicted,
                    kept=tr.take(keep) if keep else None,
                    rounds=rounds,
                )
            )
    return out


#: Batches simulated together by one job, by job number: one, one, two, four, then
#: :data:`GROUP` (a sequential check that stops early computes little ahead).
GROUP = 8


def _groups(n_batches: int) -> Iterator[tuple[int, int]]:
    first, size = 0, 1
    for j in itertools.count():
        if first >= n_batches:
            return
        size = min(GROUP, 1 << max(0, j - 1), n_batches - first)
        yield first, size
        first += size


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

    handle = executor.share(task)
    n_batches = max(1, math.ceil(most_runs / chunk))
    jobs = (
        Job(
            check_batches,
            (handle, c, k),
            key="check batch",
            inputs={"batch": c, "seed": seed}
            if k == 1
            else {"batch": c, "batches": k, "seed": seed},
        )
        for c, k in _groups(n_batches)
    )
    stream = executor.run(jobs, ordered=True)
    try:
        for out in stream:
            if out.error is not None:
                raise CheckError(f"{out.job.describe()} failed: {out.error.one_line()}")
            yield from out.value
    finally:
        stream.close()
