"""Printers: exact round trips, minimal parentheses, quoting, and the external tools' syntax."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.errors import FormulaError
from ltlsynth.ltl.formula import (
    FALSE,
    TRUE,
    And,
    Ap,
    Equiv,
    F,
    Formula,
    G,
    Implies,
    M,
    Not,
    Or,
    R,
    U,
    W,
    X,
    Xor,
)
from ltlsynth.ltl.parser import parse
from ltlsynth.ltl.printer import (
    expand_weak,
    quote_ap,
    to_latex,
    to_lbt,
    to_spin,
    to_spot,
    to_unicode,
)
from ltlsynth.testing.strategies import formulas

a, b, c = Ap("a"), Ap("b"), Ap("c")

# AP names that stress quoting: operator letters, keywords, F/G/X prefixes, odd characters.
_TRICKY = (
    "a",
    "b",
    "GFa",
    "X1",
    "Xa",
    "U",
    "V",
    "xor",
    "true",
    "FALSE",
    "1",
    "a b",
    'q"',
    "\\",
    "#",
    "é",
    "p.q",
    "_",
    "first_match",
    "aUb",
)
_names = st.lists(
    st.sampled_from(_TRICKY) | st.text(min_size=1, max_size=3), min_size=1, max_size=3, unique=True
)


@given(formulas())
def test_spot_round_trip(f: Formula) -> None:
    assert parse(to_spot(f)) == f
    assert str(f) == to_spot(f)


@given(_names.flatmap(lambda ns: formulas(aps=ns, max_depth=4)))
def test_spot_round_trip_any_names(f: Formula) -> None:
    assert parse(to_spot(f)) == f


@given(_names.flatmap(lambda ns: formulas(aps=ns, max_depth=4)))
def test_unicode_round_trip(f: Formula) -> None:
    assert parse(to_unicode(f)) == f


@given(formulas(aps=("a", "b", "p_1", "c"), max_depth=4))
def test_spin_round_trip_modulo_expansions(f: Formula) -> None:
    assert parse(to_spin(f)) == expand_weak(f, xor=True)


@given(formulas(max_depth=4))
def test_expand_weak_removes_operators(f: Formula) -> None:
    g = expand_weak(f, xor=True)
    assert not any(isinstance(n, W | M | Xor) for n in g.subformulas())
    h = expand_weak(f)
    assert not any(isinstance(n, W | M) for n in h.subformulas())
    if not any(isinstance(n, W | M | Xor) for n in f.subformulas()):
        assert g == f


def test_expand_weak_identities() -> None:
    assert expand_weak(W(a, b)) == R(b, Or(a, b))
    assert expand_weak(M(a, b)) == U(b, And(a, b))
    assert expand_weak(Xor(a, b), xor=True) == Not(Equiv(a, b))
    assert expand_weak(Xor(a, b)) == Xor(a, b)


SPOT: list[tuple[Formula, str]] = [
    (TRUE, "true"),
    (FALSE, "false"),
    (Not(a), "!a"),
    (G(F(a)), "G F a"),
    (X(TRUE), "X true"),
    (Not(U(a, b)), "!(a U b)"),
    (U(Not(a), b), "!a U b"),
    (U(a, U(b, c)), "a U b U c"),
    (U(U(a, b), c), "(a U b) U c"),
    (Implies(a, Implies(b, c)), "a -> b -> c"),
    (Implies(Implies(a, b), c), "(a -> b) -> c"),
    (Equiv(a, Implies(b, c)), "a <-> b -> c"),
    (Xor(Xor(a, b), c), "a xor b xor c"),
    (Xor(a, Xor(b, c)), "a xor (b xor c)"),
    (Or(a, And(b, c)), "a | b & c"),
    (And(a, Or(b, c)), "a & (b | c)"),
    (And(a, And(b, c)), "a & b & c"),
    (And(Or(a, b), Or(b, c)), "(a | b) & (b | c)"),
    (Or(Xor(a, b), c), "a xor b | c"),
    (Xor(Or(a, b), c), "(a | b) xor c"),
    (And(U(a, b), c), "a U b & c"),
    (U(And(a, b), c), "(a & b) U c"),
    (F(And(b, X(c))), "F (b & X c)"),
    (Implies(G(F(a)), F(And(b, X(c)))), "G F a -> F (b & X c)"),
    (Ap("GFa"), '"GFa"'),
    (Ap("X1"), "X1"),
    (Ap("U"), '"U"'),
    (Ap("xor"), '"xor"'),
    (Ap("True"), '"True"'),
    (Ap("a b"), '"a b"'),
    (Ap('x"y'), '"x\\"y"'),
    (Ap("p.q_1"), "p.q_1"),
    (Ap("aUb"), "aUb"),
]


@pytest.mark.parametrize(("f", "text"), SPOT, ids=[t for _, t in SPOT])
def test_spot_text(f: Formula, text: str) -> None:
    assert to_spot(f) == text
    assert parse(text) == f


def test_quote_ap() -> None:
    assert quote_ap("a") == "a"
    assert quote_ap("Fa") == '"Fa"'
    assert quote_ap("F0") == "F0"
    assert quote_ap("1a") == '"1a"'
    assert quote_ap("a\\b") == '"a\\\\b"'


def test_unicode_text() -> None:
    f = parse("G F a -> F (b & X c) | !d xor e <-> f U g R h W i M j")
    assert to_unicode(f) == "□◇a → ◇(b ∧ ○c) ∨ ¬d ⊕ e ↔ f U g R h W i M j"
    assert parse(to_unicode(f)) == f


def test_latex_text() -> None:
    f = parse('G (a -> F b) & !c U "x_1" xor true')
    assert to_latex(f) == (
        r"\mathsf{G} \left(a \rightarrow \mathsf{F} b\right) \land \lnot c "
        r"\mathbin{\mathsf{U}} \mathit{x\_1} \oplus \top"
    )


def test_spin_text() -> None:
    assert to_spin(parse("G F a -> F (b & X c)")) == "[] <> a -> <> (b && X c)"
    assert to_spin(parse("a W b")) == "b V (a || b)"
    assert to_spin(parse("a M b")) == "b U (a && b)"
    assert to_spin(parse("a xor b")) == "!(a <-> b)"
    assert to_spin(parse("a & b | c")) == "(a && b) || c"
    assert to_spin(parse("a R (b U c)")) == "a V (b U c)"


@pytest.mark.parametrize("name", ["A", "_a", "Fa", "a.b", "true", "a b"])
def test_spin_rejects_unreadable_names(name: str) -> None:
    with pytest.raises(FormulaError, match="spin"):
        to_spin(Ap(name))


def test_lbt_text() -> None:
    assert to_lbt(parse("G F p0 -> F (p1 & X p2)")) == "i G F p0 F & p1 X p2"
    assert to_lbt(parse("p0 & p1 & p2")) == "& & p0 p1 p2"
    assert to_lbt(parse("!(p0 xor p1) <-> true | false")) == "e ! ^ p0 p1 | t f"
    assert to_lbt(parse("p0 W p1")) == "V p1 | p0 p1"
    assert to_lbt(parse("p0 M p1")) == "U p1 & p0 p1"
    assert to_lbt(parse('a R "x y"')) == 'V "a" "x y"'


def test_printers_handle_deep_formulas() -> None:
    f: Formula = Ap("a")
    for i in range(5000):
        f = X(f) if i % 2 else U(Ap("b"), f)
    for printer in (to_spot, to_unicode, to_latex, to_lbt):
        assert printer(f)
    assert parse(to_spot(f)) == f


@pytest.mark.skipif(shutil.which("spin") is None, reason="spin not installed")
@settings(max_examples=25)
@given(
    formulas(
        aps=("a", "b"),
        max_depth=3,
        operators=["!", "&", "|", "F", "G", "U", "R", "W", "M", "->", "<->", "xor"],
    )
)
def test_spin_accepts_output(f: Formula) -> None:
    # Debian's spin is built without X (NXT), so X is left out here.
    text = to_spin(f)
    proc = subprocess.run(["spin", "-f", text], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0 and "never" in proc.stdout, (text, proc.stdout, proc.stderr)


@pytest.mark.skipif(shutil.which("lbt") is None, reason="lbt not installed")
@settings(max_examples=25)
@given(formulas(aps=("p0", "p1", "p2"), max_depth=3))
def test_lbt_accepts_output(f: Formula) -> None:
    text = to_lbt(f)
    proc = subprocess.run(["lbt"], input=text + "\n", capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0 and proc.stdout.strip(), (text, proc.stderr)
