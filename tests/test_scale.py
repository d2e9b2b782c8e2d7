"""ltlsynth.scale: the same outcomes, certificates and sweep results in-process, pool, Ray.

Ray is started once for the module (2 CPUs, no dashboard, loopback) and shut down at the
end; a pool of 2 spawned processes is shared by the tests that need one.  Job functions
are defined here at module level so that pool and Ray workers import them by name.
"""

from __future__ import annotations

import functools
import json
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.check.run import check_policy
from ltlsynth.check.traces import CHECK_STREAM, chunk_rng
from ltlsynth.cli import main
from ltlsynth.errors import CheckError
from ltlsynth.policyfile import save_policy
from ltlsynth.scale import WORKER_DIED, InProcess, Job, Pool, RayExecutor
from ltlsynth.sweep import Grid, figures, run_sweep, sweep_job
from tests.test_check_value import CORRIDOR_SPEC, fixed_policy

ray = pytest.importorskip("ray")

SPEC = """\
env corridor
option seed = 4
option episode_length = 30
option horizon = 40
option runs = 200
formula
  F goal & G !hole
"""
#: 'right' everywhere on a 4-step horizon: P(F goal & G !hole within H) is about 0.4, so
#: counts and bounds are not at an end of [0, 1] where any two checks would agree.
MID_SPEC = CORRIDOR_SPEC.replace("option horizon = 20", "option horizon = 4")
TINY = {"cycles": (2,), "episodes": (2,), "hidden": (4,), "epochs": (3,), "sweeps": (1,)}


# ---------------------------------------------------------------- job functions (by name)
def square(x: int) -> int:
    """A job: x²; raises on 13 (the job that fails while the others go on)."""
    if x == 13:
        raise ValueError("thirteen is unlucky")
    return x * x


def die_once(marker_dir: str, x: int) -> tuple[int, int]:
    """A job whose worker process dies on its first attempt (a marker file says it did)."""
    marker = Path(marker_dir) / f"{x}.died"
    if not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(17)
    return x * x, os.getpid()


def die_always(x: int) -> int:
    """A job whose worker dies on every attempt."""
    os._exit(18)


