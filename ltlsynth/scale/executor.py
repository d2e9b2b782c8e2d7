"""Run independent jobs in-process, in a process pool, or on Ray, with one job function.

The seam between "what a job computes" and "where it runs".  A :class:`Job` names a
module-level function and its arguments; :meth:`Executor.run` streams an :class:`Outcome`
per job back as jobs finish (or in job order with ``ordered=True``), calling a progress
callback after each.  The same function runs in every mode:

* :class:`InProcess` calls it in this process, one job at a time, only when the consumer
  asks for the next outcome (so a sequential test that stops early computes nothing ahead).
* :class:`Pool` runs it in a :class:`concurrent.futures.ProcessPoolExecutor` with the
  ``spawn`` start method (no fork of a process that holds torch's threads).
* :class:`RayExecutor` runs it as a Ray core task (``ray.init()`` locally with ``num_cpus``,
  or joining a cluster at ``address``).  A task whose worker process dies is re-run by Ray
  (``max_retries``); an exception raised by the job itself is not retried, it is a result.

A job that raises is reported as an :class:`Outcome` whose :attr:`~Outcome.error` holds the
exception's type, message and traceback beside the job's inputs; the other jobs go on.  At
most ``window`` jobs are in flight (submitted, unfinished); with ``ordered=True`` no job is
submitted more than ``window`` places ahead of the first outcome not yet yielded, so the
buffer of finished-but-early outcomes stays bounded.  This is flow control over the
engine's own scheduler, not a scheduler: placement, retries and data movement are
``concurrent.futures``' and Ray's.

Shared read-only data (a policy, a spec) travel once per run with :meth:`Executor.share`:
a :class:`Shared` handle that a job turns back into the value with :func:`resolve` (Ray:
an object in the object store; a pool: one pickle, unpickled once per worker process).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import multiprocessing
import os
import pickle
import time
import traceback
from collections.abc import Callable, Generator, Iterable, Mapping, Sized
from dataclasses import dataclass
from typing import Any

from ltlsynth.errors import LtlsynthError

__all__ = [
    "WORKER_DIED",
    "Executor",
    "InProcess",
    "Job",
    "JobFailure",
    "Outcome",
    "Pool",
    "RayExecutor",
    "ScaleError",
    "Shared",
    "make_executor",
    "resolve",
]

#: :attr:`JobFailure.kind` of a job whose worker process died (after any retries).
WORKER_DIED = "WorkerDied"

#: ``progress(done, total, outcome)`` after each finished job (``total`` None: unknown).
Progress = Callable[[int, "int | None", "Outcome"], None]


class ScaleError(LtlsynthError):
    """A bad executor setting (workers, address) or an engine that cannot start."""


@dataclass(frozen=True)
class Job:
    """One unit of work: ``fn(*args)``; ``fn`` must be a module-level (picklable) function.

    ``inputs`` is what a failure report shows to say which job it was (defaults to
    ``args``); ``key`` a short name for it.
    """

    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()
    key: str = ""
    inputs: Mapping[str, Any] | None = None

    def describe(self) -> str:
        """The job's name and inputs in one line (for error reports)."""
        what = dict(self.inputs) if self.inputs is not None else {"args": self.args}
        shown = ", ".join(f"{k}={v!r}" for k, v in what.items())
        return f"{self.key or self.fn.__name__}({shown})"


@dataclass(frozen=True)
class JobFailure:
    """Why a job has no value: the exception's type name, message and traceback text."""

    kind: str
    message: str
    traceback: str = ""
    ltlsynth_error: bool = False

    def one_line(self) -> str:
        """``Kind: message`` on one line."""
        msg = " ".join(self.message.split())
        return f"{self.kind}: {msg}" if msg else self.kind


@dataclass(frozen=True)
class Outcome:
    """The result of job number ``index``: its ``value``, or its ``error``."""

    index: int
    job: Job
    value: Any = None
    error: JobFailure | None = None
    seconds: float = 0.0
    attempts: int = 1

    @property
    def ok(self) -> bool:
        """True when the job returned a value."""
        return self.error is None


@dataclass(frozen=True)
class Shared:
    """A handle on read-only data shared by the jobs of a run (see :func:`resolve`)."""

    token: str
    value: Any = None
    blob: bytes | None = None
    ref: Any = None


