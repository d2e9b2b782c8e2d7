"""ltlsynth: LTL-constrained policy synthesis (LCNFQ) and certification.

The public API is re-exported here explicitly.  The LTL and automata names are imported
eagerly (they are light); the names of the numpy- and torch-backed layers (specs, products,
environments, synthesis) are resolved on first use, so ``import ltlsynth`` never imports
torch.
"""

from __future__ import annotations

import importlib
from typing import Any

from ltlsynth import _floats as _floats  # first: pins the float kernels (see there)
from ltlsynth.automata.automaton import Automaton as Automaton
from ltlsynth.automata.automaton import Edge as Edge
from ltlsynth.automata.compare import find_counterexample as find_counterexample
from ltlsynth.automata.hoa import read_hoa as read_hoa
from ltlsynth.automata.hoa import write_hoa as write_hoa
from ltlsynth.automata.language import accepts as accepts
from ltlsynth.automata.translate import translate as translate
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
    "Automaton",
    "Edge",
    "Formula",
    "LtlsynthError",
    "ParseError",
    "__version__",
    "accepts",
    "classify",
    "find_counterexample",
    "holds",
    "nnf",
    "parse",
    "read_hoa",
    "simplify",
    "translate",
    "write_hoa",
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
