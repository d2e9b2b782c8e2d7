"""The translation modules import one way: constructors ← tableau, af ← ldba ← translate.

Checked on the source (every ``import``, including those inside functions), so a lazy import
that closes a circle again is caught too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import ltlsynth.automata as pkg

ROOT = Path(pkg.__file__).parent
#: module -> the translation modules it may import.
ALLOWED = {
    "constructors": set(),
    "tableau": {"constructors"},
    "af": {"constructors"},
    "ldba": {"constructors", "tableau", "af"},
    "translate": {"constructors", "tableau", "af", "ldba"},
}


def _imports(name: str) -> set[str]:
    tree = ast.parse((ROOT / f"{name}.py").read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            mod = node.module
            if mod == "ltlsynth.automata":
                found.update(a.name for a in node.names)
            elif mod.startswith("ltlsynth.automata."):
                found.add(mod.split(".")[2])
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ltlsynth.automata."):
                    found.add(a.name.split(".")[2])
    return found & set(ALLOWED)


@pytest.mark.parametrize("name", sorted(ALLOWED))
def test_translation_modules_import_downwards_only(name):
    """No translation module imports one above it (the translate ↔ ldba ↔ af circle is gone)."""
    assert _imports(name) <= ALLOWED[name], name
