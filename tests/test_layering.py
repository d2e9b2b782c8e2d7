"""The package's layers, checked on the source: no import cycle, no upward import.

Every ``import`` of every module is read from its syntax tree (those under ``if
TYPE_CHECKING:`` excepted: they never run).  A module-level import may only go to a module of
the same or a lower layer (:data:`LAYERS`, docs/architecture.md); the module-level import
graph has no cycle; and an import inside a function is allowed only where it defers a heavy
optional dependency (:data:`HEAVY`) that the importing module does not already pay for at
import time — every other import sits at the top of its module, where a cycle would show.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from functools import cache
from pathlib import Path

import pytest

import ltlsynth

ROOT = Path(ltlsynth.__file__).parent

#: The layers, lowest first: a module may import its own layer and the layers below.
#: Within one layer, packages named on the same line are independent of each other.
LAYERS: list[tuple[str, ...]] = [
    (
        "ltlsynth.errors",
        "ltlsynth._io",
        "ltlsynth.limits",
        "ltlsynth.config",
        "ltlsynth.data",
        "ltlsynth.trust",
        "ltlsynth._floats",
    ),
    ("ltlsynth.progress",),
    ("ltlsynth.ltl",),
    ("ltlsynth.automata", "ltlsynth.envs"),
    ("ltlsynth.product", "ltlsynth.spec_syntax", "ltlsynth.crosscheck", "ltlsynth.testing"),
    ("ltlsynth.scale",),
    ("ltlsynth.spec",),
    ("ltlsynth.synth",),
    ("ltlsynth.policyfile",),
    ("ltlsynth.check", "ltlsynth.plotting"),
    ("ltlsynth.report",),
    ("ltlsynth.pipeline",),
    ("ltlsynth.sweep",),
    ("ltlsynth.cli", "ltlsynth.__main__"),
]

#: Packages of the same layer that must not import each other.
INDEPENDENT = [
    ("ltlsynth.automata", "ltlsynth.envs"),
    ("ltlsynth.check", "ltlsynth.plotting"),
]

#: Heavy or optional third-party modules: the one kind of import allowed inside a function
#: (named in docs/architecture.md, "Deferred imports").
HEAVY = frozenset(
    {
        "numpy",
        "torch",
        "scipy",
        "sympy",
        "networkx",
        "matplotlib",
        "jinja2",
        "cvxpy",
        "stormpy",
        "spot",
        "buddy",
        "ray",
        "gymnasium",
        "graphviz",
        "rich",
        "hypothesis",
    }
)


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = list(p.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _is_type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _targets(node: ast.Import | ast.ImportFrom, module: str) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        pkg = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
        for _ in range(node.level - 1):
            pkg = pkg.rpartition(".")[0]
        base = f"{pkg}.{base}" if base else pkg
    out = []
    for a in node.names:
        sub = f"{base}.{a.name}"
        out.append(sub if sub in MODULES else base)
    return out


@cache
def _imports(module: str) -> tuple[list[str], list[tuple[int, str]]]:
    """(module-level import targets, [(line, target)] of the imports inside functions)."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    top: list[str] = []
    inner: list[tuple[int, str]] = []

    def walk(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if _is_type_checking(child):
                continue
            if isinstance(child, ast.Import | ast.ImportFrom):
                for t in _targets(child, module):
                    (inner.append((child.lineno, t)) if in_function else top.append(t))
            else:
                fn = isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
                walk(child, in_function or fn)

    walk(tree, False)
    return top, inner


def _internal_top(module: str) -> set[str]:
    out = set()
    for t in _imports(module)[0]:
        r = _resolve(t) if t.startswith("ltlsynth") else None
        if r and r != module:
            out.add(r)
    return out


@cache
def _heavy_at_import(module: str) -> frozenset[str]:
    """The heavy modules that importing ``module`` imports (through module-level imports)."""
    seen, stack, heavy = {module}, [module], set()
    while stack:
        m = stack.pop()
        for t in _imports(m)[0]:
            head = t.split(".")[0]
            if head in HEAVY:
                heavy.add(head)
        parents = [m.rsplit(".", k)[0] for k in range(1, m.count("."))]
        for n in (*_internal_top(m), *parents):
            if n not in seen:
                seen.add(n)
                stack.append(n)
    return frozenset(heavy)


def _layer(module: str) -> int | None:
    best, rank = -1, None
    for i, group in enumerate(LAYERS):
        for prefix in group:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, rank = len(prefix), i
    return rank


def _package(module: str) -> str:
    for group in LAYERS:
        for prefix in group:
            if module == prefix or module.startswith(prefix + "."):
                return prefix
    return module


def test_every_module_has_a_layer():
    """A new module must be placed in a layer (else its imports are not checked)."""
    missing = sorted(m for m in MODULES if m != "ltlsynth" and _layer(m) is None)
    assert not missing, missing


def _cycles() -> list[list[str]]:
    graph = {m: _internal_top(m) for m in MODULES if m != "ltlsynth"}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root] & graph.keys())))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w] & graph.keys()))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_no_import_cycle():
    """The module-level import graph is acyclic (a cycle would be closed by a late import)."""
    assert _cycles() == []


