"""``import ltlsynth`` pins MKL's and torch's float kernels to their AVX2 code paths.

Unpinned, MKL chose kernels by CPU and shape, and on an AVX2-only CPU the speed-ups that
evaluate each net on its own rows (``tests/test_packing.py``) stopped giving the dense pass's
floats; pinned, they give them there as on AVX-512 machines (``ltlsynth._floats``).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from ltlsynth import _floats

AVX2 = _floats.pin_float_kernels()


@pytest.mark.skipif(not AVX2, reason="the kernels are pinned on x86-64 CPUs with AVX2 only")
def test_import_pins_the_kernels_and_keeps_a_users_choice() -> None:
    """Would catch the pin not set by ``import ltlsynth``, or overriding the user's value."""
    code = "import os, ltlsynth; print(os.environ['MKL_CBWR'], os.environ['ATEN_CPU_CAPABILITY'])"
    env = {k: v for k, v in os.environ.items() if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split() == ["AVX2,STRICT", "avx2"]
    env["MKL_CBWR"] = "COMPATIBLE"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split() == ["COMPATIBLE", "avx2"]