_WORKER_CACHE: dict[str, Any] = {}


def resolve(handle: Shared | Any) -> Any:
    """The value behind a :class:`Shared` handle (anything else is returned as it is).

    The value is cached per process by the handle's token, so a pool or Ray worker
    unpickles (or fetches) it once, however many of the run's jobs it executes.
    """
    if not isinstance(handle, Shared):
        return handle
    if handle.blob is None and handle.ref is None:
        return handle.value
    got = _WORKER_CACHE.get(handle.token)
    if got is None:
        if handle.ref is not None:
            import ray

            got = ray.get(handle.ref)
        else:
            assert handle.blob is not None
            got = pickle.loads(handle.blob)
        if len(_WORKER_CACHE) > 8:
            _WORKER_CACHE.clear()
        _WORKER_CACHE[handle.token] = got
    return got


def _call(fn: Callable[..., Any], args: tuple[Any, ...]) -> tuple[Any, JobFailure | None, float]:
    """Run one job, turning an exception into a :class:`JobFailure` (the same in every mode)."""
    t0 = time.perf_counter()
    try:
        value = fn(*args)
    except Exception as exc:
        fail = JobFailure(
            type(exc).__name__,
            str(exc),
            traceback.format_exc(),
            ltlsynth_error=isinstance(exc, LtlsynthError),
        )
        return None, fail, time.perf_counter() - t0
    return value, None, time.perf_counter() - t0


