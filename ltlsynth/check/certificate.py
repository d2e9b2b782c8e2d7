"""The Certificate: every number of a statistical check, as a frozen value and a JSON file.

A certificate states exactly what was checked (DESIGN.md, "Honesty of a certificate"):

1. the **H-bounded property** (the headline): ``bounded_satisfied`` of ``runs`` runs satisfy φ
   on their ``H``-step prefix under finite-trace semantics; ``estimate``, ``lower`` and
   ``upper`` are the chosen method's figures on that probability, and ``bounds`` lists every
   method's on the same runs;
2. the **infinite-trace property**, three-valued: ``satisfied`` runs have a good prefix,
   ``violated`` runs a bad one, ``undetermined`` neither; ``infinite_lower``/``upper`` bound
   its probability soundly (undetermined counted as failures / as successes);
3. the **judgement** against a threshold θ: PASS when ``lower ≥ θ``, FAIL when ``upper < θ``,
   INCONCLUSIVE otherwise (for the SPRT: its decision);
4. the **value calibration**, the **abstraction** figures (of a finite abstraction, not
   guarantees for the continuous system) and the pictures' data.

:meth:`Certificate.from_json` treats the file as data from a stranger: it checks the schema
version, the type of every field and a bound on every size (:data:`LIMITS`), and refuses
anything else with :class:`~ltlsynth.errors.CheckError`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from ltlsynth._io import write_atomic
from ltlsynth.check.bounds import METHODS
from ltlsynth.check.readings import reading_name, reading_note
from ltlsynth.errors import CheckError

__all__ = [
    "JUDGEMENTS",
    "LIMITS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "BoundRow",
    "Certificate",
    "Trajectory",
    "choose_headline",
    "headline_sentence",
    "judge",
    "judgement_rule",
    "reading_leads",
    "reading_sentence",
    "verdict_sentence",
]

SCHEMA = "ltlsynth-certificate"
SCHEMA_VERSION = 2
#: The versions :meth:`Certificate.from_dict` reads (version 1 lacks the fields added
#: later — the sound figures, the headline, the reading: they read as their defaults).
READ_VERSIONS = (1, 2)
JUDGEMENTS = ("PASS", "FAIL", "INCONCLUSIVE")

#: Bounds on what a certificate file may hold (bytes, items, points).
LIMITS: dict[str, int] = {
    "file_bytes": 64 << 20,
    "text": 1 << 20,  # one string (the spec text, the automaton)
    "list": 10_000,  # items of a list (histogram bins, history, rows)
    "trajectories": 200,
    "points": 20_000,  # points of one trajectory
    "all_points": 100_000,  # points of all trajectories together (the map picture)
    # counted in the text before it is parsed, so that parsing stays within seconds
    "commas": 2_000_000,  # values in all lists and objects
    "containers": 500_000,  # lists and objects
    "depth": 12,  # nesting of free-form dicts (versions, abstraction)
}


@dataclass(frozen=True)
class BoundRow:
    """One method's figures on the same runs: ``[lower, upper]`` and a note."""

    method: str
    name: str
    lower: float
    upper: float
    runs: int
    note: str = ""


@dataclass(frozen=True)
class Trajectory:
    """One sample run for the map picture: its states and verdicts.

    ``bounded``: φ holds on the H-step prefix; ``verdict``: -1 violated, 0 undetermined,
    1 satisfied (the infinite-trace property).
    """

    run: int
    points: tuple[tuple[float, ...], ...]
    bounded: bool
    verdict: int
    first_hit: int


