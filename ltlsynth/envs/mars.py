"""The two Mars rover tasks of LCNFQ (Hasanbeig, Abate, Kroening, arXiv 1809.07823, Sec. 4).

The maps themselves are the package data ``ltlsynth/data/maps/mars-melas.toml`` and
``ltlsynth/data/maps/mars-coprates.toml``;
their comments say which figures come from the paper (area sizes, target diameter, the
actions and the step law) and which are our reconstruction (positions and shapes of the
targets and of the unsafe terrain, the start).  :data:`PAPER` records the paper's figures
so that tests and reports can check the maps against them.
"""

from __future__ import annotations

from dataclasses import dataclass

from ltlsynth.data import bundled_map
from ltlsynth.envs.maps import MapEnv, load_map
from ltlsynth.errors import EnvError

__all__ = ["PAPER", "MarsTask", "coprates", "melas", "task_map"]


@dataclass(frozen=True)
class MarsTask:
    """The paper's description of one rover task (approximate figures, as published)."""

    name: str
    file: str
    width_km: float
    height_km: float
    target_diameter_km: float
    labels: tuple[str, ...]
    formula: str
    #: LCNFQ's sample complexity in the paper's Table 1 (for comparison only).
    paper_samples: int


PAPER: dict[str, MarsTask] = {
    "mars-melas": MarsTask(
        "mars-melas",
        "mars-melas.toml",
        456.98,
        322.58,
        19.12,
        ("target1", "target2", "unsafe"),
        "F (t1 & F t2) & G (t2 -> G t2) & G (u -> G u)",
        7168,
    ),
    "mars-coprates": MarsTask(
        "mars-coprates",
        "mars-coprates.toml",
        323.47,
        215.05,
        19.12,
        ("target", "unsafe"),
        "F t & G (t -> G t) & G (u -> G u)",
        2680,
    ),
}

#: The step law shared by both tasks: a move goes uniform (0, D] in its direction.
STEP_MAX_KM = 2.0
#: "stay" moves to a uniform point of the disc of this radius.
STAY_RADIUS_KM = 0.02


def task_map(name: str) -> MapEnv:
    """Load the bundled map of the Mars task ``name`` (``mars-melas`` or ``mars-coprates``)."""
    if name not in PAPER:
        raise EnvError(f"unknown Mars task {name!r} (expected {', '.join(PAPER)})")
    with bundled_map(PAPER[name].file) as path:
        return load_map(path, ref=name)


def melas() -> MapEnv:
    """Return Experiment 1: Melas Chasma, two RSL targets, the second near high ridges."""
    return task_map("mars-melas")


def coprates() -> MapEnv:
    """Return Experiment 2: Coprates Chasma, one RSL target past a ridge and a knob."""
    return task_map("mars-coprates")
