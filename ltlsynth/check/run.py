"""Check a policy: simulate it, judge each run by the formula, bound the probabilities.

:func:`check_policy` is the one entry point (the CLI's ``check`` and ``run``, the pipeline and
the benchmarks call it).  It rebuilds the product from what the policy file holds (the spec
text, the automaton, the binding), draws runs with :class:`~ltlsynth.check.traces.
TraceSampler` on the checker's own seed stream, reads each run's word with the finite-trace
evaluator (the H-bounded property) and the three-valued verdicts (the infinite-trace
property), lets the chosen method of :mod:`ltlsynth.check.bounds` decide how many runs to
draw, and returns a :class:`~ltlsynth.check.certificate.Certificate`.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
import os
import platform
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, is_dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy
import torch

import ltlsynth
from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.plain import automaton_to_plain
from ltlsynth.check import bounds as B
from ltlsynth.check.abstraction import check_abstraction
from ltlsynth.check.batches import batch_results
from ltlsynth.check.certificate import (
    Certificate,
    Trajectory,
    choose_headline,
    judge,
)
from ltlsynth.check.certificate_verify import HIST_BINS, _bound_table, make_replay
from ltlsynth.check.readings import (
    READING_ROUNDS,
    bounded_constant,
    env_letters,
    reading_name,
    reading_note,
)
from ltlsynth.check.setup import CheckSetup, map_on_disk_differs, policy_setup
from ltlsynth.check.sound import certify as S
from ltlsynth.check.traces import CHECK_STREAM, CHUNK, Traces, concat
from ltlsynth.check.value import calibrate
from ltlsynth.check.verdicts import VerdictChecker, interval_infinite, interval_infinite_outcomes
from ltlsynth.errors import CheckError
from ltlsynth.ltl.formula import F, G, M, U
from ltlsynth.ltl.printer import to_spot, to_unicode
from ltlsynth.policyfile import load_policy
from ltlsynth.scale.executor import InProcess
from ltlsynth.synth.policy import Policy as _Policy

if TYPE_CHECKING:
    from ltlsynth.check.batches import BatchResult
    from ltlsynth.product import Product
    from ltlsynth.scale.executor import Executor
    from ltlsynth.spec import Spec
    from ltlsynth.synth.policy import Policy

__all__ = ["CheckSetup", "check_policy", "policy_setup"]

#: Sample trajectories kept for the map picture.
KEEP_TRAJECTORIES = 24
#: Most points drawn per trajectory (longer runs are thinned evenly).
MAX_POINTS = 1_500
#: Runs per look of the sequential methods (the SPRT and the confidence sequence may stop
#: after any multiple of it; the sampler still simulates whole chunks).
SEQUENTIAL_BATCH = 64
#: The abstraction's sampling stream (ASCII "abstr"), disjoint from the runs' stream.
ABSTRACTION_STREAM = int.from_bytes(b"abstr", "big")

Progress = Callable[[int, int | None], None]


def portable_path(path: str | os.PathLike[str]) -> str:
    """A path for a certificate that names no folder of this machine.

    Relative to the working folder when the file lies under it, else its name alone (the
    certificate identifies the file by its SHA-256, not by where it was).
    """
    p = Path(path)
    if not p.is_absolute():
        return p.as_posix()
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.name


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _versions() -> dict[str, str]:
    out = {
        "ltlsynth": str(ltlsynth.__version__),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": platform.python_version(),
        "torch": str(torch.__version__),
    }
    return out


class _Record:
    """The per-run outcomes of the batches drawn so far, in run order.

    The runs come from :func:`ltlsynth.check.batches.batch_results`, batch by batch in
    index order, whichever executor computed them; ``draw(k)`` hands out the next ``k``.
    """

    def __init__(
        self, setup: CheckSetup, batches: Iterator[BatchResult], progress: Progress | None
    ):
        self.setup = setup
        self.batches = batches
        self.progress = progress
        self.total: int | None = None
        self.checker = VerdictChecker(setup.formula, setup.aps)
        self.bounded: list[np.ndarray] = []
        self.verdicts: list[np.ndarray] = []
        self.proxy: list[np.ndarray] = []
        self.first_hit: list[np.ndarray] = []
        self.returns: list[np.ndarray] = []
        self.predicted: list[np.ndarray] = []
        self.rounds: list[np.ndarray] = []
        #: With a k, ``draw`` hands out the reading's outcomes (rounds >= k), not the
        #: H-bounded ones: for a formula whose bounded figure is constant.
        self.reading_rounds: int | None = None
        self.kept: Traces | None = None
        self.drawn = 0
        self._batch: BatchResult | None = None
        self._pos = 0

    def draw(self, k: int) -> np.ndarray:
        need, parts = k, []
        while need > 0:
            if self._batch is None or self._pos >= self._batch.size:
                self._batch, self._pos = next(self.batches), 0
                if self._batch.kept is not None:
                    kept = self._batch.kept
                    self.kept = kept if self.kept is None else _join_kept(self.kept, kept)
            b, lo = self._batch, self._pos
            hi = min(b.size, lo + need)
            self.bounded.append(b.bounded[lo:hi])
            self.verdicts.append(b.verdicts[lo:hi])
            self.proxy.append(b.proxy[lo:hi])
            self.first_hit.append(b.first_hit[lo:hi])
            self.returns.append(b.returns[lo:hi])
            self.predicted.append(b.predicted[lo:hi])
            rounds = b.rounds if b.rounds is not None else np.full(b.size, -1, dtype=np.int64)
            self.rounds.append(rounds[lo:hi])
            if self.reading_rounds is None:
                parts.append(b.bounded[lo:hi])
            else:  # the stopping rule follows the reading (ltlsynth.check.readings)
                parts.append(rounds[lo:hi] >= self.reading_rounds)
            self._pos, need = hi, need - (hi - lo)
        self.drawn += k
        if self.progress is not None:
            self.progress(self.drawn, self.total)
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def cat(self, name: str, n: int) -> np.ndarray:
        parts = getattr(self, name)
        return np.concatenate(parts)[:n] if parts else np.zeros(0)


def _join_kept(a: Traces, b: Traces) -> Traces:
    return concat([a, b.take(b.states.shape[0])])


def check_policy(
    policy: Policy | str | os.PathLike[str],
    *,
    runs: int | None = None,
    epsilon: float | None = None,
    confidence: float | None = None,
    method: str = "cp",
    threshold: float | None = None,
    horizon: int | None = None,
    seed: int | None = None,
    abstraction: float | None = None,
    progress: Progress | None = None,
    trust_env: bool = False,
    indifference: float = 0.01,
    max_runs: int = 1_000_000,
    abstraction_samples: int = 64,
    executor: Executor | None = None,
    source: str | os.PathLike[str] | None = None,
    spec: Spec | None = None,
    product: Product | None = None,
    on_warning: Callable[[str], None] | None = None,
    sound: bool = True,
    sound_cells: int | None = None,
    sound_seconds: float | None = None,
    sound_gap: float | None = None,
) -> Certificate:
    """Check ``policy`` (a :class:`Policy` or a policy file) and return its certificate.

    Unset figures come from the spec inside the policy file (options ``runs``, ``horizon``,
    ``confidence``, ``threshold``, ``seed``).  ``runs`` and ``epsilon`` are alternatives: a
    fixed number of runs, or a half-width ±ε (Okamoto's size for the fixed methods, stop at
    ±ε for the confidence sequence).  ``abstraction`` (a cell size) adds the exact figures of
    a grid abstraction (:mod:`ltlsynth.check.abstraction`).  ``progress(done, total)`` is
    called after every batch (``total`` is None when the method decides as it goes).
    ``executor`` (:mod:`ltlsynth.scale`: in-process, a pool, Ray) computes the batches of
    runs; the certificate is the same whichever it is (:mod:`ltlsynth.check.batches`).
    ``source`` names the file a :class:`Policy` object was loaded from, for the certificate's
    path and SHA-256 (a path given as ``policy`` is hashed as it is read).  ``spec`` and
    ``product``: the spec and product the :class:`Policy` was just trained on (``ltlsynth
    run``), used as they are instead of rebuilding them from the policy's spec text.
    ``on_warning`` hears what the certificate notes but the caller should see at once (a map
    file on disk that differs from the one inside the policy).  ``sound`` (on by default)
    adds the sound bound on P(φ) of :mod:`ltlsynth.check.sound` where the environment has a
    sound interval kernel, refined within ``sound_cells`` explored cells and
    ``sound_seconds`` or until the bounds are ``sound_gap`` apart.
    """
    started = time.perf_counter()
    policy_path, policy_sha = "", ""
    if not isinstance(policy, _Policy):
        p = Path(policy)
        pol = load_policy(p)
        policy_path, policy_sha = portable_path(policy), _sha256_file(p)
    else:
        pol = policy
        if source is not None:
            policy_path, policy_sha = portable_path(source), _sha256_file(Path(source))
    if spec is not None and product is not None:
        setup = CheckSetup(pol.bind(product), spec, product)
    else:
        setup = policy_setup(pol, trust_env=trust_env)
    o = setup.spec.options
    if runs is not None and epsilon is not None:
        raise CheckError("give either a number of runs or an epsilon, not both")
    if method not in B.METHODS:
        raise CheckError(f"unknown method {method!r} (expected one of {', '.join(B.METHODS)})")
    if runs is None and epsilon is None:
        runs = o.runs
    horizon = o.horizon if horizon is None else int(horizon)
    confidence = o.confidence if confidence is None else float(confidence)
    threshold = o.threshold if threshold is None else float(threshold)
    seed = o.seed if seed is None else int(seed)
    if horizon < 1:
        raise CheckError(f"the horizon must be at least 1 step, not {horizon}")
    if seed < 0:
        raise CheckError(f"the seed must be >= 0, not {seed}")
    if threshold is not None and not 0.0 <= threshold <= 1.0:
        raise CheckError(f"the threshold must lie in [0, 1], not {threshold}")
    gamma = float(pol.config.get("gamma", o.discount))
    if not 0.0 < gamma < 1.0:
        gamma = min(max(o.discount, 1e-9), 1 - 1e-9)

    letters, letters_how = env_letters(setup.product.env, setup.label_columns)
    constancy = bounded_constant(setup.formula, setup.aps, letters, how=letters_how)

    total: int | None = None
    if method in B.FIXED_METHODS:
        total = runs if runs is not None else B.hoeffding_runs(epsilon or 1.0, confidence)
    elif runs is not None:
        total = runs
    batches = batch_results(
        setup,
        executor if executor is not None else InProcess(),
        horizon=horizon,
        seed=seed,
        gamma=gamma,
        keep_states=KEEP_TRAJECTORIES,
        chunk=CHUNK,
        most_runs=total if total is not None else max_runs,
        trust_env=trust_env,
    )
    rec = _Record(setup, batches, progress)
    rec.total = total
    if constancy.constant:
        rec.reading_rounds = READING_ROUNDS
    res = B.sequential(
        rec.draw,
        method=method,
        confidence=confidence,
        epsilon=epsilon,
        runs=runs,
        threshold=threshold,
        indifference=indifference,
        batch=CHUNK if method in B.FIXED_METHODS else SEQUENTIAL_BATCH,
        max_runs=max_runs,
    )
    batches.close()  # cancels the batches computed ahead that the method did not need
    n = res.runs
    bounded = rec.cat("bounded", n).astype(bool)
    verdicts = rec.cat("verdicts", n).astype(np.int8)
    k = int(bounded.sum())
    iv = res.interval
    if rec.reading_rounds is not None:  # res is the reading's; the bounded figure's own
        iv = (
            B.interval(k, n, confidence, method)
            if method in B.FIXED_METHODS
            else B.interval_from_outcomes(bounded, confidence, "cs")
        )

    rows = _bound_table(bounded, confidence, threshold, indifference, res, method)
    sat = int((verdicts == 1).sum())
    viol = int((verdicts == -1).sum())
    und = n - sat - viol
    inf_lo, inf_hi = _infinite(verdicts, sat, viol, confidence, method)
    no_good = rec.checker.can_be_satisfied_finitely is False

    reading = _reading(constancy, rec.cat("rounds", n), confidence, method, horizon)
    if reading["reading"] is not None and method != "sprt":
        # the H-bounded figure is constant by construction: judge the reading instead
        judgement = judge(reading["reading_lower"], reading["reading_upper"], threshold)
    elif method == "sprt":  # the test ran on the reading's outcomes where there is one
        judgement = (
            None
            if threshold is None
            else {"accept": "PASS", "reject": "FAIL"}.get(res.decision or "", "INCONCLUSIVE")
        )
    else:
        judgement = judge(iv.lower, iv.upper, threshold)

    first = rec.cat("first_hit", n).astype(np.int64)
    edges = np.unique(np.linspace(1, horizon + 1, HIST_BINS + 1).round().astype(np.int64))
    hit_counts: np.ndarray = np.histogram(first[first >= 1], bins=edges)[0]

    rc = setup.product.reward
    reward_max = max(rc.M, 0.0) + (rc.y * rc.m if rc.random else 0.0)
    value = calibrate(
        rec.cat("returns", n),
        rec.cat("predicted", n),
        gamma=gamma,
        reward_max=reward_max,
        horizon=horizon,
        confidence=confidence,
        trained_value=pol.summary.get("value_s0"),
    )

    abstraction_result: dict[str, Any] | None = None
    if abstraction is not None:
        abstraction_result = _abstraction(setup, abstraction, abstraction_samples, seed)

    sound_fields = _sound(setup, sound, sound_cells, sound_seconds, sound_gap)

    aut: Automaton = pol.automaton
    cert = Certificate(
        formula=to_spot(setup.formula),
        formula_unicode=to_unicode(setup.formula),
        aps=setup.aps,
        env=setup.spec.env_ref,
        runs=n,
        horizon=horizon,
        bounded_satisfied=k,
        estimate=k / n if n else 0.0,
        lower=float(iv.lower),
        upper=float(iv.upper),
        confidence=confidence,
        method=method,
        method_name=B.NAMES[method],
        bounds=rows,
        stopped=res.stopped,
        epsilon=epsilon,
        satisfied=sat,
        violated=viol,
        undetermined=und,
        infinite_lower=inf_lo,
        infinite_upper=inf_hi,
        no_good_prefix=no_good,
        threshold=threshold,
        judgement=judgement,
        sprt_decision=res.decision,
        proxy_successes=int(rec.cat("proxy", n).astype(bool).sum()),
        first_hit_bins=tuple(int(e) for e in edges),
        first_hit_counts=tuple(int(c) for c in hit_counts),
        never_hit=int((first < 0).sum()),
        trajectories=_trajectories(rec.kept, bounded, verdicts, n),
        value=value.to_dict(),
        abstraction=abstraction_result,
        history=tuple(_history(pol.history)),
        automaton=automaton_to_plain(aut),
        seed=seed,
        seed_stream=f"SeedSequence([{seed}, {CHECK_STREAM}]) children by chunk of {CHUNK}",
        chunk=CHUNK,
        spec_text=pol.spec_text,
        spec_sha256=pol.spec_sha256 or hashlib.sha256(pol.spec_text.encode()).hexdigest(),
        spec_path=portable_path(pol.spec_path) if pol.spec_path else "",
        policy_path=policy_path,
        policy_sha256=policy_sha,
        versions=_versions(),
        created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        seconds=round(time.perf_counter() - started, 3),
        not_established=(),
        env_map=(None if pol.env_map is None else {k: pol.env_map[k] for k in ("text", "sha256")}),
        replay=make_replay(
            bounded,
            verdicts,
            rec.cat("proxy", n).astype(bool),
            runs_asked=runs,
            batch=CHUNK if method in B.FIXED_METHODS else SEQUENTIAL_BATCH,
            max_runs=max_runs,
            indifference=indifference,
        ),
        bounded_constant=constancy.constant,
        **reading,
        **sound_fields,
    )
    cert = replace(cert, **choose_headline(cert))
    notes = rec.checker.notes() + _finite_semantics_notes(setup.formula)
    differs = map_on_disk_differs(pol)
    if differs is not None:
        notes.append(differs)
        if on_warning is not None:
            on_warning(differs)
    if constancy.constant:
        always = "true" if constancy.value else "false"
        notes.append(
            f"The H-bounded reading of φ is {always} on every word the environment can produce "
            f"(its letters {constancy.how}), whatever the policy does, so it is not the "
            f"headline: the figure shown first is the reading {reading['reading']}."
        )
    return replace(cert, not_established=tuple(not_established(cert, notes)))


def _model_identity(env: Any) -> dict[str, Any]:
    """The model the sound figure is about: the env's reference, its map file and SHA-256."""
    ref = str(getattr(env, "ref", "") or "")
    spec = getattr(env, "spec", None)
    name = str(getattr(spec, "name", "") or ref or type(env).__name__)
    out: dict[str, Any] = {"ref": ref, "name": name}
    path = Path(ref) if ref else None
    if path is not None and path.suffix == ".toml" and path.is_file():
        out["path"] = str(path)
        out["sha256"] = _sha256_file(path)
    elif ref.endswith(".toml"):
        out["path"] = ref
    return out


