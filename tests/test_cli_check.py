"""``ltlsynth check`` and ``ltlsynth report``: output, exit codes, refusals, written files."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from pathlib import Path

import pytest
import torch
from click.testing import CliRunner

from ltlsynth.check.certificate import Certificate
from ltlsynth.cli import main
from ltlsynth.cli.check_cmd import EXIT_FAIL, EXIT_INCONCLUSIVE
from ltlsynth.policyfile import save_policy
from ltlsynth.synth.policy import FORMAT, FORMAT_VERSION
from tests.test_check_value import CORRIDOR_SPEC, fixed_policy

REPORT_FILES = {"certificate.json", "report.html", "report.md", "map.svg", "first_hit.svg"}


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pol") / "corridor.policy.pt"
    save_policy(fixed_policy(), path)
    return path


def _invoke(*args: str):
    return CliRunner().invoke(main, list(args))


def test_json_has_the_headline_fields(policy_file: Path) -> None:
    """Catches a --json certificate missing a field the issue names, or an inconsistent one."""
    r = _invoke("check", str(policy_file), "--runs", "256", "--json", "-q")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for key in (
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
    ):
        assert key in d, key
    assert d["runs"] == 256 and d["horizon"] == 20 and d["method"] == "cp"
    assert d["estimate"] == d["bounded_satisfied"] / 256
    assert d["satisfied"] + d["violated"] + d["undetermined"] == 256
    assert d["policy_sha256"] and len(d["policy_sha256"]) == 64


def test_same_seed_same_certificate_other_seed_other_runs(policy_file: Path) -> None:
    """Catches a check that is not reproducible from its seed."""
    a = json.loads(_invoke("check", str(policy_file), "--runs", "300", "--json").stdout)
    b = json.loads(_invoke("check", str(policy_file), "--runs", "300", "--json").stdout)
    c = json.loads(
        _invoke("check", str(policy_file), "--runs", "300", "--seed", "77", "--json").stdout
    )
    keys = ("bounded_satisfied", "violated", "trajectories", "value")
    assert all(a[k] == b[k] for k in keys)
    assert a["trajectories"] != c["trajectories"]


def test_exit_status_follows_the_judgement(policy_file: Path) -> None:
    """Catches an exit status that does not say PASS / FAIL / INCONCLUSIVE.

    θ is placed below, inside and above the interval of the same (seeded) check.
    """
    # a budget of cells only: the sound figure, and so which figure leads, is the same in
    # every call below whatever the machine's speed
    base = ["check", str(policy_file), "--runs", "400", "-q", "--sound-budget", "1500,86400"]
    d = json.loads(_invoke(*base, "--json").stdout)
    lo, hi = d["lower"], d["upper"]
    assert hi < 1.0  # some runs fail, so each case below exists
    for theta, code, word, bound in (
        (max(0.0, lo - 0.01), 0, "PASS", f"≥ {lo:.4f}"),
        ((lo + hi) / 2, EXIT_INCONCLUSIVE, "INCONCLUSIVE", f"∈ [{lo:.4f}, {hi:.4f}]"),
        (min(1.0, hi + 0.001), EXIT_FAIL, "FAIL", f"≤ {hi:.4f}"),
    ):
        r = _invoke(*base, "--threshold", f"{theta:.6f}")
        assert r.exit_code == code, r.output
        assert f"judgement: {word}" in r.stdout
        # the sound figure leads where it says something (else the bounded sentence); the
        # bounded sentence states the bound the judgement rests on
        first = r.stdout.splitlines()[0]
        bounded = f"H-bounded (the first 20 steps only): P(φ within 20 steps) {bound}"
        if d["headline"] == "sound":
            assert first.startswith("P(φ) ")
        else:
            assert first.startswith(bounded), first
        assert f"{bounded} with confidence 0.9" in r.stdout


def test_sprt_stops_early_and_decides(policy_file: Path) -> None:
    """Catches the SPRT not stopping before a fixed-size check would (p far from θ)."""
    r = _invoke("check", str(policy_file), "--method", "sprt", "--threshold", "0.5", "--json")
    d = json.loads(r.stdout)
    assert r.exit_code == 0 and d["judgement"] == "PASS" and d["stopped"] == "decision"
    assert d["runs"] < 200  # the spec's fixed size is 200


def test_epsilon_with_the_confidence_sequence_stops_at_its_width(policy_file: Path) -> None:
    """Catches --epsilon being ignored by the confidence sequence."""
    r = _invoke("check", str(policy_file), "--method", "cs", "--epsilon", "0.05", "--json")
    d = json.loads(r.stdout)
    assert r.exit_code == 0, r.output
    assert d["stopped"] == "width" and d["upper"] - d["lower"] <= 0.1


def test_output_folder_holds_the_report_and_report_renders_it_again(
    policy_file: Path, tmp_path: Path
) -> None:
    """Catches a missing report file, or `report` not rendering the certificate again."""
    out = tmp_path / "rep"
    r = _invoke("check", str(policy_file), "--runs", "128", "-o", str(out), "-q")
    assert r.exit_code == 0, r.output
    assert {p.name for p in out.iterdir()} >= REPORT_FILES
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left
    cert = Certificate.load(out / "certificate.json")
    again = tmp_path / "again"
    r2 = _invoke("report", str(out / "certificate.json"), "-o", str(again))
    assert r2.exit_code == 0, r2.output
    assert Certificate.load(again / "certificate.json") == cert
    assert cert.sentence in (again / "report.md").read_text()


class Evil:
    """Unpickling this creates a file: proof that code ran."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


