"""Run the command line: ``python -m ltlsynth``.

``python -m`` puts the current folder first on ``sys.path``; drop it before anything else
is imported, so that a file in the folder (a planted ``evilmod.py`` or ``torch.py``) is
never imported in place of a real module.  The package itself is already loaded, and its
submodules are found through ``ltlsynth.__path__``.  Under ``-P``/``-I`` (safe path) there
is no such entry and nothing is dropped.
"""

import os
import sys


def _drop_cwd_entry() -> None:
    if sys.flags.safe_path or not sys.path:
        return
    try:
        cwd = os.getcwd()
    except OSError:
        cwd = None
    if sys.path[0] in ("", ".") or (cwd is not None and sys.path[0] == cwd):
        del sys.path[0]


_drop_cwd_entry()

from ltlsynth.cli import main  # noqa: E402

main()
