"""Bound the work an input can cause: formula size, automaton states and edges, and time.

Every input ltlsynth reads may come from a stranger (``docs/security.md``), and a few bytes
of LTL can ask for an exponential automaton (``F p0 & … & F p11``) or a huge formula
(``F[1..2000] G[1..2000] a``).  The limits here make such inputs end in a
:class:`~ltlsynth.errors.ResourceLimitError` that says what was exceeded and how to raise
the limit, instead of exhausting memory or running for minutes:

- :data:`MAX_FORMULA_SIZE` bounds the tree size of a parsed formula (bounded operators are
  sized before they are expanded);
- :func:`budget` sets, for the translation it surrounds, an edge limit and a timeout in
  **CPU seconds** of the translating thread, which the constructions check cooperatively
  (:func:`check`), with a CPU-time interval timer (``SIGVTALRM``) as a backstop in the main
  thread for code that has no check (sympy, long single steps).  CPU time, not wall time:
  a busy machine must not turn a formula that translates into one that fails, nor change
  which candidate of the portfolio wins (some are cut short by the budget);
- :func:`set_defaults` is how the command line's ``--max-states``, ``--max-edges`` and
  ``--timeout`` reach every translation a command makes, also those made deep inside the
  pipeline (``Spec.automaton``), without threading them through every signature.

The defaults stop in seconds on a laptop; raise them on the command line or in the call.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Iterator
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

from ltlsynth.errors import ResourceLimitError

__all__ = [
    "DEFAULT_MAX_EDGES",
    "DEFAULT_MAX_STATES",
    "DEFAULT_TIMEOUT",
    "MAX_FORMULA_SIZE",
    "budget",
    "check",
    "check_edges",
    "defaults",
    "reset_defaults",
    "set_defaults",
    "shorten",
]

#: States of one automaton construction.
DEFAULT_MAX_STATES = 10_000
#: Edges of one automaton construction.
DEFAULT_MAX_EDGES = 100_000
#: CPU seconds of one translation (of the thread that translates).
DEFAULT_TIMEOUT = 5.0

#: The clock of the timeouts: CPU time of the calling thread (see the module docstring).
_clock = time.thread_time
#: Nodes of a formula's syntax tree after bounded operators are expanded (the printed text
#: is about as long, in words).
MAX_FORMULA_SIZE = 200_000


@dataclass(frozen=True)
class Limits:
    """The limits a translation runs under; ``timeout=None`` means no time limit."""

    max_states: int = DEFAULT_MAX_STATES
    max_edges: int = DEFAULT_MAX_EDGES
    timeout: float | None = DEFAULT_TIMEOUT


_defaults = Limits()


def defaults() -> Limits:
    """Return the process-wide default limits (what ``--max-states`` etc. set)."""
    return _defaults


def set_defaults(
    *,
    max_states: int | None = None,
    max_edges: int | None = None,
    timeout: float | None = None,
    no_timeout: bool = False,
) -> None:
    """Change the process-wide defaults of :func:`translate` (the command line's options)."""
    global _defaults
    cur = _defaults
    if max_states is not None:
        _check_positive("max_states", max_states)
    if max_edges is not None:
        _check_positive("max_edges", max_edges)
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise ResourceLimitError(f"timeout must be a positive number of seconds, not {timeout}")
    _defaults = Limits(
        max_states=cur.max_states if max_states is None else int(max_states),
        max_edges=cur.max_edges if max_edges is None else int(max_edges),
        timeout=None if no_timeout else (cur.timeout if timeout is None else float(timeout)),
    )


def reset_defaults() -> None:
    """Restore the built-in defaults (the command line calls this after a command)."""
    global _defaults
    _defaults = Limits()


def _check_positive(name: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ResourceLimitError(f"{name} must be an integer >= 1, not {value!r}")


@dataclass
class _Budget:
    what: str
    max_edges: int | None
    timeout: float | None
    deadline: float | None


_current: ContextVar[_Budget | None] = ContextVar("ltlsynth_budget", default=None)


class _Alarm(BaseException):
    """Raised by the SIGVTALRM backstop; turned into ResourceLimitError by :func:`budget`.

    A BaseException, so that no ``except Exception`` fallback on the way swallows it.
    """


def _timeout_error(b: _Budget) -> ResourceLimitError:
    return ResourceLimitError(
        f"{b.what} took longer than the time limit of {b.timeout:g} s of CPU time "
        "(raise --timeout / timeout= to allow more)"
    )


@contextlib.contextmanager
def budget(
    *, what: str, max_edges: int | None = None, timeout: float | None = None
) -> Iterator[None]:
    """Run the block under an edge limit and a timeout (both optional).

    Nested budgets keep the outer deadline when it is earlier.  In the main thread of a
    process that has no other ``SIGVTALRM`` use, a CPU-time interval timer interrupts code
    that never calls :func:`check`; elsewhere only the cooperative checks apply.  The timer
    counts the whole process's user CPU time (other threads too), so it is set a quarter
    later than the timeout: it is a backstop, and the thread's own clock decides first.
    """
    outer = _current.get()
    deadline = None if timeout is None else _clock() + timeout
    if (
        outer is not None
        and outer.deadline is not None
        and (deadline is None or outer.deadline < deadline)
    ):
        deadline, timeout = outer.deadline, outer.timeout
    b = _Budget(what, max_edges, timeout, deadline)
    token = _current.set(b)
    armed = False
    previous: Any = None
    if (
        outer is None
        and deadline is not None
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGVTALRM) in (signal.SIG_DFL, None)
        and signal.getitimer(signal.ITIMER_VIRTUAL)[0] == 0
    ):

        def _ring(signum: int, frame: object) -> None:
            raise _Alarm()

        previous = signal.signal(signal.SIGVTALRM, _ring)
        # Well after the cooperative deadline, so that the checks usually win and the error
        # is raised at a clean point.
        left = max(deadline - _clock(), 0.0)
        signal.setitimer(signal.ITIMER_VIRTUAL, 1.25 * left + 0.25)
        armed = True
    try:
        yield
    except _Alarm:
        raise _timeout_error(b) from None
    finally:
        if armed:
            signal.setitimer(signal.ITIMER_VIRTUAL, 0)
            signal.signal(signal.SIGVTALRM, previous)
        _current.reset(token)


def check() -> None:
    """Raise ResourceLimitError when the current budget's time is up (cheap; call often)."""
    b = _current.get()
    if b is not None and b.deadline is not None and _clock() > b.deadline:
        raise _timeout_error(b)


def shorten(what: object, limit: int = 120) -> str:
    """Print ``what`` (a formula, say) for an error message, cut to about ``limit`` characters."""
    text = " ".join(str(what).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_edges(count: int, what: object = None) -> None:
    """Raise ResourceLimitError when a construction holds more edges than the budget allows.

    ``what`` (e.g. the formula) is printed only in the error.  Also checks the time, so a
    construction loop needs only this one call.
    """
    b = _current.get()
    if b is None:
        return
    if b.max_edges is not None and count > b.max_edges:
        raise ResourceLimitError(
            f"the automaton of {b.what if what is None else shorten(what)} exceeds "
            f"{b.max_edges} edges "
            "(raise --max-edges / max_edges= to allow more)"
        )
    if b.deadline is not None and _clock() > b.deadline:
        raise _timeout_error(b)
