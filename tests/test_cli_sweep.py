"""``ltlsynth sweep``: grid, files and table, refusals, failures, resuming a killed sweep."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from ltlsynth.cli import main
from ltlsynth.sweep import Grid, job_key, load_records, parse_seeds

SPEC = """\
env corridor
option seed = 4
option episode_length = 30
option horizon = 40
option runs = 200
formula
  F goal & G !hole
"""
TINY = ["--set", "cycles=2", "--set", "episodes=2", "--set", "epochs=3", "--set", "sweeps=1"]
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    p = tmp_path / "corridor.ltl"
    p.write_text(SPEC)
    return p


def _sweep(*args: str):
    return CliRunner().invoke(main, ["sweep", *args])


def test_a_sweep_writes_one_record_per_job_the_tables_and_the_plot(
    spec: Path, tmp_path: Path
) -> None:
    """Catches a grid with missing or extra jobs, or tables that disagree with the records."""
    out = tmp_path / "out"
    r = _sweep(str(spec), "--seeds", "1..2", "--set", "hidden=4,8", *TINY, "-o", str(out), "-q")
    assert r.exit_code == 0, r.output
    recs = load_records(out)
    assert len(recs) == 4
    grid = {(rec["inputs"]["seed"], rec["inputs"]["set"]["hidden"]) for rec in recs.values()}
    assert grid == {(1, 4), (1, 8), (2, 4), (2, 8)}
    for key, rec in recs.items():
        assert key == job_key(rec["inputs"])
        assert (out / rec["policy"]).is_file()
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert len(rows) == 4 and {r["status"] for r in rows} == {"ok"}
    table = json.loads((out / "table.json").read_text())
    by_seed = {(t["seed"], t["set.hidden"]): t["samples"] for t in table}
    assert by_seed == {
        (rec["inputs"]["seed"], rec["inputs"]["set"]["hidden"]): rec["summary"]["samples"]
        for rec in recs.values()
    }
    assert (out / "table.md").read_text().count("\n| corridor |") == 4
    assert (out / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert "4 jobs: 0 already finished, 4 run now, 0 failed" in r.output


def test_running_a_finished_sweep_again_runs_nothing(spec: Path, tmp_path: Path) -> None:
    """Catches a sweep that re-trains finished jobs (its records would be rewritten)."""
    out = tmp_path / "out"
    args = [str(spec), "--seeds", "3", *TINY, "-o", str(out), "-q"]
    assert _sweep(*args).exit_code == 0
    before = {p.name: p.read_bytes() for p in (out / "jobs").iterdir()}
    r = _sweep(*args)
    assert r.exit_code == 0 and "1 jobs: 1 already finished, 0 run now" in r.output
    assert {p.name: p.read_bytes() for p in (out / "jobs").iterdir()} == before


def test_an_unknown_algorithm_is_refused_before_any_job_runs(spec: Path, tmp_path: Path) -> None:
    """Catches an unknown algorithm starting the sweep (and failing later) or crashing it."""
    out = tmp_path / "out"
    r = _sweep(str(spec), "--seeds", "1", "--algo", "lcnfq,bogus", *TINY, "-o", str(out))
    assert r.exit_code == 2
    assert "--algo 'bogus': expected some of lcnfq, vq, fvi" in r.output
    assert not out.exists() or not load_records(out)  # nothing ran


def test_a_bundled_spec_name_is_a_sweep_spec(tmp_path: Path) -> None:
    """Catches ``ltlsynth sweep mars_exp2`` (the README's tour line) failing with "no such
    spec file" although synth and run accept bundled names (issue 24, item 1)."""
    grid = Grid(specs=("mars_exp2",), seeds=(0,), settings={}, algos=("lcnfq",))
    (inputs,) = grid.inputs()
    assert inputs["spec_name"] == "mars_exp2" and Path(inputs["spec"]).is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "nonsense=1"], "not a setting of the learners"),
        (["--set", "seed=1,2"], "--seeds"),
        (["--seeds", "3..1"], "below"),
        (["--seeds", "x"], "expected A..B"),
        (["--algo", "dqn"], "--algo 'dqn'"),
        (["--runs", "10"], "--check"),
        (["--set", "hidden=4", "--set", "hidden=8"], "given twice"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    spec: Path, tmp_path: Path, args: list[str], message: str
) -> None:
    """Catches a bad grid that starts jobs, writes files or ends in a traceback."""
    out = tmp_path / "out"
    r = _sweep(str(spec), *args, "-o", str(out))
    assert r.exit_code == 2, r.output
    assert message in r.output and "Traceback" not in r.output
    assert not out.exists()


def test_a_missing_spec_is_refused(tmp_path: Path) -> None:
    """Catches a sweep that starts with a spec file that is not there."""
    r = _sweep(str(tmp_path / "nope.ltl"), "-o", str(tmp_path / "out"))
    assert r.exit_code == 2 and "no such spec file" in r.output


def test_seed_ranges_are_inclusive_and_deduplicated() -> None:
    """Catches an off-by-one in A..B."""
    assert parse_seeds("0..3") == (0, 1, 2, 3)
    assert parse_seeds("5,2..3,5") == (5, 2, 3)


def test_a_killed_sweep_resumes_and_reruns_only_unfinished_jobs(spec: Path, tmp_path: Path) -> None:
    """Catches a resumed sweep that re-runs finished jobs, or loses or corrupts any job.

    A subprocess sweep is killed (SIGKILL) once two jobs are written; the sweep run again
    must keep those records byte for byte and run exactly the others.
    """
    out = tmp_path / "out"
    seeds = "0..11"
    args = [str(spec), "--seeds", seeds, *TINY, "-o", str(out), "-q"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "ltlsynth", "sweep", *args],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    jobs = out / "jobs"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if jobs.is_dir() and len([p for p in jobs.glob("*.json")]) >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(30)
    finished = {p.name: p.read_bytes() for p in jobs.glob("*.json")}
    total = len(Grid(specs=(str(spec),), seeds=parse_seeds(seeds)).inputs())
    assert 2 <= len(finished) < total
    r = _sweep(*args)
    assert r.exit_code == 0, r.output
    k = len(finished)
    assert f"{total} jobs: {k} already finished, {total - k} run now, 0 failed" in r.output
    after = {p.name: p.read_bytes() for p in jobs.glob("*.json")}
    assert len(after) == total
    assert all(after[name] == data for name, data in finished.items())


def test_the_job_hands_its_algorithm_to_a_pipeline_that_takes_one(
    spec: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Catches --algo vq being trained as LCNFQ by a pipeline that knows vq (issue 11's)."""
    from ltlsynth import pipeline
    from ltlsynth.sweep import sweep_job

    real = pipeline.synthesise
    seen = []

    def with_algo(spec_path, output, *, algo="lcnfq", **kw):  # type: ignore[no-untyped-def]
        seen.append(algo)
        return real(spec_path, output, **kw)

    monkeypatch.setattr(pipeline, "synthesise", with_algo)
    monkeypatch.setattr(pipeline, "ALGORITHMS", ("lcnfq", "vq"), raising=False)
    inputs = Grid(
        specs=(str(spec),),
        seeds=(1,),
        algos=("vq",),
        settings={"cycles": (1,), "episodes": (1,), "epochs": (1,), "sweeps": (1,)},
    ).inputs()[0]
    out = sweep_job(inputs)
    assert seen == ["vq"] and out["summary"]["seed"] == 1
