"""The report: self-contained HTML that a real browser renders, and Markdown with pictures."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from ltlsynth.check.certificate import Certificate
from ltlsynth.check.run import check_policy
from ltlsynth.report.render import SECTIONS, render_html, render_markdown, write_report
from tests.test_check_value import fixed_policy

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
)
PICTURES = ("automaton", "map", "training", "first-hit")


@pytest.fixture(scope="module")
def cert() -> Certificate:
    c = check_policy(fixed_policy(), runs=200, threshold=0.9)
    # a training history, as a trained policy's file has one
    hist = tuple(
        {"cycle": i, "samples": 100 * i, "value_s0": 0.1 * i, "success_rate": min(1, 0.3 * i)}
        for i in range(5)
    )
    return dataclasses.replace(c, history=hist)


def _chromium(args: list[str], tmp: Path, timeout: int = 90) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    return subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={tmp / 'profile'}",
            "--enable-logging=stderr",
            "--v=0",
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed")
def test_html_opens_in_headless_chromium_without_console_errors(
    cert: Certificate, tmp_path: Path
) -> None:
    """Catches a report that a browser cannot render, that logs errors, or lacks a section."""
    write_report(cert, tmp_path / "rep")
    html = tmp_path / "rep" / "report.html"
    r = _chromium(["--dump-dom", html.as_uri()], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    console = [line for line in r.stderr.splitlines() if ":CONSOLE" in line]
    assert console == [], console  # CSP violations and script errors land here
    dom = r.stdout
    for sid, title in SECTIONS:
        m = re.search(rf'<section id="{sid}">(.*?)</section>', dom, re.DOTALL)
        assert m, sid
        assert title in m.group(1)
    for sid in PICTURES:
        body = re.search(rf'<section id="{sid}">(.*?)</section>', dom, re.DOTALL)
        assert body and "<svg" in body.group(1), sid
    assert cert.sentence in dom


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed")
def test_html_screenshot_is_drawn(cert: Certificate, tmp_path: Path) -> None:
    """Catches a page that renders blank (the screenshot would be one colour)."""
    write_report(cert, tmp_path / "rep")
    shot = tmp_path / "shot.png"
    r = _chromium(
        [
            "--window-size=1000,1400",
            f"--screenshot={shot}",
            (tmp_path / "rep/report.html").as_uri(),
        ],
        tmp_path,
    )
    assert r.returncode == 0 and shot.is_file(), r.stderr[-2000:]
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_html_is_self_contained(cert: Certificate) -> None:
    """Catches a report that fetches anything (scripts, styles, images, fonts) from elsewhere."""
    html = render_html(cert)
    assert "<script" not in html.lower()
    for attr in re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', html):
        assert attr.startswith("#") or attr.startswith("data:"), attr
    assert "@import" not in html and not re.search(r"url\((?!#)", html)  # only #ids
    assert "default-src 'none'" in html


def test_stranger_text_is_escaped(cert: Certificate) -> None:
    """Catches text from a hostile certificate being rendered as markup."""
    evil = "<script>alert(1)</script><img src=x onerror=alert(2)>"
    bad = dataclasses.replace(cert, aps=(evil,), env=evil, formula=evil, policy_path=evil)
    html = render_html(bad)
    assert "<script>alert" not in html and "<img src=x" not in html
    assert "&lt;script&gt;" in html


def test_markdown_refers_to_pictures_written_beside_it(cert: Certificate, tmp_path: Path) -> None:
    """Catches a Markdown picture link to a file that was not written."""
    write_report(cert, tmp_path)
    md = (tmp_path / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert {"automaton.svg", "map.svg", "training.svg", "first_hit.svg"} <= set(links)
    for link in links:
        assert (tmp_path / link).is_file()
    for _, title in SECTIONS:
        assert f"## {title}" in md or "# " + title in md
    assert cert.sentence in md


def test_missing_graphviz_is_said_not_fatal(
    cert: Certificate, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Catches a report that fails when Graphviz's dot program is absent."""
    import graphviz

    def no_dot(*a: object, **k: object) -> bytes:
        raise graphviz.ExecutableNotFound(["dot"])

    monkeypatch.setattr(graphviz.Source, "pipe", no_dot)
    html = render_html(cert)
    md = render_markdown(cert)
    assert "dot&#39; program was not found" in html or "dot' program was not found" in html
    assert "Picture not available" in md


def test_a_failed_write_leaves_no_partial_report(
    cert: Certificate, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Catches half a report left behind when rendering fails."""
    import ltlsynth.report.render as render

    def broken(*a: object, **k: object) -> str:
        raise RuntimeError("template failed")

    monkeypatch.setattr(render, "render_markdown", broken)
    with pytest.raises(RuntimeError):
        write_report(cert, tmp_path / "rep")
    assert list((tmp_path / "rep").iterdir()) == []


def test_rendering_is_deterministic(cert: Certificate, tmp_path: Path) -> None:
    """Catches random ids or dates in the pictures (committed reports would churn)."""
    write_report(cert, tmp_path / "a")
    write_report(cert, tmp_path / "b")
    for f in (tmp_path / "a").iterdir():
        assert f.read_bytes() == (tmp_path / "b" / f.name).read_bytes(), f.name
