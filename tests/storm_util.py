"""Storm's side of the good-for-MDPs tests, for test modules that also run without stormpy.

stormpy is a test extra: without it these names are None and :func:`need_storm` skips.
"""

from __future__ import annotations

import pytest

try:
    import stormpy  # noqa: F401

    from tests.test_gfm import _compare, _mismatches, random_mdp
except ImportError:  # pragma: no cover - without stormpy those tests skip
    _compare = _mismatches = random_mdp = None  # type: ignore[assignment]

__all__ = ["_compare", "_mismatches", "need_storm", "random_mdp"]


def need_storm() -> None:
    """Skip the calling test when stormpy is not installed."""
    if _compare is None:
        pytest.skip("stormpy is not installed")