@dataclass(frozen=True)
class Certificate:
    """Every number of one check (module docstring); :meth:`to_json` / :meth:`from_json`."""

    # what was checked
    formula: str
    formula_unicode: str
    aps: tuple[str, ...]
    env: str
    # the H-bounded property (the headline)
    runs: int
    horizon: int
    bounded_satisfied: int
    estimate: float
    lower: float
    upper: float
    confidence: float
    method: str
    method_name: str
    bounds: tuple[BoundRow, ...]
    stopped: str
    epsilon: float | None
    # the infinite-trace property, three-valued
    satisfied: int
    violated: int
    undetermined: int
    infinite_lower: float
    infinite_upper: float
    no_good_prefix: bool
    # the judgement
    threshold: float | None
    judgement: str | None
    sprt_decision: str | None
    # the learner's proxy on the same runs (hit the frontier within H and alive at H)
    proxy_successes: int
    # pictures and figures
    first_hit_bins: tuple[int, ...]
    first_hit_counts: tuple[int, ...]
    never_hit: int
    trajectories: tuple[Trajectory, ...]
    value: Mapping[str, Any] | None
    abstraction: Mapping[str, Any] | None
    history: tuple[Mapping[str, Any], ...]
    automaton: Mapping[str, Any] | None
    # provenance
    seed: int
    seed_stream: str
    chunk: int
    spec_text: str
    spec_sha256: str
    spec_path: str
    policy_path: str
    policy_sha256: str
    versions: Mapping[str, str]
    created: str
    seconds: float
    schema_version: int = SCHEMA_VERSION
    not_established: tuple[str, ...] = field(default=())
    #: The run-by-run outcomes and the sequential rule's parameters, from which a reader
    #: recomputes every figure (:mod:`ltlsynth.check.certificate_verify`); None past
    #: ``REPLAY_MAX_RUNS`` runs.
    replay: Mapping[str, Any] | None = None
    #: The map simulated, when the environment is a ``.toml`` map: ``{"text", "sha256"}``
    #: (the policy's own copy); the report draws it, and never opens a path.
    env_map: Mapping[str, Any] | None = None
    # a reading for formulas whose H-bounded figure is constant (ltlsynth.check.readings)
    bounded_constant: bool = False
    reading: str | None = None
    reading_note: str | None = None
    reading_satisfied: int | None = None
    reading_lower: float | None = None
    reading_upper: float | None = None
    # the sound bound on P(φ) itself (check/sound): None with the reason where there is none
    sound_lower: float | None = None
    sound_upper: float | None = None
    sound_reason: str | None = None
    sound_cells: int = 0
    sound_seconds: float = 0.0
    sound_model: Mapping[str, Any] | None = None
    sound_gap_cells: tuple[tuple[float, ...], ...] = ()
    # the figure that leads the report (choose_headline)
    headline: str = "bounded"
    headline_lower: float = 0.0
    headline_upper: float = 1.0

    # ------------------------------------------------------------------ derived text
    @property
    def sentence(self) -> str:
        """The verdict sentence (:func:`verdict_sentence`)."""
        return verdict_sentence(self)

    @property
    def rule(self) -> str:
        """The judgement rule in words."""
        return judgement_rule(self.threshold, self.method)

    def summary(self) -> dict[str, Any]:
        """The headline fields, for ``--json`` users who want a flat object."""
        keys = (
            "runs",
            "horizon",
            "bounded_satisfied",
            "estimate",
            "lower",
            "upper",
            "confidence",
            "method",
            "satisfied",
            "violated",
            "undetermined",
            "infinite_lower",
            "infinite_upper",
            "threshold",
            "judgement",
            "sound_lower",
            "sound_upper",
            "sound_reason",
            "headline",
            "headline_lower",
            "headline_upper",
            "bounded_constant",
            "reading",
            "reading_satisfied",
            "reading_lower",
            "reading_upper",
        )
        return {k: getattr(self, k) for k in keys}

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data, headline fields first; ``sentence`` and ``rule`` included."""
        out: dict[str, Any] = {"schema": SCHEMA}
        for f in fields(self):
            out[f.name] = _plain(getattr(self, f.name))
        out["sentence"] = self.sentence
        out["rule"] = self.rule
        return _hook("seal")(_finite(out))

    def to_json(self, indent: int | None = 1) -> str:
        """The certificate as JSON text (NaN and infinities are written as null)."""
        return json.dumps(_finite(self.to_dict()), indent=indent, ensure_ascii=False) + "\n"

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`to_json` to ``path`` atomically."""
        write_atomic(path, self.to_json())

    @classmethod
    def from_json(cls, text: str | bytes, source: str = "<certificate>") -> Certificate:
        """Read a certificate written by :meth:`to_json`; refuse anything else (CheckError)."""
        if isinstance(text, bytes):
            if len(text) > LIMITS["file_bytes"]:
                raise CheckError(f"{source}: certificate larger than {LIMITS['file_bytes']} bytes")
            try:
                text = text.decode("utf-8")
            except UnicodeDecodeError:
                raise CheckError(f"{source}: not a certificate (not UTF-8 text)") from None
        if len(text) > LIMITS["file_bytes"]:
            raise CheckError(f"{source}: certificate larger than {LIMITS['file_bytes']} bytes")
        for what, count in (
            ("commas", text.count(",")),
            ("containers", text.count("[") + text.count("{")),
        ):
            if count > LIMITS[what]:
                raise CheckError(
                    f"{source}: certificate refused unread: more than {LIMITS[what]} "
                    f"{'values' if what == 'commas' else 'lists and objects'} in the file"
                )
        try:
            data = json.loads(text, parse_constant=_no_constant)
        except (json.JSONDecodeError, RecursionError, ValueError) as exc:
            raise CheckError(f"{source}: not a certificate (not JSON: {exc})") from None
        return cls.from_dict(data, source)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Certificate:
        """Read a certificate file."""
        p = Path(path)
        try:
            size = p.stat().st_size
            if size > LIMITS["file_bytes"]:
                raise CheckError(f"{p}: certificate larger than {LIMITS['file_bytes']} bytes")
            data = p.read_bytes()
        except OSError as exc:
            raise CheckError(f"{p}: cannot read the certificate ({exc.strerror})") from None
        return cls.from_json(data, str(p))

    @classmethod
    def from_dict(cls, d: Any, source: str = "<certificate>") -> Certificate:
        """Validate plain data and build the certificate (see :data:`LIMITS`)."""
        v = _Validator(source)
        if not isinstance(d, dict):
            raise CheckError(f"{source}: not a certificate (a JSON {type(d).__name__})")
        if d.get("schema") != SCHEMA:
            raise CheckError(f"{source}: not an ltlsynth certificate (schema {d.get('schema')!r})")
        ver = d.get("schema_version")
        if ver not in READ_VERSIONS or isinstance(ver, bool):
            raise CheckError(
                f"{source}: certificate schema version {ver!r} is not supported (this ltlsynth "
                f"reads versions {', '.join(map(str, READ_VERSIONS))})"
            )
        trajs = d.get("trajectories")
        if isinstance(trajs, list) and len(trajs) <= LIMITS["trajectories"]:
            total = sum(
                len(t["points"])
                for t in trajs
                if isinstance(t, dict) and isinstance(t.get("points"), list)
            )
            if total > LIMITS["all_points"]:
                raise v.fail(
                    f"its trajectories hold {total} points, more than {LIMITS['all_points']}"
                )
        kw: dict[str, Any] = {}
        for name, kind in _SCHEMA.items():
            if name not in d:
                raise CheckError(f"{source}: malformed certificate (no {name!r})")
            kw[name] = v.check(name, d[name], kind)
        for name, (kind, default) in _OPTIONAL.items():
            kw[name] = v.check(name, d[name], kind) if name in d else default
        kw["bounds"] = tuple(v.bound_row(i, r) for i, r in enumerate(v.items("bounds", d)))
        kw["trajectories"] = tuple(
            v.trajectory(i, t)
            for i, t in enumerate(v.items("trajectories", d, LIMITS["trajectories"]))
        )
        if "sound_gap_cells" in d:
            kw["sound_gap_cells"] = v.boxes("sound_gap_cells", d["sound_gap_cells"])
        kw["schema_version"] = SCHEMA_VERSION
        kw["replay"] = v.check("replay", d.get("replay"), "opt_dict")
        kw["env_map"] = v.check("env_map", d.get("env_map"), "opt_dict")
        cert = cls(**kw)
        _hook("verify_digest")(d, source)
        v.consistent(cert)

        shown = _hook("verify_figures")(cert, d, source)
        # the headline is derived from the (verified) figures, never trusted from the file
        return replace(shown, **choose_headline(shown))