def test_cycle_detector_finds_a_planted_cycle(monkeypatch):
    """Plant ``ltl.formula -> ltl.printer -> ltl.formula``: the check must report it."""
    real = _internal_top

    def planted(module: str) -> set[str]:
        extra = {"ltlsynth.ltl.printer"} if module == "ltlsynth.ltl.formula" else set()
        return real(module) | extra

    monkeypatch.setitem(globals(), "_internal_top", planted)
    assert any("ltlsynth.ltl.formula" in c and "ltlsynth.ltl.printer" in c for c in _cycles())


def _upward(module: str) -> list[str]:
    rank = _layer(module)
    bad = []
    for t in sorted(_internal_top(module)):
        tr = _layer(t)
        if rank is None or tr is None:
            continue
        if tr > rank:
            bad.append(t)
        elif tr == rank:
            a, b = _package(module), _package(t)
            if any({a, b} == set(pair) for pair in INDEPENDENT):
                bad.append(t)
    return bad


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "ltlsynth"))
def test_imports_go_down_the_layers(module):
    """No module imports a layer above its own, nor an independent sibling package."""
    assert _upward(module) == []


def test_upward_check_catches_a_planted_upward_import(monkeypatch):
    """Plant ``spec -> pipeline`` (the docs table's old import): the check must flag it."""
    real = _internal_top
    monkeypatch.setitem(
        globals(),
        "_internal_top",
        lambda m: real(m) | ({"ltlsynth.pipeline"} if m == "ltlsynth.spec" else set()),
    )
    assert _upward("ltlsynth.spec") == ["ltlsynth.pipeline"]


def _needless_late_imports(module: str) -> list[str]:
    mine = _heavy_at_import(module)
    bad = []
    for line, t in _imports(module)[1]:
        head = t.split(".")[0]
        if head in HEAVY:
            if head in mine:
                bad.append(f"{module}:{line} {t} (already imported at module level)")
            continue
        if t.startswith("ltlsynth"):
            r = _resolve(t)
            if r is not None and _heavy_at_import(r) - mine:
                continue  # defers the heavy modules that the target pulls in
        bad.append(f"{module}:{line} {t}")
    return bad


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "ltlsynth"))
def test_imports_inside_functions_only_defer_heavy_modules(module):
    """An import inside a function defers a heavy dependency the module does not pay for."""
    assert _needless_late_imports(module) == []


def test_startup_modules_import_nothing_heavy():
    """The LTL and automata layers, the CLI group and ``ltl``/``translate`` pull in no heavy
    module when imported (what keeps ``ltlsynth translate`` fast; issue 25)."""
    light = [
        "ltlsynth.ltl.parser",
        "ltlsynth.automata.translate",
        "ltlsynth.automata.hoa",
        "ltlsynth.automata.compare",
        "ltlsynth.cli",
        "ltlsynth.cli.ltl_cmd",
        "ltlsynth.cli.translate_cmd",
    ]
    assert {m: sorted(_heavy_at_import(m)) for m in light} == {m: [] for m in light}


def test_late_import_check_catches_a_planted_needless_one(monkeypatch):
    """A function-level import of a light module (``ltlsynth.ltl.printer``) is flagged."""
    top, inner = _imports("ltlsynth.spec")
    monkeypatch.setitem(
        globals(), "_imports", lambda m: (top, [*inner, (1, "ltlsynth.ltl.printer")])
    )
    assert "ltlsynth.spec:1 ltlsynth.ltl.printer" in _needless_late_imports("ltlsynth.spec")


def test_the_layers_cover_the_docs():
    """docs/architecture.md names every layer's packages (it shows the layers as they are)."""
    text = (ROOT.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    named = defaultdict(list)
    for group in LAYERS:
        for prefix in group:
            short = prefix.removeprefix("ltlsynth.")
            named[short in text or prefix in text].append(prefix)
    assert named[False] == []
