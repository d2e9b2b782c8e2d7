"""Pictures of a trained policy: its training curve and greedy runs on the map.

:func:`training_figure` draws a policy's ``history`` (one record per LCNFQ cycle, see
:class:`ltlsynth.synth.lcnfq.CycleRecord`); :func:`greedy_runs` runs a policy on its product
and keeps every state, so that :func:`trajectories_figure` can draw the runs on the
environment's picture (:func:`ltlsynth.envs.plot.env_figure`), coloured by outcome.
matplotlib is imported inside the functions only.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.plot import env_figure, label_colours, legend_outside
from ltlsynth.envs.tasks import Corridor
from ltlsynth.errors import EnvError, PolicyError

__all__ = ["OUTCOMES", "Run", "greedy_runs", "training_figure", "trajectories_figure"]

#: Outcome of a run -> (colour, legend text).  The judgement is :func:`ltlsynth.synth.lcnfq.
#: rollout`'s: success = hit the accepting frontier within the horizon and still alive.
OUTCOMES: dict[str, tuple[str, str]] = {
    "success": ("#2ca02c", "success (accepting frontier hit, alive)"),
    "violated": ("#d62728", "violated (rejecting sink entered)"),
    "undecided": ("#ff7f0e", "no accepting hit within the horizon"),
}


@dataclass(frozen=True)
class Run:
    """One greedy run: its environment states (``steps + 1`` rows) and its outcome."""

    states: np.ndarray
    outcome: str


def greedy_runs(
    product: Any,
    chooser: Callable[[np.ndarray, np.ndarray], np.ndarray],
    runs: int,
    horizon: int,
    rng: np.random.Generator,
) -> list[Run]:
    """Run ``chooser`` on ``runs`` product runs for ``horizon`` steps, keeping every state.

    The same loop and judgement as :func:`ltlsynth.synth.lcnfq.rollouts.rollout` (which keeps
    only the outcome); a run's states stop changing once it is dead.
    """
    batch = product.reset(runs, rng)
    hits = np.zeros(runs, dtype=bool)
    path = [np.array(batch.s, dtype=np.float64)]
    for _ in range(horizon):
        alive = np.asarray(batch.alive, dtype=bool)
        if not alive.any():
            break
        actions = np.zeros(runs, dtype=np.int64)
        actions[alive] = chooser(batch.s[alive], batch.q[alive])
        res = product.step(batch, actions, rng)
        hits |= np.asarray(res.hit, dtype=bool) & alive
        batch = res.batch
        path.append(np.array(batch.s, dtype=np.float64))
    alive = np.asarray(batch.alive, dtype=bool)
    states = np.stack(path, axis=1)  # (runs, steps + 1, dim)
    out = []
    for i in range(runs):
        outcome = "success" if hits[i] and alive[i] else "violated" if not alive[i] else "undecided"
        out.append(Run(_dedupe(states[i]), outcome))
    return out


def _dedupe(states: np.ndarray) -> np.ndarray:
    """Drop the repeated trailing states of a run that stopped moving (dead or absorbed)."""
    end = len(states)
    while end > 1 and np.array_equal(states[end - 1], states[end - 2]):
        end -= 1
    return states[:end]


def training_figure(
    history: Sequence[Mapping[str, Any]], *, title: str = "", gamma: float | None = None
) -> Any:
    """Return a figure of the training curve: greedy success, U(s0), samples per cycle.

    One panel each, sharing the cycle axis; the kept policy's cycle (the last one with the
    highest greedy success, as LCNFQ keeps it) is marked in every panel, and with ``gamma``
    the U(s0) panel shows its ceiling ``M / (1 - γ)`` (``docs/reading-the-output.md``).
    """
    if not history:
        raise PolicyError("the policy has no training history to draw")
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    try:
        cycles = np.array([int(r["cycle"]) + 1 for r in history])
        success = np.array([float(r["success_rate"]) for r in history])
        value = np.array([float(r["value_s0"]) for r in history])
        samples = np.array([int(r["samples"]) for r in history])
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyError(f"malformed training history ({exc})") from None
    best = int(np.flatnonzero(success == success.max())[-1])
    new = np.diff(samples, prepend=0)
    fig, axes = plt.subplots(3, 1, figsize=(7, 6.5), dpi=110, sharex=True)
    try:
        ax_s, ax_v, ax_n = axes
        ax_s.plot(cycles, 100 * success, marker="o", ms=3, color="#1f77b4")
        ax_s.set_ylabel("greedy success [%]")
        ax_s.set_ylim(-5, 105)
        ax_v.plot(cycles, value, marker="o", ms=3, color="#9467bd", label="U(s0)")
        if gamma is not None and 0 < gamma < 1:
            ax_v.axhline(1 / (1 - gamma), color="0.5", ls="--", lw=1, label="M / (1 − γ)")
            ax_v.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        ax_v.set_ylabel("U(s0) (discounted reward)")
        ax_n.bar(cycles, new, color="#8c564b", width=0.8)
        ax_n.set_ylabel("new samples")
        ax_n.set_xlabel("LCNFQ cycle")
        ax_n.xaxis.set_major_locator(MaxNLocator(integer=True))
        for ax in axes:
            ax.axvline(cycles[best], color="#2ca02c", lw=1, ls=":")
            ax.grid(True, color="0.9")
        ax_s.annotate(
            f"kept: cycle {cycles[best]}",
            (cycles[best], 100 * success[best]),
            xytext=(4, -12),
            textcoords="offset points",
            fontsize=7,
            color="#2ca02c",
        )
        if title:
            fig.suptitle(title, fontsize=10)
        fig.tight_layout()
    except BaseException:
        plt.close(fig)
        raise
    return fig


def trajectories_figure(env: LabelledEnv, runs: Sequence[Run], *, title: str | None = None) -> Any:
    """Return the environment's picture with ``runs`` drawn on it, coloured by outcome.

    A 2-D environment gets its map (:func:`ltlsynth.envs.plot.env_figure`) with each run as a
    line from a dot (its start) to a cross (its end); a 1-D one (the corridor) gets its
    position against the step.  The legend counts the runs of each outcome.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if env.state_dim not in (1, 2):
        raise EnvError(f"cannot draw runs of a {env.state_dim}-D environment (1-D or 2-D only)")
    counts = {k: sum(r.outcome == k for r in runs) for k in OUTCOMES}
    handles: list[Any] = []
    if env.state_dim == 2:
        fig = env_figure(env, title=title)
        ax = fig.axes[0]
        # every map view: the whole map and, where the figure has one, its mission-area
        # inset (the runs are a few pixels on the whole map of a large one)
        views = [ax, *(a for a in ax.child_axes if a.get_label() == "mission-area")]
        for view in views:
            for r in runs:
                colour = OUTCOMES[r.outcome][0]
                xs, ys = r.states[:, 0], r.states[:, 1]
                view.plot(xs, ys, color=colour, lw=0.9, alpha=0.8, zorder=5, gid=f"run-{r.outcome}")
                view.plot(xs[:1], ys[:1], "o", color=colour, ms=3, zorder=6)
                view.plot(xs[-1:], ys[-1:], "x", color=colour, ms=5, zorder=6)
        old = ax.get_legend()
        handles = list(old.legend_handles) if old is not None else []
    else:
        fig, ax = plt.subplots(figsize=(8, 4), dpi=110)
        if isinstance(env, Corridor):
            colours = label_colours(env.label_names)
            ax.axvspan(-1, 0, color=colours["hole"], alpha=0.4)
            ax.axvspan(env.length, env.length + 1, color=colours["goal"], alpha=0.4)
            ax.set_xlim(-1, env.length + 1)
            handles = [Patch(color=colours[k], alpha=0.4, label=k) for k in ("hole", "goal")]
        for r in runs:
            colour = OUTCOMES[r.outcome][0]
            ax.plot(r.states[:, 0], np.arange(len(r.states)), color=colour, lw=0.9, alpha=0.8,
                    gid=f"run-{r.outcome}")  # fmt: skip
        ax.set_xlabel("x")
        ax.set_ylabel("step")
        ax.set_title(title or f"{len(runs)} greedy runs", fontsize=10)
    handles += [
        Line2D([], [], color=OUTCOMES[k][0], label=f"{OUTCOMES[k][1]}: {counts[k]}")
        for k in OUTCOMES
        if counts[k]
    ]
    legend_outside(ax, handles)
    fig.tight_layout()
    return fig