#: The digest and the recomputation of the figures, installed by
#: :mod:`ltlsynth.check.certificate_verify` (which reads this module's types, so this module
#: cannot import it; importing :mod:`ltlsynth.check` installs it).
HOOKS: dict[str, Any] = {}


def _hook(name: str) -> Any:
    try:
        return HOOKS[name]
    except KeyError:  # pragma: no cover - ltlsynth/check/__init__.py imports the verifier
        raise CheckError("the certificate verifier is not installed") from None


# ---------------------------------------------------------------------- the headline
def choose_headline(cert: Any) -> dict[str, Any]:
    """Name the figure that leads the report: ``{headline, headline_lower, headline_upper}``.

    ``"sound"`` when the certificate has a sound bound on P(φ) that says something (a lower
    bound above 0 or an upper bound below 1: ``[0, 1]`` is true of every policy and must not
    lead); else ``"reading"`` when the H-bounded figure is constant by construction
    (``bounded_constant``) and a reading exists; else ``"bounded"``, the H-bounded figure.
    """
    lo, hi = getattr(cert, "sound_lower", None), getattr(cert, "sound_upper", None)
    if lo is not None and (lo > 0.0 or (hi is not None and hi < 1.0)):
        return {
            "headline": "sound",
            "headline_lower": float(lo),
            "headline_upper": float(hi if hi is not None else 1.0),
        }
    if reading_leads(cert):
        r_hi = cert.reading_upper
        return {
            "headline": "reading",
            "headline_lower": float(cert.reading_lower),
            "headline_upper": float(r_hi if r_hi is not None else 1.0),
        }
    return {
        "headline": "bounded",
        "headline_lower": float(cert.lower),
        "headline_upper": float(cert.upper),
    }


