"""Write files atomically: a temporary file in the target's folder, then ``os.replace``.

A reader sees either the old file or the whole new one, never a half-written one; on any
failure the temporary file is removed and the target is left as it was.  Errors are the
plain ``OSError`` of the failing call, so each caller words them for its own users.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ltlsynth.errors import LtlsynthError

__all__ = ["atomic_target", "default_mode", "write_atomic"]


def default_mode() -> int:
    """The permission bits a plain ``open(path, "w")`` would give a new file (0o666 & ~umask)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextmanager
def atomic_target(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a fresh temporary path next to ``path``; rename it over ``path`` on success.

    For writers that want a file name rather than data (``savefig``, ``torch.save``): write
    the yielded path inside the ``with`` block.  When the block raises, the temporary file is
    deleted and the exception goes on.
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        # mkstemp creates the file 0600; the result should look like any file the user writes.
        os.chmod(tmp, default_mode())
        yield Path(tmp)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_atomic(path: str | os.PathLike[str], data: str | bytes) -> None:
    """Write ``data`` (text is UTF-8 encoded, newlines kept as given) to ``path`` atomically."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_target(path) as tmp, open(tmp, "wb") as fh:
        fh.write(raw)
        fh.flush()
        os.fsync(fh.fileno())


def check_writable(path: str | os.PathLike[str], what: str = "the output") -> None:
    """Refuse (LtlsynthError) a file path that cannot be written, before any work is done.

    A temporary file is created and removed in the path's folder (or its nearest existing
    ancestor, since the writers create missing folders), which is what the atomic writer
    will do; a path that is a folder is refused.
    """
    p = Path(path)
    if p.is_dir():
        raise LtlsynthError(f"{p}: is a folder; {what} must be a file name")
    folder = p.parent if str(p.parent) else Path(".")
    probe_folder(folder, p)


def probe_folder(folder: Path, named: Path | None = None) -> None:
    """Refuse (LtlsynthError) a folder nobody can write into (its nearest existing ancestor)."""
    named = folder if named is None else named
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise LtlsynthError(f"{named}: {folder} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".ltlsynth-probe-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise LtlsynthError(
            f"{named}: cannot write there ({exc.strerror or type(exc).__name__})"
        ) from None