def _sound(
    setup: CheckSetup,
    enabled: bool,
    cells: int | None,
    seconds: float | None,
    gap: float | None,
) -> dict[str, Any]:
    """The certificate's ``sound_*`` fields (:mod:`ltlsynth.check.sound`)."""
    if not enabled:
        return {"sound_reason": "not computed (--no-sound)"}
    env = setup.product.env
    identity = _model_identity(env)
    possible, notes = S.policy_possible(setup.policy, setup.product)
    res = S.sound_bounds(
        setup.product,
        possible,
        max_cells=S.DEFAULT_CELLS if cells is None else int(cells),
        seconds=S.DEFAULT_SECONDS if seconds is None else float(seconds),
        gap=S.DEFAULT_GAP if gap is None else float(gap),
        notes=notes,
        act=setup.policy.act,
    )
    model = {
        **identity,
        "notes": list(res.notes),
        "rounds": [dict(r) for r in res.rounds],
        "converged": res.converged,
        **res.extra,
    }
    return {
        "sound_lower": res.lower,
        "sound_upper": res.upper,
        "sound_reason": res.reason,
        "sound_cells": int(res.cells),
        "sound_seconds": round(float(res.seconds), 3),
        "sound_model": model,
        "sound_gap_cells": res.gap_cells,
    }


