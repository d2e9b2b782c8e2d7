"""TOML maps: round trip, refusal of bad maps naming file and key, labels, dynamics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlsynth.envs.maps import (
    Dynamics,
    MapEnv,
    MapSpec,
    NamedRegion,
    dump_map,
    load_map,
    map_from_dict,
    map_to_dict,
)
from ltlsynth.envs.regions import Box, Complement, Disc, Polygon, Union
from ltlsynth.errors import MapError

MAPS = Path(__file__).resolve().parents[1] / "specs" / "maps"

fin = st.floats(0.5, 100, allow_nan=False, allow_infinity=False)
label = st.sampled_from(["a", "b", "goal", "unsafe", "t1"])


@st.composite
def shapes(draw: st.DrawFn):
    kind = draw(st.sampled_from(["disc", "box", "polygon", "union", "complement"]))
    if kind == "disc":
        return Disc((draw(fin), draw(fin)), draw(st.floats(0.1, 10)))
    if kind == "box":
        x, y = draw(fin), draw(fin)
        return Box((x, y), (x + draw(fin), y + draw(fin)))
    if kind == "polygon":
        pts = draw(st.lists(st.tuples(fin, fin), min_size=3, max_size=6))
        rule = draw(st.sampled_from(["evenodd", "nonzero"]))
        return Polygon(tuple(pts), rule)
    if kind == "union":
        return Union((Disc((draw(fin), draw(fin)), 1.0), Box((0.0, 0.0), (draw(fin), draw(fin)))))
    return Complement(Disc((draw(fin), draw(fin)), draw(st.floats(0.1, 10))))


@st.composite
def dynamics(draw: st.DrawFn) -> Dynamics:
    names = draw(
        st.lists(st.sampled_from(["l", "r", "u", "d", "s", "ne"]), min_size=1, unique=True)
    )
    acts = tuple((n, (draw(st.floats(-1, 1)), draw(st.floats(-1, 1)))) for n in names)
    step = draw(st.sampled_from(["uniform", "fixed", "normal"]))
    noise = draw(st.sampled_from(["none", "angular", "gaussian"]))
    boundary = draw(st.sampled_from(["clip", "reflect", "absorb"]))
    kw: dict = dict(actions=acts, step=step, noise=noise, boundary=boundary)
    if step == "uniform":
        kw["step_max"] = draw(st.floats(0.1, 5))
    elif step == "fixed":
        kw["step_length"] = draw(st.floats(0, 5))
    else:
        kw.update(step_length=draw(st.floats(0.1, 2)), step_sigma=draw(st.floats(0, 1)))
        kw["step_max"] = draw(st.floats(0.1, 5))
    if noise != "none":
        kw["noise_sigma"] = draw(st.floats(0, 1))
    kw["stay_radius"] = draw(st.floats(0, 1))
    if boundary == "absorb" and draw(st.booleans()):
        kw["boundary_label"] = "out"
    return Dynamics(**kw)


@st.composite
def map_specs(draw: st.DrawFn) -> MapSpec:
    w, h = draw(fin), draw(fin)
    n = draw(st.integers(0, 4))
    regions = tuple(
        NamedRegion(f"r{i}", draw(shapes()), tuple(draw(st.lists(label, max_size=3, unique=True))))
        for i in range(n)
    )
    if draw(st.booleans()):
        start = dict(start_point=(draw(st.floats(0, w)), draw(st.floats(0, h))))
    else:
        start = dict(start_point=None, start_region=Box((0.0, 0.0), (w / 2, h / 2)))
    return MapSpec(
        width=w,
        height=h,
        regions=regions,
        dynamics=draw(dynamics()),
        unit=draw(st.sampled_from(["", "km", "m"])),
        name=draw(st.sampled_from(["", "m1"])),
        description=draw(st.text(max_size=20)),
        labels=tuple(draw(st.lists(label, max_size=2, unique=True))),
        **start,
    )


@given(map_specs())
def test_dict_round_trip(spec: MapSpec) -> None:
    assert map_from_dict(map_to_dict(spec)) == spec


@given(map_specs())
@settings(max_examples=40)
def test_file_round_trip(tmp_path_factory: pytest.TempPathFactory, spec: MapSpec) -> None:
    path = tmp_path_factory.mktemp("maps") / "m.toml"
    dump_map(spec, path)
    env = load_map(path)
    expect = spec if spec.name else MapSpec(**{**spec.__dict__, "name": "m"})
    assert env.spec == expect
    # and once more through the env
    dump_map(env, path)
    assert load_map(path).spec == expect


@pytest.mark.parametrize("name", ["mars-melas", "mars-coprates"])
def test_bundled_maps_round_trip(tmp_path: Path, name: str) -> None:
    env = load_map(MAPS / f"{name}.toml")
    dump_map(env, tmp_path / "x.toml")
    assert load_map(tmp_path / "x.toml").spec == env.spec


@given(map_specs(), st.integers(0, 2**32 - 1))
@settings(max_examples=50)
def test_labels_agree_with_region_geometry(spec: MapSpec, seed: int) -> None:
    env = MapEnv(spec)
    rng = np.random.default_rng(seed)
    p = rng.uniform([-1, -1], [spec.width + 1, spec.height + 1], size=(300, 2))
    lab = env.labels_batch(p)
    for j, name in enumerate(env.label_names):
        expect = np.zeros(len(p), dtype=bool)
        for r in spec.regions:
            if name in r.labels:
                expect |= r.region.contains(p)
        if name == spec.dynamics.boundary_label:
            expect |= (
                (p[:, 0] < 0) | (p[:, 1] < 0) | (p[:, 0] > spec.width) | (p[:, 1] > spec.height)
            )
        assert np.array_equal(lab[:, j], expect), name
    # the per-step form agrees with the batch
    s = env.labels(p[0])
    assert s == {n for n, v in zip(env.label_names, lab[0], strict=True) if v}


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "x.toml"
    p.write_text(text)
    return p


GOOD = """
[area]
width = 10
height = 10
[[region]]
name = "a"
shape = "disc"
center = [1, 1]
radius = 1
"""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            GOOD + '[[region]]\nname = "b"\nshape = "circle"\n',
            "region[1].shape: unknown shape 'circle'",
        ),
        (GOOD.replace("width = 10", "width = -1"), "area.width: must be > 0"),
        (GOOD.replace("width = 10\n", ""), "area.width: missing"),
        ("[[region]]\nshape='disc'\n", "area: missing"),
        (GOOD + "[dynamics]\nboundary = 'wrap'\n", "dynamics.boundary: unknown boundary 'wrap'"),
        (GOOD + "[dynamics.step]\ndistribution = 'gamma'\n", "dynamics.step.distribution"),
        (GOOD + "[dynamics.noise]\nkind = 'brownian'\n", "dynamics.noise.kind: unknown"),
        (GOOD + "[dynamics.actions]\nleft = [1]\n", "dynamics.actions.left: expected [x, y]"),
        (GOOD + "[start]\npoint = [20, 1]\n", "start.point: [20.0, 1.0] lies outside"),
        (
            GOOD + "[start]\nregion = {shape='polygon', vertices=[[0,0],[1,0],[0,1]]}\n",
            "start.region",
        ),
        (GOOD + "colour = 'red'\n", "region[0].colour: unknown key"),
        (GOOD.replace('name = "a"', 'name = "a"\nlabels = "x"\nfoo = 1'), "region[0].foo"),
        (GOOD + '[[region]]\nname = "a"\nshape = "box"\nmin=[0,0]\nmax=[1,1]\n', "duplicate"),
        ("speed = 3\n" + GOOD, "speed: unknown key"),
        (GOOD + "[dynamics]\nboundary_label = 'out'\n", "only allowed with boundary"),
    ],
)
def test_bad_maps_name_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(MapError) as info:
        load_map(path)
    assert str(path) in str(info.value)
    assert message in str(info.value)


def test_bad_region_error_carries_the_line(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD + '\n[[region]]\nname = "b"\nshape = "circle"\n')
    with pytest.raises(MapError) as info:
        load_map(path)
    assert info.value.line == GOOD.count("\n") + 2  # the second [[region]] header
    assert str(info.value).startswith(f"{path}:{info.value.line}: region[1].shape")


def test_toml_syntax_error_has_line_and_column(tmp_path: Path) -> None:
    path = _write(tmp_path, "[area]\nwidth = 10\nheight = = 3\n")
    with pytest.raises(MapError) as info:
        load_map(path)
    assert info.value.line == 3
    assert info.value.column is not None
    assert "TOML syntax error" in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="cannot read map"):
        load_map(tmp_path / "nope.toml")


def test_dump_is_atomic_and_leaves_no_temp_files(tmp_path: Path) -> None:
    env = load_map(MAPS / "mars-coprates.toml")
    dump_map(env, tmp_path / "a.toml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml"]


# ------------------------------------------------------------------ dynamics
def _env(**dyn) -> MapEnv:
    return MapEnv(
        MapSpec(width=10.0, height=10.0, dynamics=Dynamics(**dyn), start_point=(5.0, 5.0))
    )


def test_uniform_step_length_and_direction() -> None:
    env = _env(step="uniform", step_max=2.0)
    rng = np.random.default_rng(0)
    s = env.reset_batch(20000, rng)
    right = env.actions.index("right")
    nxt = env.step_batch(s, np.full(len(s), right), rng)
    d = nxt - s
    assert np.all(d[:, 1] == 0)
    assert np.all((d[:, 0] > 0) & (d[:, 0] <= 2.0))
    assert abs(d[:, 0].mean() - 1.0) < 0.03  # uniform on (0, 2]
    stay = env.actions.index("stay")
    jit = env.step_batch(s, np.full(len(s), stay), rng) - s
    r = np.linalg.norm(jit, axis=1)
    assert r.max() <= 0.02 + 1e-12
    assert abs(np.mean(r**2) - 0.02**2 / 2) < 1e-5  # uniform in the disc: E r^2 = R^2/2


def test_boundaries() -> None:
    rng = np.random.default_rng(1)
    s = np.array([[9.5, 5.0]] * 1000)
    right = 1
    clip = _env(boundary="clip", step="fixed", step_length=2.0).step_batch(
        s, np.full(1000, right), rng
    )
    assert np.all(clip[:, 0] == 10.0)
    refl = _env(boundary="reflect", step="fixed", step_length=2.0).step_batch(
        s, np.full(1000, right), rng
    )
    assert np.allclose(refl[:, 0], 8.5)
    absorb = _env(boundary="absorb", boundary_label="out", step="fixed", step_length=2.0)
    out = absorb.step_batch(s, np.full(1000, right), rng)
    assert np.allclose(out[:, 0], 11.5)
    assert absorb.labels_batch(out)[:, absorb.label_names.index("out")].all()
    again = absorb.step_batch(out, np.full(1000, 0), rng)  # absorbed: no longer moves
    assert np.array_equal(again, out)


def test_noise_kinds_spread_the_successor() -> None:
    rng = np.random.default_rng(2)
    s = np.full((5000, 2), 5.0)
    ang = _env(noise="angular", noise_sigma=0.3, step="fixed", step_length=1.0)
    d = ang.step_batch(s, np.full(5000, 1), rng) - s
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert abs(np.std(np.arctan2(d[:, 1], d[:, 0])) - 0.3) < 0.02
    gau = _env(noise="gaussian", noise_sigma=0.1, step="fixed", step_length=1.0)
    d = gau.step_batch(s, np.full(5000, 1), rng) - s
    assert abs(np.std(d[:, 1]) - 0.1) < 0.01


def test_seeded_runs_are_deterministic() -> None:
    env = load_map(MAPS / "mars-melas.toml")

    def run(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        s = env.reset_batch(50, rng)
        for _ in range(20):
            s = env.step_batch(s, rng.integers(0, 5, 50), rng)
        return s

    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))
