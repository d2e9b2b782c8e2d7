"""Past one machine: run independent jobs in-process, in a process pool, or on Ray.

:mod:`ltlsynth.scale.executor` is the seam (one job function, three modes, outcomes
streamed back); :mod:`ltlsynth.check.batches` splits a check's Monte Carlo runs into
seeded batches, the job unit of ``ltlsynth check --workers/--ray``; :mod:`ltlsynth.scale.
sweep` is the grid of syntheses behind ``ltlsynth sweep``.  Ray is the optional extra
``ltlsynth[ray]``; nothing here imports it until a Ray executor is asked for.
"""

from __future__ import annotations

from ltlsynth.scale.executor import (
    WORKER_DIED,
    Executor,
    InProcess,
    Job,
    JobFailure,
    Outcome,
    Pool,
    RayExecutor,
    ScaleError,
    Shared,
    make_executor,
    resolve,
)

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