def _reading(
    constancy: Any, rounds: np.ndarray, confidence: float, method: str, horizon: int
) -> dict[str, Any]:
    """The certificate's reading fields: the accepting-rounds reading where the H-bounded
    figure is constant by construction (:mod:`ltlsynth.check.readings`), else empty."""
    none: dict[str, Any] = {
        "reading": None,
        "reading_note": None,
        "reading_satisfied": None,
        "reading_lower": None,
        "reading_upper": None,
    }
    n = int(rounds.size)
    if not constancy.constant or n == 0:
        return none
    ok = np.asarray(rounds, dtype=np.int64) >= READING_ROUNDS
    if method in B.FIXED_METHODS:
        iv = B.interval(int(ok.sum()), n, confidence, method)
    else:  # the runs were counted by a sequential rule: a bound valid at any stopping time
        iv = B.interval_from_outcomes(ok, confidence, "cs")
    return {
        "reading": reading_name(READING_ROUNDS),
        "reading_note": reading_note(horizon, READING_ROUNDS),
        "reading_satisfied": int(ok.sum()),
        "reading_lower": float(iv.lower),
        "reading_upper": float(iv.upper),
    }


def _infinite(
    verdicts: np.ndarray, sat: int, viol: int, confidence: float, method: str
) -> tuple[float, float]:
    """Sound bounds on P(φ) from the three-valued verdicts, by the check's own method."""

    if method in B.FIXED_METHODS:
        lo, hi = interval_infinite(sat, viol, int(verdicts.size), confidence, method)
    else:
        lo, hi = interval_infinite_outcomes(verdicts, confidence, "cs")
    return float(lo), float(hi)


