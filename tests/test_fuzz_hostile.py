"""Fuzz the inputs a stranger controls: formulas, specs, HOA files, policies and checkpoints.

Issue 14 ("Done when"): each family is generated here, moderately in the default run and at
length under ``-m slow``; every case must end either in a result or in one clear refusal
(an ltlsynth error: exit status 2 and one line on the command line), never in a traceback,
a partial file, a blow-up past 2 GB (the children run under ``RLIMIT_AS``) or a long run.
The API families run in one child process per batch (tests/hostile_util.py) so that a
blow-up or a crash kills the child, not the test run.
"""

from __future__ import annotations

import json
import random
import textwrap
from pathlib import Path
from typing import Any

import pytest
import torch
from click.testing import CliRunner
from hostile_util import REPO, TIME_LIMIT, run_cli, run_python

from ltlsynth import cli
from ltlsynth.errors import PolicyError
from ltlsynth.policyfile.integrity import canonical_digest, seal

SPECS = sorted((REPO / "ltlsynth" / "data" / "specs").glob("*.ltl"))


# ------------------------------------------------------------------ generators
def random_formula(rng: random.Random, depth: int, aps: int) -> str:
    """A random formula text with bounded operators and up to ``aps`` propositions."""
    if depth == 0 or rng.random() < 0.2:
        return rng.choice([f"p{rng.randrange(aps)}", "true", "false"])
    op = rng.randrange(7)
    sub = random_formula(rng, depth - 1, aps)
    if op == 0:
        lo = rng.randrange(0, 50)
        hi = lo + rng.choice([0, 1, 5, 100, 3000])
        return f"{rng.choice('FG')}[{lo}..{hi}] ({sub})"
    if op == 1:
        return f"X[{rng.choice([1, 7, 400, 4096])}] ({sub})"
    if op == 2:
        return f"{rng.choice(['F', 'G', 'X', '!'])} ({sub})"
    if op == 3:
        n = rng.choice([2, 5, 30])
        return " & ".join(f"F p{rng.randrange(aps)}" for _ in range(n)) + f" & ({sub})"
    other = random_formula(rng, depth - 1, aps)
    return f"({sub}) {rng.choice(['U', 'R', 'W', 'M', '&', '|', '->', '<->', 'xor'])} ({other})"


def mutate_text(rng: random.Random, text: str) -> str:
    """Mutate a spec or HOA text: byte edits, hostile snippets, inflated numbers, nesting."""
    snippets = [
        "os:abort", "sys:exit", "tempfile:mkdtemp", "evilmod:make", "١٢", "10^23",
        "18446744073709551616", "!" * 990 + "disc(1, 1, 1)", "(" * 500, ")" * 500,
        "1000000000", "-1", "nan", "inf", '"', "#", "\x00", "\u202e", "[" + "!" * 1000 + "0]",
        "Alias: @a @a\n", "States: 1000000000\n", "F[0..4096] ", "\n",
    ]  # fmt: skip
    chars = list(text)
    for _ in range(rng.randint(1, 4)):
        kind = rng.randrange(4)
        pos = rng.randrange(len(chars) + 1)
        if kind == 0 and chars:
            chars[min(pos, len(chars) - 1)] = chr(rng.randrange(32, 127))
        elif kind == 1:
            chars[pos:pos] = list(rng.choice(snippets))
        elif kind == 2 and chars:
            del chars[pos : pos + rng.randint(1, 20)]
        else:
            digits = [i for i, c in enumerate(chars) if c.isdigit()]
            if digits:
                i = rng.choice(digits)
                chars[i : i + 1] = list(rng.choice(["99999999999", "0", "4096", "1e308"]))
    return "".join(chars)


# ------------------------------------------------------------------ API batches in a child
_BATCH = textwrap.dedent(
    """
    import json, sys, time
    from ltlsynth.errors import LtlsynthError
    family, cases = sys.argv[1], json.loads(sys.stdin.read())
    worst = 0.0
    counts = {"ok": 0, "refused": 0}
    for text in cases:
        start = time.monotonic()
        try:
            if family == "formula":
                from ltlsynth.ltl.parser import parse
                from ltlsynth.automata.translate import translate
                f = parse(text)
                str(f)
                translate(f, max_states=2000, max_edges=20000, timeout=2.0)
            elif family == "spec":
                from ltlsynth.spec import parse_spec
                spec = parse_spec(text, "<fuzz>")
                spec.to_text()
            else:
                from ltlsynth.automata.hoa import read_hoa_many
                read_hoa_many(text)
            counts["ok"] += 1
        except LtlsynthError as exc:
            assert "\\n" not in exc.one_line()
            counts["refused"] += 1
        worst = max(worst, time.monotonic() - start)
    print(json.dumps({**counts, "worst": worst}))
    """
)


