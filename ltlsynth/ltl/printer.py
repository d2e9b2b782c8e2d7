"""Print formulas in Spot, spin, LBT, LaTeX and Unicode syntax.

:func:`to_spot` (what ``str(f)`` prints) and :func:`to_unicode` print minimal parentheses for
Spot's precedences (see :mod:`ltlsynth.ltl.parser`) and read back exactly:
``parse(to_spot(f)) == f``.  :func:`to_spin` and :func:`to_lbt` target tools without some
operators and expand them first with :func:`expand_weak` (``a W b`` is ``b R (a | b)``,
``a M b`` is ``b U (a & b)``; spin also loses ``xor``: ``a xor b`` is ``!(a <-> b)``); those
expansions repeat an operand, so nested ``W``/``M`` can grow the text.

All printers are iterative (no recursion on the formula's depth); the infix printers emit
pieces and join them once, so their cost is linear in the text they print.
"""

from __future__ import annotations

import re
from collections.abc import Callable

from ltlsynth.errors import FormulaError
from ltlsynth.ltl import formula as formula_module
from ltlsynth.ltl.formula import (
    And,
    Ap,
    Binary,
    Constant,
    Equiv,
    Formula,
    M,
    Not,
    Or,
    R,
    U,
    Unary,
    W,
    Xor,
    _NAry,
)

__all__ = [
    "expand_weak",
    "quote_ap",
    "to_latex",
    "to_lbt",
    "to_spin",
    "to_spot",
    "to_unicode",
]

# Binding levels, loosest first (Spot's parsetl.yy); atoms bind tightest.
_LEVEL = {
    "->": 1,
    "<->": 1,
    "|": 2,
    "xor": 3,
    "&": 4,
    "U": 5,
    "R": 5,
    "W": 5,
    "M": 5,
}
_RIGHT_ASSOC = {1, 5}
_UNARY_LEVEL = 6
_ATOM_LEVEL = 7

# Names Spot's scanner reads as an atomic proposition without quotes (its <INITIAL> rules).
_BARE = re.compile(r"(?:[a-zA-EH-WYZ_.][a-zA-Z0-9_.]*|[FGX][0-9][a-zA-Z0-9_.]*)\Z")
_KEYWORDS = {"U", "R", "V", "W", "M", "xor", "first_match"}


def quote_ap(name: str) -> str:
    """Return ``name`` as Spot reads it back: bare if it is a plain identifier, else quoted."""
    if _BARE.match(name) and name not in _KEYWORDS and name.lower() not in ("true", "false"):
        return name
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _infix(
    f: Formula,
    *,
    ops: dict[str, str],
    unary: dict[str, str],
    const: tuple[str, str],
    ap: Callable[[str], str],
    lpar: str = "(",
    rpar: str = ")",
) -> str:
    """Print ``f`` infix with minimal parentheses for Spot's precedences.

    The text is emitted piece by piece from an explicit stack and joined once, so time and
    memory are linear in the length of the output.  (Memoising the text of every
    subformula, as the other printers do, costs the sum of all suffix lengths on a chain
    such as ``a U a U … a``: quadratic.)  Only each node's binding level is memoised.
    """
    level: dict[Formula, int] = {}
    for node in f.subformulas():
        if isinstance(node, Constant | Ap):
            level[node] = _ATOM_LEVEL
        elif isinstance(node, Unary):
            level[node] = _UNARY_LEVEL
        elif isinstance(node, Binary | _NAry):
            level[node] = _LEVEL[node.kind]
        else:  # pragma: no cover - every node class is handled above
            raise TypeError(type(node).__name__)
    out: list[str] = []
    stack: list[Formula | str] = [f]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        node = item
        if isinstance(node, Constant):
            out.append(const[0] if node.value else const[1])
        elif isinstance(node, Ap):
            out.append(ap(node.name))
        elif isinstance(node, Unary):
            out.append(unary[node.kind])
            if level[node.arg] < _UNARY_LEVEL:
                stack.extend((rpar, node.arg, lpar))
            else:
                stack.append(node.arg)
        elif isinstance(node, Binary):
            lvl = level[node]
            ll, rl = level[node.left], level[node.right]
            right_assoc = lvl in _RIGHT_ASSOC
            parts: list[Formula | str] = []
            if ll < lvl or (ll == lvl and right_assoc):
                parts += [lpar, node.left, rpar]
            else:
                parts.append(node.left)
            parts.append(f" {ops[node.kind]} ")
            if rl < lvl or (rl == lvl and not right_assoc):
                parts += [lpar, node.right, rpar]
            else:
                parts.append(node.right)
            stack.extend(reversed(parts))
        else:
            assert isinstance(node, _NAry)
            lvl = level[node]
            sep = f" {ops[node.kind]} "
            parts = []
            for i, a in enumerate(node.args):
                if i:
                    parts.append(sep)
                parts += [lpar, a, rpar] if level[a] <= lvl else [a]
            stack.extend(reversed(parts))
    return "".join(out)