def reading_leads(cert: Any) -> bool:
    """Whether the statistical figure is the reading: the H-bounded figure is constant by
    construction (``bounded_constant``) and a reading was computed.  The verdict sentence
    (:func:`verdict_sentence`, which the verifier recomputes) and :func:`choose_headline`
    both ask this, so the sentence and the headline never disagree."""
    return bool(
        getattr(cert, "bounded_constant", False)
        and getattr(cert, "reading", None)
        and getattr(cert, "reading_lower", None) is not None
    )


def _model_name(c: Any) -> str:
    m = c.sound_model or {}
    name = str(m.get("path") or m.get("name") or c.env or "the environment")
    return name.rsplit("/", 1)[-1]


def headline_sentence(c: Any) -> str:
    """The sentence for the sound figure, e.g. 'P(φ) ≥ 0.93 for every start state in the start
    region — sound for the model in mars-melas.toml (4210 cells, 12.3 s)'; where there is no
    sound figure, the reason.  Plain text: the renderers escape it."""
    if c.sound_lower is None:
        why = c.sound_reason or "not computed (a certificate from before the sound check)"
        return f"No sound bound on P(φ): {why}."
    size = f"{c.sound_cells} cells, {c.sound_seconds:.1f} s"
    where = f"sound for the model in {_model_name(c)} ({size})"
    lo, hi = c.sound_lower, c.sound_upper
    if lo > 0.0:
        text = f"P(φ) ≥ {math.floor(lo * 1e4) / 1e4:.4f} for every start state in the start region"
        if hi is not None and hi < 1.0:
            text += f", and ≤ {math.ceil(hi * 1e4) / 1e4:.4f}"
        return f"{text} — {where}"
    if hi is not None and hi < 1.0:
        up = math.ceil(hi * 1e4) / 1e4
        return f"P(φ) ≤ {up:.4f} from every start state in the start region — {where}"
    return f"P(φ) is only bounded by [0, 1] on this abstraction — {where}"


