"""``ltlsynth bench table1``: the paper's Table 1 reproduced, over seeds, beside its figures.

Experiments 1 and 2 of Hasanbeig, Abate, Kroening, *Logically-Constrained Neural Fitted
Q-iteration* (arXiv 1809.07823, Table 1) -- ``specs/mars_exp1.ltl`` and ``mars_exp2.ltl`` --
for LCNFQ, the Voronoi quantiser with Δ = 0.4, 1.2 and 2, and fitted value iteration, each
run exactly as ``ltlsynth synth SPEC --algo A --seed S`` runs it (:mod:`ltlsynth.pipeline`).
Per seed: the sample complexity as *all* environment steps (the learner's own test runs
included) with the experience samples beside it, U(s0) of the kept policy, its success over
``--runs`` fresh test runs (their own random stream), the training time and the
iterations.  The table gives mean ± sd over the seeds and the worst seed; the Markdown and
HTML reports add the machine, the versions and the seeds, and the HTML one plots success
and samples per seed and LCNFQ's training curves.

The certified column is the lower bound of ``ltlsynth check`` (Clopper–Pearson on
P(φ within H), the spec's runs and confidence) for each trained policy.
"""

from __future__ import annotations

import datetime as _dt
import html
import io
import json
import os
import platform
import re
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import click
import numpy as np
import torch

import ltlsynth
from ltlsynth._io import check_writable, write_atomic
from ltlsynth.pipeline import train_and_evaluate
from ltlsynth.progress import ProgressBar
from ltlsynth.scale.executor import Job, ScaleError
from ltlsynth.scale.options import executor_from, executor_options

__all__ = ["PAPER", "bench", "run_job", "table1"]

#: Table 1 of the paper: (sample complexity, U(s0), success, training time s, iterations);
#: None where the paper has "-" (VQ with Δ = 2 fails).
PAPER: dict[str, dict[str, tuple[float | None, ...]]] = {
    "exp1": {
        "LCNFQ": (7168, 0.0203, 0.99, 95.64, 40),
        "VQ (Δ = 0.4)": (27886, 0.0015, 0.99, 1732.35, 2195),
        "VQ (Δ = 1.2)": (7996, 0.0104, 0.97, 273.049, 913),
        "VQ (Δ = 2)": (None, 0.0, 0.0, None, None),
        "FVI": (40000, 0.0133, 0.98, 4.12, 80),
    },
    "exp2": {
        "LCNFQ": (2680, 0.1094, 0.98, 166.13, 40),
        "VQ (Δ = 0.4)": (8040, 0.0082, 0.98, 3666.18, 3870),
        "VQ (Δ = 1.2)": (3140, 0.0562, 0.96, 931.33, 2778),
        "VQ (Δ = 2)": (None, 0.0, 0.0, None, None),
        "FVI": (25000, 0.0717, 0.97, 2.16, 80),
    },
}

#: The most seeds of one table (each seed is a job per experiment and method).
MAX_SEEDS = 10_000

#: The methods: name -> (algorithm, overrides).
METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    "LCNFQ": ("lcnfq", {}),
    "VQ (Δ = 0.4)": ("vq", {"delta": 0.4}),
    "VQ (Δ = 1.2)": ("vq", {"delta": 1.2}),
    "VQ (Δ = 2)": ("vq", {"delta": 2.0}),
    "FVI": ("fvi", {}),
}

EXPERIMENTS = {"exp1": "mars_exp1.ltl", "exp2": "mars_exp2.ltl"}


def specs_dir() -> Path:
    """The bundled ``specs/`` folder of the source tree."""
    return Path(__file__).resolve().parents[2] / "specs"


def run_job(exp: str, method: str, seed: int, runs: int) -> dict[str, Any]:
    """Train one method on one experiment with one seed; its figures (one process, 1 thread)."""
    torch.set_num_threads(1)
    algo, overrides = METHODS[method]
    spec = specs_dir() / EXPERIMENTS[exp]
    # The certified column: the lower Clopper-Pearson bound on P(φ within H) from the
    # checker (the spec's runs and confidence, the checker's own seed stream).
    ev = train_and_evaluate(
        spec, algo=algo, seed=seed, check=True, check_seed=seed, fresh_runs=runs, **overrides
    )
    out, fresh, seconds, cpu_seconds = ev.outcome, ev.fresh, ev.seconds, ev.cpu
    assert fresh is not None and ev.certificate is not None
    s = out.summary
    certified = float(ev.certificate.lower)
    curve = [
        (int(h.get("env_steps", 0)), float(h.get("success_rate", 0.0)))
        for h in out.policy.history
        if "success_rate" in h
    ]
    return {
        "exp": exp,
        "method": method,
        "seed": seed,
        "samples": int(s["samples"]),
        "env_steps": int(s["env_steps"]),
        "value_s0": float(s["value_s0"] or 0.0),
        "success": float(fresh.success_rate),
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "iterations": int(s["cycles"]),
        "stop_reason": str(s["stop_reason"]),
        "certified": certified,
        "curve": curve,
    }


