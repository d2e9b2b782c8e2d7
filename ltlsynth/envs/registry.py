"""Resolve an environment reference: a registry name, a ``*.toml`` map, or ``module:factory``.

The same reference string is stored in spec files and policies, so :func:`load_env` must
resolve it again later: a map path is taken relative to ``base_dir`` (the folder of the
spec file that names it) and is recorded as given.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ltlsynth.envs.base import LabelledEnv
from ltlsynth.errors import EnvError, LtlsynthError

__all__ = ["EnvInfo", "list_envs", "load_env", "maps_dir", "register"]


@dataclass(frozen=True)
class EnvInfo:
    """A registry entry: the name, a one-line description, and the factory."""

    name: str
    description: str
    factory: Callable[[], LabelledEnv]


_REGISTRY: dict[str, EnvInfo] = {}


def maps_dir() -> Path:
    """Return the folder of the bundled maps (``specs/maps`` of the source tree)."""
    env = os.environ.get("LTLSYNTH_MAPS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "specs" / "maps"


def register(name: str, factory: Callable[[], LabelledEnv], description: str = "") -> None:
    """Add (or replace) a registry entry."""
    _REGISTRY[name] = EnvInfo(name, description, factory)


def list_envs() -> list[EnvInfo]:
    """Return the registry entries, sorted by name."""
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def load_env(ref: str, base_dir: str | os.PathLike[str] | None = None) -> LabelledEnv:
    """Return the environment ``ref`` names (EnvError, or MapError for a bad map).

    - a registry name (see :func:`list_envs`);
    - a path ending in ``.toml``: a map, relative to ``base_dir`` (default: the current
      folder) unless absolute;
    - ``package.module:factory``: the factory is imported and called without arguments and
      must return a :class:`LabelledEnv`.
    """
    if not isinstance(ref, str) or not ref.strip():
        raise EnvError(f"empty environment reference {ref!r}")
    ref = ref.strip()
    if ref in _REGISTRY:
        env = _REGISTRY[ref].factory()
        env.ref = ref
        return env
    if ref.endswith(".toml"):
        from ltlsynth.envs.maps import load_map

        path = Path(ref)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        if not path.is_file():
            raise EnvError(f"environment {ref!r}: map file {str(path)!r} not found")
        return load_map(path, ref=ref)
    if ":" in ref:
        return _load_factory(ref)
    known = ", ".join(sorted(_REGISTRY))
    raise EnvError(
        f"unknown environment {ref!r} (expected one of {known}, a .toml map, "
        "or package.module:factory)"
    )


def _load_factory(ref: str) -> LabelledEnv:
    module_name, _, attr = ref.partition(":")
    if not module_name or not attr:
        raise EnvError(f"environment {ref!r}: expected package.module:factory")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise EnvError(f"environment {ref!r}: cannot import {module_name!r}: {exc}") from None
    obj: object = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise EnvError(f"environment {ref!r}: {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise EnvError(f"environment {ref!r}: {attr!r} is not callable")
    try:
        env = obj()
    except LtlsynthError:
        raise
    except Exception as exc:
        raise EnvError(
            f"environment {ref!r}: the factory failed: {type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(env, LabelledEnv):
        raise EnvError(
            f"environment {ref!r}: the factory returned {type(env).__name__}, not a LabelledEnv"
        )
    if not env.ref:
        env.ref = ref
    return env


def _melas() -> LabelledEnv:
    from ltlsynth.envs.mars import melas

    return melas()


def _coprates() -> LabelledEnv:
    from ltlsynth.envs.mars import coprates

    return coprates()


def _corridor() -> LabelledEnv:
    from ltlsynth.envs.tasks import Corridor

    return Corridor()


def _room() -> LabelledEnv:
    from ltlsynth.envs.tasks import Room

    return Room()


def _patrol() -> LabelledEnv:
    from ltlsynth.envs.tasks import patrol

    return patrol()


register("mars-melas", _melas, "Melas Chasma rover task (LCNFQ exp. 1): two RSL sites")
register("mars-coprates", _coprates, "Coprates Chasma rover task (LCNFQ exp. 2): one RSL site")
register("corridor", _corridor, "1-D corridor with slip; F goal & G !hole is gambler's ruin")
register(
    "room", _room, "5 x 5 room, a river of holes with one bridge; F goal & G !hole optimum 1 - p"
)
register("patrol", _patrol, "two regions a, b and a hazard h, for G F a & G F b")
