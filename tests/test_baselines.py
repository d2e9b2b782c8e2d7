"""The Table 1 baselines: the Voronoi quantiser (VQ) and fitted value iteration (FVI)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.cli import main
from ltlsynth.errors import LtlsynthError
from ltlsynth.pipeline import synthesise
from ltlsynth.policyfile import load_policy
from ltlsynth.synth.baselines.fvi import FviConfig, KernelQ, _kernel_weights
from ltlsynth.synth.baselines.vq import CentroidTable, VqConfig, _Quantiser
from ltlsynth.synth.lcnfq import rollout, stream

# the gambler's-ruin corridor: "always right" succeeds with 0.984 (tasks.Corridor)
SPEC = """\
env corridor
option seed = 3
option episode_length = 30
option horizon = 40
formula
  F goal & G !hole
"""
OPTIMUM = 0.984


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    p = tmp_path / "corridor.ltl"
    p.write_text(SPEC)
    return p


# ---------------------------------------------------------------------- VQ
@settings(max_examples=40, deadline=None)
@given(
    pts=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=60),
    delta=st.floats(0.1, 3.0),
)
def test_vq_centroids_cover_every_state_within_delta_and_are_delta_apart(
    pts: list[tuple[float, float]], delta: float
) -> None:
    """The online quantiser's law: each state is within Δ of a centroid; centroids are > Δ apart.

    Breaks if a state near a centroid adds another one, or a far state is filed under a
    centroid farther than Δ.
    """
    quant = _Quantiser(1, 2, 3, delta, 10_000)
    xs = np.asarray(pts, dtype=np.float64)
    for x in xs:
        i = quant.cell(x, 0)
        assert np.linalg.norm(quant.c[0][i] - x) <= delta + 1e-9
    c = quant.c[0]
    if c.shape[0] > 1:
        d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2)
        assert d[~np.eye(c.shape[0], dtype=bool)].min() > delta


def test_centroid_table_answers_with_the_nearest_centroid_of_the_automaton_state() -> None:
    table = CentroidTable.from_lists(
        [np.array([[0.0], [10.0]]), np.zeros((0, 1))],
        [np.array([[1.0, 0.0], [0.0, 2.0]]), np.zeros((0, 2))],
        num_actions=2,
        state_dim=1,
    )
    s = torch.tensor([[1.0], [9.0], [4.0]])
    out = table(s, torch.tensor([0, 0, 1]))
    assert out.tolist() == [[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]]


def test_vq_solves_the_corridor_and_its_policy_file_reloads(spec: Path, tmp_path: Path) -> None:
    """VQ (Δ = 0.4 on a corridor of unit moves) finds "go right" near the optimum.

    Plain ε-greedy (no held actions: holding is for drifting across a map, and a held
    action runs off an 8-cell corridor).
    """
    path = tmp_path / "vq.pt"
    out = synthesise(spec, path, algo="vq", delta=0.4, episodes=600, explore_hold=1.0)
    pol = load_policy(path)
    assert pol.algorithm == "vq" and out.summary["algorithm"] == "vq"
    res = rollout(out.product, pol.act, 2000, 40, stream(3, "fresh"))
    assert res.success_rate >= OPTIMUM - 0.05
    s = np.random.default_rng(0).uniform(-1, 7, size=(30, 1))
    q = np.zeros(30, dtype=np.int64)
    np.testing.assert_allclose(pol.values(s, q), out.policy.values(s, q))
    assert out.summary["env_steps"] > out.summary["samples"] > 0


def test_vq_is_deterministic_for_a_seed(spec: Path) -> None:
    a = synthesise(spec, None, algo="vq", delta=0.4, episodes=100)
    b = synthesise(spec, None, algo="vq", delta=0.4, episodes=100)
    wa, wb = a.policy.nets.state_dict(), b.policy.nets.state_dict()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_bad_baseline_options_are_refused() -> None:
    with pytest.raises(LtlsynthError, match="delta"):
        VqConfig(delta=0)
    with pytest.raises(LtlsynthError, match="points"):
        FviConfig(points=0)


# ---------------------------------------------------------------------- FVI
@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    const=st.floats(-3, 3),
    k=st.integers(1, 8),
    h=st.floats(0.05, 5.0),
)
def test_kernel_regression_is_an_averager(seed: int, const: float, k: int, h: float) -> None:
    """Weights are >= 0 and sum to 1, so a constant is reproduced exactly (FVI's contraction)."""
    rng = np.random.default_rng(seed)
    support = torch.as_tensor(rng.uniform(0, 10, size=(20, 2)))
    s = torch.as_tensor(rng.uniform(-2, 12, size=(15, 2)))
    w, idx = _kernel_weights(s, support, k, h)
    assert bool((w >= 0).all())
    torch.testing.assert_close(w.sum(dim=1), torch.ones(15, dtype=torch.float64))
    model = KernelQ(1, 2, 3, 20, k)
    with torch.no_grad():
        model.support[0] = support
        model.qvals.fill_(const)
        model.bandwidth.fill_(h)
    out = model(s.float(), torch.zeros(15, dtype=torch.long))
    torch.testing.assert_close(out, torch.full((15, 3), const, dtype=torch.float32))
    assert idx.shape == (15, k)


def test_fvi_solves_the_corridor_and_its_policy_file_reloads(spec: Path, tmp_path: Path) -> None:
    path = tmp_path / "fvi.pt"
    out = synthesise(spec, path, algo="fvi", points=100, next_samples=10, iterations=300)
    pol = load_policy(path)
    assert pol.algorithm == "fvi"
    assert out.summary["samples"] == 100 * 3 * 10 * out.product.num_q  # points x A x draws x q
    res = rollout(out.product, pol.act, 2000, 40, stream(3, "fresh"))
    assert res.success_rate >= OPTIMUM - 0.05
    assert out.summary["stop_reason"].startswith("converged")


def test_cli_algo_flag_and_lcnfq_only_options(spec: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.pt"
    r = CliRunner().invoke(
        main, ["synth", str(spec), "--algo", "fvi", "-o", str(out), "--json", "-q"]
    )
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["algorithm"] == "fvi" and {"samples", "env_steps"} <= set(summary)
    r = CliRunner().invoke(main, ["synth", str(spec), "--algo", "vq", "--hidden", "8"])
    assert r.exit_code == 2 and "--hidden" in r.stderr


def test_tampered_baseline_value_models_are_refused(spec: Path, tmp_path: Path) -> None:
    """Catches the policy-file validator letting a VQ or FVI model with bad tensors load.

    The file is resealed after each change, so the digest passes and only the field checks
    can refuse it.
    """
    from ltlsynth.errors import PolicyError
    from ltlsynth.policyfile import read_torch_dict
    from ltlsynth.policyfile.integrity import seal

    vq = synthesise(spec, tmp_path / "vq.pt", algo="vq", delta=0.4, episodes=20)
    fvi = synthesise(spec, tmp_path / "fvi.pt", algo="fvi", points=50)
    assert load_policy(tmp_path / "vq.pt").algorithm == "vq"
    assert load_policy(tmp_path / "fvi.pt").algorithm == "fvi"
    cases = {
        "vq.pt": [
            ("sizes", lambda w: w["sizes"].fill_(10**6), "sizes"),
            ("table", lambda w: w["table"].fill_(float("nan")), "finite"),
        ],
        "fvi.pt": [
            ("bandwidth", lambda w: w["bandwidth"].fill_(-1.0), "bandwidth"),
            ("qvals", lambda w: w.__setitem__("qvals", w["qvals"][:, :1]), "shape"),
        ],
    }
    assert vq.policy.algorithm == "vq" and fvi.policy.algorithm == "fvi"
    for name, edits in cases.items():
        for key, edit, why in edits:
            d = read_torch_dict(tmp_path / name)
            edit(d["weights"])
            bad = tmp_path / f"bad-{key}.pt"
            torch.save(seal(d), bad)
            with pytest.raises(PolicyError, match=why):
                load_policy(bad)
