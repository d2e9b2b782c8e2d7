"""The TOML map format: a 2-D area, labelled regions, the dynamics, the start.

A map file (see ``specs/maps/*.toml``)::

    name = "example"                 # optional
    description = "..."              # optional
    labels = ["goal", "unsafe"]      # optional: the label order (default: first use)

    [area]
    width = 10.0
    height = 5.0
    unit = "km"

    [[region]]                       # repeated; key paths count from 0: region[0], ...
    name = "goal"
    labels = ["goal"]                # one region may carry several labels
    shape = "disc"                   # disc | box | polygon | union | intersection | complement
    center = [8.0, 2.5]
    radius = 1.0

    [dynamics]
    stay_radius = 0.02               # "stay" jumps to a uniform point of this disc
    boundary = "clip"                # clip | reflect | absorb
    boundary_label = "out"           # absorb only: label of the states outside the area
    [dynamics.actions]               # name = direction (normalised); [0, 0] is "stay"
    left = [-1.0, 0.0]
    stay = [0.0, 0.0]
    [dynamics.step]
    distribution = "uniform"         # uniform on (0, max] | fixed (length) | normal (mean, sigma,
    max = 2.0                        #   clipped to (0, max])
    [dynamics.noise]
    kind = "none"                    # none | angular (sigma, radians) | gaussian (sigma)

    [start]
    point = [1.0, 1.0]               # or: region = { shape = "box", min = [..], max = [..] }

A move from ``s`` with direction ``d`` goes to ``s + l * R(theta) d`` (length ``l`` from the
step distribution, rotation ``theta ~ N(0, sigma)`` for angular noise) plus ``N(0, sigma^2 I)``
for Gaussian noise.  At the boundary a successor is clipped to the area, reflected into it,
or (absorb) left outside, where the state no longer moves.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from ltlsynth._io import write_atomic
from ltlsynth.envs import kernels
from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.regions import (
    Box,
    Disc,
    Polygon,
    Region,
    distance_to_edges,
    edge_table,
    region_from_dict,
)
from ltlsynth.errors import MapError

__all__ = [
    "Dynamics",
    "MapEnv",
    "MapSpec",
    "NamedRegion",
    "dump_map",
    "load_map",
    "map_env_from_text",
    "map_from_dict",
    "map_to_dict",
]

STEP_DISTRIBUTIONS = ("uniform", "fixed", "normal")
NOISE_KINDS = ("none", "angular", "gaussian")
BOUNDARIES = ("clip", "reflect", "absorb")


@dataclass(frozen=True)
class NamedRegion:
    """A region of the map with its name and the labels it carries."""

    name: str
    region: Region
    labels: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "labels", tuple(self.labels))


@dataclass(frozen=True)
class Dynamics:
    """How the actions move a point (see the module docstring)."""

    actions: tuple[tuple[str, tuple[float, float]], ...] = (
        ("left", (-1.0, 0.0)),
        ("right", (1.0, 0.0)),
        ("up", (0.0, 1.0)),
        ("down", (0.0, -1.0)),
        ("stay", (0.0, 0.0)),
    )
    step: str = "uniform"
    step_max: float = 2.0
    step_length: float = 1.0  # fixed: the length; normal: the mean
    step_sigma: float = 0.0  # normal only
    noise: str = "none"
    noise_sigma: float = 0.0
    stay_radius: float = 0.02
    boundary: str = "clip"
    boundary_label: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "actions",
            tuple((str(n), (float(d[0]), float(d[1]))) for n, d in self.actions),
        )


@dataclass(frozen=True)
class MapSpec:
    """A whole map: area, regions, dynamics and start, as plain immutable values."""

    width: float
    height: float
    regions: tuple[NamedRegion, ...] = ()
    dynamics: Dynamics = field(default_factory=Dynamics)
    start_point: tuple[float, float] | None = (0.0, 0.0)
    start_region: Region | None = None
    unit: str = ""
    name: str = ""
    description: str = ""
    labels: tuple[str, ...] = ()  # the label order; filled from the regions when empty

    def __post_init__(self) -> None:
        object.__setattr__(self, "width", float(self.width))
        object.__setattr__(self, "height", float(self.height))
        object.__setattr__(self, "regions", tuple(self.regions))
        if self.start_point is not None:
            object.__setattr__(self, "start_point", tuple(float(v) for v in self.start_point))
        order = list(self.labels)
        for r in self.regions:
            order += [lab for lab in r.labels if lab not in order]
        b = self.dynamics.boundary_label
        if b is not None and b not in order:
            order.append(b)
        object.__setattr__(self, "labels", tuple(order))

    def region(self, name: str) -> NamedRegion:
        """Return the region called ``name`` (KeyError if there is none)."""
        for r in self.regions:
            if r.name == name:
                return r
        raise KeyError(name)


# ------------------------------------------------------------------------ dict <-> spec
def _num(v: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise MapError(f"{key}: expected a finite number, got {v!r}")
    if positive and v <= 0:
        raise MapError(f"{key}: must be > 0, got {v!r}")
    if nonneg and v < 0:
        raise MapError(f"{key}: must be >= 0, got {v!r}")
    return float(v)


def _str(v: Any, key: str) -> str:
    if not isinstance(v, str):
        raise MapError(f"{key}: expected a string, got {v!r}")
    return v


def _table(v: Any, key: str) -> Mapping[str, Any]:
    if not isinstance(v, Mapping):
        raise MapError(f"{key}: expected a table, got {v!r}")
    return v


def _check_keys(d: Mapping[str, Any], allowed: set[str], where: str) -> None:
    for k in d:
        if k not in allowed:
            prefix = f"{where}." if where else ""
            raise MapError(
                f"{prefix}{k}: unknown key (expected one of {', '.join(sorted(allowed))})"
            )


def _point(v: Any, key: str) -> tuple[float, float]:
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise MapError(f"{key}: expected [x, y], got {v!r}")
    return (_num(v[0], key), _num(v[1], key))


def map_from_dict(doc: Mapping[str, Any]) -> MapSpec:
    """Build a :class:`MapSpec` from a parsed TOML document (MapError names the key)."""
    _check_keys(doc, {"name", "description", "labels", "area", "region", "dynamics", "start"}, "")
    if "area" not in doc:
        raise MapError("area: missing (a map needs [area] with width and height)")
    area = _table(doc["area"], "area")
    _check_keys(area, {"width", "height", "unit"}, "area")
    for k in ("width", "height"):
        if k not in area:
            raise MapError(f"area.{k}: missing")
    width = _num(area["width"], "area.width", positive=True)
    height = _num(area["height"], "area.height", positive=True)
    unit = _str(area.get("unit", ""), "area.unit")

    labels_order: list[str] = []
    if "labels" in doc:
        raw = doc["labels"]
        if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
            raise MapError(f"labels: expected a list of strings, got {raw!r}")
        labels_order = list(raw)

    raw_regions = doc.get("region", [])
    if not isinstance(raw_regions, list):
        raise MapError("region: expected an array of tables ([[region]])")
    regions: list[NamedRegion] = []
    names: set[str] = set()
    for i, r in enumerate(raw_regions):
        where = f"region[{i}]"
        r = _table(r, where)
        name = _str(r.get("name", f"region{i}"), f"{where}.name")
        if name in names:
            raise MapError(f"{where}.name: duplicate region name {name!r}")
        names.add(name)
        labs = r.get("labels", [name])
        if isinstance(labs, str):
            labs = [labs]
        if not isinstance(labs, list) or not all(isinstance(x, str) and x for x in labs):
            raise MapError(f"{where}.labels: expected a list of label names, got {labs!r}")
        shape = region_from_dict(r, where=where, extra=("name", "labels"))
        if shape.dim != 2:
            raise MapError(f"{where}: a map region must be 2-dimensional, got {shape.dim}")
        regions.append(NamedRegion(name, shape, tuple(labs)))

    dyn = _dynamics(doc.get("dynamics", {}))
    start_point, start_region = _start(doc.get("start", {}), width, height)
    return MapSpec(
        width=width,
        height=height,
        regions=tuple(regions),
        dynamics=dyn,
        start_point=start_point,
        start_region=start_region,
        unit=unit,
        name=_str(doc.get("name", ""), "name"),
        description=_str(doc.get("description", ""), "description"),
        labels=tuple(labels_order),
    )


def _dynamics(d: Any) -> Dynamics:
    d = _table(d, "dynamics")
    _check_keys(
        d, {"actions", "step", "noise", "stay_radius", "boundary", "boundary_label"}, "dynamics"
    )
    kw: dict[str, Any] = {}
    if "actions" in d:
        acts = _table(d["actions"], "dynamics.actions")
        if not acts:
            raise MapError("dynamics.actions: a map needs at least one action")
        kw["actions"] = tuple(
            (name, _point(vec, f"dynamics.actions.{name}")) for name, vec in acts.items()
        )
    if "step" in d:
        st = _table(d["step"], "dynamics.step")
        dist = _str(st.get("distribution", "uniform"), "dynamics.step.distribution")
        if dist not in STEP_DISTRIBUTIONS:
            raise MapError(
                f"dynamics.step.distribution: unknown distribution {dist!r} "
                f"(expected {', '.join(STEP_DISTRIBUTIONS)})"
            )
        allowed = {"uniform": {"max"}, "fixed": {"length"}, "normal": {"mean", "sigma", "max"}}
        _check_keys(st, allowed[dist] | {"distribution"}, "dynamics.step")
        kw["step"] = dist
        if dist == "uniform":
            kw["step_max"] = _num(st.get("max", 2.0), "dynamics.step.max", positive=True)
        elif dist == "fixed":
            kw["step_length"] = _num(st.get("length", 1.0), "dynamics.step.length", nonneg=True)
        else:
            if "mean" not in st or "sigma" not in st:
                raise MapError("dynamics.step: a normal step needs mean and sigma")
            kw["step_length"] = _num(st["mean"], "dynamics.step.mean", positive=True)
            kw["step_sigma"] = _num(st["sigma"], "dynamics.step.sigma", nonneg=True)
            kw["step_max"] = _num(
                st.get("max", 2 * kw["step_length"]), "dynamics.step.max", positive=True
            )
    if "noise" in d:
        nz = _table(d["noise"], "dynamics.noise")
        kind = _str(nz.get("kind", "none"), "dynamics.noise.kind")
        if kind not in NOISE_KINDS:
            raise MapError(
                f"dynamics.noise.kind: unknown noise {kind!r} (expected {', '.join(NOISE_KINDS)})"
            )
        _check_keys(nz, {"kind"} if kind == "none" else {"kind", "sigma"}, "dynamics.noise")
        kw["noise"] = kind
        if kind != "none":
            kw["noise_sigma"] = _num(nz.get("sigma", 0.0), "dynamics.noise.sigma", nonneg=True)
    if "stay_radius" in d:
        kw["stay_radius"] = _num(d["stay_radius"], "dynamics.stay_radius", nonneg=True)
    if "boundary" in d:
        b = _str(d["boundary"], "dynamics.boundary")
        if b not in BOUNDARIES:
            raise MapError(
                f"dynamics.boundary: unknown boundary {b!r} (expected {', '.join(BOUNDARIES)})"
            )
        kw["boundary"] = b
    if "boundary_label" in d:
        if kw.get("boundary") != "absorb":
            raise MapError('dynamics.boundary_label: only allowed with boundary = "absorb"')
        kw["boundary_label"] = _str(d["boundary_label"], "dynamics.boundary_label")
    return Dynamics(**kw)


def _start(d: Any, width: float, height: float) -> tuple[tuple[float, float] | None, Region | None]:
    d = _table(d, "start")
    _check_keys(d, {"point", "region"}, "start")
    if "point" in d and "region" in d:
        raise MapError("start: give either point or region, not both")
    if "region" in d:
        reg = region_from_dict(d["region"], where="start.region")
        if not isinstance(reg, Box | Disc) or reg.dim != 2:
            raise MapError("start.region: the start distribution must be a 2-D box or disc")
        return None, reg
    p = _point(d.get("point", [0.0, 0.0]), "start.point")
    if not (0 <= p[0] <= width and 0 <= p[1] <= height):
        raise MapError(f"start.point: {list(p)} lies outside the area {width} x {height}")
    return p, None


def map_to_dict(spec: MapSpec) -> dict[str, Any]:
    """Return the TOML document of ``spec`` (``map_from_dict`` inverts it)."""
    doc: dict[str, Any] = {}
    if spec.name:
        doc["name"] = spec.name
    if spec.description:
        doc["description"] = spec.description
    doc["labels"] = list(spec.labels)
    area: dict[str, Any] = {"width": spec.width, "height": spec.height}
    if spec.unit:
        area["unit"] = spec.unit
    doc["area"] = area
    doc["region"] = [
        {"name": r.name, "labels": list(r.labels), **r.region.to_dict()} for r in spec.regions
    ]
    dy = spec.dynamics
    step: dict[str, Any] = {"distribution": dy.step}
    if dy.step == "uniform":
        step["max"] = dy.step_max
    elif dy.step == "fixed":
        step["length"] = dy.step_length
    else:
        step.update(mean=dy.step_length, sigma=dy.step_sigma, max=dy.step_max)
    noise: dict[str, Any] = {"kind": dy.noise}
    if dy.noise != "none":
        noise["sigma"] = dy.noise_sigma
    dyn: dict[str, Any] = {"stay_radius": dy.stay_radius, "boundary": dy.boundary}
    if dy.boundary_label is not None:
        dyn["boundary_label"] = dy.boundary_label
    dyn["actions"] = {name: list(vec) for name, vec in dy.actions}
    dyn["step"] = step
    dyn["noise"] = noise
    doc["dynamics"] = dyn
    if spec.start_region is not None:
        doc["start"] = {"region": spec.start_region.to_dict()}
    else:
        assert spec.start_point is not None
        doc["start"] = {"point": list(spec.start_point)}
    if not doc["region"]:
        del doc["region"]
    return doc


def _region_line(text: str, index: int) -> int | None:
    """Return the 1-based line of the ``index``-th ``[[region]]`` header, if found."""
    count = -1
    for n, line in enumerate(text.splitlines(), start=1):
        if line.strip().replace(" ", "").startswith("[[region]]"):
            count += 1
            if count == index:
                return n
    return None


#: The longest map file read (maps are data from strangers, too).
MAX_MAP_CHARS = 8_000_000


def load_map(path: str | os.PathLike[str], *, ref: str | None = None) -> MapEnv:
    """Read a TOML map file; every problem is a :class:`MapError` naming the file and key."""
    p = Path(path)
    src = str(path)
    try:
        if p.stat().st_size > 4 * MAX_MAP_CHARS:
            raise MapError(f"map file is larger than {4 * MAX_MAP_CHARS} bytes", source=src)
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise MapError(f"cannot read map: {exc.strerror or exc}", source=src) from None
    except UnicodeDecodeError as exc:
        raise MapError(f"map file is not UTF-8 text (byte {exc.start})", source=src) from None
    env = map_env_from_text(text, source=src, ref=ref, name=p.stem)
    env.source_path = str(p.resolve())
    return env


def map_env_from_text(
    text: str, *, source: str = "<map>", ref: str | None = None, name: str = ""
) -> MapEnv:
    """Parse the text of a TOML map (a map file's, or the copy a policy file carries)."""
    src = source
    if len(text) > MAX_MAP_CHARS:
        raise MapError(
            f"map file is {len(text)} characters long, more than the {MAX_MAP_CHARS} supported",
            source=src,
        )
    try:
        doc = tomllib.loads(text)
    except RecursionError:  # tomllib recurses on nested arrays and inline tables
        raise MapError("TOML nested too deeply (arrays or inline tables)", source=src) from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc).split(" (at line")[0]
        line = getattr(exc, "lineno", None)
        col = getattr(exc, "colno", None)
        if line is None:  # Python 3.11's tomllib puts the position only in the message
            m = re.search(r"at line (\d+), column (\d+)", str(exc))
            if m:
                line, col = int(m.group(1)), int(m.group(2))
        raise MapError(f"TOML syntax error: {msg}", source=src, line=line, column=col) from None
    try:
        spec = map_from_dict(doc)
    except MapError as exc:
        line = None
        if exc.message.startswith("region["):
            idx = exc.message[len("region[") :].split("]")[0]
            if idx.isdigit():
                line = _region_line(text, int(idx))
        raise MapError(exc.message, source=src, line=line) from None
    if not spec.name and name:
        spec = replace(spec, name=name)
    env = MapEnv(spec, ref=ref if ref is not None else src)
    env.source_text = text
    return env


