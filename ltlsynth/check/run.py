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
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlsynth.check.certificate import (
    BoundRow,
    Certificate,
    Trajectory,
    judge,
)
from ltlsynth.check.traces import CHECK_STREAM, CHUNK, Traces
from ltlsynth.errors import CheckError, PolicyError, SpecError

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
#: Bins of the first-hit-time histogram.
HIST_BINS = 30
#: The abstraction's sampling stream (ASCII "abstr"), disjoint from the runs' stream.
ABSTRACTION_STREAM = int.from_bytes(b"abstr", "big")

Progress = Callable[[int, int | None], None]


class CheckSetup:
    """What a check needs from a policy: the spec, the product, the formula's APs."""

    def __init__(self, policy: Policy, spec: Spec, product: Product) -> None:
        self.policy = policy
        self.spec = spec
        self.product = product
        self.formula = spec.formula
        self.aps: tuple[str, ...] = tuple(sorted(spec.formula.aps()))
        binding = spec.binding_map()
        try:
            self.label_columns = product.env.label_index([binding[a] for a in self.aps])
        except KeyError as exc:
            raise SpecError(f"atomic proposition {exc} is bound to no label") from None


def policy_setup(policy: Policy, *, trust_env: bool = False) -> CheckSetup:
    """Rebuild the spec and the product a policy was trained on, from the policy file alone.

    The policy file is data from a stranger: its spec's environment reference is resolved
    only when it names a registered environment or a map file; a ``package.module:factory``
    reference would import code, so the registry refuses it unless its module is trusted
    (``--trust-env-module``, :func:`ltlsynth.envs.registry.trust_env_module`, or here
    ``trust_env``, which trusts the module the policy names).
    """
    from ltlsynth.product import Product, RewardConfig
    from ltlsynth.spec import parse_spec

    if not policy.spec_text.strip():
        raise PolicyError("the policy file holds no spec text, so the check cannot rebuild it")
    source = policy.spec_path or "<spec of the policy>"
    base = Path(policy.spec_path).resolve().parent if policy.spec_path else Path.cwd()
    spec = parse_spec(policy.spec_text, source=source, base_dir=str(base), resolve=False)
    ref = spec.env_ref
    if trust_env and ":" in ref and not ref.endswith(".toml"):
        from ltlsynth.envs.registry import trust_env_module

        trust_env_module(ref.partition(":")[0].strip())
    env = spec.load_env()
    if int(env.num_actions) != policy.num_env_actions:
        raise PolicyError(
            f"the policy has {policy.num_env_actions} environment actions but {ref!r} has "
            f"{env.num_actions}"
        )
    if int(env.state_dim) != policy.nets.state_dim:
        raise PolicyError(
            f"the policy's nets read {policy.nets.state_dim}-dimensional states but {ref!r} "
            f"has {env.state_dim}-dimensional ones"
        )
    product = Product(
        env,
        policy.automaton,
        dict(policy.binding),
        RewardConfig(random=spec.options.random_reward),
    )
    if product.num_actions != policy.num_actions:
        raise PolicyError("the policy's actions do not match its automaton's jumps")
    policy.bind(product)
    return CheckSetup(policy, spec, product)


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _versions() -> dict[str, str]:
    import scipy

    import ltlsynth

    out = {
        "ltlsynth": str(ltlsynth.__version__),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": platform.python_version(),
    }
    try:
        import torch

        out["torch"] = str(torch.__version__)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass
    return out


class _Record:
    """The per-run outcomes of the batches drawn so far, in run order.

    The runs come from :func:`ltlsynth.check.batches.batch_results`, batch by batch in
    index order, whichever executor computed them; ``draw(k)`` hands out the next ``k``.
    """

    def __init__(
        self, setup: CheckSetup, batches: Iterator[BatchResult], progress: Progress | None
    ):
        from ltlsynth.check.verdicts import VerdictChecker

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
            parts.append(b.bounded[lo:hi])
            self._pos, need = hi, need - (hi - lo)
        self.drawn += k
        if self.progress is not None:
            self.progress(self.drawn, self.total)
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def cat(self, name: str, n: int) -> np.ndarray:
        parts = getattr(self, name)
        return np.concatenate(parts)[:n] if parts else np.zeros(0)