# ---------------------------------------------------------------------- the judgement
def judge(lower: float, upper: float, threshold: float | None) -> str | None:
    """PASS when ``lower ≥ θ``, FAIL when ``upper < θ``, else INCONCLUSIVE; None without θ."""
    if threshold is None:
        return None
    if lower >= threshold:
        return "PASS"
    if upper < threshold:
        return "FAIL"
    return "INCONCLUSIVE"


def judgement_rule(threshold: float | None, method: str) -> str:
    """The rule the judgement follows, in words."""
    if threshold is None:
        return "No threshold θ was set, so there is no judgement: the figures stand alone."
    rule = (
        f"θ = {threshold:g}: PASS when the lower bound is ≥ θ, FAIL when the upper bound is "
        f"< θ, INCONCLUSIVE otherwise (more runs, or a θ farther from the estimate, decide)."
    )
    if method == "sprt":
        rule = (
            f"θ = {threshold:g}, by Wald's SPRT: the judgement is the test's decision "
            "(accept: PASS, reject: FAIL, none within the budget: INCONCLUSIVE). Its error "
            "probabilities are bounded only outside the indifference region θ ± δ (the SPRT "
            "row of the table): for a probability inside it either decision may come out. "
            "The interval shown is the confidence sequence run alongside."
        )
    return rule


def reading_sentence(c: Certificate) -> str:
    """E.g. 'P(accepting-rounds>=2 within 400 steps) ≥ 0.99 with confidence 0.99 — ...'."""
    lo = 0.0 if c.reading_lower is None else c.reading_lower
    hi = 1.0 if c.reading_upper is None else c.reading_upper
    fixed = c.method in ("cp", "wilson", "hoeffding", "bayes")
    how = f"{c.method_name if fixed else 'betting confidence sequence'}, {c.runs} runs"
    what = f"P({c.reading} within {c.horizon} steps)"
    conf = f"{c.confidence:g}"
    if c.judgement == "FAIL" or (c.judgement is None and lo == 0.0 and hi < 1.0):
        return f"{what} ≤ {hi:.4f} with confidence {conf} — {how}"
    if c.judgement == "INCONCLUSIVE":
        return f"{what} ∈ [{lo:.4f}, {hi:.4f}] with confidence {conf} — {how}"
    return f"{what} ≥ {lo:.4f} with confidence {conf} — {how}"


def verdict_sentence(c: Certificate) -> str:
    """E.g. 'P(φ within 300 steps) ≥ 0.97 with confidence 0.99 — Clopper–Pearson, 5000 runs'.

    The bound stated is the one the judgement rests on: the lower bound for PASS (and
    without a threshold), the upper bound for FAIL (and without a threshold when the lower
    bound is 0, where "≥ 0" would say nothing), both for INCONCLUSIVE.
    """
    if reading_leads(c):  # the H-bounded figure is constant: the reading is the sentence
        return reading_sentence(c)
    how = f"{c.method_name}, {c.runs} runs"
    conf = f"{c.confidence:g}"
    if c.method == "bayes":
        return (
            f"P(φ within {c.horizon} steps) ∈ [{c.lower:.4f}, {c.upper:.4f}] with posterior "
            f"probability {conf} — {how}"
        )
    what = f"P(φ within {c.horizon} steps)"
    sprt = next((r for r in c.bounds if r.method == "sprt"), None)
    if c.method == "sprt" and sprt is not None and c.threshold is not None:
        region = f"indifference region [{sprt.lower:g}, {sprt.upper:g}]"
        err = f"error probability ≤ {1 - c.confidence:g} outside the {region}"
        if c.judgement == "PASS":
            return f"{what} ≥ {c.threshold:g}: Wald's SPRT accepts ({err}) — {how}"
        if c.judgement == "FAIL":
            return f"{what} < {c.threshold:g}: Wald's SPRT rejects ({err}) — {how}"
        return f"{what} vs {c.threshold:g}: Wald's SPRT reached no decision ({region}) — {how}"
    if c.judgement == "FAIL" or (c.judgement is None and c.lower == 0.0 and c.upper < 1.0):
        return f"{what} ≤ {c.upper:.4f} with confidence {conf} — {how}"
    if c.judgement == "INCONCLUSIVE":
        return f"{what} ∈ [{c.lower:.4f}, {c.upper:.4f}] with confidence {conf} — {how}"
    return f"{what} ≥ {c.lower:.4f} with confidence {conf} — {how}"


