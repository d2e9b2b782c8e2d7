"""Tests of the ``.ltl`` spec format: valid files, round trips, every error with its position."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.regions import Box, Complement, Disc, Polygon, Union
from ltlsynth.errors import EnvError, ParseError, SpecError
from ltlsynth.ltl.parser import parse
from ltlsynth.spec import OPTIONS, Binding, Options, Spec, WithRegions, load_spec, parse_spec

SPECS = Path(__file__).resolve().parents[1] / "specs"


class PlaneEnv(LabelledEnv):
    """A 2-D env with labels goal, hole, "odd label" (no dynamics to speak of)."""

    state_dim = 2
    actions = ("stay",)
    label_names = ("goal", "hole", "odd label")

    def reset_batch(self, n, rng):
        return rng.uniform(0, 10, size=(n, 2))

    def step_batch(self, states, actions, rng):
        return states + rng.normal(0, 0.1, size=states.shape)

    def labels_batch(self, states):
        x = states[:, 0]
        return np.stack([x > 8, x < 1, states[:, 1] > 5], axis=1)


def loader(ref: str, base_dir: str | None) -> LabelledEnv:
    if ref == "plane":
        return PlaneEnv()
    raise EnvError(f"unknown environment {ref!r}")


def spec(text: str, **kw) -> Spec:
    return parse_spec(text, source="t.ltl", loader=loader, **kw)


# ---------------------------------------------------------------------- valid files
@pytest.mark.parametrize("path", sorted(SPECS.glob("*.ltl")), ids=lambda p: p.name)
def test_bundled_specs_load_and_round_trip(path):
    s = load_spec(path)
    assert s.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert s.source == str(path)
    again = parse_spec(s.to_text(), source="again.ltl", base_dir=SPECS)
    assert again == s
    assert again.to_text() == s.to_text()
    env = s.load_env()
    for ap, label in s.binding_map().items():
        assert label in env.label_names, ap


def test_mars_exp1_is_the_papers_property():
    s = load_spec(SPECS / "mars_exp1.ltl")
    assert s.env_ref == "mars-melas"
    assert s.formula == parse("F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)")
    assert s.binding_map() == {"t1": "target1", "t2": "target2", "u": "unsafe"}
    s2 = load_spec(SPECS / "mars_exp2.ltl")
    assert s2.env_ref == "mars-coprates"
    assert s2.formula == parse("F t & G (t -> G t) & G (u -> G u)")


def test_a_full_spec_parses_to_what_it_says():
    text = """\
# a comment line
   # an indented comment
env plane          # trailing comment
ap g = goal
ap "weird ap" = "odd label"
ap zone = box(0, 0, 2, 3) | !disc(5, 5, 1)
ap tri = polygon((0, 0), (4, 0), (0, 3)) & box(0, 0, 1, 1)
option seed = 42
option discount = 1
option episode_length = 10_000
option threshold = none
option random_reward = TRUE
option confidence = 9.5e-1
formula G (g -> F zone)   # the formula starts on the keyword's line ...
  & F "weird ap"          # ... and goes on
  & G F (tri | hole)