def sweep_job_dying_once(marker_dir: str, inputs: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`sweep_job`, but the first attempt of the seed-2 job kills its worker."""
    marker = Path(marker_dir) / f"seed{inputs['seed']}.died"
    if inputs["seed"] == 2 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(19)
    return sweep_job(inputs)


# ---------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def ray_executor() -> Iterator[RayExecutor]:
    # Ray's workers import the job functions by module name: pytest imports this file as
    # ``test_scale`` from tests/ (on the driver's sys.path only), so hand them that path.
    here = str(Path(__file__).resolve().parent)
    before = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([here, *([before] if before else [])])
    try:
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            log_to_driver=False,
            logging_level="ERROR",
            _node_ip_address="127.0.0.1",  # loopback only: CI needs no network
        )
    finally:
        if before is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = before
    try:
        yield RayExecutor(max_retries=2)
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def pool() -> Iterator[Pool]:
    with Pool(2, max_retries=2) as p:
        yield p


@pytest.fixture(scope="module")
def modes(pool: Pool, ray_executor: RayExecutor) -> dict[str, Any]:
    return {"in-process": InProcess(), "pool": pool, "ray": ray_executor}


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("spec") / "corridor.ltl"
    p.write_text(SPEC)
    return p


def _cert(c: Any) -> dict[str, Any]:
    d = json.loads(c.to_json())
    d.pop("created")
    d.pop("seconds")
    d.pop("content_sha256")  # the digest covers the date and the time too
    return d


# ---------------------------------------------------------------- the executor seam
def test_every_mode_gives_the_same_outcomes_and_reports_a_failing_job(
    modes: dict[str, Any],
) -> None:
    """Catches a mode that loses, reorders or changes results, or stops at a failing job."""
    xs = [3, 13, 5, 8, 1, 21]
    seen = {}
    for name, ex in modes.items():
        outs = list(ex.run([Job(square, (x,), inputs={"x": x}) for x in xs], ordered=True))
        assert [o.index for o in outs] == list(range(len(xs))), name
        seen[name] = [o.value for o in outs]
        bad = [o for o in outs if not o.ok]
        assert len(bad) == 1 and bad[0].error is not None, (name, bad[0].error)
        assert bad[0].error.kind == "ValueError" and "unlucky" in bad[0].error.message
        assert "x=13" in bad[0].job.describe()
    want = [x * x if x != 13 else None for x in xs]
    assert all(v == want for v in seen.values()), seen


def test_progress_counts_every_job_and_unordered_yields_each_once(pool: Pool) -> None:
    """Catches a progress callback that skips jobs or a stream that repeats one."""
    calls: list[tuple[int, int | None]] = []
    outs = list(
        pool.run(
            [Job(square, (x,)) for x in range(7)], progress=lambda d, t, o: calls.append((d, t))
        )
    )
    assert sorted(o.value for o in outs) == sorted(x * x for x in range(7))
    assert calls == [(i, 7) for i in range(1, 8)]


def test_a_lazy_job_stream_is_read_only_a_window_ahead() -> None:
    """Catches an executor that drains a lazy job list (an SPRT would compute all batches)."""
    taken = []

    def jobs() -> Iterator[Job]:
        for x in range(1000):
            taken.append(x)
            yield Job(square, (x,))

    ex = InProcess()
    stream = ex.run(jobs(), ordered=True)
    got = [next(stream).value for _ in range(3)]
    stream.close()
    assert got == [0, 1, 4]
    assert len(taken) <= 3 + ex.window


def test_a_dead_ray_worker_is_retried_and_a_dead_pool_worker_resubmitted(
    pool: Pool, ray_executor: RayExecutor, tmp_path: Path
) -> None:
    """Catches a worker death that loses the job instead of re-running it (Ray's max_retries)."""
    for name, ex in (("ray", ray_executor), ("pool", pool)):
        d = tmp_path / name
        d.mkdir()
        outs = list(ex.run([Job(die_once, (str(d), x)) for x in (2, 3)], ordered=True))
        assert [o.value[0] for o in outs] == [4, 9], name
        for x in (2, 3):
            dead_pid = int((d / f"{x}.died").read_text())
            assert all(o.value[1] != dead_pid for o in outs), name  # another process finished it


@pytest.mark.slow  # restarts workers / starts its own pool: ~10 s
def test_a_worker_that_always_dies_is_reported_after_the_retries(ray_executor: RayExecutor) -> None:
    """Catches a job whose worker keeps dying hanging the run or vanishing from it."""
    outs = list(ray_executor.run([Job(die_always, (1,)), Job(square, (4,))], ordered=True))
    assert outs[0].error is not None and outs[0].error.kind == WORKER_DIED
    assert outs[1].value == 16


# ---------------------------------------------------------------- certificates
@given(seed=st.integers(0, 2**32 - 1), c=st.integers(0, 5000))
@settings(max_examples=30, deadline=None)
def test_batch_seeds_are_the_spawned_children(seed: int, c: int) -> None:
    """Law: batch c draws from SeedSequence([seed, CHECK_STREAM]).spawn(c + 1)[c]."""
    child = np.random.SeedSequence([seed, CHECK_STREAM]).spawn(c + 1)[c]
    assert np.array_equal(
        chunk_rng(seed, c).integers(0, 2**62, 4), np.random.default_rng(child).integers(0, 2**62, 4)
    )


@pytest.mark.parametrize(
    "kw",
    [
        {"runs": 1100, "method": "cp"},  # three batches, the last one cut
        {"epsilon": 0.08, "method": "cs"},
        {"runs": 3000, "method": "sprt", "threshold": 0.5},
    ],
    ids=["cp", "cs", "sprt"],
)
def test_the_certificate_is_the_same_in_every_mode(
    modes: dict[str, Any], kw: dict[str, Any]
) -> None:
    """Catches a certificate (any count, bound, trajectory) that depends on where it ran.

    The sequential methods consume batches in index order, so they stop at the same run.
    """
    pol = fixed_policy(MID_SPEC)
    certs = {
        name: _cert(check_policy(pol, seed=3, executor=ex, sound=False, **kw))
        for name, ex in modes.items()
    }
    base = certs["in-process"]
    assert 0 < base["bounded_satisfied"] < base["runs"]
    for name, c in certs.items():
        assert c == base, name


@pytest.mark.slow  # restarts workers / starts its own pool: ~10 s
def test_check_cli_options_give_the_same_json(ray_executor: RayExecutor, tmp_path: Path) -> None:
    """Catches --workers/--ray changing a certificate, or a bad combination not refused."""
    path = tmp_path / "p.policy.pt"
    save_policy(fixed_policy(MID_SPEC), path)
    out = {}
    for extra in ((), ("--workers", "2"), ("--ray",)):
        r = CliRunner().invoke(
            main, ["check", str(path), "--runs", "700", "--no-sound", "--json", *extra]
        )
        assert r.exit_code == 0, r.output
        d = json.loads(r.stdout)
        d.pop("created"), d.pop("seconds")
        out[extra] = d
    assert len({json.dumps(d, sort_keys=True) for d in out.values()}) == 1
    r = CliRunner().invoke(
        main, ["check", str(path), "--ray-address", "127.0.0.1:1", "--workers", "2"]
    )
    assert r.exit_code == 2 and "--workers" in r.output


def test_a_failing_batch_stops_the_check_and_names_the_batch(pool: Pool) -> None:
    """Catches a batch error in a worker swallowed (a certificate from fewer runs than it says).

    The workers get a policy dict they must refuse; this process's own setup is fine.
    """
    from ltlsynth.check.batches import batch_results
    from ltlsynth.check.run import policy_setup

    setup = policy_setup(fixed_policy())
    setup.policy.to_dict = lambda: {"format": "not-a-policy"}  # type: ignore[method-assign]
    gen = batch_results(
        setup, pool, horizon=5, seed=0, gamma=0.9, keep_states=0, chunk=64, most_runs=128
    )
    with pytest.raises(CheckError, match=r"check batch\(batch=0, seed=0\) failed: PolicyError"):
        next(gen)
    gen.close()


# ---------------------------------------------------------------- sweeps
def test_sweep_results_are_the_same_in_every_mode_and_after_a_dead_ray_worker(
    modes: dict[str, Any], spec_file: Path, tmp_path: Path
) -> None:
    """Catches a sweep whose results depend on the mode, or that loses a job to a dead worker."""
    grid = Grid(specs=(str(spec_file),), seeds=(1, 2), settings=TINY, check=True, runs=300)
    results = {}
    for name, ex in modes.items():
        rep = run_sweep(grid, tmp_path / name, ex)
        assert rep.ran == 2 and not rep.failed, (name, rep.failed)
        results[name] = [figures(r) for r in rep.records]
    marks = tmp_path / "marks"
    marks.mkdir()
    job = functools.partial(sweep_job_dying_once, str(marks))
    rep = run_sweep(grid, tmp_path / "ray-dying", modes["ray"], job_fn=job)
    assert (marks / "seed2.died").exists()  # the worker did die once
    assert rep.ran == 2 and not rep.failed
    results["ray, worker killed"] = [figures(r) for r in rep.records]
    base = results["in-process"]
    assert base[0]["summary"] != base[1]["summary"]  # the seeds differ, so the test can fail
    for name, res in results.items():
        assert res == base, name
