"""``ltlsynth synth`` and ``ltlsynth run``: JSON summary, bad specs, kill -9 and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import torch
from click.testing import CliRunner

from ltlsynth.cli import main
from ltlsynth.policyfile import load_policy, read_torch_dict

SPEC = """\
# corridor, reach the goal and never fall into the hole
env corridor
option seed = 4
option episode_length = 30
option horizon = 40
option runs = 200
formula
  F goal & G !hole
"""

FAST = ["--cycles", "3", "--episodes", "4", "--hidden", "8", "--epochs", "10"]


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    p = tmp_path / "corridor.ltl"
    p.write_text(SPEC)
    return p


def test_synth_json_summary_and_policy(spec: Path, tmp_path: Path) -> None:
    out = tmp_path / "policy.pt"
    r = CliRunner().invoke(main, ["synth", str(spec), "-o", str(out), "--json", *FAST])
    assert r.exit_code == 0, r.output + r.stderr
    summary = json.loads(r.stdout)
    assert {"samples", "cycles", "seconds", "value_s0", "success_rate"} <= set(summary)
    assert summary["cycles"] <= 3 and summary["samples"] > 0
    assert "cycle   1/3" in r.stderr  # progress on stderr
    pol = load_policy(out)
    assert pol.spec_text == SPEC and len(pol.history) == summary["cycles"]
    assert pol.env_ref == "corridor"
    assert not Path(str(out) + ".ckpt").exists()


def test_run_reports_an_interval(spec: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.pt"
    r = CliRunner().invoke(main, ["run", str(spec), "-o", str(out), "--json", "-q", *FAST])
    assert r.exit_code == 0, r.output + r.stderr
    rep = json.loads(r.stdout)
    chk = rep["check"]
    assert chk["runs"] == 200 and chk["method"] == "cp"
    assert 0.0 <= chk["lower"] <= chk["estimate"] <= chk["upper"] <= 1.0
    assert (Path(rep["report"]) / "report.html").is_file()
    r2 = CliRunner().invoke(main, ["run", str(spec), "-o", str(out), "-q", *FAST])
    assert "Clopper–Pearson" in r2.stdout and "report: " in r2.stdout


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("env nowhere\nformula\n  F goal\n", "nowhere"),
        ("env corridor\nformula\n  F (goal &\n", "corridor.ltl"),
        ("env corridor\nformula\n  F lava\n", "lava"),
        ("env corridor\noption discount = 1\nformula\n  F goal\n", "discount"),
    ],
)
def test_bad_spec_exits_2_with_one_line_and_writes_nothing(
    tmp_path: Path, text: str, needle: str
) -> None:
    spec = tmp_path / "corridor.ltl"
    spec.write_text(text)
    out = tmp_path / "policy.pt"
    r = CliRunner().invoke(main, ["synth", str(spec), "-o", str(out)])
    assert r.exit_code == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("ltlsynth: error")]
    assert len(lines) == 1 and needle in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corridor.ltl"]


def test_missing_spec_and_bad_checkpoint(spec: Path, tmp_path: Path) -> None:
    r = CliRunner().invoke(main, ["synth", str(tmp_path / "nope.ltl")])
    assert r.exit_code == 2 and "no such spec file" in r.stderr
    bad = tmp_path / "bad.ckpt"
    torch.save({"format": "something"}, bad)
    r = CliRunner().invoke(main, ["synth", str(spec), "--resume", str(bad)])
    assert r.exit_code == 2 and "checkpoint" in r.stderr


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return dict(torch.load(path, weights_only=True)["weights"])


def test_kill_9_then_resume_finishes_with_the_same_policy(spec: Path, tmp_path: Path) -> None:
    args = ["--cycles", "8", "--episodes", "16", "--hidden", "16", "--epochs", "60", "-q"]
    out = tmp_path / "killed.pt"
    ckpt = Path(str(out) + ".ckpt")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "ltlsynth", "synth", str(spec), "-o", str(out), *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        assert ckpt.exists(), "no checkpoint appeared"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not out.exists()  # the policy is only written, atomically, at the end
    snap = read_torch_dict(ckpt)  # whole, loadable
    done_cycles = snap["trainer"]["cycle"]
    assert done_cycles >= 1
    r = CliRunner().invoke(
        main, ["synth", str(spec), "-o", str(out), "--resume", str(ckpt), "--json"]
    )
    assert r.exit_code == 0, r.output + r.stderr
    resumed = json.loads(r.stdout)
    assert not ckpt.exists()
    load_policy(out)
    ref = tmp_path / "ref.pt"
    r = CliRunner().invoke(main, ["synth", str(spec), "-o", str(ref), "--json", *args])
    assert r.exit_code == 0
    full = json.loads(r.stdout)
    assert resumed["cycles"] == full["cycles"] and resumed["samples"] == full["samples"]
    wa, wb = _weights(out), _weights(ref)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_count_based_exploration_cells_follow_the_map_moves() -> None:
    from ltlsynth.pipeline import lcnfq_config
    from ltlsynth.spec import load_spec

    specs = Path(__file__).resolve().parent.parent / "specs"
    # The Mars maps move at most 2 km: cells of two moves, the benchmark's setting.
    assert lcnfq_config(load_spec(specs / "mars_exp1.ltl")).explore_counts == 4.0
    # The exact small tasks are not maps: no counts unless asked for.
    assert lcnfq_config(load_spec(specs / "room_reach_avoid.ltl")).explore_counts is None
    cfg = lcnfq_config(load_spec(specs / "room_reach_avoid.ltl"), explore_counts=0.5)
    assert cfg.explore_counts == 0.5


def test_missed_threshold_warns_and_exits_3_unless_allowed(tmp_path: Path) -> None:
    """Episodes of one step never reach the goal (4 cells away): threshold 0.5 is missed."""
    spec = tmp_path / "hard.ltl"
    text = SPEC.replace("option runs = 200", "option threshold = 0.5")
    spec.write_text(text.replace("option episode_length = 30", "option episode_length = 1"))
    out = tmp_path / "p.pt"
    r = CliRunner().invoke(main, ["synth", str(spec), "-o", str(out), "-q", *FAST])
    assert r.exit_code == 3, r.output
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("ltlsynth: warning")]
    assert len(warn) == 1 and "misses the threshold 0.5" in warn[0]
    assert "never reached during exploration" in warn[0]
    assert out.exists()  # the policy is still written, for inspection
    r = CliRunner().invoke(main, ["synth", str(spec), "-o", str(out), "-q", "--allow-fail", *FAST])
    assert r.exit_code == 0 and "misses the threshold" in r.stderr


def test_no_success_at_all_is_a_failure_without_a_threshold(tmp_path: Path) -> None:
    spec = tmp_path / "short.ltl"
    spec.write_text(SPEC.replace("option episode_length = 30", "option episode_length = 1"))
    r = CliRunner().invoke(main, ["run", str(spec), "-o", str(tmp_path / "p.pt"), "-q", *FAST])
    assert r.exit_code == 3
    # The check still runs and reports after the warning (synth -> check -> report).
    assert "misses any success" in r.stderr and "report:" in r.stdout


def test_ctrl_c_names_the_checkpoint_and_the_command_that_resumes_it(
    spec: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Catches Ctrl-C printing only 'Aborted!' and --resume without -o writing elsewhere."""
    import ltlsynth.cli.synth_cmd as sc

    out = tmp_path / "custom-name.pt"
    calls = {"n": 0}
    real = sc._progress_line

    def interrupt_on_second_cycle(rec: Any, cfg: Any) -> str:
        calls["n"] += 1
        if calls["n"] == 2:  # the first cycle's checkpoint is on disk by now
            raise KeyboardInterrupt
        return real(rec, cfg)

    monkeypatch.setattr(sc, "_progress_line", interrupt_on_second_cycle)
    r = CliRunner().invoke(main, ["synth", str(spec), "-o", str(out), *FAST])
    ckpt = Path(str(out) + ".ckpt")
    assert r.exit_code == sc.EXIT_INTERRUPTED, r.output
    assert ckpt.is_file() and not out.exists()
    hint = r.stderr.splitlines()[-1].strip()
    assert hint == f"ltlsynth synth {spec} --resume {ckpt}", r.stderr
    monkeypatch.setattr(sc, "_progress_line", real)
    # The hint's command, run as printed (no -o), finishes the run under the original name.
    r2 = CliRunner().invoke(main, ["synth", str(spec), "--resume", str(ckpt), "-q", *FAST])
    assert r2.exit_code in (0, 3), r2.output
    assert out.is_file() and not ckpt.exists()
    assert not (Path.cwd() / "corridor.policy.pt").exists()
