"""``ltlsynth env show`` and ``ltlsynth env list``."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from click.testing import CliRunner

from ltlsynth import cli

REPO = Path(__file__).resolve().parents[1]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def invoke(*args: str):
    return CliRunner().invoke(cli.main, list(args))


def test_env_list_names_every_environment() -> None:
    result = invoke("env", "list")
    assert result.exit_code == 0, result.output
    names = [line.split()[0] for line in result.output.strip().splitlines()]
    assert {"mars-melas", "mars-coprates", "corridor", "room", "patrol"} <= set(names)


def test_env_show_summary_of_a_map() -> None:
    result = invoke("env", "show", "mars-melas")
    assert result.exit_code == 0, result.output
    out = result.output
    assert "area: 456.98 x 322.58 km" in out
    assert "rsl-site-1: disc" in out and "labels target1" in out
    assert "labels: target1, target2, unsafe" in out
    assert "actions: left, right, up, down, stay" in out
    assert "start: point (196, 150)" in out
    assert "step uniform on (0, 2]" in out


def test_env_show_summary_of_a_task_gives_its_optimum() -> None:
    result = invoke("env", "show", "room")
    assert result.exit_code == 0, result.output
    assert "optimal P(F goal & G !hole): 0.8" in result.output


def test_env_show_a_map_file() -> None:
    result = invoke("env", "show", str(REPO / "specs" / "maps" / "mars-coprates.toml"))
    assert result.exit_code == 0, result.output
    assert "area: 323.47 x 215.05 km" in result.output


@pytest.mark.parametrize("name", ["mars-melas", "room"])
def test_env_show_writes_a_png(tmp_path: Path, name: str) -> None:
    out = tmp_path / "map.png"
    result = invoke("env", "show", name, "-o", str(out))
    assert result.exit_code == 0, result.output
    data = out.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000
    assert [p.name for p in tmp_path.iterdir()] == ["map.png"]  # no temporary left behind


@pytest.mark.parametrize("name", ["mars-coprates", "corridor", "patrol"])
def test_env_show_writes_an_svg(tmp_path: Path, name: str) -> None:
    out = tmp_path / "map.svg"
    result = invoke("env", "show", name, "-o", str(out), "--title", "my title")
    assert result.exit_code == 0, result.output
    root = ET.parse(out).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    text = out.read_text()
    assert "<!-- my title -->" in text  # matplotlib draws text as paths, with a comment


def test_env_show_composite_regions_draw(tmp_path: Path) -> None:
    m = tmp_path / "m.toml"
    m.write_text(
        """
[area]
width = 10
height = 10
[[region]]
name = "ring"
labels = ["u"]
shape = "intersection"
parts = [{shape = "disc", center = [5, 5], radius = 3},
         {shape = "complement", of = {shape = "disc", center = [5, 5], radius = 2}}]
[start]
region = {shape = "disc", center = [1, 1], radius = 0.5}
"""
    )
    result = invoke("env", "show", str(m), "-o", str(tmp_path / "m.png"))
    assert result.exit_code == 0, result.output
    assert (tmp_path / "m.png").read_bytes().startswith(PNG_SIGNATURE)


def test_env_show_errors_are_one_line_and_write_nothing(tmp_path: Path) -> None:
    result = invoke("env", "show", "mars")
    assert result.exit_code == 2
    assert result.stderr.strip().startswith("ltlsynth: error: unknown environment 'mars'")
    bad = tmp_path / "bad.toml"
    bad.write_text("[area]\nwidth = 1\nheight = 1\n[[region]]\nshape = 'circle'\n")
    result = invoke("env", "show", str(bad), "-o", str(tmp_path / "x.png"))
    assert result.exit_code == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert f"{bad}:4: region[0].shape: unknown shape 'circle'" in result.stderr
    assert not (tmp_path / "x.png").exists()
    result = invoke("env", "show", "room", "-o", str(tmp_path / "x.jpg"))
    assert result.exit_code == 2 and "expected svg, png, pdf" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_importing_the_env_modules_does_not_import_matplotlib_or_torch() -> None:
    code = (
        "import sys, ltlsynth.envs.plot, ltlsynth.envs.registry, ltlsynth.envs.maps, "
        "ltlsynth.envs.tasks, ltlsynth.cli.env_cmd; "
        "print('matplotlib' in sys.modules, 'torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
