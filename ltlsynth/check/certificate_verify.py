"""Verify a certificate on read: its content digest, and every figure recomputed from its counts.

A certificate file is data from a stranger (docs/checking.md, "Trusting a certificate").
Two layers stand between a hand-edited file and a report that shows a false PASS:

1. **Digest.**  :func:`seal` stores ``content_sha256``: the SHA-256 of the canonical JSON
   (:func:`canonical_bytes`: keys sorted, no whitespace, UTF-8, NaN refused) of every other
   field of the file, so every field, also those added by later versions, is covered
   without being listed here.  :func:`verify_digest` recomputes it on read.  It proves
   *integrity* — the file is what some ltlsynth wrote — not *authorship*: whoever edits the
   file can recompute the digest, which is why layer 2 exists.
2. **Recomputation.**  :func:`recompute` derives every figure the report shows from the
   certificate's own counts and its stated method, confidence and threshold: the estimate,
   the method's bounds, the bounds table (every row: bounds, runs and note), the
   infinite-trace bounds, the judgement, the SPRT's decision, the verdict sentence and the
   rule.  The order-dependent figures (the confidence sequence, the SPRT) are replayed from
   the run-by-run outcomes the certificate carries in ``replay`` (one bit per run and
   event, base64) with the sequential rule's own parameters; the counts themselves are
   recounted from those bits.  :func:`verify_figures` refuses the file when a stated figure
   differs from its recomputation by more than :data:`TOLERANCE`, and the figures shown are
   then the recomputed ones.  ``spec_sha256`` must be the SHA-256 of ``spec_text``, and the
   formula, its APs and the environment reference must be those of ``spec_text``.

What cannot be recomputed from the certificate alone — the value calibration (it needs the
runs' returns), the abstraction and sound-bound figures (they need the environment), the
provenance — is protected by the digest only.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import replace
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlsynth.check import bounds as B
from ltlsynth.check import certificate as _certificate
from ltlsynth.check.certificate import BoundRow, judge
from ltlsynth.check.verdicts import interval_infinite, interval_infinite_outcomes
from ltlsynth.errors import CheckError, LtlsynthError
from ltlsynth.ltl.printer import to_spot, to_unicode
from ltlsynth.spec import parse_spec

if TYPE_CHECKING:
    from ltlsynth.check.certificate import Certificate

__all__ = [
    "DIGEST_KEY",
    "REPLAY_MAX_RUNS",
    "TOLERANCE",
    "canonical_bytes",
    "content_digest",
    "make_replay",
    "recompute",
    "seal",
    "verify_digest",
    "verify_figures",
]

#: The field holding the digest of the rest of the file.
DIGEST_KEY = "content_sha256"
#: Largest absolute difference accepted between a stated and a recomputed figure.  The
#: recomputation runs the same code on the same numbers, so on one installation the two are
#: equal; the tolerance absorbs last-bit differences of other scipy or numpy builds and is
#: far below the report's four decimals.
TOLERANCE = 1e-9
#: Checks of at most this many runs carry their run-by-run outcomes (``replay``); above it
#: (fixed-size methods only) the order-dependent rows (confidence sequence, SPRT) and the
#: proxy count are protected by the digest only.
REPLAY_MAX_RUNS = 4_000_000
_REPLAY_BITS = ("bounded", "satisfied", "violated", "proxy")


# ---------------------------------------------------------------------- the digest
def canonical_bytes(d: Mapping[str, Any]) -> bytes:
    """The canonical JSON of ``d`` without its digest field (the bytes that are hashed)."""
    body = {k: v for k, v in d.items() if k != DIGEST_KEY}
    try:
        text = json.dumps(
            body, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
        )
    except (TypeError, ValueError, RecursionError) as exc:
        raise CheckError(f"the certificate cannot be serialised canonically ({exc})") from None
    return text.encode("utf-8", "surrogatepass")


def content_digest(d: Mapping[str, Any]) -> str:
    """The SHA-256 (hex) of :func:`canonical_bytes`."""
    return hashlib.sha256(canonical_bytes(d)).hexdigest()


def seal(d: dict[str, Any]) -> dict[str, Any]:
    """Return ``d`` with its digest field set (``d`` must already be plain, finite JSON)."""
    out = {k: v for k, v in d.items() if k != DIGEST_KEY}
    out[DIGEST_KEY] = content_digest(out)
    return out


def verify_digest(d: Mapping[str, Any], source: str) -> None:
    """Refuse ``d`` (CheckError) unless its digest field matches its content."""
    stated = d.get(DIGEST_KEY)
    if not isinstance(stated, str):
        raise CheckError(
            f"{source}: the certificate carries no {DIGEST_KEY} (written by an older ltlsynth, "
            "or edited); check the policy again"
        )
    if content_digest(d) != stated:
        raise CheckError(
            f"{source}: the certificate's content does not match its SHA-256 digest (it was "
            "damaged or edited after it was written)"
        )


# ---------------------------------------------------------------------- replay data
def _bits(x: np.ndarray) -> str:
    return base64.b64encode(np.packbits(np.asarray(x, dtype=bool)).tobytes()).decode("ascii")


def _unbits(text: Any, n: int, what: str, source: str) -> np.ndarray:
    if not isinstance(text, str):
        raise _bad(source, f"replay.{what} must be base64 text")
    try:
        raw = base64.b64decode(text.encode("ascii"), validate=True)
    except (binascii.Error, UnicodeEncodeError, ValueError):
        raise _bad(source, f"replay.{what} is not base64") from None
    if len(raw) != (n + 7) // 8:
        raise _bad(source, f"replay.{what} does not hold one bit for each of the {n} runs")
    bits = np.unpackbits(np.frombuffer(raw, dtype=np.uint8))
    if bits[n:].any():
        raise _bad(source, f"replay.{what} has bits set past the last run")
    return bits[:n].astype(bool)


def make_replay(
    bounded: np.ndarray,
    verdicts: np.ndarray,
    proxy: np.ndarray,
    *,
    runs_asked: int | None,
    batch: int,
    max_runs: int,
    indifference: float,
) -> dict[str, Any] | None:
    """The run-by-run outcomes and the sequential rule's parameters, for :func:`recompute`.

    None past :data:`REPLAY_MAX_RUNS` runs.
    """
    n = int(np.asarray(bounded).size)
    if n > REPLAY_MAX_RUNS:
        return None
    v = np.asarray(verdicts)
    return {
        "encoding": "base64 of numpy.packbits, one bit per run in run order",
        "bounded": _bits(bounded),
        "satisfied": _bits(v == 1),
        "violated": _bits(v == -1),
        "proxy": _bits(proxy),
        "runs_asked": None if runs_asked is None else int(runs_asked),
        "batch": int(batch),
        "max_runs": int(max_runs),
        "indifference": float(indifference),
    }


# ---------------------------------------------------------------------- recomputation
def _bad(source: str, what: str) -> CheckError:
    return CheckError(f"{source}: certificate refused: {what}")


def _int(x: Any, lo: int, hi: int) -> bool:
    return not isinstance(x, bool) and isinstance(x, int) and lo <= x <= hi


def recompute(cert: Certificate, source: str = "<certificate>") -> dict[str, Any]:
    """Every figure the report shows, recomputed from ``cert``'s counts and stated method.

    Returns the recomputed fields by name (``bounds`` as a tuple of rows, plus
    ``sentence`` and ``rule``).  CheckError when the counts themselves contradict each
    other or the replay data.
    """

    n, conf, method = cert.runs, cert.confidence, cert.method
    if n < 1:
        raise _bad(source, "a certificate needs at least one run")
    if n > 10**9:
        raise _bad(source, "more than 10^9 runs")
    out: dict[str, Any] = {"method_name": B.NAMES[method]}
    replay = cert.replay
    seq: dict[str, np.ndarray] = {}
    if replay is not None:
        if not isinstance(replay, Mapping):
            raise _bad(source, "replay must be an object")
        for key in _REPLAY_BITS:
            seq[key] = _unbits(replay.get(key), n, key, source)
        if (seq["satisfied"] & seq["violated"]).any():
            raise _bad(source, "a run is both satisfied and violated in the replay data")
        for key, field_ in (
            ("bounded", "bounded_satisfied"),
            ("satisfied", "satisfied"),
            ("violated", "violated"),
            ("proxy", "proxy_successes"),
        ):
            if int(seq[key].sum()) != getattr(cert, field_):
                raise _bad(source, f"{field_} is not the count of the runs' outcomes")
        if not (
            (replay.get("runs_asked") is None or _int(replay.get("runs_asked"), 1, 10**9))
            and _int(replay.get("batch"), 1, 10**6)
            and _int(replay.get("max_runs"), 1, 10**9)
            and isinstance(replay.get("indifference"), int | float)
            and not isinstance(replay.get("indifference"), bool)
            and 0.0 < float(replay["indifference"]) < 0.5
        ):
            raise _bad(source, "replay's parameters of the sequential rule are malformed")
    elif n <= REPLAY_MAX_RUNS:
        raise _bad(
            source,
            f"a check of {n} runs must carry its run-by-run outcomes (replay), "
            "so that its figures can be recomputed",
        )
    elif method not in B.FIXED_METHODS:
        raise _bad(source, f"a {method!r} check of {n} runs is beyond the sequential budget")
    k = cert.bounded_satisfied
    if k > n or cert.satisfied + cert.violated + cert.undetermined != n:
        raise _bad(source, "the counts do not add up to the runs")
    if cert.proxy_successes > n:
        raise _bad(source, "more proxy successes than runs")
    out["estimate"] = k / n

    # the method's own interval, the stopping rule and (SPRT) the decision
    stopped, decision = "runs", None
    if method in B.FIXED_METHODS:
        if cert.epsilon is not None and n != B.hoeffding_runs(cert.epsilon, conf):
            raise _bad(source, f"±{cert.epsilon:g} asks for another number of runs than {n}")
        iv = B.interval(k, n, conf, method)
        lower, upper = iv.lower, iv.upper
    else:
        assert replay is not None
        if method == "sprt" and cert.epsilon is not None:
            raise _bad(source, "an SPRT check states an epsilon it does not use")
        bounded = seq["bounded"]
        pos = [0]

        def draw(m: int) -> np.ndarray:
            got = bounded[pos[0] : pos[0] + m]
            pos[0] += m
            if got.size < m:  # past the last run: the rule stopped within this batch
                got = np.concatenate([got, np.zeros(m - got.size, dtype=bool)])
            return got

        try:
            res = B.sequential(
                draw,
                method=method,
                confidence=conf,
                epsilon=cert.epsilon,
                runs=replay["runs_asked"],
                threshold=cert.threshold,
                indifference=float(replay["indifference"]),
                batch=int(replay["batch"]),
                max_runs=int(replay["max_runs"]),
            )
        except CheckError as exc:
            raise _bad(source, f"its sequential rule cannot be replayed ({exc.message})") from None
        if res.runs != n:
            raise _bad(source, f"its sequential rule stops after {res.runs} runs, not {n}")
        lower, upper = res.interval.lower, res.interval.upper
        stopped, decision = res.stopped, res.decision
    out.update(lower=float(lower), upper=float(upper), stopped=stopped, sprt_decision=decision)
    if method == "sprt":
        out["judgement"] = (
            None
            if cert.threshold is None
            else {"accept": "PASS", "reject": "FAIL"}.get(decision or "", "INCONCLUSIVE")
        )
    else:
        out["judgement"] = judge(float(lower), float(upper), cert.threshold)

    # the infinite-trace property
    if method in B.FIXED_METHODS:
        il, iu = interval_infinite(cert.satisfied, cert.violated, n, conf, method)
    else:
        verdicts = seq["satisfied"].astype(np.int8) - seq["violated"].astype(np.int8)
        il, iu = interval_infinite_outcomes(verdicts, conf, "cs")
    out.update(infinite_lower=float(il), infinite_upper=float(iu))
    if cert.no_good_prefix and cert.satisfied:
        raise _bad(source, "satisfied runs although no finite run can show φ satisfied")

    # the bounds table
    if "bounded" in seq:
        rows = _bound_table(
            seq["bounded"],
            conf,
            cert.threshold,
            float(replay["indifference"]) if replay else 0.01,
            SimpleNamespace(
                stopped=stopped, interval=SimpleNamespace(lower=out["lower"], upper=out["upper"])
            ),
            method,
        )
    else:  # no replay: the fixed rows from the counts, the others as stated (digest only)
        rows = tuple(
            BoundRow(m, B.NAMES[m], *_fixed(k, n, conf, m), n, _fixed_note(m, stopped))
            for m in B.FIXED_METHODS
        ) + tuple(r for r in cert.bounds if r.method not in B.FIXED_METHODS)
    out["bounds"] = rows
    # the histogram's bins are a function of the horizon
    edges = np.unique(np.linspace(1, cert.horizon + 1, HIST_BINS + 1).round().astype(np.int64))
    out["first_hit_bins"] = tuple(int(e) for e in edges)
    if cert.first_hit_counts and len(cert.first_hit_counts) + 1 != len(edges):
        raise _bad(source, "the first-hit histogram does not have the horizon's bins")
    if sum(cert.first_hit_counts) + cert.never_hit > n:
        raise _bad(source, "the first-hit histogram counts more runs than were run")
    for t in cert.trajectories:
        if t.run >= n:
            raise _bad(source, f"sample trajectory of run {t.run}, but only {n} runs were made")
        if seq:
            v = 1 if seq["satisfied"][t.run] else (-1 if seq["violated"][t.run] else 0)
            if t.bounded != bool(seq["bounded"][t.run]) or t.verdict != v:
                raise _bad(source, f"the verdicts of sample run {t.run} are not its outcomes")
    return out


def _fixed(k: int, n: int, conf: float, m: str) -> tuple[float, float]:

    iv = B.interval(k, n, conf, m)
    return iv.lower, iv.upper


def _fixed_note(m: str, stopped: str) -> str:

    note = B.DESCRIPTIONS[m]
    if stopped in ("width", "decision"):
        note = "not valid here: the number of runs was chosen by a sequential rule. " + note
    return note


def _close(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return False
        return math.isclose(float(a), float(b), rel_tol=0.0, abs_tol=TOLERANCE)
    return bool(a == b)


def _spec_figures(cert: Certificate, source: str) -> None:
    """``spec_sha256`` hashes ``spec_text``; the formula, APs and env are the spec's."""
    got = hashlib.sha256(cert.spec_text.encode("utf-8", "surrogatepass")).hexdigest()
    if got != cert.spec_sha256:
        raise _bad(source, "spec_sha256 is not the SHA-256 of spec_text")
    if not cert.spec_text.strip():
        return

    try:
        spec = parse_spec(cert.spec_text, source="<spec of the certificate>", resolve=False)
    except LtlsynthError as exc:
        raise _bad(source, f"its spec_text does not parse ({exc.one_line()})") from None
    stated = (cert.formula, cert.formula_unicode, tuple(cert.aps), cert.env)
    spec_aps = tuple(sorted(spec.formula.aps()))
    if stated != (to_spot(spec.formula), to_unicode(spec.formula), spec_aps, spec.env_ref):
        raise _bad(source, "the formula, APs or environment are not those of spec_text")