def _jobs(seeds: list[int], exps: list[str], methods: list[str]) -> list[tuple[str, str, int]]:
    # the longest jobs first, so that two workers finish together
    order = ["LCNFQ", "VQ (Δ = 0.4)", "VQ (Δ = 2)", "VQ (Δ = 1.2)", "FVI"]
    return [(e, m, s) for e in exps for m in order if m in methods for s in seeds]


def _mean_sd(xs: list[float], fmt: str) -> str:
    if not xs:
        return "—"
    m = statistics.fmean(xs)
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return f"{m:{fmt}} ± {sd:{fmt}}"


def _paper_cell(v: float | None, fmt: str) -> str:
    return "—" if v is None else format(v, fmt)


def _table(rows: list[dict[str, Any]], exp: str) -> list[str]:
    head = (
        "| Algorithm | Sample complexity: env steps [experience] | U^Pol*(s0) | Success "
        "(100 fresh runs) | worst seed | Training time (s) | Iterations | Certified lower "
        "bound | Paper: samples, U(s0), success, time (s), iterations |"
    )
    out = [head, "|" + "---|" * 9]
    for method in METHODS:
        rs = [r for r in rows if r["exp"] == exp and r["method"] == method]
        if not rs:
            continue
        p = PAPER[exp][method]
        cert = [r["certified"] for r in rs if r["certified"] is not None]
        out.append(
            f"| {method} | {_mean_sd([r['env_steps'] for r in rs], '.0f')} "
            f"[{_mean_sd([r['samples'] for r in rs], '.0f')}] "
            f"| {_mean_sd([r['value_s0'] for r in rs], '.4f')} "
            f"| {_mean_sd([100 * r['success'] for r in rs], '.1f')} % "
            f"| {100 * min(r['success'] for r in rs):.0f} % (seed "
            f"{min(rs, key=lambda r: (r['success'], r['seed']))['seed']}) "
            f"| {_mean_sd([r['seconds'] for r in rs], '.2f')} "
            f"| {_mean_sd([r['iterations'] for r in rs], '.1f')} "
            f"| {_mean_sd(cert, '.3f')} "
            f"| {_paper_cell(p[0], '.0f')}, {_paper_cell(p[1], '.4f')}, "
            f"{_paper_cell(None if p[2] is None else 100 * p[2], '.0f')} %, "
            f"{_paper_cell(p[3], '.2f')}, {_paper_cell(p[4], '.0f')} |"
        )
    return out


def _quantiles(xs: list[float], fmt: str) -> str:
    """``median [q1, q3] (min–max)`` of ``xs`` (inclusive quartiles)."""
    if not xs:
        return "—"
    if len(xs) == 1:
        return format(xs[0], fmt)
    q1, q2, q3 = statistics.quantiles(xs, n=4, method="inclusive")
    return f"{q2:{fmt}} [{q1:{fmt}}, {q3:{fmt}}] ({min(xs):{fmt}}–{max(xs):{fmt}})"


def _distributions(rows: list[dict[str, Any]], exp: str) -> list[str]:
    """Time and samples over the seeds as distributions, not one figure: a run's path (and
    so its samples and time) depends on the CPU's float kernels (docs/lcnfq.md, "Time and
    samples on another machine"), so a single seed's figure does not carry."""
    out = [
        "| Algorithm | seeds | experience samples | env steps | CPU time (s) | wall time (s) |",
        "|---|---|---|---|---|---|",
    ]
    for method in METHODS:
        rs = [r for r in rows if r["exp"] == exp and r["method"] == method]
        if not rs:
            continue
        cpu = [float(r["cpu_seconds"]) for r in rs if "cpu_seconds" in r]
        out.append(
            f"| {method} | {len(rs)} | {_quantiles([r['samples'] for r in rs], '.0f')} "
            f"| {_quantiles([r['env_steps'] for r in rs], '.0f')} "
            f"| {_quantiles(cpu, '.2f')} | {_quantiles([r['seconds'] for r in rs], '.2f')} |"
        )
    return out


