"""The report's pictures, drawn from a certificate alone (matplotlib with Agg; Graphviz).

Each function returns SVG text (``None`` when the picture cannot be drawn, with the reason in
:class:`Picture`), so the HTML can inline it and the Markdown can write it beside itself.
The certificate is data from a stranger: nothing here imports code it names — the map is
drawn only for registry environments and map files, and every label is passed to matplotlib
and Graphviz as text, which they escape.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlsynth.automata.dot import to_dot
from ltlsynth.automata.plain import automaton_from_plain
from ltlsynth.check.certificate import Certificate
from ltlsynth.envs.maps import MapEnv, map_env_from_text
from ltlsynth.envs.plot import _patches, label_colours
from ltlsynth.envs.registry import list_envs, load_env
from ltlsynth.errors import LtlsynthError
from ltlsynth.spec import parse_spec

__all__ = ["Picture", "automaton_svg", "first_hit_svg", "map_svg", "pictures", "training_svg"]

#: Verdict colours: bounded φ held (green) or not (red); line styles by the infinite verdict.
HELD, FAILED = "#1a9850", "#d73027"
STYLES = {1: "-", 0: "--", -1: ":"}
#: Larger automata are not drawn (Graphviz's layout time grows fast with the size).
MAX_DRAWN_STATES = 300
MAX_DRAWN_EDGES = 3_000
#: Points drawn of one sample trajectory (longer ones are thinned evenly).
MAX_DRAWN_POINTS = 1_500


@dataclass(frozen=True)
class Picture:
    """One picture: its file stem, caption, SVG text (or None) and why it is missing."""

    name: str
    caption: str
    svg: str | None
    missing: str = ""


def _figure(width: float = 7.0, height: float = 4.0) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(width, height), dpi=100)
    return fig, ax


def _svg(fig: Any) -> str:
    import matplotlib.pyplot as plt

    buf = io.StringIO()
    try:
        # a fixed salt for the ids matplotlib hashes, so the same certificate gives the same SVG
        with plt.rc_context({"svg.hashsalt": "ltlsynth-report"}):
            fig.savefig(buf, format="svg", metadata={"Date": None}, bbox_inches="tight")
    finally:
        plt.close(fig)
    return buf.getvalue()


def training_svg(cert: Certificate) -> Picture:
    """The learner's curve from the policy's history: greedy success and U(s0) per cycle."""
    cap = "Training: the greedy policy's test success and the nets' U(s0) after each cycle."
    rows = [h for h in cert.history if "cycle" in h]
    if not rows:
        return Picture("training", cap, None, "the policy file holds no training history")
    fig, ax = _figure()
    cycles = [int(h["cycle"]) + 1 for h in rows]
    if any("success_rate" in h for h in rows):
        ax.plot(
            cycles,
            [h.get("success_rate", np.nan) for h in rows],
            "o-",
            color="#2c7fb8",
            label="greedy test success",
        )
    ax.set_xlabel("LCNFQ cycle")
    ax.set_ylabel("test success rate")
    ax.set_ylim(-0.02, 1.02)
    ax2 = ax.twinx()
    if any("value_s0" in h for h in rows):
        ax2.plot(
            cycles,
            [h.get("value_s0", np.nan) for h in rows],
            "s--",
            color="#f03b20",
            label="U(s0) (nets)",
        )
    ax2.set_ylabel("U(s0) predicted by the nets")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="lower right", fontsize=8)
    ax.set_title("training curve", fontsize=10)
    return Picture("training", cap, _svg(fig))


def first_hit_svg(cert: Certificate) -> Picture:
    """The histogram of first accepting-frontier hit times."""
    cap = (
        f"Steps to the first accepting-frontier hit ({cert.runs - cert.never_hit} of "
        f"{cert.runs} runs hit it within {cert.horizon} steps; {cert.never_hit} never did)."
    )
    if not cert.first_hit_counts:
        return Picture("first_hit", cap, None, "no histogram in the certificate")
    fig, ax = _figure(7.0, 3.2)
    edges = np.asarray(cert.first_hit_bins, dtype=float)
    counts = np.asarray(cert.first_hit_counts, dtype=float)
    ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge", color="#7570b3", ec="white")
    ax.set_xlabel("environment step of the first hit")
    ax.set_ylabel("runs")
    ax.set_title("first-hit times", fontsize=10)
    return Picture("first_hit", cap, _svg(fig))


def _safe_env(cert: Certificate) -> Any:
    """The certificate's environment, if it can be had without importing code or opening files.

    A map environment is drawn from the map the certificate carries (``env_map``, the map
    the check simulated); a path in the certificate is never opened.
    """
    spec = parse_spec(cert.spec_text, source="<spec of the certificate>", resolve=False)
    ref = spec.env_ref
    if ref.endswith(".toml"):
        stored = getattr(cert, "env_map", None)
        if not stored or not isinstance(stored.get("text"), str):
            raise LtlsynthError("the certificate does not carry its map")
        return map_env_from_text(stored["text"], ref=ref)
    if ":" in ref:
        raise LtlsynthError(f"environment {ref!r} is Python code; not loaded")
    if ref not in {e.name for e in list_envs()}:
        raise LtlsynthError(f"environment {ref!r} is not a registered environment")
    return load_env(ref)


def map_svg(cert: Certificate, env: Any = None) -> Picture:
    """The environment with the sample trajectories, coloured by their bounded verdict.

    ``env``: the certificate's environment when the caller has it (``ltlsynth run``);
    else it is rebuilt from the certificate's spec text.
    """
    cap = (
        f"{len(cert.trajectories)} sample runs: green where φ held within {cert.horizon} steps, "
        "red where it did not; solid = satisfied, dashed = undetermined, dotted = violated "
        "(the infinite-trace verdict)."
    )
    if not cert.trajectories:
        return Picture("map", cap, None, "no sample trajectories in the certificate")
    dim = len(cert.trajectories[0].points[0]) if cert.trajectories[0].points else 0
    why = ""
    if env is None:
        try:
            env = _safe_env(cert)
        except (LtlsynthError, OSError) as exc:
            why = str(exc)
    fig, ax = _figure(7.5, 5.5)
    from matplotlib.lines import Line2D

    base = getattr(env, "env", env)
    if dim == 2 and isinstance(base, MapEnv):
        sp = base.spec
        colours = label_colours(base.label_names)
        extent = (0.0, sp.width, 0.0, sp.height)
        for r in sp.regions:
            _patches(r.region, colours[r.labels[0]] if r.labels else "#cccccc", ax, extent)
        handles: list[Any] = []
        from matplotlib.patches import Patch

        handles = [Patch(color=c, alpha=0.6, label=lab) for lab, c in colours.items()]
        pts_all = np.concatenate([np.asarray(t.points) for t in cert.trajectories])
        lo, hi = pts_all.min(axis=0), pts_all.max(axis=0)
        pad = 0.15 * float(np.max(hi - lo)) + 2.0
        ax.set_xlim(max(0.0, lo[0] - pad), min(sp.width, hi[0] + pad))
        ax.set_ylim(max(0.0, lo[1] - pad), min(sp.height, hi[1] + pad))
        ax.set_aspect("equal")
        unit = f" [{sp.unit}]" if sp.unit else ""
        ax.set_xlabel(f"x{unit}")
        ax.set_ylabel(f"y{unit}")
        if sp.start_point is not None:
            ax.plot(*sp.start_point, marker="*", ms=14, color="gold", mec="black", ls="")
    else:
        handles = []
    for t in cert.trajectories:
        p = np.asarray(t.points, dtype=float)
        if p.shape[0] > MAX_DRAWN_POINTS:  # thinned evenly: the picture cannot show more
            p = p[np.linspace(0, p.shape[0] - 1, MAX_DRAWN_POINTS).round().astype(int)]
        colour = HELD if t.bounded else FAILED
        style = STYLES.get(t.verdict, "-")
        if dim >= 2:
            ax.plot(p[:, 0], p[:, 1], style, color=colour, lw=1.0, alpha=0.8)
            ax.plot(p[-1, 0], p[-1, 1], "o", color=colour, ms=3)
        elif dim == 1:
            ax.plot(np.arange(len(p)), p[:, 0], style, color=colour, lw=1.0, alpha=0.8)
    if dim == 1:
        ax.set_xlabel("step (thinned)")
        ax.set_ylabel("state")
    handles += [
        Line2D([], [], color=HELD, label="φ held within H"),
        Line2D([], [], color=FAILED, label="φ failed within H"),
        Line2D([], [], color="0.3", ls="-", label="satisfied (good prefix)"),
        Line2D([], [], color="0.3", ls="--", label="undetermined"),
        Line2D([], [], color="0.3", ls=":", label="violated (bad prefix)"),
    ]
    ax.legend(handles=handles, fontsize=7, loc="best", framealpha=0.9)
    title = "sample trajectories"
    if why:
        title += " (no map: " + why[:60] + ")"
    ax.set_title(title, fontsize=10)
    return Picture("map", cap, _svg(fig))


def automaton_caption(plain: Any) -> str:
    """The automaton picture's caption: it names only the parts the drawn automaton has."""
    head = "The limit-deterministic Büchi automaton of φ that the policy was trained on"
    if not isinstance(plain, dict):
        return head + "."
    parts = []
    acc = plain.get("accepting_part")
    if plain.get("jumps"):
        parts.append("its initial and accepting parts in two boxes, ε-jumps dashed")
    elif acc is not None and len(acc) < int(plain.get("num_states", 0)):
        parts.append("its initial and accepting parts in two boxes")
    if int(plain.get("num_sets", 0)):
        parts.append("accepting marks as coloured numbers")
    return head + (f" ({'; '.join(parts)})." if parts else ".")


