"""Greedy rollouts and the named random streams, shared by LCNFQ, the baselines and the pipeline.

A run *succeeds* when, within the horizon, it hit the accepting frontier at least once (the
product reported ``hit``) and at the horizon it is still alive (it never entered the
rejecting sink).  For reach-and-stay properties (``F t & G (t -> G t)``) this is "reached
t and has stayed there"; for the rover tasks it is the paper's success rate (Hasanbeig,
Abate, Kroening, arXiv 1809.07823).  It is a finite-horizon proxy of the H-bounded
property, not of the infinite-trace one (the checker, :mod:`ltlsynth.check`, judges that).

Everything random in training and testing is drawn from named streams of one seed
(:data:`STREAMS`), so that e.g. more exploration never changes which test runs a policy is
judged on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ltlsynth.synth.protocol import ProductLike

__all__ = ["STREAMS", "RolloutResult", "rollout", "stream"]

#: The named random streams of a run: ``stream(seed, name)`` seeds a
#: ``numpy.random.Generator`` with ``[seed, STREAMS[name], ...]``.  Each use of randomness has
#: its own, so that e.g. more exploration never changes which test runs a policy is judged on.
#: "train" is the one sequential stream of collection (exploration and env noise).  The
#: checker draws from words of its own, disjoint from these
#: (:data:`ltlsynth.check.traces.CHECK_STREAM`, :data:`ltlsynth.check.run.ABSTRACTION_STREAM`).
STREAMS: dict[str, int] = {
    "train": 0,
    "test": 1,  # the trainer's greedy test runs after each cycle (fresh each cycle)
    "confirm": 3,  # the confirmation runs of a cycle whose test runs all succeeded
    "exam": 6,  # the kept candidate's exam when training stops (``exam_runs``)
    "twin": 4,  # the initial weights of the twin nets (``twin``)
    "evaluate": 2,  # pipeline.evaluate's Monte Carlo runs
    "reward_noise": 5,  # the random reward term of counterfactual rows (per cycle)
    "probe": 7,  # start states that scale the inputs of an env without declared bounds
    "fresh": 12345,  # the benchmarks' fresh test runs of a finished policy
}


def stream(seed: int, name: str, *more: int) -> np.random.Generator:
    """The generator of the named random stream ``name`` of ``seed`` (see :data:`STREAMS`)."""
    if name == "train" and not more:
        return np.random.default_rng(seed)
    return np.random.default_rng([seed, STREAMS[name], *more])


@dataclass(frozen=True)
class RolloutResult:
    """Per-run outcomes of a batch of greedy runs."""

    success: np.ndarray  # bool[N]
    hits: np.ndarray  # int[N]
    alive: np.ndarray  # bool[N]
    steps: int = 0  # product steps taken by runs that were alive
    #: The step at which each run entered the rejecting sink (its failure became certain);
    #: -1 for a run that never did.
    died_at: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def success_rate(self) -> float:
        """The fraction of successful runs."""
        return float(self.success.mean()) if self.success.size else 0.0


def rollout(
    product: ProductLike,
    chooser: Callable[[np.ndarray, np.ndarray], np.ndarray],
    runs: int,
    horizon: int,
    rng: np.random.Generator,
    *,
    stop_at_failure: bool = False,
    stop_when: Callable[[int], bool] | None = None,
) -> RolloutResult:
    """Run ``chooser`` for ``horizon`` steps on ``runs`` product runs; judge each one.

    Success = at least one accepting-frontier hit within the horizon and alive at the horizon
    (see the module docstring).  With ``stop_at_failure`` the batch stops at the first step
    at which a run enters the rejecting sink (the first failure that is certain before the
    horizon), and the result holds only the runs that failed at that step: the others'
    outcomes are unknown.  Up to that step the draws are those of the full rollout.
    ``stop_when(failures)`` generalises it: after a step at which a run entered the sink, it
    is called with the number of runs that have failed so far, and when it returns True the
    batch stops and the result holds every run that failed so far (a sequential test that
    has decided the batch's verdict from its certain failures).
    """
    batch = product.reset(runs, rng)
    hits = np.zeros(runs, dtype=np.int64)
    died_at = np.full(runs, -1, dtype=np.int64)
    steps = 0
    # a chooser of make_greedy carries the idle rule's clearance from step to step
    # (ClearanceMemo: the same choices, fewer distance computations)
    memo_for = getattr(chooser, "memo_for", None)
    if memo_for is None:  # a Policy's act
        memo_for = getattr(getattr(chooser, "__self__", None), "choice_memo", None)
    memo = memo_for(runs) if callable(memo_for) else None
    # ... and reads the letters the product step computed (None: it labels them itself)
    letters: np.ndarray | None = None
    for t in range(horizon):
        alive = np.asarray(batch.alive, dtype=bool)
        if not alive.any():
            break
        steps += int(alive.sum())
        actions = np.zeros(runs, dtype=np.int64)
        if callable(memo_for):
            rows = np.flatnonzero(alive)
            actions[rows] = chooser(  # type: ignore[call-arg]
                batch.s[rows],
                batch.q[rows],
                runs=rows,
                memo=memo,
                letters=None if letters is None else letters[rows],
            )
        else:
            actions[alive] = chooser(batch.s[alive], batch.q[alive])
        res = product.step(batch, actions, rng)
        letters = res.letters
        hits += np.asarray(res.hit, dtype=bool) & alive
        died = alive & ~np.asarray(res.batch.alive, dtype=bool)
        died_at[died] = t
        batch = res.batch
        if died.any() and stop_when is not None:
            gone = died_at >= 0
            if stop_when(int(gone.sum())):
                n = int(gone.sum())
                return RolloutResult(
                    success=np.zeros(n, dtype=bool),
                    hits=hits[gone],
                    alive=np.zeros(n, dtype=bool),
                    steps=steps,
                    died_at=died_at[gone],
                )
        if stop_at_failure and died.any():
            n = int(died.sum())
            return RolloutResult(
                success=np.zeros(n, dtype=bool),
                hits=hits[died],
                alive=np.zeros(n, dtype=bool),
                steps=steps,
                died_at=died_at[died],
            )
    alive = np.asarray(batch.alive, dtype=bool)
    return RolloutResult(
        success=(hits > 0) & alive, hits=hits, alive=alive, steps=steps, died_at=died_at
    )