_SPOT_OPS = {k: k for k in _LEVEL}
_SPOT_UNARY = {"!": "!", "X": "X ", "F": "F ", "G": "G "}


def to_spot(f: Formula) -> str:
    """Return ``f`` in Spot syntax with minimal parentheses; ``parse`` reads it back exactly."""
    return _infix(f, ops=_SPOT_OPS, unary=_SPOT_UNARY, const=("true", "false"), ap=quote_ap)


formula_module._TEXT[0] = to_spot  # str(f) prints Spot syntax

_UNICODE_OPS = {
    "->": "→",
    "<->": "↔",
    "|": "∨",
    "xor": "⊕",
    "&": "∧",
    "U": "U",
    "R": "R",
    "W": "W",
    "M": "M",
}
_UNICODE_UNARY = {"!": "¬", "X": "○", "F": "◇", "G": "□"}


def to_unicode(f: Formula) -> str:
    """Return ``f`` with Unicode symbols (□ ◇ ○ ¬ ∧ ∨ → ↔ ⊕); Spot's parser reads them back."""
    return _infix(f, ops=_UNICODE_OPS, unary=_UNICODE_UNARY, const=("true", "false"), ap=quote_ap)


_LATEX_OPS = {
    "->": r"\rightarrow",
    "<->": r"\leftrightarrow",
    "|": r"\lor",
    "xor": r"\oplus",
    "&": r"\land",
    "U": r"\mathbin{\mathsf{U}}",
    "R": r"\mathbin{\mathsf{R}}",
    "W": r"\mathbin{\mathsf{W}}",
    "M": r"\mathbin{\mathsf{M}}",
}
_LATEX_UNARY = {
    "!": r"\lnot ",
    "X": r"\mathsf{X} ",
    "F": r"\mathsf{F} ",
    "G": r"\mathsf{G} ",
}
_LATEX_ESCAPES = {
    "\\": r"\backslash{}",
    "{": r"\{",
    "}": r"\}",
    "_": r"\_",
    "#": r"\#",
    "$": r"\$",
    "%": r"\%",
    "&": r"\&",
    "^": r"\hat{}",
    "~": r"\sim{}",
}


def _latex_ap(name: str) -> str:
    if len(name) == 1 and name.isascii() and name.isalpha():
        return name
    return r"\mathit{" + "".join(_LATEX_ESCAPES.get(c, c) for c in name) + "}"


def to_latex(f: Formula) -> str:
    r"""Return ``f`` as a LaTeX math-mode string (``\mathsf{G}``, ``\land``, ...)."""
    return _infix(
        f,
        ops=_LATEX_OPS,
        unary=_LATEX_UNARY,
        const=(r"\top", r"\bot"),
        ap=_latex_ap,
        lpar=r"\left(",
        rpar=r"\right)",
    )


def expand_weak(f: Formula, *, xor: bool = False) -> Formula:
    """Rewrite ``W`` and ``M`` (and, if ``xor``, ``xor``) into ``U``, ``R``, ``<->`` and ``!``.

    ``a W b`` becomes ``b R (a | b)``, ``a M b`` becomes ``b U (a & b)``, ``a xor b`` becomes
    ``!(a <-> b)``: language-preserving identities, applied bottom-up.
    """
    memo: dict[Formula, Formula] = {}
    for node in f.subformulas():
        if isinstance(node, Unary):
            new: Formula = type(node)(memo[node.arg])
        elif isinstance(node, Binary):
            left, right = memo[node.left], memo[node.right]
            if isinstance(node, W):
                new = R(right, Or(left, right))
            elif isinstance(node, M):
                new = U(right, And(left, right))
            elif isinstance(node, Xor) and xor:
                new = Not(Equiv(left, right))
            else:
                new = type(node)(left, right)
        elif isinstance(node, _NAry):
            new = type(node)(*(memo[a] for a in node.args))
        else:
            new = node
        memo[node] = new
    return memo[f]


