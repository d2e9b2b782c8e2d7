"""A grid of syntheses (and checks) run on an executor, resumable from its output folder.

The grid is specs × seeds × algorithms × the product of ``--set`` values.  A job's
*inputs* (the spec's name and SHA-256, the seed, the algorithm, the settings, whether and
how to check) name it: its key is a hash of their canonical JSON, so the same grid point
always has the same key, whichever order or machine runs it.  Each finished job is
written as ``DIR/jobs/KEY.json`` (atomically, after its policy ``DIR/policies/KEY.
policy.pt``); the JSON file is the job's completion mark, so a run that is killed and
started again re-runs only the jobs without one.  A job that raises leaves
``DIR/jobs/KEY.error.json`` (its inputs and message) and the others go on; the next run
tries it again.

A job is :func:`sweep_job` in every mode: it trains on one thread (so that no float of the
policy depends on the mode, see :mod:`ltlsynth.check.batches`) and returns the policy's
plain dict, which the driver writes, so a cluster's workers need the specs (and their
maps) at the same paths but no shared output folder.
"""

from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import importlib
import io
import itertools
import json
import math
import os
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from ltlsynth import pipeline
from ltlsynth._io import atomic_target, write_atomic
from ltlsynth.check.batches import _one_thread
from ltlsynth.errors import LtlsynthError
from ltlsynth.policyfile import write_torch_atomic
from ltlsynth.scale.executor import Executor, Job, Outcome
from ltlsynth.spec import find_spec_file
from ltlsynth.synth.policy import plain

__all__ = [
    "ALGORITHMS",
    "TIMING_KEYS",
    "Grid",
    "SweepError",
    "SweepReport",
    "figures",
    "load_records",
    "parse_seeds",
    "parse_settings",
    "run_sweep",
    "sweep_job",
    "write_tables",
]

#: The algorithms a sweep accepts by name; which of them the installed pipeline can run is
#: decided per job (:func:`available_algorithms`).
ALGORITHMS = ("lcnfq", "vq", "fvi")
#: Fields of a record that measure time or place, not the result (left out by :func:`figures`).
TIMING_KEYS = frozenset({"seconds", "finished", "pid", "attempts", "created"})
#: Most jobs in one grid (a typo in --seeds should not start a million syntheses).
MAX_JOBS = 100_000
#: Version of the job record format.
RECORD_VERSION = 1


class SweepError(LtlsynthError):
    """A bad sweep (grid, settings, output folder) or an algorithm the pipeline lacks."""


#: The largest seed (the specs' bound: torch and numpy take seeds below 2^63).
MAX_SEED = 2**63 - 1
_DIGITS = re.compile(r"[0-9]{1,19}")


def _seed(part: str, text: str) -> int:
    part = part.strip()
    if not _DIGITS.fullmatch(part):  # ASCII digits only: '١٢' is not 12
        raise SweepError(
            f"--seeds {text!r}: expected A..B, A or A,B,C of integers in 0..{MAX_SEED} "
            f"written in ASCII digits, not {part[:40]!r}"
        )
    value = int(part)
    if value > MAX_SEED:
        raise SweepError(f"--seeds {text!r}: {part} is larger than {MAX_SEED}")
    return value


def parse_seeds(text: str) -> tuple[int, ...]:
    """``A..B`` (inclusive), ``A`` or ``A,B,C`` as seeds (each in ``0..2^63-1``).

    The number of seeds is checked before any list is built: at most :data:`MAX_JOBS`.
    """
    out: list[int] = []
    if len(text) > 100_000:
        raise SweepError("--seeds: the list is longer than 100000 characters")
    for part in text.split(","):
        if ".." in part:
            lo_s, hi_s = part.split("..", 1)
            lo, hi = _seed(lo_s, text), _seed(hi_s, text)
            if hi < lo:
                raise SweepError(f"--seeds {text!r}: {hi} is below {lo}")
            if hi - lo + 1 + len(out) > MAX_JOBS:
                raise SweepError(f"--seeds {text!r}: more than {MAX_JOBS} seeds")
            out.extend(range(lo, hi + 1))
        else:
            out.append(_seed(part, text))
        if len(out) > MAX_JOBS:
            raise SweepError(f"--seeds {text!r}: more than {MAX_JOBS} seeds")
    return tuple(dict.fromkeys(out))


