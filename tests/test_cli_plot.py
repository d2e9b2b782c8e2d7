"""``ltlsynth plot``: the training curve of a policy and its greedy runs on the map."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from ltlsynth.cli import main

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A policy trained for two tiny cycles on the corridor (a few seconds)."""
    pytest.importorskip("torch")
    out = tmp_path_factory.mktemp("plot") / "corridor.policy.pt"
    r = CliRunner().invoke(
        main,
        ["synth", str(REPO / "specs" / "corridor_avoid_until.ltl"), "-o", str(out), "-q",
         "--cycles", "2", "--episodes", "2", "--hidden", "8", "--epochs", "5"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    return out


def test_plot_writes_the_training_curve_and_says_so(policy_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "curve.svg"
    r = CliRunner().invoke(main, ["plot", str(policy_file), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert r.output == f"wrote {out}\n"
    assert b"<svg" in out.read_bytes()
    assert [p.name for p in tmp_path.iterdir()] == ["curve.svg"]


def test_plot_default_name_and_trajectories(policy_file: Path) -> None:
    r = CliRunner().invoke(main, ["plot", str(policy_file), "--trajectories", "4"])
    assert r.exit_code == 0, r.output
    curve = policy_file.with_name("corridor.training.png")
    runs = policy_file.with_name("corridor.trajectories.png")
    assert r.output == f"wrote {curve}\nwrote {runs}\n"
    assert curve.read_bytes().startswith(b"\x89PNG") and runs.read_bytes().startswith(b"\x89PNG")


def test_the_curves_are_the_policys_history(policy_file: Path) -> None:
    # Fails when a panel draws the wrong series (e.g. cumulative samples, or success as 0..1).
    import matplotlib.pyplot as plt

    from ltlsynth.plotting import training_figure
    from ltlsynth.policyfile import load_policy

    history = load_policy(policy_file).history
    fig = training_figure(history, gamma=0.9)
    try:
        ax_s, ax_v, ax_n = fig.axes
        assert np.allclose(ax_s.lines[0].get_ydata(), [100 * h["success_rate"] for h in history])
        assert np.allclose(ax_v.lines[0].get_ydata(), [h["value_s0"] for h in history])
        assert any(np.allclose(line.get_ydata(), 10.0) for line in ax_v.lines[1:])
        samples = [h["samples"] for h in history]
        heights = [p.get_height() for p in ax_n.patches]
        assert heights == [samples[0]] + [b - a for a, b in itertools.pairwise(samples)]
    finally:
        plt.close(fig)


def test_greedy_runs_judge_runs_as_rollout_does(policy_file: Path) -> None:
    # Fails when the drawn outcomes disagree with the trainer's judgement of the same runs.
    from ltlsynth.cli.plot_cmd import _product_of
    from ltlsynth.plotting import greedy_runs
    from ltlsynth.policyfile import load_policy
    from ltlsynth.synth.lcnfq import rollout

    policy = load_policy(policy_file)
    product = _product_of(policy)
    runs = greedy_runs(product, policy.act, 12, 60, np.random.default_rng(4))
    ref = rollout(product, policy.act, 12, 60, np.random.default_rng(4))
    assert [r.outcome == "success" for r in runs] == list(ref.success)
    assert [r.outcome == "violated" for r in runs] == list(~ref.alive)
    assert all(r.states.shape[1] == 1 and 1 <= len(r.states) <= 61 for r in runs)


def test_runs_on_a_map_are_drawn_per_outcome_with_the_legend_outside() -> None:
    import matplotlib.pyplot as plt

    from ltlsynth.automata.translate import translate
    from ltlsynth.envs.registry import load_env
    from ltlsynth.ltl.parser import parse
    from ltlsynth.plotting import OUTCOMES, greedy_runs, trajectories_figure
    from ltlsynth.product import Product

    env = load_env("patrol")
    product = Product(env, translate(parse("G F a & G F b & G !h")))
    rng = np.random.default_rng(0)

    def wander(s: np.ndarray, q: np.ndarray) -> np.ndarray:
        return rng.integers(0, len(env.actions), size=len(s))

    runs = greedy_runs(product, wander, 6, 40, np.random.default_rng(1))
    fig = trajectories_figure(env, runs)
    try:
        fig.canvas.draw()
        ax = fig.axes[0]
        drawn: dict[str, int] = {}
        for line in ax.lines:
            gid = line.get_gid() or ""
            if gid.startswith("run-"):
                drawn[gid[4:]] = drawn.get(gid[4:], 0) + 1
        expect: dict[str, int] = {}
        for r in runs:
            expect[r.outcome] = expect.get(r.outcome, 0) + 1
        assert drawn == expect
        renderer = fig.canvas.get_renderer()
        legend = ax.get_legend()
        assert not legend.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer))
        texts = [t.get_text() for t in legend.get_texts()]
        for outcome, n in expect.items():
            assert f"{OUTCOMES[outcome][1]}: {n}" in texts
    finally:
        plt.close(fig)


def _fail(*args: str) -> Any:
    return CliRunner().invoke(main, ["plot", *args])


def test_bad_inputs_are_one_line_errors(tmp_path: Path, policy_file: Path) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a policy")
    r = _fail(str(junk))
    assert r.exit_code == 2 and "Traceback" not in r.output
    r = _fail(str(policy_file), "-o", str(tmp_path / "x.gif"))
    assert r.exit_code == 2 and "cannot draw to a .gif file" in r.output
    assert not list(tmp_path.glob("x*"))