def _ranking(rows: list[dict[str, Any]], exp: str) -> list[str]:
    """Say plainly whether the paper's ranking holds on these runs."""

    def mean(method: str, key: str) -> float:
        xs = [r[key] for r in rows if r["exp"] == exp and r["method"] == method]
        return statistics.fmean(xs) if xs else math_nan()

    lines = []
    ran = [m for m in METHODS if any(r["exp"] == exp and r["method"] == m for r in rows)]
    others = [m for m in ran if m != "LCNFQ"]
    if "LCNFQ" not in ran or not others:
        return ["- The paper's ranking is not measured here: it needs LCNFQ and a baseline."]
    u = {m: mean(m, "value_s0") for m in ran}
    top = all(u["LCNFQ"] > u[m] for m in others)
    lines.append(
        f"- LCNFQ's U(s0) above FVI's and VQ's: **{'holds' if top else 'does not hold'}** "
        f"({', '.join(f'{m} {u[m]:.4f}' for m in ran)}). U(s0) is each method's own "
        "estimate of its value (learned, not measured: VQ's tabular max is biased upwards, "
        "FVI's averager downwards), on our reward scale (r = 1 per accepting step, the "
        "spec's discount), not the paper's."
    )
    if "VQ (Δ = 2)" in ran:
        vq2 = mean("VQ (Δ = 2)", "success")
        lines.append(
            f"- VQ with Δ = 2 failing: **{'holds' if vq2 < 0.5 else 'does not hold'}** "
            f"(mean success {100 * vq2:.0f} %)."
        )
    steps = {m: mean(m, "env_steps") for m in ran}
    fewer = all(steps["LCNFQ"] < steps[m] for m in others)
    exp_mean = {m: mean(m, "samples") for m in ran}
    exp_fewer = all(exp_mean["LCNFQ"] < exp_mean[m] for m in others)
    lines.append(
        f"- LCNFQ needing fewer samples than VQ and FVI: experience samples "
        f"**{'hold' if exp_fewer else 'do not hold'}**; all env steps (its greedy test runs "
        f"after every cycle included) **{'hold' if fewer else 'do not hold'}** "
        f"({', '.join(f'{m} {steps[m]:.0f}' for m in ran)})."
    )
    return lines


def math_nan() -> float:
    """NaN (a missing mean)."""
    return float("nan")


def _machine() -> dict[str, str]:
    try:
        load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "n/a"
    return {
        "machine": f"{platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {load} at the end)",
        "cpu": _cpu_model(),
        "versions": f"ltlsynth {ltlsynth.__version__}, torch {torch.__version__}, numpy "
        f"{np.__version__}, Python {platform.python_version()}",
    }


#: The vector extensions the report names (those the float kernels dispatch on).
VECTOR_FLAGS = (
    "sse4_2",
    "avx",
    "avx2",
    "fma",
    "avx512f",
    "avx512dq",
    "avx512bw",
    "avx512vl",
    "avx512_vnni",
    "amx_tile",
    "neon",
    "asimd",
    "sve",
)