def _trajectories(
    kept: Traces | None, bounded: np.ndarray, verdicts: np.ndarray, n: int
) -> tuple[Trajectory, ...]:
    if kept is None:
        return ()
    out: list[Trajectory] = []
    for i in range(min(kept.states.shape[0], n)):
        pts = kept.states[i]
        if pts.shape[0] > MAX_POINTS:
            idx = np.unique(np.linspace(0, pts.shape[0] - 1, MAX_POINTS).round().astype(int))
            pts = pts[idx]
        out.append(
            Trajectory(
                run=int(kept.index[i]),
                points=tuple(tuple(round(float(c), 4) for c in p) for p in pts),
                bounded=bool(bounded[i]),
                verdict=int(verdicts[i]),
                first_hit=int(kept.first_hit[i]),
            )
        )
    return tuple(out)


def _history(history: list[dict[str, Any]]) -> list[dict[str, Any]]:
    keep = ("cycle", "samples", "value_s0", "success_rate", "seconds")
    out = []
    for h in history[:10_000]:
        row = {}
        for key in keep:
            v = h.get(key)
            if isinstance(v, bool) or not isinstance(v, int | float):
                continue
            if isinstance(v, float) and not math.isfinite(v):
                continue
            row[key] = v
        out.append(row)
    return out


