"""Draw an environment's labelled regions (matplotlib, Agg) and summarise it as text.

matplotlib is imported inside the functions only, so importing this module is cheap.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ltlsynth._io import atomic_target
from ltlsynth.envs.base import LabelledEnv
from ltlsynth.envs.maps import MapEnv
from ltlsynth.envs.regions import Box, Complement, Disc, Intersection, Polygon, Region, Union
from ltlsynth.envs.tasks import Corridor, Room
from ltlsynth.errors import EnvError

__all__ = [
    "FORMATS",
    "draw_env",
    "env_figure",
    "figure_path",
    "label_colours",
    "legend_outside",
    "save_figure",
    "summary",
]

#: File suffixes :func:`draw_env` writes.
FORMATS = ("svg", "png", "pdf")

_DANGER = ("unsafe", "hole", "hazard", "out", "h", "u")
_SAFE_COLOURS = ("#2ca02c", "#1f77b4", "#ff7f0e", "#9467bd", "#17becf", "#bcbd22", "#e377c2")
_DANGER_COLOURS = ("#8c2d04", "#d62728", "#7f7f7f")


def label_colours(labels: tuple[str, ...]) -> dict[str, str]:
    """Give each label a colour: reds/browns for danger-like names, others from a palette."""
    out: dict[str, str] = {}
    safe = danger = 0
    for lab in labels:
        if lab.lower() in _DANGER or any(d in lab.lower() for d in _DANGER[:3]):
            out[lab] = _DANGER_COLOURS[danger % len(_DANGER_COLOURS)]
            danger += 1
        else:
            out[lab] = _SAFE_COLOURS[safe % len(_SAFE_COLOURS)]
            safe += 1
    return out


def summary(env: LabelledEnv) -> str:
    """Return a short text description: area, regions, labels, actions, start."""
    lines = [f"environment: {env.ref or type(env).__name__}"]
    if isinstance(env, MapEnv):
        sp = env.spec
        if sp.description:
            lines.append(f"description: {sp.description}")
        unit = f" {sp.unit}" if sp.unit else ""
        lines.append(f"area: {sp.width:g} x {sp.height:g}{unit}")
        lines.append(f"regions ({len(sp.regions)}):")
        for r in sp.regions:
            shape = r.region.to_dict()["shape"]
            area = r.region.area()
            area_txt = "unbounded" if not np.isfinite(area) else f"area {area:.4g}{unit}^2"
            labs = ", ".join(r.labels) or "(no label)"
            lines.append(f"  {r.name}: {shape}, {area_txt}, labels {labs}")
        dy = sp.dynamics
        step = {
            "uniform": f"uniform on (0, {dy.step_max:g}]",
            "fixed": f"fixed {dy.step_length:g}",
            "normal": f"normal({dy.step_length:g}, {dy.step_sigma:g}) "
            f"clipped to (0, {dy.step_max:g}]",
        }[dy.step]
        noise = "none" if dy.noise == "none" else f"{dy.noise} (sigma {dy.noise_sigma:g})"
        lines.append(
            f"dynamics: step {step}; noise {noise}; stay jitter {dy.stay_radius:g}; "
            f"boundary {dy.boundary}"
            + (f" (label {dy.boundary_label})" if dy.boundary_label else "")
        )
        if sp.start_point is not None:
            lines.append(f"start: point ({sp.start_point[0]:g}, {sp.start_point[1]:g})")
        else:
            assert sp.start_region is not None
            lines.append(f"start: uniform in {sp.start_region.to_dict()}")
    elif isinstance(env, Corridor):
        lines.append(f"area: corridor [0, {env.length}] (1-D), slip {env.slip:g}")
        lines.append(f"regions: hole x <= 0, goal x >= {env.length}")
        lines.append(f"start: uniform in cell ({env.start_cell}, {env.start_cell + 1})")
    elif isinstance(env, Room):
        lines.append(f"area: room {env.width} x {env.height} cells, slip {env.slip:g}")
        lines.append(f"regions: holes {list(env.holes)}, goals {list(env.goals)}")
        lines.append(f"start: uniform in cell {env.start}")
    lines.append(f"labels: {', '.join(env.label_names) or '(none)'}")
    lines.append(f"actions: {', '.join(env.actions)}")
    exact = getattr(env, "exact_value", None)
    if callable(exact):
        v = exact("F goal & G !hole")
        if v is not None:
            lines.append(f"optimal P(F goal & G !hole): {v:.6g}")
    return "\n".join(lines)


def _patches(
    region: Region, colour: str, ax: Any, extent: tuple[float, float, float, float]
) -> None:
    from matplotlib import patches

    style: dict[str, Any] = {"facecolor": colour, "edgecolor": colour, "alpha": 0.55, "lw": 1.0}
    if isinstance(region, Disc) and region.dim == 2:
        ax.add_patch(patches.Circle((region.center[0], region.center[1]), region.radius, **style))
    elif isinstance(region, Box) and region.dim == 2:
        (x0, y0), (x1, y1) = region.lo, region.hi
        ax.add_patch(patches.Rectangle((x0, y0), x1 - x0, y1 - y0, **style))
    elif isinstance(region, Polygon) and region.rule == "evenodd" and region.is_simple():
        ax.add_patch(patches.Polygon(np.asarray(region.vertices), closed=True, **style))
    elif isinstance(region, Union):
        for part in region.parts:
            _patches(part, colour, ax, extent)
    elif isinstance(region, Polygon | Intersection | Complement):
        x0, x1, y0, y1 = extent
        xs, ys = np.linspace(x0, x1, 600), np.linspace(y0, y1, 600)
        xx, yy = np.meshgrid(xs, ys)
        mask = region.contains(np.stack([xx.ravel(), yy.ravel()], axis=1)).reshape(xx.shape)
        ax.contourf(xx, yy, mask.astype(float), levels=[0.5, 1.5], colors=[colour], alpha=0.55)
    else:  # pragma: no cover - every 2-D region is handled above
        raise EnvError(f"cannot draw region {region!r}")


def draw_env(env: LabelledEnv, path: str | os.PathLike[str], *, title: str | None = None) -> None:
    """Draw ``env`` to ``path`` (.svg, .png or .pdf), atomically (see :func:`env_figure`)."""
    figure_path(path)
    save_figure(env_figure(env, title=title), path)


def figure_path(path: str | os.PathLike[str]) -> tuple[Path, str]:
    """Return ``(path, format)`` for a picture file; EnvError for an unknown suffix."""
    out = Path(path)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise EnvError(
            f"{out}: cannot draw to a .{fmt or '?'} file (expected {', '.join(FORMATS)})"
        )
    return out, fmt


def save_figure(fig: Any, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` to ``path`` atomically (the format from the suffix), then close it.

    The saved box is the figure's tight box, so a legend or inset beside the axes is kept.
    """
    import matplotlib.pyplot as plt

    try:
        out, fmt = figure_path(path)
        _atomic_savefig(fig, out, fmt)
    finally:
        plt.close(fig)
    return out


