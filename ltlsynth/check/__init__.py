"""ltlsynth.check: certify a policy — Monte Carlo traces, finite-trace and three-valued
verdicts, statistical bounds, value calibration, the exact figures of a grid abstraction,
and the certificate.

:func:`check_policy` is the entry point (the CLI's ``check`` and ``run`` call it); it is
imported lazily so that ``import ltlsynth.check.bounds`` does not pay for torch.
"""

from __future__ import annotations

from typing import Any

from ltlsynth.check.run import check_policy as _check_policy

__all__ = ["check_policy"]


def check_policy(*args: Any, **kwargs: Any) -> Any:
    """Check a policy and return its Certificate (:func:`ltlsynth.check.run.check_policy`)."""
    return _check_policy(*args, **kwargs)
