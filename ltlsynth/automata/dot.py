"""Draw automata with Graphviz: DOT text through the ``graphviz`` package, SVG and PNG via ``dot``.

The picture shows one state per node (its name when it has one, else its number), an arrow
from a small point into every initial state, one edge per (source, destination, marks) whose
label is the short DNF (:func:`ltlsynth.automata.guards.guard_to_str`) of the union of those
edges' guards, followed by the marks as ``{0 1}`` with each set number bold in its own
colour, and jumps as dashed ``ε`` edges.  A state's self-loops are drawn as one loop whose
label has one line per marks (Graphviz piles parallel loops on each other, and loops on
other sides of a state run into its neighbours or its other edges).  A state-based
automaton carries its marks on the states instead: an accepting state (one whose outgoing
edges are marked) is a double circle, labelled with its marks when there are several sets.

For an LDBA the initial part is drawn in a dashed box and the accepting part in a shaded
one.  The boxes carry no labels of their own (Graphviz would let edge labels run over them);
the title says which box is which, below the formula as the user wrote it and, when it
differs, the formula that was translated.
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

__all__ = ["merged_edges", "picture", "render", "to_dot", "write_atomic"]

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


def _legend(a: Automaton) -> str:
    """The title's key to the boxes and the ε edges, naming only what the picture has."""
    acc = a.accepting_part or frozenset()
    parts = []
    if any(q not in acc for q in range(a.num_states)):
        parts.append("dashed box: initial part")
    parts.append("shaded box: accepting part")
    if a.jumps:
        parts.append("ε: jumps")
    return "; ".join(parts)


def to_dot(
    a: Automaton,
    *,
    name: str | None = None,
    formula: str | None = None,
    translated: str | None = None,
    translated_as: str = "simplified",
) -> str:
    """Return the DOT text of ``a`` (see the module docstring for what is drawn).

    The title is ``formula`` (the user's formula) with ``translated`` below it as
    "``translated_as``: ..." when the two differ; without ``formula`` it is ``name``, else
    the automaton's name.
    """
    import graphviz

    plain = a.name if name is None else name
    lines = [formula] if formula is not None else [plain] if plain else []
    if formula is not None and translated is not None and translated != formula:
        lines.append(f"{translated_as}: {translated}")
    clustered = a.accepting_part is not None
    if clustered:
        lines.append(_legend(a))
    g = graphviz.Digraph(name=(formula or plain) or "automaton")
    # room between ranks and nodes, and labels kept off the arrowheads: edge labels sit at
    # the edge's middle, and with Graphviz's defaults a label ran into the next arrowhead
    g.attr(rankdir="LR", fontname="Helvetica", ranksep="0.9", nodesep="0.45")
    if lines:
        title = "<br/>".join(
            html.escape(t) if i == 0 else f'<font point-size="10">{html.escape(t)}</font>'
            for i, t in enumerate(lines)
        )
        g.attr(label=f"<{title}>", labelloc="t")
    g.attr("node", shape="circle", fontname="Helvetica")
    g.attr("edge", fontname="Helvetica", arrowsize="0.7", labelfloat="false")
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
            ("cluster_initial", sorted(a.initial_part), {"style": "dashed", "color": "grey"}),
            (
                "cluster_accepting",
                sorted(a.accepting_part),
                {"style": "filled", "color": "#c9d6ea", "fillcolor": "#eef3fb"},
            ),
        )
        for cname, states, style in parts:
            if not states:
                continue
            with g.subgraph(name=cname) as sub:
                sub.attr(label="", **style)
                for q in states:
                    add_state(sub, q)
    else:
        for q in range(a.num_states):
            add_state(g, q)
    for i, q in enumerate(dict.fromkeys(a.initial)):
        g.node(f"__init{i}", label="", shape="point", width="0.05")
        g.edge(f"__init{i}", str(q))
    loops: dict[int, list[str]] = {}
    for (src, dst, marks), guard in merged_edges(a).items():
        label = html.escape(G.guard_to_str(guard, a.aps, "dot"))
        if marks and not state_based:
            label += " " + _marks_html(marks)
        if src == dst:
            loops.setdefault(src, []).append(label)
        else:
            g.edge(str(src), str(dst), label=f"<{label}>")
    for q, labels in loops.items():
        g.edge(str(q), str(q), label=f"<{'<br/>'.join(labels)}>")
    for s, d in dict.fromkeys(a.jumps):
        g.edge(str(s), str(d), label="ε", style="dashed")
    return g.source


def merged_edges(a: Automaton) -> dict[tuple[int, int, frozenset[int]], int]:
    """Map each (source, destination, marks) of ``a``'s edges to the union of their guards.

    These are the labels of the picture: a union is printed as one short DNF.

    The keys are in the order of their first edge, so the DOT text is deterministic.
    """
    out: dict[tuple[int, int, frozenset[int]], int] = {}
    for e in a.edges:
        key = (e.src, e.dst, frozenset(e.marks))
        out[key] = out.get(key, 0) | e.guard
    return out


def render(
    a: Automaton, path: str | os.PathLike[str], fmt: str = "svg", **title: str | None
) -> Path:
    """Render ``a`` to an SVG or PNG file with Graphviz's ``dot``, written atomically.

    ``title`` takes :func:`to_dot`'s ``formula``/``translated``/``translated_as``.  Raises
    :class:`ToolError` when the ``dot`` binary is missing or fails.
    """
    target = Path(path)
    write_atomic(target, picture(a, fmt, **title))
    return target


def picture(a: Automaton, fmt: str = "svg", **title: str | None) -> bytes:
    """Return the SVG or PNG bytes of ``a`` (see :func:`render`)."""
    import graphviz

    if fmt not in ("svg", "png"):
        raise ToolError(f"unknown picture format {fmt!r} (svg or png)")
    source = graphviz.Source(to_dot(a, **title))  # type: ignore[arg-type]
    try:
        data = source.pipe(format=fmt)
    except graphviz.ExecutableNotFound:
        raise ToolError(
            "Graphviz's 'dot' program was not found on PATH: install graphviz "
            "(e.g. 'apt-get install graphviz') to render pictures"
        ) from None
    except graphviz.CalledProcessError as exc:
        raise ToolError(f"Graphviz's 'dot' failed: {exc}") from None
    return data


def write_atomic(target: Path, data: bytes) -> None:
    """Write ``data`` to ``target`` through a temporary file in the same folder and a rename.

    Like :func:`ltlsynth._io.write_atomic`, with an ``OSError`` turned into one
    :class:`~ltlsynth.errors.LtlsynthError` line.
    """
    try:
        _io.write_atomic(target, data)
    except OSError as exc:
        raise LtlsynthError(f"cannot write {target}: {exc.strerror}") from None
