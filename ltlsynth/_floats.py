"""Ask MKL and torch for the same float kernels on every x86-64 CPU with AVX2.

MKL picks its matrix kernels by CPU and by problem shape: on an AVX2-only AMD EPYC a row of a
product came out one ulp apart depending on how many other rows were in the batch (on an
AVX-512 Intel machine it did not), so the speed-ups that evaluate each net on its own rows
stopped giving the dense pass's floats, and a seed trained to other weights on one CPU than on
the next.  MKL's conditional numerical reproducibility (``MKL_CBWR=AVX2,STRICT``) fixes its
code path, and ``ATEN_CPU_CAPABILITY=avx2`` does the same for torch's own vectorised kernels
(tanh, sums).  Both are read when the libraries first compute, so :mod:`ltlsynth` imports this
module before anything imports torch.  A value the user set wins, and CPUs without AVX2 (and
other architectures) are left alone.
"""

from __future__ import annotations

import os
import platform


def pin_float_kernels() -> bool:
    """Set the two variables where the CPU has AVX2 and the user set none; True if it has."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            flags = next((line for line in f if line.startswith("flags")), "")
    except OSError:
        return False
    if "avx2" not in flags.split(":", 1)[-1].split():
        return False
    os.environ.setdefault("MKL_CBWR", "AVX2,STRICT")
    os.environ.setdefault("ATEN_CPU_CAPABILITY", "avx2")
    return True


pin_float_kernels()
