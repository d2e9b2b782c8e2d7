"""Resolve an environment reference: a registered name, a ``*.toml`` map, or ``module:factory``.

The same reference string is stored in spec files and policies, so :func:`load_env` must
resolve it again later: a map path is taken relative to ``base_dir`` (the folder of the
spec file that names it) and is recorded as given.

A reference comes from a file a stranger may have written, so resolving it never runs code
that the user did not choose (``docs/security.md``):

- the bundled environments are ``"module:factory"`` strings inside ``ltlsynth`` that the
  registry imports itself (which is also what keeps this module free of imports of
  ``mars``/``tasks``: no import circle);
- environments of other installed packages come from their entry points, group
  ``ltlsynth.envs`` (``[project.entry-points."ltlsynth.envs"] name = "pkg.mod:factory"``),
  the way gymnasium and pytest find plugins: installing a package is the user's choice;
- any other ``module:factory`` is refused unless the user trusted the module on the command
  line (``--trust-env-module MODULE``) or in Python (:func:`trust_env_module`, or
  ``load_env(..., trust=...)``); a spec file can never trust anything itself;
- ``.toml`` maps are data: they are parsed, never executed.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.maps import load_map
from ltlsynth.errors import EnvError, LtlsynthError
from ltlsynth.trust import MODULE_RE, TRUSTED
from ltlsynth.trust import reset_trust as reset_trust
from ltlsynth.trust import trust_env_module as trust_env_module
from ltlsynth.trust import trusted_env_modules as trusted_env_modules

__all__ = [
    "ENTRY_POINT_GROUP",
    "EnvInfo",
    "list_envs",
    "load_env",
    "register",
    "reset_trust",
    "trust_env_module",
    "trusted_env_modules",
]

#: The entry-point group through which other packages declare environments.
ENTRY_POINT_GROUP = "ltlsynth.envs"

Factory = Callable[[], LabelledEnv]


@dataclass(frozen=True)
class EnvInfo:
    """A registry entry: the name, a one-line description, and the factory.

    ``factory`` is a callable or a ``"module:attr"`` string that the registry imports when
    the environment is first loaded; ``origin`` says where the entry came from (``bundled``,
    ``registered``, or ``entry point of DIST``).
    """

    name: str
    description: str
    factory: Factory | str
    origin: str = "bundled"


_BUNDLED: tuple[EnvInfo, ...] = (
    EnvInfo(
        "mars-melas",
        "Melas Chasma rover task (LCNFQ exp. 1): two RSL sites",
        "ltlsynth.envs.mars:melas",
    ),
    EnvInfo(
        "mars-coprates",
        "Coprates Chasma rover task (LCNFQ exp. 2): one RSL site",
        "ltlsynth.envs.mars:coprates",
    ),
    EnvInfo(
        "corridor",
        "1-D corridor with slip; F goal & G !hole is gambler's ruin",
        "ltlsynth.envs.tasks:Corridor",
    ),
    EnvInfo(
        "room",
        "5 x 5 room, a river of holes with one bridge; F goal & G !hole optimum 1 - p",
        "ltlsynth.envs.tasks:Room",
    ),
    EnvInfo(
        "patrol",
        "two regions a, b and a hazard h, for G F a & G F b",
        "ltlsynth.envs.tasks:patrol",
    ),
    EnvInfo(
        "mountaincar",
        "gymnasium's MountainCar through FromGym; goal: past the flag",
        "ltlsynth.envs.gym:mountain_car",
    ),
)

_REGISTRY: dict[str, EnvInfo] = {e.name: e for e in _BUNDLED}
_TRUSTED = TRUSTED  # the process-wide set of ltlsynth.trust
_MODULE_RE = MODULE_RE
_ATTR_RE = _MODULE_RE


def register(name: str, factory: Factory | str, description: str = "") -> None:
    """Add (or replace) a registry entry; ``factory`` is a callable or ``"module:attr"``.

    Registering is a decision of the Python program that calls it (as trusting is), so a
    string factory registered here is imported without further checks.
    """
    if isinstance(factory, str):
        _split_ref(factory, factory)
    _REGISTRY[name] = EnvInfo(name, description, factory, origin="registered")


def _entry_points() -> dict[str, EnvInfo]:
    """The environments other installed packages declare (group ``ltlsynth.envs``)."""
    out: dict[str, EnvInfo] = {}
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except Exception:  # a broken distribution's metadata must not stop the tool
        return out
    for ep in eps:
        dist = getattr(ep.dist, "name", None) or "an installed package"
        info = EnvInfo(ep.name, f"from {dist}", ep.value, f"entry point of {dist}")
        out.setdefault(ep.name, info)
    return out


def _all_entries() -> dict[str, EnvInfo]:
    entries = _entry_points()
    entries.update(_REGISTRY)  # bundled and registered names win over plugins
    return entries


def list_envs() -> list[EnvInfo]:
    """Return the registry entries (bundled, registered, entry points), sorted by name."""
    entries = _all_entries()
    return [entries[k] for k in sorted(entries)]


def load_env(
    ref: str,
    base_dir: str | os.PathLike[str] | None = None,
    *,
    trust: Iterable[str] = (),
) -> LabelledEnv:
    """Return the environment ``ref`` names (EnvError, or MapError for a bad map).

    - a registry name (see :func:`list_envs`: bundled, registered, or an entry point of an
      installed package);
    - a path ending in ``.toml``: a map, relative to ``base_dir`` (default: the current
      folder) unless absolute;
    - ``package.module:factory``: imported and called without arguments, only if the module
      is trusted (``trust``, :func:`trust_env_module`, ``--trust-env-module``); it must
      return a :class:`LabelledEnv`.
    """
    if not isinstance(ref, str) or not ref.strip():
        raise EnvError(f"empty environment reference {ref!r}")
    ref = ref.strip()
    entries = _all_entries()
    if ref in entries:
        info = entries[ref]
        env = _call(info.factory, ref) if not isinstance(info.factory, str) else None
        if env is None:
            env = _load_factory(str(info.factory), ref)
        env.ref = ref
        return env
    if ref.endswith(".toml"):
        path = Path(ref)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        if not path.is_file():
            raise EnvError(f"environment {ref!r}: map file {str(path)!r} not found")
        return load_map(path, ref=ref)
    if ":" in ref:
        module = _split_ref(ref, ref)[0]
        trusted = _TRUSTED | {t.partition(":")[0].strip() for t in trust}
        if module not in trusted:
            raise EnvError(
                f"environment {ref!r}: refusing to import module {module!r} named by a file "
                f"(a spec or policy cannot run code); if you trust it, pass "
                f"--trust-env-module {module}, or install a package that declares it as an "
                f"'{ENTRY_POINT_GROUP}' entry point"
            )
        env = _load_factory(ref, ref)
        if not env.ref:
            env.ref = ref
        return env
    known = ", ".join(sorted(entries))
    raise EnvError(
        f"unknown environment {ref!r} (expected one of {known}, a .toml map, "
        "or a trusted package.module:factory)"
    )


def _split_ref(target: str, ref: str) -> tuple[str, str]:
    module, _, attr = target.partition(":")
    if not _MODULE_RE.fullmatch(module) or not _ATTR_RE.fullmatch(attr):
        raise EnvError(f"environment {ref!r}: expected package.module:factory")
    return module, attr


def _load_factory(target: str, ref: str) -> LabelledEnv:
    """Import ``module:attr`` (not from the implicit current-folder entry) and call it."""
    module_name, attr = _split_ref(target, ref)
    cwd_entries = _cwd_entries()
    saved = list(sys.path)
    sys.path[:] = [p for p in sys.path if p not in cwd_entries]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise EnvError(f"environment {ref!r}: cannot import {module_name!r}: {exc}") from None
    except Exception as exc:
        raise EnvError(
            f"environment {ref!r}: importing {module_name!r} failed: {type(exc).__name__}: {exc}"
        ) from None
    finally:
        sys.path[:] = saved + [p for p in sys.path if p not in saved]
    obj: object = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise EnvError(f"environment {ref!r}: {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise EnvError(f"environment {ref!r}: {attr!r} is not callable")
    return _call(obj, ref)


def _call(factory: Callable[[], object], ref: str) -> LabelledEnv:
    try:
        env = factory()
    except LtlsynthError:
        raise
    except (Exception, SystemExit) as exc:  # a factory calling sys.exit() must not end the tool
        raise EnvError(
            f"environment {ref!r}: the factory failed: {type(exc).__name__}: {exc}"
        ) from None
    if not isinstance(env, LabelledEnv):
        raise EnvError(
            f"environment {ref!r}: the factory returned {type(env).__name__}, not a LabelledEnv"
        )
    return env


def _cwd_entries() -> set[str]:
    """The implicit ``sys.path`` spellings of the current folder (``python -c``, the REPL).

    ``python -m ltlsynth`` puts the folder's absolute path first; ``ltlsynth.__main__``
    drops that entry before anything else is imported.  An absolute path the user put on
    ``PYTHONPATH`` is the user's choice and stays.
    """
    return {"", "."}
