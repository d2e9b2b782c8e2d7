"""Which Python modules a spec's ``module:factory`` environment reference may import.

A spec file is data: an environment reference ``package.module:factory`` would import code,
so :func:`ltlsynth.envs.registry.load_env` refuses one whose module is not trusted here
(``--trust-env-module MODULE`` on the command line).  The set is process-wide; the command
line forgets it after every command (:func:`reset_trust`).  It lives apart from the registry
so that the command line can hold it without importing the environments.
"""

from __future__ import annotations

import re

from ltlsynth.errors import EnvError

__all__ = ["MODULE_RE", "reset_trust", "trust_env_module", "trusted_env_modules"]

#: A dotted module name.
MODULE_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*")
#: The trusted modules (one set per process).
TRUSTED: set[str] = set()


def trust_env_module(name: str) -> None:
    """Allow ``load_env`` to import ``module:factory`` references of module ``name``.

    ``name`` is a module (``my_pkg.envs``) or a whole reference (``my_pkg.envs:make``, which
    trusts its module).  This is what ``--trust-env-module`` calls.
    """
    module = name.partition(":")[0].strip()
    if not MODULE_RE.fullmatch(module):
        raise EnvError(f"--trust-env-module {name!r}: not a module name (expected pkg.module)")
    TRUSTED.add(module)


def reset_trust() -> None:
    """Forget every module trusted so far (the command line calls this after a command)."""
    TRUSTED.clear()


def trusted_env_modules() -> frozenset[str]:
    """Return the modules trusted so far in this process."""
    return frozenset(TRUSTED)
