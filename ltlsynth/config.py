"""Every default of the engines and the spec options' schema, in one place.

The learner (:class:`ltlsynth.synth.lcnfq.LcnfqConfig`, the baselines), the spec file
(:class:`Options`, :data:`OPTIONS`), the checker and the command line read their defaults
from here, and the docs' option table (:func:`options_table`) and the progress text of
``ltlsynth synth``/``run`` (:func:`progress_epilog`) are generated from these values, so
none of them can drift from another.  A spec option that a file does not set means the
engine's default: the spec defaults below *are* the engine's.  ``tests/test_config.py``
fails when another module writes one of these defaults as a literal.

This module imports nothing of the project but :mod:`ltlsynth.errors`' layer: it sits at
the bottom of the layers (docs/architecture.md).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

__all__ = [
    "CHECK_RUNS",
    "CONFIDENCE",
    "CONFIRM_RUNS",
    "CYCLES",
    "DISCOUNT",
    "ENGINE_BUDGETS",
    "ENGINE_DEFAULTS",
    "EPISODES",
    "EPISODE_LENGTH",
    "EXAM_RUNS",
    "HIDDEN",
    "HORIZON",
    "OPTIONS",
    "SCREEN_RUNS",
    "SEED",
    "TEST_RUNS",
    "OptionInfo",
    "Options",
    "format_value",
    "options_table",
    "progress_epilog",
]

# ---------------------------------------------------------------------------- the defaults
#: Seed of every random choice.
SEED = 0
#: Discount γ of the learners (LCNFQ and the baselines; a spec's ``discount``).
DISCOUNT = 0.9
#: Steps of one exploration episode (a spec's ``episode_length``).
EPISODE_LENGTH = 200
#: Steps H of a test run and of a checked run (a spec's ``horizon``).
HORIZON = 200
#: Hidden units of each LCNFQ net B_q.
HIDDEN = 64
#: LCNFQ's exploration episodes per cycle (a spec's ``episodes``).
EPISODES = 4
#: LCNFQ's most cycles (a spec's ``cycles``).
CYCLES = 40
#: LCNFQ's greedy test runs after each cycle (the fixed block, without the sequential selection).
TEST_RUNS = 20
#: LCNFQ's screen of each cycle's candidate (the sequential selection's first stage).
SCREEN_RUNS = 5
#: LCNFQ's confirmation runs for a cycle that passed every test run.
CONFIRM_RUNS = 100
#: LCNFQ's exam of the kept candidate when training stops.
EXAM_RUNS = 100
#: Monte Carlo runs of a check (a spec's ``runs``).
CHECK_RUNS = 1_000
#: Confidence of the checker's statistical bounds (a spec's ``confidence``).
CONFIDENCE = 0.99

#: The spec options that, when ``none``, leave the budget to LCNFQ (option -> the
#: :class:`~ltlsynth.synth.lcnfq.LcnfqConfig` field).
ENGINE_BUDGETS: dict[str, str] = {
    "episodes": "episodes",
    "cycles": "cycles",
    "samples": "max_samples",
}

#: LCNFQ's defaults of the fields that spec options stand for (what ``none`` or an unset
#: option gives).
ENGINE_DEFAULTS: dict[str, Any] = {
    "seed": SEED,
    "gamma": DISCOUNT,
    "episode_length": EPISODE_LENGTH,
    "test_horizon": HORIZON,
    "episodes": EPISODES,
    "cycles": CYCLES,
    "max_samples": None,
    "hidden": HIDDEN,
    "test_runs": TEST_RUNS,
    "screen_runs": SCREEN_RUNS,
    "confirm_runs": CONFIRM_RUNS,
    "exam_runs": EXAM_RUNS,
}


# ------------------------------------------------------------------------------ options
@dataclass(frozen=True)
class Options:
    """The typed options of a spec, with their defaults (see :data:`OPTIONS`)."""

    seed: int = SEED
    discount: float = DISCOUNT
    episode_length: int = EPISODE_LENGTH
    episodes: int | None = None
    cycles: int | None = None
    samples: int | None = None
    runs: int = CHECK_RUNS
    horizon: int = HORIZON
    confidence: float = CONFIDENCE
    threshold: float | None = None
    random_reward: bool = False
    clipped_double_q: bool = False
    idle_rows: bool = False

    def non_default(self) -> dict[str, Any]:
        """The options whose value differs from the default, in declaration order."""
        base = Options()
        return {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if getattr(self, f.name) != getattr(base, f.name)
        }


@dataclass(frozen=True)
class OptionInfo:
    """One option: its type, the allowed range (in words and as a check) and its meaning."""

    kind: type
    allowed: str
    check: Callable[[Any], bool]
    doc: str
    optional: bool = False


#: Every option a spec may set.
OPTIONS: dict[str, OptionInfo] = {
    "seed": OptionInfo(int, "an integer >= 0", lambda v: v >= 0, "seed of every random choice"),
    "discount": OptionInfo(
        float, "a number in (0, 1]", lambda v: 0 < v <= 1, "discount factor gamma of LCNFQ"
    ),
    "episode_length": OptionInfo(
        int, "an integer >= 1", lambda v: v >= 1, "steps of one exploration episode"
    ),
    "episodes": OptionInfo(
        int,
        "an integer >= 1 or none",
        lambda v: v >= 1,
        "exploration episodes per LCNFQ cycle (none: the engine's default)",
        optional=True,
    ),
    "cycles": OptionInfo(
        int,
        "an integer >= 1 or none",
        lambda v: v >= 1,
        "most LCNFQ cycles (none: the engine's default)",
        optional=True,
    ),
    "samples": OptionInfo(
        int,
        "an integer >= 1 or none",
        lambda v: v >= 1,
        "most experience samples (none: the engine's default, no limit)",
        optional=True,
    ),
    "runs": OptionInfo(int, "an integer >= 1", lambda v: v >= 1, "Monte Carlo runs of a check"),
    "horizon": OptionInfo(
        int, "an integer >= 1", lambda v: v >= 1, "steps H of a checked run (H-bounded property)"
    ),
    "confidence": OptionInfo(
        float, "a number in (0, 1)", lambda v: 0 < v < 1, "confidence of the statistical bounds"
    ),
    "threshold": OptionInfo(
        float,
        "a number in [0, 1] or none",
        lambda v: 0 <= v <= 1,
        "probability bound theta for the judgement P >= theta",
        optional=True,
    ),
    "random_reward": OptionInfo(
        bool, "true or false", lambda v: True, "add LCNFQ's random term y*m*rand to rewards"
    ),
    "clipped_double_q": OptionInfo(
        bool,
        "true or false",
        lambda v: True,
        "LCNFQ bootstraps from the smaller of two independently initialised sets of nets",
    ),
    "idle_rows": OptionInfo(
        bool,
        "true or false",
        lambda v: True,
        "LCNFQ reads the env's idle action (a map's stay) at every state it has seen",
    ),
}


# ------------------------------------------------------------------------ the docs' table
def options_table() -> str:
    """Return the Markdown table of the options: name, type and range, default, meaning.

    Generated from :class:`Options` (the defaults) and :data:`OPTIONS` (ranges, meanings),
    so the table in ``docs/spec-format.md`` cannot drift from the code: a test compares it
    with this function's output (regenerate it with ``python -m ltlsynth.spec
    --options-table``).
    """
    defaults = Options()
    rows = ["| option | type, range | default | meaning |", "|---|---|---|---|"]
    for name, info in OPTIONS.items():
        allowed = re.sub(r"^an? ", "", info.allowed).replace(" or none", " or `none`")
        default = format_value(getattr(defaults, name))
        if name in ENGINE_BUDGETS and getattr(defaults, name) is None:
            value = ENGINE_DEFAULTS[ENGINE_BUDGETS[name]]
            default = "none: the engine's " + ("(no limit)" if value is None else f"({value})")
        rows.append(f"| `{name}` | {allowed} | {default} | {info.doc} |")
    return "\n".join(rows) + "\n"


def format_value(value: Any) -> str:
    """An option's value as a spec file writes it."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def progress_epilog() -> str:
    """The ``--help`` text of ``synth``/``run`` on the progress lines, from the defaults."""
    return (
        "Progress (stderr, a bar on a terminal; -q: none): one line per LCNFQ cycle. "
        "'samples' is the experience collected so far and 'env steps' all environment "
        "interaction, test runs included; 'U(s0)' is the nets' estimate of the expected "
        "discounted reward from the start (1 per accepting-frontier hit, discounted by the "
        f"spec's discount), so it lies between 0 and 1/(1-discount) ({1 / (1 - DISCOUNT):g} "
        f"at {DISCOUNT:g}) and is not a probability; 'greedy success' is the share of the "
        f"cycle's fresh test runs ({SCREEN_RUNS} screen runs, stopped once their failures "
        "leave no chance to beat the kept policy, and "
        f"{CONFIRM_RUNS} confirmation runs when all {SCREEN_RUNS} succeed; none while the "
        "nets' U(s0) expects no hit within the horizon) in which the greedy policy hit the "
        "accepting frontier and stayed alive; when one of them fails, the corrected choice "
        "(the nets' values plus their mean residual on the experience, per cell) is tried "
        "on the same runs, and '(corrected choice)' marks a cycle where it did better. The "
        "kept policy is the cycle with the best Wilson lower bound of that success; when "
        "training stops and it succeeded in every run, it is examined on "
        f"{EXAM_RUNS} more fresh runs first "
        "(the next best when one fails). That is a figure on few runs: the check of "
        "'ltlsynth run' / 'ltlsynth check' (fresh runs, bounds) is the one to trust. See "
        "docs/reading-the-output.md."
    )