"""
    s = spec(text)
    assert s.env_ref == "plane"
    assert s.formula == parse('G (g -> F zone) & F "weird ap" & G F (tri | hole)')
    assert s.options == Options(
        seed=42,
        discount=1.0,
        episode_length=10_000,
        threshold=None,
        random_reward=True,
        confidence=0.95,
    )
    assert s.binding("g") == Binding("g", label="goal")
    assert s.binding("weird ap").label == "odd label"
    assert s.binding("hole").implicit and s.binding("hole").label == "hole"
    assert s.binding("hole").line == 16 and s.binding("hole").column == 16
    zone = s.binding("zone").region
    assert zone == Union((Box((0.0, 0.0), (2.0, 3.0)), Complement(Disc((5.0, 5.0), 1.0))))
    assert isinstance(s.binding("tri").region.parts[0], Polygon)
    assert s.binding_map()["zone"] == "@zone"
    env = s.load_env()
    assert isinstance(env, WithRegions)
    assert env.label_names == ("goal", "hole", "odd label", "@tri", "@zone")
    pts = np.array([[1.0, 1.0], [5.0, 5.0], [9.0, 9.0], [0.5, 0.5]])
    got = env.labels_batch(pts)
    assert got[:, 4].tolist() == [True, False, True, True]
    assert got[:, 3].tolist() == [True, False, False, True]
    assert parse_spec(s.to_text(), loader=loader) == s


def test_format_spec_errors_are_not_raised_for_comments_with_quotes_and_hashes():
    s = spec('env plane\nap "a#b" = goal  # "quoted # in comment\nformula F "a#b" # done\n')
    assert s.formula == parse('F "a#b"')


def test_implicit_binding_requires_the_label():
    s = spec("env plane\nformula F goal & G !hole")
    assert all(b.implicit for b in s.bindings)
    assert s.to_text() == "env plane\nformula\n  F goal & G !hole\n"


def test_parse_without_resolving_skips_the_environment():
    s = parse_spec("env nowhere\nformula F x", resolve=False)
    assert s.binding("x").implicit
    with pytest.raises(SpecError, match="nowhere"):
        s.load_env()


def test_with_options_checks_values():
    s = spec("env plane\nformula F goal")
    assert s.with_options(seed=3).options.seed == 3
    assert s.with_options(seed=3) != s
    with pytest.raises(SpecError, match="discount"):
        s.with_options(discount=2.0)
    with pytest.raises(SpecError, match="unknown option"):
        s.with_options(sed=1)
    with pytest.raises(SpecError):
        s.with_options(seed=True)


def test_load_spec_file_errors(tmp_path):
    with pytest.raises(SpecError, match="cannot read"):
        load_spec(tmp_path / "missing.ltl")
    bad = tmp_path / "bad.ltl"
    bad.write_bytes(b"env plane\nformula F \xff\n")
    with pytest.raises(SpecError, match="UTF-8"):
        load_spec(bad)


def test_relative_map_paths_resolve_against_the_spec_folder(tmp_path):
    maps = SPECS / "maps"
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "melas.toml").write_text((maps / "mars-melas.toml").read_text())
    p = tmp_path / "s.ltl"
    p.write_text("env maps/melas.toml\nap t = target1\nformula F t\n")
    s = load_spec(p)
    assert s.env_ref == "maps/melas.toml"
    assert "target1" in s.load_env().label_names


# ---------------------------------------------------------------------- errors
ERRORS = [
    # (text, error class, line, column, message fragment)
    ("", SpecError, 1, 1, "no formula"),
    ("env plane\n", SpecError, 2, 1, "no formula"),
    ("formula F goal", SpecError, 1, 1, "no env line"),
    ("env plane\nenvv x\nformula F goal", SpecError, 2, 1, "unknown keyword 'envv'"),
    ("env plane\n  $ x\nformula F goal", SpecError, 2, 3, "unknown keyword '$'"),
    ("env plane\nenv plane\nformula F goal", SpecError, 2, 1, "second env"),
    ("env\nformula F goal", SpecError, 1, 4, "needs a reference"),
    ("env plane x\nformula F goal", SpecError, 1, 11, "unexpected text"),
    ('env "plane\nformula F goal', SpecError, 1, 5, "unterminated"),
    ("env mars-nowhere\nformula F goal", SpecError, 1, 5, "mars-nowhere"),
    ("env plane\nformula", SpecError, 2, 1, "formula is empty"),
    ("env plane\nformula F (goal &", ParseError, 2, 18, "expected a formula"),
    ("env plane\nformula\n  F goal\n  & G (hole", ParseError, 4, 12, "expected ')'"),
    ("env plane\nformula F goal ) # x", ParseError, 2, 16, ""),
    ("env plane\nformula F nolabel", SpecError, 2, 11, "'nolabel' is not bound"),
    ("env plane\nformula\n\n  F goal & G nolabel", SpecError, 4, 14, "'nolabel' is not bound"),
    ("env plane\nap g = gaol\nformula F g", SpecError, 2, 8, "did you mean 'goal'"),
    ("env plane\nap g = nothing\nformula F g", SpecError, 2, 8, "has no label 'nothing'"),
    ("env plane\nap g = goal\nap g = hole\nformula F g", SpecError, 3, 4, "bound twice"),
    ("env plane\nap g = goal\nformula F goal", SpecError, 2, 4, "does not occur"),
    ("env plane\nap g goal\nformula F g", SpecError, 2, 6, "expected '='"),
    ("env plane\nap = goal\nformula F g", SpecError, 2, 4, "expected an atomic proposition"),
    ("env plane\nap g =\nformula F g", SpecError, 2, 7, "needs a label or a region"),
    ("env plane\nap g = disc(1, 2)\nformula F g", SpecError, 2, 8, "region of 'g' is 1-dim"),
    ("env plane\nap g = disc(1)\nformula F g", SpecError, 2, 8, "bad disc"),
    ("env plane\nap g = disc(1, 2, -3)\nformula F g", SpecError, 2, 8, "radius"),
    ("env plane\nap g = box(0, 0, 1)\nformula F g", SpecError, 2, 8, "bad box"),
    ("env plane\nap g = box(2, 2, 1, 1)\nformula F g", SpecError, 2, 8, "min must be"),
    ("env plane\nap g = polygon((0, 0), (1, 1))\nformula F g", SpecError, 2, 8, "3 vertices"),
    ("env plane\nap g = disc(1, x, 3)\nformula F g", SpecError, 2, 16, "expected a number"),
    ("env plane\nap g = disc(1, 2, 3\nformula F g", SpecError, 2, 20, "')'"),
    ("env plane\nap g = disc\nformula F g", SpecError, 2, 12, "'('"),
    ("env plane\nap g = goal hole\nformula F g", SpecError, 2, 8, "expected a region"),
    ("env plane\nap g = disc(1, 2, 3) |\nformula F g", SpecError, 2, 23, "expected a region"),
    ("env plane\nap g = disc(1, 2, 3) $\nformula F g", SpecError, 2, 22, "unexpected char"),
    ("env plane\noption sed = 1\nformula F goal", SpecError, 2, 8, "did you mean 'seed'"),
    ("env plane\noption seed = -1\nformula F goal", SpecError, 2, 15, "integer >= 0"),
    ("env plane\noption seed = 1.5\nformula F goal", SpecError, 2, 15, "seed must be"),
    ("env plane\noption seed = 1\noption seed = 2\nformula F goal", SpecError, 3, 8, "twice"),
    ("env plane\noption seed =\nformula F goal", SpecError, 2, 14, "needs a value"),
    ("env plane\noption seed 1\nformula F goal", SpecError, 2, 13, "expected '='"),
    ("env plane\noption discount = 0\nformula F goal", SpecError, 2, 19, "(0, 1]"),
    ("env plane\noption discount = nan\nformula F goal", SpecError, 2, 19, "discount"),
    ("env plane\noption confidence = 1\nformula F goal", SpecError, 2, 21, "(0, 1)"),
    ("env plane\noption threshold = 1.5\nformula F goal", SpecError, 2, 20, "[0, 1]"),
    ("env plane\noption random_reward = yes\nformula F goal", SpecError, 2, 24, "true or"),
    ("env plane\noption horizon = none\nformula F goal", SpecError, 2, 18, "integer >= 1"),
    ("env plane\noption\nformula F goal", SpecError, 2, 7, "expected an option name"),
]


@pytest.mark.parametrize(("text", "cls", "line", "column", "fragment"), ERRORS)
def test_errors_name_file_line_and_column(text, cls, line, column, fragment):
    with pytest.raises(cls) as info:
        spec(text)
    exc = info.value
    assert type(exc) is cls
    assert (exc.source, exc.line, exc.column) == ("t.ltl", line, column), str(exc)
    assert fragment in exc.message
    assert str(exc).startswith(f"t.ltl:{line}:{column}: ")


def test_formula_parse_errors_show_the_files_own_line():
    with pytest.raises(ParseError) as info:
        spec("env plane\nformula F goal &   # trailing\n")
    assert info.value.text == "formula F goal &   # trailing"
    assert info.value.caret().splitlines()[1].index("^") == info.value.column - 1


def test_unknown_registry_env_is_refused_at_load_time():
    with pytest.raises(SpecError) as info:
        parse_spec("# x\nenv   no-such-env\nformula F a", source="s.ltl")
    assert (info.value.line, info.value.column) == (2, 7)
    assert "no-such-env" in str(info.value)


def test_env_factory_crash_becomes_a_spec_error():
    def crash(ref, base_dir):
        raise RuntimeError("boom")

    with pytest.raises(SpecError, match="RuntimeError: boom"):
        parse_spec("env x\nformula F a", loader=crash)


# ---------------------------------------------------------------------- products
def test_spec_builds_a_product_on_the_patrol_map():
    s = load_spec(SPECS / "patrol_ordered.ltl")
    prod = s.product()
    assert set(prod.aps) == {"a", "b", "h", "pad"}
    assert prod.binding["pad"] == "@pad"
    rng = np.random.default_rng(0)
    b = prod.reset(64, rng)
    for _ in range(5):
        b = prod.step(b, rng.integers(0, prod.num_env_actions, size=64), rng).batch
    assert b.t.max() == 5
    assert not prod.reward.random
    assert s.with_options(random_reward=True).product().reward.random
    env = s.load_env()
    pts = np.array([[5.0, 3.4], [5.0, 3.95], [1.0, 1.0]])
    assert env.labels_batch(pts)[:, env.label_names.index("@pad")].tolist() == [
        True,
        False,
        False,
    ]


# ---------------------------------------------------------------------- properties
NAMES = st.sampled_from(["g", "h2", "x_y", "a.b", "zone", "weird ap"])
NUM = st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 3))


@st.composite
def regions(draw, depth: int = 2):
    kind = draw(st.sampled_from(["disc", "box", "polygon"] + (["or", "not"] if depth else [])))
    if kind == "disc":
        return Disc((draw(NUM), draw(NUM)), draw(st.floats(0, 20).map(lambda v: round(v, 3))))
    if kind == "box":
        x0, y0 = draw(NUM), draw(NUM)
        return Box((x0, y0), (x0 + draw(st.integers(0, 9)), y0 + draw(st.integers(0, 9))))
    if kind == "polygon":
        return Polygon(tuple((draw(NUM), draw(NUM)) for _ in range(draw(st.integers(3, 5)))))
    if kind == "not":
        return Complement(draw(regions(depth - 1)))
    return Union(tuple(draw(st.lists(regions(depth - 1), min_size=2, max_size=3))))


@st.composite
def specs(draw):
    aps = draw(st.lists(NAMES, min_size=1, max_size=4, unique=True))
    bindings = []
    for ap in aps:
        how = draw(st.sampled_from(["label", "region", "implicit"]))
        if how == "label" or (how == "implicit" and ap not in ("goal", "hole")):
            label = draw(st.sampled_from(PlaneEnv.label_names))
            bindings.append(Binding(ap, label=label))
        else:
            bindings.append(Binding(ap, region=draw(regions())))
    quoted = [f'"{ap}"' if " " in ap or "." in ap else ap for ap in aps]
    formula = parse(" & ".join(f"G F {q}" for q in quoted))
    opts = {}
    for name, info in OPTIONS.items():
        if draw(st.booleans()):
            continue
        if info.kind is bool:
            opts[name] = draw(st.booleans())
        elif info.kind is int:
            opts[name] = draw(st.integers(1, 10**6))
        else:
            opts[name] = draw(st.floats(0.01, 0.99).map(lambda v: round(v, 4)))
    return Spec(
        formula=formula,
        formula_text=str(formula),
        env_ref="plane",
        bindings=tuple(sorted(bindings, key=lambda b: b.ap)),
        options=Options(**opts),
    )


@given(specs())
def test_printed_specs_parse_back_to_themselves(s):
    again = parse_spec(s.to_text(), loader=loader)
    assert again == s
    assert again.to_text() == s.to_text()


PIECES = [
    "env plane",
    "env",
    "ap",
    "option",
    "formula",
    "ap g = goal",
    "ap g = disc(1, 2, 3)",
    "ap h = box(0, 0, 1, 1) | !polygon((0,0),(1,0),(0,1))",
    "option seed = 3",
    "option discount = 0.5",
    "option threshold = none",
    "F g",
    "G (g -> F h)",
    "goal U hole",
    "=",
    "(",
    ")",
    ",",
    '"',
    "#",
    "\n",
    " ",
    "\t",
    "1e400",
    "-",
    "!",
    "&",
    "|",
    "disc(",
    "\\",
    "\x00",
    "é",
]


@settings(max_examples=200)
@given(st.lists(st.sampled_from(PIECES) | st.text(max_size=4), max_size=25), st.booleans())
def test_garbage_raises_only_spec_or_parse_errors(pieces, resolve):
    text = " ".join(pieces) if len(pieces) % 2 else "\n".join(pieces)
    try:
        s = parse_spec(text, source="g.ltl", loader=loader, resolve=resolve)
    except (SpecError, ParseError) as exc:
        assert exc.source == "g.ltl"
        assert exc.line is None or exc.line >= 1
        assert exc.column is None or exc.column >= 1
    else:
        assert isinstance(s, Spec)
