"""A CLI that starts at once: the light commands import nothing heavy (issue 25, item 3).

Each check runs in a fresh interpreter (a subprocess), since this test process has long
imported everything.  The wall-clock aim itself (under 0.15 s) is measured by
``benchmarks/startup.py``, not here.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ltlsynth.automata.plain import automaton_to_plain
from ltlsynth.crosscheck import Tool

#: What the automata layer and the light commands must not import.
HEAVY = ("torch", "scipy", "sympy", "networkx", "matplotlib", "jinja2", "cvxpy", "gymnasium")


def _imported_after(code: str) -> list[str]:
    probe = (
        f"import sys\n{code}\n"
        f"import json; print(json.dumps(sorted(m for m in {HEAVY!r} + ('numpy',) "
        "if m in sys.modules)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_importing_the_automata_layer_imports_nothing_heavy():
    """Catches an automata module importing torch, scipy, sympy, networkx, … (or numpy) at
    import time."""
    code = (
        "import ltlsynth.automata, ltlsynth.automata.translate, ltlsynth.automata.hoa, "
        "ltlsynth.automata.compare, ltlsynth.automata.dot"
    )
    assert _imported_after(code) == []


@pytest.mark.parametrize(
    ("argv", "allowed"),
    [
        (["ltl", "a U b"], []),
        (["ltl", "G(req -> F grant)", "--to", "unicode", "--classify"], []),
        (["translate", "a U b"], []),
        (["translate", "G F a & G F b", "--format", "stats"], []),
        (["translate", "G (a -> F b) & F G c", "--acc", "state"], []),
    ],
)
def test_light_commands_import_nothing_heavy(argv: list[str], allowed: list[str]):
    """Catches ``ltlsynth ltl``/``translate`` paying for torch, scipy, sympy, … (the HOA and
    stats outputs need none of them; nor numpy: the minimisation's simulations of small
    automata run on Python-int bitsets)."""
    code = (
        "from ltlsynth.cli import main\n"
        f"try: main({argv!r})\n"
        "except SystemExit as e: assert e.code in (0, None), e.code\n"
        "print()"
    )
    assert set(_imported_after(code)) <= set(allowed)


def test_the_probe_sees_a_heavy_import():
    """The check is not vacuous: importing the learner shows torch."""
    assert "torch" in _imported_after("import ltlsynth.synth.lcnfq")


@pytest.mark.parametrize(
    ("command", "kind", "acc"),
    [
        ("ltlsynth translate %f", "ldba", "transition"),
        ("ltlsynth translate %f --type tgba >%O", "tgba", "transition"),
        ("ltlsynth translate --type=nba --acc state %f", "nba", "state"),
    ],
)
def test_crosscheck_runs_ltlsynth_translate_in_process(command: str, kind: str, acc: str):
    """Catches ``--tool 'ltlsynth translate %f'`` starting one process per formula."""
    tool = Tool.parse(command)
    assert tool.function is not None and tool.name == command
    from ltlsynth.automata.translate import translate
    from ltlsynth.ltl.parser import parse

    f = parse("G (a -> F b)")
    want = translate(f, kind=kind, acceptance=acc)  # type: ignore[arg-type]
    assert automaton_to_plain(tool.function(f)) == automaton_to_plain(want)


@pytest.mark.parametrize(
    "command",
    ["ltlsynth translate %f --format dot", "ltlsynth translate %f --no-simplify", "ltl2tgba %f"],
)
def test_other_commands_stay_shell_tools(command: str):
    """Catches an option the in-process path does not honour being silently dropped."""
    assert Tool.parse(command).function is None