def _cpu_model() -> str:
    """The CPU model, its vector extensions and the kernels torch dispatches to."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                key = key.strip()
                if key in ("model name", "Hardware") and model in ("", platform.machine()):
                    model = value.strip()
                elif key in ("flags", "Features"):
                    flags = set(value.split())
                    break
    except OSError:
        pass
    ext = [f for f in VECTOR_FLAGS if f in flags]
    try:
        cap = torch.backends.cpu.get_cpu_capability()
    except Exception:  # older torch
        cap = "n/a"
    return f"{model}; vector extensions: {' '.join(ext) or 'n/a'}; torch kernels: {cap}"


def markdown(rows: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """The report as Markdown."""
    out = [
        "# Table 1, reproduced (Hasanbeig, Abate, Kroening, arXiv 1809.07823)",
        "",
        "Each method runs as `ltlsynth synth SPEC --algo A --seed S` does. Sample "
        "complexity is every environment step the learner took (its greedy test runs "
        "included), the experience samples in brackets; success is over fresh test runs "
        "of the spec's horizon (reached the accepting frontier and alive at the horizon); "
        "mean ± sd over the seeds, and the worst seed.",
        "",
    ]
    titles = (("exp1", "Experiment 1 (Melas Chasma)"), ("exp2", "Experiment 2 (Coprates)"))
    for exp, title in titles:
        if not any(r["exp"] == exp for r in rows):
            continue
        out += [f"## {title}", "", *_table(rows, exp), "", *_ranking(rows, exp), ""]
        out += [
            "Time and samples over the seeds: median [quartiles] (range). On another CPU "
            "the same seed can take another path (its float kernels differ), so compare "
            "distributions, not seeds.",
            "",
            *_distributions(rows, exp),
            "",
        ]
    out += [
        f"- Seeds: {meta['seeds']}; fresh test runs per policy: {meta['runs']}.",
        f"- Machine: {meta['machine']}; workers: {meta['workers']} (one torch thread each); "
        f"wall time {meta['wall']:.0f} s.",
        f"- CPU: {meta.get('cpu', 'n/a')}.",
        f"- Versions: {meta['versions']}.",
        f"- Command: `{meta['command']}`; date {meta['date']}.",
        "- Certified lower bound: from `ltlsynth.check.check_policy`.",
        "- Training times on a shared machine are inflated by its load; the sample counts "
        "do not depend on it.",
        "",
    ]
    return "\n".join(out)


def _svg(fig: Any) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    text = buf.getvalue()
    svg = text[text.index("<svg") :]
    # Scale to the page's width instead of overflowing it (the viewBox keeps the aspect).
    return svg.replace("<svg ", "<svg style='max-width:100%;height:auto' ", 1)


def _inline(text: str) -> str:
    """Escape a Markdown line for HTML, rendering its **bold** and `code` spans."""
    out = html.escape(text)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def html_report(rows: list[dict[str, Any]], meta: dict[str, Any], md: str) -> str:
    """The report as one self-contained HTML page (tables and inline SVG plots)."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parts = [
        "<!doctype html><meta charset='utf-8'><title>Table 1, reproduced</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-"
        "collapse:collapse}td,th{border:1px solid #ccc;padding:3px 6px;font-size:90%}</style>",
    ]
    for line in md.splitlines():
        if line.startswith("# "):
            parts.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("## "):
            parts.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("|---"):
            continue
        elif line.startswith("|"):
            cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
            tag = "th" if "Algorithm" in line else "td"
            parts.append("<tr>" + "".join(f"<{tag}>{c}</{tag}>" for c in cells) + "</tr>")
        elif line.startswith("- "):
            parts.append(f"<p>{_inline(line[2:])}</p>")
        elif line:
            parts.append(f"<p>{_inline(line)}</p>")
    page = "\n".join(parts).replace("</h2>\n<tr>", "</h2>\n<table><tr>")
    page = page.replace("</p>\n<tr>", "</p>\n<table><tr>")
    page = page.replace("</tr>\n<p>", "</tr></table>\n<p>")
    page = page.replace("</tr>\n<h2>", "</tr></table>\n<h2>")
    figs = []
    for exp in EXPERIMENTS:
        if not any(r["exp"] == exp for r in rows):
            continue
        fig, axes = plt.subplots(1, 3, figsize=(15, 3.6))
        for method in METHODS:
            rs = sorted((r for r in rows if r["exp"] == exp and r["method"] == method),
                        key=lambda r: r["seed"])  # fmt: skip
            if not rs:
                continue
            seeds = [r["seed"] for r in rs]
            axes[0].plot(seeds, [100 * r["success"] for r in rs], "o-", label=method)
            axes[1].plot(seeds, [r["env_steps"] for r in rs], "o-", label=method)
        for r in (r for r in rows if r["exp"] == exp and r["method"] == "LCNFQ"):
            if r["curve"]:
                xs, ys = zip(*r["curve"], strict=True)
                axes[2].plot(xs, [100 * y for y in ys], alpha=0.5)
        axes[0].set(title=f"{exp}: success per seed", xlabel="seed", ylabel="success (%)")
        axes[1].set(title=f"{exp}: env steps per seed", xlabel="seed", ylabel="env steps")
        axes[1].set_yscale("log")
        for ax in axes[:2]:  # seeds are integers
            ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        axes[2].set(
            title=f"{exp}: LCNFQ training curves",
            xlabel="env steps (thousands)",
            ylabel="test success (%)",
        )
        axes[2].xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(5))
        axes[2].xaxis.set_major_formatter(
            matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:g}")
        )
        axes[0].legend(fontsize=7)
        fig.subplots_adjust(wspace=0.3)  # the log axis's labels otherwise touch the panel before
        figs.append(f"<h2>Plots, {exp}</h2>" + _svg(fig))
        plt.close(fig)
    return page + "\n" + "\n".join(figs) + "\n"


