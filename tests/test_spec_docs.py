"""The option table of docs/spec-format.md is the one the code generates."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

from ltlsynth.spec import OPTIONS, Options, options_table

DOC = Path(__file__).resolve().parents[1] / "docs" / "spec-format.md"
BEGIN, END = "<!-- options table:", "<!-- end of options table -->"


def _doc_table() -> str:
    text = DOC.read_text(encoding="utf-8")
    start = text.index("\n", text.index(BEGIN)) + 1
    return text[start : text.index(END)]


def test_the_docs_option_table_equals_the_generated_one() -> None:
    # Fails when a default, range or meaning changes in ltlsynth/spec.py and the doc is not
    # regenerated (the doc once said episodes = 100 while the code did otherwise).
    assert _doc_table() == options_table(), (
        "docs/spec-format.md's option table is stale: replace it with the output of "
        "`python -m ltlsynth.spec --options-table`"
    )


def test_the_table_has_one_row_per_option_with_its_default() -> None:
    from ltlsynth.pipeline import ENGINE_BUDGETS
    from ltlsynth.synth.lcnfq import LcnfqConfig

    # Fails when Options gains a field that OPTIONS (and so the table) does not describe.
    assert [f.name for f in fields(Options)] == list(OPTIONS)
    rows = options_table().splitlines()[2:]
    defaults = Options()
    for row, name in zip(rows, OPTIONS, strict=True):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0] == f"`{name}`"
        value = getattr(defaults, name)
        if value is None or isinstance(value, bool):
            shown = {None: "none", True: "true", False: "false"}[value]
        else:
            shown = repr(value)
        if name in ENGINE_BUDGETS and value is None:
            # A budget left to the engine shows the engine's own default (LcnfqConfig).
            engine = getattr(LcnfqConfig(), ENGINE_BUDGETS[name])
            shown = "none: the engine's " + ("(no limit)" if engine is None else f"({engine})")
        assert cells[2] == shown


def test_python_m_ltlsynth_spec_prints_the_table() -> None:
    env = {**os.environ, "PYTHONPATH": str(DOC.parents[1])}
    out = subprocess.run(
        [sys.executable, "-m", "ltlsynth.spec", "--options-table"],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    assert out == options_table()
