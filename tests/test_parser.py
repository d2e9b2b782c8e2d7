"""The Spot-syntax parser: readings, precedence, aliases, the F/G/X rule, errors, files."""

from __future__ import annotations

from pathlib import Path

import pytest

import ltlsynth
from ltlsynth.errors import ParseError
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
from ltlsynth.ltl.parser import iter_lines, parse, parse_file, parse_lines

a, b, c, d = Ap("a"), Ap("b"), Ap("c"), Ap("d")

READINGS: list[tuple[str, Formula]] = [
    # constants
    ("true", TRUE),
    ("false", FALSE),
    ("1", TRUE),
    ("0", FALSE),
    ("TRUE", TRUE),
    ("False", FALSE),
    ("tRuE & fAlSe", And(TRUE, FALSE)),
    # aliases
    ("!a", Not(a)),
    ("~a", Not(a)),
    ("a & b", And(a, b)),
    ("a && b", And(a, b)),
    ("a /\\ b", And(a, b)),
    ("a * b", And(a, b)),
    ("a | b", Or(a, b)),
    ("a || b", Or(a, b)),
    ("a \\/ b", Or(a, b)),
    ("a + b", Or(a, b)),
    ("a -> b", Implies(a, b)),
    ("a => b", Implies(a, b)),
    ("a --> b", Implies(a, b)),
    ("a <-> b", Equiv(a, b)),
    ("a <=> b", Equiv(a, b)),
    ("a <--> b", Equiv(a, b)),
    ("a xor b", Xor(a, b)),
    ("a ^ b", Xor(a, b)),
    ("[] a", G(a)),
    ("[]a", G(a)),
    ("<> a", F(a)),
    ("<>a", F(a)),
    ("() a", X(a)),
    ("a V b", R(a, b)),
    ("a R b", R(a, b)),
    ("a W b", W(a, b)),
    ("a M b", M(a, b)),
    ("[]<>a", G(F(a))),
    # unicode spellings
    ("¬a ∧ b ∨ c", Or(And(Not(a), b), c)),
    ("□◇a → ○b ↔ a ⊕ b", Implies(G(F(a)), Equiv(X(b), Xor(a, b)))),
    ("a ⇒ b ⇔ c", Implies(a, Equiv(b, c))),
    # precedence: unary > U R W M > & > xor > | > -> <->
    ("!a U b", U(Not(a), b)),
    ("X a U b", U(X(a), b)),
    ("F a & b", And(F(a), b)),
    ("G a -> b", Implies(G(a), b)),
    ("a U b & c", And(U(a, b), c)),
    ("a & b U c", And(a, U(b, c))),
    ("a & b xor c", Xor(And(a, b), c)),
    ("a xor b & c", Xor(a, And(b, c))),
    ("a | b xor c", Or(a, Xor(b, c))),
    ("a xor b | c", Or(Xor(a, b), c)),
    ("a | b & c", Or(a, And(b, c))),
    ("a -> b | c", Implies(a, Or(b, c))),
    ("a | b -> c", Implies(Or(a, b), c)),
    ("a <-> b | c", Equiv(a, Or(b, c))),
    # associativity
    ("a -> b -> c", Implies(a, Implies(b, c))),
    ("a <-> b <-> c", Equiv(a, Equiv(b, c))),
    ("a -> b <-> c", Implies(a, Equiv(b, c))),
    ("a <-> b -> c", Equiv(a, Implies(b, c))),
    ("a U b U c", U(a, U(b, c))),
    ("a U b R c", U(a, R(b, c))),
    ("a R b U c", R(a, U(b, c))),
    ("a W b M c", W(a, M(b, c))),
    ("a xor b xor c", Xor(Xor(a, b), c)),
    ("a & b & c", And(a, b, c)),
    ("a & (b & c)", And(a, b, c)),
    ("(a & b) & c", And(a, b, c)),
    ("a | b | c | d", Or(a, b, c, d)),
    ("(a U b) U c", U(U(a, b), c)),
    ("(a -> b) -> c", Implies(Implies(a, b), c)),
    # the F/G/X identifier rule
    ("GFa", G(F(a))),
    ("FGa", F(G(a))),
    ("Xa", X(a)),
    ("XXa", X(X(a))),
    ("GFp1", G(F(Ap("p1")))),
    ("FGp1", F(G(Ap("p1")))),
    ("X0", Ap("X0")),
    ("F1", Ap("F1")),
    ("G2x", Ap("G2x")),
    ("XF1", X(Ap("F1"))),
    ("X(0)", X(FALSE)),
    ("Ffalse", F(FALSE)),
    ("Xtrue", X(TRUE)),
    ('GF"GFa"', G(F(Ap("GFa")))),
    ("F_a", F(Ap("_a"))),
    ("Fa & Gb", And(F(a), G(b))),
    ("GFa -> GFb", Implies(G(F(a)), G(F(b)))),
    # identifiers: longest match, infix letters do not break names
    ("aUb", Ap("aUb")),
    ("a Ub", U(a, b)),
    ("(a)U(b)", U(a, b)),
    ("(a)Ub", U(a, b)),
    ("a Wb", W(a, b)),
    ("a Vb", R(a, b)),
    ("Ua", Ap("Ua")),
    ("trueb", Ap("trueb")),
    ("xorb", Ap("xorb")),
    ("x.y_1", Ap("x.y_1")),
    ("_", Ap("_")),
    ("falsely", Ap("falsely")),
    ("p0 U p1", U(Ap("p0"), Ap("p1"))),
    # quoted names
    ('"a b"', Ap("a b")),
    ('"U"', Ap("U")),
    ('"x\\"y"', Ap('x"y')),
    ('"x\\\\y"', Ap("x\\y")),
    ('"#"', Ap("#")),
    ('"α"', Ap("α")),
    ('"true"', Ap("true")),
    # Wring's postfix
    ("p=0", Not(Ap("p"))),
    ("p=1", Ap("p")),
    ("p=0Uq=1", U(Not(Ap("p")), Ap("q"))),
    # bounded sugar
    ("X[3] a", X(X(X(a)))),
    ("X[0] a", a),
    ("X[]a", X(G(a))),
    ("F[]a", F(G(a))),
    ("F[2..4] a", X(X(Or(a, X(Or(a, X(a))))))),
    ("G[2..4] a", X(X(And(a, X(And(a, X(a))))))),
    ("F[0..1] a", Or(a, X(a))),
    ("F[1:1] a", X(a)),
    ("F[2..] a", X(X(F(a)))),
    ("G[1..$] a", X(G(a))),
    ("G[1,inf] a", X(G(a))),
    ("F[1 to 2] a", X(Or(a, X(a)))),
    # whitespace, comments, parentheses
    ("  a\t&\nb ", And(a, b)),
    ("a /* note */ & b", And(a, b)),
    ("a /* outer /* inner */ */ & b", And(a, b)),
    ("((((a))))", a),
    ("!(a & b)", Not(And(a, b))),
    ("!!a", Not(Not(a))),
    ("G F a -> F (b & X c)", Implies(G(F(a)), F(And(b, X(c))))),
]