def verify_figures(cert: Certificate, data: Mapping[str, Any], source: str) -> Certificate:
    """Refuse ``cert`` unless every stated figure equals its recomputation; return it.

    ``data`` is the file's plain JSON (for the stated ``sentence`` and ``rule``).  The
    certificate returned carries the recomputed figures, so a report shows exactly them.
    """
    _spec_figures(cert, source)
    fresh = recompute(cert, source)
    for name in (
        "method_name",
        "estimate",
        "lower",
        "upper",
        "stopped",
        "sprt_decision",
        "judgement",
        "infinite_lower",
        "infinite_upper",
        "first_hit_bins",
    ):
        if not _close(getattr(cert, name), fresh[name]):
            raise _bad(
                source,
                f"its {name} {getattr(cert, name)!r} is not the {fresh[name]!r} recomputed "
                "from its counts and method",
            )
    rows = fresh["bounds"]
    if len(rows) != len(cert.bounds):
        raise _bad(source, "its table of bounds does not have the recomputed rows")
    for stated, want in zip(cert.bounds, rows, strict=True):
        same = (
            stated.method == want.method
            and stated.name == want.name
            and stated.runs == want.runs
            and stated.note == want.note
            and _close(stated.lower, want.lower)
            and _close(stated.upper, want.upper)
        )
        if not same:
            raise _bad(source, f"its table row {stated.method!r} is not the recomputed one")
    shown = replace(
        cert,
        **{k: fresh[k] for k in ("estimate", "lower", "upper", "infinite_lower", "infinite_upper")},
        bounds=tuple(rows),
    )
    for key in ("sentence", "rule"):
        if data.get(key) != getattr(shown, key):
            raise _bad(source, f"its {key} is not the one its figures give")
    return shown


