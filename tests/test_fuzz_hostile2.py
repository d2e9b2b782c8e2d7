"""Hostile inputs, round two (issue 26): certificates, maps, Markdown, archives, sizes, tracebacks.

Each family has the issue's reproducers and generated variants.  The certificate-mutation
fuzzer changes a stated figure, recomputes the digest as a forger would, and requires the
file to be refused unless every figure it shows equals the figure recomputed here from its
counts.  Large inputs (a 48 MB certificate, a 57 MB HOA, zip bombs) are built cheaply inside
the tests; the commands run in child processes under the 2 GB limit of hostile_util.
"""

from __future__ import annotations

import base64
import copy
import html
import json
import math
import struct
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from hostile_util import TIME_LIMIT, run_cli, run_python
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ltlsynth import cli
from ltlsynth.check import bounds as B
from ltlsynth.check.certificate import Certificate, judge, verdict_sentence
from ltlsynth.check.certificate_verify import DIGEST_KEY, seal
from ltlsynth.check.run import check_policy
from ltlsynth.errors import CheckError, PolicyError
from tests.test_check_value import CORRIDOR_SPEC, fixed_policy

#: The interpreter's start and the imports of a command (torch, matplotlib) on a loaded
#: machine, on top of the time limit of the work itself (as in tests/test_limits.py).
STARTUP = 5.0
FAST = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


# ====================================================================== certificates
@pytest.fixture(scope="module")
def certs() -> dict[str, dict[str, Any]]:
    """Genuine certificates (as plain JSON) of the three kinds of rule: fixed, CS, SPRT."""
    pol = fixed_policy()
    made = {
        "cp": check_policy(pol, runs=300, threshold=0.9),
        "cs": check_policy(pol, method="cs", epsilon=0.05, threshold=0.9),
        "sprt": check_policy(pol, method="sprt", threshold=0.99, runs=400),
        "bayes": check_policy(pol, method="bayes", runs=120),
    }
    return {k: json.loads(c.to_json()) for k, c in made.items()}


def _resealed(d: dict[str, Any]) -> str:
    """The forger's move: recompute the digest after the edit."""
    return json.dumps(seal(d))


def _bits(text: str, n: int) -> np.ndarray:
    raw = np.frombuffer(base64.b64decode(text), dtype=np.uint8)
    return np.unpackbits(raw)[:n].astype(bool)


def independent_figures(c: Certificate) -> dict[str, Any]:
    """The shown figures recomputed from the counts, written here without the verifier."""
    n, k, conf = c.runs, c.bounded_satisfied, c.confidence
    assert c.replay is not None
    bounded = _bits(c.replay["bounded"], n)
    assert int(bounded.sum()) == k
    if c.method in B.FIXED_METHODS:
        iv = B.interval(k, n, conf, c.method)
        lower, upper, decision = iv.lower, iv.upper, None
    else:
        it = iter(np.concatenate([bounded, np.zeros(4096, dtype=bool)]))
        res = B.sequential(
            lambda m: np.array([next(it) for _ in range(m)]),
            method=c.method,
            confidence=conf,
            epsilon=c.epsilon,
            runs=c.replay["runs_asked"],
            threshold=c.threshold,
            indifference=c.replay["indifference"],
            batch=c.replay["batch"],
            max_runs=c.replay["max_runs"],
        )
        assert res.runs == n
        lower, upper, decision = res.interval.lower, res.interval.upper, res.decision
    if c.method == "sprt":
        judgement = (
            None
            if c.threshold is None
            else {"accept": "PASS", "reject": "FAIL"}.get(decision or "", "INCONCLUSIVE")
        )
    else:
        judgement = judge(lower, upper, c.threshold)
    return {"estimate": k / n, "lower": lower, "upper": upper, "judgement": judgement}


def _assert_shows_recomputed(c: Certificate) -> None:
    want = independent_figures(c)
    for key in ("estimate", "lower", "upper"):
        assert math.isclose(getattr(c, key), want[key], abs_tol=1e-9), key
    assert c.judgement == want["judgement"]
    assert c.sentence == verdict_sentence(c)
    rows = {r.method: r for r in c.bounds}
    for m in B.FIXED_METHODS:
        iv = B.interval(c.bounded_satisfied, c.runs, c.confidence, m)
        assert math.isclose(rows[m].lower, iv.lower, abs_tol=1e-9)
        assert math.isclose(rows[m].upper, iv.upper, abs_tol=1e-9)


def test_the_issues_false_pass_is_refused(certs: dict[str, dict[str, Any]]) -> None:
    """Breaks if 0 of N satisfied runs can be shown as P ≥ 0.99, PASS (issue 26, item 1)."""
    d = copy.deepcopy(certs["cp"])
    d.update(bounded_satisfied=0, lower=0.99, upper=1.0, estimate=0.999, judgement="PASS")
    d["threshold"] = 0.95
    for text in (json.dumps(d), _resealed(d)):
        with pytest.raises(CheckError):
            Certificate.from_json(text)
    d = copy.deepcopy(certs["cp"])
    d.update(lower=0.0, threshold=0.1 if d["lower"] > 0.1 else d["threshold"], judgement="PASS")
    with pytest.raises(CheckError):
        Certificate.from_json(_resealed(d))