def env_figure(env: LabelledEnv, *, title: str | None = None) -> Any:
    """Return a matplotlib figure of ``env``: its regions, names, start and legend.

    Maps show their area, every region in the colour of its first label and its name where
    it is (inside when the name fits, else next to it, moved until it collides with no
    other name and not with the start), the start (a star, or the start region in gold),
    terrain shading when the environment has a ``height_field(x, y)`` method, and, when
    the start and the targets sit in a small part of a large map, a zoomed "mission area"
    beside the map.  The corridor and the room are drawn as their cells.  The legend (and
    the mission area) lie right of the map, outside the data, so they hide nothing.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    colours = label_colours(env.label_names)
    fig, ax = plt.subplots(figsize=(8, 6), dpi=110)
    try:
        handles, default_title, window = _draw_into(env, ax, colours)
        legend_outside(ax, handles)
        ax.set_title(title or default_title, fontsize=10)
        fig.tight_layout()
        if window is not None:
            _inset(ax, env, colours, window[0], window[1])
        _label_regions(fig, ax, env, colours, window)
    except BaseException:
        plt.close(fig)
        raise
    return fig


def legend_outside(ax: Any, handles: list[Any]) -> Any:
    """Put the legend right of the axes, outside the data area."""
    return ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
        fontsize=8, framealpha=0.9,
    )  # fmt: skip


def _draw_into(
    env: LabelledEnv, ax: Any, colours: dict[str, str]
) -> tuple[list[Any], str, tuple[np.ndarray, np.ndarray] | None]:
    """Draw ``env``'s regions and start on ``ax``; return (legend handles, title, window)."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = []
    window = None
    if isinstance(env, MapEnv):
        sp = env.spec
        extent = (0.0, sp.width, 0.0, sp.height)
        _terrain(env, ax, extent)
        ax.add_patch(
            plt.Rectangle((0, 0), sp.width, sp.height, fill=False, edgecolor="black", lw=1.2)
        )
        window = _mission_window(sp, colours)
        for r in sp.regions:
            colour = colours[r.labels[0]] if r.labels else "#cccccc"
            _patches(r.region, colour, ax, extent)
        if sp.start_point is not None:
            ax.plot(
                *sp.start_point, marker="*", ms=14, color="gold", mec="black", ls="", gid="start"
            )
        elif sp.start_region is not None:
            _patches(sp.start_region, "gold", ax, extent)
        handles.append(
            Line2D([], [], marker="*", ms=12, color="gold", mec="black", ls="", label="start")
        )
        ax.set_xlim(0, sp.width)
        ax.set_ylim(0, sp.height)
        ax.set_aspect("equal")
        unit = f" [{sp.unit}]" if sp.unit else ""
        ax.set_xlabel(f"x{unit}")
        ax.set_ylabel(f"y{unit}")
        default_title = sp.description or sp.name
    elif isinstance(env, Room):
        for x in range(env.width):
            for y in range(env.height):
                cell = (x, y)
                fill = (
                    colours["hole"]
                    if cell in env.holes
                    else colours["goal"]
                    if cell in env.goals
                    else None
                )
                if fill is not None:
                    ax.add_patch(plt.Rectangle(cell, 1, 1, color=fill, alpha=0.7))
        ax.add_patch(plt.Rectangle(env.start, 1, 1, color="gold", alpha=0.5))
        handles.append(Patch(color="gold", alpha=0.5, label="start cell"))
        ax.set_xticks(range(env.width + 1))
        ax.set_yticks(range(env.height + 1))
        ax.grid(True, color="0.6")
        ax.set_xlim(0, env.width)
        ax.set_ylim(0, env.height)
        ax.set_aspect("equal")
        ax.set_xlabel("x [cells]")
        ax.set_ylabel("y [cells]")
        default_title = f"room {env.width} x {env.height}, slip {env.slip:g}"
    elif isinstance(env, Corridor):
        n = env.length
        ax.add_patch(plt.Rectangle((-1, 0), 1, 1, color=colours["hole"], alpha=0.7))
        ax.add_patch(plt.Rectangle((n, 0), 1, 1, color=colours["goal"], alpha=0.7))
        ax.add_patch(plt.Rectangle((env.start_cell, 0), 1, 1, color="gold", alpha=0.5))
        handles.append(Patch(color="gold", alpha=0.5, label="start cell"))
        ax.set_xlim(-1, n + 1)
        ax.set_ylim(0, 1)
        ax.set_xticks(range(-1, n + 2))
        ax.set_yticks([])
        ax.grid(True, axis="x", color="0.6")
        ax.set_aspect("equal")
        ax.set_xlabel("x")
        default_title = f"corridor [0, {n}], slip {env.slip:g}"
        ax.figure.set_size_inches(9, 2.4)
    else:
        raise EnvError(f"cannot draw environment {env.ref or type(env).__name__!r}")
    handles = [Patch(color=c, alpha=0.6, label=lab) for lab, c in colours.items()] + handles
    return handles, default_title, window


