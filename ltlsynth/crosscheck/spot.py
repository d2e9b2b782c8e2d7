"""Spot as a reference: its translation and its exact language checks (optional ``spot``)."""

from __future__ import annotations

from dataclasses import dataclass

from ltlsynth.automata.automaton import Automaton
from ltlsynth.automata.hoa import read_hoa, write_hoa
from ltlsynth.crosscheck.words import Lasso, Letter
from ltlsynth.errors import ToolError
from ltlsynth.ltl.formula import (
    Formula,
)
from ltlsynth.ltl.printer import to_spot

#: The built-in Spot tool's kinds and the options of ``spot.translate`` they stand for.
SPOT_KINDS: dict[str, tuple[str, ...]] = {"tgba": ("TGBA", "small"), "ba": ("BA", "small")}


def _import_spot() -> object:
    try:
        import spot
    except ImportError as exc:
        raise ToolError(
            "the built-in tool 'spot' needs Spot's Python bindings (pip install spottl)"
        ) from exc
    return spot


def spot_translate(f: Formula, kind: str = "tgba") -> Automaton:
    """Translate ``f`` with Spot (``kind`` in :data:`SPOT_KINDS`) and read it back from HOA."""
    spot = _import_spot()
    a = spot.translate(spot.formula(to_spot(f)), *SPOT_KINDS[kind])  # type: ignore[attr-defined]
    return read_hoa(a.to_str("hoa"), source="spot")


@dataclass(frozen=True)
class SpotComparison:
    """Where an automaton's language differs from a formula's, by Spot's exact checks.

    ``too_big`` is a word the automaton accepts although it violates the formula,
    ``too_small`` one that satisfies the formula but is rejected; ``None`` when there is none.
    """

    too_big: Lasso | None
    too_small: Lasso | None

    @property
    def ok(self) -> bool:
        """Whether the languages are equal."""
        return self.too_big is None and self.too_small is None


def _spot_word(word: object, aut: object, spot: object) -> Lasso:
    """A Spot ``twa_word`` as a lasso of letters (each letter a full valuation of the APs)."""
    import buddy  # Spot's BDD library, with the optional spot bindings

    aps = buddy.bddtrue
    for ap in aut.ap():  # type: ignore[attr-defined]
        aps &= buddy.bdd_ithvar(aut.register_ap(ap))  # type: ignore[attr-defined]
    word.use_all_aps(aps, False)  # type: ignore[attr-defined]
    d = aut.get_dict()  # type: ignore[attr-defined]

    def letter(b: object) -> Letter:
        f = spot.bdd_to_formula(b, d)  # type: ignore[attr-defined]
        lits = list(f) if f.kind() == spot.op_And else [f]  # type: ignore[attr-defined]
        return frozenset(c.ap_name() for c in lits if c.kind() == spot.op_ap)  # type: ignore[attr-defined]

    pre = tuple(letter(b) for b in word.prefix)  # type: ignore[attr-defined]
    return pre, tuple(letter(b) for b in word.cycle)  # type: ignore[attr-defined]


def compare_with_spot(a: Automaton, f: Formula) -> SpotComparison:
    """Decide ``L(a) = L(f)`` with Spot: ``a ⊗ Spot(¬f)`` and ``Spot(f) ⊗ ¬a`` must be empty.

    ``a`` crosses over as HOA (:func:`ltlsynth.automata.hoa.write_hoa`, jumps as copied
    edges).  Its complement is Spot's ``complement_semidet`` (Blahoudek et al., TACAS'16,
    NCSB) when Spot finds it semi-deterministic — every product-ready LDBA is — and
    ``spot.complement`` (determinisation) otherwise.  Raises :class:`ToolError` without Spot.
    """
    spot = _import_spot()
    sa = spot.automaton(write_hoa(a))  # type: ignore[attr-defined]
    sf = spot.formula(to_spot(f))  # type: ignore[attr-defined]
    neg = spot.translate(spot.formula.Not(sf))  # type: ignore[attr-defined]
    big = sa.intersecting_word(neg)
    too_big = None if big is None else _spot_word(big, sa, spot)
    pos = spot.translate(sf)  # type: ignore[attr-defined]
    small = pos.intersecting_word(_spot_complement(spot, sa))
    too_small = None if small is None else _spot_word(small, pos, spot)
    return SpotComparison(too_big, too_small)


def _spot_complement(spot: object, sa: object) -> object:
    if spot.is_semi_deterministic(sa):  # type: ignore[attr-defined]
        return spot.complement_semidet(sa)  # type: ignore[attr-defined]
    return spot.complement(sa)  # type: ignore[attr-defined]


def spot_difference(x: Automaton, y: Automaton) -> Lasso | None:
    """A word of ``L(x) \\ L(y)`` decided exactly by Spot (``x ⊗ complement(y)``), or ``None``.

    Both automata cross over as HOA; the complement is as in :func:`compare_with_spot`.
    Raises :class:`ToolError` without Spot.
    """
    spot = _import_spot()
    sx = spot.automaton(write_hoa(x))  # type: ignore[attr-defined]
    sy = spot.automaton(write_hoa(y))  # type: ignore[attr-defined]
    w = sx.intersecting_word(_spot_complement(spot, sy))
    return None if w is None else _spot_word(w, sx, spot)