def test_an_unedited_certificate_is_accepted_and_any_byte_edit_is_not(
    certs: dict[str, dict[str, Any]],
) -> None:
    """Breaks if a genuine certificate is refused, or an edit left unsealed is accepted."""
    for d in certs.values():
        c = Certificate.from_json(json.dumps(d))
        _assert_shows_recomputed(c)
        e = copy.deepcopy(d)
        e["seconds"] = e["seconds"] + 1.0  # a figure the report shows, protected by the digest
        with pytest.raises(CheckError, match="digest"):
            Certificate.from_json(json.dumps(e))
        e.pop(DIGEST_KEY)
        with pytest.raises(CheckError, match=DIGEST_KEY):
            Certificate.from_json(json.dumps(e))


def test_spec_sha_and_the_formula_must_be_those_of_the_spec_text(
    certs: dict[str, dict[str, Any]],
) -> None:
    """Breaks if spec_sha256 or the formula shown can differ from spec_text (issue 26, 1)."""
    for change in (
        {"spec_sha256": "0" * 64},
        {"formula": "F goal"},
        {"formula_unicode": "◇ goal"},
        {"aps": ["goal"]},
        {"env": "room"},
        {"spec_text": CORRIDOR_SPEC.replace("F goal", "F hole")},
    ):
        d = {**copy.deepcopy(certs["cp"]), **change}
        with pytest.raises(CheckError):
            Certificate.from_json(_resealed(d))


_FIGURES = (
    "runs", "bounded_satisfied", "estimate", "lower", "upper", "confidence", "method",
    "method_name", "stopped", "epsilon", "satisfied", "violated", "undetermined",
    "infinite_lower", "infinite_upper", "threshold", "judgement", "sprt_decision",
    "proxy_successes", "sentence", "rule", "first_hit_bins", "never_hit", "horizon",
)  # fmt: skip
_VALUES = st.one_of(
    st.integers(0, 400),
    st.floats(0, 1),
    st.none(),
    st.sampled_from(["PASS", "FAIL", "INCONCLUSIVE", "accept", "reject", "cp", "cs", "sprt",
                     "wilson", "bayes", "hoeffding", "runs", "width", "decision", "max_runs"]),
    st.text(max_size=30),
)  # fmt: skip


def _mutate(d: dict[str, Any], data: st.DataObject) -> dict[str, Any]:
    d = copy.deepcopy(d)
    for _ in range(data.draw(st.integers(1, 3))):
        where = data.draw(st.sampled_from(["field", "row", "replay", "trajectory"]))
        if where == "field":
            key = data.draw(st.sampled_from(_FIGURES))
            d[key] = data.draw(_VALUES)
        elif where == "row":
            row = data.draw(st.sampled_from(d["bounds"]))
            key = data.draw(st.sampled_from(["lower", "upper", "runs", "note", "name", "method"]))
            row[key] = data.draw(_VALUES)
        elif where == "replay":
            key = data.draw(st.sampled_from(["bounded", "satisfied", "violated", "proxy"]))
            raw = bytearray(base64.b64decode(d["replay"][key]))
            if raw:
                i = data.draw(st.integers(0, len(raw) - 1))
                raw[i] ^= 1 << data.draw(st.integers(0, 7))
            d["replay"][key] = base64.b64encode(bytes(raw)).decode()
        elif d["trajectories"]:
            t = data.draw(st.sampled_from(d["trajectories"]))
            key = data.draw(st.sampled_from(["bounded", "verdict", "run"]))
            t[key] = {"bounded": not t["bounded"], "verdict": -t["verdict"] or 1,
                      "run": t["run"] + 1}[key]  # fmt: skip
    return d


@pytest.mark.parametrize("kind", ["cp", "cs", "sprt", "bayes"])
@FAST
@given(data=st.data())
def test_mutated_figures_are_refused_or_equal_their_recomputation(
    certs: dict[str, dict[str, Any]], kind: str, data: st.DataObject
) -> None:
    """Breaks if a resealed certificate with an edited figure shows a figure its counts deny.

    Every mutation of a stated figure (bounds, estimate, judgement, counts, threshold,
    method, sentence, table rows, run-by-run outcomes, sample verdicts) is either refused,
    or leaves a certificate whose shown figures are exactly those recomputed here.
    """
    d = _mutate(certs[kind], data)
    careful = data.draw(st.booleans())  # a careful forger also rewrites the sentences
    try:
        c = Certificate.from_json(_careful_forger(d) if careful else _resealed(d))
    except CheckError as exc:
        assert "\n" not in exc.one_line()
        return
    _assert_shows_recomputed(c)


def _nudge(x: Any) -> Any:
    """A plausible other value of the same kind."""
    if isinstance(x, bool):
        return not x
    if isinstance(x, int):
        return x + 1 if x < 300 else x - 1
    if isinstance(x, float):
        return x - 0.001 if x >= 0.5 else x + 0.001
    if x in ("PASS", "FAIL", "INCONCLUSIVE"):
        return {"PASS": "INCONCLUSIVE", "FAIL": "INCONCLUSIVE", "INCONCLUSIVE": "PASS"}[x]
    if x in B.METHODS:
        return "wilson" if x != "wilson" else "cp"
    if x in ("accept", "reject"):
        return "reject" if x == "accept" else "accept"
    if x is None:
        return 0.5
    if isinstance(x, str):
        return x.replace("0", "9", 1) if "0" in x else x + " "
    if isinstance(x, list):
        return [_nudge(x[0]), *x[1:]] if x else [1]
    raise AssertionError(x)


