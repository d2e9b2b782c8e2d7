"""Write a cross-check's results: CSV, JSON and a summary table."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict

from ltlsynth._io import write_atomic
from ltlsynth.crosscheck.checks import CrosscheckResult

# ===================================================================== output
_FIELDS = [
    "formula",
    "polarity",
    "tool",
    "status",
    "exit_code",
    "time",
    "states",
    "edges",
    "transitions",
    "acc",
    "deterministic",
    "complete",
    "product_states",
    "failures",
    "message",
]


def write_csv(result: CrosscheckResult, path: str) -> None:
    """Write one row per (formula, polarity, tool) as CSV, atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_FIELDS)
    w.writeheader()
    for r in result.rows:
        w.writerow(asdict(r))
    write_atomic(path, buf.getvalue())


def write_json(result: CrosscheckResult, path: str) -> None:
    """Write rows, failures (with words) and grind results as JSON, atomically."""
    doc = {
        "tools": result.tools,
        "formulas": result.formulas,
        "fields": _FIELDS,
        "rows": [asdict(r) for r in result.rows],
        "failures": [
            {
                "check": x.check,
                "formula": x.formula,
                "tools": list(x.tools),
                "message": x.message,
                "word": None
                if x.word is None
                else {
                    "prefix": [sorted(a) for a in x.word[0]],
                    "loop": [sorted(a) for a in x.word[1]],
                },
                "holds": x.holds,
            }
            for x in result.failures
        ],
        "grind": [{"formula": a, "smallest": b} for a, b in result.ground],
        "ok": result.ok,
    }
    write_atomic(path, json.dumps(doc, indent=1, ensure_ascii=False) + "\n")


def summary_table(result: CrosscheckResult) -> str:
    """Per tool: translations ok / failed, total states, edges, acceptance sets, time, failures."""
    head = ["tool", "ok", "failed", "timeout", "states", "edges", "acc", "time(s)", "failures"]
    lines = []
    for t in result.tools:
        rs = [r for r in result.rows if r.tool == t]
        ok = [r for r in rs if r.status == "ok"]
        blamed = sum(1 for x in result.failures if t in x.tools)
        lines.append(
            [
                t,
                str(len(ok)),
                str(sum(1 for r in rs if r.status not in ("ok", "timeout"))),
                str(sum(1 for r in rs if r.status == "timeout")),
                str(sum(r.states or 0 for r in ok)),
                str(sum(r.edges or 0 for r in ok)),
                str(sum(r.acc or 0 for r in ok)),
                f"{sum(r.time for r in rs):.3f}",
                str(blamed),
            ]
        )
    widths = [max(len(x) for x in col) for col in zip(head, *lines, strict=False)]

    def fmt(row: list[str]) -> str:
        cells = zip(row, widths, strict=True)
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(cells))

    out = [fmt(head), fmt(["-" * w for w in widths])] + [fmt(r) for r in lines]
    verdict = (
        "No problem detected."
        if result.ok
        else f"{len(result.failures)} problem(s) detected on "
        f"{len({x.formula for x in result.failures})} formula(s)."
    )
    timeouts = sum(1 for r in result.rows if r.status == "timeout")
    if timeouts and result.ok:
        verdict += f" ({timeouts} translation(s) timed out and were left out of the checks.)"
    return "\n".join(out) + f"\n\n{len(result.formulas)} formula(s) checked. {verdict}"
