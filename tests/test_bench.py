"""``ltlsynth bench table1``: the report's content, and one real (small) run end to end."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from ltlsynth.cli import main
from ltlsynth.cli.bench_cmd import METHODS, html_report, markdown


def _rows() -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for i, m in enumerate(METHODS):
        for seed in (0, 1):
            rows.append(
                {
                    "exp": "exp2", "method": m, "seed": seed, "samples": 1000 * (i + 1),
                    "env_steps": 5000 * (i + 1), "value_s0": 0.1 / (i + 1),
                    "success": 0.0 if m == "VQ (Δ = 2)" else (0.9 if seed else 1.0),
                    "seconds": 1.0, "iterations": 10, "stop_reason": "x", "certified": None,
                    "curve": [(100, 0.0), (200, 1.0)],
                }
            )  # fmt: skip
    return rows


META = {
    "seeds": "0–1 (2)", "runs": 100, "workers": 2, "wall": 3.0, "command": "x",
    "date": "d", "machine": "m", "versions": "v",
}  # fmt: skip


def test_markdown_has_every_method_the_paper_and_the_worst_seed() -> None:
    md = markdown(_rows(), META)
    for m in METHODS:
        assert f"| {m} |" in md
    assert "2680, 0.1094, 98 %, 166.13, 40" in md  # the paper's LCNFQ row, exp2
    assert "5000 ± 0 [1000 ± 0]" in md  # env steps with the experience in brackets
    assert "90 % (seed 1)" in md  # the worst seed is named
    assert "n/a (checker not landed)" not in md  # the checker is part of the package
    assert "VQ with Δ = 2 failing: **holds**" in md
    assert "Experiment 1" not in md  # no rows, no section


def test_time_and_samples_are_distributions_over_seeds_with_the_cpu_named() -> None:
    """Median, quartiles and range over the seeds for samples, env steps and CPU and wall
    time, and the CPU model with its vector extensions: a per-seed figure does not carry
    to another CPU (docs/lcnfq.md).  Breaks if the quartiles are taken over the wrong
    rows or the CPU line goes missing."""
    from ltlsynth.cli.bench_cmd import _cpu_model, _quantiles

    rows = _rows()
    for r, cpu in zip(rows, [1.0, 3.0] * len(METHODS), strict=True):
        r["cpu_seconds"] = cpu
    md = markdown(rows, dict(META, cpu="Some CPU; vector extensions: avx2; torch kernels: AVX2"))
    assert "| LCNFQ | 2 | 1000 [1000, 1000] (1000–1000) | 5000 [5000, 5000] (5000–5000) " in md
    assert "| 2.00 [1.50, 2.50] (1.00–3.00) |" in md
    assert "- CPU: Some CPU; vector extensions: avx2" in md
    assert _quantiles([1.0, 2.0, 3.0, 10.0], ".1f") == "2.5 [1.8, 4.8] (1.0–10.0)"
    assert "vector extensions:" in _cpu_model()


def test_html_has_tables_and_plots() -> None:
    rows = _rows()
    page = html_report(rows, META, markdown(rows, META))
    # Table 1 and the distributions of time and samples
    assert page.count("<table>") == 2 and "<svg" in page and "LCNFQ training curves" in page
    # Markdown's bold and code spans are rendered, not shown as raw ** and backticks.
    assert "<b>holds</b>" in page and "<code>" in page
    text = page.split("<svg", 1)[0]
    assert "**" not in text and "`" not in text


def test_table1_runs_end_to_end_on_a_subset(tmp_path: Path) -> None:
    out = tmp_path / "t1.md"
    js = tmp_path / "rows.json"
    args = ["bench", "table1", "--only", "exp2", "--methods", "FVI", "--seeds", "1"]
    args += ["--runs", "10", "--workers", "1", "-o", str(out), "--json", str(js)]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    rows = json.loads(js.read_text())
    assert len(rows) == 1 and rows[0]["method"] == "FVI" and rows[0]["samples"] > 0
    assert "| FVI |" in out.read_text() and out.with_suffix(".html").exists()