def run_batch(family: str, cases: list[str]) -> dict[str, Any]:
    """Run ``cases`` of ``family`` in a memory-limited child; any non-ltlsynth error fails."""
    r = run_python_stdin(_BATCH, family, json.dumps(cases))
    assert r.returncode == 0, r.stderr[-1500:]
    return json.loads(r.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def run_python_stdin(code: str, arg: str, stdin: str) -> Any:
    import os
    import subprocess
    import sys

    from hostile_util import _limit_memory

    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")
    return subprocess.run(
        [sys.executable, "-c", code, arg],
        input=stdin,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=_limit_memory,
    )


def _formula_cases(n: int, seed: int) -> list[str]:
    rng = random.Random(seed)
    out = [random_formula(rng, rng.randint(1, 4), rng.choice([2, 6, 25, 200])) for _ in range(n)]
    out += ["F[1..2000] G[1..2000] a", "a U " * 3000 + "a", " & ".join(f"p{i}" for i in range(60))]
    return out


def _spec_cases(n: int, seed: int) -> list[str]:
    rng = random.Random(seed)
    texts = [p.read_text() for p in SPECS]
    return [mutate_text(rng, rng.choice(texts)) for _ in range(n)]


def _hoa_cases(n: int, seed: int) -> list[str]:
    from ltlsynth.automata.hoa import write_hoa
    from ltlsynth.automata.translate import translate

    rng = random.Random(seed)
    base = [write_hoa(translate(f)) for f in ("G F a & G F b", "F G a", "a U (b & X c)")]
    return [mutate_text(rng, rng.choice(base)) for _ in range(n)]


@pytest.mark.parametrize(
    ("family", "make", "n"),
    [("formula", _formula_cases, 40), ("spec", _spec_cases, 150), ("hoa", _hoa_cases, 150)],
)
def test_fuzz_families_end_in_results_or_ltlsynth_errors(family: str, make: Any, n: int) -> None:
    """Breaks if a generated input raises a non-ltlsynth error, blows up, or runs long."""
    res = run_batch(family, make(n, seed=14))
    assert res["ok"] + res["refused"] == len(make(n, seed=14))
    assert res["refused"] > 0  # the generators do reach the limits
    assert res["worst"] < TIME_LIMIT, res


@pytest.mark.slow
@pytest.mark.parametrize(
    ("family", "make", "n"),
    [("formula", _formula_cases, 100), ("spec", _spec_cases, 3000), ("hoa", _hoa_cases, 3000)],
)
def test_fuzz_families_at_length(family: str, make: Any, n: int) -> None:
    """The long form of the families above, on other seeds (formulas: up to 2 s each)."""
    for seed in (1, 2):
        res = run_batch(family, make(n, seed=seed))
        assert res["worst"] < TIME_LIMIT, res


def test_formula_commands_refuse_in_one_line(tmp_path: Path) -> None:
    """Breaks if a hostile formula on the command line prints a traceback or a partial file."""
    rng = random.Random(7)
    out = tmp_path / "out.hoa"
    for text in ["F[1..2000] G[1..2000] a", *(random_formula(rng, 3, 30) for _ in range(3))]:
        o = run_cli(["translate", text, "-o", str(out), "--timeout", "2"], tmp_path)
        assert o.returncode == 0 or o.refused_cleanly(), o.explain()
        if o.returncode:
            assert not out.exists()
        out.unlink(missing_ok=True)


# ------------------------------------------------------------------ specs on the command line
@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("option seed = 18446744073709551616", "at most 9223372036854775807"),
        ("option seed = ١٢", "must be an integer"),
        ("option episode_length = 10^23", "must be an integer"),
        ("option episode_length = 100000000000000000000000", "at most 1000000000"),
        ("ap z = " + "!" * 990 + "disc(1, 1, 1)", "nested more than"),
    ],
)
def test_hostile_spec_lines_are_refused_by_synth(line: str, message: str, tmp_path: Path) -> None:
    """Breaks if a spec's value gives a traceback (torch's seed ValueError, RecursionError)."""
    spec = tmp_path / "s.ltl"
    extra = "" if line.startswith("ap z") else "\nap z = goal"
    body = "F z" if "z" in line or extra else "F goal"
    spec.write_text(f"env corridor{extra}\n{line}\nformula {body}\n")
    r = CliRunner().invoke(cli.main, ["synth", str(spec), "-o", str(tmp_path / "p.pt"), "-q"])
    assert r.exit_code == 2, r.output
    assert message in r.output and "Traceback" not in r.output
    assert not list(tmp_path.glob("p.pt*"))