# ---------------------------------------------------------------------- plain data
def _plain(x: Any) -> Any:
    if isinstance(x, BoundRow | Trajectory):
        return {f.name: _plain(getattr(x, f.name)) for f in fields(x)}
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if hasattr(x, "item") and callable(x.item):  # numpy scalars
        return x.item()
    return x


def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return x


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number a certificate may hold")


# The top-level fields and their kinds (bounds and trajectories are checked by their rows).
_SCHEMA: dict[str, str] = {
    "formula": "text",
    "formula_unicode": "text",
    "aps": "names",
    "env": "text",
    "runs": "count",
    "horizon": "count",
    "bounded_satisfied": "count",
    "estimate": "prob",
    "lower": "prob",
    "upper": "prob",
    "confidence": "open_prob",
    "method": "method",
    "method_name": "text",
    "stopped": "text",
    "epsilon": "opt_prob",
    "satisfied": "count",
    "violated": "count",
    "undetermined": "count",
    "infinite_lower": "prob",
    "infinite_upper": "prob",
    "no_good_prefix": "bool",
    "threshold": "opt_prob",
    "judgement": "opt_judgement",
    "sprt_decision": "opt_text",
    "proxy_successes": "count",
    "first_hit_bins": "counts",
    "first_hit_counts": "counts",
    "never_hit": "count",
    "value": "opt_dict",
    "abstraction": "opt_dict",
    "history": "dicts",
    "automaton": "opt_dict",
    "seed": "seed",
    "seed_stream": "text",
    "chunk": "count",
    "spec_text": "text",
    "spec_sha256": "text",
    "spec_path": "text",
    "policy_path": "text",
    "policy_sha256": "text",
    "versions": "str_dict",
    "created": "text",
    "seconds": "real",
    "not_established": "texts",
}


# Fields added in schema version 2, with the defaults an older certificate gets.
_OPTIONAL: dict[str, tuple[str, Any]] = {
    "bounded_constant": ("bool", False),
    "reading": ("opt_text", None),
    "reading_note": ("opt_text", None),
    "reading_satisfied": ("opt_count", None),
    "reading_lower": ("opt_prob", None),
    "reading_upper": ("opt_prob", None),
    "sound_lower": ("opt_prob", None),
    "sound_upper": ("opt_prob", None),
    "sound_reason": ("opt_text", None),
    "sound_cells": ("count", 0),
    "sound_seconds": ("real", 0.0),
    "sound_model": ("opt_dict", None),
}


