"""Policy and checkpoint files on disk: written atomically and sealed, read safely and checked.

Writing seals the dict with its content digest (:func:`ltlsynth.policyfile.integrity.seal`)
and renames a fully written temporary file over the target; reading loads with
``torch.load(weights_only=True)`` only (nothing in the file runs), checks the digest and, for
a policy, every field (:func:`ltlsynth.policyfile.integrity.validate_policy`) before the
:class:`~ltlsynth.synth.policy.Policy` is rebuilt.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import re
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Any

import torch

from ltlsynth._io import default_mode
from ltlsynth.errors import PolicyError
from ltlsynth.policyfile.integrity import (
    describe_unreadable,
    seal,
    unreferenced_storage,
    validate_policy,
)
from ltlsynth.policyfile.integrity import verify as verify_digest
from ltlsynth.synth.policy import CHECKPOINT_FORMAT, FORMAT, Policy, check_header

__all__ = ["load_policy", "read_torch_dict", "save_policy", "write_torch_atomic"]


def write_torch_atomic(obj: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """``torch.save`` to a temporary file in the same directory, fsync, then rename over ``path``.

    A reader (or a crash) never sees a half-written file at ``path``.
    """
    obj = seal(obj)  # the content digest, verified by read_torch_dict
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.chmod(tmp, default_mode())  # like any file the user writes, not mkstemp's 0600
        with os.fdopen(fd, "wb") as fh:
            torch.save(obj, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def read_torch_dict(path: str | os.PathLike[str], *, verify: bool = True) -> dict[str, Any]:
    """Read a torch file safely (``weights_only=True``); refuse anything that is not a dict.

    With ``verify`` the file's integrity digest must match its content
    (:mod:`ltlsynth.policyfile.integrity`).
    """
    p = Path(path)
    if not p.is_file():
        raise PolicyError(f"{p}: no such file")
    why = describe_unreadable(p)
    if why is not None:
        raise PolicyError(f"{p}: not a readable ltlsynth file ({why})")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obj = torch.load(p, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, EOFError, zipfile.BadZipFile, RuntimeError, ValueError) as exc:
        msg = str(exc)
        m = re.search(r"Unsupported global: GLOBAL (\S+)", msg)
        why = (
            f"it holds a pickled object ({m.group(1)})"
            if m
            else (msg.strip().splitlines() or [type(exc).__name__])[0][:160]
        )
        raise PolicyError(
            f"{p}: not a readable ltlsynth file (refused to load it: {why})"
        ) from None
    except Exception as exc:  # any other unpickling failure: refuse, never run
        raise PolicyError(f"{p}: not a readable ltlsynth file ({type(exc).__name__})") from None
    if not isinstance(obj, dict):
        raise PolicyError(f"{p}: not an ltlsynth file (holds a {type(obj).__name__})")
    why = unreferenced_storage(obj, p)
    if why is not None:
        raise PolicyError(f"{p}: not a readable ltlsynth file ({why})")
    if verify:
        fmt = obj.get("format")
        if fmt in (FORMAT, CHECKPOINT_FORMAT):  # a foreign file: the caller says what it is
            check_header(obj, str(fmt), str(p))
            verify_digest(obj, str(p))
    return obj


def save_policy(policy: Policy, path: str | os.PathLike[str]) -> None:
    """Write ``policy`` to ``path`` atomically in the ``policy.pt`` format."""
    write_torch_atomic(policy.to_dict(), path)


def load_policy(path: str | os.PathLike[str]) -> Policy:
    """Load a ``policy.pt`` written by :func:`save_policy`; refuse anything else (PolicyError).

    The file's digest and every field are checked first (:mod:`ltlsynth.policyfile.integrity`).
    """
    d = read_torch_dict(path)
    check_header(d, FORMAT, str(path))
    validate_policy(d, str(path))
    return Policy.from_dict(d, source=str(path))