@pytest.mark.parametrize(("text", "expected"), READINGS, ids=[r[0] for r in READINGS])
def test_reading(text: str, expected: Formula) -> None:
    assert parse(text) == expected


def test_public_reexport() -> None:
    assert ltlsynth.parse("GFa") == G(F(a))


ERRORS: list[tuple[str, int, int, str]] = [
    # text, line, column, part of the message
    ("G F a -> F (b & X c", 1, 20, "expected ')' to close the '(' at column 12"),
    ("", 1, 1, "empty formula"),
    ("   ", 1, 4, "empty formula"),
    ("a b", 1, 3, "found 'b'"),
    ("a &", 1, 4, "expected a formula after '&'"),
    ("& a", 1, 1, "expected a formula, found '&'"),
    ("a & & b", 1, 5, "after '&', found '&'"),
    ("(a))", 1, 4, "unmatched ')'"),
    ("( )", 1, 3, "empty parentheses"),
    ("(a b)", 1, 4, "an operator or ')'"),
    ('"abc', 1, 1, "unclosed string"),
    ('""', 1, 1, "empty atomic proposition"),
    ("a |-> b", 1, 3, "not supported"),
    ("{a;b}", 1, 1, "not supported"),
    ("a[*2]", 1, 2, "not supported"),
    ("X[2..3] a", 1, 1, "single bound"),
    ("F[2] a", 1, 1, "two bounds"),
    ("F[3..1] a", 1, 1, "reversed range"),
    ("X[99999] a", 1, 3, "larger than the maximum"),
    ("X[a] a", 1, 3, "expected a number"),
    ("X[2 a", 1, 5, "expected ']'"),
    ("é", 1, 1, "unexpected character"),
    ("a\0", 1, 2, "NUL"),
    ("(a)=0", 1, 4, "can only follow an atomic proposition"),
    ("=0", 1, 1, "can only follow an atomic proposition"),
    ("[a]", 1, 1, "unexpected '['"),
    ("/* x", 1, 1, "unclosed comment"),
    ("Falsely", 1, 6, "found 'ly'"),
    ("10", 1, 2, "found '0'"),
    ("a\n& (b\n", 3, 1, "at line 2, column 3"),
    ("a\n  & b c", 2, 7, "found 'c'"),
    ("U", 1, 1, "expected a formula, found 'U'"),
    ("a U", 1, 4, "after 'U'"),
    ("!", 1, 2, "after '!'"),
]