#: Bins of the first-hit-time histogram.
HIST_BINS = 30


def _bound_table(
    bounded: np.ndarray,
    confidence: float,
    threshold: float | None,
    indifference: float,
    res: Any,
    method: str = "cp",
) -> tuple[BoundRow, ...]:
    """Every method's figures on the same runs, in the order they were drawn.

    The confidence-sequence row is the headline's own interval when the check ran the
    confidence sequence (``method`` "cs", tuned to its ε), else the plug-in sequence on the
    same runs, and its note says which.  The SPRT gives a decision, not an interval: its
    row (only with a threshold) spans the indifference region ``[θ − δ, θ + δ]``, where the
    test promises nothing, and its note states the decision.
    """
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
    if method == "cs":
        cs, how = res.interval, "the sequence the check stopped on (tuned to its ε). "
    else:
        cs = B.interval_from_outcomes(bounded, confidence, "cs")
        how = "the plug-in sequence on these runs. "
    rows.append(BoundRow("cs", B.NAMES["cs"], cs.lower, cs.upper, n, how + B.DESCRIPTIONS["cs"]))
    if threshold is not None and 0.0 < threshold < 1.0:
        try:
            test = B.SPRT(threshold, indifference, 1 - confidence, 1 - confidence)
            test.update_outcomes(bounded)
            decision = test.decision or "no decision"
            at = f" after {test.runs} runs" if test.decision else f" in {n} runs"
            note = (
                f"a decision, not an interval: on p ≥ {threshold:g}, {decision}{at}; the "
                f"figures are the indifference region θ ± δ = [{test.p1:g}, {test.p0:g}], "
                "where the test promises nothing"
            )
            rows.append(BoundRow("sprt", B.NAMES["sprt"], test.p1, test.p0, n, note))
        except CheckError:  # an SPRT that cannot be set up (θ ± δ covers [0, 1]): no row
            pass
    return tuple(rows)


# The certificate module seals and verifies through these (it sits below this module).
_certificate.HOOKS.update(seal=seal, verify_digest=verify_digest, verify_figures=verify_figures)
