"""The LTL formula AST: frozen, hashable, structurally compared, hash-consed nodes.

Every node is interned: building the same formula twice yields the same object, so equality is
usually an identity test, and the hash is structural (computed once from the children), never
taken from ``id``.  Constructors apply only trivial identities — nested ``And``/``Or`` are
flattened and a one-argument ``And``/``Or`` is its argument — so that ``parse(str(f)) == f``
holds exactly.  Language-preserving rewriting lives in :mod:`ltlsynth.ltl.rewrite`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, ClassVar

__all__ = [
    "FALSE",
    "TRUE",
    "And",
    "Ap",
    "Binary",
    "Constant",
    "Equiv",
    "F",
    "Formula",
    "G",
    "Implies",
    "M",
    "Not",
    "Or",
    "R",
    "U",
    "Unary",
    "W",
    "X",
    "Xor",
]


#: How ``str(f)`` prints a formula: Spot's syntax, :func:`ltlsynth.ltl.printer.to_spot`, which
#: installs itself here when :mod:`ltlsynth.ltl` is imported (the printer is built on these
#: classes, so this module cannot import it).
def _class_name(f: Formula) -> str:
    return type(f).__name__


_TEXT: list[Callable[[Formula], str]] = [_class_name]


class Formula:
    """Base class of all LTL formula nodes.

    ``str(f)`` prints Spot syntax.  Python operators build formulas: ``~a`` (not), ``a & b``,
    ``a | b``, ``a >> b`` (implies).
    """

    __slots__ = ("__weakref__", "_hash", "_text")
    _cache: ClassVar[dict[tuple[Any, ...], Formula]] = {}
    #: Short operator name, e.g. ``"U"`` or ``"ap"``.
    kind: ClassVar[str] = ""

    _hash: int

    @classmethod
    def _intern(cls, key: tuple[Any, ...]) -> Formula:
        node = Formula._cache.get(key)
        if node is None:
            node = object.__new__(cls)
            node._init(*key[1:])
            # Structural hash: the class name, not the class object (whose hash is its id).
            object.__setattr__(node, "_hash", hash((cls.__name__, *key[1:])))
            Formula._cache[key] = node
        return node

    def _init(self, *args: Any) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if not isinstance(other, Formula) or self._hash != other._hash:
            return False
        return type(self) is type(other) and self._key() == other._key()

    def __ne__(self, other: object) -> bool:
        return not self == other

    def _key(self) -> tuple[Any, ...]:  # pragma: no cover - overridden
        raise NotImplementedError

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), self._key())

    def __copy__(self) -> Formula:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> Formula:
        return self

    @property
    def children(self) -> tuple[Formula, ...]:
        """The direct subformulas, left to right."""
        return ()

    def __str__(self) -> str:
        # Printed once per node: the translator names every automaton it builds by its
        # formula, thousands of times per formula on the larger ones.
        try:
            return str(self._text)  # type: ignore[attr-defined]
        except AttributeError:
            text = _TEXT[0](self)
            if _TEXT[0] is not _class_name:  # cache Spot's syntax only, never the stand-in
                object.__setattr__(self, "_text", text)
            return text

    def __repr__(self) -> str:
        return f"parse({str(self)!r})"

    # Python operators as builders (structural, no simplification).
    def __invert__(self) -> Formula:
        return Not(self)

    def __and__(self, other: Formula) -> Formula:
        return And(self, other)

    def __or__(self, other: Formula) -> Formula:
        return Or(self, other)

    def __rshift__(self, other: Formula) -> Formula:
        return Implies(self, other)

    def subformulas(self) -> Iterator[Formula]:
        """Yield every distinct subformula once, children before parents."""
        seen: set[Formula] = set()
        stack: list[tuple[Formula, bool]] = [(self, False)]
        while stack:
            node, expanded = stack.pop()
            if node in seen:
                continue
            if expanded:
                seen.add(node)
                yield node
            else:
                stack.append((node, True))
                stack.extend((c, False) for c in reversed(node.children) if c not in seen)

    def aps(self) -> frozenset[str]:
        """The names of the atomic propositions that occur in the formula."""
        return frozenset(n.name for n in self.subformulas() if isinstance(n, Ap))

    def size(self) -> int:
        """The number of nodes of the formula's syntax tree (shared subtrees counted again)."""
        return 1 + sum(c.size() for c in self.children)

    def depth(self) -> int:
        """The height of the syntax tree (an atom has depth 0)."""
        return 1 + max((c.depth() for c in self.children), default=-1)