def _join_kept(a: Traces, b: Traces) -> Traces:
    from ltlsynth.check.traces import concat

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
    path and SHA-256 (a path given as ``policy`` is hashed as it is read).  ``sound`` (on by
    default) adds the sound bound on P(φ) of :mod:`ltlsynth.check.sound` where the
    environment has a sound interval kernel, refined within ``sound_cells`` explored cells and
    ``sound_seconds`` or until the bounds are ``sound_gap`` apart.
    """
    from ltlsynth.automata.automaton import Automaton
    from ltlsynth.check import bounds as B
    from ltlsynth.ltl.printer import to_spot, to_unicode
    from ltlsynth.policyfile import load_policy
    from ltlsynth.synth.policy import Policy as _Policy
    from ltlsynth.synth.policy import automaton_to_plain

    started = time.perf_counter()
    policy_path, policy_sha = "", ""
    if not isinstance(policy, _Policy):
        p = Path(policy)
        pol = load_policy(p)
        policy_path, policy_sha = str(policy), _sha256_file(p)
    else:
        pol = policy
        if source is not None:
            policy_path, policy_sha = str(source), _sha256_file(Path(source))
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

    from ltlsynth.check.batches import batch_results
    from ltlsynth.scale.executor import InProcess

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

    rows = _bound_table(bounded, confidence, threshold, indifference, res)
    sat = int((verdicts == 1).sum())
    viol = int((verdicts == -1).sum())
    und = n - sat - viol
    inf_lo, inf_hi = _infinite(verdicts, sat, viol, confidence, method)
    no_good = rec.checker.can_be_satisfied_finitely is False

    if method == "sprt":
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

    from ltlsynth.check.value import calibrate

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
        spec_path=pol.spec_path,
        policy_path=policy_path,
        policy_sha256=policy_sha,
        versions=_versions(),
        created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        seconds=round(time.perf_counter() - started, 3),
        not_established=(),
        **sound_fields,
    )
    from dataclasses import replace

    from ltlsynth.check.certificate import choose_headline

    cert = replace(cert, **choose_headline(cert))
    notes = rec.checker.notes() + _finite_semantics_notes(setup.formula)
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
    from ltlsynth.check.sound import certify as S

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


def _infinite(
    verdicts: np.ndarray, sat: int, viol: int, confidence: float, method: str
) -> tuple[float, float]:
    """Sound bounds on P(φ) from the three-valued verdicts, by the check's own method."""
    from ltlsynth.check.bounds import FIXED_METHODS
    from ltlsynth.check.verdicts import interval_infinite, interval_infinite_outcomes

    if method in FIXED_METHODS:
        lo, hi = interval_infinite(sat, viol, int(verdicts.size), confidence, method)
    else:
        lo, hi = interval_infinite_outcomes(verdicts, confidence, "cs")
    return float(lo), float(hi)


def _bound_table(
    bounded: np.ndarray, confidence: float, threshold: float | None, indifference: float, res: Any
) -> tuple[BoundRow, ...]:
    """Every method's figures on the same runs, in the order they were drawn."""
    from ltlsynth.check import bounds as B

    n = int(bounded.size)
    k = int(bounded.sum())
    data_stopped = res.stopped in ("width", "decision")
    rows: list[BoundRow] = []
    for m in B.FIXED_METHODS:
        iv = B.interval(k, n, confidence, m)
        note = B.DESCRIPTIONS[m]
        if data_stopped:
            note = "not valid here: the number of runs was chosen by a sequential rule. " + note
        rows.append(BoundRow(m, B.NAMES[m], iv.lower, iv.upper, n, note))
    cs = B.interval_from_outcomes(bounded, confidence, "cs")
    rows.append(BoundRow("cs", B.NAMES["cs"], cs.lower, cs.upper, n, B.DESCRIPTIONS["cs"]))
    if threshold is not None and 0.0 < threshold < 1.0:
        try:
            test = B.SPRT(threshold, indifference, 1 - confidence, 1 - confidence)
            test.update_outcomes(bounded)
            decision = test.decision or "no decision"
            at = f" after {test.runs} runs" if test.decision else f" in {n} runs"
            note = f"decision on p ≥ {threshold:g} ± {indifference:g}: {decision}{at}"
        except Exception as exc:  # an SPRT that cannot be set up is a note, not a failure
            note = f"not run: {exc}"
    else:
        note = "needs a threshold θ (the SPRT tests p ≥ θ)"
    rows.append(BoundRow("sprt", B.NAMES["sprt"], cs.lower, cs.upper, n, note))
    return tuple(rows)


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
    from ltlsynth.check.abstraction import check_abstraction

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
    from dataclasses import asdict, is_dataclass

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
    from ltlsynth.ltl.formula import F, G, M, U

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
