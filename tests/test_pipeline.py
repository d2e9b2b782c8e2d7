"""The one path spec -> configuration -> trainer -> policy (ltlsynth.pipeline)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ltlsynth.errors import SpecError
from ltlsynth.pipeline import evaluate, lcnfq_config, synthesise
from ltlsynth.spec import load_spec
from ltlsynth.synth.lcnfq import LcnfqConfig

SPECS = Path(__file__).resolve().parent.parent / "specs"

SPEC = """\
env corridor
option seed = 4
option episode_length = 30
option horizon = 40
formula
  F goal & G !hole
"""

SMALL = {"cycles": 3, "episodes": 4, "hidden": 8, "epochs": 5, "sweeps": 2}


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    p = tmp_path / "corridor.ltl"
    p.write_text(SPEC)
    return p


def test_config_layers_engine_defaults_then_spec_then_overrides(spec: Path, tmp_path: Path) -> None:
    """Unset spec budgets keep the engine's defaults; set ones win; overrides win over both."""
    engine = LcnfqConfig()
    cfg = lcnfq_config(load_spec(spec))
    assert (cfg.seed, cfg.episode_length, cfg.test_horizon) == (4, 30, 40)
    assert (cfg.episodes, cfg.cycles, cfg.max_samples) == (
        engine.episodes,
        engine.cycles,
        engine.max_samples,
    )
    assert cfg.hidden == engine.hidden and cfg.sweeps == engine.sweeps
    budgets = tmp_path / "budgets.ltl"
    budgets.write_text(
        SPEC.replace("formula", "option episodes = 7\noption samples = 900\nformula")
    )
    cfg = lcnfq_config(load_spec(budgets))
    assert (cfg.episodes, cfg.max_samples) == (7, 900)
    cfg = lcnfq_config(load_spec(budgets), episodes=2, hidden=None)
    assert cfg.episodes == 2 and cfg.hidden == engine.hidden  # None: not overridden


def test_count_cells_follow_the_map_moves() -> None:
    """Mars maps move at most 2 km: cells of two moves (or as asked); non-maps: no counts."""
    mars = load_spec(SPECS / "mars_exp2.ltl")
    assert lcnfq_config(mars).explore_counts == 4.0
    assert lcnfq_config(mars, count_cell_moves=3.0).explore_counts == 6.0
    assert lcnfq_config(mars, explore_counts=1.5).explore_counts == 1.5
    assert lcnfq_config(load_spec(SPECS / "room_reach_avoid.ltl")).explore_counts is None


def test_discount_one_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "d.ltl"
    p.write_text(SPEC.replace("formula", "option discount = 1\nformula"))
    with pytest.raises(SpecError, match="discount"):
        lcnfq_config(load_spec(p))


def test_summary_counts_samples_and_env_steps_side_by_side(spec: Path) -> None:
    """env_steps = experience + the greedy test runs' steps, per cycle and in the summary."""
    out = synthesise(spec, None, **SMALL)
    s = out.summary
    hist = out.policy.history
    assert s["env_steps"] == s["samples"] + hist[-1]["eval_steps"]
    assert hist[-1]["eval_steps"] > 0 and s["env_steps"] > s["samples"]
    assert all(h["env_steps"] == h["samples"] + h["eval_steps"] for h in hist)
    assert [h["env_steps"] for h in hist] == sorted(h["env_steps"] for h in hist)
    check = evaluate(out.policy, out.product, 50, 40, 4, 0.95)
    assert 0 < check["env_steps"] <= 50 * 40


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return dict(torch.load(path, weights_only=True)["weights"])


def test_same_seed_same_weights_on_a_loaded_machine(spec: Path, tmp_path: Path) -> None:
    """No wall-clock budget on the default path: a busy CPU cannot change the policy.

    The second run trains while two processes spin on the CPU; the weights must agree bit
    for bit with the first (a time budget, or a thread count that follows the load, breaks it).
    """
    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    synthesise(spec, a, **SMALL)
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        synthesise(spec, b, **SMALL)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    wa, wb = _weights(a), _weights(b)
    assert wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