def automaton_svg(cert: Certificate) -> Picture:
    """The LDBA the policy runs on, drawn by Graphviz (missing Graphviz is said, not fatal)."""
    cap = automaton_caption(cert.automaton)
    if cert.automaton is None:
        return Picture("automaton", cap, None, "the certificate holds no automaton")
    edges = cert.automaton.get("edges")
    states = cert.automaton.get("num_states")
    if (
        not isinstance(states, int)
        or states > MAX_DRAWN_STATES
        or (isinstance(edges, list) and len(edges) > MAX_DRAWN_EDGES)
    ):
        return Picture(
            "automaton",
            cap,
            None,
            f"the automaton is too large to draw (more than {MAX_DRAWN_STATES} states or "
            f"{MAX_DRAWN_EDGES} edges)",
        )
    try:
        import graphviz

        aut = automaton_from_plain(cert.automaton)
        data = graphviz.Source(to_dot(aut)).pipe(format="svg")
    except ImportError:
        return Picture("automaton", cap, None, "the graphviz Python package is not installed")
    except Exception as exc:  # Graphviz missing or failing, or a malformed automaton
        name = type(exc).__name__
        if name == "ExecutableNotFound":
            why = "Graphviz's 'dot' program was not found (install graphviz to draw it)"
        else:
            why = f"the automaton could not be drawn ({name})"
        return Picture("automaton", cap, None, why)
    return Picture("automaton", cap, data.decode("utf-8", "replace"))


def pictures(cert: Certificate, env: Any = None) -> list[Picture]:
    """Every picture of the report, in the report's order (``env``: see :func:`map_svg`)."""
    return [automaton_svg(cert), map_svg(cert, env), training_svg(cert), first_hit_svg(cert)]


_SCRIPT = re.compile(r"<script\b.*?</script\s*>", re.IGNORECASE | re.DOTALL)
_ON_ATTR = re.compile(r"\son[a-z]+\s*=\s*(\"[^\"]*\"|'[^']*')", re.IGNORECASE)
_HEAD = re.compile(r"^\s*<\?xml[^>]*>\s*(<!DOCTYPE[^>]*>\s*)?", re.DOTALL)


def inline(svg: str) -> str:
    """SVG text ready to inline in HTML: no XML header, no scripts or event attributes."""
    svg = _HEAD.sub("", svg)
    svg = re.sub(r"<!--.*?-->", "", svg, flags=re.DOTALL)
    svg = _SCRIPT.sub("", svg)
    svg = _ON_ATTR.sub("", svg)
    return svg.replace("javascript:", "")
