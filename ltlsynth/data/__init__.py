"""Find the data files that ship inside the package: the bundled maps and example specs.

They are package data (``ltlsynth/data/maps/*.toml``, ``ltlsynth/data/specs/*.ltl``), read
with :mod:`importlib.resources`, so they are found wherever the package is installed (a
wheel, a checkout, a zip) and never relative to the current folder.  The top-level
``specs/`` folder of a checkout holds copies of the example specs for the README's commands;
a test keeps the two equal.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from ltlsynth.errors import EnvError, SpecError

__all__ = ["bundled_map", "bundled_spec", "spec_names"]

_SPEC_SUFFIX = ".ltl"


def _folder(name: str) -> Traversable:
    return resources.files(__name__) / name


@contextlib.contextmanager
def bundled_map(file: str) -> Iterator[Path]:
    """Yield a file-system path of the bundled map ``file`` (e.g. ``mars-melas.toml``).

    A context manager because a zipped install only has the file while it is extracted.
    """
    res = _folder("maps") / file
    if "/" in file or "\\" in file or not res.is_file():
        raise EnvError(f"bundled map {file!r} is missing from the installed package")
    with resources.as_file(res) as path:
        yield path


def spec_names() -> list[str]:
    """Return the names of the bundled example specs (file names without ``.ltl``), sorted."""
    folder = _folder("specs")
    return sorted(
        r.name[: -len(_SPEC_SUFFIX)]
        for r in folder.iterdir()
        if r.is_file() and r.name.endswith(_SPEC_SUFFIX)
    )


def bundled_spec(name: str) -> Traversable:
    """Return the bundled spec called ``name`` (with or without ``.ltl``); SpecError if none."""
    stem = name[: -len(_SPEC_SUFFIX)] if name.endswith(_SPEC_SUFFIX) else name
    if stem not in spec_names():
        raise SpecError(
            f"{name}: no such spec file and no bundled spec of that name "
            f"(bundled: {', '.join(spec_names())}; see 'ltlsynth specs')"
        )
    return _folder("specs") / (stem + _SPEC_SUFFIX)
