"""One run path: ``ltlsynth run`` parses its spec once, translates once, checks in memory.

The counts are taken with a profiling hook on the functions' code objects, so a call through
any module's binding of ``parse_spec`` or ``translate`` is counted.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

import ltlsynth.automata.translate as translate_module
import ltlsynth.spec as spec_module
from ltlsynth.check.run import check_policy
from ltlsynth.cli import main
from ltlsynth.data import bundled_spec
from ltlsynth.pipeline import synthesise, train_and_evaluate
from ltlsynth.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--cycles", "1", "--episodes", "1", "--hidden", "8", "--epochs", "2"]
#: Fields of a certificate that name where and when it was made, not what it found (the
#: digest hashes them, so it is one of them).
CIRCUMSTANCES = {
    "created",
    "seconds",
    "policy_path",
    "policy_sha256",
    "spec_path",
    "versions",
    "content_sha256",
    "sound_seconds",
}


def _counting(codes: dict[str, Any]) -> tuple[Counter[str], Any]:
    counts: Counter[str] = Counter()
    by_code = {c: name for name, c in codes.items()}

    def hook(frame: Any, event: str, arg: Any) -> None:
        if event == "call":
            name = by_code.get(frame.f_code)
            if name == "translate":  # the LDBA; the checker's verdicts translate φ, ¬φ to TGBAs
                name = f"translate {frame.f_locals.get('kind')}"
            if name is not None:
                counts[name] += 1

    return counts, hook


def test_run_parses_the_spec_once_and_translates_once(tmp_path: Path) -> None:
    """Catches ``run`` going back to reparsing the spec (load, validate, setup, plots, judge)
    or translating the LDBA a second time for the check (the three-valued verdicts' TGBAs
    of φ and ¬φ are the checker's own automata, not counted)."""
    counts, hook = _counting(
        {
            "parse_spec": spec_module.parse_spec.__code__,
            "translate": translate_module.translate.__code__,
        }
    )
    policy = tmp_path / "p.pt"
    args = ["run", str(ROOT / "specs" / "mars_exp1.ltl"), *TINY, "--runs", "20"]
    sys.setprofile(hook)
    try:
        r = CliRunner().invoke(main, [*args, "--allow-fail", "-q", "-o", str(policy)])
    finally:
        sys.setprofile(None)
    assert r.exit_code in (0, 3, 4), r.output
    assert policy.is_file() and (tmp_path / "mars_exp1.report" / "certificate.json").is_file()
    assert counts["parse_spec"] == 1
    assert counts["translate ldba"] == 1


#: A sound budget of cells only (the seconds far beyond what it takes), so that both paths
#: refine alike and their sound figures, and so the headline, can be compared exactly.
SOUND_CELLS = 1500
SOUND_BUDGET = f"{SOUND_CELLS},86400"


def _rounds_without_seconds(model: Any) -> Any:
    if isinstance(model, dict) and "rounds" in model:
        model = dict(model)
        model["rounds"] = [{k: v for k, v in r.items() if k != "seconds"} for r in model["rounds"]]
    return model


def _cert(path: Path) -> dict[str, Any]:
    d = json.loads(path.read_text())
    d["history"] = [{k: v for k, v in h.items() if k != "seconds"} for h in d["history"]]
    d["sound_model"] = _rounds_without_seconds(d.get("sound_model"))
    return {k: v for k, v in d.items() if k not in CIRCUMSTANCES}


def test_run_certificate_is_the_one_of_synth_then_check_on_the_file(tmp_path: Path) -> None:
    """Catches the in-memory check differing from checking the written policy file (the
    path before: synthesise, save, load, rebuild the product, check): same seed, same figures."""
    spec = str(bundled_spec("mars_exp2"))
    a = tmp_path / "a"
    a.mkdir()
    opts = ["--cycles", "2", "--episodes", "2", "--hidden", "8", "--epochs", "2", "--runs", "40"]
    opts += ["--sound-budget", SOUND_BUDGET]
    r = CliRunner().invoke(
        main, ["run", str(spec), *opts, "--allow-fail", "-q", "-o", str(a / "p.pt")]
    )
    assert r.exit_code in (0, 3, 4), r.output
    b = tmp_path / "b.pt"
    synthesise(spec, b, cycles=2, episodes=2, hidden=8, epochs=2)
    cert = check_policy(b, runs=40, sound_cells=SOUND_CELLS, sound_seconds=86400)
    (tmp_path / "b.json").write_text(cert.to_json())
    assert _cert(a / "mars_exp2.report" / "certificate.json") == _cert(tmp_path / "b.json")


def test_train_and_evaluate_reuses_the_specs_product() -> None:
    """Catches the evaluation building a second product (or automaton) for the check."""
    spec = load_spec(str(bundled_spec("corridor_avoid_until")))
    ev = train_and_evaluate(
        spec, check=True, check_runs=16, fresh_runs=8, cycles=1, episodes=1, hidden=8, epochs=1
    )
    assert ev.certificate is not None and ev.certificate.runs == 16
    assert ev.fresh is not None and ev.fresh.success.shape == (8,)
    assert ev.outcome.product.automaton is spec.automaton()
    assert ev.outcome.policy.automaton is spec.automaton()


@pytest.mark.parametrize("name", ["mars_exp1", "corridor_avoid_until"])
def test_unset_spec_options_mean_the_engines_defaults(name: str) -> None:
    """Catches a spec's unset option meaning something other than the engine's default."""
    from ltlsynth import config as C
    from ltlsynth.config import Options

    o = Options()
    assert (o.discount, o.episode_length, o.horizon) == (C.DISCOUNT, C.EPISODE_LENGTH, C.HORIZON)
    spec = load_spec(str(bundled_spec(name)))
    assert spec.options.runs == C.CHECK_RUNS and spec.options.confidence == C.CONFIDENCE
