"""Draw automata with Graphviz: DOT text through the ``graphviz`` package, SVG and PNG via ``dot``.

The picture shows one state per node (its name when it has one, else its number), an arrow
from a small point into every initial state, edge labels that are short DNF guards
(:func:`ltlsynth.automata.guards.guard_to_str`) followed by the edge's acceptance marks as
``{0 1}`` with each set number bold in its own colour, and jumps as dashed ``ε`` edges.
A state-based automaton carries its marks on the states instead: an accepting state (one
whose outgoing edges are marked) is a double circle, labelled with its marks when there are
several sets.
For an LDBA the initial part and the accepting part are drawn in two clusters.
"""

from __future__ import annotations

import html
import os
from pathlib import Path
from typing import TYPE_CHECKING

from ltlsynth import _io
from ltlsynth.automata import guards as G
from ltlsynth.errors import LtlsynthError, ToolError

if TYPE_CHECKING:
    from ltlsynth.automata.automaton import Automaton

__all__ = ["render", "to_dot", "write_atomic"]

#: Colours of the acceptance sets (cycled), chosen to stay readable on white.
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2")


def _marks_html(marks: frozenset[int]) -> str:
    """The marks as ``{0 1}``, each set number in its colour and bold.

    Plain digits are used rather than circled ones (⓪ ①): common fonts such as DejaVu lack
    ⓪, and the braces match the HOA notation.
    """
    inner = " ".join(
        f'<font color="{COLOURS[m % len(COLOURS)]}"><b>{m}</b></font>' for m in sorted(marks)
    )
    return "{" + inner + "}"


def _uniform_marks(a: Automaton, q: int) -> frozenset[int] | None:
    ms = {e.marks for e in a.out[q]}
    return next(iter(ms)) if len(ms) == 1 else None if ms else frozenset()


def to_dot(a: Automaton, *, name: str | None = None) -> str:
    """Return the DOT text of ``a`` (see the module docstring for what is drawn)."""
    import graphviz

    title = a.name if name is None else name
    g = graphviz.Digraph(name=title or "automaton")
    g.attr(rankdir="LR")
    if title:
        g.attr(label=title, labelloc="t")
    g.attr("node", shape="circle", fontname="Helvetica")
    g.attr("edge", fontname="Helvetica")
    state_based = a.state_based and all(
        _uniform_marks(a, q) is not None for q in range(a.num_states)
    )

    def add_state(sub: graphviz.Digraph, q: int) -> None:
        label = html.escape(a.state_names[q]) if a.state_names else str(q)
        attrs: dict[str, str] = {}
        if state_based:
            ms = _uniform_marks(a, q) or frozenset()
            if ms:
                attrs["shape"] = "doublecircle"
                if a.num_sets > 1:
                    label += "<br/>" + _marks_html(ms)
        sub.node(str(q), label=f"<{label}>", **attrs)

    if a.accepting_part is not None:
        parts = (
            ("cluster_initial", "initial part", sorted(a.initial_part)),
            ("cluster_accepting", "accepting part", sorted(a.accepting_part)),
        )
        for cname, clabel, states in parts:
            if not states:
                continue
            with g.subgraph(name=cname) as sub:
                sub.attr(label=clabel, style="dashed", color="grey")
                for q in states:
                    add_state(sub, q)
    else:
        for q in range(a.num_states):
            add_state(g, q)
    for i, q in enumerate(dict.fromkeys(a.initial)):
        g.node(f"__init{i}", label="", shape="point", width="0.05")
        g.edge(f"__init{i}", str(q))
    for e in a.edges:
        label = html.escape(G.guard_to_str(e.guard, a.aps, "dot"))
        if e.marks and not state_based:
            label += " " + _marks_html(e.marks)
        g.edge(str(e.src), str(e.dst), label=f"<{label}>")
    for s, d in dict.fromkeys(a.jumps):
        g.edge(str(s), str(d), label="ε", style="dashed")
    return g.source


def render(a: Automaton, path: str | os.PathLike[str], fmt: str = "svg") -> Path:
    """Render ``a`` to an SVG or PNG file with Graphviz's ``dot``, written atomically.

    Raises :class:`ToolError` when the ``dot`` binary is missing or fails.
    """
    import graphviz

    if fmt not in ("svg", "png"):
        raise ToolError(f"unknown picture format {fmt!r} (svg or png)")
    source = graphviz.Source(to_dot(a))
    try:
        data = source.pipe(format=fmt)
    except graphviz.ExecutableNotFound:
        raise ToolError(
            "Graphviz's 'dot' program was not found on PATH: install graphviz "
            "(e.g. 'apt-get install graphviz') to render pictures"
        ) from None
    except graphviz.CalledProcessError as exc:
        raise ToolError(f"Graphviz's 'dot' failed: {exc}") from None
    target = Path(path)
    write_atomic(target, data)
    return target


def write_atomic(target: Path, data: bytes) -> None:
    """Write ``data`` to ``target`` through a temporary file in the same folder and a rename.

    Like :func:`ltlsynth._io.write_atomic`, with an ``OSError`` turned into one
    :class:`~ltlsynth.errors.LtlsynthError` line.
    """
    try:
        _io.write_atomic(target, data)
    except OSError as exc:
        raise LtlsynthError(f"cannot write {target}: {exc.strerror}") from None