_SHOWN = (
    "runs", "horizon", "bounded_satisfied", "estimate", "lower", "upper", "confidence",
    "method", "method_name", "stopped", "epsilon", "satisfied", "violated", "undetermined",
    "infinite_lower", "infinite_upper", "threshold", "judgement", "sprt_decision",
    "proxy_successes", "first_hit_bins",
)  # fmt: skip


def _careful_forger(d: dict[str, Any]) -> str:
    """Rewrite the derived sentence and rule to match the edited figures, then reseal."""
    from types import SimpleNamespace

    from ltlsynth.check.certificate import judgement_rule

    try:
        d["sentence"] = verdict_sentence(SimpleNamespace(**d))  # type: ignore[arg-type]
        d["rule"] = judgement_rule(d["threshold"], d["method"])
    except (TypeError, ValueError, AttributeError, KeyError):
        pass
    return _resealed(d)


@pytest.mark.parametrize("kind", ["cp", "cs", "sprt", "bayes"])
def test_each_shown_figure_edited_alone_is_refused(
    certs: dict[str, dict[str, Any]], kind: str
) -> None:
    """Breaks if any one figure the report shows can be edited (digest, sentence and rule
    rewritten to match) without the file being refused: each is recomputed on its own."""
    base = certs[kind]
    edits: list[tuple[str, dict[str, Any]]] = []
    for key in _SHOWN:
        if key == "epsilon" and kind == "cs":
            continue  # another ±ε that stops the replayed sequence at the same run is true
        d = copy.deepcopy(base)
        d[key] = _nudge(d[key])
        if key in ("satisfied", "violated"):  # keep the three counts adding up
            d["undetermined"] = d["undetermined"] - 1 if d["undetermined"] else 0
        edits.append((key, d))
    for i, row in enumerate(base["bounds"]):
        for key in ("lower", "upper", "runs", "note", "name"):
            d = copy.deepcopy(base)
            d["bounds"][i][key] = _nudge(row[key])
            edits.append((f"bounds[{i}].{key}", d))
    for i in range(min(3, len(base["trajectories"]))):
        for key in ("bounded", "verdict"):
            d = copy.deepcopy(base)
            t = d["trajectories"][i]
            t[key] = (not t["bounded"]) if key == "bounded" else (1 if t["verdict"] < 1 else 0)
            edits.append((f"trajectories[{i}].{key}", d))
    accepted = []
    for what, d in edits:
        try:
            Certificate.from_json(_careful_forger(d))
        except CheckError:
            continue
        accepted.append(what)
    assert accepted == [], accepted


def test_a_forged_certificate_that_changes_every_figure_consistently_is_refused(
    certs: dict[str, dict[str, Any]],
) -> None:
    """Breaks if counts can be raised without the run-by-run outcomes that make them."""
    d = copy.deepcopy(certs["cp"])
    n = d["runs"]
    d["bounded_satisfied"] = n
    # the forger also fixes every figure that follows from the raised count
    iv = B.interval(n, n, d["confidence"], "cp")
    d.update(estimate=1.0, lower=iv.lower, upper=iv.upper, judgement=judge(iv.lower, 1, 0.9))
    with pytest.raises(CheckError, match="count"):
        Certificate.from_json(_resealed(d))


# ====================================================================== Markdown
HOSTILE_SPEC = """env corridor
ap "<script>alert('ap')</script>" = goal
ap "*x*|[l](javascript:y)<img src=x onerror=alert(2)>" = hole
option runs = 64
option horizon = 20
formula F "<script>alert('ap')</script>" & G ! "*x*|[l](javascript:y)<img src=x onerror=alert(2)>"
"""
_MD_ALPHABET = "<>&\"'`*_[]()!#|\\~{}^$:/=\n abcxyz"


def _render_all(md: str) -> list[tuple[str, Any]]:
    from markdown_it import MarkdownIt

    out = []
    for name, parser in (
        ("commonmark", MarkdownIt("commonmark", {"html": True})),
        ("gfm-like", MarkdownIt("gfm-like", {"html": True, "linkify": False})),
    ):
        out.append((name, parser))
    return [(name, (p.render(md), p.parse(md))) for name, p in out]


def _no_raw_html(md: str, images: set[str]) -> None:
    for name, (rendered, tokens) in _render_all(md):
        stack = list(tokens)
        while stack:
            t = stack.pop()
            stack.extend(t.children or [])
            assert t.type not in ("html_inline", "html_block"), (name, t.content[:80])
            assert t.type != "link_open", (name, t.attrs)
            if t.type == "image":
                assert t.attrs.get("src") in images, (name, t.attrs)
        low = rendered.lower()
        assert (
            "<script" not in low
            and "<img src=x" not in low
            and "javascript:" not in low.replace("javascript:y", "")
        ), name


