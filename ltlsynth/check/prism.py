"""Export finite MDPs for PRISM and Storm, and ask Storm for the same numbers.

Two formats are written:

* **PRISM language** (:func:`prism_text`): one module with a state variable ``s``, one
  command per choice, and a ``label`` per AP; PRISM (``prism model.nm``) and Storm
  (``storm --prism model.nm``) both read it.  (PRISM's own *explicit* ``.tra`` files start with
  a count line that Storm does not read, so they are not offered.)
* **Storm's explicit format** (:func:`explicit_files`): ``.tra`` (a model-type line, then
  ``state choice successor probability``) and ``.lab`` (``#DECLARATION`` ... ``#END``, then
  ``state label...``), which Storm loads much faster than a large PRISM program
  (``storm --explicit model.tra model.lab``; ``stormpy.build_model_from_explicit``).

A start distribution (``FiniteMDP.start``) becomes an extra first state ``pre`` with one
choice into the distribution, labelled with no AP; a formula φ about the MDP is then
checked as ``X φ`` from ``pre`` (:attr:`Export.shift`).

A product MDP is exported with its *transition* marks turned into *state* labels: a state
of the export is a pair (product state, marks of the move that entered it), labelled
``acc0``, ``acc1``, ... by those marks, so that generalised Büchi acceptance on transitions
becomes ``G F "acc0" & G F "acc1" ...`` on states (Baier & Katoen, *Principles of Model
Checking*, 2008, the usual transition-to-state conversion).
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Literal

import numpy as np

from ltlsynth._io import write_atomic
from ltlsynth.check.mdp import FiniteMDP, ProductMDP, _ranges, reachable_part
from ltlsynth.errors import CheckError
from ltlsynth.ltl import formula as Fm
from ltlsynth.ltl.parser import parse

__all__ = [
    "Export",
    "explicit_files",
    "export",
    "export_product",
    "ltl_to_prism",
    "marks_model",
    "prism_text",
    "storm_acceptance",
    "storm_value",
    "write_explicit",
    "write_prism",
]

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_RESERVED = {
    "init",
    "deadlock",
    "true",
    "false",
    "s",
    "min",
    "max",
    "mdp",
    "dtmc",
    "module",
    "endmodule",
    "label",
    "formula",
    "const",
    "X",
    "F",
    "G",
    "U",
    "W",
    "R",
}


@dataclass(frozen=True)
class Export:
    """A model ready for PRISM/Storm: the MDP written, and how to read formulas on it.

    ``mdp`` is the exported MDP (with the extra ``pre`` state prepended when ``shift``);
    ``names[ap]`` is the PRISM label of each AP; ``shift`` says that a formula about the
    original MDP must be checked as ``X φ`` (the start is a distribution); ``kind`` is
    ``"mdp"`` or ``"dtmc"`` (one choice per state).
    """

    mdp: FiniteMDP
    names: Mapping[str, str]
    shift: bool
    kind: Literal["mdp", "dtmc"]


def _label_names(aps: tuple[str, ...]) -> dict[str, str]:
    out: dict[str, str] = {}
    for i, ap in enumerate(aps):
        name = ap if _IDENT.match(ap) and ap not in _RESERVED else f"ap{i}"
        while name in out.values():
            name = f"{name}_{i}"
        out[ap] = name
    return out


def export(mdp: FiniteMDP, *, kind: Literal["mdp", "dtmc"] | None = None) -> Export:
    """Prepare ``mdp`` for writing: its reachable part, the start state, labels, model type."""
    if kind is None:
        kind = "dtmc" if int(np.diff(mdp.row_groups).max()) == 1 else "mdp"
    if kind == "dtmc" and int(np.diff(mdp.row_groups).max()) != 1:
        raise CheckError("a DTMC export needs exactly one choice per state")
    names = _label_names(mdp.aps)
    # Storm sizes an explicit model by the states that occur in it: unreachable states at
    # the end would make its labelling too long, and they carry no information anyway.
    mdp, _ = reachable_part(mdp)
    if mdp.start is None:
        return Export(mdp, names, False, kind)
    st = mdp.start
    s0 = np.flatnonzero(st > 0)
    groups = np.concatenate([[0], mdp.row_groups + 1])
    ptr = np.concatenate([[0], mdp.row_ptr + len(s0)])
    succ = np.concatenate([s0 + 1, mdp.succ + 1])
    prob = np.concatenate([st[s0], mdp.prob])
    labels = np.concatenate([[0], mdp.labels])
    ra = np.concatenate([[0], mdp.actions_of_rows])
    shifted = FiniteMDP(groups, ptr, succ, prob, labels, mdp.aps, 0, ra, mdp.action_names)
    return Export(shifted, names, True, kind)


def _coalesced(m: FiniteMDP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(row, successor, probability)`` with duplicate successors of a row summed.

    Storm's parsers refuse a row that names a successor twice (a product sends several
    moves to its one sink); zero-probability entries are dropped.
    """
    mat = m.matrix.copy()
    mat.sum_duplicates()
    mat.eliminate_zeros()
    rows = np.repeat(np.arange(m.num_choices, dtype=np.int64), np.diff(mat.indptr))
    return rows, mat.indices.astype(np.int64), mat.data.astype(np.float64)


