"""The package carries its maps and example specs, and works installed from a wheel anywhere.

Issue 13 (packaging): the bundled maps and specs are package data read with
importlib.resources; ``ltlsynth run NAME`` runs a bundled spec from any folder and
``ltlsynth specs`` lists them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from ltlsynth import cli
from ltlsynth.data import bundled_spec, spec_names

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "ltlsynth" / "data"
#: A short form of ``ltlsynth run``: one small cycle and a few check runs.
QUICK = ["--cycles", "1", "--episodes", "1", "--hidden", "8", "--epochs", "2", "--runs", "10"]


def _allow_fail_flag(help_text: str) -> list[str]:
    # Issue 13 adds a distinct exit status for a failed synthesis, with --allow-fail to keep
    # exit 0; a one-cycle run does not succeed, so pass the flag where the command has it.
    return ["--allow-fail"] if "--allow-fail" in help_text else []


@pytest.mark.parametrize(
    ("bundled", "checkout"),
    [(DATA / "specs", REPO / "specs"), (DATA / "maps", REPO / "specs" / "maps")],
)
def test_the_checkout_copies_equal_the_bundled_files(bundled: Path, checkout: Path) -> None:
    """Breaks if specs/ (what README commands use) drifts from the package data."""
    suffix = ".ltl" if bundled.name == "specs" else ".toml"
    names = sorted(p.name for p in bundled.glob("*" + suffix))
    assert names and names == sorted(p.name for p in checkout.glob("*" + suffix))
    for name in names:
        assert (bundled / name).read_bytes() == (checkout / name).read_bytes(), name


def test_pyproject_ships_the_data_files() -> None:
    """Breaks if the package-data globs stop matching the bundled files."""
    import tomllib

    conf = tomllib.loads((REPO / "pyproject.toml").read_text())
    globs = conf["tool"]["setuptools"]["package-data"]["ltlsynth"]
    for sub, suffix in (("maps", ".toml"), ("specs", ".ltl")):
        files = list((DATA / sub).glob("*" + suffix))
        assert files
        assert any(all(f.relative_to(REPO / "ltlsynth").match(g) for f in files) for g in globs), (
            sub
        )


def test_specs_lists_every_bundled_spec_and_prints_one() -> None:
    """Breaks if ``ltlsynth specs`` misses a bundled spec or cannot print its text."""
    r = CliRunner().invoke(cli.main, ["specs"])
    assert r.exit_code == 0, r.output
    listed = [line.split()[0] for line in r.output.splitlines()]
    assert listed == spec_names()
    assert {"mars_exp1", "mars_exp2", "room_reach_avoid"} <= set(listed)
    assert "env mars-melas" in r.output
    one = CliRunner().invoke(cli.main, ["specs", "mars_exp1"])
    assert one.exit_code == 0
    assert one.output == bundled_spec("mars_exp1").read_text()
    bad = CliRunner().invoke(cli.main, ["specs", "nope"])
    assert bad.exit_code == 2 and "bundled: corridor_avoid_until" in bad.output


def test_run_a_bundled_spec_by_name_from_an_empty_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Breaks if a bundled spec needs a checkout (the name is looked up in the package)."""
    monkeypatch.chdir(tmp_path)
    helptext = CliRunner().invoke(cli.main, ["run", "--help"]).output
    r = CliRunner().invoke(
        cli.main, ["run", "corridor_avoid_until", *QUICK, *_allow_fail_flag(helptext)]
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "corridor_avoid_until.policy.pt").is_file()
    assert "report:" in r.output  # synth -> check -> report
    missing = CliRunner().invoke(cli.main, ["run", "no_such_spec", "--cycles", "1"])
    assert missing.exit_code == 2
    assert "no such spec file and no bundled spec" in missing.output
    nested = CliRunner().invoke(cli.main, ["synth", "sub/mars_exp1", "--cycles", "1"])
    assert nested.exit_code == 2 and "no such spec file" in nested.output


@pytest.mark.slow
def test_the_wheel_runs_mars_exp1_from_a_temporary_folder(tmp_path: Path) -> None:
    """Breaks if the built wheel lacks its data or depends on the source tree.

    The venv sees the system's site-packages (torch is not reinstalled) but the wheel's
    copy of ltlsynth must be the one imported: the test checks ``ltlsynth.__file__``.
    """
    if shutil.which("git") is None:
        pytest.skip("needs git to export the tracked tree")
    src = tmp_path / "src"
    src.mkdir()
    # Build from a copy of the working tree so that the build leaves nothing in the checkout.
    for rel in subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n"):
        if rel and (REPO / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / rel, src / rel)
    dist = tmp_path / "dist"
    build = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation"]
    subprocess.run(
        [*build, "-w", str(dist), str(src)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    wheels = list(dist.glob("ltlsynth-*.whl"))
    assert len(wheels) == 1
    venv = tmp_path / "venv"
    subprocess.run(
        [sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
        check=True,
        timeout=300,
    )
    py = venv / "bin" / "python"
    subprocess.run(
        # --force-reinstall: the system may hold an (editable) ltlsynth of the same version,
        # which pip would otherwise take as already satisfied.
        [str(py), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(wheels[0])],
        cwd=tmp_path,
        check=True,
        capture_output=True,
        timeout=300,
    )
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["OMP_NUM_THREADS"] = "1"
    where = subprocess.run(
        [str(py), "-c", "import ltlsynth; print(ltlsynth.__file__)"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert Path(where).is_relative_to(venv), where
    exe = venv / "bin" / "ltlsynth"
    helptext = subprocess.run(
        [str(exe), "run", "--help"], cwd=work, env=env, capture_output=True, text=True
    ).stdout
    r = subprocess.run(
        [str(exe), "run", "mars_exp1", *QUICK, *_allow_fail_flag(helptext)],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "report:" in r.stdout and (work / "mars_exp1.policy.pt").is_file()
    assert (work / "mars_exp1.report" / "report.html").is_file()
    listed = subprocess.run([str(exe), "specs"], cwd=work, env=env, capture_output=True, text=True)
    assert "mars_exp1" in listed.stdout