def test_a_malicious_pickle_is_refused_and_does_not_run(tmp_path: Path) -> None:
    """Catches a check that unpickles a stranger's objects (the payload would create a file)."""
    witness = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    torch.save({"format": FORMAT, "format_version": FORMAT_VERSION, "x": Evil(str(witness))}, evil)
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(Evil(str(witness))))
    for path in (evil, raw):
        out = tmp_path / f"out-{path.stem}"
        r = _invoke("check", str(path), "-o", str(out))
        assert r.exit_code == 2
        assert r.stderr.count("\n") == 1 and "ltlsynth: error:" in r.stderr
        assert not witness.exists()
        assert not out.exists()


def test_truncated_and_foreign_files_are_refused(policy_file: Path, tmp_path: Path) -> None:
    """Catches a traceback or a partial report on a file that is not a whole policy."""
    data = policy_file.read_bytes()
    cut = tmp_path / "cut.pt"
    cut.write_bytes(data[: len(data) // 2])
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    text = tmp_path / "text.pt"
    text.write_text("hello")
    for path in (cut, foreign, text, tmp_path / "missing.pt"):
        r = _invoke("check", str(path), "--json")
        assert r.exit_code == 2, (path, r.output)
        assert r.stdout == "" and r.stderr.count("\n") == 1


def test_a_policy_whose_environment_is_code_is_refused(tmp_path: Path) -> None:
    """Catches a policy file making the checker import a module it names."""
    pol = fixed_policy()
    pol.spec_text = CORRIDOR_SPEC.replace("env corridor", "env ltlsynth.envs.tasks:Corridor")
    pol.spec_sha256 = hashlib.sha256(pol.spec_text.encode()).hexdigest()
    path = tmp_path / "code.pt"
    save_policy(pol, path)
    r = _invoke("check", str(path))
    assert r.exit_code == 2 and "--trust-env-module ltlsynth.envs.tasks" in r.stderr
    r2 = _invoke(
        "check", str(path), "--trust-env-module", "ltlsynth.envs.tasks", "--runs", "64", "-q"
    )
    assert r2.exit_code == 0, r2.output


def test_bad_options_exit_2(policy_file: Path) -> None:
    """Catches contradictory or out-of-range options being accepted."""
    for args in (
        ["--runs", "10", "--epsilon", "0.1"],
        ["--confidence", "1"],
        ["--method", "sprt"],  # no threshold
        ["--threshold", "2"],
    ):
        r = _invoke("check", str(policy_file), *args)
        assert r.exit_code == 2, (args, r.output)


def test_report_refuses_a_non_certificate(tmp_path: Path) -> None:
    """Catches `report` crashing on a file that is not a certificate."""
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "ltlsynth-certificate", "schema_version": 1}))
    r = _invoke("report", str(bad), "-o", str(tmp_path / "r"))
    assert r.exit_code == 2 and "malformed certificate" in r.stderr
    assert not (tmp_path / "r" / "report.html").exists()


def test_abstraction_samples_reach_the_abstraction_and_need_a_cell(policy_file: Path) -> None:
    """Catches --abstraction-samples being ignored, or accepted without --abstraction."""
    r = _invoke(
        "check", str(policy_file), "--runs", "64", "--abstraction", "1",
        "--abstraction-samples", "3", "--json", "-q",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["abstraction"]["samples"] == 3
    r = _invoke("check", str(policy_file), "--abstraction-samples", "3")
    assert r.exit_code == 2 and "--abstraction" in r.output