#: Integer settings beyond this magnitude are refused (no learner setting needs more).
MAX_SETTING_INT = 10**9


def _value(text: str) -> Any:
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "none":
        return None
    if re.fullmatch(r"[+-]?[0-9]+", t):
        v = int(t)
        if abs(v) > MAX_SETTING_INT:
            raise SweepError(f"--set value {t!r}: an integer of at most {MAX_SETTING_INT}")
        return v
    if re.fullmatch(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?", t):
        f = float(t)
        if not math.isfinite(f):
            raise SweepError(f"--set value {t!r}: not a finite number")
        return f
    if low in ("nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"):
        raise SweepError(f"--set value {t!r}: not a finite number")
    if not t.isascii() or not t.isprintable() or len(t) > 200:
        raise SweepError(f"--set value {t!r}: a setting is a number, true/false, none or a name")
    return t


def _check_setting(key: str, value: Any) -> None:
    """Refuse a value that every learner configuration with the field ``key`` rejects."""
    reasons: list[str] = []
    for mod, cls in (
        ("ltlsynth.synth.lcnfq", "LcnfqConfig"),
        ("ltlsynth.synth.baselines.vq", "VqConfig"),
        ("ltlsynth.synth.baselines.fvi", "FviConfig"),
    ):
        try:
            c = getattr(importlib.import_module(mod), cls)
        except (ImportError, AttributeError):
            continue
        if not (is_dataclass(c) and isinstance(c, type)) or key not in {f.name for f in fields(c)}:
            continue
        try:
            c(**{key: value})
        except Exception as exc:  # each config says why in its own words
            reasons.append(" ".join(str(exc).split())[:200] or type(exc).__name__)
        else:
            return
    if reasons:
        raise SweepError(f"--set {key}={value!r}: {reasons[0]}")


def _setting_names() -> set[str]:
    """The fields of every learner configuration this installation has."""
    names: set[str] = set()
    for mod, cls in (
        ("ltlsynth.synth.lcnfq", "LcnfqConfig"),
        ("ltlsynth.synth.baselines.vq", "VqConfig"),
        ("ltlsynth.synth.baselines.fvi", "FviConfig"),
    ):
        try:
            c = getattr(importlib.import_module(mod), cls)
        except (ImportError, AttributeError):
            continue
        if is_dataclass(c):
            names |= {f.name for f in fields(c)}
    return names


def parse_settings(items: Sequence[str]) -> dict[str, tuple[Any, ...]]:
    """``key=v1,v2`` items as ``{key: (v1, v2)}`` (ints, floats, true/false, none, text).

    The keys are fields of :class:`ltlsynth.synth.lcnfq.LcnfqConfig` or of a baseline's
    config where the installed pipeline has them (checked here, before any job runs; a
    field the job's algorithm lacks fails that job); a key given twice is an error.
    """
    for item in items:  # the values first: their checks need no learner (nor torch)
        if "=" not in item:
            raise SweepError(f"--set {item!r}: expected key=v1,v2,...")
        for v in item.partition("=")[2].split(","):
            if v.strip():
                _value(v)
    known = _setting_names()
    out: dict[str, tuple[Any, ...]] = {}
    for item in items:
        key, _, vals = item.partition("=")
        key = key.strip()
        if key == "seed":
            raise SweepError("--set seed=...: give seeds with --seeds")
        if key not in known:
            raise SweepError(
                f"--set {key}: not a setting of the learners (they have {', '.join(sorted(known))})"
            )
        if key in out:
            raise SweepError(f"--set {key} is given twice")
        values = tuple(_value(v) for v in vals.split(",") if v.strip())
        if not values:
            raise SweepError(f"--set {key}=: no values")
        if len(values) > MAX_JOBS:
            raise SweepError(f"--set {key}: more than {MAX_JOBS} values")
        for value in values:
            _check_setting(key, value)
        out[key] = tuple(dict.fromkeys(values))
    return out


@dataclass(frozen=True)
class Grid:
    """The jobs of a sweep: every spec × seed × algorithm × combination of settings."""

    specs: tuple[str, ...]
    seeds: tuple[int, ...]
    algos: tuple[str, ...] = ("lcnfq",)
    settings: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    check: bool = False
    runs: int | None = None

    def inputs(self) -> list[dict[str, Any]]:
        """The inputs of every job, in grid order (specs, algorithms, settings, seeds)."""
        specs = []
        for s in self.specs:
            p = Path(find_spec_file(s))  # a file, or the name of a bundled spec
            specs.append((str(p.resolve()), p.stem, hashlib.sha256(p.read_bytes()).hexdigest()))
        for a in self.algos:
            if a not in ALGORITHMS:
                raise SweepError(f"--algo {a!r}: expected some of {', '.join(ALGORITHMS)}")
        keys = sorted(self.settings)
        combos = list(itertools.product(*(self.settings[k] for k in keys)))
        n = len(specs) * len(self.algos) * len(combos) * len(self.seeds)
        if n == 0:
            raise SweepError("the grid is empty (no specs, seeds or algorithms)")
        if n > MAX_JOBS:
            raise SweepError(f"the grid has {n} jobs; at most {MAX_JOBS} in one sweep")
        out = []
        for (path, name, sha), algo, combo, seed in itertools.product(
            specs, self.algos, combos, self.seeds
        ):
            out.append(
                {
                    "spec": path,
                    "spec_name": name,
                    "spec_sha256": sha,
                    "algo": algo,
                    "set": dict(zip(keys, combo, strict=True)),
                    "seed": int(seed),
                    "check": bool(self.check),
                    "runs": self.runs if self.check else None,
                }
            )
        return out


def job_key(inputs: Mapping[str, Any]) -> str:
    """The job's name: SHA-256 (first 20 hex digits) of its inputs, the spec's path left out."""
    named = {k: v for k, v in inputs.items() if k != "spec"}
    text = json.dumps(named, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def sweep_job(inputs: Mapping[str, Any]) -> dict[str, Any]:
    """Train (and check) one grid point; the job function of every mode (module docstring)."""

    algo = str(inputs["algo"])
    if algo not in pipeline.ALGORITHMS:
        raise SweepError(
            f"unknown algorithm {algo!r} (expected one of {', '.join(pipeline.ALGORITHMS)})"
        )
    overrides = {**dict(inputs["set"]), "algo": algo}
    with _one_thread():
        ev = pipeline.train_and_evaluate(
            inputs["spec"],
            seed=int(inputs["seed"]),
            check=bool(inputs.get("check")),
            check_runs=inputs.get("runs"),
            check_seed=int(inputs["seed"]),
            **overrides,
        )
    out = ev.outcome
    check = None if ev.certificate is None else ev.certificate.summary()
    return {
        "summary": out.summary,
        "check": check,
        "policy": out.policy.to_dict(),
        "pid": os.getpid(),
    }


def _plain(x: Any) -> Any:
    return plain(x)


@dataclass
class SweepReport:
    """What a sweep did: jobs in the grid, found finished, run now, failed (with inputs)."""

    total: int = 0
    cached: int = 0
    ran: int = 0
    failed: list[dict[str, Any]] = field(default_factory=list)
    records: list[dict[str, Any]] = field(default_factory=list)


def _jobs_dir(out: Path) -> Path:
    return out / "jobs"


def load_records(out: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """The finished jobs' records in ``out/jobs``, by key (unreadable files are skipped)."""
    d = _jobs_dir(Path(out))
    recs: dict[str, dict[str, Any]] = {}
    if not d.is_dir():
        return recs
    for p in sorted(d.glob("*.json")):
        if p.name.endswith(".error.json"):
            continue
        try:
            rec = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and rec.get("key") == p.stem and rec.get("status") == "ok":
            recs[p.stem] = rec
    return recs


def _write_result(out: Path, key: str, inputs: Mapping[str, Any], o: Outcome) -> dict[str, Any]:
    value = o.value
    pol_rel = f"policies/{key}.policy.pt"
    write_torch_atomic(value["policy"], out / pol_rel)
    rec = {
        "version": RECORD_VERSION,
        "key": key,
        "status": "ok",
        "inputs": dict(inputs),
        "summary": _plain(value["summary"]),
        "check": _plain(value["check"]),
        "policy": pol_rel,
        "seconds": round(o.seconds, 3),
        "attempts": o.attempts,
        "pid": value.get("pid"),
        "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    write_atomic(_jobs_dir(out) / f"{key}.json", json.dumps(rec, indent=1, sort_keys=True) + "\n")
    (_jobs_dir(out) / f"{key}.error.json").unlink(missing_ok=True)
    return rec


def run_sweep(
    grid: Grid,
    out: str | os.PathLike[str],
    executor: Executor,
    *,
    progress: Callable[[int, int | None, Outcome], None] | None = None,
    job_fn: Callable[[Mapping[str, Any]], dict[str, Any]] = sweep_job,
) -> SweepReport:
    """Run the grid's unfinished jobs on ``executor``; write each result as it arrives.

    ``job_fn`` is :func:`sweep_job` unless a test wraps it (a worker that dies, a pid).
    """
    outdir = Path(out)
    if outdir.exists() and not outdir.is_dir():
        raise SweepError(f"{outdir}: exists and is not a folder")
    all_inputs = grid.inputs()
    keys = [job_key(i) for i in all_inputs]
    _jobs_dir(outdir).mkdir(parents=True, exist_ok=True)
    done = load_records(outdir)
    rep = SweepReport(total=len(keys))
    todo = [(k, i) for k, i in zip(keys, all_inputs, strict=True) if k not in done]
    rep.cached = rep.total - len(todo)
    by_key = dict(todo)
    jobs = [Job(job_fn, (i,), key=k, inputs=_shown(i)) for k, i in todo]
    for o in executor.run(jobs, progress=progress):
        key = o.job.key
        inputs = by_key[key]
        if o.error is None:
            done[key] = _write_result(outdir, key, inputs, o)
            rep.ran += 1
            continue
        fail = {
            "key": key,
            "status": "error",
            "inputs": inputs,
            "error": o.error.one_line(),
            "traceback": o.error.traceback,
        }
        write_atomic(_jobs_dir(outdir) / f"{key}.error.json", json.dumps(fail, indent=1) + "\n")
        rep.failed.append(fail)
    failed = {f["key"]: f for f in rep.failed}
    rep.records = [done.get(k) or failed[k] for k in keys if k in done or k in failed]
    return rep


def _shown(inputs: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "spec": inputs["spec_name"],
        "algo": inputs["algo"],
        "seed": inputs["seed"],
        **inputs["set"],
    }


def figures(record: Mapping[str, Any]) -> dict[str, Any]:
    """A record without its timing and placement fields (what must agree across modes)."""

    def strip(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k not in TIMING_KEYS}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x

    return dict(strip(dict(record)))


#: Table columns from a record's summary / check, after the grid's own columns.
SUMMARY_COLUMNS = ("cycles", "samples", "env_steps", "success_rate", "value_s0")
CHECK_COLUMNS = ("estimate", "lower", "upper", "judgement")


def table_rows(records: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """The sweep's table: one row per job (grid order), header first."""
    set_keys = sorted({k for r in records for k in r["inputs"]["set"]})
    checked = any(r["inputs"].get("check") for r in records)
    head = ["spec", "algo", *(f"set.{k}" for k in set_keys), "seed", "status", *SUMMARY_COLUMNS]
    if checked:
        head += [f"check_{c}" for c in CHECK_COLUMNS]
    head += ["seconds"]
    rows = []
    for r in records:
        i = r["inputs"]
        row: list[Any] = [i["spec_name"], i["algo"], *(i["set"].get(k) for k in set_keys)]
        row += [i["seed"], r["status"]]
        s = r.get("summary") or {}
        row += [s.get(c) for c in SUMMARY_COLUMNS]
        if checked:
            c = r.get("check") or {}
            row += [c.get(k) for k in CHECK_COLUMNS]
        row.append(r.get("seconds") if r["status"] == "ok" else r.get("error"))
        rows.append(row)
    return head, rows


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).replace("|", "\\|").replace("\n", " ")


def markdown_table(records: Sequence[Mapping[str, Any]]) -> str:
    """The table as GitHub Markdown."""
    head, rows = table_rows(records)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_tables(records: Sequence[Mapping[str, Any]], out: str | os.PathLike[str]) -> list[Path]:
    """Write ``table.md``, ``table.csv``, ``table.json`` and ``sweep.png`` into ``out``."""
    outdir = Path(out)
    head, rows = table_rows(records)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    w.writerows([["" if v is None else v for v in row] for row in rows])
    paths = [outdir / "table.md", outdir / "table.csv", outdir / "table.json"]
    write_atomic(paths[0], markdown_table(records))
    write_atomic(paths[1], buf.getvalue())
    as_json = [dict(zip(head, row, strict=True)) for row in rows]
    write_atomic(paths[2], json.dumps(as_json, indent=1) + "\n")
    png = outdir / "sweep.png"
    if _plot(records, png):
        paths.append(png)
    return paths


def _plot(records: Sequence[Mapping[str, Any]], path: Path) -> bool:
    """Per (spec, algorithm, settings): the figure of each seed as a dot, their mean as a bar.

    The figure is the check's estimate with its interval when the sweep checked, else the
    learner's greedy success rate.
    """
    ok = [r for r in records if r["status"] == "ok"]
    if not ok:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    checked = all(r.get("check") for r in ok)
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in ok:
        i = r["inputs"]
        label = " ".join([i["spec_name"], i["algo"], *(f"{k}={v}" for k, v in i["set"].items())])
        groups.setdefault(label, []).append(r)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(groups) + 2), 3.6))
    for x, rs in enumerate(groups.values()):
        if checked:
            ys = [float(r["check"]["estimate"]) for r in rs]
            lo = [float(r["check"]["lower"]) for r in rs]
            hi = [float(r["check"]["upper"]) for r in rs]
            xs = [x + 0.25 * (j / max(1, len(rs) - 1) - 0.5) for j in range(len(rs))]
            ax.errorbar(
                xs,
                ys,
                yerr=[
                    [y - a for y, a in zip(ys, lo, strict=True)],
                    [b - y for y, b in zip(ys, hi, strict=True)],
                ],
                fmt="o",
                ms=3,
                lw=0.8,
                color="C0",
            )
        else:
            ys = [float(r["summary"].get("success_rate") or 0.0) for r in rs]
            xs = [x + 0.25 * (j / max(1, len(rs) - 1) - 0.5) for j in range(len(rs))]
            ax.plot(xs, ys, "o", ms=3, color="C0")
        ax.hlines(sum(ys) / len(ys), x - 0.3, x + 0.3, color="C1", lw=2)
    ax.set_xticks(range(len(groups)), list(groups), rotation=20, ha="right", fontsize=8)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("check estimate (per seed)" if checked else "greedy success rate (per seed)")
    ax.set_title("sweep: one dot per seed, bar = mean", fontsize=9)
    fig.tight_layout()
    with atomic_target(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return True


def iter_records(out: str | os.PathLike[str], grid: Grid) -> Iterator[dict[str, Any]]:
    """The finished records of ``grid``'s jobs in ``out``, in grid order."""
    recs = load_records(out)
    for i in grid.inputs():
        k = job_key(i)
        if k in recs:
            yield recs[k]
