"""Render a certificate as a self-contained HTML report and as Markdown with its pictures.

The HTML inlines every picture as SVG and has no script, no stylesheet or font fetched from
anywhere: it opens the same offline, in a mail attachment or years later.  The Markdown
refers to the pictures as SVG files written beside it.  :func:`write_report` writes
``certificate.json``, ``report.html``, ``report.md`` and the pictures into a folder: every
file is rendered and written into a temporary folder inside the target first, and only then
renamed into place one by one (each rename is atomic), so a failure while rendering leaves
the folder as it was.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from ltlsynth.check.certificate import Certificate
from ltlsynth.errors import LtlsynthError
from ltlsynth.report.plots import Picture, inline, pictures

__all__ = ["SECTIONS", "context", "render_html", "render_markdown", "write_report"]

#: The sections of a report, by their HTML id, in order (tests look for each one).
SECTIONS: tuple[tuple[str, str], ...] = (
    ("verdict", "Verdict"),
    ("sound", "The sound bound on P(φ)"),
    ("property", "The property"),
    ("bounded", "The H-bounded property"),
    ("bounds", "Estimates and bounds by method"),
    ("infinite", "The infinite-trace property"),
    ("judgement", "The judgement rule"),
    ("value", "Value calibration"),
    ("abstraction", "Abstraction"),
    ("automaton", "The automaton"),
    ("map", "Sample trajectories"),
    ("training", "Training curve"),
    ("first-hit", "First-hit times"),
    ("not-established", "What this does not establish"),
    ("provenance", "Provenance"),
)


def _env() -> Any:
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("ltlsynth.report", "templates"),
        autoescape=jinja2.select_autoescape(enabled_extensions=("html.j2",)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


_MD_SPECIAL = set("\\`*_{}[]()<>#+!|~")


def md_text(x: Any) -> str:
    """Plain text for Markdown: every character Markdown or HTML would read is escaped, line
    breaks become spaces (text from a certificate is data from a stranger)."""
    out = []
    for ch in " ".join(str(x).splitlines()):
        if ch in _MD_SPECIAL:
            out.append("\\" + ch)
        elif ch == "&":
            out.append("&amp;")
        else:
            out.append(ch)
    return "".join(out)


def _sound_context(cert: Certificate) -> dict[str, Any]:
    from ltlsynth.check.certificate import headline_sentence

    model = dict(cert.sound_model) if cert.sound_model else {}
    rounds = [r for r in model.get("rounds", []) if isinstance(r, dict)]
    notes = [str(n) for n in model.get("notes", []) if isinstance(n, str)]
    return {
        "sound_sentence": headline_sentence(cert),
        "sound_rounds": rounds,
        "sound_notes": notes,
        "sound_model_rows": [
            (k, str(model[k])) for k in ("name", "path", "sha256", "ref") if model.get(k)
        ],
        "bad_prefix_sentence": (
            f"P(φ) ≤ {cert.infinite_upper:.4f} with confidence {cert.confidence:g} — Monte "
            f"Carlo, bad prefixes: {cert.violated} of {cert.runs} runs show a bad prefix within "
            f"{cert.horizon} steps"
        ),
    }


def context(cert: Certificate, pics: list[Picture]) -> dict[str, Any]:
    """The template variables."""
    from ltlsynth.check.bounds import DESCRIPTIONS

    by_name = {p.name: p for p in pics}
    abstraction = dict(cert.abstraction) if cert.abstraction else None
    abs_rows: list[tuple[str, str]] = []
    if abstraction:
        for k, v in abstraction.items():
            if isinstance(v, dict | list):
                continue
            abs_rows.append((str(k), _fmt(v, 6) if isinstance(v, float) else str(v)))
    return {
        "c": cert,
        "sections": SECTIONS,
        "pics": by_name,
        "fmt": _fmt,
        "description": DESCRIPTIONS.get(cert.method, ""),
        "abstraction_rows": abs_rows,
        "abstraction_sentence": (abstraction or {}).get("sentence", ""),
        "value": dict(cert.value) if cert.value else None,
        "judgement_class": {"PASS": "pass", "FAIL": "fail"}.get(cert.judgement or "", "none"),
        "md": md_text,
        **_sound_context(cert),
    }


def render_html(cert: Certificate, pics: list[Picture] | None = None) -> str:
    """The self-contained HTML report."""
    pics = pictures(cert) if pics is None else pics
    svgs = {p.name: inline(p.svg) if p.svg else "" for p in pics}
    return str(_env().get_template("report.html.j2").render(**context(cert, pics), svgs=svgs))


def render_markdown(cert: Certificate, pics: list[Picture] | None = None) -> str:
    """The Markdown report; its pictures are ``NAME.svg`` files beside it."""
    pics = pictures(cert) if pics is None else pics
    return str(_env().get_template("report.md.j2").render(**context(cert, pics)))


def write_report(cert: Certificate, folder: str | os.PathLike[str]) -> list[Path]:
    """Write certificate.json, report.html, report.md and the SVG pictures into ``folder``."""
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LtlsynthError(f"cannot create {out}: {exc.strerror}") from None
    if not out.is_dir():
        raise LtlsynthError(f"{out} is not a folder")
    pics = pictures(cert)
    files: dict[str, str] = {
        "certificate.json": cert.to_json(),
        "report.html": render_html(cert, pics),
        "report.md": render_markdown(cert, pics),
    }
    for p in pics:
        if p.svg:
            files[f"{p.name}.svg"] = p.svg
    try:
        tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    except OSError as exc:
        raise LtlsynthError(f"cannot write into {out}: {exc.strerror}") from None
    written: list[Path] = []
    try:
        from ltlsynth._io import default_mode

        for name, text in files.items():
            path = tmp / name
            path.write_text(text, encoding="utf-8")
            os.chmod(path, default_mode())
        for name in files:
            os.replace(tmp / name, out / name)
            written.append(out / name)
    except OSError as exc:
        raise LtlsynthError(f"cannot write the report into {out}: {exc.strerror}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return written