def _abstraction(setup: CheckSetup, cell: float, samples: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(np.random.SeedSequence([seed, ABSTRACTION_STREAM]))
    res = check_abstraction(
        setup.product,
        setup.policy.act,
        cell=cell,
        samples=samples,
        seed=rng,
        storm=True,
        formula=setup.formula,
    )
    to_dict = getattr(res, "to_dict", None)
    if callable(to_dict):
        return dict(to_dict())

    if is_dataclass(res) and not isinstance(res, type):
        return asdict(res)
    raise CheckError("the abstraction result cannot be written to a certificate")


def _finite_semantics_notes(formula: Any) -> list[str]:
    """Warn where finite-trace semantics reads φ very differently from its infinite reading.

    Under LTLf a ``G`` whose body holds an eventuality (``G F a``, ``G (r -> F g)``) asks the
    eventuality to be met *at or after every position, the last one included*: ``G F a``
    holds on a prefix iff ``a`` holds at its last letter.  For recurrence properties the
    H-bounded figure is therefore about where the run is at step H, not about visits.
    """

    def has_eventuality(f: Any) -> bool:
        return any(isinstance(g, F | U | M) for g in f.subformulas())

    if any(isinstance(g, G) and has_eventuality(g.children[0]) for g in formula.subformulas()):
        return [
            "This property asks for something again and again (a G over an F or U). Under "
            "finite-trace semantics that obligation must also be met at the last step: G F a "
            "holds on the prefix only if a holds at step H. The H-bounded figure therefore "
            "says where runs are at the horizon, not how often they visit; read the "
            "infinite-trace bounds and the first-hit times for the recurrence itself."
        ]
    return []


def not_established(c: Certificate, notes: list[str] | None = None) -> list[str]:
    """What the certificate does *not* establish, in plain sentences for the report.

    ``notes`` are the verdict checker's sentences on what finite runs of φ can show
    (:meth:`VerdictChecker.notes`).
    """
    out = [
        f"The headline figure is about the first {c.horizon} steps of a run only (φ read on "
        f"the {c.horizon}-step prefix with finite-trace semantics); it says nothing about "
        f"step {c.horizon + 1} onwards.",
    ]
    out.extend(notes or [])
    if c.no_good_prefix:
        out.append(
            f"So the infinite-trace lower bound {c.infinite_lower:.4f} is as low as it is by "
            "construction, and the bounded figure "
            f"{c.estimate:.4f} must not be read as the probability of the infinite-trace "
            "property."
        )
    if c.undetermined:
        out.append(
            f"{c.undetermined} of {c.runs} runs are undetermined for the infinite-trace "
            "property (neither a good nor a bad prefix within the horizon); they are counted "
            "as failures in its lower bound and as successes in its upper bound."
        )
    if c.method == "bayes":
        out.append(
            "The Jeffreys interval is a Bayesian credible interval (posterior probability), "
            "not a frequentist confidence interval."
        )
    if c.method == "wilson":
        out.append(
            "Wilson's interval has close to, but not guaranteed, nominal coverage for every p."
        )
    if c.stopped == "max_runs":
        out.append("The sequential method hit its budget of runs before it could stop.")
    if c.abstraction is not None:
        out.append(
            "The abstraction figures are exact for the finite grid abstraction built by "
            "sampling the simulator; they are not guarantees for the continuous system."
        )
    out.append(
        "The value calibration compares discounted rewards of the accepting frontier, not "
        "probabilities of φ; a good calibration says the nets learned the values, not that "
        "the policy is optimal."
    )
    out.append(
        f"Runs start from the start distribution of {c.env!r} and are simulated by this "
        "program's model of it; nothing is established for other start states or for a real "
        "system the simulator stands for."
    )
    return out