def _terrain(env: Any, ax: Any, extent: tuple[float, float, float, float]) -> None:
    """Shade the terrain when ``env`` has a ``height_field(x, y) -> heights`` method."""
    field = getattr(env, "height_field", None)
    if not callable(field):
        return
    from matplotlib.colors import LightSource

    x0, x1, y0, y1 = extent
    xx, yy = np.meshgrid(np.linspace(x0, x1, 400), np.linspace(y0, y1, 300))
    z = np.asarray(field(xx, yy), dtype=np.float64)
    if z.shape != xx.shape or not np.all(np.isfinite(z)):
        raise EnvError("height_field must return finite heights of the grid's shape")
    shade = LightSource(azdeg=315, altdeg=45).hillshade(z, vert_exag=1.0)
    ax.imshow(shade, cmap="gray", extent=extent, origin="lower", alpha=0.35, zorder=0)


def _deepest_point(region: Region, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, float]:
    """Return the region's point farthest from its boundary (on a grid) and that distance.

    The label of a wall or a ring goes there; its centre may lie outside the region.
    """
    from scipy.ndimage import distance_transform_edt

    n = 96
    xs, ys = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    xx, yy = np.meshgrid(xs, ys)
    inside = region.contains(np.stack([xx.ravel(), yy.ravel()], axis=1)).reshape(xx.shape)
    if not inside.any():
        return (lo + hi) / 2, 0.0
    cell = np.array([xs[1] - xs[0], ys[1] - ys[0]]) if n > 1 else np.ones(2)
    dist = distance_transform_edt(np.pad(inside, 1), sampling=(cell[1], cell[0]))[1:-1, 1:-1]
    # among (nearly) equally deep points, the one nearest the box's centre
    centre = ((xx - (lo[0] + hi[0]) / 2) ** 2 + (yy - (lo[1] + hi[1]) / 2) ** 2) ** 0.5
    score = np.where(dist >= 0.98 * dist.max(), -centre, -np.inf)
    iy, ix = np.unravel_index(int(np.argmax(score)), dist.shape)
    return np.array([xs[ix], ys[iy]]), float(dist[iy, ix])


