"""Every blow-up of issue 14 (section 2) ends in a clear refusal, within the limits.

Each reproducer of the issue is here, run as a command under a 2 GB address-space limit
(tests/hostile_util.py): exit 2, one line, no traceback, within the time limit.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from hostile_util import TIME_LIMIT, run_cli, run_python

from ltlsynth import limits
from ltlsynth.automata.hoa import read_hoa
from ltlsynth.automata.neverclaim import read_never_claim
from ltlsynth.automata.translate import translate
from ltlsynth.envs.maps import load_map
from ltlsynth.errors import MapError, ParseError, ResourceLimitError, SpecError
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.printer import to_lbt, to_spin, to_spot, to_unicode
from ltlsynth.spec import parse_spec

CONJ_F = " & ".join(f"F p{i}" for i in range(12))
CONJ_10 = " & ".join(f"F p{i}" for i in range(10))
AND_200 = " & ".join(f"p{i}" for i in range(200))
AND_40 = " & ".join(f"p{i}" for i in range(40))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["ltl", "F[1..2000] G[1..2000] a"], "expands its operand"),
        (["translate", "F[1..2000] G[1..2000] a"], "expands its operand"),
        (["translate", "F[0..4096] a", "--timeout", "1"], "time limit of 1 s"),
        (
            ["translate", "X[4096] X[4096] X[4096] a", "--max-states", "100", "--timeout", "2"],
            "100 states|time",
        ),
        (["translate", CONJ_F, "--timeout", "2"], "time limit|edges|states"),
        (["translate", CONJ_10, "--max-edges", "1000", "--timeout", "0"], "exceeds 1000 edges"),
        (["translate", AND_200], "200 atomic propositions: at most 20"),
        (["translate", AND_40], "40 atomic propositions: at most 20"),
    ],
)
def test_the_issue_formulas_are_refused_quickly(
    args: list[str], message: str, tmp_path: Path
) -> None:
    """Breaks if a 23-byte formula can use gigabytes or minutes again."""
    out = run_cli(args, tmp_path)
    assert out.refused_cleanly(), out.explain()
    assert out.seconds < TIME_LIMIT + 5, out.explain()
    assert re.search(message, out.stderr), out.stderr


def test_a_formula_file_of_50000_untils_prints_in_linear_memory(tmp_path: Path) -> None:
    """Breaks if the printer's memo goes quadratic again (30 000 repetitions took 1.8 GB)."""
    f = tmp_path / "u.ltl"
    f.write_text("a U " * 50_000 + "a\n")
    for syntax in ("spot", "lbt"):  # spin and unicode: test_printers_are_linear_on_a_long_chain
        out = run_cli(["ltl", "-F", str(f), "--to", syntax], tmp_path)
        assert out.returncode == 0, out.explain()
        assert out.stdout.count("a") >= 50_001


def test_printers_are_linear_on_a_long_chain() -> None:
    """Breaks if printing a chain keeps every suffix's text (quadratic)."""
    f = parse("a U " * 20_000 + "a")
    for printer in (to_spot, to_spin, to_lbt, to_unicode):
        text = printer(f)
        assert text.count("a") == 20_001
    assert parse(to_spot(f)) == f


def test_bounded_operators_are_sized_before_expanding() -> None:
    """Breaks if the parser expands ``F[n..m]`` before checking the result's size."""
    start = time.monotonic()
    with pytest.raises(ResourceLimitError, match=r"G\[1\.\.2000\] expands") as exc:
        parse("F a & G[1..2000] F[1..2000] a")
    assert exc.value.column == 7
    assert time.monotonic() - start < TIME_LIMIT  # refused before building 4 million nodes
    assert parse("F[0..100] a").size() < limits.MAX_FORMULA_SIZE  # ordinary bounds still parse


def test_a_spec_with_too_many_aps_is_refused_at_its_formula() -> None:
    """Breaks if 40 or 200 ``ap`` lines reach the guards (MemoryError, OverflowError)."""
    for n in (40, 200):
        lines = [f"ap p{i} = goal" for i in range(n)]
        text = (
            "env corridor\n"
            + "\n".join(lines)
            + "\nformula\n  "
            + AND_200.replace(
                " & ".join(f"p{i}" for i in range(200)), " & ".join(f"F p{i}" for i in range(n))
            )
        )
        with pytest.raises(SpecError, match=f"{n} atomic propositions; at most 20"):
            parse_spec(text)


