"""One source of defaults: ``ltlsynth.config``; the bundled specs train as they did.

A default of the options the issue found written in several places (discount, episode
length, horizon, hidden units, the learner's test/confirmation/exam run counts) may be
written as a literal only in :mod:`ltlsynth.config`; everywhere else it must name the
constant.  The bundled specs' LCNFQ configurations are compared with the ones recorded
before the defaults moved (``tests/data/bundled_lcnfq_configs.json``), and one tiny
training's weights with the digest recorded then, on the machine that recorded it.
"""

from __future__ import annotations

import ast
import hashlib
import json
import platform
from pathlib import Path

import pytest
import torch

import ltlsynth
from ltlsynth import config as C
from ltlsynth.data import bundled_spec
from ltlsynth.pipeline import lcnfq_config, synthesise
from ltlsynth.spec import load_spec

ROOT = Path(ltlsynth.__file__).parent
REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "bundled_lcnfq_configs.json").read_text(encoding="utf-8")
)
#: The option names (as fields or parameters) whose defaults live in ltlsynth.config.
CONFIGURED = {
    "gamma",
    "discount",
    "episode_length",
    "horizon",
    "test_horizon",
    "hidden",
    "test_runs",
    "screen_runs",
    "confirm_runs",
    "exam_runs",
}


def _literal_defaults(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            for st in node.body:
                if (
                    isinstance(st, ast.AnnAssign)
                    and isinstance(st.target, ast.Name)
                    and st.target.id in CONFIGURED
                    and isinstance(st.value, ast.Constant)
                    and isinstance(st.value.value, int | float)
                    and not isinstance(st.value.value, bool)
                    and st.value.value != 0  # a counter that starts at zero, not a default
                ):
                    out.append((st.lineno, st.target.id))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            a = node.args
            pos = [*a.posonlyargs, *a.args]
            pairs = list(zip(pos[len(pos) - len(a.defaults) :], a.defaults, strict=True))
            pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults, strict=True) if d]
            for arg, d in pairs:
                if (
                    arg.arg in CONFIGURED
                    and isinstance(d, ast.Constant)
                    and isinstance(d.value, int | float)
                    and not isinstance(d.value, bool)
                ):
                    out.append((d.lineno, arg.arg))
    return out


def test_no_module_but_config_writes_a_default_literal_for_the_options():
    """Catches a default (e.g. ``gamma: float = 0.95``) written again outside config.py."""
    found = []
    for p in sorted(ROOT.rglob("*.py")):
        if p.name == "config.py" and p.parent == ROOT:
            continue
        for line, name in _literal_defaults(ast.parse(p.read_text(encoding="utf-8"))):
            found.append(f"{p.relative_to(ROOT)}:{line} {name}")
    assert found == []


def test_the_literal_check_catches_a_planted_default():
    """A planted ``hidden: int = 32`` field and ``gamma=0.95`` parameter are both found."""
    tree = ast.parse("class A:\n    hidden: int = 32\n\ndef f(x, gamma=0.95):\n    pass\n")
    assert sorted(n for _, n in _literal_defaults(tree)) == ["gamma", "hidden"]


def test_the_engines_read_their_defaults_from_config():
    """Catches LCNFQ, the baselines or the spec options drifting from ltlsynth.config."""
    from ltlsynth.config import Options
    from ltlsynth.synth.baselines.fvi import FviConfig
    from ltlsynth.synth.baselines.vq import VqConfig
    from ltlsynth.synth.lcnfq import LcnfqConfig

    cfg = LcnfqConfig()
    assert {k: getattr(cfg, k) for k in C.ENGINE_DEFAULTS} == C.ENGINE_DEFAULTS
    assert VqConfig().gamma == FviConfig().gamma == Options().discount == C.DISCOUNT
    assert VqConfig().test_horizon == FviConfig().test_horizon == Options().horizon == C.HORIZON
    assert VqConfig().episode_length == Options().episode_length == C.EPISODE_LENGTH


@pytest.mark.parametrize("name", sorted(REFERENCE["configs"]))
def test_bundled_specs_train_with_the_configuration_they_had(name: str):
    """Catches the defaults' move changing what a bundled spec trains (its full LCNFQ
    configuration, recorded before the move, must be the same field by field)."""
    cfg = lcnfq_config(load_spec(str(bundled_spec(name)))).to_dict()
    assert cfg == REFERENCE["configs"][name]


def test_progress_text_is_generated_from_the_defaults():
    """Catches the --help text stating run counts that are not the learner's."""
    text = C.progress_epilog()
    assert f"({C.SCREEN_RUNS} screen runs," in text
    assert f"{C.CONFIRM_RUNS} confirmation runs when all {C.SCREEN_RUNS} succeed" in text
    assert f"examined on {C.EXAM_RUNS} more fresh runs" in text


def _digest(policy) -> str:
    h = hashlib.sha256()
    for k, v in sorted(policy.nets.state_dict().items()):
        h.update(k.encode())
        h.update(v.detach().cpu().numpy().tobytes())
    return h.hexdigest()


#: The tiny Exp 2 run of the weight digests, and the overrides of each recorded digest.
TINY = {"cycles": 2, "episodes": 2, "hidden": 8, "epochs": 2}
DIGESTS = {
    # recorded before the defaults moved; Go-Explore restarts are off by default
    "mars_exp2 cycles=2 episodes=2 hidden=8 epochs=2": {},
    # with the restarts on: the restarted runs are drawn from the trainer's own stream
    "mars_exp2 cycles=2 episodes=2 hidden=8 epochs=2 go_explore=0.5": {"go_explore": 0.5},
}


@pytest.mark.parametrize("key", sorted(DIGESTS))
def test_a_bundled_spec_gives_the_weights_it_gave_before(key: str):
    """Catches a changed default altering a bundled spec's training: the weights of a tiny
    Exp 2 run, bit for bit, against the digest recorded before the defaults moved (float
    reductions differ across CPUs, so only on the kind of machine that recorded it).  With
    Go-Explore off (the default) the weights are those of the learner before it, so the
    switch adds nothing to a run it leaves off; with it on they are reproducible too."""
    m = REFERENCE["machine"]
    if (torch.__version__, platform.machine()) != (m["torch"], m["machine"]):
        pytest.skip("the reference digest was recorded with another torch or CPU")
    want = REFERENCE["weights"][key]
    out = synthesise(str(bundled_spec("mars_exp2")), None, **TINY, **DIGESTS[key])
    assert _digest(out.policy) == want