@click.group()
def bench() -> None:
    """Benchmarks that reproduce the paper's results."""


@bench.command()
@click.option(
    "--seeds",
    type=click.IntRange(min=1, max=MAX_SEEDS),
    default=None,
    help=f"Seeds (default 20, at most {MAX_SEEDS}).",
)
@click.option("--first-seed", type=click.IntRange(min=0, max=2**62), default=0, show_default=True)
@click.option(
    "--quick",
    is_flag=True,
    help="Two seeds of every method: a check that it all runs (several minutes on two "
    "cores; the progress bar shows the rate and the time left).",
)
@click.option("--runs", type=click.IntRange(min=1, max=10**6), default=100, show_default=True)
@executor_options
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default="reports/table1.md",
    show_default=True,
    help="Markdown report (the HTML one goes beside it, .html).",
)
@click.option(
    "--only", type=click.Choice(list(EXPERIMENTS)), default=None, help="One experiment only."
)
@click.option(
    "--methods",
    default=",".join(METHODS),
    show_default=True,
    help="Comma-separated subset of the methods.",
)
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None,
              help="Also write every per-seed row as JSON.")  # fmt: skip
def table1(
    seeds: int | None,
    first_seed: int,
    quick: bool,
    runs: int,
    workers: int | None,
    use_ray: bool,
    ray_address: str | None,
    output: str,
    only: str | None,
    methods: str,
    json_out: str | None,
) -> None:
    """Reproduce Table 1 (Experiments 1 and 2; LCNFQ, VQ with three Δ, FVI) over seeds."""
    n = seeds if seeds is not None else (2 if quick else 20)
    seed_list = list(range(first_seed, first_seed + n))
    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    unknown = [m for m in chosen if m not in METHODS]
    if unknown:
        raise click.BadParameter(f"unknown method(s) {unknown}; choose from {list(METHODS)}")
    if not chosen:
        raise click.BadParameter(f"no method given; choose from {list(METHODS)}")
    out = Path(output)  # every output is checked before the first job
    for path in (out, out.with_suffix(".html"), *([Path(json_out)] if json_out else [])):
        check_writable(path)
    jobs = _jobs(seed_list, [only] if only else list(EXPERIMENTS), chosen)
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    if workers is None and not use_ray and ray_address is None:
        workers = 2  # a process pool of two: this command's default on a 2-core machine
    work = [
        Job(run_job, (e, m, s, runs), key="table1", inputs={"exp": e, "method": m, "seed": s})
        for e, m, s in jobs
    ]
    failures: list[str] = []
    with (
        executor_from(workers, use_ray, ray_address) as executor,
        ProgressBar("table1", total=len(work), unit="jobs") as bar,
    ):
        for done in executor.run(work):
            if done.ok:
                rows.append(done.value)
            else:
                assert done.error is not None
                failures.append(f"{done.job.describe()}: {done.error.one_line()}")
            bar.advance()
    for line in failures:  # reported with their inputs; the other jobs went on
        click.echo(f"ltlsynth: error: job failed: {line}", err=True)
    if not rows:
        raise ScaleError("every Table 1 job failed (see the lines above)")
    workers = executor.workers
    meta = {
        "seeds": f"{seed_list[0]}–{seed_list[-1]} ({len(seed_list)})",
        "runs": runs,
        "workers": workers,
        "wall": time.perf_counter() - t0,
        "command": "ltlsynth bench table1 " + " ".join(sys.argv[3:] if len(sys.argv) > 3 else []),
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        **_machine(),
    }
    md = markdown(rows, meta)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, md)
    write_atomic(out.with_suffix(".html"), html_report(rows, meta, md))
    if json_out:
        write_atomic(
            Path(json_out),
            json.dumps(sorted(rows, key=lambda r: (r["exp"], r["method"], r["seed"])), indent=1),
        )
    click.echo(md)
    click.echo(f"wrote {out} and {out.with_suffix('.html')}", err=True)
    if failures:
        sys.exit(1)