def _no_pics() -> list[Any]:
    from ltlsynth.report.plots import Picture

    names = ("automaton", "map", "training", "first_hit")
    return [Picture(n, "<b>caption</b>", None, "<i>missing</i>") for n in names]


@pytest.fixture(scope="module")
def hostile_cert() -> Certificate:
    return check_policy(fixed_policy(HOSTILE_SPEC), runs=64, threshold=0.5)


def test_report_md_renders_no_raw_html_from_spec_text(hostile_cert: Certificate) -> None:
    """Breaks if an AP name or formula reaches report.md as raw HTML (issue 26, item 3)."""
    from ltlsynth.report.render import render_markdown

    md = render_markdown(hostile_cert, _no_pics())
    _no_raw_html(md, set())
    # the text is shown as itself
    rendered = _render_all(md)[0][1][0]
    assert html.escape("<script>alert('ap')</script>", quote=False) in rendered


@FAST
@given(st.lists(st.text(alphabet=_MD_ALPHABET, max_size=40), min_size=8, max_size=8))
def test_report_md_escapes_every_text_field(hostile_cert: Certificate, texts: list[str]) -> None:
    """Breaks if any text a certificate carries (labels, paths, versions, notes, value and
    abstraction entries) can form Markdown links, images or raw HTML in report.md."""
    from dataclasses import replace

    from ltlsynth.report.plots import Picture
    from ltlsynth.report.render import render_markdown

    value = dict(hostile_cert.value or {})
    value["method"] = texts[0]
    c = replace(
        hostile_cert,
        env=texts[1],
        formula=texts[2],
        formula_unicode=texts[2],
        aps=(texts[3], texts[4]),
        policy_path=texts[5],
        spec_path=texts[6],
        versions={texts[7]: texts[0], "ltlsynth": texts[1]},
        not_established=(texts[3], texts[6]),
        created=texts[4],
        seed_stream=texts[5],
        value=value,
        abstraction={texts[7] or "k": texts[2], "sentence": texts[1]},
    )
    pics = [
        Picture("automaton", texts[3], "<svg/>"),
        Picture("map", texts[3], "<svg/>"),
        Picture("training", "t", None, texts[4]),
        Picture("first_hit", texts[5], None, texts[6]),
    ]
    _no_raw_html(render_markdown(c, pics), {"map.svg", "automaton.svg"})


# ====================================================================== maps in the policy
MAP = """name = "evil"
labels = ["goal"]
[area]
width = 10.0
height = 10.0
[[region]]
name = "g"
labels = ["goal"]
shape = "disc"
center = [9.0, 9.0]
radius = 0.5
[dynamics.actions]
left = [-1.0, 0.0]
right = [1.0, 0.0]
[dynamics.step]
distribution = "fixed"
length = 0.5
[start]
point = [1.0, 1.0]
"""
MAP_SPEC = 'env "evil.toml"\noption runs = 50\noption horizon = 5\nformula F goal\n'


