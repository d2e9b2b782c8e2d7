"""The LCNFQ package's shape: grouped configuration, re-exports, the shared rollout module."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import ltlsynth.synth.lcnfq as lcnfq
import ltlsynth.synth.lcnfq.rollouts as rollouts
from ltlsynth.synth.lcnfq import GROUPS, LcnfqConfig

REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "bundled_lcnfq_configs.json").read_text(encoding="utf-8")
)


def test_the_groups_name_every_field_once_in_declaration_order() -> None:
    """Catches a field added to LcnfqConfig outside a group, named in two, or declared out of
    its group's place (the groups are how the class reads)."""
    grouped = [name for names in GROUPS.values() for name in names]
    assert grouped == [f.name for f in fields(LcnfqConfig)]


def test_a_group_reads_its_fields() -> None:
    """Catches ``group`` returning another group's fields or stale values."""
    cfg = LcnfqConfig(sweeps=3, twin=True)
    assert cfg.group("fit")["sweeps"] == 3 and cfg.group("fit")["twin"] is True
    assert set(cfg.group("budget")) == set(GROUPS["budget"])


def test_flat_policy_file_configs_still_read() -> None:
    """Catches the grouping breaking the flat keys that policy files and specs carry (every
    bundled spec's recorded configuration, ``clipped_double_q`` as ``twin`` included)."""
    for d in REFERENCE["configs"].values():
        assert LcnfqConfig.from_dict(d).to_dict() == d
    assert LcnfqConfig.from_dict({"twin": True, "idle_rows": True, "unknown": 1}).idle_rows


def test_the_package_re_exports_its_public_names() -> None:
    """Catches a split that drops a name ``from ltlsynth.synth.lcnfq import X`` relied on."""
    for name in lcnfq.__all__:
        assert getattr(lcnfq, name) is not None
    assert lcnfq.rollout is rollouts.rollout and lcnfq.stream is rollouts.stream


def test_the_rollout_module_is_reachable_by_its_dotted_name() -> None:
    """Catches the rollout module being shadowed by the re-exported function of the same
    name (``import ltlsynth.synth.lcnfq.rollouts as m`` must give the module)."""
    assert rollouts.__name__ == "ltlsynth.synth.lcnfq.rollouts"
    assert callable(rollouts.rollout)