def _prob(p: float) -> str:
    return repr(float(p))


def prism_text(model: FiniteMDP | Export) -> str:
    """Return the model in the PRISM language (PRISM and Storm read it)."""
    ex = model if isinstance(model, Export) else export(model)
    m = ex.mdp
    n = m.num_states
    lines = [ex.kind, "", "module M", f"  s : [0..{max(n - 1, 0)}] init {m.initial};"]
    rows, dst, pr = _coalesced(m)
    ptr = np.searchsorted(rows, np.arange(m.num_choices + 1))
    for s in range(n):
        for r in range(int(m.row_groups[s]), int(m.row_groups[s + 1])):
            lo, hi = int(ptr[r]), int(ptr[r + 1])
            upd = " + ".join(f"{_prob(pr[e])}:(s'={int(dst[e])})" for e in range(lo, hi))
            lines.append(f"  [] s={s} -> {upd};")
    lines += ["endmodule", ""]
    for i, ap in enumerate(m.aps):
        where = np.flatnonzero((m.labels >> i) & 1)
        cond = " | ".join(f"s={int(x)}" for x in where) or "false"
        lines.append(f'label "{ex.names[ap]}" = {cond};')
    return "\n".join(lines) + "\n"


def explicit_files(model: FiniteMDP | Export) -> tuple[str, str]:
    """Return the ``.tra`` and ``.lab`` texts of Storm's explicit format."""
    ex = model if isinstance(model, Export) else export(model)
    m = ex.mdp
    rows, dst, pr = _coalesced(m)
    src = m.state_of_row[rows]
    local = rows - m.row_groups[src]
    if ex.kind == "mdp":
        body = "\n".join(
            f"{a} {b} {c} {_prob(p)}"
            for a, b, c, p in zip(
                src.tolist(), local.tolist(), dst.tolist(), pr.tolist(), strict=True
            )
        )
    else:
        body = "\n".join(
            f"{a} {c} {_prob(p)}"
            for a, c, p in zip(src.tolist(), dst.tolist(), pr.tolist(), strict=True)
        )
    tra = f"{ex.kind}\n{body}\n"
    names = [ex.names[ap] for ap in m.aps]
    lab = ["#DECLARATION", " ".join(["init", *names]), "#END"]
    for s in range(m.num_states):
        row = [names[i] for i in range(len(names)) if int(m.labels[s]) >> i & 1]
        if s == m.initial:
            row.insert(0, "init")
        if row:
            lab.append(f"{s} {' '.join(row)}")
    return tra, "\n".join(lab) + "\n"


def write_prism(model: FiniteMDP | Export, path: str | os.PathLike[str]) -> None:
    """Write the PRISM-language text to ``path``, atomically."""
    write_atomic(path, prism_text(model))