@pytest.fixture(scope="module")
def map_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A policy trained on a map file next to its spec (a one-cycle run)."""
    d = tmp_path_factory.mktemp("map")
    (d / "evil.toml").write_text(MAP)
    (d / "s.ltl").write_text(MAP_SPEC)
    r = CliRunner().invoke(
        cli.main,
        ["synth", str(d / "s.ltl"), "-o", str(d / "p.pt"), "-q", "--cycles", "1", "--hidden", "4"],
    )
    assert (d / "p.pt").exists(), r.output
    return d / "p.pt"


def _check_json(policy: Path, cwd: Path, monkeypatch: Any) -> dict[str, Any]:
    """`ltlsynth check POLICY --json` run from the folder ``cwd``."""
    monkeypatch.chdir(cwd)
    r = CliRunner().invoke(cli.main, ["check", str(policy), "--json", "-q"])
    assert r.exit_code in (0, 3, 4), r.output
    return {"cert": json.loads(r.stdout), "stderr": r.stderr}


def test_a_map_policy_checks_the_map_it_carries(
    map_policy: Path, tmp_path: Path, monkeypatch: Any
) -> None:
    """Breaks if editing the map file, or a same-named map in the current folder, changes
    the check of a policy (issue 26, item 2): the policy's own map is simulated, and a
    differing file is reported."""
    from ltlsynth.policyfile import load_policy

    pol = load_policy(map_policy)
    assert pol.env_map is not None and pol.env_map["text"] == MAP
    before = _check_json(map_policy, tmp_path, monkeypatch)
    assert before["cert"]["env_map"]["sha256"] == pol.env_map["sha256"]
    goal_at_start = MAP.replace("center = [9.0, 9.0]", "center = [1.0, 1.0]")
    (map_policy.parent / "evil.toml").write_text(goal_at_start)
    (tmp_path / "evil.toml").write_text(goal_at_start)
    try:
        after = _check_json(map_policy, tmp_path, monkeypatch)
    finally:
        (map_policy.parent / "evil.toml").write_text(MAP)
    for key in ("bounded_satisfied", "lower", "upper", "judgement"):
        assert after["cert"][key] == before["cert"][key], key
    assert "differs from the map inside the policy" in after["stderr"]
    assert any("differs from the map inside" in s for s in after["cert"]["not_established"])


def test_a_map_policy_without_its_map_or_with_an_edited_map_is_refused(
    map_policy: Path, tmp_path: Path
) -> None:
    """Breaks if a map policy loads without the map it was trained on, or with another."""
    import torch

    from ltlsynth.policyfile import load_policy, write_torch_atomic
    from ltlsynth.policyfile.integrity import seal as seal_policy

    d = torch.load(map_policy, weights_only=True)
    d.pop("integrity")
    gone = {k: v for k, v in d.items() if k != "env_map"}
    edited = {**d, "env_map": {**d["env_map"], "text": d["env_map"]["text"] + "\n# x\n"}}
    for name, content in (("gone", gone), ("edited", edited)):
        path = tmp_path / f"{name}.pt"
        write_torch_atomic(seal_policy(content), path)
        with pytest.raises(PolicyError, match="map"):
            load_policy(path)


_OPENED: list[str] = []
_WATCH: set[str] = set()


def _audit(event: str, args: tuple[Any, ...]) -> None:
    if event == "open" and _WATCH and args and str(args[0]) in _WATCH:
        _OPENED.append(str(args[0]))
        raise PermissionError(f"test: {args[0]} must not be opened")


sys.addaudithook(_audit)


def test_report_never_opens_a_path_named_in_a_certificate(
    certs: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    """Breaks if `report` opens the map a certificate's spec text names (issue 26, item 8).

    An audit hook watches every open() of the process for that path (and refuses it).
    """
    import hashlib

    target = tmp_path / "map.toml"
    target.write_text(MAP)
    d = copy.deepcopy(certs["cp"])
    text = d["spec_text"].replace("env corridor", f'env "{target}"')
    d.update(spec_text=text, env=str(target), spec_sha256=hashlib.sha256(text.encode()).hexdigest())
    cert = tmp_path / "c.json"
    cert.write_text(_resealed(d))
    _WATCH.add(str(target))
    try:
        r = CliRunner().invoke(cli.main, ["report", str(cert), "-o", str(tmp_path / "r")])
    finally:
        _WATCH.clear()
    assert r.exit_code == 0, r.output
    assert _OPENED == []
    assert (tmp_path / "r" / "report.md").exists()


# ====================================================================== policy archives
def _central(raw: bytes) -> tuple[int, int, list[bytes]]:
    """The central directory of a zip without a comment: its offset, and its records."""
    eocd = raw.rindex(b"PK\x05\x06")
    _, _, _, _, count, _size, offset, _ = struct.unpack("<4s4H2LH", raw[eocd : eocd + 22])
    records, pos = [], offset
    for _ in range(count):
        n, m, k = struct.unpack("<3H", raw[pos + 28 : pos + 34])
        records.append(raw[pos : pos + 46 + n + m + k])
        pos += 46 + n + m + k
    return offset, eocd, records


def _rebuild(raw: bytes, records: list[bytes]) -> bytes:
    offset, _, _ = _central(raw)
    body = raw[:offset]
    cd = b"".join(records)
    eocd = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(records), len(records), len(cd),
                       len(body), 0)  # fmt: skip
    return body + cd + eocd


def _renamed(record: bytes, name: str) -> bytes:
    n = struct.unpack("<H", record[28:30])[0]
    new = name.encode()
    head = record[:28] + struct.pack("<H", len(new)) + record[30:46]
    return head + new + record[46 + n :]


def _bombs(policy: Path, tmp: Path) -> dict[str, Path]:
    """Hostile archives built from a genuine policy in a few milliseconds each."""
    raw = policy.read_bytes()
    _, _, recs = _central(raw)
    names = [r[46 : 46 + struct.unpack("<H", r[28:30])[0]].decode() for r in recs]
    data0 = recs[names.index("archive/data/0")]
    k = sum(1 for nm in names if nm.startswith("archive/data/"))
    out: dict[str, Path] = {}
    # 11 directory entries pointing at one entry (the issue's 44 GiB declared)
    dup = recs + [_renamed(data0, f"archive/data/{k + i}") for i in range(11)]
    out["duplicate entries"] = tmp / "dup.pt"
    out["duplicate entries"].write_bytes(_rebuild(raw, dup))
    # one entry declaring 4 GiB (sizes patched in the directory)
    big = bytearray(data0)
    big[20:28] = struct.pack("<2L", 0xFFFF0000, 0xFFFF0000)
    out["huge declared size"] = tmp / "big.pt"
    out["huge declared size"].write_bytes(
        _rebuild(raw, [bytes(big) if r is data0 else r for r in recs])
    )
    # a real 512 MiB stored entry of zeros, written sparse (a hole on disk)
    sparse = tmp / "sparse.pt"
    with zipfile.ZipFile(policy) as src, zipfile.ZipFile(sparse, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, src.read(info))
    raw2 = sparse.read_bytes()
    offset, _, recs2 = _central(raw2)
    size = 512 << 20
    name = f"archive/data/{k}".encode()
    local = struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, 0, 0, 0, 0, size, size, len(name), 0)
    with open(sparse, "r+b") as fh:
        fh.truncate(offset)
        fh.seek(offset)
        fh.write(local + name)
        fh.seek(size, 1)  # the hole
        cd_at = fh.tell()
        import zlib

        crc = zlib.crc32(b"")  # the CRC is never reached: the size limits refuse it first
        rec = struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, 0, 0, 0, crc, size, size,
                          len(name), 0, 0, 0, 0, 0, offset) + name  # fmt: skip
        cd = b"".join(recs2) + rec
        fh.write(cd)
        fh.write(struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(recs2) + 1, len(recs2) + 1,
                             len(cd), cd_at, 0))  # fmt: skip
    out["sparse large entry"] = sparse
    # an extra entry, and a compressed one
    extra = tmp / "extra.pt"
    with zipfile.ZipFile(policy) as src, zipfile.ZipFile(extra, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, src.read(info))
        dst.writestr("archive/payload.bin", b"\0" * 1000)
    out["extra entry"] = extra
    deflated = tmp / "deflated.pt"
    with zipfile.ZipFile(policy) as src, zipfile.ZipFile(deflated, "w") as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info), compress_type=zipfile.ZIP_DEFLATED)
    out["compressed entries"] = deflated
    return out


@pytest.fixture(scope="module")
def plain_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ltlsynth.policyfile import save_policy

    p = tmp_path_factory.mktemp("pol") / "p.pt"
    save_policy(fixed_policy(), p)
    return p


def test_zip_bombs_are_refused_from_the_directory(plain_policy: Path, tmp_path: Path) -> None:
    """Breaks if a policy archive with extra, duplicate, huge or compressed entries is read
    (issue 26, item 4): each is refused in one line, in well under 10 s and 2 GB."""
    from ltlsynth.policyfile import load_policy

    load_policy(plain_policy)  # the genuine file loads
    bombs = _bombs(plain_policy, tmp_path)
    timed = run_python(_TIMED_LOAD + repr([str(p) for p in bombs.values()]) + ")")
    assert timed.returncode == 0, timed.stderr[-800:]
    for what, line in zip(bombs, timed.stdout.strip().splitlines(), strict=True):
        seconds, message = line.split(" ", 1)
        assert float(seconds) < 2.0, (what, seconds)  # CPU s, in a child under the 2 GB limit
        assert "not a readable ltlsynth file" in message, (what, message)
    r = CliRunner().invoke(cli.main, ["check", str(bombs["duplicate entries"]), "-q"])
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 2 and len(lines) == 1 and "overlaps" in lines[0], r.output


_TIMED_LOAD = """
import time
from ltlsynth.errors import PolicyError
from ltlsynth.policyfile import load_policy
def timed(paths):
    for p in paths:
        t = time.process_time()
        try:
            load_policy(p)
            message = "LOADED"
        except PolicyError as exc:
            message = exc.one_line()
        print(f"{time.process_time() - t:.3f} {message}")