@pytest.mark.parametrize(("text", "line", "column", "message"), ERRORS)
def test_error_position(text: str, line: int, column: int, message: str) -> None:
    with pytest.raises(ParseError) as info:
        parse(text)
    err = info.value
    assert (err.line, err.column) == (line, column), str(err)
    assert message in err.message
    assert err.source == "<formula>"
    assert str(err).startswith(f"<formula>:{line}:{column}: ")
    assert "\n" not in err.one_line()


def test_caret_points_at_column() -> None:
    with pytest.raises(ParseError) as info:
        parse("G F a -> F (b & X c", source="spec")
    assert info.value.caret() == "G F a -> F (b & X c\n" + " " * 19 + "^"
    assert info.value.location() == "spec:1:20"


def test_caret_on_later_line() -> None:
    with pytest.raises(ParseError) as info:
        parse("a &\nb c")
    assert info.value.caret() == "b c\n  ^"


def test_deep_nesting_does_not_recurse() -> None:
    n = 50_000
    f = parse("(" * n + "a" + ")" * n)
    assert f == a
    g, nots = parse("!" * n + "a"), 0
    while isinstance(g, Not):
        g, nots = g.arg, nots + 1
    assert (g, nots) == (a, n)
    h = parse("X " * n + "a")
    assert isinstance(h, X)
    chain = parse(" & ".join(f"p{i}" for i in range(n)))
    assert isinstance(chain, And) and len(chain.args) == n
    right = parse(" U ".join(f"p{i}" for i in range(n)))
    assert isinstance(right, U) and right.left == Ap("p0")


def test_deep_unclosed_nesting_is_parse_error() -> None:
    with pytest.raises(ParseError, match="expected '\\)'"):
        parse("(" * 100_000 + "a")


def test_non_string_input() -> None:
    with pytest.raises(ParseError):
        parse(b"a")  # type: ignore[arg-type]


def test_source_and_line_offset() -> None:
    with pytest.raises(ParseError) as info:
        parse("a &", source="f.ltl", line=7)
    assert info.value.location() == "f.ltl:7:4"


def test_parse_lines_comments_and_blank_lines() -> None:
    text = '# header\n\nG F a  # trailing\n   \n"x#y" U b # note\n  # indented\nF c\n'
    assert parse_lines(text) == [G(F(a)), U(Ap("x#y"), b), F(c)]
    assert [n for n, _ in iter_lines(text)] == [3, 5, 7]


def test_parse_lines_error_names_line() -> None:
    with pytest.raises(ParseError) as info:
        parse_lines("a\n\nG (b\n", source="specs.ltl")
    assert info.value.location() == "specs.ltl:3:5"
    assert info.value.caret() == "G (b\n    ^"


def test_parse_file(tmp_path: Path) -> None:
    path = tmp_path / "f.ltl"
    path.write_text("GFa\n# c\nb U c\n", encoding="utf-8")
    assert parse_file(path) == [G(F(a)), U(b, c)]


def test_parse_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="cannot read"):
        parse_file(tmp_path / "missing.ltl")
    bad = tmp_path / "bad.ltl"
    bad.write_bytes(b"a\nb & \xff\n")
    with pytest.raises(ParseError, match="UTF-8") as info:
        parse_file(bad)
    assert (info.value.line, info.value.column) == (2, 5)
    broken = tmp_path / "broken.ltl"
    broken.write_text("a\nb &&& c\n", encoding="utf-8")
    with pytest.raises(ParseError) as info2:
        parse_file(broken)
    assert info2.value.location() == f"{broken}:2:5"


def test_parse_lines_crlf() -> None:
    assert parse_lines("a U b\r\nG c\r\n") == [U(a, b), G(c)]
    with pytest.raises(ParseError) as info:
        parse_lines("a\r\n(b\r\n")
    assert (info.value.line, info.value.column) == (2, 3)