def dump_map(env_or_spec: MapEnv | MapSpec, path: str | os.PathLike[str]) -> None:
    """Write a map as TOML, atomically (temporary file in the same folder, then rename)."""
    spec = env_or_spec.spec if isinstance(env_or_spec, MapEnv) else env_or_spec
    data = tomli_w.dumps(map_to_dict(spec))
    write_atomic(path, data)


# --------------------------------------------------------------------------- the env
@dataclass(frozen=True)
class StepDraws:
    """The random numbers of one :meth:`MapEnv.step_batch`, per row (``disc``: per idle row,
    in row order): the angular noise, the step lengths, the Gaussian noise and the idle
    jitter offsets."""

    th: np.ndarray | None
    length: np.ndarray
    noise: tuple[np.ndarray, np.ndarray] | None
    disc: np.ndarray

    @staticmethod
    def join(parts: list[StepDraws]) -> StepDraws:
        """The draws of consecutive groups of rows, as one."""
        head = parts[0]
        return StepDraws(
            None if head.th is None else np.concatenate([p.th for p in parts]),
            np.concatenate([p.length for p in parts]),
            None
            if head.noise is None
            else (
                np.concatenate([p.noise[0] for p in parts]),  # type: ignore[index]
                np.concatenate([p.noise[1] for p in parts]),  # type: ignore[index]
            ),
            np.concatenate([p.disc for p in parts]),
        )