def _label_regions(fig: Any, ax: Any, env: Any, colours: dict[str, str], window: Any) -> None:
    """Name every region of a map where it is, with no two names (or a name and the start)
    overlapping.

    A name goes at the region's deepest point when it fits inside the region, else just
    above, below, right or left of it, the first of these whose box is free and within
    the axes.  Regions shown in the mission-area inset are named there instead.
    """
    if not isinstance(env, MapEnv):
        return
    sp = env.spec
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    taken = [line.get_window_extent(renderer) for line in ax.lines if line.get_gid() == "start"]
    for r in sorted(sp.regions, key=lambda r: r.region.area()):
        lo, hi = r.region.bounding_box()
        lo = np.maximum(lo, [0.0, 0.0])
        hi = np.minimum(hi, [sp.width, sp.height])
        if window is not None and np.all(lo >= window[0]) and np.all(hi <= window[1]):
            continue
        point, _ = _deepest_point(r.region, lo, hi)
        mid = (lo + hi) / 2
        candidates = [
            ((point[0], point[1]), (0, 0), "center", "center", True),
            ((mid[0], hi[1]), (0, 3), "center", "bottom", False),
            ((mid[0], lo[1]), (0, -3), "center", "top", False),
            ((hi[0], mid[1]), (4, 0), "left", "center", False),
            ((lo[0], mid[1]), (-4, 0), "right", "center", False),
        ]
        chosen = None
        for xy, offset, ha, va, inside in candidates:
            text = ax.annotate(
                r.name, xy, xytext=offset, textcoords="offset points", ha=ha, va=va,
                fontsize=7, color="black", gid="region-label", annotation_clip=False,
            )  # fmt: skip
            box = text.get_window_extent(renderer)
            ok = frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1)
            ok = ok and not any(box.overlaps(t) for t in taken)
            if inside:
                ok = ok and _box_inside(ax, box, r.region)
            if ok:
                chosen = (text, box)
                break
            text.remove()
        if chosen is None:  # nowhere free: above the region, as before
            text = ax.annotate(
                r.name, (mid[0], hi[1]), xytext=(0, 3), textcoords="offset points",
                ha="center", va="bottom", fontsize=7, gid="region-label", annotation_clip=False,
            )  # fmt: skip
            chosen = (text, text.get_window_extent(renderer))
        taken.append(chosen[1])


def _box_inside(ax: Any, box: Any, region: Region) -> bool:
    """Whether a display-space box lies inside ``region`` (corners, edge midpoints, centre)."""
    xs = np.linspace(box.x0, box.x1, 3)
    ys = np.linspace(box.y0, box.y1, 3)
    pts = np.array([(x, y) for x in xs for y in ys])
    data = ax.transData.inverted().transform(pts)
    return bool(np.all(region.contains(data)))