def write_explicit(model: FiniteMDP | Export, stem: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``stem.tra`` and ``stem.lab`` (Storm's explicit format), atomically."""
    tra, lab = explicit_files(model)
    base = Path(stem)
    tra_path, lab_path = base.with_name(base.name + ".tra"), base.with_name(base.name + ".lab")
    write_atomic(tra_path, tra)
    write_atomic(lab_path, lab)
    return tra_path, lab_path


# ---------------------------------------------------------------------- formulas
def ltl_to_prism(formula: Fm.Formula | str, names: Mapping[str, str]) -> str:
    """Print an LTL formula in PRISM/Storm syntax, fully parenthesised.

    Storm's parser gives the unary temporal operators a lower precedence than ``&`` (it reads
    ``G F a & F b`` as ``G F (a & F b)``), so every operand is bracketed.  ``W``, ``R``,
    ``M``, ``xor`` and ``<->`` are expanded into ``U``, ``G``, ``!``, ``&`` and ``|``.
    """
    f = parse(formula) if isinstance(formula, str) else formula

    def go(g: Fm.Formula) -> str:
        if isinstance(g, Fm.Constant):
            return "true" if g.value else "false"
        if isinstance(g, Fm.Ap):
            if g.name not in names:
                raise CheckError(f"AP {g.name!r} is not a label of the exported model")
            return f'"{names[g.name]}"'
        if isinstance(g, Fm.Not):
            return f"(!{go(g.arg)})"
        if isinstance(g, Fm.X):
            return f"(X {go(g.arg)})"
        if isinstance(g, Fm.F):
            return f"(F {go(g.arg)})"
        if isinstance(g, Fm.G):
            return f"(G {go(g.arg)})"
        if isinstance(g, Fm.And):
            return "(" + " & ".join(go(a) for a in g.args) + ")"
        if isinstance(g, Fm.Or):
            return "(" + " | ".join(go(a) for a in g.args) + ")"
        if isinstance(g, Fm.Binary):
            a, b = go(g.left), go(g.right)
            if isinstance(g, Fm.U):
                return f"({a} U {b})"
            if isinstance(g, Fm.W):
                return f"(({a} U {b}) | (G {a}))"
            if isinstance(g, Fm.R):
                return f"(!((!{a}) U (!{b})))"
            if isinstance(g, Fm.M):
                return f"({b} U ({a} & {b}))"
            if isinstance(g, Fm.Implies):
                return f"((!{a}) | {b})"
            if isinstance(g, Fm.Equiv):
                return f"(({a} & {b}) | ((!{a}) & (!{b})))"
            if isinstance(g, Fm.Xor):
                return f"(({a} & (!{b})) | ((!{a}) & {b}))"
        raise CheckError(f"cannot print {type(g).__name__} for Storm")

    return go(f)


# ---------------------------------------------------------------------- product marks
def marks_model(pmdp: ProductMDP, choice: np.ndarray | None = None) -> FiniteMDP:
    """The product with its transition marks moved onto states (module docstring).

    States are the pairs (product state, marks of the entering move) that occur, plus the
    initial state with no marks; ``aps`` are ``acc0 ..``; with ``choice`` (a local choice per
    product state) only the chosen row of each state is kept: the policy's Markov chain.
    """
    m = pmdp.mdp
    n = m.num_states
    if choice is None:
        rows = np.arange(m.num_choices)
        groups = m.row_groups
    else:
        choice = np.asarray(choice, dtype=np.int64)
        rows = m.row_groups[:-1] + choice
        groups = np.arange(n + 1)

    cnt = m.row_ptr[rows + 1] - m.row_ptr[rows]
    ents = _ranges(m.row_ptr[rows], cnt)
    k = pmdp.num_sets
    width = 1 << k
    pair = m.succ[ents] * width + pmdp.marks[ents]
    codes = np.unique(np.concatenate([pair, [m.initial * width]]))
    new_x = codes // width
    new_m = codes % width
    # each new state copies the rows of its product state x
    k_rows = np.diff(groups)[new_x]
    new_groups = np.concatenate([[0], np.cumsum(k_rows)])
    row_src = _ranges(groups[new_x], k_rows)  # index into ``rows``
    orig_rows = rows[row_src]
    rcnt = m.row_ptr[orig_rows + 1] - m.row_ptr[orig_rows]
    new_ptr = np.concatenate([[0], np.cumsum(rcnt)])
    e = _ranges(m.row_ptr[orig_rows], rcnt)
    target = np.searchsorted(codes, m.succ[e] * width + pmdp.marks[e])
    init = int(np.searchsorted(codes, m.initial * width))
    return FiniteMDP(
        new_groups,
        new_ptr,
        target,
        m.prob[e],
        new_m,
        tuple(f"acc{j}" for j in range(k)),
        init,
    )


def export_product(pmdp: ProductMDP, choice: np.ndarray | None = None) -> tuple[Export, str]:
    """Prepare a product MDP (or, with ``choice``, its policy chain) for PRISM/Storm.

    Returns the export (states: pairs of product state and entering marks, labels
    ``acc0 ..``) and the property of acceptance on it, ``Pmax=? [G F "acc0" & ...]`` (or
    ``P=? [...]`` on the chain), ready for ``storm --explicit m.tra m.lab --prop ...``.
    """
    mm = marks_model(pmdp, choice)
    ex = export(mm, kind="mdp" if choice is None else "dtmc")
    cond = " & ".join(f'(G (F "{ex.names[a]}"))' for a in mm.aps)
    op = "Pmax" if choice is None else "P"
    return ex, f"{op}=? [ {cond} ]"


# ---------------------------------------------------------------------- Storm
def _stormpy(mod: ModuleType | None) -> ModuleType:
    if mod is not None:
        return mod
    try:
        import stormpy
    except ImportError:
        raise CheckError("Storm is not installed (pip install 'ltlsynth[storm]')") from None
    return stormpy


def _storm_check(ex: Export, prop: str, stormpy: ModuleType | None) -> float:
    sp = _stormpy(stormpy)
    tra, lab = explicit_files(ex)
    with tempfile.TemporaryDirectory(prefix="ltlsynth-storm-") as tmp:
        t, lb = Path(tmp) / "m.tra", Path(tmp) / "m.lab"
        t.write_text(tra, encoding="utf-8")
        lb.write_text(lab, encoding="utf-8")
        try:
            model = sp.build_model_from_explicit(str(t), str(lb))
            props = sp.parse_properties(prop)
            result = sp.model_checking(model, props[0])
        except Exception as exc:  # stormpy raises plain RuntimeErrors
            raise CheckError(f"Storm failed on {prop}: {' '.join(str(exc).split())}") from None
        return float(result.get_value(int(ex.mdp.initial)))


def storm_value(
    mdp: FiniteMDP,
    formula: Fm.Formula | str,
    *,
    optimise: Literal["max", "min"] = "max",
    binding: Mapping[str, str] | None = None,
    stormpy: ModuleType | None = None,
) -> float:
    """Return Storm's ``Pmax=? [φ]`` (or ``Pmin``; ``P`` for a DTMC) from the start of ``mdp``.

    Storm builds its own automaton for φ (independent of ltlsynth's translation).
    ``binding`` maps an AP of φ to the AP of the MDP it reads (default: the same name).
    """
    ex = export(mdp)
    names = dict(ex.names)
    for ap, label in (binding or {}).items():
        if label not in ex.names:
            raise CheckError(f"AP {ap!r} is bound to {label!r}, which the MDP does not have")
        names[ap] = ex.names[label]
    text = ltl_to_prism(formula, names)
    if ex.shift:
        text = f"(X {text})"
    op = "P" if ex.kind == "dtmc" else f"P{optimise}"
    return _storm_check(ex, f"{op}=? [ {text} ]", stormpy)


def storm_acceptance(
    pmdp: ProductMDP, choice: np.ndarray | None = None, *, stormpy: ModuleType | None = None
) -> float:
    """Return Storm's probability of the product's acceptance condition from its start.

    Without ``choice``: ``Pmax=? [G F "acc0" & ...]`` on the product (the optimum); with a
    local choice per product state: ``P=? [...]`` on the policy's Markov chain.
    """
    ex, prop = export_product(pmdp, choice)
    return _storm_check(ex, prop, stormpy)