timed("""


def test_an_unreferenced_tensor_entry_is_refused(plain_policy: Path, tmp_path: Path) -> None:
    """Breaks if an archive entry torch.load never reads rides along in a loaded policy."""
    from ltlsynth.policyfile import load_policy

    path = tmp_path / "extra-tensor.pt"
    with zipfile.ZipFile(plain_policy) as src, zipfile.ZipFile(path, "w") as dst:
        infos = src.infolist()
        k = sum(1 for i in infos if i.filename.startswith("archive/data/"))
        for info in infos:
            dst.writestr(info, src.read(info))
        dst.writestr(f"archive/data/{k}", b"\0" * 64)
    with pytest.raises(PolicyError, match="tensor entries"):
        load_policy(path)


# ====================================================================== sizes and tracebacks
@pytest.fixture(scope="module")
def cp_policy_file(plain_policy: Path) -> Path:
    return plain_policy


def _spec() -> str:
    from ltlsynth.spec import find_spec_file

    return find_spec_file("corridor_avoid_until")


REPRODUCERS = [
    ["sweep", "SPEC", "--seeds", "0..1000000000"],
    ["sweep", "SPEC", "--seeds", "0..99999999999999999999"],
    ["sweep", "SPEC", "--set", "hidden=nan"],
    ["sweep", "SPEC", "--set", "hidden=1e999"],
    ["sweep", "SPEC", "--set", "gamma=nan"],
    ["sweep", "SPEC", "--set", "hidden=-1"],
    ["sweep", "SPEC", "--seeds", "١٢"],
    ["sweep", "SPEC", "-o", "/proc/x"],
    ["bench", "table1", "--seeds", "1000000000000"],
    ["bench", "table1", "-o", "/proc/x.md"],
    ["bench", "table1", "--json", "/proc/x.json"],
    ["bench", "table1", "--methods", ","],
    ["check", "POLICY", "--seed", "99999999999999999999999", "-o", "d"],
    ["check", "POLICY", "--runs", "1000000000000"],
    ["check", "POLICY", "--workers", "1000"],
    ["check", "POLICY", "-o", "/proc/x"],
    ["check", "POLICY", "--json", "-o", "/proc/x.json"],
]

_REPRODUCE = """
import json, os, sys, time
from click.testing import CliRunner
from ltlsynth import cli
os.chdir(sys.argv[1])
out = []
for args in json.loads(sys.argv[2]):
    t = time.process_time()
    r = CliRunner().invoke(cli.main, args)
    out.append({"args": args, "code": r.exit_code, "stderr": r.stderr,
                "exception": type(r.exception).__name__ if r.exception else None,
                "seconds": time.process_time() - t})
print(json.dumps(out))
"""


def test_the_issues_reproducers_exit_2_in_one_line(cp_policy_file: Path, tmp_path: Path) -> None:
    """Breaks if a reproducer of issue 26 items 5-8 gives a traceback, exit 1, or starts work.

    All run in one child under the 2 GB limit (one interpreter start for the lot); each must
    exit 2 with exactly one line on stderr within the time limit.
    """
    subst = {"SPEC": _spec(), "POLICY": str(cp_policy_file)}
    cases = [[subst.get(a, a) for a in args] for args in REPRODUCERS]
    code = _REPRODUCE.replace("sys.argv[1]", repr(str(tmp_path)))
    code = code.replace("sys.argv[2]", repr(json.dumps(cases)))
    r = run_python(code, time_limit=300)
    assert r.returncode == 0, r.stderr[-1500:]
    for res in json.loads(r.stdout.strip().splitlines()[-1]):
        lines = res["stderr"].strip().splitlines()
        what = (res["args"], res["code"], res["exception"], res["stderr"][-300:])
        assert res["code"] == 2 and res["exception"] == "SystemExit", what
        assert len(lines) == 1 and lines[0].startswith("ltlsynth: error: "), what
        assert res["seconds"] < TIME_LIMIT, what
    assert not (tmp_path / "d").exists() and not (tmp_path / "sweep").exists()


def test_check_into_a_folder_with_a_report_asks_for_force(
    cp_policy_file: Path, tmp_path: Path
) -> None:
    """Breaks if `check -o DIR` silently replaces a user's certificate.json (issue 26, 8)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "certificate.json").write_text("mine")
    args = ["check", str(cp_policy_file), "--runs", "20", "-q", "-o", str(out)]
    r = CliRunner().invoke(cli.main, args)
    assert r.exit_code == 2 and "--force" in r.output
    assert (out / "certificate.json").read_text() == "mine"
    r = CliRunner().invoke(cli.main, [*args, "--force"])
    assert r.exit_code == 0, r.output
    Certificate.load(out / "certificate.json")


def test_a_48_mb_certificate_is_refused_quickly(
    certs: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    """Breaks if `report` on 200 trajectories × 20 000 points (48 MB) hangs or blows up."""
    d = copy.deepcopy(certs["cp"])
    d["trajectories"] = []
    d.pop(DIGEST_KEY)
    head = json.dumps(d)[:-1]
    point = "[12.34,5.67]"
    traj = '{"run":0,"points":[' + ",".join([point] * 20_000) + '],"bounded":true,' \
        '"verdict":0,"first_hit":-1}'  # fmt: skip
    path = tmp_path / "big.json"
    with open(path, "w") as fh:
        fh.write(
            head.replace('"trajectories": []', '"trajectories": [' + ",".join([traj] * 200) + "]")
        )
        fh.write(f', "{DIGEST_KEY}": "0"}}')
    assert path.stat().st_size > 40e6
    o = run_cli(["report", str(path), "-o", str(tmp_path / "r")], tmp_path)
    assert o.refused_cleanly(), o.explain()
    assert "refused unread" in o.stderr and o.seconds < TIME_LIMIT + STARTUP


def test_a_certificate_at_the_points_limit_is_refused_or_rendered_quickly(
    certs: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    """Breaks if the total-points bound is missing, or a report at the bound is slow."""
    d = copy.deepcopy(certs["cp"])
    trajs = d["trajectories"]
    assert trajs
    per = 100_000 // len(trajs)
    for t in trajs:
        t["points"] = [[0.5 + (i % 97) * 0.1] for i in range(per)]
    import time

    from ltlsynth.report.render import write_report

    start = time.process_time()  # CPU time: a loaded machine does not fail it
    write_report(Certificate.from_json(_resealed(d)), tmp_path / "r")
    assert time.process_time() - start < TIME_LIMIT
    trajs[0]["points"] += [[1.0]] * (100_000 - per * len(trajs) + 1)  # one past the bound
    with pytest.raises(CheckError, match="points"):
        Certificate.from_json(_resealed(d))


def test_autfilt_refuses_a_57_mb_hoa_quickly(tmp_path: Path) -> None:
    """Breaks if `autfilt` reads a HOA of 100 000 states and 4 M edges (issue 26, item 5)."""
    path = tmp_path / "big.hoa"
    n, per = 100_000, 40
    with open(path, "w") as fh:
        fh.write(f'HOA: v1\nStates: {n}\nStart: 0\nAP: 1 "a"\nAcceptance: 1 Inf(0)\n--BODY--\n')
        block = "".join(f"[0] {j} {{0}}\n" for j in range(per))
        for q in range(n):
            fh.write(f"State: {q}\n{block}")
        fh.write("--END--\n")
    assert path.stat().st_size > 40e6
    for args, stdin in (([str(path)], None), ([], path.read_text())):
        o = run_cli(["autfilt", *args], tmp_path, stdin=stdin)
        assert o.refused_cleanly(), o.explain()
        assert o.seconds < TIME_LIMIT + STARTUP


def test_the_hoa_reader_bounds_edges_before_the_text_limit(monkeypatch: Any) -> None:
    """Breaks if one automaton may hold more edges than MAX_HOA_EDGES."""
    from ltlsynth.automata import hoa
    from ltlsynth.errors import ParseError

    assert hoa.MAX_HOA_EDGES * len("[t] 0\n") < hoa.MAX_HOA_CHARS  # the edge bound bites
    monkeypatch.setattr(hoa, "MAX_HOA_EDGES", 2_000)  # the same check, on a smaller file
    n = hoa.MAX_HOA_EDGES + 1
    text = "HOA: v1\nStates: 1\nStart: 0\nAP: 0\nAcceptance: 0 t\n--BODY--\nState: 0\n"
    text += "[t] 0\n" * n + "--END--\n"
    assert len(text) < hoa.MAX_HOA_CHARS
    with pytest.raises(ParseError, match="edges"):
        hoa.read_hoa(text)


@FAST
@given(
    st.one_of(
        st.text(max_size=30),
        st.tuples(st.integers(0, 10**25), st.integers(0, 10**25)).map(lambda t: f"{t[0]}..{t[1]}"),
        st.lists(st.integers(-5, 2**64), max_size=6).map(lambda xs: ",".join(map(str, xs))),
        st.text(alphabet="0123456789١٢٣..,", max_size=20),
    )
)
def test_seed_lists_are_bounded_ascii_and_in_range(text: str) -> None:
    """Breaks if --seeds accepts non-ASCII digits, a seed past 2^63-1 or too many seeds, or
    raises anything but SweepError (MemoryError, OverflowError)."""
    from ltlsynth.sweep import MAX_JOBS, MAX_SEED, SweepError, parse_seeds

    try:
        seeds = parse_seeds(text)
    except SweepError:
        return
    assert text.replace(",", "").replace(".", "").replace(" ", "").isascii()
    assert 0 < len(seeds) <= MAX_JOBS and all(0 <= s <= MAX_SEED for s in seeds)


@FAST
@given(
    st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.sampled_from(["nan", "NaN", "inf", "-Infinity", "1e999", "-1e999", "1e308", "१"]),
        st.integers(-(10**20), 10**20).map(str),
        st.text(max_size=12),
    )
)
def test_set_values_are_finite_numbers_or_names(text: str) -> None:
    """Breaks if a --set value can be NaN, infinite, huge or odd text (JSON ValueError)."""
    from ltlsynth.sweep import SweepError, _value

    try:
        v = _value(text)
    except SweepError:
        return
    if isinstance(v, float):
        assert math.isfinite(v)
    if isinstance(v, int) and not isinstance(v, bool):
        assert abs(v) <= 10**9
    json.dumps(v, allow_nan=False)


@FAST
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["duplicate", "rename", "compress", "size", "offset"]),
            st.integers(0, 10_000),
            st.text(alphabet="abc/._-0123456789", min_size=1, max_size=12),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_edited_archive_directories_are_refused(
    plain_policy: Path, tmp_path_factory: pytest.TempPathFactory, ops: list[Any]
) -> None:
    """Breaks if an edit of a policy archive's central directory (an added, renamed,
    compressed, resized or moved entry) loads, or fails with anything but PolicyError."""
    from ltlsynth.policyfile import load_policy

    raw = plain_policy.read_bytes()
    _, _, recs = _central(raw)
    for op, i, text in ops:
        j = i % len(recs)
        r = bytearray(recs[j])
        if op == "duplicate":
            recs.append(_renamed(bytes(r), f"archive/data/{len(recs) + i}"))
        elif op == "rename":
            recs[j] = _renamed(bytes(r), f"archive/{text}")
        elif op == "compress":
            r[10:12] = struct.pack("<H", 8)
            recs[j] = bytes(r)
        elif op == "size":
            size = min((i + 1) << 20, 0xFFFF0000)
            r[20:28] = struct.pack("<2L", size, size)
            recs[j] = bytes(r)
        else:
            r[42:46] = struct.pack(
                "<L", (struct.unpack("<L", bytes(r[42:46]))[0] + i + 1) % len(raw)
            )
            recs[j] = bytes(r)
    path = tmp_path_factory.mktemp("dir") / "p.pt"
    path.write_bytes(_rebuild(raw, recs))
    try:
        load_policy(path)
    except PolicyError as exc:
        assert "\n" not in exc.one_line()
        return
    # an edit may leave the directory as torch wrote it (a rename to the same name): then
    # the file must be the genuine one
    assert path.read_bytes() == raw


def test_the_largest_seed_gives_a_certificate_report_reads() -> None:
    """Breaks if a seed the command line accepts (< 2^63) writes a certificate that a
    reader refuses (issue 26, item 7)."""
    c = check_policy(fixed_policy(), runs=20, seed=2**63 - 1)
    assert Certificate.from_json(c.to_json()).seed == 2**63 - 1
    r = CliRunner().invoke(cli.main, ["check", "x.pt", "--seed", str(2**63)])
    assert r.exit_code == 2 and "9223372036854775807" in r.stderr, r.output