@pytest.mark.parametrize(
    "args",
    [
        ["--seed", str(2**64)],
        ["--hidden", "100000000"],
        ["-o", "/proc/o.pt"],
    ],
)
def test_hostile_options_are_refused_before_any_work(args: list[str], tmp_path: Path) -> None:
    """Breaks if a bad option is found only after training (or as a traceback)."""
    r = CliRunner().invoke(cli.main, ["synth", "corridor_avoid_until", "-q", *args])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and "cycle" not in r.output


# ------------------------------------------------------------------ policies and checkpoints
@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A genuine policy file and checkpoint of a one-cycle run on the corridor task."""
    from ltlsynth.pipeline import lcnfq_config
    from ltlsynth.policyfile import write_torch_atomic
    from ltlsynth.spec import find_spec_file, load_spec
    from ltlsynth.synth.lcnfq import Trainer
    from ltlsynth.synth.policy import CHECKPOINT_FORMAT, FORMAT_VERSION, policy_from_nets

    d = tmp_path_factory.mktemp("files")
    spec_path = find_spec_file("corridor_avoid_until")
    r = CliRunner().invoke(
        cli.main,
        ["synth", spec_path, "-o", str(d / "p.pt"), "-q", "--cycles", "1", "--hidden", "4"],
    )
    assert r.exit_code == 0, r.output
    spec = load_spec(spec_path)
    product = spec.product()
    cfg = lcnfq_config(spec, cycles=2, hidden=4, epochs=1, episodes=1)
    tr = Trainer(product, cfg)
    tr.step()
    res = tr.result()
    pol = policy_from_nets(
        res.nets, product, config=cfg.to_dict(), spec_text=spec.text, spec_sha256=spec.sha256
    )
    snapshot = {
        "format": CHECKPOINT_FORMAT,
        "format_version": FORMAT_VERSION,
        "spec_sha256": spec.sha256,
        "trainer": tr.state_dict(),
        "policy": pol.to_dict(),
    }
    write_torch_atomic(snapshot, d / "c.ckpt")
    return {"policy": d / "p.pt", "ckpt": d / "c.ckpt", "spec": Path(spec_path)}


def _load(path: Path) -> dict[str, Any]:
    return torch.load(path, weights_only=True)  # type: ignore[no-any-return]


def _policy_tamperings(d: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    w = d["weights"]
    arch = d["architecture"]
    mask = d["action_mask"]
    spec = d["spec"]
    return [
        ("nan weights", {**d, "weights": {**w, "w1": w["w1"] * float("nan")}}),
        ("nan input bounds", {**d, "architecture": {**arch, "low": [float("nan")] * len(arch["low"])}}),  # noqa: E501
        ("foreign env", {**d, "env": "no-such-env"}),
        ("all-false mask", {**d, "action_mask": torch.zeros_like(mask)}),
        ("changed spec text", {**d, "spec": {**spec, "text": spec["text"] + "# x\n"}}),
        ("changed spec sha", {**d, "spec": {**spec, "sha256": "0" * 64}}),
        ("wrong weight shape", {**d, "weights": {**w, "w2": torch.zeros(1, 1, 1)}}),
        ("swapped automaton", {**d, "automaton": {**d["automaton"], "initial": [1]}}),
        ("string weights", {**d, "weights": {**w, "w1": "abc"}}),
    ]  # fmt: skip


def test_every_field_tampering_of_a_policy_is_refused(
    files: dict[str, Path], tmp_path: Path
) -> None:
    """Breaks if load_policy accepts NaN weights, a foreign env, a changed spec, ... (resealed)."""
    from ltlsynth.policyfile import load_policy

    base = _load(files["policy"])
    for name, bad in _policy_tamperings(base):
        p = tmp_path / "t.pt"
        torch.save(seal(bad), p)  # a valid digest: only the field checks can catch it
        with pytest.raises(PolicyError) as exc:
            load_policy(p)
        assert "\n" not in exc.value.one_line(), name
        torch.save(bad, p)  # the stale digest alone already refuses it
        with pytest.raises(PolicyError, match="digest"):
            load_policy(p)


def test_flipped_bytes_never_load_changed_content(files: dict[str, Path], tmp_path: Path) -> None:
    """Breaks if a file with flipped bytes loads with different weights (4 of 5 did)."""
    from ltlsynth.policyfile import load_policy

    data = files["policy"].read_bytes()
    want = canonical_digest(_load(files["policy"]))
    rng = random.Random(3)
    for _ in range(12):
        b = bytearray(data)
        for _ in range(3):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        p = tmp_path / "f.pt"
        p.write_bytes(bytes(b))
        try:
            load_policy(p)
        except PolicyError as exc:
            assert "(OSError)" not in str(exc) and "(IndexError)" not in str(exc)
            continue
        assert canonical_digest(_load(p)) == want  # loaded: then nothing that matters changed


def test_truncated_and_text_files_say_what_is_wrong(files: dict[str, Path], tmp_path: Path) -> None:
    """Breaks if a truncated or text file gets only '(OSError)' or '(IndexError)'."""
    from ltlsynth.policyfile import load_policy

    data = files["policy"].read_bytes()
    cases = [data[:n] for n in (0, 3, 100, len(data) // 2, len(data) - 1)] + [b"hello\n"]
    for blob in cases:
        p = tmp_path / "x.pt"
        p.write_bytes(blob)
        with pytest.raises(PolicyError) as exc:
            load_policy(p)
        msg = exc.value.one_line()
        assert "(OSError)" not in msg and "(IndexError)" not in msg and len(msg) < 400
        assert any(w in msg for w in ("empty", "zip", "text", "damaged", "truncated")), msg


def _ckpt_tamperings(d: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    tr = d["trainer"]
    ex = tr["experience"]
    return [
        ("string w1", {**d, "trainer": {**tr, "nets": {**tr["nets"], "w1": "abc"}}}),
        ("nets a list", {**d, "trainer": {**tr, "nets": [1]}}),
        ("negative cycle", {**d, "trainer": {**tr, "cycle": -(10**9)}}),
        ("q out of range", {**d, "trainer": {**tr, "experience": {**ex, "q": ex["q"] + 1000}}}),
        ("truncated s", {**d, "trainer": {**tr, "experience": {**ex, "s": ex["s"][:1]}}}),
        ("nan rewards", {**d, "trainer": {**tr, "experience": {**ex, "r": ex["r"] * float("nan")}}}),  # noqa: E501
    ]  # fmt: skip


def test_tampered_checkpoints_are_refused_by_resume(files: dict[str, Path], tmp_path: Path) -> None:
    """Breaks if --resume resumes a tampered checkpoint or ends in a traceback."""
    base = _load(files["ckpt"])
    out = tmp_path / "out.pt"
    for name, bad in [*_ckpt_tamperings(base), ("stale digest", {**base, "spec_sha256": "x"})]:
        ck = tmp_path / "t.ckpt"
        torch.save(bad if name == "stale digest" else seal(bad), ck)
        r = CliRunner().invoke(
            cli.main,
            ["synth", str(files["spec"]), "--resume", str(ck), "-o", str(out), "-q"],
        )
        assert r.exit_code == 2, (name, r.output)
        assert r.output.count("\n") == 1 and "Traceback" not in r.output, (name, r.output)
        assert not out.exists(), name


def test_a_pickled_object_is_named_in_one_line(tmp_path: Path) -> None:
    """Breaks if the refusal of a pickle prints torch's boilerplate instead of the global."""
    from ltlsynth.policyfile import load_policy

    p = tmp_path / "evil.pt"
    torch.save({"format": "ltlsynth-policy", "x": random.Random(1)}, p)
    with pytest.raises(PolicyError) as exc:
        load_policy(p)
    msg = exc.value.one_line()
    assert "random.Random" in msg and len(msg) < 300


@pytest.mark.slow
def test_flipped_bytes_at_length(files: dict[str, Path], tmp_path: Path) -> None:
    """The long form of the byte-flip family, on both file kinds."""
    from ltlsynth.policyfile import read_torch_dict

    for key in ("policy", "ckpt"):
        data = files[key].read_bytes()
        want = canonical_digest(_load(files[key]))
        rng = random.Random(key)
        for _ in range(300):
            b = bytearray(data)
            for _ in range(rng.randint(1, 5)):
                b[rng.randrange(len(b))] = rng.randrange(256)
            p = tmp_path / "f.pt"
            p.write_bytes(bytes(b))
            try:
                got = read_torch_dict(p)
            except PolicyError:
                continue
            assert canonical_digest(got) == want


def test_run_python_helper_enforces_the_memory_limit() -> None:
    """Breaks if the children's 2 GB limit is not in force (the other tests rely on it)."""
    r = run_python("x = bytearray(3 * 1024**3)")
    assert r.returncode != 0 and "MemoryError" in r.stderr
