"""The policy file: round trip, and refusal of everything that is not one."""

from __future__ import annotations

import hashlib
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from ltlsynth.automata.plain import automaton_from_plain, automaton_to_plain
from ltlsynth.errors import PolicyError
from ltlsynth.policyfile import load_policy, save_policy
from ltlsynth.policyfile.integrity import seal
from ltlsynth.synth.lcnfq import LcnfqConfig, Trainer
from ltlsynth.synth.policy import FORMAT, FORMAT_VERSION, Policy, policy_from_nets
from tests.test_lcnfq import bridge_product, fg_t

#: The spec of the fixture's policy: its text must hash to the recorded SHA-256 and its
#: formula must translate to the stored automaton (ltlsynth.policyfile.integrity).
SPEC_TEXT = "env corridor\nformula F G (t & !u)\n"


@pytest.fixture(scope="module")
def policy() -> Policy:
    p = bridge_product(fg_t())
    cfg = LcnfqConfig(hidden=8, episodes=4, episode_length=6, cycles=2, epochs=5, seed=1)
    tr = Trainer(p, cfg)
    res = tr.run()
    return policy_from_nets(
        res.nets,
        p,
        config=cfg.to_dict(),
        history=[r.to_dict() for r in res.history],
        summary={"samples": res.samples},
        spec_text=SPEC_TEXT,
        spec_sha256=hashlib.sha256(SPEC_TEXT.encode()).hexdigest(),
        seed=1,
    )


def test_round_trip(policy: Policy, tmp_path: Path) -> None:
    path = tmp_path / "policy.pt"
    save_policy(policy, path)
    raw = torch.load(path, weights_only=True)  # plain data only
    assert raw["format"] == FORMAT and raw["format_version"] == FORMAT_VERSION
    back = load_policy(path)
    s = np.random.default_rng(0).uniform(0, 3, size=(50, 2))
    q = np.random.default_rng(1).integers(0, 2, size=50)
    assert np.array_equal(back.act(s, q), policy.act(s, q))
    assert back.spec_sha256 == policy.spec_sha256 and back.spec_text == SPEC_TEXT
    assert back.history == policy.history and back.config == policy.config
    assert back.automaton.edges == policy.automaton.edges
    assert back.automaton.jumps == policy.automaton.jumps
    assert {"ltlsynth", "torch", "numpy", "seed", "date"} <= set(back.provenance)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_greedy_takes_only_valid_actions(policy: Policy) -> None:
    s = np.random.default_rng(0).uniform(0, 3, size=(200, 2))
    q = np.random.default_rng(1).integers(0, 2, size=200)
    a = policy.act(s, q)
    assert policy.action_mask[q, a].all()
    assert (a[q == 1] < policy.num_env_actions).all()  # no jump out of the accepting part


def test_automaton_plain_form_round_trips(policy: Policy) -> None:
    a = policy.automaton
    b = automaton_from_plain(automaton_to_plain(a))
    assert (b.aps, b.edges, b.jumps, b.accepting_part, b.initial) == (
        a.aps,
        a.edges,
        a.jumps,
        a.accepting_part,
        a.initial,
    )


class Evil:
    """Unpickling this would create a file: the loader must never do it."""

    def __init__(self, target: str) -> None:
        self.target = target

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (self.target, "w"))


def test_pickled_object_is_refused_and_not_run(tmp_path: Path) -> None:
    witness = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"format": FORMAT, "format_version": 1, "x": Evil(str(witness))}, path)
    with pytest.raises(PolicyError, match="refused"):
        load_policy(path)
    assert not witness.exists()
    raw = tmp_path / "raw.pkl"
    raw.write_bytes(pickle.dumps(Evil(str(witness))))
    with pytest.raises(PolicyError):
        load_policy(raw)
    assert not witness.exists()


def test_truncated_file_is_refused(policy: Policy, tmp_path: Path) -> None:
    path = tmp_path / "policy.pt"
    save_policy(policy, path)
    data = path.read_bytes()
    for cut in (0, 10, len(data) // 2, len(data) - 5):
        bad = tmp_path / f"cut{cut}.pt"
        bad.write_bytes(data[:cut])
        with pytest.raises(PolicyError):
            load_policy(bad)


def test_foreign_files_are_refused(policy: Policy, tmp_path: Path) -> None:
    cases = {
        "tensor.pt": torch.zeros(3),
        "other.pt": {"format": "someone-else", "format_version": 1},
        "noformat.pt": {"weights": {}},
    }
    for name, obj in cases.items():
        torch.save(obj, tmp_path / name)
        with pytest.raises(PolicyError, match="not an"):
            load_policy(tmp_path / name)
    (tmp_path / "text.pt").write_text("hello\n")
    with pytest.raises(PolicyError):
        load_policy(tmp_path / "text.pt")
    with pytest.raises(PolicyError, match="no such file"):
        load_policy(tmp_path / "missing.pt")


def test_wrong_version_and_missing_keys_are_refused(policy: Policy, tmp_path: Path) -> None:
    d = policy.to_dict()
    torch.save({**d, "format_version": FORMAT_VERSION + 1}, tmp_path / "v.pt")
    with pytest.raises(PolicyError, match="version"):
        load_policy(tmp_path / "v.pt")
    for key in ("weights", "automaton", "architecture"):
        broken = {k: v for k, v in d.items() if k != key}
        torch.save(seal(broken), tmp_path / "k.pt")  # a valid digest: the fields are checked
        with pytest.raises(PolicyError, match="malformed"):
            load_policy(tmp_path / "k.pt")
    bad_w = {**d, "weights": {**d["weights"], "w1": torch.zeros(1)}}
    torch.save(seal(bad_w), tmp_path / "w.pt")
    with pytest.raises(PolicyError, match="malformed"):
        load_policy(tmp_path / "w.pt")


def test_save_is_atomic_on_failure(
    policy: Policy, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "policy.pt"
    save_policy(policy, path)
    before = path.read_bytes()

    def boom(*a: object, **k: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        save_policy(policy, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.pt"]


def test_log_value_map_survives_the_file(tmp_path: Path) -> None:
    """A policy trained with the log value map reads back with the same map and values."""
    p = bridge_product(fg_t())
    cfg = LcnfqConfig(
        hidden=8, episodes=4, episode_length=6, cycles=2, epochs=5, seed=2, value_map="log"
    )
    res = Trainer(p, cfg).run()
    pol = policy_from_nets(
        res.nets, p, config=cfg.to_dict(), history=[], summary={},
        spec_text=SPEC_TEXT, spec_sha256=hashlib.sha256(SPEC_TEXT.encode()).hexdigest(), seed=2,
    )  # fmt: skip
    path = tmp_path / "log.pt"
    save_policy(pol, path)
    back = load_policy(path)
    assert back.nets.value_map == "log"
    assert back.nets.value_offset == pytest.approx(res.nets.value_offset)
    s = np.random.default_rng(3).uniform(0, 3, size=(40, 2))
    q = np.random.default_rng(4).integers(0, 2, size=40)
    np.testing.assert_allclose(back.values(s, q), pol.values(s, q))