class _Validator:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, what: str) -> CheckError:
        return CheckError(f"{self.source}: malformed certificate ({what})")

    def items(self, name: str, d: Mapping[str, Any], limit: int = LIMITS["list"]) -> list[Any]:
        if name not in d:
            raise self.fail(f"no {name!r}")
        x = d[name]
        if not isinstance(x, list):
            raise self.fail(f"{name!r} is not a list")
        if len(x) > limit:
            raise self.fail(f"{name!r} has more than {limit} items")
        return x

    def check(self, name: str, x: Any, kind: str) -> Any:
        opt = kind.startswith("opt_")
        if opt:
            if x is None:
                return None
            kind = kind[4:]
        if kind == "text":
            if not isinstance(x, str) or len(x) > LIMITS["text"]:
                raise self.fail(f"{name!r} must be text of at most {LIMITS['text']} characters")
            return x
        if kind == "bool":
            if not isinstance(x, bool):
                raise self.fail(f"{name!r} must be true or false")
            return x
        if kind == "count":
            if isinstance(x, bool) or not isinstance(x, int) or x < 0 or x > 1 << 62:
                raise self.fail(f"{name!r} must be a non-negative integer")
            return x
        if kind == "seed":
            if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < 1 << 63:
                raise self.fail(f"{name!r} must be an integer in 0..2^63-1")
            return x
        if kind == "real":
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise self.fail(f"{name!r} must be a finite number")
            return float(x)
        if kind in ("prob", "open_prob"):
            if isinstance(x, bool) or not isinstance(x, int | float) or not 0.0 <= x <= 1.0:
                raise self.fail(f"{name!r} must be a number in [0, 1]")
            if kind == "open_prob" and not 0.0 < x < 1.0:
                raise self.fail(f"{name!r} must lie strictly between 0 and 1")
            return float(x)
        if kind == "method":
            if x not in METHODS:
                raise self.fail(f"{name!r} must be one of {', '.join(METHODS)}")
            return str(x)
        if kind == "judgement":
            if x not in JUDGEMENTS:
                raise self.fail(f"{name!r} must be one of {', '.join(JUDGEMENTS)} or null")
            return str(x)
        if kind in ("names", "texts"):
            if not isinstance(x, list) or len(x) > LIMITS["list"]:
                raise self.fail(f"{name!r} must be a list of at most {LIMITS['list']} strings")
            for s in x:
                self.check(name, s, "text")
            return tuple(x)
        if kind == "counts":
            if not isinstance(x, list) or len(x) > LIMITS["list"]:
                raise self.fail(f"{name!r} must be a list of at most {LIMITS['list']} integers")
            return tuple(self.check(name, c, "count") for c in x)
        if kind == "str_dict":
            if not isinstance(x, dict) or len(x) > LIMITS["list"]:
                raise self.fail(f"{name!r} must be an object of strings")
            return {self.check(name, k, "text"): self.check(name, v, "text") for k, v in x.items()}
        if kind == "dict":
            if not isinstance(x, dict):
                raise self.fail(f"{name!r} must be an object")
            self.free(name, x, 0)
            return x
        if kind == "dicts":
            if not isinstance(x, list) or len(x) > LIMITS["list"]:
                raise self.fail(f"{name!r} must be a list of at most {LIMITS['list']} objects")
            for item in x:
                self.check(name, item, "dict")
            return tuple(x)
        raise AssertionError(kind)  # pragma: no cover

    def free(self, name: str, x: Any, depth: int) -> None:
        """Free-form JSON (versions, abstraction figures): bounded depth, sizes and types."""
        if depth > LIMITS["depth"]:
            raise self.fail(f"{name!r} is nested too deeply")
        if isinstance(x, dict):
            if len(x) > LIMITS["list"]:
                raise self.fail(f"{name!r} has too many keys")
            for k, v in x.items():
                self.check(name, k, "text")
                self.free(name, v, depth + 1)
        elif isinstance(x, list):
            if len(x) > LIMITS["points"]:
                raise self.fail(f"{name!r} has a list of more than {LIMITS['points']} items")
            for v in x:
                self.free(name, v, depth + 1)
        elif isinstance(x, str):
            self.check(name, x, "text")
        elif x is not None and not isinstance(x, bool | int | float):
            raise self.fail(f"{name!r} holds a {type(x).__name__}")

    def boxes(self, name: str, x: Any) -> tuple[tuple[float, ...], ...]:
        """A list of at most ``LIMITS['list']`` rows of 3..33 finite numbers."""
        if not isinstance(x, list) or len(x) > LIMITS["list"]:
            raise self.fail(f"{name!r} must be a list of at most {LIMITS['list']} boxes")
        out = []
        for row in x:
            if not isinstance(row, list) or not 3 <= len(row) <= 33:
                raise self.fail(f"{name!r} holds something that is not a box")
            out.append(tuple(self.check(name, c, "real") for c in row))
        return tuple(out)

    def bound_row(self, i: int, r: Any) -> BoundRow:
        where = f"bounds[{i}]"
        if not isinstance(r, dict):
            raise self.fail(f"{where} is not an object")
        try:
            row = BoundRow(
                method=self.check(where, r["method"], "method"),
                name=self.check(where, r["name"], "text"),
                lower=self.check(where, r["lower"], "prob"),
                upper=self.check(where, r["upper"], "prob"),
                runs=self.check(where, r["runs"], "count"),
                note=self.check(where, r.get("note", ""), "text"),
            )
        except KeyError as exc:
            raise self.fail(f"{where} has no {exc}") from None
        return row

    def trajectory(self, i: int, t: Any) -> Trajectory:
        where = f"trajectories[{i}]"
        if not isinstance(t, dict):
            raise self.fail(f"{where} is not an object")
        pts = t.get("points")
        if not isinstance(pts, list) or len(pts) > LIMITS["points"]:
            raise self.fail(f"{where}.points must be a list of at most {LIMITS['points']} points")
        points: list[tuple[float, ...]] = []
        for p in pts:
            if not isinstance(p, list) or not 1 <= len(p) <= 16:
                raise self.fail(f"{where}.points holds something that is not a point")
            points.append(tuple(self.check(where, c, "real") for c in p))
        verdict = t.get("verdict")
        if verdict not in (-1, 0, 1) or isinstance(verdict, bool):
            raise self.fail(f"{where}.verdict must be -1, 0 or 1")
        first = t.get("first_hit")
        if isinstance(first, bool) or not isinstance(first, int) or first < -1:
            raise self.fail(f"{where}.first_hit must be an integer >= -1")
        return Trajectory(
            run=self.check(where, t.get("run"), "count"),
            points=tuple(points),
            bounded=self.check(where, t.get("bounded"), "bool"),
            verdict=int(verdict),
            first_hit=first,
        )

    def consistent(self, c: Certificate) -> None:
        if c.bounded_satisfied > c.runs:
            raise self.fail("more runs satisfy φ than were run")
        if c.satisfied + c.violated + c.undetermined != c.runs:
            raise self.fail("the verdict counts do not add up to the runs")
        if not (c.lower <= c.upper and c.infinite_lower <= c.infinite_upper):
            raise self.fail("a lower bound exceeds its upper bound")
        if (
            c.sound_lower is not None
            and c.sound_upper is not None
            and c.sound_lower > c.sound_upper + 1e-9
        ):
            raise self.fail("the sound lower bound exceeds the sound upper bound")
        if c.reading is not None or c.reading_note is not None:
            # the reading's name and sentence reach the reports: only what ltlsynth writes
            k = (c.reading or "").partition(">=")[2]
            ok = k.isascii() and k.isdigit() and len(k) <= 6
            if not (ok and c.reading == reading_name(int(k))):
                raise self.fail(f"unknown reading {c.reading!r}")
            if c.reading_note != reading_note(c.horizon, int(k)):
                raise self.fail("the reading's note is not the one ltlsynth writes for it")
        if c.reading_satisfied is not None and c.reading_satisfied > c.runs:
            raise self.fail("more runs satisfy the reading than were run")
        rl, ru = c.reading_lower, c.reading_upper
        if (rl is None) != (ru is None) or (rl is not None and ru is not None and rl > ru):
            raise self.fail("the reading's bounds are incomplete or crossed")
        if len(c.first_hit_counts) + 1 != len(c.first_hit_bins) and c.first_hit_counts:
            raise self.fail("the first-hit histogram's bins and counts do not match")
