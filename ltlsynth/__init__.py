"""ltlsynth: LTL-constrained policy synthesis (LCNFQ) and certification.

The public API is re-exported here explicitly.  The LTL names are imported eagerly (they
need only the standard library); every other name (automata, specs, products, environments,
synthesis) is resolved on first use, so ``import ltlsynth`` -- which every ``ltlsynth``
command pays -- imports neither numpy nor torch.
"""

from __future__ import annotations

import importlib
from typing import Any

from ltlsynth import _floats as _floats  # first: pins the float kernels (see there)
from ltlsynth.errors import LtlsynthError as LtlsynthError
from ltlsynth.errors import ParseError as ParseError
from ltlsynth.ltl.formula import Formula as Formula
from ltlsynth.ltl.parser import parse as parse
from ltlsynth.ltl.rewrite import classify as classify
from ltlsynth.ltl.rewrite import nnf as nnf
from ltlsynth.ltl.rewrite import simplify as simplify
from ltlsynth.ltl.semantics import holds as holds

__version__ = "0.1.0"

#: Lazily resolved public names: name -> module.
_LAZY = {
    "translate": "ltlsynth.automata.translate",
    "accepts": "ltlsynth.automata.language",
    "write_hoa": "ltlsynth.automata.hoa",
    "read_hoa": "ltlsynth.automata.hoa",
    "find_counterexample": "ltlsynth.automata.compare",
    "Edge": "ltlsynth.automata.automaton",
    "Automaton": "ltlsynth.automata.automaton",
    "LabelledEnv": "ltlsynth.envs.base",
    "load_env": "ltlsynth.envs.registry",
    "Spec": "ltlsynth.spec",
    "load_spec": "ltlsynth.spec",
    "build_product": "ltlsynth.spec",
    "Product": "ltlsynth.product",
    "RewardConfig": "ltlsynth.product",
    "Policy": "ltlsynth.synth.policy",
    "load_policy": "ltlsynth.policyfile",
    "save_policy": "ltlsynth.policyfile",
    "LcnfqConfig": "ltlsynth.synth.lcnfq",
}

__all__ = [
    "Formula",
    "LtlsynthError",
    "ParseError",
    "__version__",
    "classify",
    "holds",
    "nnf",
    "parse",
    "simplify",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ltlsynth' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