_SPIN_NAME = re.compile(r"[a-z][a-zA-Z0-9_]*\Z")
_SPIN_OPS = {"&": "&&", "|": "||", "->": "->", "<->": "<->", "U": "U", "R": "V"}
_SPIN_UNARY = {"!": "!", "X": "X ", "F": "<> ", "G": "[] "}


def _spin_ap(name: str) -> str:
    if not _SPIN_NAME.match(name) or name in ("true", "false"):
        raise FormulaError(
            f"atomic proposition {name!r} cannot be written in spin syntax "
            "(spin names are [a-z][a-zA-Z0-9_]*)"
        )
    return name


def to_spin(f: Formula) -> str:
    """Return ``f`` in spin's LTL syntax (``[] <> X U V ! && || -> <->``).

    spin has no ``W``, ``M`` or ``xor``; they are expanded first (:func:`expand_weak`).
    Binary operands are always parenthesised, so spin's own precedences do not matter.
    Raises :class:`~ltlsynth.errors.FormulaError` for an AP name spin cannot read.
    """
    g = expand_weak(f, xor=True)
    out: list[str] = []
    stack: list[Formula | str] = [g]
    while stack:  # emit pieces (linear in the output; see _infix)
        node = stack.pop()
        if isinstance(node, str):
            out.append(node)
        elif isinstance(node, Constant):
            out.append("true" if node.value else "false")
        elif isinstance(node, Ap):
            out.append(_spin_ap(node.name))
        elif isinstance(node, Unary):
            out.append(_SPIN_UNARY[node.kind])
            wrap = isinstance(node.arg, Binary | _NAry)  # binary operands: parenthesised
            stack.extend((")", node.arg, "(") if wrap else (node.arg,))
        elif isinstance(node, Binary | _NAry):
            parts: list[Formula | str] = []
            for i, c in enumerate(node.children):
                if i:
                    parts.append(f" {_SPIN_OPS[node.kind]} ")
                parts += ["(", c, ")"] if isinstance(c, Binary | _NAry) else [c]
            stack.extend(reversed(parts))
    return "".join(out)


_LBT_NAME = re.compile(r"p[0-9]+\Z")
_LBT_BINARY = {"&": "&", "|": "|", "->": "i", "<->": "e", "xor": "^", "U": "U", "R": "V"}
_LBT_UNARY = {"!": "!", "X": "X", "F": "F", "G": "G"}


def _lbt_ap(name: str) -> str:
    if _LBT_NAME.match(name):
        return name
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_lbt(f: Formula) -> str:
    """Return ``f`` in LBT's prefix syntax (``! & | i e ^ X F G U V t f``).

    Names ``p0``, ``p1``, ... print as they are (LBT's own convention); any other name is
    double-quoted, as ltl2dstar and Spot accept.  ``W`` and ``M`` are expanded first
    (:func:`expand_weak`); n-ary ``&``/``|`` become nested binary ones.
    """
    g = expand_weak(f)
    out: list[str] = []
    stack: list[Formula | str] = [g]
    while stack:  # emit pieces (linear in the output; see _infix)
        node = stack.pop()
        if isinstance(node, str):
            out.append(node)
        elif isinstance(node, Constant):
            out.append("t" if node.value else "f")
        elif isinstance(node, Ap):
            out.append(_lbt_ap(node.name))
        elif isinstance(node, Unary):
            out.append(_LBT_UNARY[node.kind])
            stack.append(node.arg)
        elif isinstance(node, Binary):
            out.append(_LBT_BINARY[node.kind])
            stack.extend((node.right, node.left))
        elif isinstance(node, _NAry):
            out.extend([_LBT_BINARY[node.kind]] * (len(node.args) - 1))
            stack.extend(reversed(node.args))
    return " ".join(out)
