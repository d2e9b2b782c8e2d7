"""Print formulas (placeholder Spot printer; the full printers land with the parser)."""

from __future__ import annotations

import re

from ltlsynth.ltl.formula import Ap, Binary, Constant, Formula, Unary, _NAry

_PLAIN = re.compile(r"[a-zA-Z_][a-zA-Z0-9_.]*\Z")
_RESERVED = {"true", "false", "U", "R", "W", "M", "V", "xor"}


def _ap(name: str) -> str:
    if _PLAIN.match(name) and name not in _RESERVED and name[0] not in "FGX":
        return name
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_spot(f: Formula) -> str:
    """Return ``f`` in Spot syntax (fully parenthesised binary operands)."""
    if isinstance(f, Constant):
        return "true" if f.value else "false"
    if isinstance(f, Ap):
        return _ap(f.name)
    if isinstance(f, Unary):
        return f"{f.kind}{_wrap(f.arg)}" if f.kind == "!" else f"{f.kind} {_wrap(f.arg)}"
    if isinstance(f, Binary):
        return f"{_wrap(f.left)} {f.kind} {_wrap(f.right)}"
    if isinstance(f, _NAry):
        return f" {f.kind} ".join(_wrap(a) for a in f.args)
    raise TypeError(type(f).__name__)


def _wrap(f: Formula) -> str:
    s = to_spot(f)
    return f"({s})" if isinstance(f, Binary | _NAry) else s
