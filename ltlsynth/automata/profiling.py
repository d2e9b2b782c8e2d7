"""Time the stages of one LDBA translation: where does a slow formula spend its time?

:func:`profile_translate` runs :func:`ltlsynth.automata.translate.translate` once with every
construction of the LDBA portfolio wrapped by a timer, and returns the total time and the
*exclusive* time of each stage (time in a stage's own code, not in the timed stages it calls),
so the stages add up to the total.  Times are CPU seconds of this process
(:func:`time.process_time`), which a loaded machine inflates far less than wall time.  The
wrapped names are looked up where the portfolio calls them (``ldba``'s module globals, and
the ``minimise``, ``af`` and ``tableau`` functions it reaches through them); a construction
added to the portfolio later is timed as soon as its function is listed in :data:`STAGES`.
The wrappers are installed for the one call only and removed afterwards, also on an
exception, so the module costs nothing unless it is used.  This is a benchmark aid
(``benchmarks/translate.py --slowest N``), not part of the translation: it patches module
attributes and is therefore not thread-safe.
"""

from __future__ import annotations

import functools
import importlib
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from ltlsynth.automata.translate import translate

__all__ = ["STAGES", "StageTimes", "profile_translate", "timed_stages"]

#: ``(module, function, stage label)``: the functions timed, with the label they report under.
#: Labels may repeat (several functions of one construction); unknown names are skipped, so
#: the list may name functions that exist only on some branches.
STAGES: tuple[tuple[str, str, str], ...] = (
    ("ltlsynth.ltl.rewrite", "simplify", "simplify"),
    ("ltlsynth.automata.tableau", "tgba_of", "tableau"),
    ("ltlsynth.automata.ldba", "tgba_of", "tableau"),
    ("ltlsynth.automata.ldba", "asymmetric_ldba", "asym"),
    ("ltlsynth.automata.ldba", "g_cosafety_dba", "g-cosafe"),
    ("ltlsynth.automata.ldba", "semi_determinise", "semidet"),
    ("ltlsynth.automata.ldba", "subset_automaton", "subset"),
    ("ltlsynth.automata.ldba", "product_ldba", "product"),
    ("ltlsynth.automata.ldba", "union_ldba", "union"),
    ("ltlsynth.automata.ldba", "_round_robin", "round-robin"),
    ("ltlsynth.automata.ldba", "_fg_safety", "fg-safety"),
    ("ltlsynth.automata.ldba", "symmetric_ldba", "symmetric"),
    ("ltlsynth.automata.minimise", "minimise", "minimise"),
    ("ltlsynth.automata.minimise", "reduce_by_delayed_simulation", "minimise"),
    ("ltlsynth.automata.transform", "degeneralise", "transform"),
    ("ltlsynth.automata.transform", "to_state_based", "transform"),
)


class StageTimes:
    """Exclusive seconds per stage label, filled by the wrappers of :func:`timed_stages`."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        # Per active timed call: the seconds its timed callees took (to subtract).
        self._child: list[float] = []

    def _wrap(self, label: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            self._child.append(0.0)
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.process_time() - t0
                inner = self._child.pop()
                self.seconds[label] = self.seconds.get(label, 0.0) + dt - inner
                if self._child:
                    self._child[-1] += dt

        timed.__wrapped_stage__ = fn  # type: ignore[attr-defined]
        return timed


@contextmanager
def timed_stages() -> Iterator[StageTimes]:
    """Install the timers of :data:`STAGES` for the duration of the ``with`` block."""
    st = StageTimes()
    saved: list[tuple[object, str, object]] = []
    originals: dict[int, Callable[..., Any]] = {}
    try:
        for mod_name, name, label in STAGES:
            mod = importlib.import_module(mod_name)
            fn = getattr(mod, name, None)
            if fn is None or not callable(fn):
                continue
            base = getattr(fn, "__wrapped_stage__", fn)
            wrapped = originals.get(id(base))
            if wrapped is None:
                wrapped = originals[id(base)] = st._wrap(label, base)
            saved.append((mod, name, fn))
            setattr(mod, name, wrapped)
        yield st
    finally:
        for owner, attr, orig in reversed(saved):
            setattr(owner, attr, orig)


def profile_translate(text: str, **options: Any) -> tuple[int, float, dict[str, float]]:
    """Translate ``text`` to an LDBA once; return its states, total CPU seconds, stage times.

    The stage times are exclusive (see the module docstring); what no listed stage covers
    (parsing, normalisation, the portfolio's own code) is reported as ``other``.
    """
    with timed_stages() as st:
        t0 = time.process_time()
        a = translate(text, kind="ldba", **options)
        total = time.process_time() - t0
    stages = dict(st.seconds)
    stages["other"] = max(0.0, total - sum(stages.values()))
    return a.num_states, total, stages