class Executor:
    """Base of the three modes: the streaming loop over ``_submit``/``_wait``/``_collect``."""

    #: Worker processes (1 for :class:`InProcess`).
    workers: int = 1
    #: The mode's name, as a table or a report prints it.
    mode: str = "base"

    def __init__(self, window: int | None = None) -> None:
        self.window = int(window) if window is not None else max(1, 2 * self.workers)
        if self.window < 1:
            raise ScaleError(f"the window of jobs in flight must be >= 1, not {window}")

    # -- what a mode implements
    def _submit(self, job: Job) -> Any:
        raise NotImplementedError

    def _wait(self, pending: list[Any]) -> list[Any]:
        raise NotImplementedError

    def _collect(self, handle: Any, index: int, job: Job) -> Outcome | _Retry:
        """The job's outcome, or the handle of its resubmission (a dead pool worker)."""
        raise NotImplementedError

    def _cancel(self, handles: list[Any]) -> None:
        """Drop jobs that are no longer wanted (the consumer stopped early)."""

    def share(self, value: Any) -> Shared:
        """A handle on ``value`` for this run's jobs (:func:`resolve` reads it in a job)."""
        return Shared(token=_token(), value=value)

    def close(self) -> None:
        """Release the mode's processes (a Ray runtime this executor started is shut down)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is not None and not issubclass(exc_type, Exception):
            self.abort()  # Ctrl-C, SIGTERM (SystemExit): stop the workers, do not wait
        else:
            self.close()

    def abort(self) -> None:
        """Stop at once: cancel what has not started and stop running work (default: close)."""
        self.close()

    # -- the loop
    def run(
        self,
        jobs: Iterable[Job],
        *,
        progress: Progress | None = None,
        ordered: bool = False,
    ) -> Generator[Outcome, None, None]:
        """Run ``jobs``; yield one :class:`Outcome` per job, as they finish (or in order).

        ``jobs`` may be a lazy iterable: a job is taken from it only when there is room in
        the window.  Closing the returned generator early cancels the jobs in flight.
        """
        total = len(jobs) if isinstance(jobs, Sized) else None
        source = enumerate(jobs)
        pending: dict[Any, tuple[int, Job]] = {}
        early: dict[int, Outcome] = {}
        next_out = submitted = done = 0
        exhausted = False
        try:
            while True:
                while not exhausted and len(pending) < self.window:
                    if ordered and submitted >= next_out + self.window:
                        break
                    try:
                        i, job = next(source)
                    except StopIteration:
                        exhausted = True
                        break
                    pending[self._submit(job)] = (i, job)
                    submitted += 1
                if not pending:
                    break
                for h in self._wait(list(pending)):
                    i, job = pending.pop(h)
                    out = self._collect(h, i, job)
                    if isinstance(out, _Retry):  # the mode resubmitted it (a dead pool worker)
                        pending[out.handle] = (i, job)
                        continue
                    done += 1
                    if progress is not None:
                        progress(done, total, out)
                    if not ordered:
                        yield out
                        continue
                    early[i] = out
                    while next_out in early:
                        yield early.pop(next_out)
                        next_out += 1
        finally:
            if pending:
                self._cancel(list(pending))


@dataclass(frozen=True)
class _Retry:
    """What ``_collect`` returns for a job it resubmitted: the new handle."""

    handle: Any


def _token() -> str:
    return hashlib.sha256(os.urandom(16)).hexdigest()[:16]


class InProcess(Executor):
    """Run each job in this process when its outcome is asked for."""

    mode = "in-process"

    def __init__(self) -> None:
        self.workers = 1
        super().__init__(window=1)

    def _submit(self, job: Job) -> Any:
        value, fail, secs = _call(job.fn, job.args)
        return _Done(value, fail, secs)

    def _wait(self, pending: list[Any]) -> list[Any]:
        return pending

    def _collect(self, handle: Any, index: int, job: Job) -> Outcome:
        return Outcome(index, job, handle.value, handle.fail, handle.seconds)


@dataclass(eq=False)
class _Done:
    value: Any
    fail: JobFailure | None
    seconds: float


@dataclass(eq=False)
class _PoolHandle:
    future: cf.Future[Any]
    pool: cf.ProcessPoolExecutor
    attempts: int = 1


class Pool(Executor):
    """Run jobs in ``workers`` spawned processes (:class:`concurrent.futures.ProcessPoolExecutor`).

    A worker that dies breaks a ``ProcessPoolExecutor`` (every job in flight fails with
    ``BrokenProcessPool``, and no job can tell whose death it was): the pool is started
    again and the jobs in flight are resubmitted, each at most ``max_retries`` times, after
    which it is reported as :data:`WORKER_DIED`.
    """

    mode = "pool"

    def __init__(self, workers: int, *, max_retries: int = 3, window: int | None = None) -> None:
        if workers < 1:
            raise ScaleError(f"a pool needs at least 1 worker, not {workers}")
        self.workers = int(workers)
        self.max_retries = int(max_retries)
        super().__init__(window)
        self._ctx = multiprocessing.get_context("spawn")
        self._pool: cf.ProcessPoolExecutor | None = None

    def _executor(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx)
        return self._pool

    def share(self, value: Any) -> Shared:
        return Shared(token=_token(), blob=pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))

    def _submit(self, job: Job, attempts: int = 1) -> Any:
        try:
            fut = self._executor().submit(_call, job.fn, job.args)
        except cf.BrokenExecutor:
            self._restart()
            fut = self._executor().submit(_call, job.fn, job.args)
        assert self._pool is not None
        return _PoolHandle(fut, self._pool, attempts)

    def _restart(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = None

    def _wait(self, pending: list[Any]) -> list[Any]:
        by_future = {h.future: h for h in pending}
        done, _ = cf.wait(list(by_future), return_when=cf.FIRST_COMPLETED)
        return [by_future[f] for f in done]

    def _collect(self, handle: Any, index: int, job: Job) -> Outcome | _Retry:
        try:
            value, fail, secs = handle.future.result()
        except (cf.BrokenExecutor, cf.CancelledError) as exc:
            if handle.attempts <= self.max_retries:
                if handle.pool is self._pool:
                    self._restart()
                return _Retry(self._submit(job, handle.attempts + 1))
            fail = JobFailure(WORKER_DIED, f"the worker process died ({exc})")
            return Outcome(index, job, None, fail, 0.0, handle.attempts)
        return Outcome(index, job, value, fail, secs, handle.attempts)

    def _cancel(self, handles: list[Any]) -> None:
        for h in handles:
            h.future.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def abort(self) -> None:
        """Cancel the queued jobs, terminate the workers and reap them (no job is waited for).

        ``shutdown(wait=True)`` would wait for every running job (a whole training), and
        ``wait=False`` leaves the workers running past the driver's exit; terminating them
        and joining the pool's management thread lets multiprocessing release its
        semaphores, so an interrupted sweep leaves neither processes nor warnings.
        """
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list(getattr(pool, "_processes", {}).values())  # the pool's own handles
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
        pool.shutdown(wait=True)


class RayExecutor(Executor):
    """Run jobs as Ray core tasks: a local Ray with ``workers`` CPUs, or a cluster's.

    ``address`` joins a running cluster (``ray start --head`` prints it; ``"auto"`` finds a
    local one); otherwise, if Ray is not running in this process yet, a local instance is
    started with ``num_cpus=workers`` (no dashboard, loopback only) and shut down by
    :meth:`close`.  An already initialised Ray (a test fixture, a notebook) is used as it is
    and left running.  Each job is one task of one CPU; ``max_retries`` re-runs a task whose
    worker process died (Ray's own fault tolerance; exceptions raised by the job are results,
    not retried).
    """

    mode = "ray"

    def __init__(
        self,
        workers: int | None = None,
        *,
        address: str | None = None,
        max_retries: int = 3,
        window: int | None = None,
    ) -> None:
        try:
            import ray
        except ImportError:
            raise ScaleError(
                "Ray is not installed: pip install 'ltlsynth[ray]' (or leave out --ray)"
            ) from None
        if workers is not None and workers < 1:
            raise ScaleError(f"Ray needs at least 1 worker CPU, not {workers}")
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": "ERROR",
                "configure_logging": True,
            }
            if address is not None:
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = workers or os.cpu_count() or 1
                kwargs["_node_ip_address"] = "127.0.0.1"
            try:
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = f"at {address!r}" if address else "locally"
                raise ScaleError(f"cannot start Ray {where}: {exc}") from None
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = max(1, cpus if workers is None or address is not None else workers)
        self.max_retries = int(max_retries)
        super().__init__(window)
        self._remote = ray.remote(_call).options(num_cpus=1, max_retries=self.max_retries)

    def share(self, value: Any) -> Shared:
        return Shared(token=_token(), ref=self._ray.put(value))

    def _submit(self, job: Job) -> Any:
        return self._remote.remote(job.fn, job.args)

    def _wait(self, pending: list[Any]) -> list[Any]:
        done, _ = self._ray.wait(pending, num_returns=1)
        return list(done)

    def _collect(self, handle: Any, index: int, job: Job) -> Outcome:
        ex = self._ray.exceptions
        try:
            value, fail, secs = self._ray.get(handle)
        except (ex.WorkerCrashedError, ex.NodeDiedError, ex.LocalRayletDiedError) as exc:
            fail = JobFailure(
                WORKER_DIED,
                f"the Ray worker died {self.max_retries + 1} times ({type(exc).__name__})",
            )
            return Outcome(index, job, None, fail, 0.0, self.max_retries + 1)
        except ex.RayError as exc:
            lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
            why = lines[-1] if lines else ""  # Ray's message ends with the cause
            fail = JobFailure(type(exc).__name__, why, str(exc))
            return Outcome(index, job, None, fail, 0.0)
        return Outcome(index, job, value, fail, secs)

    def _cancel(self, handles: list[Any]) -> None:
        for h in handles:
            with contextlib.suppress(Exception):
                self._ray.cancel(h)

    def close(self) -> None:
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False


def worker_cap() -> int:
    """The most local workers allowed: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def make_executor(
    workers: int | None = None,
    *,
    ray: bool = False,
    address: str | None = None,
    max_retries: int = 3,
) -> Executor:
    """The executor the command-line options ask for.

    ``ray`` or ``address``: :class:`RayExecutor`; else ``workers`` > 1: :class:`Pool`;
    else :class:`InProcess`.
    """
    if workers is not None and workers < 1:
        raise ScaleError(f"--workers must be at least 1, not {workers}")
    if workers is not None and address is None and workers > worker_cap():
        raise ScaleError(
            f"--workers {workers}: more than the {worker_cap()} CPUs this process may use "
            "(a worker per CPU is the most that helps; a Ray cluster has its own)"
        )
    if ray or address is not None:
        return RayExecutor(workers, address=address, max_retries=max_retries)
    if workers is not None and workers > 1:
        return Pool(workers, max_retries=max_retries)
    return InProcess()
