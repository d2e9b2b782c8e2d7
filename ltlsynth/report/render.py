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
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from markupsafe import Markup

from ltlsynth._io import default_mode, probe_folder
from ltlsynth.check.bounds import DESCRIPTIONS
from ltlsynth.check.certificate import Certificate, headline_sentence
from ltlsynth.errors import LtlsynthError
from ltlsynth.report.plots import Picture, inline, pictures

__all__ = [
    "REPORT_FILES",
    "SECTIONS",
    "check_report_folder",
    "context",
    "md_code",
    "md_escape",
    "render_html",
    "render_markdown",
    "write_report",
]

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


def _env(markdown: bool = False) -> Any:
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("ltlsynth.report", "templates"),
        autoescape=jinja2.select_autoescape(enabled_extensions=("html.j2",)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        # every {{ }} of the Markdown template is escaped unless md_code/md_pic made it
        finalize=_md_finalize if markdown else None,
    )


#: ASCII punctuation that can start Markdown syntax or raw HTML (CommonMark 0.31 §2.4: any
#: of it may be backslash-escaped).  Left alone: ``.``, ``-``, ``+``, ``(``, ``)``, ``:``,
#: ``,``, ``=``, ``/`` and ``'"`` — they form nothing in the middle of a line.
_MD_SPECIAL = frozenset("\\`*_[]<>&|#!~{}^$")


def md_escape(x: Any) -> str:
    """Return ``x`` as Markdown text that renders as itself: no emphasis, link or raw HTML.

    Every character of :data:`_MD_SPECIAL` gets a backslash; line breaks (which could start
    a new block, or end a table row) become spaces.
    """
    text = " ".join(str(x).splitlines()) if x is not None else ""
    return "".join("\\" + ch if ch in _MD_SPECIAL else ch for ch in text)


def md_code(x: Any, table: bool = False) -> Any:
    """``x`` as a Markdown code span whose fence no backtick run inside can close.

    In a table cell a ``|`` is escaped as GFM's tables require (also inside code spans).
    """
    text = " ".join(str(x).splitlines())
    longest = max((len(r) for r in re.findall(r"`+", text)), default=0)
    fence = "`" * (longest + 1)
    if text.startswith(("`", " ")) or text.endswith(("`", " ")):
        text = f" {text} "
    if table:
        text = text.replace("|", "\\|")
    return Markup(f"{fence}{text}{fence}")


def md_pic(p: Picture) -> Any:
    """A picture's Markdown: the image and its caption, or why it is missing (escaped)."""
    if p.svg:
        cap = md_escape(p.caption)
        return Markup(f"![{cap}]({p.name}.svg)\n\n*{cap}*\n")
    return Markup(f"*Picture not available: {md_escape(p.missing)}*\n")


def _md_finalize(x: Any) -> Any:
    if isinstance(x, Markup):
        return str(x)
    return md_escape(x)


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def _sound_context(cert: Certificate) -> dict[str, Any]:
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
    tpl = _env(markdown=True).get_template("report.md.j2")
    return str(tpl.render(**context(cert, pics), md_code=md_code, md_pic=md_pic))


#: The files a report folder holds besides its pictures.
REPORT_FILES = ("certificate.json", "report.html", "report.md")


def check_report_folder(folder: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Refuse a report folder before any work: not a folder, not writable, or (unless
    ``force``) already holding a report, which would be replaced.
    """
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise LtlsynthError(f"{out}: not a folder (-o names the folder of the report)")
    probe_folder(out)
    if not force:
        held = [name for name in REPORT_FILES if (out / name).exists()]
        if held:
            raise LtlsynthError(
                f"{out} already holds {held[0]}; give --force to replace that report, or "
                "another folder"
            )
    return out


def write_report(cert: Certificate, folder: str | os.PathLike[str], env: Any = None) -> list[Path]:
    """Write certificate.json, report.html, report.md and the SVG pictures into ``folder``.

    ``env``: the certificate's environment when the caller has it loaded (else the map
    picture rebuilds it from the certificate's spec text).
    """
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LtlsynthError(f"cannot create {out}: {exc.strerror}") from None
    if not out.is_dir():
        raise LtlsynthError(f"{out} is not a folder")
    pics = pictures(cert, env)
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