class Constant(Formula):
    """``true`` or ``false``; use the singletons :data:`TRUE` and :data:`FALSE`."""

    __slots__ = ("value",)
    kind = "const"
    value: bool

    def __new__(cls, value: bool) -> Constant:
        return cls._intern((cls, bool(value)))  # type: ignore[return-value]

    def _init(self, value: bool) -> None:
        object.__setattr__(self, "value", value)

    def _key(self) -> tuple[Any, ...]:
        return (self.value,)


TRUE = Constant(True)
FALSE = Constant(False)


class Ap(Formula):
    """An atomic proposition, named by any non-empty string."""

    __slots__ = ("name",)
    kind = "ap"
    name: str

    def __new__(cls, name: str) -> Ap:
        if not isinstance(name, str) or not name:
            raise ValueError("an atomic proposition needs a non-empty string name")
        return cls._intern((cls, name))  # type: ignore[return-value]

    def _init(self, name: str) -> None:
        object.__setattr__(self, "name", name)

    def _key(self) -> tuple[Any, ...]:
        return (self.name,)


class Unary(Formula):
    """A node with one operand ``arg``."""

    __slots__ = ("arg",)
    arg: Formula

    def __new__(cls, arg: Formula) -> Unary:
        if not isinstance(arg, Formula):
            raise TypeError(f"{cls.__name__} takes a Formula, not {type(arg).__name__}")
        return cls._intern((cls, arg))  # type: ignore[return-value]

    def _init(self, arg: Formula) -> None:
        object.__setattr__(self, "arg", arg)

    def _key(self) -> tuple[Any, ...]:
        return (self.arg,)

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


class Not(Unary):
    """Negation ``! a``."""

    __slots__ = ()
    kind = "!"


class X(Unary):
    """Next ``X a``."""

    __slots__ = ()
    kind = "X"


class F(Unary):
    """Eventually ``F a``."""

    __slots__ = ()
    kind = "F"


class G(Unary):
    """Always ``G a``."""

    __slots__ = ()
    kind = "G"


class Binary(Formula):
    """A node with two operands ``left`` and ``right``."""

    __slots__ = ("left", "right")
    left: Formula
    right: Formula

    def __new__(cls, left: Formula, right: Formula) -> Binary:
        if not isinstance(left, Formula) or not isinstance(right, Formula):
            raise TypeError(f"{cls.__name__} takes two Formulas")
        return cls._intern((cls, left, right))  # type: ignore[return-value]

    def _init(self, left: Formula, right: Formula) -> None:
        object.__setattr__(self, "left", left)
        object.__setattr__(self, "right", right)

    def _key(self) -> tuple[Any, ...]:
        return (self.left, self.right)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.left, self.right))

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


class Implies(Binary):
    """Implication ``a -> b``."""

    __slots__ = ()
    kind = "->"


class Equiv(Binary):
    """Equivalence ``a <-> b``."""

    __slots__ = ()
    kind = "<->"


class Xor(Binary):
    """Exclusive or ``a xor b``."""

    __slots__ = ()
    kind = "xor"


class U(Binary):
    """Strong until ``a U b``: b eventually holds, and a holds until then."""

    __slots__ = ()
    kind = "U"


class R(Binary):
    """Release ``a R b``: b holds up to and including the first position where a holds."""

    __slots__ = ()
    kind = "R"


class W(Binary):
    """Weak until ``a W b``: ``(a U b) | G a``."""

    __slots__ = ()
    kind = "W"


class M(Binary):
    """Strong release ``a M b``: ``a R b`` with a required to hold eventually."""

    __slots__ = ()
    kind = "M"


class _NAry(Formula):
    """A commutative-associative node with two or more operands ``args`` (kept in order)."""

    __slots__ = ("args",)
    args: tuple[Formula, ...]

    def __new__(cls, *args: Formula) -> Formula:  # type: ignore[misc]
        flat: list[Formula] = []
        for a in args:
            if not isinstance(a, Formula):
                raise TypeError(f"{cls.__name__} takes Formulas, not {type(a).__name__}")
            if type(a) is cls:
                flat.extend(a.args)
            else:
                flat.append(a)
        if not flat:
            return TRUE if cls is And else FALSE
        if len(flat) == 1:
            return flat[0]
        return cls._intern((cls, tuple(flat)))

    def _init(self, args: tuple[Formula, ...]) -> None:
        object.__setattr__(self, "args", args)

    def _key(self) -> tuple[Any, ...]:
        return (self.args,)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), self.args)

    @property
    def children(self) -> tuple[Formula, ...]:
        return self.args


class And(_NAry):
    """Conjunction of two or more formulas; ``And()`` is ``true`` and ``And(a)`` is ``a``."""

    __slots__ = ()
    kind = "&"


class Or(_NAry):
    """Disjunction of two or more formulas; ``Or()`` is ``false`` and ``Or(a)`` is ``a``."""

    __slots__ = ()
    kind = "|"