def test_translate_takes_edge_and_time_limits() -> None:
    """Breaks if translate() ignores max_edges/timeout or the process defaults."""
    with pytest.raises(ResourceLimitError, match="exceeds 50 edges"):
        translate(" & ".join(f"F p{i}" for i in range(8)), max_edges=50, timeout=30)
    start = time.monotonic()
    with pytest.raises(ResourceLimitError, match=r"time limit of 0\.5 s"):
        translate(CONJ_F, timeout=0.5)
    assert time.monotonic() - start < TIME_LIMIT
    limits.set_defaults(max_edges=40)
    try:
        with pytest.raises(ResourceLimitError, match="40 edges"):
            translate(" & ".join(f"F p{i}" for i in range(8)))
    finally:
        limits.reset_defaults()
    assert translate("F a & G b").num_states >= 1


HOA_TEMPLATE = (
    'HOA: v1\nStates: {n}\nStart: 0\nAP: 1 "a"\nAcceptance: 1 Inf(0)\n{alias}'
    "--BODY--\nState: 0\n[{label}] 0 {{0}}\n--END--\n"
)


@pytest.mark.parametrize(
    ("n", "alias", "label", "message"),
    [
        (1_000_000_000, "", "0", "States: 1000000000"),
        (1, "", "(" * 900 + "0" + ")" * 900, "nested more than"),
        (
            1,
            "".join(f"Alias: @a{i} @a{i + 1}\n" for i in range(3000)) + "Alias: @a3000 0\n",
            "@a0",
            "nested more than",
        ),
    ],
)
def test_hoa_limits(n: int, alias: str, label: str, message: str) -> None:
    """Breaks if a HOA file can declare 10^9 states or nest a label into a RecursionError."""
    with pytest.raises(ParseError, match=message):
        read_hoa(HOA_TEMPLATE.format(n=n, alias=alias, label=label))


def test_hoa_deep_negation_is_read_iteratively() -> None:
    """Breaks if a run of 1000 '!' recurses (it is legal and means one or no negation)."""
    a = read_hoa(HOA_TEMPLATE.format(n=1, alias="", label="!" * 1000 + "0"))
    b = read_hoa(HOA_TEMPLATE.format(n=1, alias="", label="0"))
    assert a.edges[0].guard == b.edges[0].guard
    c = read_hoa(HOA_TEMPLATE.format(n=1, alias="", label="!" * 999 + "0"))
    assert c.edges[0].guard != b.edges[0].guard


def test_hoa_guard_memory_is_bounded() -> None:
    """Breaks if many edges over 20 APs can hold gigabytes of guard bits."""
    aps = " ".join(f'"p{i}"' for i in range(20))
    body = "State: 0\n" + "[!0] 0\n" * 5000
    text = f"HOA: v1\nStates: 1\nStart: 0\nAP: 20 {aps}\nAcceptance: 0 t\n--BODY--\n{body}--END--\n"
    with pytest.raises(ParseError, match="guards would not fit in memory"):
        read_hoa(text)


def test_never_claim_guards_are_depth_limited() -> None:
    """Breaks if a spin never claim's guard nests into a RecursionError."""
    deep = (
        "never {\nT0_init:\n if\n :: ("
        + "!(" * 900
        + "a"
        + ")" * 900
        + ") -> goto T0_init\n fi;\n}\n"
    )
    with pytest.raises(ParseError, match="nested more than"):
        read_never_claim(deep)
    long = "never {\nT0_init:\n if\n :: (" + "a && " * 5000 + "b) -> goto T0_init\n fi;\n}\n"
    assert read_never_claim(long).num_states == 1


def test_the_region_parser_of_a_spec_is_depth_limited() -> None:
    """Breaks if ``!``x990 before ``disc(...)`` in a spec gives a RecursionError."""
    for value in ("!" * 990 + "disc(1, 1, 1)", "(" * 990 + "disc(1, 1, 1)" + ")" * 990):
        with pytest.raises(SpecError, match="nested more than 100 levels"):
            parse_spec(f"env patrol\nap z = {value}\nformula F z\n")
    ok = parse_spec("env patrol\nap z = !!(disc(1, 1, 1))\nformula F z\n")
    assert type(ok.binding("z").region).__name__ == "Complement"


def test_a_deeply_nested_toml_map_is_a_map_error(tmp_path: Path) -> None:
    """Breaks if tomllib's recursion on nested arrays escapes as RecursionError."""
    p = tmp_path / "deep.toml"
    p.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(MapError, match="nested too deeply"):
        load_map(p)


