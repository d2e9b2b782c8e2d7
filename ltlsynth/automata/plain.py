"""An automaton as plain data (lists, strings, ints): what policy files and certificates hold."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ltlsynth.automata.automaton import Automaton, Edge

__all__ = ["automaton_from_plain", "automaton_to_plain"]


def automaton_to_plain(a: Automaton) -> dict[str, Any]:
    """The automaton as lists/strings/ints (guards as hex strings: they can exceed 64 bits)."""
    return {
        "aps": list(a.aps),
        "num_states": a.num_states,
        "initial": list(a.initial),
        "edges": [[e.src, format(e.guard, "x"), e.dst, sorted(e.marks)] for e in a.edges],
        "num_sets": a.num_sets,
        "jumps": [list(j) for j in a.jumps],
        "accepting_part": None if a.accepting_part is None else sorted(a.accepting_part),
        "state_based": a.state_based,
        "state_names": None if a.state_names is None else list(a.state_names),
        "name": a.name,
    }


def automaton_from_plain(d: Mapping[str, Any]) -> Automaton:
    """Inverse of :func:`automaton_to_plain`."""
    acc = d.get("accepting_part")
    names = d.get("state_names")
    return Automaton(
        aps=tuple(str(x) for x in d["aps"]),
        num_states=int(d["num_states"]),
        initial=tuple(int(x) for x in d["initial"]),
        edges=tuple(
            Edge(int(s), int(str(g), 16), int(t), frozenset(int(m) for m in mk))
            for s, g, t, mk in d["edges"]
        ),
        num_sets=int(d["num_sets"]),
        jumps=tuple((int(s), int(t)) for s, t in d["jumps"]),
        accepting_part=None if acc is None else frozenset(int(x) for x in acc),
        state_based=bool(d.get("state_based", False)),
        state_names=None if names is None else tuple(str(x) for x in names),
        name=str(d.get("name", "")),
    )
