"""The public API: every name in ``__all__`` resolves, and importing ltlsynth stays light."""

import subprocess
import sys

import pytest

import ltlsynth


@pytest.mark.parametrize("name", ltlsynth.__all__)
def test_every_public_name_resolves(name: str) -> None:
    assert getattr(ltlsynth, name) is not None


def test_unknown_name_is_attribute_error() -> None:
    with pytest.raises(AttributeError):
        ltlsynth.no_such_name  # noqa: B018


def test_import_does_not_load_torch_or_numpy_layers() -> None:
    code = (
        "import sys, ltlsynth; ltlsynth.translate('G F a');"
        "print(' '.join(m for m in ('torch', 'gymnasium', 'matplotlib', 'ltlsynth.product')"
        " if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