def _mission_window(sp: Any, colours: dict[str, str]) -> tuple[np.ndarray, np.ndarray] | None:
    """Return the box around the start and the non-danger regions, if it is small."""
    if sp.start_point is None:
        return None
    danger = set(_DANGER_COLOURS)
    goals = [
        r.region
        for r in sp.regions
        if r.labels and colours[r.labels[0]] not in danger and np.isfinite(r.region.area())
    ]
    if not goals:
        return None
    start = np.array(sp.start_point)
    lo = np.min([g.bounding_box()[0] for g in goals] + [start], axis=0)
    hi = np.max([g.bounding_box()[1] for g in goals] + [start], axis=0)
    if float(np.max(hi - lo)) >= 0.3 * max(sp.width, sp.height):
        return None
    pad = 0.15 * float(np.max(hi - lo)) + 2.0
    return lo - pad, hi + pad


def _inset(ax: Any, env: Any, colours: dict[str, str], lo: np.ndarray, hi: np.ndarray) -> Any:
    """Add a zoomed view of the mission area right of the map, below the legend.

    It sits outside the map (so it covers no wall), with its tick labels on its right and
    below it (so they meet no tick label of the map); a grey box on the map shows where it
    is.  Every region in it is named, danger included.
    """
    x0, y0 = lo
    x1, y1 = hi
    w, h = x1 - x0, y1 - y0
    fig = ax.figure
    fig.canvas.draw()
    frame = ax.get_window_extent()
    iw = 0.45
    ih = iw * (h / w) * (frame.width / frame.height)
    sub = ax.inset_axes([1.04, 0.06, iw, ih])
    sub.set_label("mission-area")  # found by name to draw runs on it (ltlsynth.plotting)
    sub.set_gid("mission-area")
    for r in env.spec.regions:
        rlo, rhi = r.region.bounding_box()
        if np.any(rhi < [x0, y0]) or np.any(rlo > [x1, y1]):
            continue
        colour = colours[r.labels[0]] if r.labels else "#cccccc"
        _patches(r.region, colour, sub, (x0, x1, y0, y1))
    if env.spec.start_point is not None:
        sub.plot(*env.spec.start_point, marker="*", ms=10, color="gold", mec="black", ls="")
    sub.set_xlim(x0, x1)
    sub.set_ylim(y0, y1)
    sub.set_aspect("equal")
    sub.yaxis.tick_right()
    sub.tick_params(labelsize=6)
    sub.set_title("mission area (grey box)", fontsize=7)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    sframe = sub.get_window_extent(renderer)
    taken = [line.get_window_extent(renderer) for line in sub.lines]
    for r in sorted(env.spec.regions, key=lambda r: r.region.area()):
        rlo, rhi = r.region.bounding_box()
        if np.any(rlo < lo) or np.any(rhi > hi):
            continue
        point, _ = _deepest_point(r.region, rlo, rhi)
        mid = (rlo + rhi) / 2
        for xy, offset, ha, va in [
            (point, (0, 0), "center", "center"),
            ((mid[0], rhi[1]), (0, 2), "center", "bottom"),
            ((mid[0], rlo[1]), (0, -2), "center", "top"),
        ]:
            text = sub.annotate(
                r.name, xy, xytext=offset, textcoords="offset points", ha=ha, va=va,
                fontsize=6, gid="region-label", annotation_clip=False,
            )  # fmt: skip
            box = text.get_window_extent(renderer)
            fits = sframe.contains(box.x0, box.y0) and sframe.contains(box.x1, box.y1)
            if fits and not any(box.overlaps(t) for t in taken):
                taken.append(box)
                break
            text.remove()
    ax.indicate_inset([x0, y0, w, h], edgecolor="0.3")
    return sub


def _atomic_savefig(fig: Any, out: Path, fmt: str) -> None:
    with atomic_target(out, suffix=f".{fmt}") as tmp:
        fig.savefig(
            tmp,
            format=fmt,
            metadata={"Date": None} if fmt == "svg" else None,
            bbox_inches="tight",
        )
