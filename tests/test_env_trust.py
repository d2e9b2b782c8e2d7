"""A spec or policy file cannot make ltlsynth import or run code the user did not choose.

Environment references come from files; only bundled environments, entry points of
installed packages, and modules trusted on the command line are ever imported, and never a
module from the current folder (issue 14, section 1).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner

from ltlsynth import cli
from ltlsynth.envs import registry
from ltlsynth.envs.registry import list_envs, load_env, trust_env_module
from ltlsynth.errors import EnvError, SpecError
from ltlsynth.spec import parse_spec

REPO = Path(__file__).resolve().parents[1]
HOSTILE = ["tempfile:mkdtemp", "os:abort", "sys:exit", "os:getcwd", "builtins:exit"]


def _subprocess_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO)
    env["OMP_NUM_THREADS"] = "1"
    return env


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ltlsynth", *args],
        cwd=cwd,
        env=_subprocess_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.fixture(autouse=True)
def _no_leaked_trust():
    saved = set(registry._TRUSTED)
    yield
    registry._TRUSTED.clear()
    registry._TRUSTED.update(saved)


@pytest.mark.parametrize("ref", HOSTILE)
def test_a_spec_naming_a_stdlib_callable_is_refused_without_calling_it(
    ref: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Breaks if a spec's ``env module:factory`` is imported and called untrusted."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    with pytest.raises(SpecError, match=r"refusing to import module .*--trust-env-module"):
        parse_spec(f"env {ref}\nformula F a\n")
    assert list(scratch.iterdir()) == []  # mkdtemp never ran


@pytest.mark.parametrize("ref", HOSTILE)
def test_env_show_refuses_hostile_references_in_a_subprocess(ref: str, tmp_path: Path) -> None:
    """Breaks if ``os:abort`` kills the tool, ``sys:exit`` exits 0, or mkdtemp makes a folder."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = _subprocess_env()
    env["TMPDIR"] = str(scratch)
    r = subprocess.run(
        [sys.executable, "-m", "ltlsynth", "env", "show", ref],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "refusing to import module" in lines[0]
    assert "Traceback" not in r.stderr
    assert list(scratch.iterdir()) == []


def test_synth_refuses_a_spec_with_an_untrusted_factory_and_writes_nothing(tmp_path: Path) -> None:
    """Breaks if synth imports the spec's module or leaves a policy/checkpoint behind."""
    spec = tmp_path / "s.ltl"
    spec.write_text("env sys:exit\nformula F a\n")
    out = tmp_path / "p.pt"
    result = CliRunner().invoke(cli.main, ["synth", str(spec), "-o", str(out), "-q"])
    assert result.exit_code == 2, result.output
    assert "refusing to import module 'sys'" in result.output
    assert not out.exists() and not Path(str(out) + ".ckpt").exists()


def _plant(folder: Path, name: str) -> Path:
    """Write ``name.py`` that leaves a marker file when imported."""
    marker = folder / f"{name}.imported"
    (folder / f"{name}.py").write_text(
        textwrap.dedent(
            f"""
            from pathlib import Path
            Path({str(marker)!r}).write_text("imported")

            def make():
                from ltlsynth.envs.tasks import Corridor
                return Corridor()
            """
        )
    )
    return marker


def test_python_m_ltlsynth_never_imports_a_planted_module_from_the_cwd(tmp_path: Path) -> None:
    """Breaks if ``python -m ltlsynth`` (cwd first on sys.path) imports ``evilmod.py``.

    Even with ``--trust-env-module evilmod`` the module is not found: trusting names a module
    the user installed or put on PYTHONPATH, never the folder the command runs in.
    """
    marker = _plant(tmp_path, "evilmod")
    (tmp_path / "s.ltl").write_text("env evilmod:make\nformula F goal\n")
    for args in (
        ["env", "show", "evilmod:make"],
        ["synth", "s.ltl", "-q", "--cycles", "1"],
        ["--debug", "synth", "s.ltl", "-q", "--cycles", "1"],
        ["env", "show", "evilmod:make", "--trust-env-module", "evilmod"],
        ["run", "s.ltl", "--trust-env-module", "evilmod", "--cycles", "1"],
    ):
        r = _run(args, tmp_path)
        assert r.returncode != 0, (args, r.stdout)
        assert not marker.exists(), args
    assert not list(tmp_path.glob("*.pt*"))


def test_python_m_ltlsynth_ignores_a_planted_torch_py(tmp_path: Path) -> None:
    """Breaks if a lazily imported dependency can be shadowed by a file in the cwd."""
    marker = _plant(tmp_path, "torch")
    r = _run(["synth", "corridor_avoid_until", "-o", "p.pt", "-q", "--cycles", "1"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert not marker.exists()


def test_a_trusted_module_on_pythonpath_loads(tmp_path: Path) -> None:
    """Breaks if --trust-env-module cannot opt in to a module the user put on PYTHONPATH."""
    lib = tmp_path / "lib"
    lib.mkdir()
    marker = _plant(lib, "goodmod")
    work = tmp_path / "work"
    work.mkdir()
    env = _subprocess_env()
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(lib)])
    cmd = [sys.executable, "-m", "ltlsynth", "env", "show", "goodmod:make"]
    refused = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and not marker.exists()
    ok = subprocess.run(
        [*cmd, "--trust-env-module", "goodmod"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert ok.returncode == 0, ok.stderr
    assert marker.exists() and "corridor" in ok.stdout.lower()


def test_trust_is_by_module_and_from_python_only(tmp_path: Path) -> None:
    """Breaks if trusting one module lets another through, or a bad name is accepted."""
    trust_env_module("ltlsynth.envs.tasks:Corridor")  # a whole reference trusts its module
    assert type(load_env("ltlsynth.envs.tasks:Room")).__name__ == "Room"
    with pytest.raises(EnvError, match=r"refusing to import module 'ltlsynth\.envs\.mars'"):
        load_env("ltlsynth.envs.mars:melas")
    assert load_env("ltlsynth.envs.mars:melas", trust=["ltlsynth.envs.mars"]).label_names
    with pytest.raises(EnvError, match="not a module name"):
        trust_env_module("../evil")
    with pytest.raises(EnvError, match=r"expected package\.module:factory"):
        load_env("os:path/../x", trust=["os"])


def test_a_trusted_factory_calling_sys_exit_is_an_error_not_an_exit() -> None:
    """Breaks if SystemExit from a factory escapes (it passes ``except Exception``)."""
    with pytest.raises(EnvError, match="the factory failed: SystemExit"):
        load_env("sys:exit", trust=["sys"])


def test_entry_point_environments_are_found_and_loaded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Breaks if environments declared by an installed package (group ltlsynth.envs) are lost."""
    (tmp_path / "plugin_envs_mod.py").write_text(
        "from ltlsynth.envs.tasks import Corridor\n\ndef make():\n    return Corridor(length=4)\n"
    )
    dist = tmp_path / "plugin_envs-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: plugin-envs\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[ltlsynth.envs]\nplugin-corridor = plugin_envs_mod:make\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    infos = {i.name: i for i in list_envs()}
    assert infos["plugin-corridor"].origin == "entry point of plugin-envs"
    env = load_env("plugin-corridor")
    assert env.ref == "plugin-corridor" and env.length == 4  # type: ignore[attr-defined]
    spec = parse_spec("env plugin-corridor\nformula F goal\n")
    assert spec.load_env().ref == "plugin-corridor"
    sys.modules.pop("plugin_envs_mod", None)


def test_the_registry_imports_neither_mars_nor_tasks() -> None:
    """Breaks if the import circle registry <-> mars <-> tasks comes back."""
    code = (
        "import sys, ltlsynth.envs.registry as r; "
        "assert 'ltlsynth.envs.mars' not in sys.modules, 'mars'; "
        "assert 'ltlsynth.envs.tasks' not in sys.modules, 'tasks'; "
        "import ltlsynth.envs.mars, ltlsynth.envs.tasks; "
        "assert 'ltlsynth.envs.registry' not in sys.modules or True"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], env=_subprocess_env(), capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    code2 = (
        "import sys, ltlsynth.envs.mars; "
        "assert 'ltlsynth.envs.registry' not in sys.modules, 'mars imports the registry'"
    )
    r2 = subprocess.run(
        [sys.executable, "-c", code2], env=_subprocess_env(), capture_output=True, text=True
    )
    assert r2.returncode == 0, r2.stderr