def test_crosscheck_survives_a_tool_that_prints_hostile_hoa(tmp_path: Path) -> None:
    """Breaks if a tool's deeply nested HOA makes crosscheck crash with a traceback."""
    hoa = tmp_path / "deep.hoa"
    hoa.write_text(HOA_TEMPLATE.format(n=1, alias="", label="(" * 900 + "0" + ")" * 900))
    out = run_cli(
        ["crosscheck", "-f", "F a", "-t", f"deep=cat {hoa} >%O", "--lassos", "2"], tmp_path
    )
    assert "Traceback" not in out.stderr and "RecursionError" not in out.stdout + out.stderr
    assert out.returncode in (1, 2), out.explain()
    assert "nested more than" in out.stdout + out.stderr


def test_api_batch_of_reproducers_stays_under_two_gigabytes() -> None:
    """Breaks if any API-level reproducer raises anything but an ltlsynth error under 2 GB."""
    code = f"""
from ltlsynth.errors import LtlsynthError
from ltlsynth.ltl.parser import parse
from ltlsynth.automata.translate import translate
cases = ["F[1..2000] G[1..2000] a", "X[4096] X[4096] X[4096] a", {AND_200!r}, {AND_40!r}]
for text in cases:
    try:
        translate(parse(text), max_states=100, timeout=3)
    except LtlsynthError as e:
        print("refused", type(e).__name__)
"""
    r = run_python(code)
    assert r.returncode == 0, r.stderr[-800:]
    assert r.stdout.count("refused") == 4


def test_literal_guards_are_exact_and_fast() -> None:
    """Breaks if the fast literal construction differs from its definition (bit v = v's bit i)."""
    from ltlsynth.automata.guards import contains, literal

    for k in range(1, 8):
        for i in range(k):
            for positive in (True, False):
                g = literal(i, k, positive)
                assert all(contains(g, v) == (bool(v >> i & 1) == positive) for v in range(1 << k))
    assert literal(19, 20) == ((1 << (1 << 19)) - 1) << (1 << 19)  # the top half at 20 APs


def test_hoa_state_numbers_and_jump_chains_are_bounded() -> None:
    """Breaks if an edge to state 99999999999 (no States: header) allocates 10^11 states."""
    text = HOA_TEMPLATE.format(n=1, alias="", label="t").replace("States: 1\n", "")
    with pytest.raises(ParseError, match="at most 100000 states"):
        read_hoa(text.replace("[t] 0 {0}", "[t] 99999999999 {0}"))
    n = 3000  # a chain of jumps 0 -> 1 -> ... costs quadratic work to restore
    body = "".join(f"State: {q}\n[t] {q} {{0}}\n" for q in range(n))
    jumps = " ".join(f"{q} {q + 1}" for q in range(n - 1))
    chain = (
        f'HOA: v1\nStates: {n}\nStart: 0\nAP: 1 "a"\nAcceptance: 1 Inf(0)\n'
        f"ltlsynth-jumps: {jumps}\n--BODY--\n{body}--END--\n"
    )
    with pytest.raises(ParseError, match="too long to restore"):
        read_hoa(chain)


def test_lbtt_guards_are_depth_limited() -> None:
    """Breaks if a prefix guard of 3000 operators recurses into a RecursionError."""
    from ltlsynth.automata.lbt import read_lbtt

    for guard in ("! " * 3000 + "p0", "& p0 " * 3000 + "p0"):
        with pytest.raises(ParseError, match="nested more than 100"):
            read_lbtt(f"1 1t\n0 1 0 -1 {guard} -1\n")
    assert read_lbtt("1 1t\n0 1 0 -1 ! p0 -1\n").num_states == 1


def test_the_time_limit_counts_cpu_time_not_wall_time() -> None:
    """Breaks if a busy machine (wall time passing, no CPU for us) can fail a translation."""
    with limits.budget(what="sleeping", timeout=0.2):
        time.sleep(0.4)  # wall time passes, the thread's CPU time does not
        limits.check()
    with (
        pytest.raises(ResourceLimitError, match=r"0\.2 s of CPU time"),
        limits.budget(what="spinning", timeout=0.2),
    ):
        t = time.thread_time()
        while time.thread_time() - t < 0.4:
            limits.check()


def test_a_spent_budget_skips_the_remaining_candidates() -> None:
    """Breaks if the portfolio keeps building candidates once the time is up (the call took
    about twice its limit when the Π2 candidate unfolded a large formula after it)."""
    t = time.thread_time()
    with pytest.raises(ResourceLimitError, match="time limit"):
        translate(parse(CONJ_F), timeout=1.0)
    assert time.thread_time() - t < 1.5