class MapEnv(LabelledEnv):
    """The labelled MDP of a :class:`MapSpec` (states are points of R^2).

    ``step_batch`` and ``labels_batch`` are pure numpy over the batch; the per-region work
    is a handful of vector operations (discs: one squared distance; polygons: a
    bounding-box prefilter, then a crossing test on the candidates only).
    """

    state_dim = 2

    #: The TOML text the map was read from ("" for a map built in Python) and the file's
    #: absolute path; a policy trained on the map carries the text (``env_map``).
    source_text: str = ""
    source_path: str = ""

    def __init__(self, spec: MapSpec, *, ref: str = "") -> None:
        self.spec = spec
        self.ref = ref or spec.name
        self.actions = tuple(n for n, _ in spec.dynamics.actions)
        self.label_names = spec.labels
        dirs = np.array([d for _, d in spec.dynamics.actions], dtype=np.float64).reshape(-1, 2)
        norms = np.linalg.norm(dirs, axis=1)
        self._is_stay = norms == 0
        stays = np.flatnonzero(self._is_stay)
        # "stay" moves to a point of a disc of radius stay_radius (0.02 km on the Mars maps,
        # 1 % of a move): idle when that jitter is at most 5 % of the longest move
        dy = spec.dynamics
        reach = dy.step_length if dy.step == "fixed" else dy.step_max
        idle = len(stays) > 0 and dy.stay_radius <= 0.05 * reach
        self.idle_action = int(stays[0]) if idle else None
        self.idle_jitter = float(dy.stay_radius) if idle else 0.0
        unit = np.where(norms[:, None] > 0, dirs / np.where(norms > 0, norms, 1)[:, None], 0.0)
        self._unit = np.ascontiguousarray(unit)
        self._hi = np.array([spec.width, spec.height])
        # label column -> the regions that carry it
        cols = {lab: i for i, lab in enumerate(self.label_names)}
        self._region_cols = [
            (r.region, np.array([cols[lab] for lab in r.labels], dtype=np.int64))
            for r in spec.regions
        ]
        b = spec.dynamics.boundary_label
        self._out_col = cols[b] if b is not None else None
        self._area = Box((0.0, 0.0), (float(spec.width), float(spec.height)))
        # labels_batch tests every 2-D disc at once: centres, squared radii and, per disc, a
        # row of which label columns it carries; the other regions one at a time
        discs = [(r, c) for r, c in self._region_cols if type(r) is Disc and r.dim == 2]
        self._disc_cx = np.array([r.center[0] for r, _ in discs], dtype=np.float64)[:, None]
        self._disc_cy = np.array([r.center[1] for r, _ in discs], dtype=np.float64)[:, None]
        self._disc_r2 = np.array([r.radius * r.radius for r, _ in discs], dtype=np.float64)
        self._disc_of_col = [
            np.array([i for i, (_, c) in enumerate(discs) if lab in c.tolist()], dtype=np.int64)
            for lab in range(len(self.label_names))
        ]
        others = [(r, c) for r, c in self._region_cols if not any(r is d for d, _ in discs)]
        # 2-D polygons: their bounding-box prefilters run for all of them at once ([P, N]);
        # the crossing test then runs per polygon on its candidates only, as in
        # Polygon.contains_xy (the same per-point float ops, so the same booleans)
        polys = [(r, c) for r, c in others if type(r) is Polygon]
        self._polys = polys
        boxes = [r.bounding_box() for r, _ in polys]
        self._poly_lox = np.array([b[0][0] for b in boxes], dtype=np.float64)[:, None]
        self._poly_hix = np.array([b[1][0] for b in boxes], dtype=np.float64)[:, None]
        self._poly_loy = np.array([b[0][1] for b in boxes], dtype=np.float64)[:, None]
        self._poly_hiy = np.array([b[1][1] for b in boxes], dtype=np.float64)[:, None]
        self._other_cols = [(r, c) for r, c in others if not any(r is p for p, _ in polys)]
        # every polygon edge, for label_clearance (regions.edge_table, all polygons stacked)
        tables = [edge_table(np.asarray(r.vertices)) for r, _ in polys]
        self._edges = tuple(np.concatenate(cols) for cols in zip(*tables, strict=True))
        self._kernel = kernels.KernelModel(
            area=self._hi.copy(),
            unit=self._unit,
            is_stay=self._is_stay,
            step=dy.step,
            step_max=dy.step_max,
            step_length=dy.step_length,
            step_sigma=dy.step_sigma,
            noise=dy.noise,
            noise_sigma=dy.noise_sigma,
            stay_radius=dy.stay_radius,
            boundary=dy.boundary,
        )

    # ---------------------------------------------------------------- protocol
    @property
    def start_state(self) -> np.ndarray | None:
        """The fixed start point, or None when the start is a distribution."""
        sp = self.spec.start_point
        return None if sp is None else np.array(sp, dtype=np.float64)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Return a box that holds every reachable state.

        The area ``[0, width] x [0, height]``, except with ``absorb``, where a state leaves it
        by at most one move (so the box grows by the longest move or the stay jitter;
        Gaussian noise makes it unbounded).
        """
        dy = self.spec.dynamics
        if dy.boundary != "absorb":
            return np.zeros(2), self._hi.copy()
        if dy.noise == "gaussian" and dy.noise_sigma > 0:
            return np.full(2, -np.inf), np.full(2, np.inf)
        reach = dy.step_length if dy.step == "fixed" else dy.step_max
        margin = max(reach, dy.stay_radius)
        return np.full(2, -margin), self._hi + margin

    def reset_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        spec = self.spec
        if spec.start_point is not None:
            return np.tile(np.array(spec.start_point, dtype=np.float64), (n, 1))
        reg = spec.start_region
        if isinstance(reg, Box):
            return rng.uniform(reg.lo, reg.hi, size=(n, 2))
        assert isinstance(reg, Disc)
        return np.asarray(reg.center) + _uniform_disc(rng, n, reg.radius)

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        a = np.asarray(actions, dtype=np.int64)
        return self.apply_step(states, a, self.draw_step(a, rng))

    def draw_step(self, actions: np.ndarray, rng: np.random.Generator) -> StepDraws:
        """What :meth:`step_batch` draws from ``rng`` for ``actions``, in its order.

        The draws depend on the actions only, and every later operation is elementwise, so
        the draws of several groups of runs (each from its own generator) joined
        (:meth:`StepDraws.join`) and applied at once (:meth:`apply_step`) give each
        group's :meth:`step_batch` (the checker's chunks, :meth:`Product.step_word`).
        """
        a = np.asarray(actions, dtype=np.int64)
        n = len(a)
        dy = self.spec.dynamics
        th = None
        if dy.noise == "angular" and dy.noise_sigma > 0:
            th = rng.normal(0.0, dy.noise_sigma, size=n)
        if dy.step == "uniform":
            length = rng.random(n)
            np.subtract(1.0, length, out=length)  # uniform on (0, 1]
            length *= dy.step_max
        elif dy.step == "fixed":
            length = np.full(n, dy.step_length)
        else:
            length = np.clip(rng.normal(dy.step_length, dy.step_sigma, size=n), 0.0, dy.step_max)
        noise = None
        if dy.noise == "gaussian" and dy.noise_sigma > 0:
            noise_x = rng.normal(0.0, dy.noise_sigma, size=n)
            noise_y = rng.normal(0.0, dy.noise_sigma, size=n)
            noise = (noise_x, noise_y)
        k = int(np.count_nonzero(self._is_stay[a]))
        disc = _uniform_disc(rng, k, dy.stay_radius) if k else np.zeros((0, 2))
        return StepDraws(th, length, noise, disc)

    def apply_step(self, states: np.ndarray, actions: np.ndarray, draws: StepDraws) -> np.ndarray:
        """The successors of ``states`` under ``actions`` with the draws of :meth:`draw_step`."""
        # Both coordinates at once ([N, 2] arrays): the same float ops per coordinate and
        # the same draws from rng in the same order as coordinate by coordinate.
        s = np.asarray(states, dtype=np.float64).reshape(-1, 2)
        a = np.asarray(actions, dtype=np.int64)
        dy = self.spec.dynamics
        u = self._unit[a]  # [N, 2]
        if draws.th is not None:
            c, si = np.cos(draws.th), np.sin(draws.th)
            ux, uy = u[:, 0], u[:, 1]
            u = np.stack([c * ux - si * uy, si * ux + c * uy], axis=1)
        out = u * draws.length[:, None]
        out += s
        stay = self._is_stay[a]
        if draws.noise is not None:
            moving = ~stay
            noise_x, noise_y = draws.noise
            out += np.stack([noise_x * moving, noise_y * moving], axis=1)
        idx = np.flatnonzero(stay)
        if len(idx):
            out[idx] = s[idx] + draws.disc
        if dy.boundary == "clip":
            np.clip(out, 0.0, self._hi, out=out)
        elif dy.boundary == "reflect":
            out = _reflect(out, self._hi)
        else:
            outside = (s < 0).any(axis=1) | (s > self._hi).any(axis=1)
            if outside.any():
                out[outside] = s[outside]
        return out

    def label_clearance(self, states: np.ndarray) -> np.ndarray | None:
        """``float[N]``: a lower bound on each state's distance to the nearest point where
        its labels may change: the boundary of a labelled region and, with a boundary label,
        the area's edge (:meth:`Region.boundary_distance`); None when a region cannot say.

        The discs and the polygons' edges are measured all at once, the way
        :meth:`labels_batch` tests them, and the other regions one by one.
        """
        s = np.asarray(states, dtype=np.float64).reshape(-1, 2)
        x, y = s[:, 0], s[:, 1]
        out = np.full(len(s), np.inf)
        if self._disc_r2.size:
            dist = np.hypot(x - self._disc_cx, y - self._disc_cy)
            np.minimum(out, np.abs(dist - np.sqrt(self._disc_r2)[:, None]).min(axis=0), out=out)
        if self._polys:
            np.minimum(out, distance_to_edges(x, y, self._edges), out=out)
        for region, _ in self._other_cols:
            d = region.boundary_distance(s)
            if d is None:
                return None
            np.minimum(out, d, out=out)
        if self._out_col is not None:
            np.minimum(out, self._area.boundary_distance(s), out=out)
        return out

    def labels_batch(self, states: np.ndarray) -> np.ndarray:
        s = np.asarray(states, dtype=np.float64).reshape(-1, 2)
        x = np.ascontiguousarray(s[:, 0])
        y = np.ascontiguousarray(s[:, 1])
        out = np.zeros((len(self.label_names), len(s)), dtype=bool)  # rows: contiguous ORs
        if self._disc_r2.size:
            # the ops of Disc.contains_xy, for all discs at once: [discs, N]
            dx = x - self._disc_cx
            dy = y - self._disc_cy
            dx *= dx
            dy *= dy
            dx += dy
            in_disc = dx <= self._disc_r2[:, None]
            for c, rows in enumerate(self._disc_of_col):
                if rows.size:
                    out[c] |= in_disc[rows].any(axis=0)
        if self._polys:
            cand = x >= self._poly_lox
            cand &= x <= self._poly_hix
            cand &= y >= self._poly_loy
            cand &= y <= self._poly_hiy
            for p in np.flatnonzero(cand.any(axis=1)).tolist():
                poly, pcols = self._polys[p]
                idx = np.flatnonzero(cand[p])
                inside = poly._inside(x[idx], y[idx])
                for c in pcols:
                    out[c, idx] |= inside
        for region, cols in self._other_cols:
            inside = region.contains_xy(x, y)
            for c in cols:
                out[c] |= inside
        if self._out_col is not None:
            w, h = self.spec.width, self.spec.height
            out[self._out_col] |= (x < 0) | (x > w) | (y < 0) | (y > h)
        return out.T

    # ---------------------------------------------------- sound bounds over boxes
    @property
    def successor_box_exact(self) -> bool:
        """Whether :meth:`successor_box` holds every successor: without noise (the step
        lengths are bounded, the stay disc too); direction or position noise is Gaussian,
        whose tail the box leaves out."""
        return not self._kernel.noisy()

    def successor_box(
        self, lo: np.ndarray, hi: np.ndarray, action: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`ltlsynth.envs.base.IntervalEnv.successor_box` (:mod:`.kernels`)."""
        return kernels.successor_box(self._kernel, lo, hi, action)

    def interval_kernel(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        action: int,
        ptr: np.ndarray,
        cell_lo: np.ndarray,
        cell_hi: np.ndarray,
        *,
        half_open: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """See :meth:`ltlsynth.envs.base.IntervalEnv.interval_kernel` (:mod:`.kernels`).

        Exact for axis-aligned moves without noise and a uniform step, and for the stay disc
        (clip or absorb); sound and looser otherwise (``docs/sound-kernels.md``).  With clip
        or reflect the bounds hold for the source points inside the area (no other state is
        ever reached); a box wholly outside it gets the vacuous ``[0, 1]``.
        """
        return kernels.interval_kernel(
            self._kernel, lo, hi, action, ptr, cell_lo, cell_hi, half_open=half_open
        )

    def box_labels(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`ltlsynth.envs.base.IntervalEnv.box_labels`: each region's
        :meth:`Region.box_membership`, and with absorb the boundary label for the points
        outside the area."""
        return kernels.box_labels(self, lo, hi)

    def __repr__(self) -> str:
        return (
            f"MapEnv({self.spec.name!r}, {self.spec.width} x {self.spec.height} {self.spec.unit})"
        )


def _uniform_disc(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    r = radius * np.sqrt(rng.random(n))
    th = rng.uniform(0.0, 2 * math.pi, size=n)
    return np.stack([r * np.cos(th), r * np.sin(th)], axis=1)


def _reflect(x: np.ndarray, hi: float | np.ndarray) -> np.ndarray:
    """Fold coordinates into ``[0, hi]`` by mirror reflection at both walls."""
    period = 2 * hi
    y = np.mod(x, period)
    return np.where(y > hi, period - y, y)
